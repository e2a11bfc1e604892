"""One attempt at a plan: a grid, the lasso search on it, the waypoints of its run, and their
verification against the site. Plan (per resolution and radius) and replan (per radius) both
take this one step, so that they search alike.

With safety radii the search is for the cheapest lasso, by the backend the caller names or
by size (:func:`backend_for`); with physical radii (``relaxed``, the "possibly feasible"
test) for the least margin length first, then the least cost (issue 12), by the
lexicographic backend over the cells that the safety radii mark and the physical radii do
not (:func:`margin_cells`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from ltlplan.geometry import OBS, labels_at
from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.verify import Verification, verify_lasso
from ltlplan.paths.waypoints import Waypoint, run_waypoints
from ltlplan.planning.resources import uses_implicit
from ltlplan.planning.result import RunPoint
from ltlplan.spec.automaton import Automaton
from ltlplan.synth.lasso import Lasso, MarginLasso
from ltlplan.synth.search import SearchStats, find_lasso
from ltlplan.transys.grid import GridTS
from ltlplan.transys.product import Product
from ltlplan.workspace import Workspace

__all__ = ["Attempt", "GridOf", "Mission", "Progress", "attempt", "backend_for",
           "margin_cells", "silent", "targets_of"]

Progress = Callable[[str], None]
#: The grid of the planned site with safety radii (False) or physical radii (True).
GridOf = Callable[[bool], GridTS]


def silent(stage: str) -> None:
    """The progress callback that shows nothing."""


def targets_of(obstacles, polarity: dict[str, int]) -> frozenset[str]:
    """Return the names of the ``obstacles`` the formula does not keep away from: their AP
    (or ``obs``, for an obstacle it does not name) occurs un-negated in it (``polarity``),
    or not at all (the formula then allows flying through them, with a warning).

    >>> from types import SimpleNamespace as Named
    >>> targets_of([Named(name="t"), Named(name="u")], {"t": 1, "obs": -1})
    frozenset({'t'})
    """
    default = polarity.get(OBS)
    return frozenset(o.name for o in obstacles if polarity.get(o.name, default) != -1)


def margin_cells(safe: GridTS, relaxed: GridTS, obstacles) -> np.ndarray:
    """Return a bool per cell: inside some of ``obstacles``' safety radii (as the safe grid
    labels it) but outside every physical radius."""

    def hit(grid: GridTS) -> np.ndarray:
        names = set(obstacles)
        per_set = np.array([bool(s & names) for s in grid.label_sets], dtype=bool)
        return per_set[grid.label_ids]

    return hit(safe) & ~hit(relaxed)


@dataclass(frozen=True)
class Mission:
    """What every attempt of one plan (or replan) shares: the site as it is (radii as given,
    the start where the run starts), what the path's word must satisfy (a Spot formula, or
    an automaton: a replan's resumed one), the automaton searched, the weight of the cycle,
    the clearance the path must keep beyond each safety radius (and the tube of the regions),
    and the obstacles the formula asks to reach (neither inflated nor kept at a clearance)."""

    bare: Workspace
    formula: object
    automaton: Automaton
    alpha: float
    inflate: float
    targets: frozenset[str] = frozenset()
    #: the formula's polarity per AP, for the robust word: regions it only asserts are
    #: entered ``inflate`` deep, those it only negates kept ``inflate`` away (None: the
    #: exact word, as a replan's resumed automaton is read)
    polarity: Mapping[str, int] | None = None
    #: the search of an attempt when it is not the plain lasso search: an inspection's
    #: (:func:`ltlplan.planning.inspection.inspection_search`), called as :func:`attempt` is
    search: Callable | None = None


@dataclass(frozen=True)
class Attempt:
    """One search on one grid: its lasso (or None), waypoints and their verification."""

    grid: GridTS
    product: Product | None  # None when the compiled search ran without building it
    lasso: Lasso | None
    stats: SearchStats
    prefix: tuple[RunPoint, ...] = ()
    suffix: tuple[RunPoint, ...] = ()
    waypoints: tuple[Waypoint, ...] = ()
    verification: Verification | None = None
    #: why there is no lasso when it is not the site's geometry (an inspection's battery)
    blocked: str | None = None

    def feasible_reason(self) -> str:
        """The reason of a feasible plan found by this attempt."""
        return (f"an accepting lasso exists with obstacles labelled by their safety radii "
                f"(cost {self.lasso.cost:.4g})")

    @property
    def verified(self) -> bool:
        return self.verification is not None and self.verification.ok

    @property
    def hopeful(self) -> bool:
        """Whether a finer grid might find a plan where this one verified none: there is a
        lasso (the labels in its favour), whose path the finer grid may mend."""
        return self.lasso is not None

    @property
    def margin_length(self) -> float:
        """The lasso's margin length (0 for a lasso searched with safety radii)."""
        return float(self.lasso.margin_length) if isinstance(self.lasso, MarginLasso) else 0.0


#: Below this many product states the heap backend searches: its Python loop costs less
#: there (about 1 us an edge, 40 ms at 10^4 states) than loading scipy's sparse graphs
#: (about 0.3 s of CPU, which a short ``check`` would otherwise spend on nothing else).
HEAP_BELOW = 10_000


def backend_for(cells: int, num_q: int, relaxed: bool = False) -> str:
    """Return the name of the lasso-search backend for a grid of ``cells`` cells and an
    automaton of ``num_q`` states: the lexicographic one with physical radii (``relaxed``),
    else by size: the heap search below :data:`HEAP_BELOW` product states, the compiled
    implicit search where building the CSR product would cost more than loading the kernels
    (:func:`~ltlplan.planning.resources.uses_implicit`), scipy's between.

    >>> [backend_for(c, 4) for c in (100, 10**5, 10**6)], backend_for(100, 4, relaxed=True)
    (['heap', 'csr', 'implicit'], 'lexicographic')
    """
    if relaxed:
        return "lexicographic"
    if uses_implicit(cells, num_q):
        return "implicit"
    return "heap" if cells * num_q < HEAP_BELOW else "csr"


def _run_points(ws: Workspace, grid: GridTS, num_q: int, states, relaxed: bool
                ) -> tuple[RunPoint, ...]:
    xy = grid.centers(np.asarray(states, dtype=np.int64) // num_q)
    labels = labels_at(ws.obstacles, ws.regions, xy, relaxed) if len(xy) else []
    return tuple(RunPoint(float(x), float(y), lbl) for (x, y), lbl in zip(xy, labels))


def attempt_grid(mission: Mission, planned: Workspace, grid_of: GridOf, relaxed: bool,
                 progress: Progress = silent) -> tuple[GridTS, np.ndarray | None, str]:
    """Return an attempt's grid ``grid_of(relaxed)``, with physical radii the margin cells
    (safety-radius cells of the obstacles the formula keeps away from), and the stage's
    wording (its radii and resolution); ``progress("grid ...")`` is called first."""
    what = f"{', physical radii' if relaxed else ''} at {planned.resolution:g} m"
    progress("grid" + what)
    grid = grid_of(relaxed)
    margin = None
    if relaxed:
        kept_away = [o.name for o in planned.obstacles if o.name not in mission.targets]
        margin = margin_cells(grid_of(False), grid, kept_away)
    return grid, margin, what


def attempt(mission: Mission, planned: Workspace, grid_of: GridOf, relaxed: bool,
            progress: Progress = silent, backend: str | None = None,
            tubed: Workspace | None = None) -> Attempt:
    """Return the attempt on ``planned`` (the site with its radii inflated, at the resolution
    to try; ``tubed`` the same with its regions read through the tube, whose labels the
    grid of ``grid_of`` and the waypoints' shortcuts keep) with safety radii or, ``relaxed``, physical ones: the grid ``grid_of(relaxed)``,
    its optimal lasso (``backend`` names the search with safety radii, default
    :func:`backend_for`), the waypoints of its run and their verification against
    ``mission.bare``. ``progress(stage)`` is called as each stage starts."""
    if mission.search is not None:
        return mission.search(mission, planned, grid_of, relaxed, progress, tubed)
    grid, margin, what = attempt_grid(mission, planned, grid_of, relaxed, progress)
    name = (backend_for(grid.num_cells, mission.automaton.num_states, relaxed)
            if relaxed or backend is None else backend)
    if (grid.nz > 1 and backend is None and name == "csr"):
        name = "implicit"  # voxels: building the CSR product costs more than the kernels
    progress("search" + what)
    lasso, stats, product = find_lasso(name, grid, mission.automaton, mission.alpha,
                                       margin=margin)
    if lasso is None:
        return Attempt(grid, product, lasso, stats)
    progress("waypoints")
    if grid.nz > 1:
        return _finish3d(mission, planned, grid, (lasso, stats, product), relaxed, progress,
                         tubed)
    q = mission.automaton.num_states
    prefix = _run_points(planned, grid, q, lasso.prefix, relaxed)
    suffix = _run_points(planned, grid, q, lasso.suffix, relaxed)
    waypoints = tuple(run_waypoints(planned, [(p.x, p.y, p.labels) for p in prefix],
                                    [(p.x, p.y, p.labels) for p in suffix], relaxed,
                                    tubed))
    progress("verification")
    path = LassoPath.of(waypoints)
    tube = mission.inflate if mission.polarity is not None else 0.0
    verification = verify_lasso(mission.bare, mission.formula, mission.bare.start[:2],
                                path.prefix, path.cycle, required=mission.inflate,
                                relaxed=relaxed, exempt=mission.targets, tube=tube,
                                polarity=mission.polarity)
    return Attempt(grid, product, lasso, stats, prefix, suffix, waypoints, verification)


def _run_points3(ws: Workspace, grid: GridTS, num_q: int, states, relaxed: bool
                 ) -> tuple[RunPoint, ...]:
    from ltlplan.transys.grid3d import point_labels3

    xyz = grid.points(np.asarray(states, dtype=np.int64) // num_q)
    labels = point_labels3(ws, xyz, relaxed) if len(xyz) else []
    return tuple(RunPoint(float(x), float(y), lbl, float(z))
                 for (x, y, z), lbl in zip(xyz, labels))


def _finish3d(mission: Mission, planned: Workspace, grid: GridTS, found: tuple,
              relaxed: bool, progress: Progress, tubed: Workspace | None) -> Attempt:
    """The waypoints and verification of a 3-D grid's lasso (``found``: lasso, stats,
    product): voxel centres, 3-D shortcuts, the 3-D verification from the start's (x, y, z)."""
    from ltlplan.paths.verify3d import verify_lasso3d
    from ltlplan.paths.waypoints import run_waypoints3
    from ltlplan.transys.grid3d import z_tubed

    lasso, stats, product = found
    q = mission.automaton.num_states
    if tubed is not None:
        # the shortcuts keep the z bands as the tube reads them, as the verifier does
        tubed = replace(tubed, regions=z_tubed(tubed.regions, mission.polarity,
                                               mission.inflate))
    prefix = _run_points3(planned, grid, q, lasso.prefix, relaxed)
    suffix = _run_points3(planned, grid, q, lasso.suffix, relaxed)
    waypoints = tuple(run_waypoints3(planned, [(p.x, p.y, p.z, p.labels) for p in prefix],
                                     [(p.x, p.y, p.z, p.labels) for p in suffix], relaxed,
                                     tubed))
    progress("verification")
    path = LassoPath.of(waypoints, z=True)
    tube = mission.inflate if mission.polarity is not None else 0.0
    verification = verify_lasso3d(mission.bare, mission.formula, mission.bare.start3,
                                  path.prefix, path.cycle, required=mission.inflate,
                                  relaxed=relaxed, exempt=mission.targets, tube=tube,
                                  polarity=mission.polarity)
    return Attempt(grid, product, lasso, stats, prefix, suffix, waypoints, verification)

"""Planning an inspection (issue 21): a site with actions, a battery or an objective other than
length is planned by :mod:`ltlplan.synth.sorties` on the compiled product, and its run turned
into sorties of waypoints, each verified like any path.

A sortie's waypoints keep every action's hover point (the run is simplified between them), its
energy is the sum of its edges' (moves at ``v_cruise``, actions at hover power), and
``reserve_left_wh`` the energy at landing less the reserve. The word verified is the
continuous path's, segment by segment between hover points (:func:`lasso_letters`), with each
action's AP added to the letter of its hover point: the AP holds while the action is done.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np

from ltlplan.energy.keys import Action
from ltlplan.geometry import OBS
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.verify import (
    Verification,
    lasso_letters,
    path_clearance,
    word_accepted,
)
from ltlplan.paths.waypoints import Waypoint, run_waypoints
from ltlplan.planning.attempt import Attempt, _run_points, attempt_grid
from ltlplan.synth.lasso import Lasso, MarginLasso
from ltlplan.synth.search import SearchStats, find_lasso
from ltlplan.synth.sorties import (
    SWAP,
    InspectionGraph,
    SortieLasso,
    Step,
    graph_of,
    search_sorties,
    station_swaps,
    with_margin,
)
from ltlplan.transys.csr import Csr
from ltlplan.transys.grid import GridTS
from ltlplan.transys.product import Product, build_product
from ltlplan.workspace import Workspace

__all__ = ["InspectionAttempt", "Sortie", "action_polarity",
           "inspection_search", "result_fields", "sortie_energy_wh", "verify_sorties"]


@dataclass(frozen=True)
class Sortie:
    """One battery's flight: from station ``start`` to station ``end`` (region names, or
    ``home``), its waypoints (the first the take-off point, the last the landing), the
    actions performed at them (waypoint index, action), its seconds, metres and Wh, and
    whether it is part of the prefix or of the repeated cycle."""

    index: int
    start: str
    end: str
    waypoints: tuple[Waypoint, ...]
    actions: tuple[tuple[int, Action], ...]
    time_s: float
    metres: float
    energy_wh: float | None
    reserve_left_wh: float | None
    phase: str

    def to_dict(self) -> dict:
        at = dict(self.actions)
        return {"index": self.index, "from": self.start, "to": self.end,
                "phase": self.phase, "time_s": self.time_s, "length_m": self.metres,
                "energy_wh": self.energy_wh, "reserve_left_wh": self.reserve_left_wh,
                "actions": [a.name for _, a in self.actions],
                "waypoints": [{**w.to_dict(), "action": at[k].name if k in at else None}
                              for k, w in enumerate(self.waypoints)]}


def sortie_energy_wh(ws: Workspace, points, hovers) -> float:
    """Return the energy (Wh) of flying the polyline ``points`` at ``v_cruise`` and hovering
    ``hovers`` seconds in all, by the workspace's power model: what a sortie's file holds,
    recomputed from its legs."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    metres = float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0
    return ws.power.move_wh(metres, ws.vehicle.v_cruise) + ws.power.hover_wh(float(hovers))


def _min_weight_edges(graph: InspectionGraph) -> Product:
    """The product with the objective's weights, one edge per (state, state) pair: the
    cheapest (a hover beats an action on the same self-loop), for the search without
    battery, which reads a scipy matrix (duplicates would be summed)."""
    src = graph.src()
    order = np.lexsort((graph.weight, graph.dst, src))
    s, d = src[order], graph.dst[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = (s[1:] != s[:-1]) | (d[1:] != d[:-1])
    keep = order[first]
    indptr = np.zeros(graph.n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src[keep], minlength=graph.n), out=indptr[1:])
    csr = Csr(indptr, graph.dst[keep], graph.weight[keep].astype(float), graph.n)
    p = graph.product
    return Product(grid=p.grid, buchi=p.buchi, csr=csr, enabled=p.enabled)


def _edge(graph: InspectionGraph, u: int, v: int) -> int:
    """The cheapest edge u -> v of the graph."""
    lo, hi = graph.indptr[u], graph.indptr[u + 1]
    js = lo + np.flatnonzero(graph.dst[lo:hi] == v)
    return int(js[np.argmin(graph.weight[js])])


def _steps_of(graph: InspectionGraph, lasso: Lasso) -> SortieLasso:
    """The steps of a plain lasso (no battery): the prefix to its accepting state, the cycle
    round it (empty for a hover loop)."""
    states = [*lasso.prefix, lasso.suffix[0]]
    prefix = [Step(states[0], -2)] + [Step(v, _edge(graph, u, v))
                                      for u, v in itertools.pairwise(states)]
    ring = [*lasso.suffix, lasso.suffix[0]]
    cycle = [] if len(lasso.suffix) == 1 and graph.action[_edge(graph, ring[0], ring[0])] < 0 \
        else [Step(v, _edge(graph, u, v)) for u, v in itertools.pairwise(ring)]
    return SortieLasso(tuple(prefix), tuple(cycle), lasso.prefix_cost, lasso.suffix_cost,
                       lasso.alpha)


def _station_name(ws: Workspace, grid: GridTS, cell: int) -> str:
    if cell == grid.start and not any(s.region in grid.labels(cell) for s in ws.stations):
        return "home"
    names = [s.region for s in ws.stations if s.region in grid.labels(cell)]
    return names[0] if names else "home"


def _pieces(graph: InspectionGraph, steps: list[Step]) -> list[list[Step]]:
    """Split steps at swaps: one list per sortie, each from its take-off state."""
    out: list[list[Step]] = [[]]
    for step in steps:
        if step.via == SWAP:
            out.append([Step(step.state, -2)])
        else:
            out[-1].append(step)
    return [p for p in out if p]


def _sortie(ws: Workspace, planned: Workspace, graph: InspectionGraph, steps: list[Step],
            index: int, phase: str, relaxed: bool = False, tubed: Workspace | None = None
            ) -> Sortie:
    """The sortie flown by ``steps`` (the first its take-off state), simplified as any run
    is (``relaxed``: physical radii; ``tubed``: the labels through the tube kept)."""
    grid, q_count = graph.product.grid, graph.product.num_q
    cells = [s.state // q_count for s in steps]
    xy = grid.centers(np.asarray(cells))
    points = [(float(x), float(y), tuple(sorted(grid.labels(c)))) for (x, y), c in zip(xy, cells)]
    # hover points are anchors: the run is simplified between them, never across
    anchors = [0] + [k for k, s in enumerate(steps) if s.via >= 0 and graph.action[s.via] >= 0]
    anchors = sorted(set(anchors + [len(steps) - 1]))
    wps: list[Waypoint] = []
    index_of: dict[int, int] = {0: 0}  # anchor step -> its waypoint
    for a, b in itertools.pairwise(anchors):
        simplified = run_waypoints(planned, points[a:b + 1], [], relaxed, tubed)
        for w in simplified:  # a repeat in place is one waypoint (a file's legs are moves)
            if not wps or (w.x, w.y) != (wps[-1].x, wps[-1].y):
                wps.append(Waypoint(w.x, w.y, w.labels, phase))
        index_of[b] = len(wps) - 1
    if not wps:  # a sortie of one point: a take-off and a landing in place
        wps = [Waypoint(points[0][0], points[0][1], points[0][2], phase)]
    acts = [(index_of[k], ws.actions[int(graph.action[s.via])]) for k, s in enumerate(steps)
            if s.via >= 0 and graph.action[s.via] >= 0]
    vias = np.array([s.via for s in steps[1:]], dtype=np.int64)
    energy = float(graph.energy_wh[vias].sum()) if ws.power is not None else None
    left = (None if ws.battery is None or energy is None
            else ws.battery.usable_wh - energy)
    return Sortie(index, _station_name(ws, grid, cells[0]), _station_name(ws, grid, cells[-1]),
                  tuple(wps), tuple(acts), float(graph.seconds[vias].sum()),
                  float(graph.metres[vias].sum()), energy, left, phase)


def sorties_of(ws: Workspace, planned: Workspace, graph: InspectionGraph, run: SortieLasso,
               relaxed: bool = False, tubed: Workspace | None = None) -> list[Sortie]:
    """Return the sorties of a run: the prefix's, then the cycle's (flown once)."""
    out: list[Sortie] = []
    for phase, steps in (("prefix", list(run.prefix)), ("suffix", list(run.cycle))):
        for piece in _pieces(graph, steps):
            if phase == "suffix" and len(piece) == 1 and out:
                continue
            out.append(_sortie(ws, planned, graph, piece, len(out) + 1, phase, relaxed,
                               tubed))
    return [s for s in out if len(s.waypoints) > 1 or len(out) == 1]


def _letters(ws: Workspace, sorties: list[Sortie], relaxed: bool = False) -> list:
    """The continuous word of the sorties flown in turn, segment by segment between hover
    points, each action's AP added to its hover point's letter (held while it is done);
    ``relaxed``: read with physical radii."""
    letters: list = []
    for s in sorties:
        at = dict(s.actions)
        pts = [(w.x, w.y) for w in s.waypoints]
        here = lasso_letters(ws, pts[0], [], [pts[0]], relaxed)[1][0]
        letters.append(here)
        if 0 in at:
            letters.extend([here | {at[0].name}, here])
        for a, b in itertools.pairwise(sorted({0, len(pts) - 1, *at})):
            pre, cyc = lasso_letters(ws, pts[a], pts[a + 1:b], [pts[b]], relaxed)
            letters.extend([*pre, cyc[0]])
            if b in at:
                letters.extend([cyc[0] | {at[b].name}, cyc[0]])
    return letters


def action_polarity(ws: Workspace, polarity: dict[str, int]) -> dict[str, int]:
    """Return the formula's ``polarity`` with each action's region read as its action's AP
    is (an action the formula asks for is done inside its region, so the region is asserted
    and entered the tube deep; one it forbids keeps the region's own reading), and each
    station's region asserted unless the formula forbids it (a sortie lands inside a
    station, not on a cell that only touches it).

    >>> from types import SimpleNamespace as S
    >>> action_polarity(S(actions=[S(name="p", at="v")]), {"p": 1})
    {'p': 1, 'v': 1}
    """
    out = dict(polarity)
    for action in ws.actions:
        sign = polarity.get(action.name)
        if sign == 1 and out.get(action.at, 1) == 1:
            out[action.at] = 1
    for station in getattr(ws, "stations", ()):
        if out.get(station.region, 1) == 1:
            out[station.region] = 1
    return out


def _shallow_actions(ws: Workspace, sorties: list[Sortie], tube: float) -> tuple[str, ...]:
    """The regions of actions performed at a hover point that is not ``tube`` deep inside
    them (a hover a drift of the tube would take out of its region)."""
    if tube <= 0:
        return ()
    from ltlplan.geometry.labels import shrunk_shape

    regions = {r.name: r for r in ws.regions}
    out = set()
    for s in sorties:
        for k, action in s.actions:
            deep = shrunk_shape(regions[action.at], tube)
            w = s.waypoints[k]
            if deep.geometry.is_empty or not deep.contains(np.array([[w.x, w.y]])).all():
                out.add(action.at)
    return tuple(sorted(out))


def verify_sorties(ws: Workspace, formula, sorties: list[Sortie], required: float,
                   exempt: frozenset[str], relaxed: bool = False, tube: float = 0.0,
                   polarity: dict[str, int] | None = None) -> Verification:
    """Return the :class:`Verification` of the sorties as flown: the word of the prefix's
    sorties then the cycle's forever (a plan that ends landed repeats its landing's letter),
    and the clearance of every leg; ``relaxed``: with physical radii. With a ``tube`` and the
    formula's ``polarity`` the word is the robust one, as :func:`~ltlplan.paths.verify.
    verify_lasso` reads a plan's: asserted regions read the tube deep, each entered that
    deep, and every hover point the tube deep inside its action's region."""
    from dataclasses import replace

    from ltlplan.geometry import tube_regions
    from ltlplan.paths.verify import margin_entries, region_depths, shallow_regions

    polarity = dict(polarity or {})
    read = ws if tube <= 0 else replace(ws, regions=tube_regions(ws.regions, polarity, tube))
    prefix = [s for s in sorties if s.phase == "prefix"]
    cycle = [s for s in sorties if s.phase == "suffix"]
    pre = _letters(read, prefix, relaxed)
    cyc = _letters(read, cycle, relaxed) if cycle else pre[-1:]
    word = word_accepted(formula, pre, cyc, ws.aps)
    kept = tuple(o for o in ws.obstacles if o.name not in exempt)
    path = [(w.x, w.y) for s in sorties for w in s.waypoints]
    loop = [(w.x, w.y) for s in cycle for w in s.waypoints] or path[-1:]
    shallow = tuple(sorted({*shallow_regions(ws, path[0], path[1:len(path) - len(loop)],
                                             loop, (pre, cyc), polarity, tube),
                            *_shallow_actions(ws, sorties, tube)}))
    clear = path_clearance(replace(ws, obstacles=kept) if exempt else ws, path)
    name, leg = ((clear.physical_obstacle, clear.physical_leg) if relaxed
                 else (clear.obstacle, clear.leg))
    lines = {o.name for o in ws.obstacles if o.is_line}
    return Verification(word=word, clearance=clear.value, physical_clearance=clear.physical,
                        nearest=name, leg=leg, required=required,
                        letters=(tuple(pre), tuple(cyc)), path=tuple(path),
                        margins=tuple(margin_entries(ws, path)), relaxed=relaxed,
                        nearest_is_line=name in lines, tube=float(tube),
                        aps=region_depths(ws, path, polarity), shallow=shallow)


def _station_distances(grid: GridTS, swap_s: np.ndarray, hazards=frozenset({OBS})
                       ) -> np.ndarray:
    """Metres from the nearest station (a cell with a ``swap_s``) to every cell, by the
    grid's moves over the cells no AP of ``hazards`` labels (with none: a lower bound on
    any sortie's way there)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    free = np.array([not (s & hazards) for s in grid.label_sets])[grid.label_ids]
    cells = np.arange(grid.num_cells)
    i, j = cells % grid.nx, cells // grid.nx
    rows, cols, vals = [], [], []
    for di, dj, w in grid.moves[1:]:
        ok = (0 <= i + di) & (i + di < grid.nx) & (0 <= j + dj) & (j + dj < grid.ny)
        src = cells[ok]
        dst = src + dj * grid.nx + di
        keep = free[src] & free[dst]
        rows.append(src[keep])
        cols.append(dst[keep])
        vals.append(np.full(int(keep.sum()), w))
    m = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(grid.num_cells, grid.num_cells))
    stations = np.flatnonzero(~np.isnan(swap_s))
    return dijkstra(m, indices=stations, min_only=True)


def _near_cells(grid: GridTS, geometry) -> np.ndarray:
    """A bool per cell: its square may meet ``geometry`` (its centre within half a
    diagonal of it), so every labelling of the region holds at no other cell."""
    import shapely

    out = np.zeros(grid.num_cells, dtype=bool)
    near = shapely.buffer(geometry, grid.resolution * np.sqrt(0.5) * (1 + 1e-9))
    if near.is_empty:
        return out
    x0, y0, x1, y1 = near.bounds  # only the cells of its box are tested
    i = np.arange(max(0, int((x0 - grid.xmin) / grid.resolution)),
                  min(grid.nx, int((x1 - grid.xmin) / grid.resolution) + 1))
    j = np.arange(max(0, int((y0 - grid.ymin) / grid.resolution)),
                  min(grid.ny, int((y1 - grid.ymin) / grid.resolution) + 1))
    cells = (j[:, None] * grid.nx + i[None, :]).ravel()
    if len(cells):
        xy = grid.centers(cells)
        out[cells] = shapely.contains_xy(near, xy[:, 0], xy[:, 1])
    return out


def battery_reason(ws: Workspace, grid: GridTS, swap_s: np.ndarray, formula_aps,
                   proof: bool = False) -> str | None:
    """Say why no plan of sorties exists: the action or region of the formula that no
    battery reaches and comes back from (its energy and the sortie's), else that the
    formula's tasks do not fit in sorties between the stations. With ``proof`` the
    distances are over every cell (a lower bound on any sortie's) and the answer is None
    unless some such action or region proves that no plan exists (a finite need above
    the usable energy), so that the search need not run. ``swap_s`` is the swap time per
    cell of ``grid`` (NaN off a station)."""
    battery, power = ws.battery, ws.power
    metres = _station_distances(grid, swap_s, frozenset() if proof else frozenset({OBS}))
    per_metre = power.move_wh(1.0, ws.vehicle.v_cruise)
    targets = [(a.name, a.at, a.hover) for a in ws.actions if a.name in formula_aps]
    acted = {a.at for a in ws.actions if a.name in formula_aps}
    targets += [(r.name, r.name, 0.0) for r in ws.regions
                if r.name in formula_aps and r.name not in acted]
    shapes = {r.name: r.shape.geometry for r in ws.regions}
    worst = None
    for name, region, hover in targets:
        holds = (_near_cells(grid, shapes[region]) if proof
                 else np.array([region in s for s in grid.label_sets])[grid.label_ids])
        need_cells = 2 * metres[holds] * per_metre + power.hover_wh(hover)
        need = float(need_cells.min()) if need_cells.size else np.inf
        if need > battery.usable_wh and (worst is None or need > worst[1]):
            away = float(metres[holds].min()) if holds.any() else np.inf
            worst = (name, need, away, hover)
    usable = (f"a sortie may use {battery.usable_wh:.1f} Wh (vehicle.battery.energy_wh "
              f"{battery.energy_wh:g} less the {battery.reserve:.0%} reserve)")
    if proof and (worst is None or not np.isfinite(worst[1])):
        return None
    if worst is None:
        return ("no plan of sorties between the stations satisfies the formula within the "
                f"battery: {usable}; add a station or a larger pack")
    name, need, away, hover = worst
    if not np.isfinite(need):
        return f"{name} cannot be reached from any station; {usable}"
    what = "the flight there and back" + (f" and its {hover:g} s hover" if hover else "")
    return (f"no battery can fly {name}: the nearest station is {away:.0f} m away, so "
            f"{what} needs {need:.1f} Wh, and {usable}")


UNITS = {"length": "m", "time": "s", "energy": "Wh"}


@dataclass(frozen=True)
class InspectionAttempt(Attempt):
    """An :class:`~ltlplan.planning.attempt.Attempt` of an inspection: also its graph, its
    run (of sorties, with a battery) and the sorties, and, when no run exists within the
    battery though one does without it, why (:func:`battery_reason`)."""

    graph: InspectionGraph | None = None
    run: SortieLasso | None = None
    sorties: tuple[Sortie, ...] = ()
    objective: str = "time"

    @property
    def verified(self) -> bool:
        """A plan blocked by the battery (its run the one without) is never a plan."""
        return self.blocked is None and super().verified

    @property
    def hopeful(self) -> bool:
        """Blocked by the battery where the plan without one verifies, or where no
        battery can fly a task at all: the geometry is not what stands in the way, so a
        finer grid is not tried for it."""
        if self.blocked is not None:
            return self.verification is not None and not self.verification.ok
        return super().hopeful

    def feasible_reason(self) -> str:
        n, kind = len(self.sorties), self.objective
        value = f"{kind} {self.run.cost:.4g} {UNITS[kind]}"
        if self.graph is not None and self.sorties and self.sorties[0].reserve_left_wh is not None:
            return (f"an accepting lasso of {n} sortie{'s' * (n != 1)} exists within the "
                    f"battery, obstacles labelled by their safety radii ({value})")
        return ("an accepting lasso exists with the actions, obstacles labelled by their "
                f"safety radii ({value})")


def _lasso_of(graph: InspectionGraph, run: SortieLasso, relaxed: bool) -> Lasso:
    """The plain lasso of a run (product states; costs in metres, as JSON ``cost`` reads)."""
    metres = [float(graph.metres[[s.via for s in part[1:] if s.via >= 0]].sum())
              for part in (run.prefix, run.cycle)]
    pre = [s.state for s in run.prefix]
    cyc = [s.state for s in run.cycle[:-1]] if run.cycle else pre[-1:]
    prefix = tuple(pre) if run.cycle else tuple(pre[:-1])
    if relaxed:
        return MarginLasso(prefix, tuple(cyc), metres[0], metres[1], float(run.alpha),
                           run.prefix_margin, run.cycle_margin)
    return Lasso(prefix, tuple(cyc), metres[0], metres[1], float(run.alpha))


def _run(mission, graph: InspectionGraph, margin: np.ndarray | None) -> SortieLasso | None:
    """The optimal run of the graph: of sorties with a battery, else a plain lasso (by the
    lexicographic search when ``margin`` cells are given)."""
    ws = mission.bare
    if ws.battery is not None:
        if margin is not None:
            graph = with_margin(graph, margin)
        return search_sorties(graph, ws.battery.budget, mission.alpha)
    grid, product = graph.product.grid, _min_weight_edges(graph)
    if margin is None:
        lasso, _, _ = find_lasso("csr", grid, mission.automaton, mission.alpha,
                                 product=product)
        return None if lasso is None else _steps_of(graph, lasso)
    lasso, _, _ = find_lasso("lexicographic", grid, mission.automaton, mission.alpha,
                             product=product, margin=margin)
    if lasso is None:
        return None
    # the lexicographic search weighs margins by the objective's weights: metres again
    scale = 1.0 if graph.objective == "length" else ws.vehicle.v_cruise
    if graph.objective == "energy":
        scale = 1.0 / ws.power.move_wh(1.0, ws.vehicle.v_cruise)
    steps = _steps_of(graph, lasso)
    from dataclasses import replace
    return replace(steps, prefix_margin=lasso.prefix_margin * scale,
                   cycle_margin=lasso.suffix_margin * scale)


def _lasso_waypoints(sorties: list[Sortie]) -> tuple[Waypoint, ...]:
    """The sorties' waypoints in turn as a lasso's: a plan that ends landed stays there,
    its last point the cycle (a hover)."""
    wps = [w for s in sorties for w in s.waypoints]
    if all(w.phase == "prefix" for w in wps):
        wps[-1] = replace(wps[-1], phase="suffix")
    return tuple(wps)


def objective_value(ws: Workspace, grid: GridTS, automaton, alpha: float, objective: str,
                    margin: np.ndarray | None = None) -> tuple[float, float] | None:
    """Return (margin length, objective value) of the optimal run of ``grid`` x
    ``automaton`` with the workspace's actions (in sorties, with its battery), or None; with
    ``margin`` cells the margin length is minimised first (soft tasks compare these pairs)."""
    from types import SimpleNamespace

    graph = graph_of(ws, build_product(grid, automaton), objective)
    run = _run(SimpleNamespace(bare=ws, alpha=alpha, automaton=automaton), graph, margin)
    return None if run is None else (float(run.margin_length), float(run.cost))


def inspection_search(objective: str):
    """Return the search of an inspection attempt by ``objective``, as
    :attr:`~ltlplan.planning.attempt.Mission.search` takes it: the grid, the product with
    the actions, its optimal run (:func:`_run`; with physical radii, the least margin length
    first), the sorties and their verification against the bare site (the robust word of
    the mission's tube and polarity)."""

    def search(mission, planned: Workspace, grid_of, relaxed: bool, progress,
               tubed: Workspace | None = None) -> InspectionAttempt:
        grid, margin, what = attempt_grid(mission, planned, grid_of, relaxed, progress)
        progress("search" + what)
        aps = set(spot_tool.formula_aps(mission.formula))
        if mission.bare.battery is not None:
            proof = battery_reason(mission.bare, grid, station_swaps(mission.bare, grid), aps,
                                   proof=True)
            if proof is not None:  # no sortie can do a task: no product, no search
                return InspectionAttempt(grid, None, None, SearchStats(0, 0, 0),
                                         blocked=proof, objective=objective)
        product = build_product(grid, mission.automaton)
        graph = graph_of(mission.bare, product, objective)
        stats = SearchStats(graph.n, int(np.asarray(product.buchi.accepting).sum()), 0)
        base: dict = {"graph": graph, "objective": objective}
        run = _run(mission, graph, margin)
        if run is None and mission.bare.battery is not None:
            # the site's plan without the battery: its path tells the refinement whether
            # the geometry is what stands in the way, and if not the battery is named
            run = _run(replace(mission, bare=replace(mission.bare, battery=None)), graph, margin)
            if run is not None:
                base["blocked"] = battery_reason(mission.bare, grid, graph.swap_s, aps)
        if run is None:
            return InspectionAttempt(grid, product, None, stats, **base)
        progress("waypoints")
        sorties = sorties_of(mission.bare, planned, graph, run, relaxed, tubed)
        lasso = _lasso_of(graph, run, relaxed)
        q = mission.automaton.num_states
        progress("verification")
        tube = mission.inflate if mission.polarity is not None else 0.0
        verification = verify_sorties(mission.bare, mission.formula, sorties,
                                      mission.inflate, mission.targets, relaxed, tube,
                                      mission.polarity)
        return InspectionAttempt(
            grid, product, lasso, stats, _run_points(planned, grid, q, lasso.prefix, relaxed),
            _run_points(planned, grid, q, lasso.suffix, relaxed),
            _lasso_waypoints(sorties), verification, run=run,
            sorties=tuple(sorties), **base)

    return search


def result_fields(ws: Workspace, chosen, classification: str) -> dict:
    """Return the :class:`~ltlplan.planning.result.PlanResult` fields an inspection adds to
    the plan of its ``chosen`` attempt: the objective's value, metres, seconds (flight,
    hovers and swaps), Wh and the sorties (with a battery), and its product's size."""
    from ltlplan.planning.result import INFEASIBLE

    kind = chosen.objective if isinstance(chosen, InspectionAttempt) else ws.objective_kind
    graph = getattr(chosen, "graph", None)
    out = {"objective": {"kind": kind, "value": None, "unit": UNITS[kind]}}
    if graph is not None:
        out["product"] = {"states": graph.n, "edges": len(graph.dst)}
    run = getattr(chosen, "run", None)
    if run is None or classification == INFEASIBLE:
        return out
    q = graph.product.num_q
    sorties = chosen.sorties
    swaps = sum(graph.swap_s[s.state // q] for s in (*run.prefix, *run.cycle) if s.via == SWAP)
    out["objective"]["value"] = float(run.cost)
    return {**out, "length_m": float(sum(s.metres for s in sorties)),
            "time_s": float(sum(s.time_s for s in sorties) + swaps),
            "energy_wh": None if ws.power is None else float(sum(s.energy_wh
                                                                 for s in sorties)),
            "sortie_plan": tuple(sorties) if _one_file_each(ws, sorties) else ()}


def _one_file_each(ws: Workspace, sorties) -> bool:
    """Whether the plan is written one mission file per sortie: with a battery, or with
    actions and no cycle flown forever (one flight that ends where it stops: a plain
    mission file has no command for an action)."""
    return ws.battery is not None or (bool(ws.actions)
                                      and all(s.phase == "prefix" for s in sorties))

"""Replanning in flight: the plan from where the vehicle is, on what it knows now.

A flight that learns of an obstacle (or is stuck) replans from its current cell and from every
automaton state the word flown so far can have reached (the automaton is nondeterministic,
and the flown word is not the planned one), on the same product it was planned on: the grid
keeps its labels, only the cells the new obstacles touch are relabelled, and a plan's own
attempt step (:mod:`ltlplan.planning.attempt`) runs from one extra automaton state whose
edges are those of every state reached (``Automaton.resumed``): with safety radii by the compiled
implicit search (:mod:`ltlplan.synth.implicit`), with physical radii margin length first,
then cost, as a plan is. Its lasso is verified, like every plan, against the site in
continuous space, from the vehicle's position, by the resumed automaton: the word flown so
far followed by the new path's word is accepted.

Goals already visited stay visited: the automaton states carry them.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ltlplan import robustness
from ltlplan.geometry import labels_at
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.verify import Verification
from ltlplan.paths.waypoints import Waypoint
from ltlplan.planning.attempt import GridOf, Mission, attempt, targets_of
from ltlplan.planning.result import FEASIBLE, INFEASIBLE, POSSIBLY_FEASIBLE, PlanResult
from ltlplan.spec.automaton import Automaton, buchi
from ltlplan.transys.grid import GridTS, build_grid, cell_of
from ltlplan.workspace import Workspace

__all__ = ["Replan", "ReplanSite", "replan", "replan_site"]

Letter = Sequence[str]


@dataclass(frozen=True)
class ReplanSite:
    """What every replan of one flight shares: the site as planned (its known obstacles),
    the formula, its automaton and polarity, the inflation, and the first plan's grids (by
    ``relaxed``), whose labels a replan keeps outside the new obstacles' cells."""

    bare: Workspace
    formula: object
    automaton: Automaton
    polarity: dict[str, int]
    alpha: float
    inflate: float
    resolution: float
    grids: dict = field(default_factory=dict, compare=False)


def replan_site(ws: Workspace, result: PlanResult, noise_scale: float = 1.0) -> ReplanSite:
    """Return the :class:`ReplanSite` of a plan ``result`` of ``ws``."""
    formula = result.spec.formula if result.spec is not None else result.formula
    grid = result.grid_ts
    resolution = grid.resolution if grid is not None else ws.resolution
    grids = {bool(grid.relaxed): grid} if grid is not None else {}
    return ReplanSite(ws, formula, buchi(formula), spot_tool.polarities(formula),
                      float(result.alpha), robustness.inflation(ws, noise_scale),
                      float(resolution), grids)


@dataclass(frozen=True)
class Replan:
    """A replan's outcome: its class, the waypoints from the vehicle's position (prefix and
    suffix, as a plan's), the cost, and the resumed automaton its path is verified against
    (``formula``, what :func:`ltlplan.paths.follow.tracked_path` reads)."""

    classification: str
    reason: str
    waypoints: tuple[Waypoint, ...] = ()
    relaxed: bool = False
    cost: float | None = None
    formula: Automaton | None = None
    verification: Verification | None = None
    timings: dict = field(default_factory=dict)
    spec: None = None
    #: metres of the path inside safety margins, as the search counts them (0 unless relaxed)
    margin_length: float = 0.0

    @property
    def path(self) -> LassoPath:
        """The replan's path value: its waypoints, from where the vehicle was (no start)."""
        return LassoPath.of(self.waypoints)


def _grid(site: ReplanSite, planned: Workspace, relaxed: bool, new) -> GridTS:
    """The grid of ``planned``: the first plan's grid with only the cells of the obstacles
    ``new`` (names) relabelled, when it has one of this resolution, else built whole."""
    old = site.grids.get(relaxed)
    if (old is None or old.resolution != planned.resolution or planned.labels == "center"
            or planned.regions != site.bare.regions):  # moved targets: every label anew
        return build_grid(planned, relaxed, site.polarity)
    added = tuple(o for o in planned.obstacles if o.name in new)
    if not added:
        return replace(old, start=cell_of(planned, *planned.start[:2]))
    only = replace(planned, obstacles=added, regions=())
    extra = build_grid(only, relaxed, site.polarity)
    touched = np.flatnonzero(extra.label_ids != 0)
    pairs = np.stack([old.label_ids[touched], extra.label_ids[touched]], 1)
    uniq, inverse = np.unique(pairs, axis=0, return_inverse=True)
    sets = list(old.label_sets)
    index = {s: i for i, s in enumerate(sets)}
    ids = old.label_ids.copy()
    for row, (a, b) in enumerate(uniq.tolist()):
        merged = old.label_sets[a] | extra.label_sets[b]
        if merged not in index:
            index[merged] = len(sets)
            sets.append(merged)
        ids[touched[inverse.ravel() == row]] = index[merged]
    return replace(old, label_ids=ids, label_sets=tuple(sets), start=extra.start)


def _with_start_letter(grid: GridTS, letter: frozenset[str]) -> GridTS:
    """The grid whose start cell reads ``letter``, the labels at the vehicle's position: the
    run starts there, not anywhere in the cell (the verification reads the real path)."""
    sets = list(grid.label_sets)
    if letter not in sets:
        sets.append(letter)
    ids = grid.label_ids.copy()
    ids[grid.start] = sets.index(letter)
    return replace(grid, label_ids=ids, label_sets=tuple(sets))


def _grids(site: ReplanSite, ws: Workspace, planned: Workspace, new) -> GridOf:
    """Return the grids of ``planned`` by radii, each built once and only when asked for,
    its start cell reading the labels at the vehicle's position (``ws.start``)."""
    built: dict[bool, GridTS] = {}

    def grid_of(relaxed: bool) -> GridTS:
        if relaxed not in built:
            letter = labels_at(ws.obstacles, ws.regions, np.array([ws.start[:2]]), relaxed)[0]
            built[relaxed] = _with_start_letter(_grid(site, planned, relaxed, new),
                                                frozenset(letter))
        return built[relaxed]

    return grid_of


def replan(site: ReplanSite, obstacles: Sequence, pose, letters: Sequence[Letter],
           new: Sequence[str] = (), relaxed_only: bool = False,
           regions: Sequence | None = None) -> Replan:
    """Return the plan from ``pose`` (x, y, theta) on the site with ``obstacles`` (those known
    now, ``new`` naming the ones the first plan did not know), after the flown ``letters``:
    feasible (safety radii and the inflation kept), else possibly feasible (physical radii),
    else infeasible (no plan remains). ``relaxed_only`` skips the safety-radius search (a
    flight already relaxed). ``regions`` replace the site's (a moving target where the
    vehicle will meet it).
    """
    t0 = time.perf_counter()
    ws = replace(site.bare, obstacles=tuple(obstacles), resolution=site.resolution,
                 start=tuple(float(v) for v in pose),
                 regions=site.bare.regions if regions is None else tuple(regions))
    states = site.automaton.flown_states(letters)
    if not states:
        return Replan(INFEASIBLE, "the word flown so far has no accepting continuation")
    aut = site.automaton.resumed(states)
    targets = targets_of(ws.obstacles, site.polarity)
    mission = Mission(ws, aut, aut, site.alpha, site.inflate, targets)
    planned = robustness.inflated(ws, site.inflate, keep=targets)
    grid_of = _grids(site, ws, planned, frozenset(new))
    modes = [True] if relaxed_only else [False, True]
    if not any(o.relaxable and o.radius < o.safety_radius for o in ws.obstacles):
        modes = [m for m in modes if not m]
    for relaxed in modes:
        # in flight the kernels are loaded: the compiled search, whatever the size
        found = attempt(mission, planned, grid_of, relaxed, backend="implicit")
        if found.verified:
            ver = found.verification
            return Replan(POSSIBLY_FEASIBLE if relaxed else FEASIBLE,
                          f"replanned ({ver.message()})", found.waypoints, relaxed,
                          float(found.lasso.cost), aut, ver,
                          {"total": time.perf_counter() - t0},
                          margin_length=found.margin_length)
    return Replan(INFEASIBLE, "no plan remains from here on what is known now",
                  formula=aut, timings={"total": time.perf_counter() - t0})

"""The library's entry points: :func:`check` and :func:`plan` (``simulate`` lives in
:mod:`ltlplan.sim`). Each takes a workspace and a formula and returns a plain result."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order

from ltlplan.exceptions import InputError
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.waypoints import Waypoint, run_waypoints
from ltlplan.spec.formula import Spec, needed_regions, obstacle_warnings, resolve_spec
from ltlplan.synth.lasso import Lasso, optimal_lasso
from ltlplan.transys.grid import GridTS, build_grid
from ltlplan.transys.product import Product, build_product
from ltlplan.workspace import Workspace, as_workspace

FEASIBLE = "feasible"
POSSIBLY_FEASIBLE = "possibly_feasible"
INFEASIBLE = "infeasible"


@dataclass(frozen=True)
class RunPoint:
    """One state of a planned run: a cell centre and every AP true there."""

    x: float
    y: float
    labels: tuple[str, ...]

    def to_dict(self) -> dict:
        return {"x": self.x, "y": self.y, "labels": list(self.labels)}


@dataclass(frozen=True)
class PlanResult:
    """The outcome of :func:`plan`; ``to_dict`` is the ``plan --json`` object.

    ``relaxed`` is True for a possibly feasible plan: it was found, and its labels computed,
    with the obstacles' physical radii.
    """

    classification: str
    reason: str
    warnings: tuple[str, ...]
    formula: str
    alpha: float
    relaxed: bool
    prefix_cost: float | None
    suffix_cost: float | None
    prefix: tuple[RunPoint, ...]
    suffix: tuple[RunPoint, ...]
    waypoints: tuple[Waypoint, ...]
    automaton: dict
    product: dict
    grid: dict
    timings: dict
    aps: tuple[str, ...] = ()
    lasso: Lasso | None = field(default=None, repr=False, compare=False)
    product_graph: Product | None = field(default=None, repr=False, compare=False)
    workspace: Workspace | None = field(default=None, repr=False, compare=False)
    spec: Spec | None = field(default=None, repr=False, compare=False)

    @property
    def feasible(self) -> bool:
        return self.classification == FEASIBLE

    @property
    def cost(self) -> float | None:
        if self.prefix_cost is None or self.suffix_cost is None:
            return None
        return self.prefix_cost + self.alpha * self.suffix_cost

    def to_dict(self) -> dict:
        return {
            "classification": self.classification,
            "feasible": self.feasible,
            "reason": self.reason,
            "warnings": list(self.warnings),
            "cost": self.cost,
            "prefix_cost": self.prefix_cost,
            "suffix_cost": self.suffix_cost,
            "alpha": self.alpha,
            "formula": self.formula,
            "relaxed": self.relaxed,
            "prefix": [p.to_dict() for p in self.prefix],
            "suffix": [p.to_dict() for p in self.suffix],
            "waypoints": [w.to_dict() for w in self.waypoints],
            "automaton": self.automaton,
            "product": self.product,
            "grid": self.grid,
            "timings": self.timings,
        }


@dataclass(frozen=True)
class CheckResult:
    """The outcome of :func:`check`; ``to_dict`` is the ``check --json`` object."""

    classification: str
    reason: str
    warnings: tuple[str, ...]
    discrete: dict

    def to_dict(self) -> dict:
        return {
            "classification": self.classification,
            "reason": self.reason,
            "warnings": list(self.warnings),
            "discrete": self.discrete,
        }


def _run_points(product: Product, states) -> tuple[RunPoint, ...]:
    grid = product.grid
    cells = np.asarray(states, dtype=np.int64) // product.num_q
    centers = grid.centers(cells)
    return tuple(
        RunPoint(float(x), float(y), tuple(sorted(grid.labels(c))))
        for (x, y), c in zip(centers, cells)
    )


def _start_cell_problem(ws: Workspace, grid: GridTS) -> str | None:
    """Say so when the start pose is safe but its cell's centre is inside a safety radius."""
    labels = grid.labels(grid.start)
    hit = sorted(o.name for o in ws.obstacles if o.name in labels)
    if not hit:
        return None
    cx, cy = grid.centers([grid.start])[0]
    return (f"{ws.path}: start: the start cell's centre ({cx:g}, {cy:g}) lies within the "
            f"safety radius of {', '.join(hit)}; a finer grid.resolution (or moving the "
            "start) helps")


def _free_component(grid: GridTS, free: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Return a mask of the free cells reachable from ``seeds`` through free cells."""
    rows, cols = [], []
    on = free.reshape(grid.ny, grid.nx)
    for di, dj, _ in grid.moves[1:]:
        src = on[max(0, -dj): grid.ny - max(0, dj), max(0, -di): grid.nx - max(0, di)]
        dst = on[max(0, dj): grid.ny - max(0, -dj), max(0, di): grid.nx - max(0, -di)]
        jj, ii = np.nonzero(src & dst)
        cells = (jj + max(0, -dj)) * grid.nx + (ii + max(0, -di))
        rows.append(cells)
        cols.append(cells + dj * grid.nx + di)
    n = grid.num_cells
    super_source = n
    seeds = seeds[free[seeds]]
    row = np.concatenate(rows + [np.full(len(seeds), super_source)])
    col = np.concatenate(cols + [seeds])
    adj = csr_matrix((np.ones(len(row)), (row, col)), shape=(n + 1, n + 1))
    order = breadth_first_order(adj, super_source, directed=True, return_predecessors=False)
    mask = np.zeros(n + 1, dtype=bool)
    mask[order] = True
    return mask[:n]


def _infeasible_reason(ws: Workspace, spec: Spec, grid: GridTS, warned: bool,
                       buchi=None) -> str:
    if not spot_tool.is_satisfiable(spec.formula):
        return "the formula is unsatisfiable: Spot proves that no behaviour satisfies it"
    if not warned:
        needed = needed_regions(spec, ws)
        cell_labels = np.array([grid.label_sets[k] for k in range(len(grid.label_sets))])
        free_set = np.array(["obs" not in s for s in cell_labels], dtype=bool)
        free = free_set[grid.label_ids]
        reach = _free_component(grid, free, np.array([grid.start]))
        for name in needed:
            has = np.array([name in s for s in cell_labels], dtype=bool)[grid.label_ids]
            if not (has & free).any():
                inside = sorted({o.name for o in ws.obstacles
                                 for s in cell_labels if name in s and o.name in s})
                return (f"region '{name}', which the formula needs, lies entirely within the "
                        f"radius of {', '.join(inside) or 'the obstacles'}")
            if not (has & reach).any():
                region_part = _free_component(grid, free, np.flatnonzero(has & free))
                part = region_part if region_part.sum() < reach.sum() else reach
                border = _border_obstacles(grid, part, {o.name for o in ws.obstacles})
                who = "the region" if part is region_part else "the start"
                return (f"region '{name}', which the formula needs, is unreachable from the "
                        f"start: {who} is enclosed by {', '.join(border) or 'the bounds'}")
    blockers = _blocking_obstacles(ws, buchi) if buchi is not None else []
    if blockers:
        return ("no run on this grid satisfies the formula: the regions it needs are "
                "reachable, but not in the order it demands; without "
                f"{' or '.join(blockers)} it could be done")
    return ("no run on this grid satisfies the formula: the regions it needs are reachable, "
            "but not in the order or as often as it demands")


# blame analysis re-plans once per obstacle: only where that stays cheap
_BLAME_BUDGET = 4_000_000


def _blocking_obstacles(ws: Workspace, buchi) -> list[str]:
    """Return the obstacles whose removal alone (physical radii) admits an accepting lasso."""
    nx, ny = ws.shape
    if not ws.obstacles or len(ws.obstacles) * nx * ny > _BLAME_BUDGET:
        return []
    found = []
    for ob in ws.obstacles:
        rest = tuple(o for o in ws.obstacles if o is not ob)
        trial = dataclasses.replace(ws, obstacles=rest)
        lasso, _ = optimal_lasso(build_product(build_grid(trial, relaxed=True), buchi))
        if lasso is not None:
            found.append(ob.name)
    return found


def _border_obstacles(grid: GridTS, part: np.ndarray, obstacles: set[str]) -> list[str]:
    on = part.reshape(grid.ny, grid.nx)
    grown = on.copy()
    grown[1:, :] |= on[:-1, :]
    grown[:-1, :] |= on[1:, :]
    grown[:, 1:] |= on[:, :-1]
    grown[:, :-1] |= on[:, 1:]
    ring = np.flatnonzero((grown & ~on).ravel())
    names = set()
    for lid in np.unique(grid.label_ids[ring]):
        names |= {ap for ap in grid.label_sets[lid] if ap != "obs"}
    return sorted(names & obstacles)


def plan(
    workspace: Workspace | str | Path,
    formula: str | None = None,
    spec_file: str | Path | None = None,
    alpha: float = 1.0,
) -> PlanResult:
    """Return the optimal plan of a workspace for a formula (see :class:`PlanResult`).

    The formula is ``formula``, else the one in ``spec_file``, else the workspace's ``spec``.

    >>> r = plan("workspaces/paper_fig1.yaml")  # doctest: +SKIP
    >>> r.classification, round(r.cost, 2)  # doctest: +SKIP
    ('feasible', 10.49)
    """
    t0 = time.perf_counter()
    ws = as_workspace(workspace)
    if not (alpha >= 0 and np.isfinite(alpha)):
        raise InputError(f"--alpha: must be a finite number >= 0, got {alpha}")
    spec = resolve_spec(ws, formula, spec_file)
    warnings = obstacle_warnings(spec, ws)
    t1 = time.perf_counter()
    buchi = spot_tool.translate(spec.formula)
    t_translate = time.perf_counter() - t1

    grid = build_grid(ws)
    start_problem = _start_cell_problem(ws, grid)
    t2 = time.perf_counter()
    product = build_product(grid, buchi)
    lasso, stats = optimal_lasso(product, alpha)
    if start_problem is not None:
        # a grid artefact, not a property of the site: never report it as (possibly) infeasible
        if lasso is None:
            raise InputError(start_problem)
        warnings.append(start_problem)
    classification, relaxed = FEASIBLE, False
    safe_grid = grid
    relaxed_grid = None
    if lasso is None and any(o.relaxable and o.radius < o.safety_radius for o in ws.obstacles):
        relaxed_grid = build_grid(ws, relaxed=True)
        relaxed_product = build_product(relaxed_grid, buchi)
        relaxed_lasso, relaxed_stats = optimal_lasso(relaxed_product, alpha)
        if relaxed_lasso is not None:
            classification, relaxed = POSSIBLY_FEASIBLE, True
            grid, product, lasso, stats = relaxed_grid, relaxed_product, relaxed_lasso, relaxed_stats
    if lasso is None:
        classification = INFEASIBLE
    t_search = time.perf_counter() - t2

    prefix = suffix = ()
    waypoints: list[Waypoint] = []
    if lasso is not None:
        prefix = _run_points(product, lasso.prefix)
        suffix = _run_points(product, lasso.suffix)
        waypoints = run_waypoints(
            ws, [(p.x, p.y, p.labels) for p in prefix], [(p.x, p.y, p.labels) for p in suffix],
            relaxed,
        )
    if classification == FEASIBLE:
        reason = (f"an accepting lasso exists with obstacles labelled by their safety radii "
                  f"(cost {lasso.cost:.4g})")
    elif classification == POSSIBLY_FEASIBLE:
        cells = np.asarray(lasso.prefix + lasso.suffix) // product.num_q
        entered = sorted({o.name for c in set(cells.tolist())
                          for o in ws.obstacles if o.name in safe_grid.labels(c)})
        reason = ("no accepting run keeps every safety radius; one exists with the physical "
                  f"radii, entering the safety margin of {', '.join(entered)}")
    else:
        reason = _infeasible_reason(ws, spec, relaxed_grid if relaxed_grid is not None
                                    else build_grid(ws, relaxed=True),
                                    bool(warnings), buchi)
    return PlanResult(
        classification=classification,
        reason=reason,
        warnings=tuple(warnings),
        formula=str(spec.formula),
        alpha=float(alpha),
        relaxed=relaxed,
        prefix_cost=None if lasso is None else lasso.prefix_cost,
        suffix_cost=None if lasso is None else lasso.suffix_cost,
        prefix=prefix,
        suffix=suffix,
        waypoints=tuple(waypoints),
        automaton={"states": buchi.num_states, "edges": len(buchi.edges),
                   "accepting": int(sum(buchi.accepting))},
        product={"states": stats.reachable_states, "edges": int(product.matrix.nnz),
                 "accepting_candidates": stats.accepting_candidates,
                 "cycle_searches": stats.cycle_searches},
        grid={"nx": grid.nx, "ny": grid.ny, "cells": grid.num_cells,
              "resolution": grid.resolution, "connectivity": len(grid.moves) - 1},
        timings={"translate": t_translate, "search": t_search,
                 "total": time.perf_counter() - t0},
        aps=tuple(ws.aps),
        lasso=lasso,
        product_graph=product,
        workspace=ws,
        spec=spec,
    )


def check(
    workspace: Workspace | str | Path,
    formula: str | None = None,
    spec_file: str | Path | None = None,
) -> CheckResult:
    """Return whether the mission can be done on the site, and why (see :class:`CheckResult`).

    >>> check("workspaces/paper_fig1.yaml").classification  # doctest: +SKIP
    'feasible'
    """
    result = plan(workspace, formula, spec_file)
    return CheckResult(
        classification=result.classification,
        reason=result.reason,
        warnings=result.warnings,
        discrete={
            "formula": result.formula,
            "automaton": result.automaton,
            "product": result.product,
            "grid": result.grid,
            "cost": result.cost,
            "relaxed": result.relaxed,
            "timings": result.timings,
        },
    )

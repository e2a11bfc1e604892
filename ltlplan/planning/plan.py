"""The library's entry points :func:`plan` and :func:`check`: a workspace and a formula in,
a plain result out (see :mod:`ltlplan.planning.result`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ltlplan.exceptions import InputError
from ltlplan.paths.waypoints import Waypoint, run_waypoints
from ltlplan.planning.diagnosis import (
    infeasible_reason,
    possibly_feasible_reason,
    start_cell_problem,
)
from ltlplan.planning.resources import check_resources
from ltlplan.planning.result import (
    FEASIBLE,
    INFEASIBLE,
    POSSIBLY_FEASIBLE,
    CheckResult,
    PlanResult,
    RunPoint,
)
from ltlplan.spec.automaton import Automaton, buchi
from ltlplan.spec.formula import obstacle_warnings, resolve_spec
from ltlplan.synth.lasso import Lasso, SearchStats, optimal_lasso
from ltlplan.transys.grid import GridTS, build_grid
from ltlplan.transys.product import Product, build_product
from ltlplan.workspace import Workspace, as_workspace

Progress = Callable[[str], None]


def _silent(stage: str) -> None:
    pass


def _run_points(product: Product, states) -> tuple[RunPoint, ...]:
    grid = product.grid
    cells = product.cells(states)
    return tuple(RunPoint(float(x), float(y), tuple(sorted(grid.labels(c))))
                 for (x, y), c in zip(grid.centers(cells), cells))


def _search(ws: Workspace, automaton: Automaton, alpha: float, warnings: list[str],
            progress: Progress):
    """Return (classification, grid, product, lasso, stats, safe grid, relaxed grid or None):
    the plan with safety radii, else with physical radii (possibly feasible), else none."""
    progress("grid")
    grid = build_grid(ws)
    start_problem = start_cell_problem(ws, grid)
    progress("product")
    product = build_product(grid, automaton)
    progress("search")
    lasso, stats = optimal_lasso(product, alpha)
    if start_problem is not None:
        # a grid artefact, not a property of the site: never report it as (possibly) infeasible
        if lasso is None:
            raise InputError(start_problem)
        warnings.append(start_problem)
    if lasso is not None:
        return FEASIBLE, grid, product, lasso, stats, grid, None
    if not any(o.relaxable and o.radius < o.safety_radius for o in ws.obstacles):
        return INFEASIBLE, grid, product, None, stats, grid, None
    progress("grid, physical radii")
    relaxed_grid = build_grid(ws, relaxed=True)
    progress("product, physical radii")
    relaxed_product = build_product(relaxed_grid, automaton)
    progress("search, physical radii")
    relaxed_lasso, relaxed_stats = optimal_lasso(relaxed_product, alpha)
    if relaxed_lasso is None:
        return INFEASIBLE, grid, product, None, stats, grid, relaxed_grid
    return (POSSIBLY_FEASIBLE, relaxed_grid, relaxed_product, relaxed_lasso, relaxed_stats,
            grid, relaxed_grid)


def _waypoints(ws: Workspace, product: Product, lasso: Lasso | None, relaxed: bool):
    if lasso is None:
        return (), (), ()
    prefix, suffix = _run_points(product, lasso.prefix), _run_points(product, lasso.suffix)
    waypoints: list[Waypoint] = run_waypoints(
        ws, [(p.x, p.y, p.labels) for p in prefix], [(p.x, p.y, p.labels) for p in suffix],
        relaxed)
    return prefix, suffix, tuple(waypoints)


def _stats(automaton: Automaton, product: Product, stats: SearchStats, grid: GridTS) -> dict:
    return {
        "automaton": automaton.summary(),
        "product": {"states": stats.reachable_states, "edges": int(product.matrix.nnz),
                    "accepting_candidates": stats.accepting_candidates,
                    "cycle_searches": stats.cycle_searches},
        "grid": {"nx": grid.nx, "ny": grid.ny, "cells": grid.num_cells,
                 "resolution": grid.resolution, "connectivity": len(grid.moves) - 1},
    }


def plan(
    workspace: Workspace | str | Path,
    formula: str | None = None,
    spec_file: str | Path | None = None,
    alpha: float = 1.0,
    max_memory: int | None = None,
    progress: Progress | None = None,
) -> PlanResult:
    """Return the optimal plan of a workspace for a formula (see :class:`PlanResult`).

    The formula is ``formula``, else the one in ``spec_file``, else the workspace's ``spec``.
    A grid whose plan would need more than ``max_memory`` bytes (default: the memory
    available now) is refused before anything is allocated, naming a resolution that fits.
    ``progress(stage)`` is called as each stage starts (grid, product, search, waypoints).

    >>> r = plan("workspaces/paper_fig1.yaml")
    >>> r.classification, round(r.cost, 2)
    ('feasible', 8.76)
    """
    t0 = time.perf_counter()
    ws = as_workspace(workspace)
    if not (alpha >= 0 and np.isfinite(alpha)):
        raise InputError(f"--alpha: must be a finite number >= 0, got {alpha}")
    spec = resolve_spec(ws, formula, spec_file)
    warnings = obstacle_warnings(spec, ws)
    t1 = time.perf_counter()
    automaton = buchi(spec.formula)
    t_translate = time.perf_counter() - t1
    check_resources(ws, automaton.num_states, max_memory)
    t2 = time.perf_counter()
    progress = progress or _silent
    classification, grid, product, lasso, stats, safe_grid, relaxed_grid = _search(
        ws, automaton, alpha, warnings, progress)
    t_search = time.perf_counter() - t2
    relaxed = classification == POSSIBLY_FEASIBLE
    progress("waypoints")
    prefix, suffix, waypoints = _waypoints(ws, product, lasso, relaxed)
    if classification == FEASIBLE:
        reason = (f"an accepting lasso exists with obstacles labelled by their safety radii "
                  f"(cost {lasso.cost:.4g})")
    elif classification == POSSIBLY_FEASIBLE:
        reason = possibly_feasible_reason(ws, safe_grid, product, lasso)
    else:
        physical = relaxed_grid if relaxed_grid is not None else build_grid(ws, relaxed=True)
        reason = infeasible_reason(ws, spec, physical, bool(warnings), automaton)
    return PlanResult(
        classification=classification, reason=reason, warnings=tuple(warnings),
        formula=str(spec.formula), alpha=float(alpha), relaxed=relaxed,
        prefix_cost=None if lasso is None else lasso.prefix_cost,
        suffix_cost=None if lasso is None else lasso.suffix_cost,
        prefix=prefix, suffix=suffix, waypoints=waypoints,
        **_stats(automaton, product, stats, grid),
        timings={"translate": t_translate, "search": t_search,
                 "total": time.perf_counter() - t0},
        aps=tuple(ws.aps), lasso=lasso, product_graph=product, workspace=ws, spec=spec,
    )


def check(
    workspace: Workspace | str | Path,
    formula: str | None = None,
    spec_file: str | Path | None = None,
    max_memory: int | None = None,
    progress: Progress | None = None,
) -> CheckResult:
    """Return whether the mission can be done on the site, and why (see :class:`CheckResult`).

    >>> check("workspaces/paper_fig1.yaml").classification
    'feasible'
    """
    result = plan(workspace, formula, spec_file, max_memory=max_memory, progress=progress)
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

"""The library's entry points :func:`plan` and :func:`check`: a workspace and a formula in,
a plain result out (see :mod:`ltlplan.planning.result`)."""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import shapely

from ltlplan import robustness
from ltlplan.exceptions import InputError
from ltlplan.geometry import tube_regions
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.lasso import LassoPath
from ltlplan.planning.attempt import (
    Attempt,
    Mission,
    Progress,
    attempt,
    backend_for,
    silent,
    targets_of,
)
from ltlplan.planning.diagnosis import (
    GAP_CELLS,
    Gap,
    continuous_blocker,
    infeasible_reason,
    narrow_corridor,
    narrow_gaps,
    start_cell_problem,
    thin_region,
)
from ltlplan.planning.resources import check_resources
from ltlplan.planning.result import (
    FEASIBLE,
    INFEASIBLE,
    POSSIBLY_FEASIBLE,
    CheckResult,
    PlanResult,
)
from ltlplan.planning.soft import select_soft, soft_verdict
from ltlplan.spec.automaton import Automaton, buchi
from ltlplan.spec.formula import Spec, obstacle_warnings, resolve_spec
from ltlplan.synth.lasso import Lasso
from ltlplan.synth.search import SearchStats, find_lasso
from ltlplan.transys.grid import GridTS, build_grid, label_polarity, mask_cuts
from ltlplan.transys.product import Product
from ltlplan.workspace import Workspace, as_workspace, moving_warnings


@dataclass(frozen=True)
class _Site:
    """What every search of one plan shares: the bare site, the inflated one, the formula."""

    bare: Workspace
    planned: Workspace  # radii inflated
    spec: Spec
    automaton: Automaton
    polarity: dict[str, int]
    alpha: float
    inflate: float
    max_memory: int | None
    #: obstacles the formula asks to reach (not only to avoid): neither inflated nor kept
    #: at a clearance
    targets: frozenset[str] = frozenset()
    #: the regions as the robust labels read them (:func:`tube_regions`, by ``inflate``)
    regions: tuple = ()
    #: an inspection's objective (issue 21: its attempts search the product with actions
    #: and a battery, :mod:`ltlplan.planning.inspection`); None for a plain plan
    inspection: str | None = None

    @property
    def mission(self) -> Mission:
        search = None
        if self.inspection is not None:
            from ltlplan.planning.inspection import inspection_search  # loads numba

            search = inspection_search(self.inspection)
        return Mission(self.bare, self.spec.formula, self.automaton, self.alpha, self.inflate,
                       self.targets, self.polarity, search)


def _site(ws: Workspace, spec: Spec, automaton: Automaton, alpha: float,
          margins: robustness.Margins, max_memory: int | None,
          inspection: str | None = None) -> _Site:
    """The site of one plan: obstacles grown by the inflations (``margins``), the regions
    the formula reads seen through the tube (the safety inflation; an inspection's action
    regions as their actions are read)."""
    polarity = spot_tool.polarities(spec.formula)
    if inspection is not None:
        from ltlplan.planning.inspection import action_polarity

        polarity = action_polarity(ws, polarity)
    targets = targets_of(ws.obstacles, polarity)
    planned = robustness.inflated(ws, margins.inflate, keep=targets, hard=margins.inflate_hard)
    return _Site(ws, planned, spec, automaton, polarity, float(alpha), margins.inflate,
                 max_memory, targets, tube_regions(ws.regions, polarity, margins.inflate),
                 inspection)


def _attempt(site: _Site, ws: Workspace, relaxed: bool, progress: Progress,
             polarity: dict[str, int] | None = None) -> Attempt:
    """The attempt on ``ws`` (labelled by ``polarity``, default the formula's), its regions
    read through the site's tube."""
    polarity = site.polarity if polarity is None else polarity
    tubed = replace(ws, regions=site.regions)
    found = attempt(site.mission, ws, _grid_of(site, tubed, polarity), relaxed,
                    progress, tubed=tubed)
    deep: frozenset[str] = frozenset()
    while True:
        shallow = frozenset(found.verification.shallow if found.verification is not None
                            else ()) - deep
        if not shallow:
            return found
        # the plan ended a visit where a region reaches into the next: ask for its own
        # depth (each region at most once, so this ends)
        deep |= shallow
        tubed = replace(ws, regions=tube_regions(site.bare.regions, site.polarity,
                                                 site.inflate, deep))
        again = attempt(site.mission, ws, _grid_of(site, tubed, polarity),
                        relaxed, progress, tubed=tubed)
        if again.verified or again.lasso is None:
            return again if again.verified else found
        found = again


def _grid_of(site: _Site, tubed: Workspace, polarity: dict[str, int]):
    """The grid builder of an attempt on ``tubed``: the plane's, or on a 3-D site the
    voxels' (:mod:`ltlplan.transys.grid3d`, the regions' z bands read through the tube)."""
    if tubed.is_3d:
        from ltlplan.transys.grid3d import build_grid3d

        return lambda r: build_grid3d(tubed, r, polarity, tube=site.inflate)
    return lambda r: build_grid(tubed, r, polarity)


def optimal_run(grid: GridTS, automaton: Automaton, alpha: float = 1.0
                ) -> tuple[Lasso | None, SearchStats, Product | None]:
    """Return the optimal lasso of ``grid`` x ``automaton``, its search statistics and the
    CSR product it was found on (None when the compiled search over the implicit product
    ran: both give the same cost), by the backend :func:`backend_for` picks.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 2], "y": [0, 1]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5}})
    >>> lasso, _, product = optimal_run(build_grid(ws), buchi("G !obs"))
    >>> lasso.cost, product is not None
    (0.0, True)
    """
    return find_lasso(backend_for(grid.num_cells, automaton.num_states), grid, automaton,
                      alpha)


def _optimistic(site: _Site) -> dict[str, int]:
    """The polarity that labels every cell as favourably as any point of it allows."""
    return {ap: -sign for ap, sign in label_polarity(site.bare, site.polarity).items()}


def _unseen_gap(site: _Site, tried: Attempt, relaxed: bool, res: float) -> Gap | None:
    """The narrowest open gap between keep-out zones (the radii in force, inflated) that a
    grid of ``res`` is too coarse to see (:data:`GAP_CELLS`) and the path of ``tried`` (the
    plan of labels in its favour) passes through; None when there is none."""
    if tried.lasso is None or not tried.waypoints:
        return None
    width = GAP_CELLS * res
    path = shapely.LineString(LassoPath.of(tried.waypoints, site.bare.start[:2]).lap()
                              ) if len(tried.waypoints) > 1 else shapely.Point(
        tried.waypoints[0].x, tried.waypoints[0].y)
    return next((g for g in narrow_gaps(site.planned, relaxed, width, site.targets)
                 if shapely.distance(path, g.segment) <= width), None)


def _unseen_region(site: _Site, tried: Attempt, res: float) -> str | None:
    """The first region the formula asserts whose points the tube deep are there but too
    thin for a grid of ``res`` to hold a cell in, near the path of ``tried``; None when
    there is none (or no tube thins them)."""
    if tried.lasso is None or not tried.waypoints or site.inflate <= 0:
        # without a tube a region is as drawn: the reason names the grid that captures it
        return None
    pts = [(w.x, w.y) for w in tried.waypoints]
    path = shapely.LineString(pts) if len(pts) > 1 else shapely.Point(pts[0])
    for region in site.regions:
        geom = region.shape.geometry
        if (site.polarity.get(region.name) == 1 and not geom.is_empty
                and shapely.buffer(geom, -GAP_CELLS * res / 2).is_empty
                and shapely.distance(path, geom) <= GAP_CELLS * res):
            return region.name
    return None


@dataclass(frozen=True)
class _Refined:
    """How a search's refinement ended: the finest resolution tried, whether a finer grid
    might still find a plan, and why it stopped there (the memory guard's words, or
    None)."""

    finest: float
    hopeful: bool
    stop: str | None = None


def _next_resolution(site: _Site, tried: Attempt, relaxed: bool, res: float) -> float | None:
    """The resolution to try after ``res``: half of it down to ``min_resolution``, and
    further while the plan in the grid's favour passes a gap the grid is too coarse to see,
    or comes near a needed region too thin for its cells (the memory guard stops it); None:
    refinement ends."""
    ws = site.planned
    if ws.labels == "center":
        return None
    finer = res / 2
    if finer >= ws.min_resolution * (1 - 1e-9):
        return finer
    unseen = (_unseen_gap(site, tried, relaxed, res) is not None
              or _unseen_region(site, tried, res) is not None)
    return finer if unseen else None


def _refined(site: _Site, res: float) -> Workspace:
    """The site's planned workspace at resolution ``res``; on a 3-D site its layers refined
    in proportion (a thin z band needs thin voxels as a thin region needs small cells), and
    further, the plane unchanged, until each z band the formula asserts holds a layer the
    tube deep (:func:`~ltlplan.transys.grid3d.held_band`)."""
    ws = site.planned
    if not ws.is_3d:
        return ws if res == ws.resolution else replace(ws, resolution=res)
    from ltlplan.geometry.solids import Band
    from ltlplan.transys.grid3d import band_step, held_band

    band = ws.band
    tubed = replace(ws, resolution=res, regions=site.regions)
    if 0 < band_step(tubed, site.inflate, site.polarity) < band.resolution:
        # the asserted bands decide the layers (held_band, at this plane): halving them
        # with the cells as well would multiply the voxels for nothing the bands need
        return replace(ws, resolution=res, altitude_band=held_band(tubed, site.inflate,
                                                                   site.polarity))
    ws = replace(ws, resolution=res, altitude_band=Band(
        band.min, band.max, band.resolution * res / ws.resolution))
    held = held_band(replace(ws, regions=site.regions), site.inflate, site.polarity)
    return ws if held == ws.band else replace(ws, altitude_band=held)


def _solve(site: _Site, relaxed: bool, progress: Progress) -> tuple[Attempt, _Refined]:
    """Return the first verified attempt, refining the grid where no plan verifies but one
    might exist (the optimistic labels have a lasso); else the last attempt with a lasso, or
    the last one. Also how refinement ended (:class:`_Refined`: it stops at
    ``min_resolution``, unless the blocker is a gap too narrow for the grid, and at the
    memory)."""
    last, res, refined = None, site.planned.resolution, _Refined(site.planned.resolution, False)
    for k in itertools.count():
        ws = _refined(site, res)
        if k and continuous_blocker(site.planned, site.spec, relaxed, site.targets):
            # a blocker that no resolution removes: refining would only cost time and memory
            refined = replace(refined, hopeful=False)
            break
        if k or ws.band != site.planned.band:
            try:
                check_resources(ws, site.automaton.num_states, site.max_memory, relaxed,
                                inspection=site.inspection is not None)
            except InputError as exc:
                if k == 0 and not relaxed:
                    raise  # the layers a band needs do not fit: refused as plan() refuses
                if k:
                    refined = replace(refined, stop=str(exc))
                    break
                ws = site.planned  # the relaxed search on the band as given
        attempt = _attempt(site, ws, relaxed, progress)
        if last is None or attempt.lasso is not None or last.lasso is None:
            last, refined = attempt, replace(refined, finest=res)
        if attempt.verified or ws.labels == "center":
            return attempt, _Refined(res, False)
        if attempt.lasso is None:
            # the labels most in the plan's favour: their plan may still verify
            attempt = _attempt(site, ws, relaxed, progress, _optimistic(site))
            if attempt.verified:
                return attempt, _Refined(res, False)
        refined = replace(refined, hopeful=attempt.hopeful)
        if not refined.hopeful:
            break
        refined = replace(refined, finest=res)
        res = _next_resolution(site, attempt, relaxed, res)
        if res is None:
            break
    return last, refined


def _search(site: _Site, warnings: list[str], progress: Progress):
    """Return (classification, attempt, safe attempt, :class:`_Refined`): the verified plan
    with safety radii, else with physical radii (possibly feasible; the refinement then is
    the safe search's), else none (the refinements joined: ``hopeful`` when a finer grid
    than the finest tried might find one)."""
    safe, refined = _solve(site, False, progress)
    start_problem = start_cell_problem(site.planned, safe.grid, site.inflate, site.targets)
    if start_problem is not None:
        # a grid artefact, not a property of the site: never report it as (possibly) infeasible
        if safe.lasso is None:
            raise InputError(start_problem)
        warnings.append(start_problem)
    center = site.bare.labels == "center"
    if safe.lasso is not None and (safe.verified or center):
        return FEASIBLE, safe, safe, refined
    ws = site.bare
    if (not any(o.relaxable and o.radius < o.safety_radius for o in ws.obstacles)
            or continuous_blocker(site.planned, site.spec, True, site.targets)):
        return INFEASIBLE, safe, safe, refined
    relaxed, loose = _solve(site, True, progress)
    if relaxed.lasso is not None and (relaxed.verified or center):
        return POSSIBLY_FEASIBLE, relaxed, safe, refined
    return (INFEASIBLE, relaxed, safe,
            _Refined(min(refined.finest, loose.finest), refined.hopeful or loose.hopeful,
                     refined.stop or loose.stop))


def _stats(automaton: Automaton, product: Product | None, stats: SearchStats,
           grid: GridTS) -> dict:
    if product is not None:
        edges = product.csr.nnz
    else:
        from ltlplan.synth.implicit import product_edges

        edges = product_edges(grid, automaton)
    return {
        "automaton": automaton.summary(),
        "product": {"states": stats.reachable_states, "edges": edges,
                    "accepting_candidates": stats.accepting_candidates,
                    "cycle_searches": stats.cycle_searches},
        "grid": {"nx": grid.nx, "ny": grid.ny, "cells": grid.num_cells,
                 "cells_kept": grid.cells_kept,
                 "resolution": grid.resolution, "connectivity": len(grid.moves) - 1,
                 **({"nz": grid.nz, "layers": list(grid.layers)} if grid.nz > 1 else {})},
    }


def _closer_than(site: _Site, attempt: Attempt, metres: float) -> list[str]:
    """Return the obstacles whose bare safety radius the attempt's path comes within
    ``metres`` of (the targets aside)."""
    path = shapely.LineString(LassoPath.of(attempt.waypoints, site.bare.start[:2]).lap())
    return [o.name for o in site.bare.obstacles if o.name not in site.targets
            and shapely.distance(path, o.geometry) - o.safety_radius < metres]


def _inflation_note(site: _Site, progress: Progress) -> str | None:
    """Say so when the mission is feasible with bare safety radii and only the inflation
    stops it, naming the obstacles the bare plan passes closer to than the inflation."""
    if site.inflate <= 0 or continuous_blocker(site.bare, site.spec, False, site.targets):
        return None  # a site blocked with bare radii has no bare plan either
    bare = replace(site, planned=site.bare, inflate=0.0, regions=site.bare.regions)
    attempt = _attempt(bare, site.bare, False, progress)
    if not attempt.verified:
        return None
    # both sides of a gap narrower than twice the inflation are within that of the path
    close = _closer_than(bare, attempt, 2 * site.inflate)
    if not close:  # the grid decided, not the inflation
        return None
    where = (f" between {', '.join(close[:-1])} and {close[-1]}" if len(close) > 1
             else f" beside {close[0]}" if close else "")
    return (f"feasible with bare safety radii; the vehicle needs {site.inflate:.2g} m more on "
            f"each side{where} (grid.inflate: the controller's look-ahead plus rho / alpha)")


def _memory_note(refined: _Refined) -> str:
    """The words saying refinement stopped at the memory guard (empty when it did not)."""
    if refined.stop is None:
        return ""
    return (f"; refinement stopped at resolution {refined.finest:g} by the memory guard: "
            f"{refined.stop.split(': ', 2)[-1]}")


def _infeasible_reason(site: _Site, chosen: Attempt, safe: Attempt, refined: _Refined,
                       warned: bool) -> str:
    """Say why no plan verifies: what stands in the way on the physical radii (labelled by
    the cells' centres at the finest resolution tried when refinement ran out, else as
    favourably as the cells allow), or that a finer grid may find one."""
    ws = site.planned
    blocker = continuous_blocker(ws, site.spec, True, site.targets)
    if blocker is not None:
        return blocker
    if chosen.blocked or safe.blocked:  # the geometry allows a plan: the battery does not
        return (chosen.blocked or safe.blocked) + _memory_note(refined)
    finest = refined.finest
    if refined.hopeful:
        ws = replace(ws, resolution=finest, labels="center")
        physical = build_grid(ws, relaxed=True)
        if optimal_run(physical, site.automaton, site.alpha)[0] is not None:
            failed = chosen if chosen.verification is not None else safe
            why = "" if failed.verification is None else f" ({failed.verification.message()})"
            return (f"no verified plan at resolution {finest:g}; a finer grid may find one "
                    f"(grid.min_resolution){why}{_memory_note(refined)}")
    else:
        physical = build_grid(ws, relaxed=True, polarity=_optimistic(site))
    return infeasible_reason(ws, site.spec, physical, warned, site.automaton
                             ) + _memory_note(refined)


def _reason(site: _Site, classification: str, chosen: Attempt, safe: Attempt,
            refined: _Refined, warned: bool, progress: Progress) -> str:
    if classification == FEASIBLE:
        return chosen.feasible_reason()
    if classification == POSSIBLY_FEASIBLE:
        margins = chosen.verification.margins
        if margins:
            entered = ", ".join(f"{m.obstacle} ({m.depth:.2g} m deep)" for m in margins)
            reason = ("no accepting run keeps every safety radius; one exists with the "
                      f"physical radii, entering the safety margin of {entered}")
        else:
            near = ", ".join(_closer_than(site, chosen, site.inflate))
            reason = (f"no accepting run keeps every safety radius plus the {site.inflate:.2g} m "
                      "the controller needs beyond it; one exists with the physical radii, "
                      f"passing within that distance of the safety radius of {near}")
        if refined.stop is not None:
            reason += f" (with safety radii{_memory_note(refined)})"
    else:
        reason = _infeasible_reason(site, chosen, safe, refined, warned)
        if chosen.grid.nz > 1:  # the diagnosis reads the site in plan view
            reason = (f"no accepting run on the voxel grid ({chosen.grid.nz} layers, "
                      f"{chosen.grid.layers[0]:g}-{chosen.grid.layers[-1]:g} m); in plan view, "
                      f"where every obstacle stands from the ground up: {reason}")
        cuts = mask_cuts(chosen.grid, [ap for ap, sign in site.polarity.items() if sign >= 0])
        if cuts:  # the mask, not the site: say so first
            reason = (f"grid.mask: the cells within {site.bare.mask_buffer:g} m kept by the "
                      f"mask do not connect the start to {', '.join(cuts)}, which the formula "
                      f"needs; widen grid.mask.buffer ({reason})")
    note = _inflation_note(site, progress)
    return reason if note is None else f"{reason}; {note}"


def _verdict(site: _Site, found: tuple, warned: bool, progress: Progress,
             tube: float) -> tuple[str, str]:
    """Return the class and reason of what :func:`_search` ``found``: infeasible when a
    corridor the formula holds is narrower than the noise ``tube``, or a region it needs
    holds no point the planner's tube deep (the class follows from the tube: such a
    corridor is never flown safely, such a region never entered robustly), else the
    search's class."""
    classification, chosen, safe, refined = found
    narrow = None
    if classification != INFEASIBLE or spot_tool.is_satisfiable(site.spec.formula):
        narrow = narrow_corridor(site.bare, site.spec, tube)
        if narrow is None and (classification != INFEASIBLE or not continuous_blocker(
                site.planned, site.spec, True, site.targets)):
            # an enclosure, where there is one, is the cause to name first
            narrow = thin_region(site.bare, site.spec, site.polarity, site.inflate)
    if narrow is not None:
        return INFEASIBLE, narrow
    return classification, _reason(site, classification, chosen, safe, refined, warned,
                                   progress)


def _found(site: _Site, warnings: list[str], progress: Progress, rho: float) -> tuple:
    """Return (class, reason, the chosen attempt) of the search on ``site``."""
    found = _search(site, warnings, progress)
    classification, reason = _verdict(site, found, bool(warnings), progress,
                                      rho / site.bare.controller.alpha)
    return classification, reason, found[1]


def _flight_length(ws: Workspace, attempt: Attempt, laps: int) -> float | None:
    """The metres of the attempt's path flown with its cycle ``laps`` times (None: no
    path)."""
    if attempt.lasso is None or not attempt.waypoints:
        return None
    if attempt.grid.nz > 1:  # climbs are flown too
        return LassoPath.of(attempt.waypoints, ws.start3, laps, z=True).length()
    return LassoPath.of(attempt.waypoints, ws.start[:2], laps).length()


def plan(
    workspace: Workspace | str | Path,
    formula: str | None = None,
    spec_file: str | Path | None = None,
    alpha: float = 1.0,
    max_memory: int | None = None,
    progress: Progress | None = None,
    noise_scale: float = 1.0,
    soft: tuple[tuple[float, str], ...] = (),
    objective: str | None = None,
    laps: int = 1,
) -> PlanResult:
    """Return the optimal verified plan of a workspace for a formula (see :class:`PlanResult`).

    The formula is ``formula``, else the one in ``spec_file``, else the workspace's ``spec``.
    Obstacles are planned around with their radii inflated by
    :func:`ltlplan.robustness.margins` (the noise scaled by ``noise_scale``, the risk
    spread over a flight of ``laps`` laps; a plan whose flight outlasts that horizon is
    planned again for its own), and regions are read through the tube (the safety
    inflation): the path enters a region the formula asserts that deep and keeps that far
    from one it negates. A grid whose plan would need more than ``max_memory`` bytes
    (default: the memory available now) is refused before anything is allocated, naming a
    resolution that fits. ``progress(stage)`` is called as each stage starts (grid,
    product, search, waypoints, verification). Soft tasks (the workspace's ``spec.soft``,
    and ``soft``: (weight, formula) pairs) are kept as
    :func:`ltlplan.planning.soft.select_soft` chooses, and the hard formula with the kept
    tasks is planned.

    >>> r = plan("workspaces/paper_fig1.yaml")
    >>> r.classification, r.verified["word"], r.verified["clearance"] >= r.inflate
    ('feasible', True, True)
    """
    t0 = time.perf_counter()
    ws = as_workspace(workspace)
    if not (alpha >= 0 and np.isfinite(alpha)):
        raise InputError(f"--alpha: must be a finite number >= 0, got {alpha}")
    if not (noise_scale >= 0 and np.isfinite(noise_scale)):
        raise InputError(f"--noise-scale: must be a finite number >= 0, got {noise_scale}")
    spec = resolve_spec(ws, formula, spec_file, soft)
    margins = robustness.margins(ws, noise_scale, laps)
    selection = None
    if spec.soft:  # issue 12: plan the hard formula with the soft tasks it can keep
        selection = select_soft(ws, spec, float(alpha), margins.inflate,
                                objective=objective)
        spec = selection.spec
    warnings = obstacle_warnings(spec, ws) + moving_warnings(ws)
    t1 = time.perf_counter()
    automaton = buchi(spec.formula)
    t_translate = time.perf_counter() - t1
    # issue 21: actions, battery, objective: the same search classes, on the product with them
    inspection = (objective or ws.objective_kind) if ws.is_inspection(objective) else None
    check_resources(ws, automaton.num_states, max_memory, inspection=inspection is not None)
    t2 = time.perf_counter()
    progress = progress or silent
    site = _site(ws, spec, automaton, alpha, margins, max_memory, inspection)
    searched = list(warnings)
    classification, reason, chosen = _found(site, searched, progress, margins.rho)
    length = _flight_length(ws, chosen, laps)
    longer = None if length is None else robustness.margins(ws, noise_scale, laps, length)
    if longer is not None and longer.horizon > margins.horizon:
        # the flight outlasts the horizon its margins were derived for: plan for its own
        margins, site, searched = longer, _site(ws, spec, automaton, alpha, longer,
                                                max_memory, inspection), list(warnings)
        classification, reason, chosen = _found(site, searched, progress, margins.rho)
    warnings = searched
    t_search = time.perf_counter() - t2
    return _result(site, chosen, classification, reason, warnings, selection, margins,
                   {"translate": t_translate, "search": t_search,
                    "total": time.perf_counter() - t0})


def _result(site: _Site, chosen: Attempt, classification: str, reason: str,
            warnings: list[str], selection, margins: robustness.Margins,
            timings: dict) -> PlanResult:
    """The :class:`PlanResult` of the ``chosen`` attempt classed ``classification``."""
    ws, spec = site.bare, site.spec
    relaxed = classification == POSSIBLY_FEASIBLE
    lasso = chosen.lasso if classification != INFEASIBLE else None
    verification = chosen.verification if lasso is not None else None
    if verification is not None and not verification.ok and ws.labels != "center":
        warnings.append(f"the plan does not verify in continuous space: {verification.message()}")
    classification, reason, soft_json = soft_verdict(classification, reason, selection)
    extra = {}
    if site.inspection is not None:
        from ltlplan.planning.inspection import result_fields

        extra = result_fields(ws, chosen, classification)
    stats = {**_stats(site.automaton, chosen.product, chosen.stats, chosen.grid),
             **{k: extra.pop(k) for k in ("product",) if k in extra}}
    return PlanResult(
        classification=classification, reason=reason, warnings=tuple(warnings),
        formula=str(spec.formula), alpha=site.alpha, relaxed=relaxed,
        prefix_cost=None if lasso is None else lasso.prefix_cost,
        suffix_cost=None if lasso is None else lasso.suffix_cost,
        prefix=chosen.prefix if lasso else (), suffix=chosen.suffix if lasso else (),
        waypoints=chosen.waypoints if lasso else (),
        **stats, timings=timings,
        aps=tuple(ws.aps), lasso=lasso, product_graph=chosen.product, grid_ts=chosen.grid,
        buchi=site.automaton, workspace=ws, spec=spec,
        verified=None if verification is None else verification.to_dict(),
        inflate=margins.inflate, rho=margins.rho, tube=margins.rho / ws.controller.alpha,
        inflate_hard=margins.inflate_hard, rho_hard=margins.rho_hard, horizon=margins.horizon,
        verification=verification, soft=soft_json, **extra,
    )


def check(
    workspace: Workspace | str | Path,
    formula: str | None = None,
    spec_file: str | Path | None = None,
    max_memory: int | None = None,
    progress: Progress | None = None,
    noise_scale: float = 1.0,
    soft: tuple[tuple[float, str], ...] = (),
    laps: int = 1,
) -> CheckResult:
    """Return whether the mission can be done on the site, and why (see :class:`CheckResult`).

    >>> check("workspaces/paper_fig1.yaml").classification
    'feasible'
    """
    result = plan(workspace, formula, spec_file, max_memory=max_memory, progress=progress,
                  noise_scale=noise_scale, soft=soft, laps=laps)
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
            "verified": result.verified,
            "inflate": result.inflate,
            "rho": result.rho,
            "tube": result.tube,
            "inflate_hard": result.inflate_hard,
            "rho_hard": result.rho_hard,
            "horizon": result.horizon,
            "timings": result.timings,
            "margin_length": result.margin_length,
            "margin_entries": result.margin_entries,
        },
        soft=result.soft,
    )

"""Missions an autopilot flies: each waypoint's acceptance radius, and goals entered deep
enough to be flown that way.

An autopilot turns for waypoint k + 1 as soon as it is within the acceptance radius R_k of
waypoint k, anywhere on that circle, and it is itself off by up to its position error ``e``
(``vehicle.position_error``: it flies without ltlplan's controller). So leg k is flown
somewhere in the hull of the disc of radius R_k + e round waypoint k and the disc of radius
e round waypoint k + 1 (:func:`leg_hull`). R_k is the largest radius, up to the plan's
inflation (no floor: 0.5 m, autopilots' default, is wider than most goals), for which

- every formula region holding at waypoint k holds on its whole disc: R_k + e is at most the
  waypoint's depth inside it (shapely's distance to the region's boundary);
- each leg from it keeps the hull outside every radius in force the mission's path keeps
  clear of, outside every formula region the planned leg does not touch, and inside every
  formula region that holds on the whole planned leg.

Where even R = 0 cannot keep a goal (the waypoint is less than ``e`` inside it), the waypoint
is moved deeper into it, to the nearest point deep enough, and kept there only if the moved
mission still verifies (its word by Spot, its clearance, and its ending,
:func:`~ltlplan.planning.ending.ending_holds`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.ops import nearest_points

from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.verify import verify_lasso
from ltlplan.paths.waypoints import Waypoint, has_z
from ltlplan.planning.attempt import targets_of
from ltlplan.planning.ending import Ending, ending_holds, inflation_of

if TYPE_CHECKING:
    from ltlplan.planning.result import PlanResult

#: The least acceptance radius written (metres): 0 means "the autopilot's default" to many
#: autopilots, which is larger.
MIN_ACCEPTANCE = 0.01
_TOLERANCE = 0.005  # the bisection's resolution on a radius (metres)

Point2 = tuple[float, float]


@dataclass(frozen=True)
class FlownMission:
    """What a mission file writes: the ``waypoints`` (the plan's, some perhaps moved deeper
    into their goals), the ending's ``way`` home, one acceptance radius per waypoint then per
    way point (``radii``), and ``warnings`` saying what was moved or could not be kept."""

    waypoints: tuple[Waypoint, ...]
    way: tuple[Point2, ...]
    radii: tuple[float, ...]
    warnings: tuple[str, ...] = ()
    #: the warnings saying which waypoints were moved deeper (or could not be)
    moved: tuple[str, ...] = ()


def leg_hull(p: Point2, q: Point2, radius: float, error: float):
    """Return where an autopilot may fly the leg from ``p`` to ``q``: the convex hull of the
    disc of ``radius + error`` round ``p`` and the disc of ``error`` round ``q``.

    >>> round(leg_hull((0, 0), (4, 0), 1.0, 0.0).area, 2)
    5.69
    """
    a = shapely.Point(p).buffer(radius + error, quad_segs=16) if radius + error > 0 else (
        shapely.Point(p))
    b = shapely.Point(q).buffer(error, quad_segs=16) if error > 0 else shapely.Point(q)
    return shapely.convex_hull(shapely.union(a, b))


class MissionSite:
    """The shapes a leg's hull is judged against: the obstacles the mission keeps clear of
    (their radius in force) and the regions the formula names."""

    def __init__(self, result: PlanResult, points: Sequence[Point2]) -> None:
        ws = result.workspace
        line = shapely.LineString(points) if len(points) > 1 else shapely.Point(points[0])
        formula = spot_tool.parse_formula(result.formula)
        targets = targets_of(ws.obstacles, spot_tool.polarities(formula))
        self.obstacles = [(o.geometry, float(o.keep_out(result.relaxed))) for o in ws.obstacles
                          if o.name not in targets
                          and shapely.distance(line, o.geometry) >= o.keep_out(result.relaxed)]
        # the formula is monotone in an AP of polarity +1 (entering it more never breaks
        # it) and of -1 (leaving it more never does): those are judged one way only
        polarity = spot_tool.polarities(formula)
        self.regions = [(r.name, r.shape.geometry, polarity[r.name]) for r in ws.regions
                        if r.name in polarity]

    def depth(self, p: Point2) -> tuple[float, str | None]:
        """The least depth of ``p`` inside the formula regions holding there that the
        formula may need (not only negated), and which."""
        pt = shapely.Point(p)
        found = [(float(g.boundary.distance(pt)), name) for name, g, sign in self.regions
                 if sign >= 0 and g.covers(pt)]
        return min(found) if found else (math.inf, None)

    def leg_ok(self, p: Point2, q: Point2, radius: float, error: float) -> bool:
        """True when every flight of the leg (:func:`leg_hull`) keeps what the planned
        leg keeps."""
        hull = leg_hull(p, q, radius, error)
        if any(shapely.distance(hull, g) < r for g, r in self.obstacles):
            return False
        seg = shapely.LineString([p, q]) if p != q else shapely.Point(p)
        for _, g, sign in self.regions:
            if sign <= 0 and shapely.distance(seg, g) > 0 and shapely.intersects(hull, g):
                return False
            if sign >= 0 and g.covers(seg) and not g.covers(hull):
                return False
        return True


def flight_order(waypoints: Sequence[Waypoint], way: Sequence[Point2], laps: int) -> list[int]:
    """Return the order the items are flown in, as indices into waypoints then way points:
    the waypoints, the suffix again for each further lap (DO_JUMP), then the way home.

    >>> wps = [Waypoint(0, 0, (), "prefix"), Waypoint(1, 0, (), "suffix"),
    ...        Waypoint(1, 1, (), "suffix")]
    >>> flight_order(wps, [(0, 0)], 2)
    [0, 1, 2, 1, 2, 3]
    """
    n = len(waypoints)
    path = LassoPath.of(waypoints)
    suffix = list(range(len(path.prefix), n))
    repeats = laps - 1 if path.recurs else 0
    return list(range(n)) + suffix * repeats + list(range(n, n + len(way)))


def _radius(site: MissionSite, p: Point2, nexts: Sequence[Point2], cap: float, error: float
            ) -> float | None:
    """The largest radius up to ``cap`` at ``p`` that keeps its depth and every leg to
    ``nexts`` (None when not even 0 does)."""
    depth, _ = site.depth(p)

    def ok(r: float) -> bool:
        return r + error <= depth and all(site.leg_ok(p, q, r, error) for q in nexts)

    if not ok(0.0):
        return None
    if ok(cap):
        return cap
    lo, hi = 0.0, cap
    while hi - lo > _TOLERANCE:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def _radii(result: PlanResult, waypoints, way, laps: int, error: float
           ) -> tuple[list[float | None], MissionSite]:
    """One radius per item (None where none keeps it), and the site judged."""
    points = [(float(w.x), float(w.y)) for w in waypoints] + [tuple(p) for p in way]
    order = flight_order(waypoints, way, laps)
    home = tuple(float(v) for v in result.workspace.start[:2])
    site = MissionSite(result, [home] + [points[k] for k in order])
    nexts: list[set[Point2]] = [set() for _ in points]
    for a, b in itertools.pairwise(order):
        if points[a] != points[b]:
            nexts[a].add(points[b])
    cap = max(MIN_ACCEPTANCE, inflation_of(result))
    return [_radius(site, p, sorted(nexts[k]), cap, error) for k, p in enumerate(points)], site


def mission_verifies(result: PlanResult, ending: Ending | None, waypoints, way=(),
                     laps: int = 1) -> str | None:
    """Return why the mission of ``waypoints`` (with the plan's phases) and ``way`` does not
    keep what the plan verified (its word by Spot, its clearance), or its ``ending`` (None:
    a file without one), or None when it keeps them."""
    ws = result.workspace
    three = has_z(waypoints)  # a 3-D plan's mission
    path = LassoPath.of(waypoints, z=three)
    prefix, cycle = path.prefix, path.cycle
    if not cycle:  # waypoints moved onto the hover point: the mission hovers at its last
        prefix, cycle = prefix[:-1], prefix[-1:]
    polarity = spot_tool.polarities(spot_tool.parse_formula(result.formula))
    plan_check = result.verification
    required = inflation_of(result) if plan_check is None else plan_check.required
    if three:
        from ltlplan.paths.verify3d import verify_lasso3d as verify
        start = ws.start3
    else:
        verify, start = verify_lasso, ws.start[:2]
    check = verify(ws, result.formula, start, prefix, cycle,
                   required=required, relaxed=result.relaxed,
                   exempt=targets_of(ws.obstacles, polarity))
    if plan_check is not None and plan_check.ok and not check.ok:
        return check.message()
    return None if ending is None else ending_holds(result, ending, waypoints, way, laps)


def _deeper(site: MissionSite, p: Point2, want: float) -> Point2 | None:
    """The point nearest ``p`` at least ``want`` inside every formula region holding at
    ``p`` (None when they leave no such point)."""
    pt = shapely.Point(p)
    holding = [g for _, g, sign in site.regions if sign >= 0 and g.covers(pt)]
    inner = shapely.intersection_all([g.buffer(-want, quad_segs=32) for g in holding])
    if inner.is_empty:
        return None
    q = nearest_points(inner, pt)[0]
    # a hair further in than the buffer's boundary, so that the depth test passes
    d = np.subtract((q.x, q.y), p)
    step = float(np.hypot(*d))
    if step > 0:
        q = shapely.Point(np.add((q.x, q.y), d / step * 1e-4))
    return (float(q.x), float(q.y))


def _candidates(site: MissionSite, p: Point2, error: float, cap: float) -> list[Point2]:
    """Where waypoint ``p`` may move: nearest points deep enough for the radius ``cap``,
    else for a small one."""
    found = (_deeper(site, p, want) for want in (error + cap, error + MIN_ACCEPTANCE * 2))
    return [q for q in found if q is not None]


def _move(result, ending, waypoints: list[Waypoint], way, laps, ks: list[int], site: MissionSite,
          error: float) -> list[str]:
    """Move the waypoints ``ks`` deeper into their goals, all at once when the moved mission
    verifies so, else one by one, each kept only when it does; return the warnings."""
    cap = max(MIN_ACCEPTANCE, inflation_of(result))
    before = {k: (float(waypoints[k].x), float(waypoints[k].y)) for k in ks}
    options = {k: _candidates(site, before[k], error, cap) for k in ks}
    moved = [*waypoints]
    for k in ks:
        if options[k]:
            moved[k] = replace(moved[k], x=options[k][0][0], y=options[k][0][1])
    if mission_verifies(result, ending, moved, way, laps) is None:
        waypoints[:] = moved
    else:
        for k in ks:
            for q in options[k]:
                trial = [*waypoints]
                trial[k] = replace(trial[k], x=q[0], y=q[1])
                if mission_verifies(result, ending, trial, way, laps) is None:
                    waypoints[:] = trial
                    break
    done = [k for k in ks if (waypoints[k].x, waypoints[k].y) != before[k]]
    warnings = []
    if done:
        far = max(math.dist(before[k], (waypoints[k].x, waypoints[k].y)) for k in done)
        goals = sorted({site.depth(before[k])[1] for k in done})
        warnings.append(f"waypoint{'s' if len(done) > 1 else ''} {_ranges(done)} moved up to "
                        f"{far:.2f} m deeper into {', '.join(goals)}: an autopilot off by "
                        f"vehicle.position_error {error:g} m would turn before entering")
    stuck = sorted(set(ks) - set(done))
    if stuck:
        least = min(site.depth(before[k])[0] for k in stuck)
        goals = sorted({site.depth(before[k])[1] for k in stuck})
        warnings.append(f"waypoint{'s' if len(stuck) > 1 else ''} {_ranges(stuck)}, as little "
                        f"as {least:.3f} m inside {', '.join(goals)}, less than "
                        f"vehicle.position_error {error:g} m, cannot be moved deeper: an "
                        "autopilot may turn before entering")
    return warnings


def _ranges(ks: Sequence[int]) -> str:
    """Indices as runs.

    >>> _ranges([1, 2, 3, 7, 9, 10])
    '1-3, 7, 9-10'
    """
    runs: list[list[int]] = []
    for k in sorted(ks):
        if runs and k == runs[-1][-1] + 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else f"{r[0]}" for r in runs)


def acceptance_radii(result: PlanResult, waypoints: Sequence[Waypoint], way, laps: int,
                     error: float) -> tuple[tuple[float, ...], list[str]]:
    """Return each item's acceptance radius (waypoints, then way home points; at least
    :data:`MIN_ACCEPTANCE`) and a warning for each item no radius keeps."""
    radii, _ = _radii(result, waypoints, way, laps, error)
    n = len(waypoints)
    bad = [k for k, r in enumerate(radii) if r is None]
    named = [f"waypoint{'s' if len(ks) > 1 else ''} {_ranges(ks)}" if what == "w" else
             f"way home point{'s' if len(ks) > 1 else ''} {_ranges([k - n for k in ks])}"
             for what, ks in (("w", [k for k in bad if k < n]), ("h", [k for k in bad if k >= n]))
             if ks]
    warnings = [(f"{' and '.join(named)}: no acceptance radius keeps every flight within "
                f"vehicle.position_error {error:g} m of the plan's; {MIN_ACCEPTANCE:g} m "
                "written")] if bad else []
    return tuple(MIN_ACCEPTANCE if r is None else max(r, MIN_ACCEPTANCE) for r in radii), warnings


def flown_mission(result: PlanResult, ending: Ending, laps: int = 1,
                  position_error: float | None = None) -> FlownMission:
    """Return the mission an autopilot is given (see the module's notes): the plan's
    waypoints, goals moved deeper where the position error leaves no radius, the ending's
    way home, and each item's acceptance radius.

    >>> from ltlplan.planning import plan
    >>> from ltlplan.planning.ending import plan_ending
    >>> r = plan("workspaces/towers.yaml", formula="G !obs & F G span1")
    >>> m = flown_mission(r, plan_ending(r, "auto", r.workspace.start[:2]))
    >>> 0 < min(m.radii) <= max(m.radii) <= inflation_of(r)
    True
    """
    error = position_error_of(result, position_error)
    wps = list(result.waypoints)
    way = tuple(tuple(map(float, p)) for p in ending.path.home)
    radii, site = _radii(result, wps, way, laps, error)
    shallow = [k for k, r in enumerate(radii[:len(wps)]) if r is None
               and site.depth((float(wps[k].x), float(wps[k].y)))[0] < error + MIN_ACCEPTANCE]
    moved = _move(result, ending, wps, way, laps, shallow, site, error) if shallow else []
    radii, notes = acceptance_radii(result, wps, way, laps, error)
    return FlownMission(tuple(wps), way, radii, (*moved, *notes), tuple(moved))


def position_error_of(result: PlanResult, value: float | None = None) -> float:
    """Return ``value``, else the workspace's ``vehicle.position_error`` (metres)."""
    return float(result.workspace.vehicle.position_error if value is None else value)

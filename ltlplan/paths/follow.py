"""The path the closed loop tracks: the plan's waypoints as one polyline (the prefix from the
start, then the suffix as a closed loop flown ``laps`` times), moved where it has room.

Where the plan runs inside an inspection corridor (a :class:`~ltlplan.geometry.Corridor`
region held over several waypoints, as ``span U span_end`` demands), the stretch is moved
onto the corridor's middle (its stand-off line), out and back where the plan turns in it;
then every corner is rounded by an arc of the turn radius v_cruise / omega_max (smaller where
the legs are short) wherever the arc keeps the corner's labels and clearance. The result is
verified as a lasso (:func:`ltlplan.paths.verify.verify_lasso`: its exact label word by
Spot, its clearance) and kept only when it is as good as the plan's own path; otherwise the
corridor moves alone are tried, then the plan's waypoints as they are.

:func:`tracked_path` builds it from a plan's or a replan's path value
(:class:`~ltlplan.paths.lasso.Planned`); it never asks the planner.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.ops import substring

from ltlplan import robustness
from ltlplan.geometry import Corridor, labels_at
from ltlplan.paths.lasso import LassoPath, Planned, dedupe
from ltlplan.paths.verify import Verification, margin_entries, verify_lasso
from ltlplan.workspace import Workspace

__all__ = ["TrackedPath", "margin_depths", "tracked_path"]

Point2 = tuple[float, float]


@dataclass(frozen=True)
class TrackedPath:
    """A polyline to fly: vertices ``points`` (N, 2) at arc lengths ``s`` (N,), the labels at
    each vertex (safety radii, or physical ones for a relaxed plan), and where its last lap
    begins (arc length; None without a recurrent suffix).

    ``prefix`` and ``suffix`` are one lap of it as a lasso (the points after the start up to
    the loop, and the loop without its closing point), the form the verification reads;
    ``smoothed`` says whether the path was moved off the plan's waypoints, ``verified``
    whether it was checked against the site (None: no check was available).
    """

    points: np.ndarray
    s: np.ndarray
    labels: tuple[tuple[str, ...], ...]
    lap_start: float | None
    laps: int
    prefix: tuple[Point2, ...] = ()
    suffix: tuple[Point2, ...] = ()
    smoothed: bool = False
    verified: bool | None = None

    @property
    def length(self) -> float:
        """The path's length in metres."""
        return float(self.s[-1])


def _arc_lengths(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])


def _build(ws: Workspace, lasso: LassoPath, relaxed: bool, smoothed: bool,
           verified: bool | None) -> TrackedPath:
    pts, lap = lasso.polyline()
    s = _arc_lengths(pts)
    labels = tuple(lasso.labels(ws, relaxed))
    return TrackedPath(pts, s, labels, None if lap is None else float(s[lap]), lasso.laps,
                       lasso.prefix, lasso.cycle, smoothed, verified)


#: Corners turning more than this (radians) are not rounded: the vehicle stops and turns
#: there (a tighter arc folds the path back within the follower's carrot).
MAX_ROUND = math.radians(90.0)
#: A corner is rounded with at least this share of the turn radius, or not at all.
MIN_RADIUS_SHARE = 0.5
#: Angular step of the rounding arcs (radians).
ARC_STEP = math.radians(7.5)


def _corridors(ws: Workspace) -> list:
    """The corridor regions that are not part of another (a corridor's head and tail lie on
    its middle already)."""
    cs = [r for r in ws.regions if isinstance(r.shape, Corridor)]

    def part_of(a, b) -> bool:
        sa, sb = a.shape, b.shape
        same = (sa.line, sa.standoff, sa.side) == (sb.line, sb.standoff, sb.side)
        return (same and sb.start <= sa.start and sa.stop <= sb.stop
                and (sb.start, sb.stop) != (sa.start, sa.stop))

    return [r for r in cs if not any(part_of(r, o) for o in cs if o is not r)]


def _turns(u: Sequence[float], min_turn: float) -> list[float]:
    """The arc parameters where a walk along ``u`` turns back (by more than ``min_turn``),
    with its first and last: the monotone pieces to fly along a midline."""
    keys = [u[0]]
    direction = 0.0
    for x in u[1:]:
        d = x - keys[-1]
        if direction == 0.0:
            if abs(d) > 0.0:
                direction = math.copysign(1.0, d)
                keys.append(x)
        elif d * direction >= 0.0:
            keys[-1] = x
        elif abs(d) > min_turn:
            direction = -direction
            keys.append(x)
    return keys


def _midline_run(region, pts: Sequence[Point2], min_turn: float) -> list[Point2]:
    """The points of a run of waypoints inside a corridor, moved onto its middle."""
    line = shapely.LineString(region.shape.midline())
    u = [line.project(shapely.Point(p)) for p in pts]
    keys = _turns(u, min_turn)
    out: list[Point2] = []
    for a, b in itertools.pairwise(keys):
        out.extend(tuple(map(float, q)) for q in shapely.get_coordinates(substring(line, a, b)))
    if len(keys) == 1:
        out.append(tuple(map(float, shapely.get_coordinates(line.interpolate(keys[0]))[0])))
    return dedupe(out)[0]


def _onto_midlines(ws: Workspace, pts: Sequence[Point2], labels: Sequence[frozenset[str]]
                   ) -> list[Point2]:
    """``pts`` with every run of two or more consecutive points inside one corridor moved
    onto that corridor's middle."""
    corridors = _corridors(ws)
    out: list[Point2] = []
    i, n = 0, len(pts)
    while i < n:
        region = next((c for c in corridors if c.name in labels[i]), None)
        j = i
        while region is not None and j + 1 < n and region.name in labels[j + 1]:
            j += 1
        if j == i:
            out.append(pts[i])
        else:
            out.extend(_midline_run(region, pts[i:j + 1], ws.resolution))
        i = j + 1
    return dedupe(out)[0]


class _Corners:
    """Rounds corners where the arc keeps the corner's labels and clearance."""

    def __init__(self, ws: Workspace, radius: float, relaxed: bool, required: float) -> None:
        self.ws, self.radius, self.relaxed, self.required = ws, radius, relaxed, required
        self.step = min(ws.resolution / 4, radius * ARC_STEP)

    def _labels(self, pts: np.ndarray) -> set[tuple[str, ...]]:
        return set(labels_at(self.ws.obstacles, self.ws.regions, pts, relaxed=self.relaxed))

    def _clearance(self, line) -> float:
        worst = math.inf
        for ob in self.ws.obstacles:
            keep = ob.keep_out(self.relaxed) if self.relaxed else ob.safety_radius
            worst = min(worst, float(shapely.distance(line, ob.geometry)) - keep)
        return worst

    def _sample(self, pts: np.ndarray) -> np.ndarray:
        out = [pts[:1]]
        for a, b in itertools.pairwise(pts):
            k = max(1, math.ceil(float(np.hypot(*(b - a))) / self.step))
            out.append(a + np.linspace(0.0, 1.0, k + 1)[1:, None] * (b - a))
        return np.vstack(out)

    def arc(self, a, v, b) -> list[Point2] | None:
        """The arc replacing corner ``v`` between legs from ``a`` and to ``b`` (each leg
        lending half its length), or None when the corner stays."""
        a, v, b = (np.asarray(p, dtype=float) for p in (a, v, b))
        d1, d2 = v - a, b - v
        l1, l2 = float(np.hypot(*d1)), float(np.hypot(*d2))
        if l1 == 0.0 or l2 == 0.0:
            return None
        u1, u2 = d1 / l1, d2 / l2
        cross = u1[0] * u2[1] - u1[1] * u2[0]
        phi = abs(math.atan2(cross, float(u1 @ u2)))
        if phi < 1e-3 or phi > MAX_ROUND:
            return None
        tan = math.tan(phi / 2)
        r = min(self.radius, 0.5 * min(l1, l2) / tan)
        if r < MIN_RADIUS_SHARE * self.radius:
            return None
        t1, t2 = v - u1 * r * tan, v + u2 * r * tan
        side = math.copysign(1.0, cross)
        centre = t1 + side * r * np.array([-u1[1], u1[0]])
        a0 = math.atan2(*(t1 - centre)[::-1])
        steps = max(2, math.ceil(phi / ARC_STEP))
        ang = a0 + side * np.linspace(0.0, phi, steps + 1)
        arc = centre + r * np.column_stack([np.cos(ang), np.sin(ang)])
        arc[0], arc[-1] = t1, t2
        corner = np.array([t1, v, t2])
        if len(self._labels(np.vstack([self._sample(corner), self._sample(arc)]))) != 1:
            return None
        old = self._clearance(shapely.LineString(corner))
        if self._clearance(shapely.LineString(arc)) < min(old, self.required):
            return None
        return [tuple(map(float, p)) for p in arc]

    def polyline(self, pts: Sequence[Point2]) -> list[Point2]:
        """The open polyline ``pts`` with its interior corners rounded."""
        out = [pts[0]]
        for k in range(1, len(pts) - 1):
            arc = self.arc(pts[k - 1], pts[k], pts[k + 1])
            out.extend(arc if arc is not None else [pts[k]])
        out.append(pts[-1])
        return dedupe(out)[0]


def _loop_form(prefix: list[Point2], suffix: list[Point2], labels: dict, ws: Workspace
               ) -> tuple[list[Point2], list[Point2]]:
    """The same infinite path with its loop starting at a suffix point outside every
    corridor (where possible), then at the middle of that point's outgoing leg: a loop start
    that no corridor run and no corner contains."""
    names = {c.name for c in _corridors(ws)}
    j = next((i for i, p in enumerate(suffix) if not labels.get(p, frozenset()) & names), 0)
    prefix = prefix + suffix[:j]
    loop = suffix[j:] + suffix[:j]
    mid = tuple(float(x) for x in (np.asarray(loop[0]) + np.asarray(loop[1])) / 2)
    return prefix + [loop[0]], [mid, *loop[1:], loop[0]]


def _smoothed(ws: Workspace, lasso: LassoPath, labels: dict, relaxed: bool, required: float,
              corners: bool) -> LassoPath:
    """The lasso moved onto corridor middles and, with ``corners``, with its corners
    rounded."""
    start, prefix, suffix = lasso.start, list(lasso.prefix), list(lasso.cycle)
    if lasso.recurs:
        prefix, suffix = _loop_form(prefix, suffix, labels, ws)

    def moved(pts: list[Point2]) -> list[Point2]:
        lbl = [labels.get(p, frozenset()) for p in pts]
        return _onto_midlines(ws, pts, lbl)

    rounder = _Corners(ws, ws.vehicle.v_cruise / ws.vehicle.omega_max, relaxed, required)
    if lasso.recurs:
        head = moved([start, *prefix])
        loop = moved(suffix)
        loop = loop + [loop[0]] if loop[-1] != loop[0] else loop
        if corners:
            head = rounder.polyline(head + [loop[0]])[:-1]
            loop = rounder.polyline(loop)
        return replace(lasso, prefix=tuple(head[1:]), cycle=tuple(loop[:-1]))
    head = moved([start, *prefix, *suffix[:1]])
    if corners:
        head = rounder.polyline(head)
    return replace(lasso, prefix=tuple(head[1:-1]), cycle=tuple(head[-1:]))


def _verify(ws: Workspace, formula, lasso: LassoPath, required: float, relaxed: bool
            ) -> Verification:
    return verify_lasso(ws, formula, lasso.start, lasso.prefix, lasso.cycle,
                        required=required, relaxed=relaxed)


def _as_good(new, old, required: float) -> bool:
    """True when a verification ``new`` is no worse than the plan's own ``old``."""
    if not new.word and (old is None or old.word):
        return False
    floor = required if old is None else min(required, old.deciding_clearance)
    return new.deciding_clearance >= floor - 1e-9


def tracked_path(ws: Workspace, result: Planned | None, laps: int = 1, smooth: bool = True
                 ) -> TrackedPath:
    """Return the path the closed loop tracks for a plan or replan ``result`` (its path,
    from the start of ``ws``, the cycle flown ``laps`` times), moved onto corridor middles
    and rounded (see the module's notes) when ``smooth`` and it verifies against its
    ``formula`` (labels with physical radii when ``relaxed``).

    A plan without waypoints (or None) is the start alone.

    >>> from ltlplan.planning.replan import Replan
    >>> from ltlplan.paths.waypoints import Waypoint
    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5}})
    >>> wps = (Waypoint(0.5, 0.5, (), "prefix"), Waypoint(3.5, 0.5, (), "suffix"))
    >>> tracked_path(ws, Replan("feasible", "", wps)).s.tolist()
    [0.0, 3.0]
    """
    start = (float(ws.start[0]), float(ws.start[1]))
    if result is None:
        return _build(ws, LassoPath(start, cycle=(start,), laps=laps), False, False, None)
    relaxed = bool(result.relaxed)
    lasso = replace(result.path, start=start, laps=laps).deduped()
    if not lasso.cycle:
        return _build(ws, replace(lasso, cycle=(start,)), relaxed, False, None)
    plain = _build(ws, lasso, relaxed, False, None)
    formula = result.formula
    if not smooth or formula is None:
        return plain
    required = robustness.inflation(ws)
    labels = {(w.x, w.y): frozenset(w.labels) for w in result.waypoints}
    old = _verify(ws, formula, lasso, required, relaxed)
    for corners in (True, False):
        moved = _smoothed(ws, lasso, labels, relaxed, required, corners)
        if moved == lasso:
            continue
        new = _verify(ws, formula, moved, required, relaxed)
        if _as_good(new, old, required):
            return _build(ws, moved, relaxed, True, True)
    return replace(plain, verified=bool(old.ok))


def margin_depths(ws: Workspace, points) -> dict[str, float]:
    """Return, per obstacle whose bare safety radius the polyline ``points`` enters, how deep
    (safety radius minus the least distance from the polyline to its core, metres).

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "t", "center": [2, 2], "radius": 0.5, "safety_radius": 1}]})
    >>> margin_depths(ws, [(0, 1.5), (4, 1.5)])
    {'t': 0.5}
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return {e.obstacle: float(e.depth) for e in margin_entries(ws, pts)}

"""The path the closed loop tracks: the plan's waypoints as one polyline (the prefix from the
start, then the suffix as a closed loop flown ``laps`` times), moved where it has room.

Where the plan runs inside an inspection corridor (a :class:`~ltlplan.geometry.Corridor`
region held over several waypoints, as ``span U span_end`` demands), the stretch is moved
onto the corridor's middle (its stand-off line), out and back where the plan turns in it,
each turn back a tube deep in the stretch it turns in (the plan's may touch an end cap's
edge); then every corner is rounded by an arc of the turn radius v_cruise / omega_max
(smaller where the legs are short) wherever the arc keeps the corner's labels and
clearance. A reach-and-stay end the vehicle could not stop at as it comes (a goal on an
obstacle's body) is moved within its goal and approached along a heading that keeps the
barriers' look-ahead point clear. The result is verified as a lasso
(:func:`ltlplan.paths.verify.verify_lasso`: its exact label word by Spot, its clearance) and
kept only when it is as good as the plan's own path; otherwise the corridor moves alone are
tried, then the plan's waypoints as they are.

The flight stops and turns in place at every corner sharper than a right angle and at every
corner of more than 45 deg left unrounded (:attr:`TrackedPath.stops`): cutting those is what
the rounding was refused for. Its goals are the regions the path enters a tube deep.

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
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.lasso import LassoPath, Planned, dedupe
from ltlplan.paths.verify import Verification, letter_runs, margin_entries, verify_lasso
from ltlplan.workspace import Workspace

__all__ = [
    "TrackedPath",
    "cut_corners",
    "labels_3d",
    "margin_depths",
    "path_goals",
    "path_goals_3d",
    "tracked_path",
    "tracked_path_3d",
]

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
    #: the vertices (indices into ``points``) the vehicle stops and turns at although they
    #: are not sharper than a right angle: corners left sharp that the follower's carrot
    #: would cut across a region's edge
    stops: tuple[int, ...] = ()
    #: the regions the path enters at least the tube (the inflation) deep, in order
    goals: tuple[frozenset[str], ...] = ()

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
                       lasso.prefix, lasso.cycle, smoothed, verified, cut_corners(pts),
                       path_goals(ws, pts, robustness.inflation(ws)))


def path_goals(ws: Workspace, points, depth: float = 0.0, step: float = 0.05
               ) -> tuple[frozenset[str], ...]:
    """Return the regions the polyline ``points`` enters at least ``depth`` deep, in the
    order it gains them (read every ``step`` metres): what a flight along it within a tube
    of that radius enters for sure. An entry shallower than the tube is no goal: a flight
    may pass beside it, and the formula's own check judges whether it mattered.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 6], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "regions": [{"name": "a", "rect": {"min": [1, 0], "max": [2, 2]}},
    ...                 {"name": "b", "rect": {"min": [3, 0.9], "max": [4, 2]}}]})
    >>> path_goals(ws, [(0, 1), (5, 1)]), path_goals(ws, [(0, 1), (5, 1)], depth=0.2)
    ((frozenset({'a'}), frozenset({'b'})), (frozenset({'a'}),))
    """
    x, y = _dense(np.asarray(points, dtype=float).reshape(-1, 2), step).T
    names = [r.name for r in ws.regions]
    inside = np.column_stack([
        shapely.contains_xy(shapely.buffer(r.shape.geometry, -depth), x, y) if depth > 0
        else shapely.intersects_xy(r.shape.geometry, x, y) for r in ws.regions]
    ) if names else np.zeros((len(x), 0), dtype=bool)
    return _gains(names, inside)


def _dense(pts: np.ndarray, step: float) -> np.ndarray:
    """The polyline ``pts`` (N, d) sampled every ``step`` metres or closer, vertices kept."""
    d = np.diff(pts, axis=0)
    # hypot in the plane: the same leg lengths (and sample counts) as ever on 2-D sites
    legs = np.hypot(*d.T) if pts.shape[1] == 2 else np.linalg.norm(d, axis=1)
    dense = [pts[:1]]
    for a, b, n in zip(pts[:-1], pts[1:], np.ceil(legs / step).astype(int), strict=True):
        dense.append(a + np.linspace(0.0, 1.0, max(n, 1) + 1)[1:, None] * (b - a))
    return np.vstack(dense)


def _gains(names: list[str], inside: np.ndarray) -> tuple[frozenset[str], ...]:
    """The regions gained along samples (``inside`` (n, regions)), in order."""
    goals, previous = [], frozenset()
    for k in np.flatnonzero(np.r_[True, np.any(np.diff(inside, axis=0), axis=1)]):
        here = frozenset(n for n, hit in zip(names, inside[k], strict=True) if hit)
        if here - previous:
            goals.append(frozenset(here - previous))
        previous = here
    return tuple(goals)


def cut_corners(points) -> tuple[int, ...]:
    """Return the interior vertices of the polyline ``points`` that turn by more than
    ``MIN_STOP`` and at most ``MAX_ROUND``: corners the path was not rounded at (its arcs
    turn by ``ARC_STEP`` a vertex) because an arc there would change the word or the
    clearance, or find no room. Cutting them is what the rounding was refused for, so they
    are stops (sharper corners are stops anyway); the follower cuts gentler ones.

    >>> cut_corners([(0, 0), (3, 0), (3, 3), (4, 4), (0, 4)])  # 90, 45 and 135 degrees
    (1,)
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 3:
        return ()
    d1, d2 = pts[1:-1] - pts[:-2], pts[2:] - pts[1:-1]
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    phi = np.abs(np.arctan2(cross, (d1 * d2).sum(axis=1)))
    used = (np.hypot(*d1.T) > 0) & (np.hypot(*d2.T) > 0)
    return tuple(int(k) + 1 for k in np.flatnonzero(used & (phi > MIN_STOP)
                                                     & (phi <= MAX_ROUND + 1e-6)))


#: Corners turning more than this (radians) are not rounded: the vehicle stops and turns
#: there (a tighter arc folds the path back within the follower's carrot).
MAX_ROUND = math.radians(90.0)
#: A corner is rounded with at least this share of the turn radius, or not at all.
MIN_RADIUS_SHARE = 0.5
#: Angular step of the rounding arcs (radians).
ARC_STEP = math.radians(7.5)
#: Corners turning by this much or less (radians; an 8-connected grid's diagonal step)
#: are cut by the follower; sharper ones the path leaves unrounded are stops.
MIN_STOP = math.radians(45.0) + 1e-6
#: Beyond the tube, how far the look-ahead point is kept from an obstacle where the vehicle
#: stops at a path's end or turns in place before it (metres), the widest that fits first:
#: the stop is reached within a few centimetres, under noise, and the barriers of the
#: physical radii hold a larger margin than the tube's (risk_hard).
LANDING_MARGINS = (0.1, 0.05, 0.02)
#: How much deeper than the tube a fold (a turn back inside a corridor) lies in the stretch
#: of the corridor's middle that holds the regions the plan visits there (metres): the
#: follower passes a stop within 5 cm of it, and the turn in place moves the body a little.
FOLD_SLACK = 0.1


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


def _turns(u: Sequence[float], min_turn: float) -> list[tuple[float, int]]:
    """The arc parameters where a walk along ``u`` turns back (by more than ``min_turn``),
    with its first and last, each with the index of the point it comes from: the monotone
    pieces to fly along a midline.

    >>> _turns([0.0, 1.0, 2.0, 1.0, 0.5], 0.5)
    [(0.0, 0), (2.0, 2), (0.5, 4)]
    """
    keys = [(u[0], 0)]
    direction = 0.0
    for i, x in enumerate(u[1:], 1):
        d = x - keys[-1][0]
        if direction == 0.0:
            if abs(d) > 0.0:
                direction = math.copysign(1.0, d)
                keys.append((x, i))
        elif d * direction >= 0.0:
            keys[-1] = (x, i)
        elif abs(d) > min_turn:
            direction = -direction
            keys.append((x, i))
    return keys


@dataclass(frozen=True)
class _Midline:
    """How runs inside corridors are moved onto their middles: the site, its labels
    (physical radii when ``relaxed``), how deep a fold must lie in its stretch, and whether
    a run keeps its own first and last points (``keep_ends``: the legs into and out of the
    corridor stay the plan's, where moving them alone would cut a margin)."""

    ws: Workspace
    relaxed: bool
    depth: float
    keep_ends: bool = False

    def stretches(self, line) -> list[tuple[float, float, frozenset[str]]]:
        """The midline ``line`` cut where its regions change: (from, to, regions) in arc
        length, touches left out."""
        names = {r.name for r in self.ws.regions}
        out, at = [], 0.0
        for letter, metres in letter_runs(self.ws, shapely.get_coordinates(line),
                                          relaxed=self.relaxed):
            if metres > 0.0:
                out.append((at, at + metres, frozenset(letter) & names))
            at += metres
        return out

    def deepened(self, keys: list[tuple[float, int]], wants: list[frozenset[str]], line
                 ) -> list[float]:
        """The keys with every fold (a turn back, not the run's ends) moved into the
        stretch of the midline carrying the regions the plan holds there (``wants``, per
        point), the nearest such stretch: at least ``depth`` from both of its ends, or at
        its middle when it is shorter; a fold that would then no longer turn back stays."""
        us = [u for u, _ in keys]
        if len(keys) < 3:
            return us
        stretches = self.stretches(line)
        for k in range(1, len(keys) - 1):
            u, want = us[k], wants[keys[k][1]]
            fits = [(lo, hi) for lo, hi, regions in stretches if regions == want]
            if not fits:
                continue
            lo, hi = min(fits, key=lambda f: max(f[0] - u, u - f[1], 0.0))
            moved = (lo + hi) / 2 if hi - lo < 2 * self.depth else min(
                max(u, lo + self.depth), hi - self.depth)
            side = math.copysign(1.0, u - us[k - 1])
            if (moved - us[k - 1]) * side > 0.0 and (moved - us[k + 1]) * side > 0.0:
                us[k] = moved
        return us

    def run(self, region, pts: Sequence[Point2], labels: Sequence[frozenset[str]]
            ) -> list[Point2]:
        """The points of a run of waypoints inside a corridor, moved onto its middle."""
        line = shapely.LineString(region.shape.midline())
        u = [line.project(shapely.Point(p)) for p in pts]
        names = {r.name for r in self.ws.regions}
        keys = self.deepened(_turns(u, self.ws.resolution), [lt & names for lt in labels],
                             line)
        out: list[Point2] = []
        for a, b in itertools.pairwise(keys):
            out.extend(tuple(map(float, q))
                       for q in shapely.get_coordinates(substring(line, a, b)))
        if len(keys) == 1:
            out.append(tuple(map(float, shapely.get_coordinates(line.interpolate(keys[0]))[0])))
        if self.keep_ends:
            out = [tuple(pts[0]), *out, tuple(pts[-1])]
        return dedupe(out)[0]


def _onto_midlines(mid: _Midline, pts: Sequence[Point2], labels: Sequence[frozenset[str]]
                   ) -> list[Point2]:
    """``pts`` with every run of two or more consecutive points inside one corridor moved
    onto that corridor's middle (:meth:`_Midline.run`)."""
    corridors = _corridors(mid.ws)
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
            out.extend(mid.run(region, pts[i:j + 1], labels[i:j + 1]))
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
              corners: bool, keep_ends: bool = False) -> LassoPath:
    """The lasso moved onto corridor middles (each run keeping its own ends with
    ``keep_ends``) and, with ``corners``, with its corners rounded."""
    start, prefix, suffix = lasso.start, list(lasso.prefix), list(lasso.cycle)
    if lasso.recurs:
        prefix, suffix = _loop_form(prefix, suffix, labels, ws)
        # the loop's new first point, mid-leg, holds what both ends of its leg hold: inside
        # one corridor it is moved onto the middle with them, not left as a dent
        ends = (labels.get(suffix[-1], frozenset()), labels.get(suffix[1 % len(suffix)],
                                                                  frozenset()))
        labels = {**labels, suffix[0]: ends[0] & ends[1]}

    mid = _Midline(ws, relaxed, required + FOLD_SLACK, keep_ends)

    def moved(pts: list[Point2]) -> list[Point2]:
        return _onto_midlines(mid, pts, [labels.get(p, frozenset()) for p in pts])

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


class _Landing:
    """Where the vehicle can stop and turn near obstacles. Its barriers hold the look-ahead
    point q = p + lookahead * heading at the radius in force plus the tube from each core,
    so a body stopped facing an obstacle keeps a look-ahead more than the plan's clearance,
    and one turning in place a look-ahead more again (q sweeps a circle round it)."""

    def __init__(self, ws: Workspace, relaxed: bool, tube: float, margin: float) -> None:
        self.ws, self.look = ws, ws.vehicle.lookahead
        self.need = [ob.keep_out(relaxed) + tube + margin for ob in ws.obstacles]

    def room(self, a, b=None) -> float:
        """The least clearance of the segment a-b (the point a) beyond what q needs."""
        geom = shapely.Point(a) if b is None else shapely.LineString([a, b])
        return min(float(shapely.distance(ob.geometry, geom)) - need
                   for ob, need in zip(self.ws.obstacles, self.need, strict=True))

    def approach(self, turn_at: np.ndarray, end: np.ndarray, heading: np.ndarray
                 ) -> np.ndarray | None:
        """The point from which the vehicle, turned in place there, reaches ``end`` along
        ``heading`` with q (a look-ahead ahead of the body) clear all the way, from
        ``turn_at`` on (the nearest such point first), or None."""
        xmin, ymin, xmax, ymax = self.ws.bounds
        reach = max(self.ws.vehicle.v_cruise / self.ws.vehicle.omega_max, 2 * self.look)
        for length in reach * np.arange(1.0, 5.0):
            a = end - length * heading
            if not (xmin <= a[0] <= xmax and ymin <= a[1] <= ymax):
                continue
            d = a - turn_at
            on = d / max(float(np.hypot(*d)), 1e-12)
            ahead, leg = self.look * heading, self.look * on
            if (self.room(a) >= self.look and self.room(a + ahead, end + ahead) >= 0
                    and self.room(turn_at + leg, a + leg) >= 0):
                return a
        return None

    def spare(self, points: np.ndarray) -> np.ndarray:
        """Per point (n, 2), how much further q is from every obstacle than it needs when
        the body stops there facing along the obstacle (its best heading)."""
        pts = shapely.points(points)
        return np.min([np.hypot(shapely.distance(ob.geometry, pts), self.look) - need
                       for ob, need in zip(self.ws.obstacles, self.need, strict=True)], axis=0)

    def deeper_end(self, lasso: LassoPath, relaxed: bool, want: float) -> LassoPath | None:
        """The reach-and-stay ``lasso`` with its end moved, within the regions it ends in
        (the same labels), to where the least of its depth in them (up to ``want``) and its
        spare clearance is largest, the nearest such point: a plan's end is often a
        centimetre inside its goal, beside the obstacle the goal hugs; None when that
        gains nothing."""
        if lasso.recurs or lasso.start is None:
            return None
        end = lasso.cycle[0]
        here = labels_at(self.ws.obstacles, self.ws.regions, [end], relaxed)[0]
        shapes = [r.shape.geometry for r in self.ws.regions if r.name in here]
        if not shapes:
            return None
        area = shapely.intersection_all(shapes)
        step = min(self.ws.resolution / 4, want / 4)
        offs = np.arange(-2 * want, 2 * want + step / 2, step)
        e = np.asarray(end, dtype=float)
        # the line of the last leg first (a corridor's middle stays its middle), then a grid
        before = [np.asarray(p, dtype=float) for p in (lasso.start, *lasso.prefix) if p != end]
        u = e - before[-1] if before else np.zeros(2)
        u = u / max(float(np.hypot(*u)), 1e-12)
        fine = np.arange(-2 * want, 2 * want + step / 8, step / 4)
        grid = np.vstack([e + fine[:, None] * u,
                          e + np.stack(np.meshgrid(offs, offs), -1).reshape(-1, 2)])
        inside = shapely.contains_xy(area, grid[:, 0], grid[:, 1])
        cand = np.vstack([e[None], grid[inside]])
        same = np.array([lt == here for lt in labels_at(self.ws.obstacles, self.ws.regions,
                                                         cand, relaxed)])
        depth = np.minimum(shapely.distance(area.boundary, shapely.points(cand)), want)
        spare = self.spare(cand) if self.ws.obstacles else np.full(len(cand), want)
        score = np.where(same, np.minimum(depth, np.minimum(spare, want)), -np.inf)
        gap = np.hypot(*(cand - e).T)
        best = int(np.lexsort((gap, -np.round(score, 9)))[0])
        if best == 0 or score[best] <= score[0] + 1e-3:
            return None
        new = tuple(map(float, cand[best]))
        prefix = tuple(p for p in lasso.prefix if p != end)
        return replace(lasso, prefix=prefix, cycle=(new,))

    def stops_at_end(self, lasso: LassoPath) -> bool:
        """True when the vehicle can stop at the end of the reach-and-stay ``lasso`` as it
        comes (or the lasso is no such path)."""
        if lasso.recurs or not self.ws.obstacles or lasso.start is None:
            return True
        end = np.asarray(lasso.cycle[0], dtype=float)
        before = [np.asarray(p, dtype=float) for p in (lasso.start, *lasso.prefix)]
        before = [v for v in before if not np.array_equal(v, end)]
        if not before:
            return True
        last = end - before[-1]
        return self.room(end + self.look * last / float(np.hypot(*last))) >= 0

    def path(self, lasso: LassoPath) -> LassoPath | None:
        """The reach-and-stay ``lasso`` with its last approach replaced, when the vehicle
        cannot stop at its end as it comes: from the last vertex where it can turn in place,
        to a point it can turn in place at, then straight to the end along the heading
        nearest the old one at which q stays clear; None when no change is needed or
        none is found."""
        if self.stops_at_end(lasso):
            return None
        end = np.asarray(lasso.cycle[0], dtype=float)
        verts = [np.asarray(p, dtype=float) for p in (lasso.start, *lasso.prefix)]
        verts = [v for v in verts if not np.array_equal(v, end)]
        last = end - verts[-1]
        u = last / float(np.hypot(*last))
        turnable = [k for k, v in enumerate(verts) if self.room(v) >= self.look]
        if not turnable:
            return None
        j = turnable[-1]
        for dev in np.radians(np.arange(15.0, 91.0, 15.0)):
            for sign in (1.0, -1.0):
                c, s = math.cos(sign * dev), math.sin(sign * dev)
                heading = np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])
                a = self.approach(verts[j], end, heading)
                if a is not None:
                    head = tuple(tuple(map(float, v)) for v in verts[1:j + 1])
                    return replace(lasso, prefix=(*head, tuple(map(float, a))))
        return None


def _landed(ws: Workspace, lasso: LassoPath, relaxed: bool, tube: float) -> LassoPath | None:
    """The reach-and-stay ``lasso``, when the vehicle cannot stop at its end as it comes
    (with the widest of ``LANDING_MARGINS``), with that end deeper in its goal and further
    from the obstacles (:meth:`_Landing.deeper_end`) and its approach replaced
    (:meth:`_Landing.path`, with the widest margin that needs no change or finds one);
    None: the path's own."""
    if any(r.moving for r in ws.regions):
        return None  # a moving target's meeting place is the flight's to choose (issue 14)
    widest = _Landing(ws, relaxed, tube, LANDING_MARGINS[0])
    if widest.stops_at_end(lasso):
        return None
    deeper = _Landing(ws, relaxed, tube, LANDING_MARGINS[1]).deeper_end(
        lasso, relaxed, tube + FOLD_SLACK)
    lasso = deeper or lasso
    for margin in LANDING_MARGINS:
        landing = _Landing(ws, relaxed, tube, margin)
        if landing.stops_at_end(lasso):
            return deeper
        landed = landing.path(lasso)
        if landed is not None:
            return landed
    return deeper


def _verify(ws: Workspace, formula, lasso: LassoPath, required: float, relaxed: bool
            ) -> Verification:
    # the robust word, as the planner read it, when the formula is one (a replan's resumed
    # automaton has no polarity to read regions through the tube by)
    polarity = (spot_tool.polarities(spot_tool.parse_formula(formula))
                if isinstance(formula, str) else None)
    return verify_lasso(ws, formula, lasso.start, lasso.prefix, lasso.cycle,
                        required=required, relaxed=relaxed,
                        tube=required if polarity is not None else 0.0, polarity=polarity)


def _as_good(new, old, required: float) -> bool:
    """True when a verification ``new`` is no worse than the plan's own ``old``."""
    if not new.word and (old is None or old.word):
        return False
    if new.shallow and (old is None or not old.shallow):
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
    chosen = None
    # the legs into and out of a corridor are the plan's own only when moving them too
    # would cut a margin (they join the middle at a point the plan did not choose)
    for corners, keep_ends in ((True, False), (False, False), (True, True), (False, True)):
        moved = _smoothed(ws, lasso, labels, relaxed, required, corners, keep_ends)
        if moved != lasso and _as_good(_verify(ws, formula, moved, required, relaxed), old,
                                       required):
            chosen = moved
            break
    landed = _landed(ws, chosen or lasso, relaxed, required)
    if landed is not None and _as_good(_verify(ws, formula, landed, required, relaxed), old,
                                       required):
        chosen = landed
    if chosen is None:
        return replace(plain, verified=bool(old.ok))
    return _build(ws, chosen, relaxed, True, True)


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


def path_goals_3d(ws: Workspace, points, depth: float = 0.0, step: float = 0.05
                  ) -> tuple[frozenset[str], ...]:
    """Return the regions the 3-D polyline ``points`` (N, 3) enters at least ``depth`` deep
    (:func:`ltlplan.geometry.solids.region_depth`, a region's z band included), in the order
    it gains them (read every ``step`` metres): :func:`path_goals` in 3-D."""
    from ltlplan.geometry.solids import region_depth

    at = _dense(np.asarray(points, dtype=float).reshape(-1, 3), step)
    names = [r.name for r in ws.regions]
    inside = np.column_stack([np.asarray(region_depth(r, at)) >= max(depth, 0.0)
                              for r in ws.regions]) if names else np.zeros((len(at), 0), bool)
    return _gains(names, inside)


def solid_velocity(solid) -> np.ndarray:
    """The velocity (3,) of a solid: its obstacle's plan-view ``velocity`` (a moving prism,
    a cylinder without a height), else 0."""
    v = getattr(getattr(solid, "source", None), "velocity", None) or (0.0, 0.0)
    return np.array([float(v[0]), float(v[1]), 0.0])


def solid_distance_at(solid, points, t=0.0) -> np.ndarray:
    """The 3-D distances of ``points`` (n, 3) to ``solid`` where it is at the times ``t``
    (a number or (n,)): a moving solid's points moved back by its velocity times t."""
    w = solid_velocity(solid)
    if not w.any():
        return np.asarray(solid.distance(points))
    back = np.asarray(t, dtype=float).reshape(-1, 1) * w
    return np.asarray(solid.distance(np.asarray(points, dtype=float) - back))


def labels_3d(ws: Workspace, points, solids=None, relaxed: bool = False, t=None
              ) -> list[tuple[str, ...]]:
    """Return, for each 3-D point of ``points`` (n, 3), the sorted tuple of APs that hold
    there: a region where its 3-D depth (:func:`ltlplan.geometry.solids.region_depth`, its
    z band included) is >= 0; an obstacle (and ``obs``) where the 3-D distance to its solid
    is below its safety radius (a relaxable one's physical radius when ``relaxed``), as
    :func:`ltlplan.paths.verify3d.path_letters3d` reads them; a moving obstacle where it is
    at the points' times ``t`` (None: 0). ``solids`` default to
    :func:`ltlplan.geometry.solids.solids_of`."""
    from ltlplan.geometry.solids import region_depth, solids_of

    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    on: dict[str, np.ndarray] = {}
    for region in ws.regions:
        on[region.name] = np.asarray(region_depth(region, pts)) >= 0.0
    hit = np.zeros(len(pts), dtype=bool)
    for solid in (solids_of(ws) if solids is None else solids):
        if solid.kind == "region":
            continue
        # as the 3-D verifier reads them (ltlplan.paths.verify3d)
        radius = (solid.physical_radius if relaxed and solid.relaxable
                  else solid.safety_radius)
        inside = solid_distance_at(solid, pts, 0.0 if t is None else t) < radius
        on[solid.name] = on.get(solid.name, np.zeros(len(pts), bool)) | inside
        hit |= inside
    if hit.any():
        on["obs"] = hit
    names = sorted(on)
    return [tuple(n for n in names if on[n][i]) for i in range(len(pts))]


def tracked_path_3d(ws: Workspace, result: Planned | None, laps: int = 1) -> TrackedPath:
    """Return the 3-D path the closed loop tracks on a 3-D site: the plan's waypoints with
    their z (:class:`~ltlplan.paths.lasso.LassoPath` points (x, y, z); a waypoint without
    z at the start's altitude) from the 3-D start (``ws.start3``), the cycle flown ``laps``
    times; ``points`` (N, 3), ``s`` the 3-D arc lengths. Not smoothed: the corridor middles and rounded corners of :func:`tracked_path`
    are plan-view constructions (a 3-D plan's corridor legs are the planner's own)."""
    start = tuple(float(v) for v in ws.start3)
    if result is None or not getattr(result, "waypoints", None):
        pts, lap, prefix, cycle = np.array([start]), None, (), (start,)
    else:
        # a waypoint without z (a plan made in the plane) is flown at the start's altitude
        wps = [w if getattr(w, "z", None) is not None else replace(w, z=start[2])
               for w in result.waypoints]
        lasso = LassoPath.of(wps, start, laps, z=True).deduped()
        pts, lap = lasso.polyline()
        prefix, cycle = lasso.prefix, lasso.cycle
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    labels = tuple(labels_3d(ws, pts, relaxed=bool(getattr(result, "relaxed", False))))
    return TrackedPath(pts, s, labels, None if lap is None else float(s[lap]), laps, prefix,
                       cycle, goals=path_goals_3d(ws, pts, robustness.inflation(ws)))

"""Exact geometry along a polyline: where each shape holds on each straight leg, and how near
each obstacle's core comes, in closed form, never by sampling.

Along each leg the set of parameters ``t`` in [0, 1] where a shape holds is computed exactly:

- an obstacle's zone (distance to the core *strictly* below the radius in force) is a union of
  capsules, one per core segment (a disc for a point core); each capsule is convex, so on a
  leg it holds on one open interval, found by quadratic formulas (the end discs) and
  half-plane clipping (the band between them);
- a region disc (closed) by the quadratic formula, a rectangle (closed) by clipping;
- any other region shape (polygons, corridors) from the leg's crossings with every ring edge
  of its ``geometry``: the sub-intervals between crossings are tested at their midpoints with
  ``contains`` (the truth), and a crossing itself lies on the boundary, so inside.

On each leg every shape's interval ends are merged into breakpoints, and the letter is read at
every breakpoint and at the midpoint of every open sub-interval between them: a tangent touch
of a closed region is a letter of zero length; a tangent touch of an (open) obstacle zone is
none (:func:`label_runs`; the letters are those :func:`~ltlplan.geometry.labels.labels_at`
gives at a point). Shapes are prefiltered by bounding boxes with a shapely ``STRtree`` and
every formula is evaluated with numpy over all (leg, shape) pairs at once, so thousands of
legs on a site with hundreds of shapes stay fast.

Distances are exact segment-to-core distances (:func:`closest_approach`,
:func:`zone_entries`). Everything here reads shapes only (obstacles, regions, AP names): the
site and the verdict are :mod:`ltlplan.paths.verify`'s.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely

from ltlplan.geometry.labels import OBS
from ltlplan.geometry.shapes import Disc, Obstacle, PolygonObstacle, Rect, Region

__all__ = ["SNAP", "Legs", "closest_approach", "label_runs", "zone_entries"]

_EMPTY = np.zeros(0)
_NO_INT = np.zeros(0, dtype=np.int64)


# ================================================================ legs and candidate pairs


def _legs(points, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Return the legs' start points A (n, 2) and directions D = B - A (n, 2)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        raise ValueError("a path needs at least one point")
    if len(pts) == 1 or closed:  # one point alone is a leg of length 0 (hovering)
        return pts, np.roll(pts, -1, axis=0) - pts
    return pts[:-1], pts[1:] - pts[:-1]


def _envelopes(boxes: np.ndarray):
    """Return geometries whose envelopes are the boxes (n, 4); degenerate boxes included
    (an STRtree drops a degenerate polygon, never a pair of points)."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    return shapely.multipoints(np.stack([boxes[:, :2], boxes[:, 2:]], axis=1))


def _leg_boxes(A: np.ndarray, D: np.ndarray) -> np.ndarray:
    B = A + D
    return np.hstack([np.minimum(A, B), np.maximum(A, B)])


#: Metres added to every box before the prefilter: a vertex that rounds 1e-17 m off a leg's
#: box must still reach the crossing test and its slack.
_BOX_PAD = 1e-9


def _pairs(tree, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (leg, box) index pairs whose bounding boxes meet; ``tree`` holds the legs."""
    if len(boxes) == 0:
        return _NO_INT, _NO_INT
    boxes = np.asarray(boxes, dtype=float) + np.array([-1, -1, 1, 1]) * _BOX_PAD
    box_idx, leg_idx = tree.query(_envelopes(boxes))
    return leg_idx.astype(np.int64), box_idx.astype(np.int64)


class Legs:
    """A polyline's straight legs: start points ``A`` (n, 2), directions ``D = B - A``
    (n, 2), and an STRtree of their boxes that every shape is prefiltered against.

    ``closed`` adds the leg from the last point back to the first; one point alone is one
    leg of length 0 (hovering).

    >>> legs = Legs([(0, 0), (2, 0), (2, 1)])
    >>> legs.A.tolist(), legs.D.tolist(), len(Legs([(0, 0), (2, 0)], closed=True))
    ([[0.0, 0.0], [2.0, 0.0]], [[2.0, 0.0], [0.0, 1.0]], 2)
    """

    def __init__(self, points, closed: bool = False):
        self.A, self.D = _legs(points, closed)
        self.closed = closed
        self.tree = shapely.STRtree(_envelopes(_leg_boxes(self.A, self.D)))

    def __len__(self) -> int:
        return len(self.A)


# ================================================================ intervals along a leg


def _quadratic(A, D, C, r, strict: bool) -> tuple[np.ndarray, np.ndarray]:
    """Return per row the parameters (lo, hi) where |A + t D - C| < r (<= r unless
    ``strict``); (nan, nan) where nowhere, (-inf, inf) for a degenerate leg inside."""
    w = A - C
    a = np.einsum("ij,ij->i", D, D)
    b = np.einsum("ij,ij->i", D, w)
    c = np.einsum("ij,ij->i", w, w) - r * r
    disc = b * b - a * c
    hit = (disc > 0) if strict else (disc >= 0)
    moving = a > 0
    root = np.sqrt(np.where(hit & moving, disc, 0.0))
    # the stable pair of roots: no cancellation between -b and the root
    q = -(b + np.copysign(root, b))
    safe_q = np.where(q != 0, q, 1.0)
    safe_a = np.where(moving, a, 1.0)
    t1, t2 = q / safe_a, np.where(q != 0, c / safe_q, 0.0)
    lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
    still = (c < 0) if strict else (c <= 0)
    lo = np.where(moving, np.where(hit, lo, np.nan), np.where(still, -np.inf, np.nan))
    hi = np.where(moving, np.where(hit, hi, np.nan), np.where(still, np.inf, np.nan))
    return lo, hi


def _clip(p, q, lo, hi, strict: bool) -> tuple[np.ndarray, np.ndarray]:
    """Return per row the parameters (t0, t1) where lo <= p + t q <= hi (strictly when
    ``strict``): all t (-inf, inf), or none (nan, nan), where q is 0."""
    safe = np.where(q != 0, q, 1.0)
    a, b = (lo - p) / safe, (hi - p) / safe
    t0, t1 = np.minimum(a, b), np.maximum(a, b)
    inside = ((lo < p) & (p < hi)) if strict else ((lo <= p) & (p <= hi))
    flat = q == 0
    t0 = np.where(flat, np.where(inside, -np.inf, np.nan), t0)
    t1 = np.where(flat, np.where(inside, np.inf, np.nan), t1)
    return t0, t1


def _meet(intervals, strict: bool) -> tuple[np.ndarray, np.ndarray]:
    """Return the intersection of per-row intervals ((lo, hi), ...); nan where empty."""
    lo = np.max([iv[0] for iv in intervals], axis=0)
    hi = np.min([iv[1] for iv in intervals], axis=0)
    empty = np.isnan(lo) | np.isnan(hi) | ((lo >= hi) if strict else (lo > hi))
    return np.where(empty, np.nan, lo), np.where(empty, np.nan, hi)


def _capsule(A, D, C, E, r) -> tuple[np.ndarray, np.ndarray]:
    """Return per row the open interval of t where A + t D is strictly within r of the core
    segment C-E (nan where nowhere). The capsule is convex, so the hull of the intervals of
    its two end discs and of the band between them is its interval."""
    parts = [_quadratic(A, D, C, r, True), _quadratic(A, D, E, r, True)]
    axis = E - C
    length = np.hypot(axis[:, 0], axis[:, 1])
    long = length > 0
    if long.any():
        u = axis / np.where(long, length, 1.0)[:, None]
        n = np.column_stack([-u[:, 1], u[:, 0]])
        w = A - C
        across = _clip(np.einsum("ij,ij->i", n, w), np.einsum("ij,ij->i", n, D), -r, r, True)
        along = _clip(np.einsum("ij,ij->i", u, w), np.einsum("ij,ij->i", u, D), 0.0, length,
                      False)
        band = _meet([across, along], True)
        parts.append((np.where(long, band[0], np.nan), np.where(long, band[1], np.nan)))
    lo = np.fmin.reduce([p[0] for p in parts])
    hi = np.fmax.reduce([p[1] for p in parts])
    return lo, hi


@dataclass(frozen=True)
class _Rows:
    """Intervals of parameters along legs: row k says AP ``ap[k]`` holds on leg ``leg[k]``
    for lo < t < hi, and also at the ends when ``closed[k]``."""

    leg: np.ndarray
    ap: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    closed: np.ndarray

    @staticmethod
    def join(parts: Sequence[_Rows]) -> _Rows:
        parts = [p for p in parts if len(p.leg)]
        if not parts:
            return _Rows(_NO_INT, _NO_INT, _EMPTY, _EMPTY, np.zeros(0, dtype=bool))
        return _Rows(*(np.concatenate([getattr(p, f) for p in parts])
                       for f in ("leg", "ap", "lo", "hi", "closed")))


def _rows(leg, ap, lo, hi, closed: bool) -> _Rows:
    keep = ~np.isnan(lo)
    return _Rows(leg[keep], np.asarray(ap)[keep], lo[keep], hi[keep],
                 np.full(int(keep.sum()), closed))


def _cores(obstacles: Sequence[Obstacle], radii: Sequence[float]):
    """Return every core segment (k, 4), its obstacle's index and its radius."""
    if not obstacles:
        return np.zeros((0, 4)), _NO_INT, _EMPTY
    segs = [o.segments() for o in obstacles]
    owner = np.repeat(np.arange(len(obstacles)), [len(s) for s in segs])
    return np.vstack(segs), owner, np.asarray(radii, dtype=float)[owner]


def _core_boxes(cores: np.ndarray, pad: np.ndarray) -> np.ndarray:
    lo = np.minimum(cores[:, :2], cores[:, 2:]) - pad[:, None]
    hi = np.maximum(cores[:, :2], cores[:, 2:]) + pad[:, None]
    return np.hstack([lo, hi])


def _obstacle_intervals(tree, A, D, obstacles, radii) -> tuple[np.ndarray, ...]:
    """Return (leg, obstacle, lo, hi): the open interval of each capsule a leg enters."""
    cores, owner, r = _cores(obstacles, radii)
    leg, k = _pairs(tree, _core_boxes(cores, r))
    lo, hi = _capsule(A[leg], D[leg], cores[k, :2], cores[k, 2:], r[k])
    keep = ~np.isnan(lo)
    return leg[keep], owner[k[keep]], lo[keep], hi[keep]


# ================================================================ region intervals


def _simple_region_rows(tree, A, D, regions, ap_of) -> _Rows:
    """Return the closed intervals of the region discs and rectangles."""
    out = []
    discs = [(k, r) for k, r in enumerate(regions) if type(r.shape) is Disc]
    if discs:
        leg, j = _pairs(tree, np.array([r.shape.bounds for _, r in discs]))
        C = np.array([r.shape.center for _, r in discs], dtype=float)[j]
        R = np.array([r.shape.radius for _, r in discs], dtype=float)[j]
        lo, hi = _quadratic(A[leg], D[leg], C, R, False)
        out.append(_rows(leg, np.array([ap_of[r.name] for _, r in discs])[j], lo, hi, True))
    rects = [(k, r) for k, r in enumerate(regions) if type(r.shape) is Rect]
    if rects:
        box = np.array([r.shape.bounds for _, r in rects], dtype=float)
        leg, j = _pairs(tree, box)
        a, d, b = A[leg], D[leg], box[j]
        ivx = _clip(a[:, 0], d[:, 0], b[:, 0], b[:, 2], False)
        ivy = _clip(a[:, 1], d[:, 1], b[:, 1], b[:, 3], False)
        lo, hi = _meet([ivx, ivy], False)
        out.append(_rows(leg, np.array([ap_of[r.name] for _, r in rects])[j], lo, hi, True))
    return _Rows.join(out)


def _ring_edges(geometry) -> np.ndarray:
    """Return every edge (x0, y0, x1, y1) of a geometry's boundary."""
    edges = [np.zeros((0, 4))]
    for part in shapely.get_parts(shapely.boundary(geometry)):
        xy = shapely.get_coordinates(part)
        if len(xy) > 1:
            edges.append(np.hstack([xy[:-1], xy[1:]]))
    return np.vstack(edges)


#: Relative slack on both parameters of a leg-edge crossing, so that a leg through a vertex
#: meets one of the two edges there, and a leg ending on an edge meets it, whatever the
#: rounding (a crossing found in the slack is moved to the leg's end).
_EDGE_SLACK = 1e-12


def _crossings(A, D, edges) -> tuple[np.ndarray, np.ndarray]:
    """Return per row the parameter along the leg where it meets the edge (nan where not),
    and, for a leg collinear with its edge, the parameters of the edge's two ends."""
    S, F = edges[:, :2], edges[:, 2:] - edges[:, :2]
    w = S - A
    denom = D[:, 0] * F[:, 1] - D[:, 1] * F[:, 0]
    cross_w_f = w[:, 0] * F[:, 1] - w[:, 1] * F[:, 0]
    cross_w_d = w[:, 0] * D[:, 1] - w[:, 1] * D[:, 0]
    safe = np.where(denom != 0, denom, 1.0)
    t, u = cross_w_f / safe, cross_w_d / safe
    ok = ((denom != 0) & (t >= -_EDGE_SLACK) & (t <= 1 + _EDGE_SLACK)
          & (u >= -_EDGE_SLACK) & (u <= 1 + _EDGE_SLACK))
    t = np.where(ok, np.clip(t, 0.0, 1.0), np.nan)
    dd = np.einsum("ij,ij->i", D, D)
    collinear = (denom == 0) & (cross_w_d == 0) & (dd > 0)
    safe_dd = np.where(dd > 0, dd, 1.0)
    ends = np.column_stack([np.einsum("ij,ij->i", w, D), np.einsum("ij,ij->i", w + F, D)])
    ends = ends / safe_dd[:, None]
    ends = np.where(collinear[:, None] & (ends >= 0) & (ends <= 1), ends, np.nan)
    return t, ends


@dataclass(frozen=True)
class _Area:
    """A closed area read from its boundary's edges: the AP index it gives, its shapely
    geometry, its containment test (the truth) and its box."""

    ap: int
    geometry: object
    contains: object
    bounds: tuple[float, float, float, float]


def _region_areas(regions, ap_of) -> list[_Area]:
    """Return every region shape that is neither a disc nor a rectangle, as an area."""
    return [_Area(ap_of[r.name], r.shape.geometry, r.shape.contains, tuple(r.shape.bounds))
            for r in regions if type(r.shape) not in (Disc, Rect)]


def _fill_areas(obstacles) -> list[_Area]:
    """Return the filled polygon of every area obstacle (a wood, a building), its AP index
    being the obstacle's index: its zone is the fill and the capsules round its ring."""
    def inside(geometry):
        return lambda pts: shapely.intersects_xy(geometry, pts[:, 0], pts[:, 1])

    return [_Area(k, o.geometry, inside(o.geometry), tuple(o.geometry.bounds))
            for k, o in enumerate(obstacles) if isinstance(o, PolygonObstacle)]


def _area_rows(tree, A, D, areas: Sequence[_Area]) -> _Rows:
    """Return the closed intervals of the areas, from ring-edge crossings and ``contains``
    at the midpoints between them."""
    if not areas:
        return _Rows.join([])
    edge_list = [_ring_edges(a.geometry) for a in areas]
    edges = np.vstack(edge_list)
    edge_owner = np.repeat(np.arange(len(areas)), [len(e) for e in edge_list])
    n = len(A)
    leg, e = _pairs(tree, np.hstack([np.minimum(edges[:, :2], edges[:, 2:]),
                                     np.maximum(edges[:, :2], edges[:, 2:])]))
    t, ends = _crossings(A[leg], D[leg], edges[e])
    key_cross = np.repeat(edge_owner[e] * n + leg, 3)
    t_cross = np.column_stack([t, ends]).ravel()
    keep = ~np.isnan(t_cross)
    key_cross, t_cross = key_cross[keep], t_cross[keep]
    cand_leg, cand = _pairs(tree, np.array([a.bounds for a in areas], dtype=float))
    key_cand = cand * n + cand_leg
    keys = np.concatenate([key_cand, key_cand, key_cross])
    ts = np.concatenate([np.zeros(len(key_cand)), np.ones(len(key_cand)), t_cross])
    keys, ts = _sorted_unique(keys, ts)
    apn = np.array([a.ap for a in areas], dtype=np.int64)
    # the crossings lie on the boundary, so in the closed shape
    on_edge = _rows(key_cross % n, apn[key_cross // n], t_cross, t_cross, True)
    same = keys[1:] == keys[:-1]
    a_t, b_t = ts[:-1][same], ts[1:][same]
    mid_key = keys[:-1][same]
    mid_leg, mid_area = mid_key % n, mid_key // n
    mids = A[mid_leg] + ((a_t + b_t) / 2)[:, None] * D[mid_leg]
    inside = np.zeros(len(mids), dtype=bool)
    for k in np.unique(mid_area):
        sel = np.flatnonzero(mid_area == k)
        inside[sel] = areas[k].contains(mids[sel])
    spans = _rows(mid_leg[inside], apn[mid_area[inside]], a_t[inside], b_t[inside], True)
    return _Rows.join([on_edge, spans])


def _sorted_unique(keys: np.ndarray, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the distinct (key, t) pairs, sorted by key then t."""
    order = np.lexsort((ts, keys))
    keys, ts = keys[order], ts[order]
    fresh = np.ones(len(keys), dtype=bool)
    fresh[1:] = (keys[1:] != keys[:-1]) | (ts[1:] != ts[:-1])
    return keys[fresh], ts[fresh]


# ================================================================ the label word


def _aps_rows(tree, A, D, obstacles, regions, aps, relaxed: bool, inflate: float) -> _Rows:
    """Return every interval where one of the APs ``aps`` holds (row ``ap`` its index)."""
    ap_of = {ap: k for k, ap in enumerate(aps)}
    radii = [o.keep_out(relaxed) + inflate for o in obstacles]
    leg, owner, lo, hi = _obstacle_intervals(tree, A, D, obstacles, radii)
    fill = _area_rows(tree, A, D, _fill_areas(obstacles))
    names = np.array([ap_of[o.name] for o in obstacles], dtype=np.int64)
    caps = _Rows(leg, names[owner] if len(owner) else _NO_INT, lo, hi,
                 np.zeros(len(leg), dtype=bool))
    fills = dataclasses.replace(fill, ap=names[fill.ap] if len(fill.ap) else _NO_INT)
    own = _Rows.join([caps, fills])
    union = dataclasses.replace(own, ap=np.full(len(own.ap), ap_of[OBS]))
    return _Rows.join([own, union, _simple_region_rows(tree, A, D, regions, ap_of),
                       _area_rows(tree, A, D, _region_areas(regions, ap_of))])


def _samples(n: int, rows: _Rows, read_end: bool):
    """Return the readings along the legs, in path order: leg, t, and the length of leg
    parameter each stands for (a breakpoint 0, a sub-interval's midpoint its width)."""
    inner = [(rows.lo > 0) & (rows.lo < 1), (rows.hi > 0) & (rows.hi < 1)]
    legs = np.concatenate([np.arange(n), np.arange(n), rows.leg[inner[0]], rows.leg[inner[1]]])
    ts = np.concatenate([np.zeros(n), np.ones(n), rows.lo[inner[0]], rows.hi[inner[1]]])
    legs, ts = _sorted_unique(legs, ts)
    same = legs[1:] == legs[:-1]
    mid_leg = legs[:-1][same]
    mid_t = (ts[:-1][same] + ts[1:][same]) / 2
    mid_w = ts[1:][same] - ts[:-1][same]
    point = ts < 1
    if read_end:
        point |= legs == n - 1
    all_leg = np.concatenate([legs[point], mid_leg])
    all_t = np.concatenate([ts[point], mid_t])
    all_w = np.concatenate([np.zeros(int(point.sum())), mid_w])
    order = np.lexsort((all_t, all_leg))
    return all_leg[order], all_t[order], all_w[order]


def _membership(n_samples, first, count, rows: _Rows, sample_t, n_aps) -> np.ndarray:
    """Return the (samples, APs) matrix of which AP holds at each reading."""
    member = np.zeros((n_samples, n_aps), dtype=bool)
    reps = count[rows.leg]
    if reps.sum() == 0:
        return member
    row = np.repeat(np.arange(len(rows.leg)), reps)
    offset = np.arange(len(row)) - np.repeat(np.cumsum(reps) - reps, reps)
    idx = first[rows.leg][row] + offset
    t = sample_t[idx]
    lo, hi, closed = rows.lo[row], rows.hi[row], rows.closed[row]
    holds = ((lo < t) & (t < hi)) | (closed & (lo <= t) & (t <= hi))
    member[idx[holds], rows.ap[row][holds]] = True
    return member


#: Breakpoints closer than this along a leg (metres) are one: shapes that share an edge
#: (a corridor and its head) are built apart and cross a leg 1e-16 m apart, which would read
#: as a letter holding one shape's AP without the other's.
SNAP = 1e-9


def _snap(rows: _Rows, D: np.ndarray) -> _Rows:
    """Return the rows with every interval end moved to the first of its cluster of ends
    less than :data:`SNAP` apart along its leg (to 0 or 1 where a cluster holds a leg end).
    """
    n = len(D)
    legs = np.concatenate([rows.leg, rows.leg, np.arange(n), np.arange(n)])
    ts = np.concatenate([rows.lo, rows.hi, np.zeros(n), np.ones(n)])
    finite = np.isfinite(ts)
    order = np.flatnonzero(finite)[np.lexsort((ts[finite], legs[finite]))]
    lg, t = legs[order], ts[order]
    length = np.hypot(D[:, 0], D[:, 1])
    # a leg under a micrometre is left alone: its own two ends must never merge
    eps = np.where(length > 1e3 * SNAP, SNAP / np.maximum(length, SNAP), 0.0)[lg]
    fresh = np.ones(len(t), dtype=bool)
    fresh[1:] = (lg[1:] != lg[:-1]) | (t[1:] - t[:-1] > eps[1:])
    cluster = np.cumsum(fresh) - 1
    rep = t[fresh]
    is_end = (t == 0) | (t == 1)
    rep[cluster[is_end]] = t[is_end]  # a leg's own ends stay where they are
    snapped = ts.copy()
    snapped[order] = rep[cluster]
    k = len(rows.leg)
    return _Rows(rows.leg, rows.ap, snapped[:k], snapped[k:2 * k], rows.closed)


def label_runs(legs: Legs, obstacles: Sequence[Obstacle], regions: Sequence[Region],
               aps: Sequence[str], relaxed: bool = False, inflate: float = 0.0,
               read_end: bool = True) -> list[tuple[frozenset[str], float]]:
    """Return the label word along the legs as runs ``(letter, metres)``, repeated letters
    collapsed: each run's letter and the length of path it holds on (0 for a touch).

    A letter holds the APs of ``aps`` (sorted; ``obs`` and every obstacle's and region's
    name among them) true at a point: an obstacle's strictly within its radius in force
    (physical when ``relaxed``) plus ``inflate``, ``obs`` their union, a region's inside its
    closed shape. ``read_end`` reads the last point of an open polyline too (a closed one
    is read once, at its first point).

    >>> goal = Region("g", Rect((1.0, 0.0), (2.0, 2.0)))
    >>> [(sorted(a), m) for a, m in label_runs(Legs([(0, 1), (4, 1)]), [], [goal], ["g", "obs"])]
    [([], 1.0), (['g'], 1.0), ([], 2.0)]
    """
    tree, A, D = legs.tree, legs.A, legs.D
    rows = _snap(_aps_rows(tree, A, D, obstacles, regions, aps, relaxed, inflate), D)
    leg, t, width = _samples(len(A), rows, read_end and not legs.closed)
    first = np.searchsorted(leg, np.arange(len(A)))
    count = np.bincount(leg, minlength=len(A))
    member = _membership(len(t), first, count, rows, t, len(aps))
    metres = width * np.hypot(D[leg, 0], D[leg, 1])
    change = np.ones(len(t), dtype=bool)
    change[1:] = (member[1:] != member[:-1]).any(axis=1)
    starts = np.flatnonzero(change)
    lengths = np.add.reduceat(metres, starts) if len(starts) else _EMPTY
    names = np.array(aps, dtype=object)
    return [(frozenset(names[member[s]]), float(length)) for s, length in zip(starts, lengths)]


# ================================================================ distances


def _segment_distance(A, D, C, E) -> np.ndarray:
    """Return per row the distance between the segments A-(A + D) and C-E."""
    B = A + D

    def point_seg(p, a, b):
        ab = b - a
        den = np.einsum("ij,ij->i", ab, ab)
        t = np.einsum("ij,ij->i", p - a, ab) / np.where(den > 0, den, 1.0)
        t = np.clip(np.where(den > 0, t, 0.0), 0.0, 1.0)
        diff = p - (a + t[:, None] * ab)
        return np.hypot(diff[:, 0], diff[:, 1])

    def orient(a, b, c):
        return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])

    # a proper crossing is distance 0; every touching case has an end on the other segment
    cross = ((orient(A, B, C) * orient(A, B, E) < 0) & (orient(C, E, A) * orient(C, E, B) < 0))
    ends = np.minimum.reduce([point_seg(A, C, E), point_seg(B, C, E),
                              point_seg(C, A, B), point_seg(E, A, B)])
    return np.where(cross, 0.0, ends)


def _inside_fills(tree, A, obstacles) -> tuple[np.ndarray, np.ndarray]:
    """Return (leg, obstacle) for every leg that starts inside an area obstacle's filled
    polygon: distance 0 there even where no ring edge is near (any other leg that reaches
    the fill crosses its ring, whose distance is then 0)."""
    areas = _fill_areas(obstacles)
    if not areas:
        return _NO_INT, _NO_INT
    leg, j = _pairs(tree, np.array([a.bounds for a in areas], dtype=float))
    inside = np.zeros(len(leg), dtype=bool)
    for k in np.unique(j):
        sel = np.flatnonzero(j == k)
        inside[sel] = areas[k].contains(A[leg[sel]])
    ob = np.array([a.ap for a in areas], dtype=np.int64)
    return leg[inside], ob[j[inside]]


def closest_approach(legs: Legs, obstacles: Sequence[Obstacle], radii, pad_step: float
                     ) -> tuple[float, int, int]:
    """Return the minimum over legs and obstacles of (distance to the core - radius, one
    radius per obstacle in ``radii``), and its obstacle's and leg's index (``inf, -1, -1``
    without obstacles); a leg starting inside an area obstacle's fill is at distance 0.

    Exact with a prefilter: pairs whose boxes are farther apart than radius + pad cannot
    beat a minimum found at most ``pad``; the pad grows (from ``pad_step``, then fourfold)
    until the minimum is within it.

    >>> tower = Obstacle("t", ((2.0, 2.0),), 0.5, 1.0)
    >>> closest_approach(Legs([(4, 0), (4, 4), (2, 3.5)]), [tower], [1.0], 1.0)
    (0.5, 0, 1)
    """
    tree, A, D = legs.tree, legs.A, legs.D
    radii = np.asarray(radii, dtype=float)
    cores, owner, r = _cores(obstacles, radii)
    if not len(cores):
        return math.inf, -1, -1
    in_leg, in_ob = _inside_fills(tree, A, obstacles)
    pts = np.vstack([A, A + D, cores[:, :2], cores[:, 2:]])
    span = float(np.hypot(*(pts.max(axis=0) - pts.min(axis=0)))) + float(r.max()) + 1.0
    pad = 0.0
    while True:
        leg, k = _pairs(tree, _core_boxes(cores, r + pad))
        value = _segment_distance(A[leg], D[leg], cores[k, :2], cores[k, 2:]) - r[k]
        on_leg = np.concatenate([leg, in_leg])
        obs = np.concatenate([owner[k], in_ob])
        value = np.concatenate([value, -radii[in_ob]])
        if len(on_leg):
            best = int(np.lexsort((on_leg, value))[0])  # the first leg among equal minima
            if value[best] <= pad or pad > span:
                return float(value[best]), int(obs[best]), int(on_leg[best])
        pad = max(pad_step, 4 * pad)


def _union_length(keys: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> dict[int, float]:
    """Return per key the total length of the union of its intervals [lo, hi]."""
    order = np.lexsort((lo, keys))
    out: dict[int, float] = {}
    cur_key, cur_lo, cur_hi = None, 0.0, 0.0
    for key, a, b in zip(keys[order].tolist(), lo[order].tolist(), hi[order].tolist()):
        if key == cur_key and a <= cur_hi:
            cur_hi = max(cur_hi, b)
            continue
        if cur_key is not None:
            out[cur_key] = out.get(cur_key, 0.0) + cur_hi - cur_lo
        cur_key, cur_lo, cur_hi = key, a, b
    if cur_key is not None:
        out[cur_key] = out.get(cur_key, 0.0) + cur_hi - cur_lo
    return out


def zone_entries(legs: Legs, obstacles: Sequence[Obstacle], radii
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Return per obstacle the least distance from the legs to its core (0 where a leg
    starts inside an area obstacle's fill) and the length of path (metres) strictly within
    its radius in ``radii`` or inside its fill (exact: from the capsule intervals).

    >>> tower = Obstacle("t", ((2.0, 2.0),), 0.5, 1.0)
    >>> [a.tolist() for a in zone_entries(Legs([(0, 2), (4, 2)]), [tower], [1.0])]
    [[0.0], [2.0]]
    """
    tree, A, D = legs.tree, legs.A, legs.D
    radii = np.asarray(radii, dtype=float)
    nearest, length = np.full(len(obstacles), np.inf), np.zeros(len(obstacles))
    if not len(obstacles):
        return nearest, length
    cores, owner, r = _cores(obstacles, radii)
    leg, k = _pairs(tree, _core_boxes(cores, r))
    dist = _segment_distance(A[leg], D[leg], cores[k, :2], cores[k, 2:])
    np.minimum.at(nearest, owner[k], dist)
    nearest[_inside_fills(tree, A, obstacles)[1]] = 0.0
    i_leg, i_ob, lo, hi = _obstacle_intervals(tree, A, D, obstacles, radii)
    fill = _area_rows(tree, A, D, _fill_areas(obstacles))
    i_leg, i_ob = np.concatenate([i_leg, fill.leg]), np.concatenate([i_ob, fill.ap])
    lo, hi = np.concatenate([lo, fill.lo]), np.concatenate([hi, fill.hi])
    metres = np.hypot(D[i_leg, 0], D[i_leg, 1])
    # lengths in metres per (obstacle, leg): the union of that leg's capsule intervals and
    # of its spans inside the obstacle's fill
    per_key = _union_length(i_ob * len(A) + i_leg, np.clip(lo, 0, 1) * metres,
                            np.clip(hi, 0, 1) * metres)
    for key, value in per_key.items():
        length[key // len(A)] += value
    return nearest, length

"""Verifying a continuous path against the site itself: its exact label word, its clearance.

The path is a polyline. Along each straight leg the set of parameters ``t`` in [0, 1] where
a shape holds is computed in closed form, never by sampling:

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
none. Repeated letters are then collapsed. Shapes are prefiltered by bounding boxes with a
shapely ``STRtree`` and every formula is evaluated with numpy over all (leg, shape) pairs at
once, so thousands of legs on a site with hundreds of shapes stay fast.

Clearances are exact segment-to-core distances minus a radius; :func:`verify_lasso` puts the
word (judged by Spot) and the clearance together.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ltlplan.geometry import OBS, Disc, Obstacle, PolygonObstacle, Rect
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.lasso import LassoPath
from ltlplan.spec.automaton import Automaton
from ltlplan.workspace import Workspace

__all__ = [
    "Clearance", "MarginEntry", "Verification", "lasso_letters", "lasso_path", "letter_runs",
    "margin_entries", "path_clearance", "path_letters", "split_waypoints", "verify_lasso",
    "word_accepted",
]

Letter = frozenset[str]
Point2 = tuple[float, float]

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


def _aps_rows(ws: Workspace, tree, A, D, relaxed: bool, inflate: float):
    """Return the APs (sorted) and every interval where one of them holds."""
    aps = ws.aps
    ap_of = {ap: k for k, ap in enumerate(aps)}
    obstacles = ws.obstacles
    radii = [o.keep_out(relaxed) + inflate for o in obstacles]
    leg, owner, lo, hi = _obstacle_intervals(tree, A, D, obstacles, radii)
    fill = _area_rows(tree, A, D, _fill_areas(obstacles))
    names = np.array([ap_of[o.name] for o in obstacles], dtype=np.int64)
    caps = _Rows(leg, names[owner] if len(owner) else _NO_INT, lo, hi,
                 np.zeros(len(leg), dtype=bool))
    fills = dataclasses.replace(fill, ap=names[fill.ap] if len(fill.ap) else _NO_INT)
    own = _Rows.join([caps, fills])
    union = dataclasses.replace(own, ap=np.full(len(own.ap), ap_of[OBS]))
    rows = _Rows.join([own, union, _simple_region_rows(tree, A, D, ws.regions, ap_of),
                       _area_rows(tree, A, D, _region_areas(ws.regions, ap_of))])
    return aps, rows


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


def _runs(ws: Workspace, points, closed: bool, relaxed: bool, inflate: float,
          read_end: bool) -> list[tuple[Letter, float]]:
    A, D = _legs(points, closed)
    tree = shapely.STRtree(_envelopes(_leg_boxes(A, D)))
    aps, rows = _aps_rows(ws, tree, A, D, relaxed, inflate)
    rows = _snap(rows, D)
    leg, t, width = _samples(len(A), rows, read_end and not closed)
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


def letter_runs(ws: Workspace, points, closed: bool = False, relaxed: bool = False,
                inflate: float = 0.0) -> list[tuple[Letter, float]]:
    """Return the label word along the polyline as runs ``(letter, metres)``, repeated
    letters collapsed: each run's letter and the length of path it holds on (0 for a touch).

    ``closed`` adds the leg from the last point back to the first; the first point is then
    read once, at the start (repeats are not collapsed across that seam).

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "regions": [{"name": "g", "rect": {"min": [1, 0], "max": [2, 2]}}]})
    >>> [(sorted(a), m) for a, m in letter_runs(ws, [(0, 1), (4, 1)])]
    [([], 1.0), (['g'], 1.0), ([], 2.0)]
    """
    return _runs(ws, points, closed, relaxed, inflate, read_end=True)


def path_letters(ws: Workspace, points, closed: bool = False, relaxed: bool = False,
                 inflate: float = 0.0) -> list[Letter]:
    """Return the exact label word along the polyline, repeated letters collapsed.

    A letter is the set of APs that hold at a point, as
    :func:`~ltlplan.geometry.labels.labels_at` gives them (obstacle APs strictly within the
    radius in force, ``obs`` their union, regions inside their closed shape), with every
    obstacle's radius plus ``inflate``. A path grazing a closed region gets its letter even
    for a single point; ``closed`` as in :func:`letter_runs`.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "t", "center": [2, 1], "radius": 0.5}]})
    >>> [sorted(a) for a in path_letters(ws, [(0, 1), (4, 1)])]
    [[], ['obs', 't'], []]
    >>> [sorted(a) for a in path_letters(ws, [(0, 1.5), (4, 1.5)])]  # tangent: open zone
    [[]]
    """
    return [letter for letter, _ in letter_runs(ws, points, closed, relaxed, inflate)]


def _collapse(letters: Iterable[Letter]) -> list[Letter]:
    out: list[Letter] = []
    for letter in letters:
        if not out or out[-1] != letter:
            out.append(letter)
    return out


def lasso_letters(ws: Workspace, start, prefix, suffix, relaxed: bool = False,
                  inflate: float = 0.0) -> tuple[list[Letter], list[Letter]]:
    """Return the lasso word ``(prefix letters, cycle letters)`` of the path that flies from
    ``start`` through the ``prefix`` points to the ``suffix`` points and then round the
    suffix forever (from its last point back to its first; one suffix point is hovering).

    The convention, so that Spot reads ``prefix; cycle{suffix}`` as the path's collapsed
    infinite word: the prefix letters are read from ``start`` up to, not including, the first
    suffix point; the cycle from that point round the loop, not including the return to it.
    Then a last prefix letter equal to the first cycle letter is dropped (the junction), and
    a last cycle letter equal to the first is dropped (the seam: the loop's end runs on into
    its start), so no letter repeats anywhere in ``prefix (cycle)^omega`` except a cycle of
    one letter, which is the path staying in that letter forever. The prefix may come out
    empty.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "regions": [{"name": "g", "disc": {"center": [3, 1], "radius": 0.5}}]})
    >>> pre, cyc = lasso_letters(ws, (0, 1), [], [(3, 1)])
    >>> [sorted(a) for a in pre], [sorted(a) for a in cyc]
    ([[]], [['g']])
    >>> pre, cyc = lasso_letters(ws, (0, 1), [], [(3, 1), (1, 1)])
    >>> [sorted(a) for a in pre], [sorted(a) for a in cyc]
    ([[]], [['g'], []])
    """
    suffix = [tuple(p[:2]) for p in suffix]
    if not suffix:
        raise ValueError("a lasso needs at least one suffix point")
    head = [tuple(start[:2]), *(tuple(p[:2]) for p in prefix), suffix[0]]
    pre = [a for a, _ in _runs(ws, head, False, relaxed, inflate, read_end=False)]
    cycle = [a for a, _ in _runs(ws, suffix, True, relaxed, inflate, read_end=False)]
    if pre and pre[-1] == cycle[0]:
        pre.pop()
    if len(cycle) > 1 and cycle[-1] == cycle[0]:
        cycle.pop()
    return pre, cycle


def lasso_path(start, prefix, suffix) -> list[Point2]:
    """Return one lap of a lasso as a polyline (:meth:`LassoPath.lap`): start, prefix,
    suffix, and back to the first suffix point. Its legs are numbered in this order (leg k
    from point k to point k + 1).

    >>> lasso_path((0, 0), [(1, 0)], [(2, 0), (2, 1)])
    [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (2.0, 0.0)]
    """
    return LassoPath(start, tuple(prefix), tuple(suffix)).lap()


def split_waypoints(waypoints) -> tuple[list[Point2], list[Point2]]:
    """Return a plan's waypoints as (prefix points, suffix points), by their ``phase``
    (:meth:`LassoPath.of`)."""
    path = LassoPath.of(waypoints)
    return list(path.prefix), list(path.cycle)


# ================================================================ clearance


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


def _closest(ws: Workspace, tree, A, D, radii: np.ndarray) -> tuple[float, int, int]:
    """Return the minimum over legs and obstacles of (distance to the core - radius), and
    its obstacle's and leg's index (-1, -1 without obstacles).

    Exact with a prefilter: pairs whose boxes are farther apart than radius + pad cannot
    beat a minimum found at most ``pad``; the pad grows until the minimum is within it."""
    cores, owner, r = _cores(ws.obstacles, radii)
    if not len(cores):
        return math.inf, -1, -1
    in_leg, in_ob = _inside_fills(tree, A, ws.obstacles)
    pts = np.vstack([A, A + D, cores[:, :2], cores[:, 2:]])
    span = float(np.hypot(*(pts.max(axis=0) - pts.min(axis=0)))) + float(r.max()) + 1.0
    pad = 0.0
    while True:
        leg, k = _pairs(tree, _core_boxes(cores, r + pad))
        value = _segment_distance(A[leg], D[leg], cores[k, :2], cores[k, 2:]) - r[k]
        legs = np.concatenate([leg, in_leg])
        obs = np.concatenate([owner[k], in_ob])
        value = np.concatenate([value, -radii[in_ob]])
        if len(legs):
            best = int(np.lexsort((legs, value))[0])  # the first leg among equal minima
            if value[best] <= pad or pad > span:
                return float(value[best]), int(obs[best]), int(legs[best])
        pad = max(ws.resolution, 4 * pad)


@dataclass(frozen=True)
class Clearance:
    """The smallest clearance of a path: distance to a core minus the bare safety radius
    (``value``), with the obstacle's name and the leg (segment index in polyline order)
    where it is smallest; and the same against physical radii. ``inf`` and None without
    obstacles."""

    value: float
    obstacle: str | None
    leg: int | None
    physical: float = math.inf
    physical_obstacle: str | None = None
    physical_leg: int | None = None


def _tree(A, D):
    return shapely.STRtree(_envelopes(_leg_boxes(A, D)))


def path_clearance(ws: Workspace, points, closed: bool = False) -> Clearance:
    """Return the path's :class:`Clearance`: exact segment-to-core distances minus the bare
    safety radius (and minus the physical radius), minimised over legs and obstacles.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "t", "center": [2, 2], "radius": 0.5, "safety_radius": 1}]})
    >>> path_clearance(ws, [(4, 0), (4, 4), (2, 3.5)])
    Clearance(value=0.5, obstacle='t', leg=1, physical=1.0, physical_obstacle='t', physical_leg=1)
    """
    A, D = _legs(points, closed)
    tree = _tree(A, D)
    names = [o.name for o in ws.obstacles]
    safe = _closest(ws, tree, A, D, np.array([o.safety_radius for o in ws.obstacles]))
    phys = _closest(ws, tree, A, D, np.array([o.radius for o in ws.obstacles]))
    if safe[1] < 0:
        return Clearance(math.inf, None, None)
    return Clearance(safe[0], names[safe[1]], safe[2], phys[0], names[phys[1]], phys[2])


# ================================================================ margins


@dataclass(frozen=True)
class MarginEntry:
    """An obstacle whose bare safety radius a path enters: how deep (safety radius minus the
    smallest distance, metres) and for how long (path length inside it, metres)."""

    obstacle: str
    depth: float
    length: float

    def to_dict(self) -> dict:
        return {"obstacle": self.obstacle, "depth": self.depth, "length": self.length}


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


def margin_entries(ws: Workspace, points, closed: bool = False) -> list[MarginEntry]:
    """Return, deepest first, every obstacle whose bare safety radius the path enters, with
    its depth and the path length inside (exact: from the capsule intervals).

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "t", "center": [2, 2], "radius": 0.5, "safety_radius": 1}]})
    >>> margin_entries(ws, [(0, 2), (4, 2)])
    [MarginEntry(obstacle='t', depth=1.0, length=2.0)]
    """
    A, D = _legs(points, closed)
    tree = _tree(A, D)
    obstacles = ws.obstacles
    safety = np.array([o.safety_radius for o in obstacles], dtype=float)
    cores, owner, r = _cores(obstacles, safety)
    if not obstacles:
        return []
    leg, k = _pairs(tree, _core_boxes(cores, r))
    dist = _segment_distance(A[leg], D[leg], cores[k, :2], cores[k, 2:])
    nearest = np.full(len(obstacles), np.inf)
    np.minimum.at(nearest, owner[k], dist)
    nearest[_inside_fills(tree, A, obstacles)[1]] = 0.0
    i_leg, i_ob, lo, hi = _obstacle_intervals(tree, A, D, obstacles, safety)
    fill = _area_rows(tree, A, D, _fill_areas(obstacles))
    i_leg, i_ob = np.concatenate([i_leg, fill.leg]), np.concatenate([i_ob, fill.ap])
    lo, hi = np.concatenate([lo, fill.lo]), np.concatenate([hi, fill.hi])
    metres = np.hypot(D[i_leg, 0], D[i_leg, 1])
    # lengths in metres per (obstacle, leg): the union of that leg's capsule intervals and
    # of its spans inside the obstacle's fill
    per_key = _union_length(i_ob * len(A) + i_leg, np.clip(lo, 0, 1) * metres,
                            np.clip(hi, 0, 1) * metres)
    length = np.zeros(len(obstacles))
    for key, value in per_key.items():
        length[key // len(A)] += value
    entries = [MarginEntry(o.name, float(o.safety_radius - nearest[j]), float(length[j]))
               for j, o in enumerate(obstacles) if nearest[j] < o.safety_radius]
    return sorted(entries, key=lambda e: (-e.depth, e.obstacle))


# ================================================================ the verdict


def _automaton_accepts(aut: Automaton, prefix: Sequence[Letter], cycle: Sequence[Letter]
                       ) -> bool:
    """Return True when the state-based Büchi automaton accepts ``prefix (cycle)^omega``:
    some run from the initial state reaches a cycle of (state, position) pairs through an
    accepting state."""
    word = list(prefix) + list(cycle)
    n_pos = len(word)
    succ = np.arange(1, n_pos + 1)
    succ[-1] = len(prefix)
    enabled = aut.enabled(word)  # edges x positions
    edge_k, pos = np.nonzero(enabled)
    src = np.array([aut.edges[k][0] for k in edge_k], dtype=np.int64) * n_pos + pos
    dst = np.array([aut.edges[k][1] for k in edge_k], dtype=np.int64) * n_pos + succ[pos]
    size = aut.num_states * n_pos
    graph = coo_matrix((np.ones(len(src)), (src, dst)), shape=(size, size)).tocsr()
    reach = np.zeros(size, dtype=bool)
    frontier = [aut.initial * n_pos]
    reach[frontier] = True
    while frontier:
        nxt = np.unique(graph[frontier].indices)
        nxt = nxt[~reach[nxt]]
        reach[nxt] = True
        frontier = nxt.tolist()
    _, comp = connected_components(graph, directed=True, connection="strong")
    sizes = np.bincount(comp, minlength=size)
    loops = np.zeros(size, dtype=bool)
    loops[src[src == dst]] = True
    accepting = np.repeat(np.asarray(aut.accepting, dtype=bool), n_pos)
    # an accepting node on a cycle: in a strongly connected part of 2+ nodes, or a self-loop
    return bool((reach & accepting & ((sizes[comp] > 1) | loops)).any())


def word_accepted(automaton_or_formula, prefix: Sequence[Letter], cycle: Sequence[Letter],
                  aps: Sequence[str]) -> bool:
    """Return True when the lasso word ``prefix (cycle)^omega`` satisfies the mission.

    ``automaton_or_formula`` is what a planner holds: an :class:`~ltlplan.spec.automaton.
    Automaton` (judged on its plain data), or a formula, given as text, as a Spot formula, or
    as anything with a ``formula`` attribute (a ``Spec``, a plan result), judged by a fresh
    Spot automaton with every AP the formula reads spelled in every letter (negated where
    absent: a letter never means "anything"). ``aps`` are the site's APs.

    >>> word_accepted("G !obs & F goal", [frozenset()], [frozenset({"goal"})], ["goal", "obs"])
    True
    """
    if not cycle:
        raise ValueError("a lasso word needs a non-empty cycle")
    target = automaton_or_formula
    while not isinstance(target, (str, Automaton)) and hasattr(target, "formula"):
        target = target.formula
    if isinstance(target, Automaton):
        return _automaton_accepts(target, prefix, cycle)
    if isinstance(target, str):
        target = spot_tool.parse_formula(target)
    # every AP the formula reads is spelled in every letter; the others cannot change the
    # answer, and spelling hundreds of them makes Spot's word parser the slowest step
    return spot_tool.lasso_word_accepted(target, prefix, cycle, spot_tool.formula_aps(target))


@dataclass(frozen=True)
class Verification:
    """The verdict on a lasso path (see :func:`verify_lasso`).

    ``clearance`` is against bare safety radii, ``physical_clearance`` against physical
    radii (both ``inf`` without obstacles); ``nearest`` and ``leg`` name the obstacle and the
    leg (index in :func:`lasso_path` order) of the clearance that decides ``ok``: the safety
    one, or for a ``relaxed`` path the physical one. ``letters`` is the lasso word
    (prefix letters, cycle letters) and ``margins`` every safety radius entered, deepest
    first.
    """

    word: bool
    clearance: float
    physical_clearance: float
    nearest: str | None
    leg: int | None
    required: float
    letters: tuple[tuple[Letter, ...], tuple[Letter, ...]]
    margins: tuple[MarginEntry, ...] = ()
    relaxed: bool = False
    path: tuple[Point2, ...] = ()
    nearest_is_line: bool = False

    @property
    def deciding_clearance(self) -> float:
        """The clearance that ``ok`` compares with ``required``."""
        return self.physical_clearance if self.relaxed else self.clearance

    @property
    def ok(self) -> bool:
        """True when the word is accepted and the deciding clearance is at least
        ``required``."""
        return self.word and self.deciding_clearance >= self.required

    def to_dict(self) -> dict:
        """Return the JSON object: ``word``, ``clearance`` (null without obstacles) and the
        rest, every depth and clearance against bare radii."""
        def num(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {"word": self.word, "clearance": num(self.clearance),
                "physical_clearance": num(self.physical_clearance), "required": self.required,
                "ok": self.ok, "nearest": self.nearest, "leg": self.leg,
                "relaxed": self.relaxed, "margins": [m.to_dict() for m in self.margins]}

    def message(self) -> str:
        """Return one line saying why the path fails (or that it is verified), naming the
        leg and the obstacle."""
        problems = []
        if self.deciding_clearance < self.required and self.leg is not None:
            (x1, y1), (x2, y2) = self.path[self.leg], self.path[self.leg + 1]
            kind = "line" if self.nearest_is_line else "obstacle"
            radius = ("clearance" if self.nearest_is_line else
                      "physical radius" if self.relaxed else "safety radius")
            extra = f" + inflation ({self.required:.2f} m)" if self.required > 0 else ""
            problems.append(
                f"leg {self.leg} ({x1:.6g}, {y1:.6g})->({x2:.6g}, {y2:.6g}) passes "
                f"{self.required - self.deciding_clearance:.2f} m inside {kind} "
                f"{self.nearest}'s {radius}{extra}")
        if not self.word:
            problems.append("the path's label word is not accepted by the formula")
        if problems:
            return "; ".join(problems)
        clear = self.deciding_clearance
        shown = f"{clear:.2f} m" if math.isfinite(clear) else "no obstacles"
        return f"verified: the label word is accepted, clearance {shown}"


def verify_lasso(ws: Workspace, automaton_or_formula, start, prefix, suffix,
                 required: float = 0.0, relaxed: bool = False, inflate: float = 0.0,
                 exempt: frozenset[str] = frozenset()) -> Verification:
    """Return the :class:`Verification` of the lasso path ``start -> prefix -> suffix``,
    the suffix flown round forever (see :func:`lasso_letters`).

    The word is read with the radii in force (physical ones for relaxable obstacles when
    ``relaxed``) plus ``inflate``, and judged by :func:`word_accepted`; clearances are
    measured over one lap (:func:`lasso_path`) against bare radii and compared with
    ``required`` (the planning inflation). Obstacles named in ``exempt`` (those the formula
    asks to reach) count for the word only.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "t", "center": [2, 1.2], "radius": 0.3, "safety_radius": 0.9}],
    ...     "regions": [{"name": "g", "rect": {"min": [3, 0], "max": [4, 1]}}]})
    >>> v = verify_lasso(ws, "G !obs & F g", (0.5, 0.5), [], [(3.5, 0.5)])
    >>> v.ok, v.message()
    (False, "leg 0 (0.5, 0.5)->(3.5, 0.5) passes 0.20 m inside obstacle t's safety radius; \
the path's label word is not accepted by the formula")
    """
    pre, cycle = lasso_letters(ws, start, prefix, suffix, relaxed, inflate)
    word = word_accepted(automaton_or_formula, pre, cycle, ws.aps)
    path = lasso_path(start, prefix, suffix)
    kept = tuple(o for o in ws.obstacles if o.name not in exempt)
    clear = path_clearance(replace(ws, obstacles=kept) if exempt else ws, path)
    name, leg = ((clear.physical_obstacle, clear.physical_leg) if relaxed
                 else (clear.obstacle, clear.leg))
    lines = {o.name for o in ws.obstacles if o.is_line}
    return Verification(word=word, clearance=clear.value, physical_clearance=clear.physical,
                        nearest=name, leg=leg, required=float(required),
                        letters=(tuple(pre), tuple(cycle)),
                        margins=tuple(margin_entries(ws, path)), relaxed=relaxed,
                        path=tuple(path), nearest_is_line=name in lines)

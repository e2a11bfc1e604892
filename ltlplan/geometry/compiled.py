"""Geometry's formulas in compiled (numba) form, for the closed loop and its numpy callers.

The one implementation of the distance to a segment (with the nearest point, hence the
normal), of the barrier values at a point over an obstacle set, and of containment in a
region; the shapes give their data (:meth:`Obstacle.segments`, ``kernel_data``), and
:func:`obstacle_arrays` / :func:`region_arrays` pack it into the named records the kernels
take. Import this module explicitly: ``ltlplan.geometry`` does not, so that planning never
pays for numba.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ltlplan.geometry.jitcache import announce
from ltlplan.geometry.shapes import KIND_DISC, KIND_POLYGON, KIND_PYTHON, KIND_RECT

__all__ = [
    "HOT_OPTIONS", "JIT_OPTIONS", "KIND_DISC", "KIND_POLYGON", "KIND_PYTHON", "KIND_RECT", "REGION_BAND",
    "ObstacleArrays", "RegionArrays", "barriers_at", "barriers_batch", "core_normal",
    "nearest_on_segments", "obstacle_arrays", "region_arrays", "region_contains", "regions_batch",
    "segment_nearest",
]

#: Options of every compiled function of the project. error_model="numpy": divisions by zero
#: give inf/NaN instead of raising; no fastmath, so that IEEE semantics (NaN comparisons, no
#: reassociation) are those of the numpy formulas. Cached where numba can write (a read-only
#: install: the user cache folder, said once), else not at all.
JIT_OPTIONS = {"cache": announce() is not None, "error_model": "numpy"}
#: Options of the functions called at every step of the loop, which allocate nothing: they
#: are compiled without reference counting. With it, every call increfs and decrefs each
#: array argument (and each array taken from a record) atomically, which doubled the cost
#: of a step (bench_sim, lockstep: see tests/test_kernels.py::test_hot_kernels_count_no_references).
HOT_OPTIONS = {**JIT_OPTIONS, "_nrt": False}

#: Default relative width of the band around a polygon's boundary in which
#: :func:`region_contains` leaves the decision to shapely.
REGION_BAND = 1e-9


class ObstacleArrays(NamedTuple):
    """Obstacles as the kernels take them.

    Obstacle j owns the segments ``seg[ptr[j]:ptr[j + 1]]`` (rows ax, ay, bx, by; a point
    obstacle is one degenerate segment); ``safety[j]`` is its safety radius, ``hard[j]`` the
    radius never given up, ``soft[j]`` True where the safety barrier may take slack.
    """

    seg: np.ndarray
    ptr: np.ndarray
    safety: np.ndarray
    hard: np.ndarray
    soft: np.ndarray


class RegionArrays(NamedTuple):
    """Regions as :func:`region_contains` takes them: per region its ``kind`` (``KIND_*``),
    a ``data`` row (disc: cx, cy, r; rect: xmin, ymin, xmax, ymax; polygon: its coordinate
    scale), and for a polygon its rings' edges ``edges[ptr[r]:ptr[r + 1]]``."""

    kind: np.ndarray
    data: np.ndarray
    ptr: np.ndarray
    edges: np.ndarray


def obstacle_arrays(obstacles) -> ObstacleArrays:
    """Return the obstacles packed for the kernels (see :class:`ObstacleArrays`).

    >>> from ltlplan.geometry import Obstacle
    >>> a = obstacle_arrays([Obstacle("t", ((1.0, 2.0),), 0.5, 1.0)])
    >>> a.seg.tolist(), a.ptr.tolist(), a.safety.tolist(), a.hard.tolist(), a.soft.tolist()
    ([[1.0, 2.0, 1.0, 2.0]], [0, 1], [1.0], [0.5], [True])
    """
    segs, ptr = [], [0]
    for ob in obstacles:
        segs.extend(np.asarray(ob.segments(), dtype=float).reshape(-1, 4).tolist())
        ptr.append(len(segs))
    safety = np.array([ob.safety_radius for ob in obstacles], dtype=float)
    hard = np.array([ob.keep_out(relaxed=True) for ob in obstacles], dtype=float)
    seg = np.array(segs, dtype=float).reshape(-1, 4)
    ptr = np.array(ptr, dtype=np.int64)
    return ObstacleArrays(seg, ptr, safety, hard, hard < safety)


def region_arrays(regions) -> RegionArrays:
    """Return the regions packed for :func:`region_contains`, from each shape's
    ``kernel_data()`` (a shape the compiled test cannot read is left to Python)."""
    kinds, rows, ptr, edges = [], [], [0], []
    for region in regions:
        kind, row, shape_edges = region.shape.kernel_data()
        kinds.append(kind)
        rows.append(row)
        edges.extend(np.asarray(shape_edges, dtype=float).reshape(-1, 4).tolist())
        ptr.append(len(edges))
    return RegionArrays(np.array(kinds, dtype=np.int64), np.array(rows, dtype=float).reshape(-1, 4),
                        np.array(ptr, dtype=np.int64),
                        np.array(edges, dtype=float).reshape(-1, 4))


# ================================================================ compiled formulas


@njit(**HOT_OPTIONS)
def segment_nearest(px, py, ax, ay, bx, by):
    """Return (distance, cx, cy): the distance from p to the segment a-b and its nearest
    point c. A degenerate segment (a == b) is the point a."""
    abx, aby = bx - ax, by - ay
    den = abx * abx + aby * aby
    if den > 0.0:
        t = ((px - ax) * abx + (py - ay) * aby) / den
        t = min(max(t, 0.0), 1.0)
        cx, cy = ax + t * abx, ay + t * aby
        return math.hypot(px - cx, py - cy), cx, cy
    dx, dy = px - ax, py - ay
    return math.sqrt(dx * dx + dy * dy), ax, ay


@njit(**HOT_OPTIONS)
def nearest_on_segments(px, py, seg, lo, hi):
    """Return (distance, cx, cy) to the nearest of the segments ``seg[lo:hi]`` (the first
    nearest one on ties)."""
    best = math.inf
    cx0 = cy0 = 0.0
    for e in range(lo, hi):
        d, cx, cy = segment_nearest(px, py, seg[e, 0], seg[e, 1], seg[e, 2], seg[e, 3])
        if d < best:
            best, cx0, cy0 = d, cx, cy
    return best, cx0, cy0


@njit(inline="always", **HOT_OPTIONS)
def core_normal(px, py, seg, lo, hi):
    """Return (distance, nx, ny): the distance from p to the core made of the segments
    ``seg[lo:hi]`` and the unit gradient of that distance (pointing away; (1, 0) on the
    core; at a polyline's joint that of the first nearest segment)."""
    # inlined (numba IR): it runs per obstacle and step of the closed loop
    d, cx, cy = nearest_on_segments(px, py, seg, lo, hi)
    if d > 0.0:
        return d, (px - cx) / d, (py - cy) / d
    return d, 1.0, 0.0


@njit(**HOT_OPTIONS)
def barriers_at(qx, qy, obst, look, dist, nx, ny, hs, hh):
    """Write, per obstacle of ``obst`` (:class:`ObstacleArrays`), the distance from q to its
    core, the unit gradient (:func:`core_normal`) and the barriers h = distance - (radius +
    look) for the safety and the hard radius."""
    seg, ptr = obst.seg, obst.ptr
    for j in range(ptr.shape[0] - 1):
        d, nx[j], ny[j] = core_normal(qx, qy, seg, ptr[j], ptr[j + 1])
        dist[j] = d
        hs[j] = d - (obst.safety[j] + look)
        hh[j] = d - (obst.hard[j] + look)


@njit(**JIT_OPTIONS)
def barriers_batch(q, obst, look, dist, normal, hs, hh):
    """:func:`barriers_at` over points q (N, 2); writes (N, K) arrays and normal (N, K, 2)."""
    K = obst.ptr.shape[0] - 1
    nx = np.empty(K)
    ny = np.empty(K)
    for i in range(q.shape[0]):
        barriers_at(q[i, 0], q[i, 1], obst, look, dist[i], nx, ny, hs[i], hh[i])
        for j in range(K):
            normal[i, j, 0] = nx[j]
            normal[i, j, 1] = ny[j]


@njit(**HOT_OPTIONS)
def region_contains(r, px, py, regions, band):
    """1 if the closed region r of ``regions`` (:class:`RegionArrays`) holds (px, py), 0 if
    not, -1 if this test cannot decide.

    Discs and rectangles are decided exactly as the shapes' ``contains`` does. A polygon is
    decided by even-odd ray crossing when the point is farther than ``band * (1 + scale)``
    from every edge -- there the crossing test is exact, since the ray meets an edge at least
    that far from the point and rounding moves the crossing by ~1e-15 * scale; closer to the
    boundary it answers -1.
    """
    kind = regions.kind[r]
    dat = regions.data
    if kind == KIND_DISC:
        return 1 if math.hypot(px - dat[r, 0], py - dat[r, 1]) <= dat[r, 2] else 0
    if kind == KIND_RECT:
        return 1 if dat[r, 0] <= px <= dat[r, 2] and dat[r, 1] <= py <= dat[r, 3] else 0
    if kind != KIND_POLYGON:
        return -1
    width = band * (1.0 + dat[r, 0])
    edges = regions.edges
    inside = False
    for e in range(regions.ptr[r], regions.ptr[r + 1]):
        ax, ay, bx, by = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
        if not segment_nearest(px, py, ax, ay, bx, by)[0] > width:
            return -1
        if (ay > py) != (by > py) and px < ax + (py - ay) * (bx - ax) / (by - ay):
            inside = not inside
    return 1 if inside else 0


@njit(**JIT_OPTIONS)
def regions_batch(r, pts, regions, band, out):
    """:func:`region_contains` for one region and many points (N, 2), into ``out``."""
    for i in range(pts.shape[0]):
        out[i] = region_contains(r, pts[i, 0], pts[i, 1], regions, band)


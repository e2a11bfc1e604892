"""Solids of a 3-D site (issue 23): prisms, conductor catenaries, certified distances.

Heights are metres above flat ground at the origin (z = 0; terrain is a later step). An
obstacle with a ``height`` is its 2-D core extruded over [0, height] (a *prism*; no height:
unbounded, the 2-D obstacle). A line with ``heights`` hangs one catenary per span and per
wire between its attachment points; with a sag range [lo, hi] its keep-out core is the
*sweep*, the vertical ribbon between the two extreme curves (a larger sag lowers every
interior point of a span, so every curve of the range lies in it). A line with
``crossing: forbidden`` stays the vertical wall of the 2-D planner: its 2-D keep-out from the
ground to the sky.

Each span's curves lie in one vertical plane, so a conductor's core is a plane region (the
ribbon, or the curve itself when lo == hi) drawn as polylines whose certified error bound
``error`` is the largest vertical gap between a chord and the true curve (h^2 / 8 times the
largest curvature z'' on the chord's interval, h its horizontal length; the vertical gap
bounds the distance). Every distance here is a lower bound: exact for prisms, the exact
distance to the polylines' ribbon minus ``error`` for conductors.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely

__all__ = [
    "Band",
    "Curve",
    "Solid",
    "band_depth",
    "catenary_points",
    "conductor_curves",
    "line_sheets",
    "region_depth",
    "region_solid",
    "segment_segment_distance",
    "solid_of",
    "solids_of",
    "span_sag",
]

#: The largest vertical gap between a conductor's polyline and its catenary that
#: :func:`line_sheets` aims for (metres); the certified ``error`` is what it reached.
ERROR_TARGET = 0.005
#: Rounding slack added to every certified bound (metres).
_ROUNDING = 1e-9
#: Points per chunk in the vectorised distances (bounds the temporary arrays).
_CHUNK = 1 << 15
#: Point-edge pairs per chunk of a polyline distance.
_ELEMENTS = 1 << 19


@dataclass(frozen=True)
class Band:
    """The flight band of a 3-D site: the altitude layers from ``min`` to ``max`` by
    ``resolution`` (metres above ground).

    >>> Band(2.0, 7.0, 2.0).layers.tolist()
    [2.0, 4.0, 6.0]
    >>> Band(2.0, 8.0, 2.0).layers.tolist()
    [2.0, 4.0, 6.0, 8.0]
    """

    min: float
    max: float
    resolution: float

    @property
    def layers(self) -> np.ndarray:
        """The layer altitudes, ``min`` first, ``max`` included when it falls on the step."""
        count = math.floor((self.max - self.min) / self.resolution + 1e-9)
        return self.min + self.resolution * np.arange(count + 1, dtype=float)


# ================================================================ catenaries


def _catenary_shape(length: float, dh: float, sag: float) -> tuple[float, float]:
    """Return (a, c) of z(t) = k + a cosh((t - c) / a) through (0, 0) and (length, dh) with
    ``sag`` below the chord at t = length / 2 (a = inf for a straight chord)."""
    if sag <= 0:
        return math.inf, 0.0
    # scipy.optimize costs seconds to import: only a site with a sag pays for it
    from scipy.optimize import brentq


    def log_sag(log_a: float) -> float:
        a = math.exp(log_a)
        m = min(length / (2 * a), 350.0)
        u = math.asinh(dh / (2 * a * math.sinh(m)))
        # sag(a) = a cosh(u) (cosh(m) - 1), written stably for small m
        return log_a + math.log(math.cosh(u)) + math.log(2 * math.sinh(m / 2) ** 2) - math.log(sag)

    guess = math.log(length ** 2 / (8 * sag) * math.hypot(1.0, dh / length))
    lo, hi = guess - 2.0, guess + 2.0
    while log_sag(lo) < 0:
        lo -= 2.0
    while log_sag(hi) > 0:
        hi += 2.0
    a = math.exp(brentq(log_sag, lo, hi, xtol=1e-14, rtol=1e-14))
    m = length / (2 * a)
    u = math.asinh(dh / (2 * a * math.sinh(m)))
    return a, length / 2 - a * u


def _catenary_z(t: np.ndarray, length: float, h0: float, h1: float, sag: float) -> np.ndarray:
    """Return the heights at horizontal distances ``t`` along a span from h0 to h1."""
    a, c = _catenary_shape(length, h1 - h0, sag)
    chord = h0 + (h1 - h0) * t / length
    if math.isinf(a):
        return chord
    return h0 + a * (np.cosh((t - c) / a) - math.cosh(c / a))


def _curvature_max(t0: np.ndarray, t1: np.ndarray, length: float, h0: float, h1: float,
                   sag: float) -> np.ndarray:
    """The largest z'' of the span's catenary on each interval [t0, t1] (convex: at an end)."""
    a, c = _catenary_shape(length, h1 - h0, sag)
    if math.isinf(a):
        return np.zeros_like(t0)
    far = np.maximum(np.abs(t0 - c), np.abs(t1 - c))
    return np.cosh(far / a) / a


def catenary_points(p0, p1, sag: float, n: int) -> np.ndarray:
    """Return ``n`` points (n, 3) of the catenary from ``p0`` to ``p1`` (x, y, z), evenly
    spaced in plan, hanging ``sag`` metres below the chord at mid-span.

    >>> pts = catenary_points((0, 0, 20), (100, 0, 20), 3.0, 3)
    >>> [round(float(v), 9) for v in pts[:, 2]]
    [20.0, 17.0, 20.0]
    """
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    length = float(np.hypot(*(p1[:2] - p0[:2])))
    s = np.linspace(0.0, 1.0, n)
    xy = p0[:2] + s[:, None] * (p1[:2] - p0[:2])
    z = _catenary_z(s * length, length, p0[2], p1[2], sag)
    z[0], z[-1] = p0[2], p1[2]
    return np.column_stack([xy, z])


def span_sag(span: float, rule: float = 0.03) -> float:
    """Return the default sag of a span (metres): ``rule`` times its length (3 %, see the
    README's altitude section).

    >>> span_sag(300.0)
    9.0
    """
    return rule * span


@dataclass(frozen=True)
class Curve:
    """A polyline (m, 3) through a conductor curve: every point of the true curve (or of the
    sweep between two extreme curves) lies within ``error`` of the polyline (or of the ribbon
    between the two polylines)."""

    points: np.ndarray
    error: float


@dataclass(frozen=True, eq=False)
class Sheet:
    """One span of one wire: the plane region between the polylines ``top`` (sag lo) and
    ``bottom`` (sag hi) over the stations ``t`` (metres along the span), in the vertical
    plane through ``origin`` along ``direction`` shifted ``dy`` to its left."""

    origin: np.ndarray  # (2,)
    direction: np.ndarray  # unit (2,)
    length: float
    t: np.ndarray
    top: np.ndarray
    bottom: np.ndarray
    error: float

    @property
    def normal(self) -> np.ndarray:
        """The horizontal unit normal to the left of the direction."""
        return np.array([-self.direction[1], self.direction[0]])

    @property
    def flat(self) -> bool:
        """True when the region is one curve (no sag range)."""
        return bool(np.array_equal(self.top, self.bottom))

    def frame(self, points: np.ndarray) -> np.ndarray:
        """Return the points (m, 3) in the span's frame (t along, w left, z): a rigid motion."""
        rel = points[:, :2] - self.origin
        return np.column_stack([rel @ self.direction, rel @ self.normal, points[:, 2]])

    def world(self, frame: np.ndarray) -> np.ndarray:
        """Return frame points (m, 3) in site coordinates."""
        xy = self.origin + frame[:, :1] * self.direction + frame[:, 1:2] * self.normal
        return np.column_stack([xy, frame[:, 2]])

    def polylines(self) -> list[np.ndarray]:
        """The boundary polylines in site coordinates, (m, 3) each."""
        zeros = np.zeros_like(self.t)
        out = [self.world(np.column_stack([self.t, zeros, self.top]))]
        if not self.flat:
            out.append(self.world(np.column_stack([self.t, zeros, self.bottom])))
        return out

    def inside(self, t: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Mask of frame points (t, z) inside the plane region (closed)."""
        if self.flat:
            return np.zeros(len(t), dtype=bool)
        up = np.interp(t, self.t, self.top)
        down = np.interp(t, self.t, self.bottom)
        return (t >= 0) & (t <= self.length) & (z >= down) & (z <= up)

    @cached_property
    def box(self) -> tuple[float, ...]:
        """The bounding box of the polylines (xmin, ymin, zmin, xmax, ymax, zmax)."""
        pts = np.vstack(self.polylines())
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return (*lo.tolist(), *hi.tolist())

    def nearest(self, points: np.ndarray, reach=math.inf) -> tuple[np.ndarray, np.ndarray]:
        """Return the exact distance of each point (m, 3) to the polyline region and the
        nearest point of it (m, 3); where the distance in the span's plane is ``reach`` (a
        number or one per point) or more, a lower bound of it that is at least ``reach`` (and
        a point of the region, not the nearest).

        Only the edges whose stations lie within ``reach`` along the span of a point's own
        can be nearer than ``reach``: the stations are even, so that is a window of edges,
        the same width for the points of one bucket (widths rounded up to powers of two)."""
        f = self.frame(points)
        pz = f[:, [0, 2]]
        n = len(self.t)
        step = self.length / (n - 1)
        reach = np.broadcast_to(np.asarray(reach, dtype=float), (len(f),))
        with np.errstate(invalid="ignore", over="ignore"):
            need = np.where(np.isfinite(reach), np.ceil(2 * reach / step) + 2, n - 1)
        width = np.minimum(n - 1, 2 ** np.ceil(np.log2(np.maximum(need, 1)))).astype(int)
        best = np.full(len(f), np.inf)
        near = np.zeros((len(f), 2))
        for w in np.unique(width):
            rows = np.flatnonzero(width == w)
            lead = np.where(np.isfinite(reach[rows]), reach[rows], 0.0)
            first = np.clip(np.floor((f[rows, 0] - lead) / step), 0, n - 1 - w).astype(int)
            b, q = np.full(len(rows), np.inf), np.zeros((len(rows), 2))
            for z in ([self.top] if self.flat else [self.top, self.bottom]):
                _nearest_edges(pz[rows], self.t, z, first, int(w), b, q)
            best[rows], near[rows] = b, q
        inside = self.inside(f[:, 0], f[:, 2])
        best = np.where(inside, 0.0, np.where(best >= reach, np.minimum(best, reach), best))
        near = np.where(inside[:, None], pz, near)
        dist = np.hypot(best, f[:, 1])
        nearest = self.world(np.column_stack([near[:, 0], np.zeros(len(f)), near[:, 1]]))
        return dist, nearest

    def probe(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return each point's distance to one point of the region (an upper bound of its
        distance: the top curve where the point's station is, clamped to the span), and
        that point."""
        f = self.frame(points)
        tc = np.clip(f[:, 0], 0.0, self.length)
        zc = np.interp(tc, self.t, self.top)
        zc = np.where(self.inside(f[:, 0], f[:, 2]), f[:, 2], zc)
        where = self.world(np.column_stack([tc, np.zeros(len(f)), zc]))
        gap = points - where
        return np.sqrt(np.einsum("ij,ij->i", gap, gap)), where

    def segment_distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """Return the exact distance from segment ab (3-D) to the polyline region."""
        fa, fb = self.frame(np.vstack([a, b]))
        best = math.inf
        for poly in self.polylines():
            best = min(best, float(segment_segment_distance(a, b, poly[:-1], poly[1:]).min()))
        if self.flat:
            return best
        for p in (fa, fb):  # an end's foot on the plane inside the region
            if self.inside(p[:1], p[2:]).any():
                best = min(best, abs(float(p[1])))
        if (fa[1] <= 0 <= fb[1] or fb[1] <= 0 <= fa[1]) and fa[1] != fb[1]:
            s = fa[1] / (fa[1] - fb[1])
            cross = fa + s * (fb - fa)
            if self.inside(cross[:1], cross[2:]).any():
                return 0.0
        return best


def _nearest_edges(pz: np.ndarray, t: np.ndarray, z: np.ndarray, first: np.ndarray,
                   width: int, best: np.ndarray, near: np.ndarray) -> None:
    """Lower ``best`` (and set ``near``) to each plane point's distance to the polyline
    (t, z) over the ``width`` edges from its ``first``, in place."""
    at, az, dt, dz = t[:-1], z[:-1], np.diff(t), np.diff(z)
    inv = 1.0 / (dt * dt + dz * dz)
    whole = width == len(at)
    span = np.arange(width)
    chunk = max(1, _ELEMENTS // width)
    for lo in range(0, len(pz), chunk):
        qt, qz = pz[lo:lo + chunk, :1], pz[lo:lo + chunk, 1:]
        idx = slice(None) if whole else first[lo:lo + chunk, None] + span
        et, ez, ed, eh, ei = at[idx], az[idx], dt[idx], dz[idx], inv[idx]
        rt, rz = qt - et, qz - ez
        s = np.clip((rt * ed + rz * eh) * ei, 0.0, 1.0)
        gt, gz = rt - s * ed, rz - s * eh
        d2 = gt * gt + gz * gz
        k = np.argmin(d2, axis=1)
        rows = np.arange(len(qt))
        g = np.sqrt(d2[rows, k])
        sk = s[rows, k]
        ct = (np.broadcast_to(et, d2.shape)[rows, k] + sk * np.broadcast_to(ed, d2.shape)[rows, k])
        cz = (np.broadcast_to(ez, d2.shape)[rows, k] + sk * np.broadcast_to(eh, d2.shape)[rows, k])
        sl = slice(lo, lo + len(qt))
        closer = g < best[sl]
        best[sl] = np.where(closer, g, best[sl])
        near[sl] = np.where(closer[:, None], np.column_stack([ct, cz]), near[sl])


def _span_stations(length: float, h0: float, h1: float, sags) -> tuple[np.ndarray, float]:
    """Return stations along a span fine enough for :data:`ERROR_TARGET` at every sag of
    ``sags``, and the certified error reached."""
    curv = max(float(_curvature_max(np.zeros(1), np.full(1, length), length, h0, h1, s)[0])
               for s in sags)
    n = max(4, min(4000, math.ceil(length * math.sqrt(curv / (8 * ERROR_TARGET))) + 1))
    t = np.linspace(0.0, length, n)
    err = max(float((np.diff(t) ** 2 / 8 * _curvature_max(t[:-1], t[1:], length, h0, h1,
                                                           s)).max()) for s in sags)
    return t, err + _ROUNDING


def line_sheets(line) -> tuple[Sheet, ...]:
    """Return the plane regions (:class:`Sheet`) of a line with heights: one per span and
    per wire."""
    core = np.asarray(line.core, dtype=float)
    sheets = []
    for k in range(len(core) - 1):
        p, q = core[k], core[k + 1]
        length = float(np.hypot(*(q - p)))
        if length == 0:
            continue
        direction = (q - p) / length
        normal = np.array([-direction[1], direction[0]])
        lo, hi = line.sag[k] if line.sag else (0.0, 0.0)
        for dy, dz in line.wires:
            h0, h1 = line.heights[k] + dz, line.heights[k + 1] + dz
            t, err = _span_stations(length, h0, h1, (lo, hi))
            top = _catenary_z(t, length, h0, h1, lo)
            bottom = top if hi == lo else _catenary_z(t, length, h0, h1, hi)
            top[[0, -1]] = bottom[[0, -1]] = (h0, h1)
            sheets.append(Sheet(p + dy * normal, direction, length, t, top, bottom, err))
    return tuple(sheets)


def conductor_curves(line) -> list[Curve]:
    """Return the polylines of every conductor curve of a line with heights (per span and
    wire: the curve at sag lo, and at sag hi when it differs), each with its certified error
    (of the sweep between them, for a range).

    >>> from ltlplan.geometry import Obstacle
    >>> line = Obstacle("l", ((0, 0), (100, 0)), 5.0, 5.0, heights=(20.0, 20.0),
    ...                 sag=((2.0, 4.0),))
    >>> [(round(float(c.points[:, 2].min()), 2), c.error < 0.01) for c in conductor_curves(line)]
    [(18.0, True), (16.0, True)]
    """
    return [Curve(poly, sheet.error) for sheet in line_sheets(line)
            for poly in sheet.polylines()]


# ================================================================ distances


def segment_segment_distance(p0, p1, q0, q1) -> np.ndarray:
    """Return the exact distance between the segment p0-p1 and each segment q0-q1 (rows of
    (k, 3) arrays, or (k, 2)), by the closest points of the two (Ericson, Real-Time
    Collision Detection, 5.1.9).

    >>> segment_segment_distance([0, 0, 0], [2, 0, 0], [[1, 1, 1]], [[1, 1, 3]]).tolist()
    [1.4142135623730951]
    """
    q0 = np.atleast_2d(np.asarray(q0, dtype=float))
    q1 = np.atleast_2d(np.asarray(q1, dtype=float))
    p0 = np.broadcast_to(np.asarray(p0, dtype=float), q0.shape)
    p1 = np.broadcast_to(np.asarray(p1, dtype=float), q0.shape)
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    tiny = 1e-300
    denom = a * e - b * b
    s = np.where(denom > 1e-12 * np.maximum(a * e, tiny),
                 np.clip((b * f - c * e) / np.maximum(denom, tiny), 0.0, 1.0), 0.0)
    s = np.where(a > tiny, s, 0.0)
    t = np.where(e > tiny, (b * s + f) / np.maximum(e, tiny), 0.0)
    a_safe = np.maximum(a, tiny)
    s = np.where(e > tiny, s, np.clip(-c / a_safe, 0.0, 1.0) * (a > tiny))
    low, high = t < 0, t > 1
    s = np.where(low & (a > tiny), np.clip(-c / a_safe, 0.0, 1.0), s)
    s = np.where(high & (a > tiny), np.clip((b - c) / a_safe, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    gap = (p0 + s[:, None] * d1) - (q0 + t[:, None] * d2)
    return np.sqrt(np.einsum("ij,ij->i", gap, gap))


def _as3(points) -> np.ndarray:
    return np.asarray(points, dtype=float).reshape(-1, 3)


def _box_distance(points: np.ndarray, box) -> np.ndarray:
    total = np.zeros(len(points))
    for axis in range(3):
        c = points[:, axis]
        gap = np.maximum(np.maximum(box[axis] - c, c - box[axis + 3]), 0.0)
        total += gap * gap
    return np.sqrt(total)


@dataclass(frozen=True, eq=False)
class Solid:
    """The 3-D core of an obstacle, a line or a region, with the radii round it.

    A prism (``footprint``, a 2-D obstacle or region shape, over [``bottom``, ``top``]) or a
    conductor (``sheets``). ``kind`` is ``obstacle``, ``line`` or ``region``.
    """

    name: str
    kind: str
    physical_radius: float
    safety_radius: float
    relaxable: bool = True
    footprint: object = None
    bottom: float = 0.0
    top: float = math.inf
    sheets: tuple[Sheet, ...] = ()
    #: the obstacle or region the solid was made of
    source: object = field(default=None, repr=False)

    @property
    def is_prism(self) -> bool:
        """True for a prism (exact distances), False for a conductor."""
        return self.footprint is not None

    @property
    def error(self) -> float:
        """The certified bound subtracted from the conductor distances (0 for a prism)."""
        return max((s.error for s in self.sheets), default=0.0)

    @cached_property
    def bbox(self) -> tuple[float, float, float, float, float, float]:
        """The box (xmin, ymin, zmin, xmax, ymax, zmax) of the core."""
        if self.is_prism:
            x0, y0, x1, y1 = self._footprint_box()
            return (x0, y0, self.bottom, x1, y1, self.top)
        boxes = np.array([s.box for s in self.sheets])
        lo, hi = boxes[:, :3].min(axis=0) - self.error, boxes[:, 3:].max(axis=0) + self.error
        return (*lo.tolist(), *hi.tolist())

    def _footprint_box(self):
        fp = self.footprint
        return fp.core_box if hasattr(fp, "core_box") else fp.bounds

    def _footprint_distance(self, xy: np.ndarray, gradient: bool = True):
        """The 2-D distance to the footprint's core (0 inside) and its unit normal (None
        without ``gradient``)."""
        fp = self.footprint
        if not gradient and hasattr(fp, "core_box"):  # an obstacle: its core distance
            return fp.distance(xy), None
        d, n = fp.distance_and_normal(xy)
        if not hasattr(fp, "core_box"):  # a region shape: signed
            d = np.maximum(d, 0.0)
        return d, n

    def distance(self, points, cutoff: float = math.inf) -> np.ndarray:
        """Return a lower bound of each point's (m, 3) 3-D distance to the core (exact for
        a prism, 0 inside; within ``error`` for a conductor). Points farther than ``cutoff``
        from the core's box get the distance to the box (a lower bound, >= ``cutoff``).

        >>> from ltlplan.geometry import Obstacle
        >>> hedge = solid_of(Obstacle("h", ((0.0, 0.0),), 1.0, 1.0, height=2.0))
        >>> hedge.distance([[0, 0, 3], [3, 4, 1], [0, 0, 1]]).tolist()
        [1.0, 5.0, 0.0]
        """
        return self._distances(_as3(points), cutoff, gradient=False)[0]

    def distance_and_gradient(self, points, cutoff: float = math.inf
                              ) -> tuple[np.ndarray, np.ndarray]:
        """Return :meth:`distance` and its unit gradient (m, 3), pointing away from the core
        where the distance is positive ((0, 0, 1) on the core)."""
        return self._distances(_as3(points), cutoff, gradient=True)

    def _distances(self, pts: np.ndarray, cutoff: float, gradient: bool):
        dist = np.empty(len(pts))
        grad = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
        near = _box_distance(pts, self.bbox) <= cutoff
        far = ~near
        dist[far] = _box_distance(pts[far], self.bbox)
        if far.any() and gradient:
            grad[far] = _unit3(pts[far] - np.clip(pts[far], self.bbox[:3], self.bbox[3:]))
        idx = np.flatnonzero(near)
        for lo in range(0, len(idx), _CHUNK):
            rows = idx[lo:lo + _CHUNK]
            d, g = (self._prism(pts[rows], gradient) if self.is_prism
                    else self._conductor(pts[rows], cutoff))
            dist[rows] = d
            if gradient:
                grad[rows] = g
        return (dist, grad) if gradient else (dist, None)

    def _prism(self, p: np.ndarray, gradient: bool = True):
        d2, n2 = self._footprint_distance(p[:, :2], gradient)
        dz = np.maximum(np.maximum(self.bottom - p[:, 2], p[:, 2] - self.top), 0.0)
        d = np.hypot(d2, dz)
        if not gradient:
            return d, None
        up = np.where(p[:, 2] > self.top, 1.0, -1.0)
        return d, _unit3(np.column_stack([n2 * d2[:, None], up * dz]))

    def _conductor(self, p: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
        """Branch and bound over the sheets: a probe of each gives an upper bound, a sheet
        whose box is farther than the bound is skipped, and each sheet is searched only
        within the bound (its window of edges)."""
        bound = np.full(len(p), cutoff + self.error)
        near = np.zeros_like(p)
        boxes = [_box_distance(p, sheet.box) for sheet in self.sheets]
        for sheet, box in zip(self.sheets, boxes):
            rows = np.flatnonzero(box < bound)
            d, q = sheet.probe(p[rows])
            closer = d < bound[rows]
            bound[rows] = np.where(closer, d, bound[rows])
            near[rows] = np.where(closer[:, None], q, near[rows])
        for sheet, box in zip(self.sheets, boxes):
            rows = np.flatnonzero(box < bound)
            if not len(rows):
                continue
            d, q = sheet.nearest(p[rows], bound[rows])
            closer = d < bound[rows]
            bound[rows] = np.where(closer, d, bound[rows])
            near[rows] = np.where(closer[:, None], q, near[rows])
        return np.maximum(bound - self.error, 0.0), _unit3(p - near)

    def segment_distance(self, a, b) -> float:
        """Return a certified lower bound of the distance from segment ab (3-D) to the core:
        exact for a prism, the exact distance to the polylines minus ``error`` for a
        conductor.

        >>> from ltlplan.geometry import Obstacle
        >>> hedge = solid_of(Obstacle("h", ((0.0, 0.0),), 1.0, 1.0, height=2.0))
        >>> hedge.segment_distance([-5, 0, 3], [5, 0, 3]), hedge.segment_distance([-5, 0, 1], [5, 0, 1])
        (1.0, 0.0)
        """
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if self.is_prism:
            return _prism_segment(self, a, b)
        best = min(s.segment_distance(a, b) for s in self.sheets)
        return max(best - self.error, 0.0)


def _unit3(diff: np.ndarray) -> np.ndarray:
    norm = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    safe = np.where(norm > 0, norm, 1.0)
    return np.where(norm[:, None] > 0, diff / safe[:, None], np.array([0.0, 0.0, 1.0]))


def _footprint_edges(solid: Solid) -> tuple[np.ndarray, object]:
    """The footprint's core as 2-D segments (k, 4) and its filled area (None for a point or
    polyline core)."""
    fp = solid.footprint
    if hasattr(fp, "segments"):
        area = fp.geometry if fp.geometry.geom_type == "Polygon" else None
        return np.asarray(fp.segments()), area
    geom = fp.geometry
    edges = [np.hstack([xy[:-1], xy[1:]]) for part in shapely.get_parts(geom)
             for ring in shapely.get_rings(part) for xy in [shapely.get_coordinates(ring)]]
    return np.vstack(edges), geom


def _prism_segment(solid: Solid, a: np.ndarray, b: np.ndarray) -> float:
    """The exact distance from segment ab to the prism: split ab where it crosses the
    prism's bottom and top planes; within the slab it is the plan distance, above (below)
    the distance to the footprint's edges lifted to the top (bottom), or the height gap
    over the filled footprint."""
    edges, area = _footprint_edges(solid)
    za, zb = a[2], b[2]
    cuts = [0.0, 1.0]
    for level in (solid.bottom, solid.top):
        if math.isfinite(level) and (za - level) * (zb - level) < 0:
            cuts.append((level - za) / (zb - za))
    cuts.sort()
    best = math.inf
    for t0, t1 in itertools.pairwise(cuts):
        p, q = a + t0 * (b - a), a + t1 * (b - a)
        mid = (p[2] + q[2]) / 2
        level = (solid.top if mid > solid.top else solid.bottom if mid < solid.bottom
                 else None)
        best = min(best, _piece_distance(p, q, edges, area, level))
    return best


def _piece_distance(p, q, edges, area, level) -> float:
    """Distance from a piece pq lying on one side of the prism's slab (``level`` its
    nearest face, None inside the slab) to the prism."""
    k = len(edges)
    z = 0.0 if level is None else level
    e0 = np.column_stack([edges[:, :2], np.full(k, z)])
    e1 = np.column_stack([edges[:, 2:], np.full(k, z)])
    pp, qq = (p, q) if level is not None else (np.r_[p[:2], 0.0], np.r_[q[:2], 0.0])
    best = float(segment_segment_distance(pp, qq, e0, e1).min())
    if area is None:
        return best
    plan = (shapely.Point(p[:2]) if np.allclose(p[:2], q[:2])
            else shapely.LineString([p[:2], q[:2]]))
    hit = shapely.intersection(plan, area)
    if hit.is_empty:
        return best
    if level is None:
        return 0.0
    # the piece passes over (under) the filled footprint: the height gap at the ends of
    # the parts over it (z is linear along the piece)
    xy = shapely.get_coordinates(hit)
    d = q[:2] - p[:2]
    den = float(d @ d)
    s = np.clip((xy - p[:2]) @ d / den, 0.0, 1.0) if den > 0 else np.zeros(len(xy))
    heights = p[2] + s * (q[2] - p[2])
    return min(best, float(np.abs(heights - level).min()))


# ================================================================ a site's solids


def solid_of(obstacle) -> Solid:
    """Return the :class:`Solid` of an obstacle or line: a prism over [0, height] (no
    height: unbounded), a line's wall when ``crossing`` is forbidden or it has no heights,
    else its conductors."""
    kind = "line" if obstacle.is_line else "obstacle"
    common = {"name": obstacle.name, "kind": kind, "physical_radius": obstacle.radius,
                  "safety_radius": obstacle.safety_radius, "relaxable": obstacle.relaxable,
                  "source": obstacle}
    if obstacle.is_line and obstacle.heights is not None and obstacle.crossing == "allowed":
        return Solid(sheets=line_sheets(obstacle), **common)
    top = obstacle.height if obstacle.height is not None and not obstacle.is_line else math.inf
    return Solid(footprint=obstacle, top=top, **common)


def region_solid(region) -> Solid:
    """Return the prism of a region with a constant ``z`` band (every altitude without)."""
    lo, hi = region.z if region.z is not None else (-math.inf, math.inf)
    return Solid(region.name, "region", 0.0, 0.0, footprint=region.shape, bottom=lo, top=hi,
                 source=region)


def solids_of(ws) -> tuple[Solid, ...]:
    """Return the :class:`Solid` of every known obstacle and line of a site, in order."""
    return tuple(solid_of(o) for o in ws.obstacles)


def region_depth(region, points) -> np.ndarray:
    """Return the signed depth of 3-D points (m, 3) in a region's prism: the least of the
    plan depth and the distances to the ends of its z band (negative outside). A corridor's
    band follows the conductor: its vertical gaps are scaled by 1 / sqrt(1 + slope^2), the
    band's steepest slope, so the depth never exceeds the distance to the band's surface.

    >>> from ltlplan.geometry import Rect, Region
    >>> r = Region("g", Rect((0.0, 0.0), (4.0, 4.0)), z=(2.0, 6.0))
    >>> region_depth(r, [[2, 2, 5], [2, 2, 7], [1, 2, 4]]).tolist()
    [1.0, -1.0, 1.0]
    """
    pts = _as3(points)
    return np.minimum(-region.shape.distance_and_normal(pts[:, :2])[0],
                      band_depth(region, pts))


def band_depth(region, points, half: float | None = None) -> np.ndarray:
    """Return the signed depth of 3-D points (m, 3) in a region's z band alone (+inf
    without one); ``half`` replaces a corridor's half-height.

    >>> from ltlplan.geometry import Rect, Region
    >>> band_depth(Region("g", Rect((0.0, 0.0), (4.0, 4.0)), z=(2.0, 6.0)), [[9, 9, 3]])
    array([1.])
    """
    pts = _as3(points)
    if region.z is not None:
        lo, hi = region.z
        return np.minimum(pts[:, 2] - lo, hi - pts[:, 2])
    if not region.z_profile:
        return np.full(len(pts), np.inf)
    s_at, z_at = np.asarray(region.z_profile, dtype=float).T
    slope = float(np.abs(np.diff(z_at) / np.maximum(np.diff(s_at), 1e-12)).max())
    line = region.z_line or region.shape.line
    s = shapely.line_locate_point(_line_of(line), shapely.points(pts[:, :2]))
    gap = (region.z_half if half is None else half) - np.abs(pts[:, 2] - np.interp(s, s_at, z_at))
    return gap / math.hypot(1.0, slope)


_LINES: dict = {}


def _line_of(points) -> shapely.LineString:
    """The shapely line of a corridor's polyline, built once per polyline."""
    key = tuple(points)
    if key not in _LINES:
        _LINES[key] = shapely.LineString(points)
        shapely.prepare(_LINES[key])
    return _LINES[key]

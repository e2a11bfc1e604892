"""Shapes of a site and the one set of geometric functions every stage calls.

The same functions label grid cells, build the controller's barrier functions, check flown
trajectories and draw plots, so that the planner and the closed loop never disagree about
where an obstacle or a region is.

Obstacles are a *core* (a point for a tower, a polyline for a conductor) with a physical
radius and a safety radius around it; a point is inside the obstacle's AP when its distance to
the core is strictly less than the radius in force. Regions are closed shapes (boundary
included).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Point
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.ops import polylabel, substring

#: How the compiled loop tests containment in a region shape (``kernel_data``'s kind): by the
#: numbers of a disc or a rectangle, by a polygon's edges, or by asking Python (shapely).
KIND_DISC, KIND_RECT, KIND_POLYGON, KIND_PYTHON = 0, 1, 2, 3
_NO_EDGES = np.zeros((0, 4))


def _as_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    return pts.reshape(-1, 2)


def point_segment_distance(points, a, b) -> np.ndarray:
    """Return the distance of each point to the segment from ``a`` to ``b``.

    >>> float(point_segment_distance([[0.0, 1.0]], [-1.0, 0.0], [1.0, 0.0])[0])
    1.0
    """
    pts = _as_points(points)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ab = b - a
    denom = float(ab @ ab)
    if denom == 0.0:
        return np.hypot(*(pts - a).T)
    t = np.clip((pts - a) @ ab / denom, 0.0, 1.0)
    nearest = a + t[:, None] * ab
    return np.hypot(*(pts - nearest).T)


def segment_samples(p, qs: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Return points along each segment from ``p`` to a row of ``qs`` (k, 2), ends included,
    at most ``step`` apart, stacked, and the index where each segment's points start.

    >>> pts, starts = segment_samples((0.0, 0.0), np.array([[1.0, 0.0], [0.0, 0.5]]), 0.5)
    >>> pts[:, 0].tolist(), starts.tolist()
    ([0.0, 0.5, 1.0, 0.0, 0.0], [0, 3])
    """
    p = np.asarray(p, dtype=float)
    lengths = np.hypot(*(qs - p).T)
    counts = np.maximum(2, np.ceil(lengths / step).astype(int) + 1)
    owner = np.repeat(np.arange(len(qs)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    t = (np.arange(len(owner)) - starts[owner]) / (counts[owner] - 1)
    return p + t[:, None] * (qs[owner] - p), starts


@dataclass(frozen=True)
class Obstacle:
    """An obstacle: points within ``radius`` of its core collide, within ``safety_radius``
    are unsafe.

    ``core`` is one point (a tower, a tree) or a polyline (a conductor). ``relaxable`` is
    False for a live conductor, whose clearance is never traded for feasibility.
    """

    name: str
    core: tuple[tuple[float, float], ...]
    radius: float
    safety_radius: float
    relaxable: bool = True

    @property
    def center(self) -> tuple[float, float]:
        return self.core[0]

    @property
    def is_point(self) -> bool:
        """True for a point core (a tower, a tree), False for a polyline (a conductor)."""
        return len(self.core) == 1

    def segments(self) -> np.ndarray:
        """Return the core as (k, 4) segments (ax, ay, bx, by); a point is one degenerate one.

        >>> Obstacle("t", ((1.0, 2.0),), 0.5, 1.0).segments().tolist()
        [[1.0, 2.0, 1.0, 2.0]]
        """
        core = np.asarray(self.core, dtype=float).reshape(-1, 2)
        if self.is_point:
            return np.hstack([core, core])
        return np.hstack([core[:-1], core[1:]])

    def distance(self, points) -> np.ndarray:
        """Return the distance from each point to the obstacle's core."""
        pts = _as_points(points)
        if len(self.core) == 1:
            return np.hypot(*(pts - np.asarray(self.core[0])).T)
        return np.min(
            [point_segment_distance(pts, a, b) for a, b in zip(self.core, self.core[1:])], axis=0
        )

    def distance_and_normal(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Return the distance to the core and its gradient (unit, pointing away), per point.

        At a polyline's joints the nearest point jumps from one segment to the next; the
        gradient is that of the nearest segment, which is the distance's gradient wherever
        it has one.
        """
        pts = _as_points(points)
        if len(self.core) == 1:
            nearest = np.broadcast_to(np.asarray(self.core[0], dtype=float), pts.shape)
        else:
            best = np.full(len(pts), np.inf)
            nearest = np.zeros_like(pts)
            for a, b in zip(self.core, self.core[1:]):
                a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
                ab = b - a
                t = np.clip((pts - a) @ ab / float(ab @ ab), 0.0, 1.0)
                cand = a + t[:, None] * ab
                d = np.hypot(*(pts - cand).T)
                closer = d < best
                best = np.where(closer, d, best)
                nearest = np.where(closer[:, None], cand, nearest)
        diff = pts - nearest
        dist = np.hypot(diff[:, 0], diff[:, 1])
        safe = np.where(dist > 0, dist, 1.0)
        normal = np.where(dist[:, None] > 0, diff / safe[:, None], np.array([1.0, 0.0]))
        return dist, normal

    def bounds(self, relaxed: bool = False) -> tuple[float, float, float, float]:
        """The box (xmin, ymin, xmax, ymax) holding every point inside the radius in force."""
        core = np.asarray(self.core)
        r = self.keep_out(relaxed)
        return (*(core.min(axis=0) - r), *(core.max(axis=0) + r))

    def keep_out(self, relaxed: bool = False) -> float:
        """Return the radius in force: the physical one when relaxed (and relaxable)."""
        return self.radius if relaxed and self.relaxable else self.safety_radius

    def contains(self, points, relaxed: bool = False) -> np.ndarray:
        """Return a mask of the points strictly inside the radius in force."""
        return self.distance(points) < self.keep_out(relaxed)

    def barrier(self, points) -> np.ndarray:
        """Return h = distance to the core minus the safety radius (h >= 0 is safe)."""
        return self.distance(points) - self.safety_radius

    def segment_distance(self, p, q) -> float:
        """Return the least distance from the segment ``p``-``q`` to the core (exact)."""
        if len(self.core) == 1:
            return float(point_segment_distance([self.core[0]], p, q)[0])
        return float(shapely.distance(self.shape, LineString([p, q])))

    @property
    def shape(self):
        """The core as a shapely geometry (a Point or a LineString)."""
        return Point(self.core[0]) if len(self.core) == 1 else LineString(self.core)


@dataclass(frozen=True)
class Disc:
    """A closed disc."""

    center: tuple[float, float]
    radius: float

    def contains(self, points) -> np.ndarray:
        pts = _as_points(points)
        return np.hypot(*(pts - np.asarray(self.center)).T) <= self.radius

    def interior_point(self) -> tuple[float, float]:
        """A point deep inside the shape (a flight target that is surely in the region)."""
        return self.center

    @property
    def geometry(self):
        return Point(self.center).buffer(self.radius, quad_segs=32)

    def kernel_data(self) -> tuple[int, tuple[float, float, float, float], np.ndarray]:
        """Return (kind, row, edges): the disc as the compiled containment test takes it."""
        row = (float(self.center[0]), float(self.center[1]), float(self.radius), 0.0)
        return KIND_DISC, row, _NO_EDGES

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        r = self.radius
        return (self.center[0] - r, self.center[1] - r, self.center[0] + r, self.center[1] + r)


@dataclass(frozen=True)
class Rect:
    """A closed axis-aligned rectangle."""

    min: tuple[float, float]
    max: tuple[float, float]

    def contains(self, points) -> np.ndarray:
        pts = _as_points(points)
        lo, hi = np.asarray(self.min), np.asarray(self.max)
        return np.all((pts >= lo) & (pts <= hi), axis=1)

    def interior_point(self) -> tuple[float, float]:
        """A point deep inside the shape (a flight target that is surely in the region)."""
        return ((self.min[0] + self.max[0]) / 2, (self.min[1] + self.max[1]) / 2)

    @property
    def geometry(self):
        return shapely.box(self.min[0], self.min[1], self.max[0], self.max[1])

    def kernel_data(self) -> tuple[int, tuple[float, float, float, float], np.ndarray]:
        """Return (kind, row, edges): the rectangle as the compiled containment test takes it."""
        row = (float(self.min[0]), float(self.min[1]), float(self.max[0]), float(self.max[1]))
        return KIND_RECT, row, _NO_EDGES

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (*self.min, *self.max)


@dataclass(frozen=True)
class Polygon:
    """A closed polygon (boundary inclusive), possibly with holes or in several parts."""

    geometry: object  # a shapely Polygon or MultiPolygon

    @classmethod
    def from_points(cls, points) -> Polygon:
        return cls(ShapelyPolygon(points))

    def contains(self, points) -> np.ndarray:
        pts = _as_points(points)
        return shapely.intersects_xy(self.geometry, pts[:, 0], pts[:, 1])

    def interior_point(self) -> tuple[float, float]:
        return deepest_point(self.geometry)

    def kernel_data(self) -> tuple[int, tuple[float, float, float, float], np.ndarray]:
        """Return (kind, row, edges): every ring's edges (x0, y0, x1, y1) and, in ``row[0]``,
        the coordinate scale; a geometry the compiled test cannot read is left to Python."""
        geom = self.geometry
        if not (geom.geom_type in ("Polygon", "MultiPolygon") and not geom.is_empty
                and geom.is_valid):
            return KIND_PYTHON, (0.0, 0.0, 0.0, 0.0), _NO_EDGES
        edges, scale = [], 0.0
        for part in shapely.get_parts(geom):
            for ring in shapely.get_rings(part):
                xy = shapely.get_coordinates(ring)
                scale = max(scale, float(np.abs(xy).max()))
                edges.append(np.hstack([xy[:-1], xy[1:]]))
        return KIND_POLYGON, (scale, 0.0, 0.0, 0.0), np.vstack(edges).reshape(-1, 4)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return tuple(self.geometry.bounds)

    def outlines(self) -> list[np.ndarray]:
        """The exterior rings, as (n, 2) arrays (for plots)."""
        parts = getattr(self.geometry, "geoms", [self.geometry])
        return [np.asarray(part.exterior.coords) for part in parts]


def deepest_point(geometry) -> tuple[float, float]:
    """Return the point of a shape farthest from its boundary (of its largest part).

    >>> deepest_point(shapely.box(0, 0, 2, 2))
    (1.0, 1.0)
    """
    parts = getattr(geometry, "geoms", [geometry])
    largest = max(parts, key=lambda g: g.area)
    p = polylabel(largest, tolerance=1e-3)
    return (round(p.x, 9), round(p.y, 9))


def corridor(line, start: float, stop: float, standoff: float, width: float, side: str):
    """Return the one-sided offset band of a polyline's stretch as a shapely geometry.

    The band holds the points at distance ``standoff`` +- ``width``/2 from the stretch
    between the lengths ``start`` < ``stop`` (metres along the line), on the ``side`` seen
    walking from the line's first point to its last.

    >>> band = corridor([(0, 0), (10, 0)], 0.0, 10.0, 3.0, 1.0, "right")
    >>> [round(v, 6) for v in band.bounds], round(band.area, 6)
    ([0.0, -3.5, 10.0, -2.5], 10.0)
    """
    stretch = substring(LineString(line), start, stop)
    sign = 1.0 if side == "left" else -1.0
    outer = stretch.buffer(sign * (standoff + width / 2), single_sided=True, cap_style="flat")
    inner = stretch.buffer(sign * (standoff - width / 2), single_sided=True, cap_style="flat")
    return outer.difference(inner) if standoff > width / 2 else outer


def line_length(points) -> float:
    """Return the length of a polyline."""
    return float(LineString(points).length)


@dataclass(frozen=True)
class Region:
    """A named region; its name is an AP true at the points of its shape."""

    name: str
    shape: Disc | Rect | Polygon

    def contains(self, points) -> np.ndarray:
        return self.shape.contains(points)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return self.shape.bounds

    def interior_point(self) -> tuple[float, float]:
        return self.shape.interior_point()


OBS = "obs"


def _in_box(pts: np.ndarray, box) -> np.ndarray:
    return np.flatnonzero((pts[:, 0] >= box[0]) & (pts[:, 1] >= box[1])
                          & (pts[:, 0] <= box[2]) & (pts[:, 1] <= box[3]))


def label_sets_sparse(obstacles, regions, points, relaxed: bool = False,
                      candidates=None) -> dict[str, np.ndarray]:
    """Return, per AP, the sorted indices of the points where it holds.

    Each shape is evaluated only on the points inside its bounding box: ``candidates(box)``
    returns their indices (by default a scan of all points; a grid passes its index window).
    The APs are every obstacle, ``obs`` (their union) and every region.
    """
    pts = _as_points(points)
    if candidates is None:
        def candidates(box):
            return _in_box(pts, box)

    out: dict[str, np.ndarray] = {}
    union = []
    for ob in obstacles:
        idx = candidates(ob.bounds(relaxed))
        out[ob.name] = idx[ob.contains(pts[idx], relaxed)] if len(idx) else idx
        union.append(out[ob.name])
    out[OBS] = np.unique(np.concatenate(union)) if union else np.zeros(0, dtype=np.int64)
    for region in regions:
        idx = candidates(region.bounds)
        out[region.name] = idx[region.contains(pts[idx])] if len(idx) else idx
    return out


def label_matrix(
    obstacles, regions, points, relaxed: bool = False
) -> tuple[list[str], np.ndarray]:
    """Return the APs and a boolean matrix (points x APs): which APs hold at each point.

    The APs are every obstacle, ``obs`` (their union) and every region, sorted by name.

    >>> aps, m = label_matrix([Obstacle("t", ((0.0, 0.0),), 0.5, 1.0)], [], [[0.5, 0], [3, 0]])
    >>> aps, m.tolist()
    (['obs', 't'], [[True, True], [False, False]])
    """
    pts = _as_points(points)
    sparse = label_sets_sparse(obstacles, regions, pts, relaxed)
    aps = sorted(sparse)
    matrix = np.zeros((len(pts), len(aps)), dtype=bool)
    for k, ap in enumerate(aps):
        matrix[sparse[ap], k] = True
    return aps, matrix


def labels_at(obstacles, regions, points, relaxed: bool = False) -> list[tuple[str, ...]]:
    """Return, for each point, the sorted tuple of APs that hold there."""
    aps, mat = label_matrix(obstacles, regions, points, relaxed)
    return [tuple(ap for ap, on in zip(aps, row) if on) for row in mat]

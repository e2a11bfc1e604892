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


def segment_segment_distance(p, q, a, b) -> float:
    """Return the least distance between segment ``p``-``q`` and segment ``a``-``b``.

    >>> segment_segment_distance([0, 0], [2, 0], [1, -1], [1, 1])
    0.0
    """
    p, q, a, b = (np.asarray(v, dtype=float) for v in (p, q, a, b))

    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    d1, d2 = q - p, b - a
    denom = cross(d1, d2)
    if denom != 0.0:
        t = cross(a - p, d2) / denom
        s = cross(a - p, d1) / denom
        if 0.0 <= t <= 1.0 and 0.0 <= s <= 1.0:
            return 0.0
    return float(
        min(
            point_segment_distance([p], a, b)[0],
            point_segment_distance([q], a, b)[0],
            point_segment_distance([a], p, q)[0],
            point_segment_distance([b], p, q)[0],
        )
    )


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
        """Return the least distance from the segment ``p``-``q`` to the core."""
        if len(self.core) == 1:
            return float(point_segment_distance([self.core[0]], p, q)[0])
        return min(segment_segment_distance(p, q, a, b) for a, b in zip(self.core, self.core[1:]))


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


@dataclass(frozen=True)
class Region:
    """A named region; its name is an AP true at the points of its shape."""

    name: str
    shape: Disc | Rect

    def contains(self, points) -> np.ndarray:
        return self.shape.contains(points)

    def interior_point(self) -> tuple[float, float]:
        return self.shape.interior_point()


OBS = "obs"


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
    columns: dict[str, np.ndarray] = {}
    union = np.zeros(len(pts), dtype=bool)
    for ob in obstacles:
        columns[ob.name] = ob.contains(pts, relaxed)
        union |= columns[ob.name]
    columns[OBS] = union
    for region in regions:
        columns[region.name] = region.contains(pts)
    aps = sorted(columns)
    if not aps:
        return aps, np.zeros((len(pts), 0), dtype=bool)
    return aps, np.stack([columns[ap] for ap in aps], axis=1)


def labels_at(obstacles, regions, points, relaxed: bool = False) -> list[tuple[str, ...]]:
    """Return, for each point, the sorted tuple of APs that hold there."""
    aps, mat = label_matrix(obstacles, regions, points, relaxed)
    return [tuple(ap for ap, on in zip(aps, row) if on) for row in mat]

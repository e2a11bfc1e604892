"""Shapes of a site, behind one protocol that every stage calls.

Every shape is one class that knows, for points given as an (n, 2) array:

- ``contains(points)``: a boolean mask, vectorised with numpy;
- ``distance_and_normal(points)``: a distance and its unit gradient per point (to the core for
  an :class:`Obstacle`; signed, negative inside, to the boundary for every other shape);
- ``bounds``: the box ``(xmin, ymin, xmax, ymax)`` holding every contained point (a property);
- ``geometry``: the shape as a shapely geometry (exact segment distances, intersections);
- ``draw(ax, **style)``: how it is drawn on a matplotlib Axes.

Region shapes (:class:`RegionShape`: :class:`Disc`, :class:`Rect`, :class:`Polygon`,
:class:`Corridor`) also give ``kernel_data()`` for the compiled loop and ``interior_point()``
for a flight target. Labels, waypoint checks, the trace check and plots use only this
protocol, so a new region shape is one subclass of :class:`RegionShape` (and its tests): its
``kernel_data()`` defaults to :data:`KIND_PYTHON`, which the compiled loop decides by calling
back into Python.

Obstacles are a *core* (a point for a tower, a polyline for a conductor) with a physical
radius and a safety radius around it; a point is inside the obstacle's AP when its distance to
the core is strictly less than the radius in force (the shape :meth:`Obstacle.zone`). Regions
are closed shapes (boundary included).
"""

from __future__ import annotations

import itertools
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely
from shapely.geometry import LineString, Point
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.geometry.polygon import orient
from shapely.ops import polylabel, substring

__all__ = [
    "KIND_DISC", "KIND_POLYGON", "KIND_PYTHON", "KIND_RECT", "POLYGON_RADIUS", "Corridor",
    "Disc", "KeepOut", "Obstacle", "Polygon", "PolygonObstacle", "Rect", "Region", "RegionShape", "Shape", "corridor",
    "deepest_point", "line_length", "point_segment_distance", "segment_samples", "translated",
]

#: How the compiled loop tests containment in a region shape (``kernel_data``'s kind): by the
#: numbers of a disc or a rectangle, by a polygon's edges, or by asking Python (``contains``).
KIND_DISC, KIND_RECT, KIND_POLYGON, KIND_PYTHON = 0, 1, 2, 3
_NO_EDGES = np.zeros((0, 4))
_NO_ROW = (0.0, 0.0, 0.0, 0.0)
#: The normal given where the gradient is undefined (on a core, on a boundary).
_FALLBACK_NORMAL = np.array([1.0, 0.0])

Box = tuple[float, float, float, float]
KernelData = tuple[int, tuple[float, float, float, float], np.ndarray]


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


def _unit(diff: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Return ``diff / dist`` row by row, the fallback normal where ``dist`` is 0."""
    safe = np.where(dist > 0, dist, 1.0)
    return np.where(dist[:, None] > 0, diff / safe[:, None], _FALLBACK_NORMAL)


# ================================================================ the protocol


class Shape(ABC):
    """What every shape of a site knows (see the module's docstring).

    An abstract base rather than a duck-typed protocol: a subclass that leaves one of these
    out cannot be instantiated, so no stage ever meets a shape it cannot label or draw.
    """

    @property
    @abstractmethod
    def bounds(self) -> Box:
        """The box (xmin, ymin, xmax, ymax) holding every point the shape contains."""

    @abstractmethod
    def contains(self, points) -> np.ndarray:
        """Return a boolean mask of the points (n, 2) inside the shape."""

    @abstractmethod
    def distance_and_normal(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Return per point a distance (n,) and its unit gradient (n, 2)."""

    #: The shape as a shapely geometry (exact segment distances, intersections, the trace
    #: check's common part of regions): a property, or a dataclass field, of every shape. Not
    #: abstract because a dataclass field cannot override an abstract property.
    geometry: object

    @abstractmethod
    def draw(self, ax, **style) -> None:
        """Draw the shape on a matplotlib Axes; ``style`` overrides the patch defaults."""


class RegionShape(Shape):
    """A closed region shape (boundary included), the shape of a :class:`Region`.

    ``distance_and_normal`` is the signed distance to the boundary (negative inside) and its
    gradient (pointing outward); the default is shapely's exact distance to ``geometry``.
    """

    def kernel_data(self) -> KernelData:
        """Return (kind, row, edges): the shape as the compiled containment test takes it.

        The default, :data:`KIND_PYTHON`, has the loop ask :meth:`contains`: correct for any
        shape, slower than a compiled kind.
        """
        return KIND_PYTHON, _NO_ROW, _NO_EDGES

    def interior_point(self) -> tuple[float, float]:
        """A point deep inside the shape (a flight target that is surely in the region)."""
        return deepest_point(self.geometry)

    def distance_and_normal(self, points) -> tuple[np.ndarray, np.ndarray]:
        pts = _as_points(points)
        geoms = shapely.points(pts)
        boundary = self.geometry.boundary
        dist = shapely.distance(geoms, boundary)
        nearest = shapely.get_coordinates(shapely.shortest_line(geoms, boundary))
        nearest = nearest.reshape(-1, 2, 2)[:, 1]
        sign = np.where(self.contains(pts), -1.0, 1.0)
        return sign * dist, sign[:, None] * _unit(pts - nearest, dist)


def _patch_style(style: dict, **defaults) -> dict:
    return {**defaults, **style}


# ================================================================ region shapes


@dataclass(frozen=True)
class Disc(RegionShape):
    """A closed disc."""

    center: tuple[float, float]
    radius: float

    def contains(self, points) -> np.ndarray:
        pts = _as_points(points)
        return np.hypot(*(pts - np.asarray(self.center)).T) <= self.radius

    def distance_and_normal(self, points) -> tuple[np.ndarray, np.ndarray]:
        pts = _as_points(points)
        diff = pts - np.asarray(self.center, dtype=float)
        dist = np.hypot(diff[:, 0], diff[:, 1])
        return dist - self.radius, _unit(diff, dist)

    def interior_point(self) -> tuple[float, float]:
        return self.center

    @property
    def geometry(self):
        return Point(self.center).buffer(self.radius, quad_segs=32)

    def kernel_data(self) -> KernelData:
        row = (float(self.center[0]), float(self.center[1]), float(self.radius), 0.0)
        return KIND_DISC, row, _NO_EDGES

    @property
    def bounds(self) -> Box:
        r = self.radius
        return (self.center[0] - r, self.center[1] - r, self.center[0] + r, self.center[1] + r)

    def draw(self, ax, **style) -> None:
        from matplotlib.patches import Circle

        ax.add_patch(Circle(self.center, self.radius, **_patch_style(style, alpha=0.3)))


@dataclass(frozen=True)
class Rect(RegionShape):
    """A closed axis-aligned rectangle."""

    min: tuple[float, float]
    max: tuple[float, float]

    def contains(self, points) -> np.ndarray:
        pts = _as_points(points)
        lo, hi = np.asarray(self.min), np.asarray(self.max)
        return np.all((pts >= lo) & (pts <= hi), axis=1)

    def interior_point(self) -> tuple[float, float]:
        return ((self.min[0] + self.max[0]) / 2, (self.min[1] + self.max[1]) / 2)

    @property
    def geometry(self):
        return shapely.box(self.min[0], self.min[1], self.max[0], self.max[1])

    def kernel_data(self) -> KernelData:
        row = (float(self.min[0]), float(self.min[1]), float(self.max[0]), float(self.max[1]))
        return KIND_RECT, row, _NO_EDGES

    @property
    def bounds(self) -> Box:
        return (*self.min, *self.max)

    def draw(self, ax, **style) -> None:
        from matplotlib.patches import Rectangle

        w, h = self.max[0] - self.min[0], self.max[1] - self.min[1]
        ax.add_patch(Rectangle(self.min, w, h, **_patch_style(style, alpha=0.3)))


@dataclass(frozen=True)
class Polygon(RegionShape):
    """A closed polygon (boundary inclusive), possibly with holes or in several parts."""

    geometry: object  # a shapely Polygon or MultiPolygon

    @classmethod
    def from_points(cls, points) -> Polygon:
        """Return the polygon with the given corners, in order."""
        return cls(ShapelyPolygon(points))

    def contains(self, points) -> np.ndarray:
        pts = _as_points(points)
        return shapely.intersects_xy(self.geometry, pts[:, 0], pts[:, 1])

    def kernel_data(self) -> KernelData:
        """Return (kind, row, edges): every ring's edges (x0, y0, x1, y1) and, in ``row[0]``,
        the coordinate scale; a geometry the compiled test cannot read is left to Python."""
        geom = self.geometry
        if not (geom.geom_type in ("Polygon", "MultiPolygon") and not geom.is_empty
                and geom.is_valid):
            return KIND_PYTHON, _NO_ROW, _NO_EDGES
        edges, scale = [], 0.0
        for part in shapely.get_parts(geom):
            for ring in shapely.get_rings(part):
                xy = shapely.get_coordinates(ring)
                scale = max(scale, float(np.abs(xy).max()))
                edges.append(np.hstack([xy[:-1], xy[1:]]))
        return KIND_POLYGON, (scale, 0.0, 0.0, 0.0), np.vstack(edges).reshape(-1, 4)

    @property
    def bounds(self) -> Box:
        return tuple(self.geometry.bounds)

    def draw(self, ax, **style) -> None:
        # lighter than a disc or rectangle: a corridor's band overlaps its end parts
        style = _patch_style(style, alpha=0.2)
        for part in shapely.get_parts(self.geometry):
            if part.geom_type == "Polygon":
                ax.add_patch(_polygon_patch(part, **style))
            else:  # a geometry that is no area still shows where it is
                for piece in shapely.get_parts(part):
                    xy = shapely.get_coordinates(piece)
                    ax.plot(xy[:, 0], xy[:, 1], color=style.get("color"))


def _polygon_patch(part, **style):
    """Return a matplotlib patch of a shapely Polygon, its holes left open."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path

    # holes wind against the exterior, so matplotlib's nonzero fill leaves them open
    part = orient(part, 1.0)
    rings = [part.exterior, *part.interiors]
    verts = np.vstack([np.asarray(r.coords) for r in rings])
    codes = np.concatenate([[Path.MOVETO] + [Path.LINETO] * (len(r.coords) - 2)
                            + [Path.CLOSEPOLY] for r in rings])
    return PathPatch(Path(verts, codes), **style)


def corridor(line, start: float, stop: float, standoff: float, width: float, side: str):
    """Return the one-sided offset band of a polyline's stretch as a shapely geometry.

    The band holds the points at distance ``standoff`` +- ``width``/2 from the stretch
    between the lengths ``start`` < ``stop`` (metres along the line), on the ``side`` seen
    walking from the line's first point to its last.

    >>> band = corridor([(0, 0), (10, 0)], 0.0, 10.0, 3.0, 1.0, "right")
    >>> [round(v, 6) for v in band.bounds], round(band.area, 6)
    ([0.0, -3.5, 10.0, -2.5], 10.0)
    """
    stretch = shapely.get_coordinates(substring(LineString(line), start, stop))
    sign = 1.0 if side == "left" else -1.0
    outer = _side_band(stretch, standoff + width / 2, sign)
    if standoff > width / 2:
        # the two unions meet the line at intersections rounded differently: grown by a
        # rounding's width (the whole line's, so a corridor's head and tail share it), the
        # inner band leaves no spike reaching back to the line
        eps = 1e-11 * (1.0 + float(np.abs(np.asarray(line, dtype=float)).max()))
        inner = _side_band(stretch, standoff - width / 2, sign)
        return outer.difference(inner.buffer(eps, join_style="mitre"))
    return outer


#: Segments per quarter circle of a corridor's round outer corners (shapely's default is 8).
_ARC_QUAD_SEGS = 16


def _side_band(points: np.ndarray, depth: float, sign: float):
    """Return the points within ``depth`` of a polyline on one side (``sign`` +1 left, -1
    right): one flat-ended strip beside each segment, and a round wedge at each corner that
    turns away from that side. A union of strips, not one offset of the whole polyline: an
    offset drops the part of a strip that reaches back past a short leg bent towards the
    side, which is still within ``depth`` of the line."""
    pieces = []
    normals = []
    for a, b in itertools.pairwise(points):
        d = b - a
        length = float(np.hypot(*d))
        if length == 0.0:
            continue
        n = sign * np.array([-d[1], d[0]]) / length
        normals.append((a, b, n, d))
        pieces.append(ShapelyPolygon([a, b, b + depth * n, a + depth * n]))
    for (_, v, n1, d1), (_, _, n2, d2) in itertools.pairwise(normals):
        turn = d1[0] * d2[1] - d1[1] * d2[0]
        if sign * turn >= 0:
            continue  # turning towards the side: the strips overlap, no gap to fill
        t1 = math.atan2(n1[1], n1[0])
        sweep = math.remainder(math.atan2(n2[1], n2[0]) - t1, 2 * math.pi)
        steps = max(2, math.ceil(abs(sweep) / (math.pi / 2) * _ARC_QUAD_SEGS))
        t = t1 + np.linspace(0.0, sweep, steps + 1)
        arc = v + depth * np.column_stack([np.cos(t), np.sin(t)])
        pieces.append(ShapelyPolygon([v, *arc]))
    return shapely.union_all(pieces)


@dataclass(frozen=True)
class Corridor(Polygon):
    """An inspection corridor: the band :func:`corridor` of a line's stretch, a polygon that
    remembers the line, the stretch (metres along the line), stand-off, width and side.

    >>> c = Corridor(((0.0, 0.0), (10.0, 0.0)), 2.0, 8.0, 3.0, 1.0, "right")
    >>> [round(v, 9) for v in c.bounds], c.midline().tolist()
    ([2.0, -3.5, 8.0, -2.5], [[2.0, -3.0], [8.0, -3.0]])
    >>> [round(v, 9) for v in c.head().bounds]
    [2.0, -3.5, 3.0, -2.5]
    """

    geometry: object = field(init=False, repr=False, compare=False)
    line: tuple[tuple[float, float], ...]
    start: float
    stop: float
    standoff: float
    width: float
    side: str = "right"

    def __post_init__(self) -> None:
        # plain tuples: the corridor stays hashable and compares by value
        object.__setattr__(self, "line", tuple((float(x), float(y)) for x, y in self.line))
        band = corridor(self.line, self.start, self.stop, self.standoff, self.width, self.side)
        object.__setattr__(self, "geometry", band)

    def midline(self) -> np.ndarray:
        """Return the points (n, 2) of the stretch's offset at the stand-off: the corridor's
        middle, the line to fly along it."""
        stretch = substring(LineString(self.line), self.start, self.stop)
        sign = 1.0 if self.side == "left" else -1.0
        return shapely.get_coordinates(shapely.offset_curve(stretch, sign * self.standoff))

    def head(self) -> Corridor:
        """Return the first ``width`` metres of the corridor (where an inspection begins)."""
        return Corridor(self.line, self.start, self.start + self.width, self.standoff,
                        self.width, self.side)

    def tail(self) -> Corridor:
        """Return the last ``width`` metres of the corridor (where an inspection ends)."""
        return Corridor(self.line, self.stop - self.width, self.stop, self.standoff,
                        self.width, self.side)


# ================================================================ obstacles


@dataclass(frozen=True)
class Obstacle(Shape):
    """An obstacle: points within ``radius`` of its core collide, within ``safety_radius``
    are unsafe.

    ``core`` is one point (a tower, a tree) or a polyline (a conductor). ``relaxable`` is
    False for a live conductor, whose clearance is never traded for feasibility. As a
    :class:`Shape`, an obstacle is its zone under the safety radius; its distance and normal
    are to the core (the barrier functions' distance).
    """

    name: str
    core: tuple[tuple[float, float], ...]
    radius: float
    safety_radius: float
    relaxable: bool = True
    #: metres per second the core moves at (issue 14: the time-varying barrier); ``core`` is
    #: where it is at t = 0
    velocity: tuple[float, float] = (0.0, 0.0)
    #: issue 23 (3-D sites, :mod:`ltlplan.geometry.solids`): the top above ground (None:
    #: unbounded, the 2-D obstacle); for a line, the attachment height per point, the sag
    #: range (lo, hi) per span, the conductors' offsets (dy left, dz) and ``crossing``
    height: float | None = None
    heights: tuple[float, ...] | None = None
    sag: tuple[tuple[float, float], ...] = ()
    wires: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    crossing: str = "forbidden"

    @property
    def moving(self) -> bool:
        """True when the obstacle has a velocity."""
        return bool(self.velocity[0] or self.velocity[1])

    def distance_at(self, points, t) -> np.ndarray:
        """Return the distance from the points (n, 2) to the core where it is at the times
        ``t`` (a number or (n,)).

        >>> Obstacle("t", ((0.0, 0.0),), 0.5, 1.0, velocity=(1.0, 0.0)).distance_at(
        ...     [[3.0, 0.0]], 2.0).tolist()
        [1.0]
        """
        pts = _as_points(points)
        back = np.asarray(t, dtype=float).reshape(-1, 1) * np.asarray(self.velocity, float)
        return self.distance(pts - back)

    @property
    def center(self) -> tuple[float, float]:
        """The core's first point (a tower's position)."""
        return self.core[0]

    @property
    def is_point(self) -> bool:
        """True for a point core (a tower, a tree), False for a polyline (a conductor)."""
        return len(self.core) == 1

    @property
    def is_line(self) -> bool:
        """True for a polyline core (a conductor: what an inspection follows)."""
        return not self.is_point

    def segments(self) -> np.ndarray:
        """Return the core as (k, 4) segments (ax, ay, bx, by); a point is one degenerate one.

        The array is read-only: it is computed once per obstacle, as labelling a large grid
        asks for it once per shape.

        >>> Obstacle("t", ((1.0, 2.0),), 0.5, 1.0).segments().tolist()
        [[1.0, 2.0, 1.0, 2.0]]
        """
        return self._segments

    @cached_property
    def _segments(self) -> np.ndarray:
        core = np.asarray(self.core, dtype=float).reshape(-1, 2)
        segs = np.hstack([core, core]) if self.is_point else np.hstack([core[:-1], core[1:]])
        segs.setflags(write=False)
        return segs

    @cached_property
    def core_box(self) -> Box:
        """The box (xmin, ymin, xmax, ymax) of the core itself."""
        core = np.asarray(self.core, dtype=float).reshape(-1, 2)
        lo, hi = core.min(axis=0), core.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def distance(self, points) -> np.ndarray:
        """Return the distance from each point to the obstacle's core."""
        pts = _as_points(points)
        segs = self.segments()
        dist = point_segment_distance(pts, segs[0, :2], segs[0, 2:])
        for seg in segs[1:]:
            dist = np.minimum(dist, point_segment_distance(pts, seg[:2], seg[2:]))
        return dist

    def distance_and_normal(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Return the distance to the core and its gradient (unit, pointing away), per point.

        At a polyline's joints the nearest point jumps from one segment to the next; the
        gradient is that of the first nearest segment, which is the distance's gradient
        wherever it has one. On the core itself the normal is (1, 0).
        """
        pts = _as_points(points)
        best = np.full(len(pts), np.inf)
        nearest = np.zeros_like(pts)
        for seg in self.segments():
            a, ab = seg[:2], seg[2:] - seg[:2]
            denom = float(ab @ ab)
            t = np.clip((pts - a) @ ab / denom, 0.0, 1.0) if denom > 0 else np.zeros(len(pts))
            cand = a + t[:, None] * ab
            d = np.hypot(*(pts - cand).T)
            closer = d < best
            best = np.where(closer, d, best)
            nearest = np.where(closer[:, None], cand, nearest)
        diff = pts - nearest
        dist = np.hypot(diff[:, 0], diff[:, 1])
        return dist, _unit(diff, dist)

    def keep_out(self, relaxed: bool = False) -> float:
        """Return the radius in force: the physical one when relaxed (and relaxable)."""
        return self.radius if relaxed and self.relaxable else self.safety_radius

    def zone(self, relaxed: bool = False) -> KeepOut:
        """Return the shape where the obstacle's AP holds under the radius in force."""
        return KeepOut(self, self.keep_out(relaxed))

    def contains(self, points, relaxed: bool = False) -> np.ndarray:
        """Return a mask of the points strictly inside the radius in force."""
        return self.distance(points) < self.keep_out(relaxed)

    @property
    def bounds(self) -> Box:
        """The box holding every point inside either radius (the larger zone's box)."""
        return KeepOut(self, max(self.radius, self.safety_radius)).bounds

    @property
    def geometry(self):
        """The core as a shapely geometry (a Point or a LineString)."""
        return Point(self.core[0]) if self.is_point else LineString(self.core)

    def draw(self, ax, **style) -> None:
        """Draw the obstacle: a tower filled to its radius, its safety radius dashed and its
        name inside; a conductor as a thick line in its dashed clearance band, named at its
        first point. ``style`` may set the ``color``."""
        if self.is_point:
            color = style.get("color", "tab:red")
            KeepOut(self, self.radius).draw(ax, color=color, alpha=0.8, lw=0)
            self.zone().draw(ax, fill=False, ls="--", color=color, lw=1.2)
            ax.annotate(self.name, self.center, ha="center", va="center", fontsize=7,
                        color="white")
            return
        color = style.get("color", "tab:orange")
        self.zone().draw(ax, fill=False, ls="--", color=color, lw=1.0)
        core = np.asarray(self.core, dtype=float)
        ax.plot(core[:, 0], core[:, 1], color=color, lw=2.5)
        ax.annotate(self.name, self.core[0], fontsize=7, color=color, xytext=(4, 4),
                    textcoords="offset points")


#: The physical radius of a :class:`PolygonObstacle` unless given: the polygon itself is what
#: collides, and a zone is where the distance is strictly below the radius, so the radius
#: must be positive for the polygon's own points to be in it.
POLYGON_RADIUS = 0.01


@dataclass(frozen=True)
class PolygonObstacle(Obstacle):
    """An area that collides as a whole: a wood, a building, a substation.

    ``core`` is the polygon's boundary, closed (``core[0] == core[-1]``); the core is the
    filled polygon, so :meth:`distance` is 0 inside and the distance to the ring outside, and
    ``geometry`` is the polygon (labels and path checks measure shapely distances to it).
    ``radius`` is a thin band (:data:`POLYGON_RADIUS`), ``safety_radius`` the safety buffer.

    :meth:`segments` (inherited) are the ring's edges, and the compiled closed loop builds its
    barriers from segments only: outside the polygon the nearest segment's distance is the
    polygon's, and a barrier keeps the vehicle outside, so the loop needs no interior test.

    >>> o = PolygonObstacle.from_points("w", [(0, 0), (4, 0), (4, 2), (0, 2)], 1.0)
    >>> o.distance([(2, 1), (2, 3), (6, 1)]).tolist(), len(o.segments())
    ([0.0, 1.0, 2.0], 4)
    """

    @classmethod
    def from_points(cls, name: str, points, safety_radius: float,
                    radius: float = POLYGON_RADIUS) -> PolygonObstacle:
        """Return the obstacle of the polygon with the given corners, in order."""
        ring = shapely.get_coordinates(ShapelyPolygon(points).exterior)
        return cls(name, tuple((float(x), float(y)) for x, y in ring), radius, safety_radius)

    @property
    def is_line(self) -> bool:
        return False

    @cached_property
    def _polygon(self):
        polygon = ShapelyPolygon(self.core)
        shapely.prepare(polygon)
        return polygon

    @property
    def geometry(self):
        """The filled polygon (a shapely Polygon)."""
        return self._polygon

    def _inside(self, pts: np.ndarray) -> np.ndarray:
        return shapely.intersects_xy(self._polygon, pts[:, 0], pts[:, 1])

    def distance(self, points) -> np.ndarray:
        pts = _as_points(points)
        return np.where(self._inside(pts), 0.0, super().distance(pts))

    def distance_and_normal(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Return the distance (0 inside) and its gradient; inside, the normal points to the
        nearest boundary point, the way out."""
        pts = _as_points(points)
        dist, normal = super().distance_and_normal(pts)
        inside = self._inside(pts)
        return np.where(inside, 0.0, dist), np.where(inside[:, None], -normal, normal)

    def draw(self, ax, **style) -> None:
        """Draw the polygon filled, its safety buffer dashed, its name at its deepest point."""
        color = style.get("color", "tab:olive")
        ax.add_patch(_polygon_patch(self._polygon, color=color, alpha=0.5, lw=0))
        self.zone().draw(ax, fill=False, ls="--", color=color, lw=1.0)
        ax.annotate(self.name, deepest_point(self._polygon), ha="center", va="center",
                    fontsize=7, color="black")


@dataclass(frozen=True)
class KeepOut(Shape):
    """The open zone within ``radius`` of an obstacle's core: where its AP holds.

    Its distance is signed to the zone's boundary (the core distance minus the radius), so
    ``h = -distance`` is the barrier function of the radius.
    """

    obstacle: Obstacle
    radius: float

    def contains(self, points) -> np.ndarray:
        return self.obstacle.distance(points) < self.radius

    def distance_and_normal(self, points) -> tuple[np.ndarray, np.ndarray]:
        dist, normal = self.obstacle.distance_and_normal(points)
        return dist - self.radius, normal

    @property
    def bounds(self) -> Box:
        x0, y0, x1, y1 = self.obstacle.core_box
        r = self.radius
        return (x0 - r, y0 - r, x1 + r, y1 + r)

    @property
    def geometry(self):
        return self.obstacle.geometry.buffer(self.radius)

    def draw(self, ax, **style) -> None:
        from matplotlib.patches import Circle
        from matplotlib.patches import Polygon as PolygonPatch

        if self.obstacle.is_point:
            ax.add_patch(Circle(self.obstacle.center, self.radius, **style))
        else:
            ax.add_patch(PolygonPatch(np.asarray(self.geometry.exterior.coords), **style))


# ================================================================ regions


@dataclass(frozen=True)
class Region:
    """A named region; its name is an AP true at the points of its shape."""

    name: str
    shape: RegionShape
    #: metres per second its shape moves at (a moving target, issue 14); the shape is where
    #: it is at t = 0
    velocity: tuple[float, float] = (0.0, 0.0)
    #: issue 23: the altitude band [min, max] (None: every altitude); a corridor of a line
    #: with heights has instead a band ``z_half`` round the centre heights ``z_profile``,
    #: (metres along the line, centre z) pairs, interpolated
    z: tuple[float, float] | None = None
    z_profile: tuple[tuple[float, float], ...] = ()
    z_half: float = 0.0
    #: the line (plan) the profile's metres are measured along (kept when a tube replaces
    #: the corridor's shape by a polygon)
    z_line: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.shape, RegionShape):
            raise TypeError(f"region {self.name!r}: {type(self.shape).__name__} is not a "
                            "RegionShape")

    def contains(self, points) -> np.ndarray:
        return self.shape.contains(points)

    @property
    def moving(self) -> bool:
        """True when the region has a velocity."""
        return bool(self.velocity[0] or self.velocity[1])

    def contains_at(self, points, t) -> np.ndarray:
        """Return a mask of the points (n, 2) inside the region at the times ``t`` (a number
        or (n,)): the points moved back by velocity * t, inside the shape at t = 0.

        >>> r = Region("g", Disc((0.0, 0.0), 1.0), velocity=(1.0, 0.0))
        >>> r.contains_at([[3.0, 0.0], [3.0, 0.0]], np.array([0.0, 3.0])).tolist()
        [False, True]
        """
        pts = _as_points(points)
        back = np.asarray(t, dtype=float).reshape(-1, 1) * np.asarray(self.velocity, float)
        return self.shape.contains(pts - back)

    def at(self, t: float) -> Region:
        """Return the region as it is at time ``t``, standing still there."""
        if not self.moving:
            return self
        dx, dy = self.velocity[0] * t, self.velocity[1] * t
        return Region(self.name, translated(self.shape, dx, dy), z=self.z,
                      z_profile=self.z_profile, z_half=self.z_half, z_line=self.z_line)

    @property
    def bounds(self) -> Box:
        return self.shape.bounds

    def interior_point(self) -> tuple[float, float]:
        return self.shape.interior_point()


def translated(shape: RegionShape, dx: float, dy: float) -> RegionShape:
    """Return a disc, rectangle or polygon moved by (dx, dy).

    >>> translated(Disc((1.0, 2.0), 0.5), 1.0, -1.0).center
    (2.0, 1.0)
    """
    if isinstance(shape, Disc):
        return Disc((shape.center[0] + dx, shape.center[1] + dy), shape.radius)
    if isinstance(shape, Rect):
        return Rect((shape.min[0] + dx, shape.min[1] + dy), (shape.max[0] + dx, shape.max[1] + dy))
    if isinstance(shape, Polygon):
        return Polygon(shapely.transform(shape.geometry, lambda xy: xy + (dx, dy)))
    raise TypeError(f"a {type(shape).__name__} region cannot move")


def deepest_point(geometry) -> tuple[float, float]:
    """Return the point of a shape farthest from its boundary (of its largest part).

    >>> deepest_point(shapely.box(0, 0, 2, 2))
    (1.0, 1.0)
    """
    parts = getattr(geometry, "geoms", [geometry])
    largest = max(parts, key=lambda g: g.area)
    p = polylabel(largest, tolerance=1e-3)
    return (round(p.x, 9), round(p.y, 9))


def line_length(points) -> float:
    """Return the length of a polyline."""
    return float(LineString(points).length)

"""Labels: which APs hold at which points, through the shape protocol only.

An obstacle's AP holds in its zone under the radius in force (:meth:`Obstacle.zone`), ``obs``
in the union of those zones, a region's AP in its shape. Each shape is evaluated only on the
points inside its ``bounds``, so a million cells cost about the area the shapes cover.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import shapely

from ltlplan.geometry.shapes import Box, Disc, Polygon, Rect, Region, Shape, _as_points

__all__ = ["MASKED", "OBS", "GridCentres", "cell_label_sets", "label_matrix", "label_sets_sparse",
           "labels_at", "shrunk_shape", "tube_regions", "union_indices"]

#: The AP true wherever any obstacle's AP is.
OBS = "obs"
#: The label of the grid cells a mask leaves out (``grid.mask``): no automaton edge is
#: enabled by a label set holding it, so the searches never leave such a cell (no
#: workspace AP can be named so).
MASKED = "~masked"


class GridCentres:
    """The centres of a regular grid's cells without storing them: ``self[idx]`` is the
    (n, 2) array of the centres of cells ``idx`` (cell (i, j) is ``j * nx + i``), and
    :meth:`window` the sorted cells whose centres can lie in a box, so that a shape is
    evaluated on its own window and a grid of 10^7 cells never holds 10^7 x 2 centres.

    >>> g = GridCentres(5, 3, 0.0, 0.0, 1.0)
    >>> g[[0, 6]].tolist(), g.window((1.6, 1.6, 2.4, 2.4)).tolist()
    ([[0.5, 0.5], [1.5, 1.5]], [6, 7, 11, 12])
    """

    def __init__(self, nx: int, ny: int, xmin: float, ymin: float, resolution: float):
        self.nx, self.ny, self.xmin, self.ymin, self.res = nx, ny, xmin, ymin, resolution

    def __len__(self) -> int:
        return self.nx * self.ny

    def __getitem__(self, idx) -> np.ndarray:
        cells = np.asarray(idx, dtype=np.int64)
        j = cells // self.nx
        out = np.empty((len(cells), 2))
        out[:, 0] = self.xmin + ((cells - j * self.nx) + 0.5) * self.res
        out[:, 1] = self.ymin + (j + 0.5) * self.res
        return out

    def window(self, box: Box) -> np.ndarray:
        """Return the sorted cells whose centres can lie in ``box`` (a superset, by the
        grid's arithmetic: the shape's own test decides)."""
        res, nx = self.res, self.nx
        i0 = max(0, int(np.floor((box[0] - self.xmin) / res - 0.5)))
        i1 = min(nx - 1, int(np.ceil((box[2] - self.xmin) / res - 0.5)))
        j0 = max(0, int(np.floor((box[1] - self.ymin) / res - 0.5)))
        j1 = min(self.ny - 1, int(np.ceil((box[3] - self.ymin) / res - 0.5)))
        if i0 > i1 or j0 > j1:
            return np.zeros(0, dtype=np.int64)
        rows = np.arange(j0, j1 + 1, dtype=np.int64)[:, None] * nx
        return (rows + np.arange(i0, i1 + 1, dtype=np.int64)).ravel()


def union_indices(parts, n: int) -> np.ndarray:
    """Return the sorted union of index arrays into ``range(n)``: by a mark per index when
    that is cheaper than sorting the concatenation (hashing or sorting millions of
    overlapping indices took seconds on a 10^7-cell grid).

    >>> union_indices([np.array([3, 1]), np.array([1, 5])], 8).tolist()
    [1, 3, 5]
    """
    parts = [np.asarray(p, dtype=np.int64) for p in parts]
    total = sum(len(p) for p in parts)
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    if n <= 32 * total:
        marks = np.zeros(n, dtype=np.bool_)
        for p in parts:
            marks[p] = True
        return np.flatnonzero(marks)
    flat = np.sort(np.concatenate(parts))
    keep = np.empty(len(flat), dtype=np.bool_)
    keep[0] = True
    np.not_equal(flat[1:], flat[:-1], out=keep[1:])
    return flat[keep]


def _points(points):
    """The points as an (n, 2) array, or a :class:`GridCentres` as it is; and their default
    candidates."""
    if isinstance(points, GridCentres):
        return points, points.window
    pts = _as_points(points)

    def candidates(box):
        return _in_box(pts, box)
    return pts, candidates


def _in_box(pts: np.ndarray, box: Box) -> np.ndarray:
    return np.flatnonzero((pts[:, 0] >= box[0]) & (pts[:, 1] >= box[1])
                          & (pts[:, 0] <= box[2]) & (pts[:, 1] <= box[3]))


def _holds(shape: Shape, pts: np.ndarray, candidates: Callable[[Box], np.ndarray]) -> np.ndarray:
    idx = candidates(shape.bounds)
    return idx[shape.contains(pts[idx])] if len(idx) else idx


def label_sets_sparse(obstacles, regions, points, relaxed: bool = False,
                      candidates: Callable[[Box], np.ndarray] | None = None
                      ) -> dict[str, np.ndarray]:
    """Return, per AP, the sorted indices of the points where it holds.

    Each shape is evaluated only on the points inside its bounding box: ``candidates(box)``
    returns their indices, sorted (by default a scan of all points; a grid passes its index
    window). The APs are every obstacle, ``obs`` (their union) and every region.

    >>> from ltlplan.geometry import Disc, Obstacle, Region
    >>> out = label_sets_sparse([Obstacle("t", ((0.0, 0.0),), 0.5, 1.0)],
    ...                         [Region("g", Disc((2.0, 0.0), 1.0))], [[0.7, 0], [1.5, 0]])
    >>> {ap: idx.tolist() for ap, idx in out.items()}
    {'t': [0], 'obs': [0], 'g': [1]}
    >>> label_sets_sparse([Obstacle("t", ((0.0, 0.0),), 0.5, 1.0)], [], [[0.7, 0]], True)["t"]
    array([], dtype=int64)
    """
    pts, default = _points(points)
    candidates = candidates or default
    out: dict[str, np.ndarray] = {}
    for ob in obstacles:
        out[ob.name] = _holds(ob.zone(relaxed), pts, candidates)
    out[OBS] = union_indices([out[ob.name] for ob in obstacles], len(pts))
    for region in regions:
        out[region.name] = _holds(region.shape, pts, candidates)
    return out


def _expand(box: Box, by: float) -> Box:
    return (box[0] - by, box[1] - by, box[2] + by, box[3] + by)


def _boxes(pts: np.ndarray, half: float):
    return shapely.box(pts[:, 0] - half, pts[:, 1] - half, pts[:, 0] + half, pts[:, 1] + half)


def _zone_cells(ob, radius: float, pts, half: float, candidates) -> tuple[np.ndarray, np.ndarray]:
    """(inside, touch): the squares wholly within ``radius`` of the core, and those with a
    point strictly within it. The centre distance decides all but a band of width
    ``half * sqrt 2`` around the zone's edge, where the square's exact distance to the core
    (shapely, a point or a polyline: exact) decides touching."""
    x0, y0, x1, y1 = ob.core_box
    idx = candidates((x0 - radius - half, y0 - radius - half, x1 + radius + half,
                      y1 + radius + half))
    if not len(idx):
        return idx, idx
    p = pts[idx]
    d = ob.distance(p)
    diag = half * np.sqrt(2.0)
    if ob.is_point:  # the square's farthest corner, exactly
        off = np.abs(p - np.asarray(ob.center)) + half
        inside = idx[np.hypot(off[:, 0], off[:, 1]) < radius]
    else:
        inside = idx[d + diag < radius]
    band = (d >= radius) & (d - diag < radius)
    near = idx[band]
    exact = shapely.distance(_boxes(p[band], half), ob.geometry) < radius
    touch = np.sort(np.concatenate([idx[d < radius], near[exact]]))
    return inside, touch


def _region_cells(shape, pts, half: float, candidates) -> tuple[np.ndarray, np.ndarray]:
    """(inside, touch) of a closed region shape: squares covered by it, squares meeting it."""
    if isinstance(shape, Rect):
        idx = candidates(_expand(shape.bounds, half))
        p = pts[idx]
        lo, hi = np.asarray(shape.min), np.asarray(shape.max)
        inside = ((p - half >= lo) & (p + half <= hi)).all(axis=1)
        touch = ((p + half >= lo) & (p - half <= hi)).all(axis=1)
        return idx[inside], idx[touch]
    if isinstance(shape, Disc):
        idx = candidates(_expand(shape.bounds, half))
        p = pts[idx] - np.asarray(shape.center)
        far = np.hypot(np.abs(p[:, 0]) + half, np.abs(p[:, 1]) + half)
        gap = np.hypot(np.maximum(np.abs(p[:, 0]) - half, 0.0),
                       np.maximum(np.abs(p[:, 1]) - half, 0.0))
        return idx[far <= shape.radius], idx[gap <= shape.radius]
    idx = candidates(_expand(shape.bounds, half))
    if not len(idx):
        return idx, idx
    geom = shape.geometry
    shapely.prepare(geom)
    band = _boundary_band(geom, half, candidates)
    near = np.isin(idx, band, assume_unique=True)
    p = pts[idx[~near]]
    # a square off the band meets no boundary: it is inside or outside with its centre
    centre = idx[~near][shapely.intersects_xy(geom, p[:, 0], p[:, 1])]
    band = idx[near]
    boxes = _boxes(pts[band], half)
    inside = np.concatenate([centre, band[shapely.covers(geom, boxes)]])
    touch = np.concatenate([centre, band[shapely.intersects(geom, boxes)]])
    return np.sort(inside), np.sort(touch)


def _boundary_band(geom, half: float, candidates) -> np.ndarray:
    """Return the sorted cells (a superset) whose closed square of half-width ``half`` can
    meet the boundary of ``geom``: the windows of its pieces, each at most ``8 half`` long,
    grown by the square's half-diagonal."""
    lines = shapely.segmentize(shapely.boundary(geom), 8.0 * half)
    grow = half * np.sqrt(2.0) * (1 + 1e-9) + 1e-12
    cells = []
    for part in shapely.get_parts(lines):
        xy = shapely.get_coordinates(part)
        for (x0, y0), (x1, y1) in zip(xy[:-1].tolist(), xy[1:].tolist()):
            cells.append(candidates((min(x0, x1) - grow, min(y0, y1) - grow,
                                     max(x0, x1) + grow, max(y0, y1) + grow)))
    return np.unique(np.concatenate(cells)) if cells else np.zeros(0, dtype=np.int64)


def cell_label_sets(obstacles, regions, centres, half: float, relaxed: bool = False,
                    candidates: Callable[[Box], np.ndarray] | None = None
                    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Return two mappings AP -> sorted cell indices: where the AP holds on the whole closed
    square of half-width ``half`` around each centre, and where it holds somewhere on it.

    Obstacles use the radius in force (as :func:`label_sets_sparse`), ``obs`` is the union;
    ``candidates`` as there.

    >>> from ltlplan.geometry import Obstacle
    >>> inside, touch = cell_label_sets([Obstacle("t", ((0.0, 0.0),), 0.5, 1.0)], [],
    ...                                 [[0.2, 0], [1.3, 0], [2, 0]], 0.5)
    >>> inside["t"].tolist(), touch["t"].tolist()
    ([0], [0, 1])
    """
    pts, default = _points(centres)
    candidates = candidates or default
    inside: dict[str, np.ndarray] = {}
    touch: dict[str, np.ndarray] = {}
    for ob in obstacles:
        inside[ob.name], touch[ob.name] = _zone_cells(ob, ob.keep_out(relaxed), pts, half,
                                                      candidates)
    for part in (inside, touch):
        part[OBS] = union_indices([part[ob.name] for ob in obstacles], len(pts))
    for region in regions:
        inside[region.name], touch[region.name] = _region_cells(region.shape, pts, half,
                                                                candidates)
    return inside, touch


def label_matrix(
    obstacles, regions, points, relaxed: bool = False
) -> tuple[list[str], np.ndarray]:
    """Return the APs and a boolean matrix (points x APs): which APs hold at each point.

    The APs are every obstacle, ``obs`` (their union) and every region, sorted by name.

    >>> from ltlplan.geometry import Obstacle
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
    if len(mat) < 2:
        return [tuple(ap for ap, on in zip(aps, row) if on) for row in mat]
    # a flight's samples keep their letter for long stretches: each stretch spelled once
    # (a long flight's hundred thousand rows cost seconds one by one)
    starts = np.flatnonzero(np.r_[True, (mat[1:] != mat[:-1]).any(axis=1)])
    names = [tuple(ap for ap, on in zip(aps, mat[i]) if on) for i in starts]
    stretch = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, len(mat)]))
    return [names[i] for i in stretch]


# ================================================================ the tube

#: Segments per quarter circle of the buffers below; their chords are grown by
#: 1 / cos(pi / (4 QUAD_SEGS)) so that each polygon holds the exact offset (grown) or lies
#: inside it (shrunk): the tube is never read thinner than it is.
QUAD_SEGS = 8
_CHORD = 1.0 / math.cos(math.pi / (4 * QUAD_SEGS))


class Nowhere(Polygon):
    """A region shape holding no point (a region shrunk away by the tube): an empty
    geometry, with a box of no area at the place the region was, so that every window of
    cells and every tree of boxes finds nothing."""

    def __init__(self, at: tuple[float, float]):
        object.__setattr__(self, "geometry", shapely.Polygon())
        object.__setattr__(self, "_at", (float(at[0]), float(at[1])))

    @property
    def bounds(self) -> Box:
        x, y = self._at
        return (x, y, x, y)

    def contains(self, points) -> np.ndarray:
        return np.zeros(len(_as_points(points)), dtype=bool)


def _nowhere(shape) -> Nowhere:
    x0, y0, x1, y1 = shape.bounds
    return Nowhere(((x0 + x1) / 2, (y0 + y1) / 2))


def _shrunk(region: Region, union, tube: float):
    """The points of ``region`` at least ``tube`` from the outside of ``union`` (the region
    and the asserted regions it touches), in closed form for a lone disc or rectangle."""
    shape = region.shape
    if union is None and isinstance(shape, Disc):
        return Disc(shape.center, shape.radius - tube) if shape.radius >= tube else _nowhere(shape)
    if union is None and isinstance(shape, Rect):
        lo = (shape.min[0] + tube, shape.min[1] + tube)
        hi = (shape.max[0] - tube, shape.max[1] - tube)
        return Rect(lo, hi) if lo[0] <= hi[0] and lo[1] <= hi[1] else _nowhere(shape)
    own = shape.geometry
    if union is None:
        inner = shapely.buffer(own, -tube * _CHORD, quad_segs=QUAD_SEGS)
    else:  # tube-deep in the union, near the region (overlapping the next one's depth)
        inner = shapely.intersection(shapely.buffer(own, 2 * tube, quad_segs=QUAD_SEGS),
                                     shapely.buffer(union, -tube * _CHORD, quad_segs=QUAD_SEGS))
    inner = shapely.make_valid(inner)
    inner = shapely.union_all([g for g in shapely.get_parts(inner) if g.geom_type == "Polygon"]
                              ) if not inner.is_empty else inner
    return _nowhere(shape) if inner.is_empty else Polygon(inner)


def shrunk_shape(region: Region, tube: float):
    """Return the shape of the points of ``region`` at least ``tube`` deep in it (a shape
    holding no point when the region is too thin)."""
    return _shrunk(region, None, tube)


def _grown(region: Region, tube: float):
    """The points within ``tube`` of ``region`` (a polygon holding the exact offset)."""
    shape = region.shape
    if isinstance(shape, Disc):
        return Disc(shape.center, shape.radius + tube)
    return Polygon(shapely.buffer(shape.geometry, tube * _CHORD, quad_segs=QUAD_SEGS))


def _holds_all(outer, inner) -> bool:
    """True when ``outer`` holds ``inner`` but for slivers of rounding."""
    return shapely.area(shapely.difference(inner, outer)) <= 1e-9 * max(shapely.area(inner), 1.0)


def tube_regions(regions, polarity: dict[str, int], tube: float,
                 deep: frozenset[str] = frozenset()) -> tuple[Region, ...]:
    """Return ``regions`` as the robust labels read them, for a path whose flight strays up
    to ``tube`` from it: a region the formula only asserts (``polarity`` +1) holds on the
    points at least ``tube`` deep in it and the asserted regions it touches but is not part
    of (so the path can pass from one region of a chain to the next across their common
    edge, and still enters a corridor's end cap deep), one it only
    negates (-1) on the points within ``tube`` of it; the others as they are. Across a
    shared edge an asserted region reaches ``tube`` into the next (a flight there is in one
    or the other); the regions named in ``deep`` hold only ``tube`` deep in themselves
    (the verification's own-depth rule, :func:`ltlplan.paths.verify.shallow_regions`,
    decides which visits need that). A formula monotone in its APs that accepts the word
    of these labels, each region it holds entered ``tube`` deep, accepts the word of every
    flight within the tube.

    >>> rs = tube_regions([Region("a", Rect((0.0, 0.0), (2.0, 2.0))),
    ...                    Region("b", Disc((5.0, 0.0), 1.0))], {"a": 1, "b": -1}, 0.5)
    >>> rs[0].shape, rs[1].shape
    (Rect(min=(0.5, 0.5), max=(1.5, 1.5)), Disc(center=(5.0, 0.0), radius=1.5))
    """
    if tube <= 0:
        return tuple(regions)
    asserted = [r for r in regions if polarity.get(r.name) == 1]
    geoms = {r.name: r.shape.geometry for r in asserted}
    out = []
    for r in regions:
        sign = polarity.get(r.name)
        if sign == 1:
            mine = geoms[r.name]
            # a region holding this one (a corridor round its end cap) is no next region
            # to pass to: leaving the cap inside the corridor needs no depth in the cap
            touching = [g for name, g in geoms.items()
                        if name != r.name and shapely.intersects(mine, g)
                        and not _holds_all(g, mine)]
            union = (shapely.union_all([mine, *touching])
                     if touching and r.name not in deep else None)
            out.append(replace(r, shape=_shrunk(r, union, tube)))
        elif sign == -1:
            out.append(replace(r, shape=_grown(r, tube)))
        else:
            out.append(r)
    return tuple(out)

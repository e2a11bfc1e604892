"""The 3-D grid of a site with heights: the plane grid's cells times the altitude layers of
``ws.band``, labelled conservatively in 3-D.

Voxel ``k * nx * ny + c`` is plane cell c (:mod:`ltlplan.transys.grid`) at altitude
``band.layers[k]``: a closed box of half-widths (res / 2, res / 2, dz / 2), dz the layer
spacing. The moves are the plane's (4 or 8) at the same layer and straight up and down, each
weighing its 3-D length: 11 moves with the hover at connectivity 8, against 27 for the
26-neighbourhood (``diagonal``: each plane move also one layer up and one down), so the
search relaxes 2.5 times fewer edges per voxel; the diagonal climbs the grid leaves out are
flown all the same, the waypoints' 3-D line-of-sight shortcuts
(:func:`~ltlplan.paths.waypoints.run_waypoints3`) straightening the grid's staircases.

Labels, as on the plane (:class:`~ltlplan.transys.grid.GridTS`): an AP the formula only
negates holds on every voxel some point of which is within its radius (3-D distance), an AP
it only asserts on the voxels it wholly holds, one of both polarities by the voxel's centre.
Prisms (an obstacle with a ``height``, a region with a constant ``z`` band) are decided
from the plane's exact square tests and the layer's z interval; a conductor (a line with
``crossing: allowed``) and a corridor's band along it from
:meth:`~ltlplan.geometry.solids.Solid.distance` / :func:`~ltlplan.geometry.solids.region_depth`
at the voxel's centre with its half-diagonal (both are lower bounds and 1-Lipschitz, so the
touched voxels are a superset and the held ones a subset); walls (no height, or a line whose
crossing is forbidden) label whole columns as on the plane.
"""

from __future__ import annotations

import math

import numpy as np

from ltlplan.geometry import OBS, GridCentres, union_indices
from ltlplan.geometry.labels import _region_cells, _zone_cells
from ltlplan.geometry.solids import Band, band_depth, region_depth, solid_of
from ltlplan.transys.grid import (
    _MOVES4,
    _MOVES8,
    GridTS,
    _apply_mask,
    _label_ids,
    cell_of,
    label_polarity,
)
from ltlplan.workspace import Workspace

__all__ = [
    "band_step",
    "build_grid3d",
    "held_band",
    "labels3",
    "layer_of",
    "moves3d",
    "point_labels3",
    "voxel_mask",
    "z_tubed",
]


def moves3d(connectivity: int, res: float, dz: float, diagonal: bool = False
            ) -> tuple[tuple[tuple[int, int, float], ...], tuple[int, ...]]:
    """Return the moves (di, dj, 3-D length) and their layer steps: the hover, the plane's
    moves, straight up and down, then with ``diagonal`` each plane move one layer up and
    one down.

    >>> moves, dk = moves3d(4, 1.0, 2.0)
    >>> len(moves), dk, moves[-1]
    (7, (0, 0, 0, 0, 0, 1, -1), (0, 0, 2.0))
    >>> moves, dk = moves3d(4, 1.0, 1.0, diagonal=True)
    >>> len(moves), round(moves[-1][2] ** 2, 9)
    (15, 2.0)
    """
    plane = _MOVES8 if connectivity == 8 else _MOVES4
    steps = ([(di, dj, 0) for di, dj in plane] + [(0, 0, 1), (0, 0, -1)]
             + [(di, dj, dk) for di, dj in plane[1:] for dk in (1, -1) if diagonal])
    moves = tuple((di, dj, math.sqrt((di * res) ** 2 + (dj * res) ** 2 + (dk * dz) ** 2))
                  for di, dj, dk in steps)
    return moves, tuple(dk for _, _, dk in steps)


def layer_of(layers: np.ndarray, z: float) -> int:
    """Return the index of the layer nearest altitude ``z``.

    >>> layer_of(np.array([5.0, 10.0, 15.0]), 11.0)
    1
    """
    return int(np.argmin(np.abs(np.asarray(layers) - z)))


class _Voxels:
    """The voxel arithmetic of one grid: centres, windows of columns, and the layers an
    interval of altitudes meets."""

    def __init__(self, ws: Workspace):
        nx, ny = ws.shape
        xmin, ymin, _, _ = ws.bounds
        self.res = ws.resolution
        self.columns = GridCentres(nx, ny, xmin, ymin, self.res)
        self.ncells = nx * ny
        self.z = np.asarray(ws.band.layers, dtype=float)
        self.dz = float(ws.band.resolution)
        self.half = self.res / 2
        self.hz = self.dz / 2
        self.diag2 = self.half * math.sqrt(2.0)
        self.diag3 = math.sqrt(2 * self.half ** 2 + self.hz ** 2)

    @property
    def count(self) -> int:
        return self.ncells * len(self.z)

    def stack(self, cols: np.ndarray, layers) -> np.ndarray:
        """Return the voxels of columns ``cols`` at ``layers``, sorted."""
        layers = np.asarray(layers, dtype=np.int64)
        return (layers[:, None] * self.ncells + np.asarray(cols, dtype=np.int64)[None, :]).ravel()

    def points(self, voxels: np.ndarray) -> np.ndarray:
        voxels = np.asarray(voxels, dtype=np.int64)
        return np.column_stack([self.columns[voxels % self.ncells],
                                self.z[voxels // self.ncells]])

    def near(self, box2, zlo: float, zhi: float, grow: float) -> np.ndarray:
        """Return the voxels whose centres may lie within ``grow`` of the box (plane box,
        altitudes [zlo, zhi])."""
        cols = self.columns.window((box2[0] - grow, box2[1] - grow, box2[2] + grow,
                                    box2[3] + grow))
        layers = np.flatnonzero((self.z >= zlo - grow) & (self.z <= zhi + grow))
        return self.stack(cols, layers)


def _prism_cells(ob, radius: float, top: float, vox: _Voxels
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(inside, touch) voxels of an obstacle's prism over [0, top] grown by ``radius``: at
    the layers whose voxels reach below the top, the plane's exact square tests; above, the
    distance bound hypot(plane gap, height gap) over the voxel."""
    inside2, touch2 = _zone_cells(ob, radius, vox.columns, vox.half, vox.columns.window)
    low = np.flatnonzero(vox.z - vox.hz <= top)
    whole = np.flatnonzero(vox.z + vox.hz <= top)
    inside = [vox.stack(inside2, whole)]
    touch = [vox.stack(touch2, low)]
    high = np.flatnonzero(vox.z + vox.hz > top)
    if len(high) and np.isfinite(top):
        x0, y0, x1, y1 = ob.core_box
        grow = radius + vox.diag2
        cols = vox.columns.window((x0 - grow, y0 - grow, x1 + grow, y1 + grow))
        d = ob.distance(vox.columns[cols])
        for k in high.tolist():
            gap_lo = max(0.0, vox.z[k] - vox.hz - top)
            gap_hi = vox.z[k] + vox.hz - top
            if vox.z[k] - vox.hz > top:
                touch.append(vox.stack(cols[np.hypot(np.maximum(d - vox.diag2, 0.0), gap_lo)
                                            < radius], [k]))
            inside.append(vox.stack(cols[np.hypot(d + vox.diag2, gap_hi) < radius], [k]))
    return np.unique(np.concatenate(inside)), np.unique(np.concatenate(touch))


def _conductor_cells(solid, radius: float, vox: _Voxels) -> tuple[np.ndarray, np.ndarray]:
    """(inside, touch) voxels of a conductor's tube of ``radius``, from the certified
    distance at the centre and the voxel's half-diagonal."""
    x0, y0, z0, x1, y1, z1 = solid.bbox
    idx = vox.near((x0, y0, x1, y1), z0, z1, radius + vox.diag3)
    d = solid.distance(vox.points(idx), cutoff=radius + vox.diag3)
    return idx[d + solid.error + vox.diag3 < radius], idx[d - vox.diag3 < radius]


def _obstacle_cells(ob, relaxed: bool, vox: _Voxels) -> tuple[np.ndarray, np.ndarray]:
    solid = solid_of(ob)
    radius = ob.keep_out(relaxed)
    if not solid.is_prism:
        return _conductor_cells(solid, radius, vox)
    if math.isfinite(solid.top):
        return _prism_cells(ob, radius, solid.top, vox)
    inside2, touch2 = _zone_cells(ob, radius, vox.columns, vox.half, vox.columns.window)
    every = np.arange(len(vox.z))
    return vox.stack(inside2, every), vox.stack(touch2, every)


def _region_voxels(region, tube: float, vox: _Voxels) -> tuple[np.ndarray, np.ndarray]:
    """(inside, touch) voxels of a region (its plan shape as given: already through the
    tube), its z band shrunk by ``tube`` for inside and grown by it for touch."""
    inside2, touch2 = _region_cells(region.shape, vox.columns, vox.half, vox.columns.window)
    if region.z is None and not region.z_profile:
        every = np.arange(len(vox.z))
        return vox.stack(inside2, every), vox.stack(touch2, every)
    if region.z is not None:
        lo, hi = region.z
        whole = np.flatnonzero((vox.z - vox.hz >= lo + tube) & (vox.z + vox.hz <= hi - tube))
        meets = np.flatnonzero((vox.z + vox.hz >= lo - tube) & (vox.z - vox.hz <= hi + tube))
        return vox.stack(inside2, whole), vox.stack(touch2, meets)
    # a corridor's band |z - c(s)| <= half along its conductor: the plan by the exact square
    # tests; over a voxel z strays hz from its centre's and c(s) at most slope x the
    # square's half-diagonal (s, the distance along the line, is 1-Lipschitz in the plan)
    every = np.arange(len(vox.z))
    stretch = math.hypot(1.0, _band_slope(region))  # band_depth's scale, undone
    reach = vox.hz + _band_slope(region) * vox.diag2
    inner = vox.stack(inside2, every)
    deep = band_depth(region, vox.points(inner), region.z_half - tube) * stretch
    outer = vox.stack(touch2, every)
    wide = band_depth(region, vox.points(outer), region.z_half + tube) * stretch
    return inner[deep >= reach], outer[wide > -reach]


def _band_slope(region) -> float:
    """The steepest slope of a corridor's band centre (its ``z_profile``), as
    :func:`~ltlplan.geometry.solids.band_depth` scales by it."""
    s_at, z_at = np.asarray(region.z_profile, dtype=float).T
    return float(np.abs(np.diff(z_at) / np.maximum(np.diff(s_at), 1e-12)).max())


def band_step(ws: Workspace, tube: float, polarity: dict[str, int] | None = None) -> float:
    """Return the largest layer spacing at which every z band the formula asserts holds a
    layer of voxels wholly inside it ``tube`` deep (:func:`_region_voxels`'s test), and
    along a corridor's sloping band two layers overlapping at every column so that the
    staircase connects; inf when no asserted region has a z band, <= 0 when no spacing
    is enough (the plane's cells are too wide for the band's slope).

    A corridor's test keeps |z - c(s)| <= half - tube - dz / 2 - slope x the square's
    half-diagonal; two layers dz apart both pass at some column iff dz is at most
    half - tube - slope x half-diagonal. A constant band [lo, hi] surely holds a layer when
    dz <= (hi - lo) / 2 - tube.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5},
    ...     "regions": [{"name": "a", "rect": {"min": [1, 1], "max": [3, 3]}, "z": [4, 5]}]})
    >>> round(band_step(ws, 0.2, {"a": 1}), 6)
    0.3
    """
    signs = label_polarity(ws, polarity or {})
    half_diag = ws.resolution / math.sqrt(2.0)
    need = math.inf
    for region in ws.regions:
        if signs.get(region.name, 1) <= 0:
            continue
        if region.z is not None:
            need = min(need, (region.z[1] - region.z[0]) / 2 - tube)
        elif region.z_profile:
            need = min(need, region.z_half - tube - _band_slope(region) * half_diag)
    return need


def held_band(ws: Workspace, tube: float, polarity: dict[str, int] | None = None):
    """Return ``ws.band`` with its layer spacing divided (the plane unchanged) until every
    asserted z band holds a layer tube deep (:func:`band_step`): the old layers stay among
    the new. The band as it is when it holds them already, or when no spacing can.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5},
    ...     "altitude": {"min": 1, "max": 7, "resolution": 1},
    ...     "regions": [{"name": "a", "rect": {"min": [1, 1], "max": [3, 3]}, "z": [4, 5]}]})
    >>> held_band(ws, 0.2, {"a": 1}).resolution
    0.25
    """
    band = ws.band
    need = band_step(ws, tube, polarity) * (1 - 1e-9)
    if not need > 0 or band.resolution <= need:
        return band
    return Band(band.min, band.max, band.resolution / math.ceil(band.resolution / need))


def z_tubed(regions, polarity, tube: float) -> tuple:
    """Return ``regions`` with their z bands read through the tube as the grid reads them
    (:func:`_region_voxels`, :func:`~ltlplan.paths.verify3d.verify_lasso3d`): shrunk by
    ``tube`` where the formula only asserts the region, grown where it only negates it (the
    plan shapes come through :func:`~ltlplan.geometry.labels.tube_regions` already).

    >>> from ltlplan.geometry import Rect, Region
    >>> z_tubed([Region("a", Rect((0.0, 0.0), (1.0, 1.0)), z=(2.0, 6.0))], {"a": 1}, 0.5)[0].z
    (2.5, 5.5)
    """
    from dataclasses import replace

    out = []
    for r in regions:
        grow = {1: -tube, -1: tube}.get((polarity or {}).get(r.name), 0.0) if tube > 0 else 0.0
        if grow and r.z is not None:
            r = replace(r, z=(r.z[0] - grow, r.z[1] + grow))
        elif grow and r.z_profile:
            r = replace(r, z_half=r.z_half + grow)
        out.append(r)
    return tuple(out)


def point_labels3(ws: Workspace, points, relaxed: bool = False) -> list[tuple[str, ...]]:
    """Return, for each 3-D point (n, 3), the sorted APs that hold there: an obstacle's
    where its solid is nearer than the radius in force, ``obs`` where any is, a region's
    where the point is in its prism (depth >= 0).

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5},
    ...     "obstacles": [{"name": "h", "center": [2, 2], "radius": 0.5, "height": 2}]})
    >>> point_labels3(ws, [[2, 2, 1], [2, 2, 6]])
    [('h', 'obs'), ()]
    """
    return labels3(ws.obstacles, ws.regions, points, relaxed)


def labels3(obstacles, regions, points, relaxed: bool = False) -> list[tuple[str, ...]]:
    """Return :func:`point_labels3` of these obstacles and regions only."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    columns: dict[str, np.ndarray] = {}
    for ob in obstacles:
        hit = solid_of(ob).distance(pts) < ob.keep_out(relaxed)
        columns[ob.name] = columns.get(ob.name, False) | hit
        columns[OBS] = columns.get(OBS, False) | hit
    for region in regions:
        columns[region.name] = columns.get(region.name, False) | (region_depth(region, pts) >= 0)
    if not columns or not len(pts):
        return [()] * len(pts)
    aps = sorted(columns)
    # one tuple per distinct letter: tens of thousands of samples share a handful of them,
    # coded as integers (bit k: the k-th AP; a row-wise unique sorts far slower)
    code = np.zeros(len(pts), dtype=object if len(aps) > 62 else np.int64)
    for k, ap in enumerate(aps):
        code = code + np.broadcast_to(columns[ap], len(pts)).astype(np.int64) * (1 << k)
    distinct, inverse = np.unique(code, return_inverse=True)
    letters = [tuple(ap for k, ap in enumerate(aps) if int(c) >> k & 1)
               for c in distinct.tolist()]
    return [letters[k] for k in inverse.ravel().tolist()]


def _sparse3(ws: Workspace, vox: _Voxels, relaxed: bool, polarity: dict[str, int],
             tube: float) -> dict[str, np.ndarray]:
    """Return per AP the voxels where it holds (the polarity picks touch, inside or the
    centre; see the module's docstring)."""
    signs = label_polarity(ws, polarity)
    inside: dict[str, np.ndarray] = {}
    touch: dict[str, np.ndarray] = {}
    for ob in ws.obstacles:
        inside[ob.name], touch[ob.name] = _obstacle_cells(ob, relaxed, vox)
    for part in (inside, touch):
        part[OBS] = union_indices([part[ob.name] for ob in ws.obstacles], vox.count)
    for region in ws.regions:
        inside[region.name], touch[region.name] = _region_voxels(region, tube, vox)
    if ws.labels == "center":
        return {ap: _centre(ws, ap, touch[ap], vox, relaxed) for ap in signs}
    return {ap: touch[ap] if sign < 0 else inside[ap] if sign > 0
            else _centre(ws, ap, touch[ap], vox, relaxed) for ap, sign in signs.items()}


def _centre(ws: Workspace, ap: str, touched: np.ndarray, vox: _Voxels, relaxed: bool
            ) -> np.ndarray:
    """The voxels among ``touched`` whose centre holds ``ap``."""
    if not len(touched):
        return touched
    held = point_labels3(ws, vox.points(touched), relaxed)
    return touched[np.array([ap in h for h in held], dtype=bool)]


def voxel_mask(ws: Workspace, vox: _Voxels, buffer: float, start: int) -> np.ndarray:
    """Return the voxels (bool per voxel) whose centres lie within ``buffer`` metres (3-D)
    of some obstacle's solid, some region's prism or the start; the start's voxel always."""
    kept = np.zeros(vox.count, dtype=np.bool_)
    for ob in ws.obstacles:
        solid = solid_of(ob)
        x0, y0, z0, x1, y1, z1 = solid.bbox
        idx = vox.near((x0, y0, x1, y1), z0, min(z1, vox.z[-1]), buffer)
        kept[idx[solid.distance(vox.points(idx), cutoff=buffer) <= buffer]] = True
    for region in ws.regions:
        lo, hi = region.z if region.z is not None else (vox.z[0], vox.z[-1])
        idx = vox.near(region.shape.bounds, max(lo, vox.z[0]), min(hi, vox.z[-1]),
                       buffer) if not region.z_profile else vox.near(
            region.shape.bounds, vox.z[0], vox.z[-1], buffer)
        kept[idx[region_depth(region, vox.points(idx)) >= -buffer]] = True
    sx, sy, sz = ws.start3
    idx = vox.near((sx, sy, sx, sy), sz, sz, buffer)
    p = vox.points(idx)
    kept[idx[np.sqrt(((p - (sx, sy, sz)) ** 2).sum(axis=1)) <= buffer]] = True
    kept[start] = True
    return kept


def build_grid3d(ws: Workspace, relaxed: bool = False, polarity: dict[str, int] | None = None,
                 tube: float = 0.0, diagonal: bool = False) -> GridTS:
    """Return the 3-D grid transition system of a site with heights (``ws.band``'s layers;
    see the module's docstring): :func:`~ltlplan.transys.grid.build_grid`'s arguments, the
    ``tube`` by which the regions' z bands are read (the plan shapes come through it
    already, :func:`~ltlplan.geometry.labels.tube_regions`), and ``diagonal`` for the
    26-neighbourhood.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 3], "y": [0, 1]},
    ...     "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 0.5, "y": 0.5},
    ...     "altitude": {"min": 1, "max": 3, "resolution": 1},
    ...     "obstacles": [{"name": "h", "center": [1.5, 0.5], "radius": 0.1, "height": 1.2,
    ...                    "safety_radius": 0.4}]})
    >>> g = build_grid3d(ws)  # the voxel at 2 m reaches down to 1.5 m: 0.3 m above the top
    >>> g.num_cells, g.nz, [sorted(g.labels(1 + 3 * k)) for k in range(3)]
    (9, 3, [['h', 'obs'], ['h', 'obs'], []])
    """
    vox = _Voxels(ws)
    sparse = _sparse3(ws, vox, relaxed, polarity or {}, tube)
    label_ids, label_sets = _label_ids(sparse, vox.count)
    sx, sy, sz = ws.start3
    start = layer_of(vox.z, sz) * vox.ncells + cell_of(ws, sx, sy)
    if ws.labels != "center":
        # the start voxel by the two points the path has there, as on the plane
        held = frozenset().union(*map(frozenset, point_labels3(
            ws, [ws.start3, vox.points([start])[0]], relaxed)))
        if held not in label_sets:
            label_sets = (*label_sets, held)
        label_ids[start] = label_sets.index(held)
    kept = None
    if ws.mask_buffer is not None:
        kept = voxel_mask(ws, vox, ws.mask_buffer, start)
        label_sets = _apply_mask(kept, label_ids, label_sets)
    moves, dk = moves3d(ws.connectivity, vox.res, vox.dz, diagonal)
    nx, ny = ws.shape
    return GridTS(
        nx=nx, ny=ny, xmin=ws.bounds[0], ymin=ws.bounds[1], resolution=vox.res,
        label_ids=label_ids, label_sets=label_sets, moves=moves, start=start,
        relaxed=relaxed, kept=kept, nz=len(vox.z), layers=tuple(vox.z.tolist()), move_dk=dk,
    )


"""The grid transition system: cells, their labels from the geometry, and the moves."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from ltlplan.geometry import (
    MASKED,
    OBS,
    GridCentres,
    cell_label_sets,
    label_sets_sparse,
    labels_at,
    union_indices,
)
from ltlplan.workspace import Workspace

_MOVES4 = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))
_MOVES8 = _MOVES4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


@dataclass(frozen=True)
class GridTS:
    """A grid transition system as arrays.

    Cell (i, j) has index ``j * nx + i`` and centre (xmin + (i + 0.5) res, ymin + (j + 0.5)
    res). ``label_ids[c]`` indexes ``label_sets``, the distinct sets of APs that hold on the
    cell. ``moves`` are (di, dj, weight), the hover (0, 0, 0.0) first.

    With ``labels: center`` an AP holds where it holds at the cell's centre and nothing is
    undecided. With ``labels: conservative`` the whole closed square counts: an AP the formula
    only negates (an obstacle under ``G !obs``) holds on every square it touches, an AP it only
    asserts (a goal) only on squares it covers, and an AP it uses both ways (``G F a & G F !a``)
    by the centre. The formula is monotone in the first two kinds, so a word accepted on these
    labels is accepted on the true labels of any point of the cells; for the third kind the
    planner's verification of the path decides.
    """

    nx: int
    ny: int
    xmin: float
    ymin: float
    resolution: float
    label_ids: np.ndarray
    label_sets: tuple[frozenset[str], ...]
    moves: tuple[tuple[int, int, float], ...]
    start: int
    relaxed: bool
    #: the cells a ``grid.mask`` keeps (bool per cell), None without a mask; the others
    #: carry the label set {MASKED}, which enables no move out of them
    kept: np.ndarray | None = None
    #: altitude layers (3-D sites, :mod:`ltlplan.transys.grid3d`): cell ``k * nx * ny + c``
    #: is plane cell c at altitude ``layers[k]``; ``move_dk[m]`` is move m's layer step
    #: (empty: every move stays in its layer, as on a plane grid of one layer)
    nz: int = 1
    layers: tuple[float, ...] = ()
    move_dk: tuple[int, ...] = ()

    @property
    def num_cells(self) -> int:
        """Return the number of cells (voxels on a grid of layers)."""
        return self.nx * self.ny * self.nz

    @property
    def cells_kept(self) -> int:
        """Return the number of cells that are states of the search (all without a mask)."""
        return self.num_cells if self.kept is None else int(np.count_nonzero(self.kept))

    def centers(self, cells=None) -> np.ndarray:
        """Return the (x, y) centres of ``cells`` (all cells by default), shape (n, 2)."""
        cells = np.arange(self.num_cells) if cells is None else np.asarray(cells)
        i, j = cells % self.nx, cells // self.nx
        if self.nz > 1:
            j = j % self.ny
        return np.stack(
            [self.xmin + (i + 0.5) * self.resolution, self.ymin + (j + 0.5) * self.resolution],
            axis=1,
        )

    def points(self, cells) -> np.ndarray:
        """Return the (x, y, z) centres of ``cells``, shape (n, 3) (z = 0 on a plane grid)."""
        cells = np.asarray(cells, dtype=np.int64)
        z = (np.asarray(self.layers, dtype=float)[cells // (self.nx * self.ny)]
             if self.layers else np.zeros(len(cells)))
        return np.column_stack([self.centers(cells), z])

    def labels(self, cell: int) -> frozenset[str]:
        """Return the APs true at a cell's centre."""
        return self.label_sets[int(self.label_ids[cell])]


def cell_of(ws: Workspace, x: float, y: float) -> int:
    """Return the index of the cell containing (x, y), clamped into the grid."""
    nx, ny = ws.shape
    xmin, ymin, _, _ = ws.bounds
    i = min(max(math.floor((x - xmin) / ws.resolution), 0), nx - 1)
    j = min(max(math.floor((y - ymin) / ws.resolution), 0), ny - 1)
    return j * nx + i


def _label_ids(sparse: dict[str, np.ndarray], num_cells: int
               ) -> tuple[np.ndarray, tuple[frozenset[str], ...]]:
    """Return per-cell label-set ids and the distinct label sets (the empty set is id 0,
    the others in the order of their membership rows over the sorted APs, as bytes).

    The ids are refined one AP at a time, over that AP's cells only: a cell's id after the
    k-th AP names its set among the first k, so no comparison ever spans all cells (a
    global ``np.unique`` took seconds at 10^7 cells).

    >>> ids, sets = _label_ids({"a": np.array([1, 2]), "b": np.array([2])}, 4)
    >>> ids.tolist(), [sorted(s) for s in sets]
    ([0, 1, 2, 0], [[], ['a'], ['a', 'b']])
    """
    aps = sorted(sparse)
    ids = np.zeros(num_cells, dtype=np.int32)
    members: list[frozenset[str]] = [frozenset()]
    for ap in aps:
        cells = np.asarray(sparse[ap], dtype=np.int64)
        if not len(cells):
            continue
        old = ids[cells]
        seen = np.flatnonzero(np.bincount(old, minlength=len(members)))
        lut = np.zeros(len(members), dtype=np.int32)
        lut[seen] = np.arange(len(members), len(members) + len(seen), dtype=np.int32)
        members += [members[k] | {ap} for k in seen.tolist()]
        ids[cells] = lut[old]
    labelled = union_indices(list(sparse.values()), num_cells)
    marks = np.zeros(len(members), dtype=np.bool_)
    marks[ids[labelled]] = True
    used = np.flatnonzero(marks)
    # the order of the label sets before: their rows over the sorted APs as byte strings
    rows = np.array([[ap in members[k] for ap in aps] for k in used.tolist()],
                    dtype=bool).reshape(len(used), len(aps))
    packed = np.ascontiguousarray(np.packbits(rows, axis=1))
    keys = [bytes(r) for r in packed]
    order = sorted(range(len(used)), key=keys.__getitem__)
    lut = np.zeros(len(members), dtype=np.int32)
    lut[used[order]] = np.arange(1, len(used) + 1, dtype=np.int32)
    ids[labelled] = lut[ids[labelled]]  # in place: no second array of all cells
    return ids, (frozenset(), *(members[used[k]] for k in order))


def label_polarity(ws: Workspace, polarity: dict[str, int]) -> dict[str, int]:
    """Return the polarity the labels use for every AP of ``ws``: the formula's, and for an AP
    it does not name an obstacle's -1 (held where touched) or a region's +1.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 1], "y": [0, 1]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5},
    ...     "regions": [{"name": "a", "disc": {"center": [0.5, 0.5], "radius": 0.2}}]})
    >>> label_polarity(ws, {})
    {'a': 1, 'obs': -1}
    """
    hazards = {OBS, *(o.name for o in ws.obstacles)}
    # an action's AP holds on the product's action edges, never on a cell
    actions = {a.name for a in ws.actions}
    return {ap: polarity.get(ap, -1 if ap in hazards else 1) for ap in ws.aps
            if ap not in actions}


def _conservative(ws: Workspace, centers, relaxed: bool, polarity: dict[str, int],
                  window) -> dict[str, np.ndarray]:
    """Return per AP the cells where it holds, from whole squares; an AP of both polarities
    by the cell's centre (no direction is safe for it: the verification judges the path)."""
    inside, touch = cell_label_sets(ws.obstacles, ws.regions, centers, ws.resolution / 2,
                                    relaxed, window)
    signs = label_polarity(ws, polarity)
    centre = (label_sets_sparse(ws.obstacles, ws.regions, centers, relaxed, window)
              if 0 in signs.values() else {})
    return {ap: touch[ap] if sign < 0 else inside[ap] if sign > 0 else centre[ap]
            for ap, sign in signs.items()}


def _label_start(ws: Workspace, centre, start: int, label_ids: np.ndarray,
                 label_sets: tuple[frozenset[str], ...], relaxed: bool
                 ) -> tuple[frozenset[str], ...]:
    """Label the start cell by the two points the path has there, the start and the cell's
    centre, not by its whole square: the vehicle is where it is, and the verification judges
    the short leg between them. Sets ``label_ids[start]``; returns the label sets."""
    points = [ws.start[:2], tuple(centre)]
    held = frozenset().union(*map(frozenset, labels_at(ws.obstacles, ws.regions, points,
                                                       relaxed)))
    if held not in label_sets:
        label_sets = (*label_sets, held)
    label_ids[start] = label_sets.index(held)
    return label_sets


def mask_cells(ws: Workspace, centers: GridCentres, buffer: float) -> np.ndarray:
    """Return the cells (bool per cell) whose centres lie within ``buffer`` metres of some
    obstacle's core (a tower, a line), some region, or the start; the start's cell always.
    Each shape is evaluated on its own window of cells only."""
    kept = np.zeros(len(centers), dtype=np.bool_)

    def grow(box):
        return (box[0] - buffer, box[1] - buffer, box[2] + buffer, box[3] + buffer)
    for ob in ws.obstacles:
        idx = centers.window(grow(ob.core_box))
        kept[idx[ob.distance(centers[idx]) <= buffer]] = True
    for region in ws.regions:
        idx = centers.window(grow(region.shape.bounds))
        p = centers[idx]
        geom = region.shape.geometry
        shapely.prepare(geom)
        kept[idx[shapely.dwithin(geom, shapely.points(p), buffer)]] = True
    sx, sy = ws.start[:2]
    idx = centers.window(grow((sx, sy, sx, sy)))
    p = centers[idx]
    kept[idx[np.hypot(p[:, 0] - sx, p[:, 1] - sy) <= buffer]] = True
    kept[cell_of(ws, sx, sy)] = True
    return kept


def _apply_mask(kept: np.ndarray, label_ids: np.ndarray,
                label_sets: tuple[frozenset[str], ...]) -> tuple[frozenset[str], ...]:
    """Label the cells ``kept`` leaves out {MASKED} (in place); return the label sets."""
    if kept.all():
        return label_sets
    label_ids[~kept] = len(label_sets)
    return (*label_sets, frozenset({MASKED}))


def mask_cuts(grid: GridTS, aps) -> list[str]:
    """Return the APs of ``aps`` that hold on some kept cell of a masked grid, but on none
    that the start's cell reaches through kept cells (grid moves only, labels aside): the
    mask cut the start off from them. Empty without a mask.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 9], "y": [0, 1]},
    ...     "grid": {"resolution": 1, "mask": {"buffer": 1}}, "start": {"x": 0.5, "y": 0.5},
    ...     "regions": [{"name": "a", "rect": {"min": [7, 0], "max": [9, 1]}}]})
    >>> g = build_grid(ws)
    >>> g.cells_kept, mask_cuts(g, ["a"])
    (5, ['a'])
    """
    if grid.kept is None:
        return []
    from scipy import ndimage  # here: ndimage costs check a tenth of a second at start-up

    eight = any(di and dj for di, dj, _ in grid.moves)
    if grid.nz > 1:  # the voxels' moves as the structure of their neighbourhood
        structure = np.zeros((3, 3, 3))
        for (di, dj, _), dk in zip(grid.moves, grid.move_dk):
            structure[dk + 1, dj + 1, di + 1] = 1
        parts, _ = ndimage.label(grid.kept.reshape(grid.nz, grid.ny, grid.nx),
                                 structure=structure)
    else:
        parts, _ = ndimage.label(grid.kept.reshape(grid.ny, grid.nx),
                                 structure=np.ones((3, 3)) if eight else None)
    parts = parts.ravel()
    mine = parts == parts[grid.start]
    cuts = []
    for ap in aps:
        ids = [k for k, s in enumerate(grid.label_sets) if ap in s]
        on = np.isin(grid.label_ids, ids)
        if on[grid.kept].any() and not on[mine].any():
            cuts.append(ap)
    return cuts


def build_grid(ws: Workspace, relaxed: bool = False,
               polarity: dict[str, int] | None = None) -> GridTS:
    """Return the grid transition system of a workspace.

    With ``relaxed`` the relaxable obstacles label cells by their physical radius instead of
    their safety radius (the "possibly feasible" test). ``ws.labels`` chooses centre or
    conservative labels (see :class:`GridTS`); ``polarity`` is the formula's
    (:func:`ltlplan.interfaces.spot.polarities`; an AP it does not name counts as an obstacle's
    -1 or a region's +1). Obstacles carry the radii of ``ws``: inflate them before.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 3], "y": [0, 1]},
    ...     "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 0.5, "y": 0.5},
    ...     "regions": [{"name": "goal", "disc": {"center": [2.5, 0.5], "radius": 0.6}}]})
    >>> g = build_grid(ws)  # conservative: the disc does not cover the cell's square
    >>> g.num_cells, sorted(g.labels(2))
    (3, [])
    >>> import dataclasses
    >>> sorted(build_grid(dataclasses.replace(ws, labels="center")).labels(2))
    ['goal']
    """
    nx, ny = ws.shape
    xmin, ymin, _, _ = ws.bounds
    res = ws.resolution
    centers = GridCentres(nx, ny, xmin, ymin, res)
    window = centers.window

    if ws.labels == "center":
        sparse = label_sets_sparse(ws.obstacles, ws.regions, centers, relaxed, window)
    else:
        sparse = _conservative(ws, centers, relaxed, polarity or {}, window)
    label_ids, label_sets = _label_ids(sparse, nx * ny)
    start = cell_of(ws, ws.start[0], ws.start[1])
    if ws.labels != "center":
        label_sets = _label_start(ws, centers[[start]][0], start, label_ids, label_sets, relaxed)
    kept = None
    if ws.mask_buffer is not None:
        kept = mask_cells(ws, centers, ws.mask_buffer)
        label_sets = _apply_mask(kept, label_ids, label_sets)
    moves = tuple(
        (di, dj, math.hypot(di, dj) * ws.resolution)
        for di, dj in (_MOVES8 if ws.connectivity == 8 else _MOVES4)
    )
    return GridTS(
        nx=nx, ny=ny, xmin=xmin, ymin=ymin, resolution=ws.resolution, label_ids=label_ids,
        label_sets=label_sets, moves=moves, start=start, relaxed=relaxed, kept=kept,
    )

"""The grid transition system: cells, their labels from the geometry, and the moves."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ltlplan.geometry import label_matrix
from ltlplan.workspace import Workspace

_MOVES4 = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))
_MOVES8 = _MOVES4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


@dataclass(frozen=True)
class GridTS:
    """A grid transition system as arrays.

    Cell (i, j) has index ``j * nx + i`` and centre (xmin + (i + 0.5) res, ymin + (j + 0.5)
    res). ``label_ids[c]`` indexes ``label_sets``, the distinct sets of APs true at cell
    centres. ``moves`` are (di, dj, weight), the hover (0, 0, 0.0) first.
    """

    nx: int
    ny: int
    xmin: float
    ymin: float
    resolution: float
    aps: tuple[str, ...]
    label_ids: np.ndarray
    label_sets: tuple[frozenset[str], ...]
    moves: tuple[tuple[int, int, float], ...]
    start: int
    relaxed: bool

    @property
    def num_cells(self) -> int:
        return self.nx * self.ny

    def centers(self, cells=None) -> np.ndarray:
        """Return the (x, y) centres of ``cells`` (all cells by default), shape (n, 2)."""
        cells = np.arange(self.num_cells) if cells is None else np.asarray(cells)
        i, j = cells % self.nx, cells // self.nx
        return np.stack(
            [self.xmin + (i + 0.5) * self.resolution, self.ymin + (j + 0.5) * self.resolution],
            axis=1,
        )

    def labels(self, cell: int) -> frozenset[str]:
        """Return the APs true at a cell's centre."""
        return self.label_sets[int(self.label_ids[cell])]


def cell_of(ws: Workspace, x: float, y: float) -> int:
    """Return the index of the cell containing (x, y), clamped into the grid."""
    nx, ny = ws.shape
    xmin, _, ymin, _ = ws.bounds
    i = min(max(math.floor((x - xmin) / ws.resolution), 0), nx - 1)
    j = min(max(math.floor((y - ymin) / ws.resolution), 0), ny - 1)
    return j * nx + i


def _label_codes(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (unique rows, inverse) of a boolean matrix, fast for up to 62 columns."""
    if matrix.shape[1] <= 62:
        codes = matrix.astype(np.int64) @ (np.int64(1) << np.arange(matrix.shape[1], dtype=np.int64))
        uniq, inverse = np.unique(codes, return_inverse=True)
        rows = ((uniq[:, None] >> np.arange(matrix.shape[1])) & 1).astype(bool)
        return rows, inverse
    rows, inverse = np.unique(matrix, axis=0, return_inverse=True)
    return rows, inverse.ravel()


def build_grid(ws: Workspace, relaxed: bool = False) -> GridTS:
    """Return the grid transition system of a workspace.

    With ``relaxed`` the relaxable obstacles label cells by their physical radius instead of
    their safety radius (the "possibly feasible" test).

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 3], "y": [0, 1]},
    ...     "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 0.5, "y": 0.5},
    ...     "regions": [{"name": "goal", "disc": {"center": [2.5, 0.5], "radius": 0.1}}]})
    >>> g = build_grid(ws)
    >>> g.num_cells, sorted(g.labels(2))
    (3, ['goal'])
    """
    nx, ny = ws.shape
    xmin, _, ymin, _ = ws.bounds
    proto = GridTS(nx, ny, xmin, ymin, ws.resolution, (), np.zeros(0), (), (), 0, relaxed)
    aps, matrix = label_matrix(ws.obstacles, ws.regions, proto.centers(), relaxed)
    rows, inverse = _label_codes(matrix)
    label_sets = tuple(frozenset(ap for ap, on in zip(aps, row) if on) for row in rows)
    moves = tuple(
        (di, dj, math.hypot(di, dj) * ws.resolution)
        for di, dj in (_MOVES8 if ws.connectivity == 8 else _MOVES4)
    )
    return GridTS(
        nx=nx, ny=ny, xmin=xmin, ymin=ymin, resolution=ws.resolution, aps=tuple(aps),
        label_ids=inverse.astype(np.int32), label_sets=label_sets, moves=moves,
        start=cell_of(ws, ws.start[0], ws.start[1]), relaxed=relaxed,
    )

"""The product of the grid and a Büchi automaton, as a sparse matrix over integer states.

State ``cell * Q + q``; an edge (c, q) -> (c', q') exists when c -> c' is a grid move and the
automaton edge q -> q' is enabled by the labels of c (read on the move out of c, as in the
paper's product). Only edges out of enabled (cell, q) pairs are built, one vectorised pass per
automaton edge and move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ltlplan.interfaces.spot import Buchi
from ltlplan.transys.grid import GridTS


@dataclass(frozen=True)
class Product:
    """The product graph: ``matrix[s, t]`` is the weight of the move s -> t (0 for hover)."""

    grid: GridTS
    buchi: Buchi
    matrix: sp.csr_matrix
    enabled: np.ndarray  # (num automaton edges, num cells) bool

    @property
    def num_q(self) -> int:
        return self.buchi.num_states

    @property
    def initial(self) -> int:
        return self.grid.start * self.num_q + self.buchi.initial

    @property
    def accepting_mask(self) -> np.ndarray:
        """Boolean mask over product states whose automaton state is accepting."""
        acc = np.asarray(self.buchi.accepting, dtype=bool)
        return np.tile(acc, self.grid.num_cells)

    def predecessors(self, state: int) -> list[tuple[int, float]]:
        """Return the (state, weight) pairs with an edge into ``state``."""
        g, q_count = self.grid, self.num_q
        cell, q = divmod(int(state), q_count)
        ci, cj = cell % g.nx, cell // g.nx
        preds = []
        for di, dj, w in g.moves:
            pi, pj = ci - di, cj - dj
            if not (0 <= pi < g.nx and 0 <= pj < g.ny):
                continue
            pcell = pj * g.nx + pi
            for k, (src, dst, _) in enumerate(self.buchi.edges):
                if dst == q and self.enabled[k, pcell]:
                    preds.append((pcell * q_count + src, w))
        return preds


def build_product(grid: GridTS, buchi: Buchi) -> Product:
    """Return the product of ``grid`` and ``buchi``.

    >>> from ltlplan.interfaces.spot import parse_formula, translate
    >>> from ltlplan.workspace import workspace_from_dict
    >>> from ltlplan.transys.grid import build_grid
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 2], "y": [0, 1]},
    ...     "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 0.5, "y": 0.5}})
    >>> p = build_product(build_grid(ws), translate(parse_formula("G !obs")))
    >>> p.matrix.shape, p.matrix.nnz
    ((2, 2), 4)
    """
    q_count = buchi.num_states
    n = grid.num_cells * q_count
    per_label = np.asarray(buchi.enabled(grid.label_sets), dtype=bool).reshape(
        len(buchi.edges), len(grid.label_sets)
    )
    enabled = per_label[:, grid.label_ids]
    index_dtype = np.int32 if n < 2**31 - 1 else np.int64
    rows, cols, weights = [], [], []
    for k, (src, dst, _) in enumerate(buchi.edges):
        on = enabled[k].reshape(grid.ny, grid.nx)
        if not on.any():
            continue
        for di, dj, w in grid.moves:
            # cells (i, j) whose neighbour (i + di, j + dj) lies inside the grid
            sub = on[max(0, -dj): grid.ny - max(0, dj), max(0, -di): grid.nx - max(0, di)]
            jj, ii = np.nonzero(sub)
            if len(ii) == 0:
                continue
            cells = (jj + max(0, -dj)).astype(index_dtype) * grid.nx + (ii + max(0, -di))
            rows.append(cells * q_count + src)
            cols.append((cells + (dj * grid.nx + di)) * q_count + dst)
            weights.append(np.full(len(cells), w))
    if rows:
        row = np.concatenate(rows)
        col = np.concatenate(cols)
        data = np.concatenate(weights)
    else:
        row = col = np.zeros(0, dtype=index_dtype)
        data = np.zeros(0)
    # explicit zeros (hover) are edges for scipy.sparse.csgraph; never eliminate them
    matrix = sp.csr_matrix((data, (row, col)), shape=(n, n))
    return Product(grid=grid, buchi=buchi, matrix=matrix, enabled=enabled)

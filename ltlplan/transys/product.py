"""The product of the grid and a Büchi automaton, as CSR arrays over integer states.

State ``cell * Q + q``; an edge (c, q) -> (c', q') exists when c -> c' is a grid move and the
automaton edge q -> q' is enabled by the labels of c (read on the move out of c, as in the
paper's product). Only edges out of enabled (cell, q) pairs are built, one vectorised pass per
automaton edge and move.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from ltlplan.spec.automaton import Automaton
from ltlplan.transys.csr import Csr
from ltlplan.transys.grid import GridTS

if TYPE_CHECKING:
    import scipy.sparse as sp


@dataclass(frozen=True)
class Product:
    """The product graph: ``csr`` holds the move s -> t with its weight (0 for hover);
    :attr:`matrix` is the same as a scipy matrix, made when first asked for (a small
    product's search needs no scipy, which costs more to load than it takes)."""

    grid: GridTS
    buchi: Automaton
    csr: Csr
    enabled: np.ndarray  # (num automaton edges, num cells) bool

    @cached_property
    def matrix(self) -> sp.csr_matrix:
        """The product as a scipy CSR matrix: ``matrix[s, t]`` is the weight of s -> t."""
        import scipy.sparse as sp

        g = self.csr
        # explicit zeros (hover) are edges for scipy.sparse.csgraph; never eliminate them
        return sp.csr_matrix((g.data, g.indices, g.indptr), shape=(g.n, g.n))

    @property
    def num_q(self) -> int:
        return self.buchi.num_states

    def cells(self, states) -> np.ndarray:
        """Return the grid cell of each product state."""
        return np.asarray(states, dtype=np.int64) // self.num_q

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
        ci, cj, ck = cell % g.nx, (cell // g.nx) % g.ny, cell // (g.nx * g.ny)
        preds = []
        for m, (di, dj, w) in enumerate(g.moves):
            dk = g.move_dk[m] if g.move_dk else 0
            pi, pj, pk = ci - di, cj - dj, ck - dk
            if not (0 <= pi < g.nx and 0 <= pj < g.ny and 0 <= pk < g.nz):
                continue
            pcell = (pk * g.ny + pj) * g.nx + pi
            for k, (src, dst) in enumerate(self.buchi.edges):
                if dst == q and self.enabled[k, pcell]:
                    preds.append((pcell * q_count + src, w))
        return preds


def build_product(grid: GridTS, buchi: Automaton) -> Product:
    """Return the product of ``grid`` and ``buchi``.

    >>> from ltlplan.spec.automaton import buchi
    >>> from ltlplan.workspace import workspace_from_dict
    >>> from ltlplan.transys.grid import build_grid
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 2], "y": [0, 1]},
    ...     "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 0.5, "y": 0.5}})
    >>> p = build_product(build_grid(ws), buchi("G !obs"))
    >>> p.csr.n, p.csr.nnz, p.matrix.shape
    (2, 4, (2, 2))
    """
    q_count = buchi.num_states
    n_cells = grid.num_cells
    n = n_cells * q_count
    enabled = buchi.enabled(grid.label_sets)[:, grid.label_ids]
    # the CSR arrays are filled in place, row by row in (cell, q) order, so that no COO
    # triplets and no sort are needed: a million cells stay well inside memory
    jj, ii = np.divmod(np.arange(n_cells), grid.nx)
    kk, jj = np.divmod(jj, grid.ny)
    dks = grid.move_dk or (0,) * len(grid.moves)
    valid = np.array([(0 <= ii + di) & (ii + di < grid.nx) & (0 <= jj + dj) & (jj + dj < grid.ny)
                      & (0 <= kk + dk) & (kk + dk < grid.nz)
                      for (di, dj, _), dk in zip(grid.moves, dks)])
    n_moves = valid.sum(axis=0).astype(np.int64)
    move_rank = np.cumsum(valid, axis=0) - valid
    edge_rank = np.zeros((len(buchi.edges), n_cells), dtype=np.int64)
    out_edges = np.zeros((q_count, n_cells), dtype=np.int64)
    for k, (src, _) in enumerate(buchi.edges):
        edge_rank[k] = out_edges[src]
        out_edges[src] += enabled[k]
    row_len = (out_edges * n_moves).T.ravel()
    nnz = int(row_len.sum())
    index_dtype = np.int32 if max(n, nnz) < 2**31 - 1 else np.int64
    indptr = np.zeros(n + 1, dtype=index_dtype)
    np.cumsum(row_len, out=indptr[1:])
    indices = np.empty(nnz, dtype=index_dtype)
    data = np.empty(nnz)
    shifts = np.array([(dk * grid.ny + dj) * grid.nx + di
                       for (di, dj, _), dk in zip(grid.moves, dks)], dtype=index_dtype)
    weights = np.array([w for _, _, w in grid.moves])
    interior = valid.all(axis=0)
    steps = np.arange(len(grid.moves), dtype=index_dtype)
    for k, (src, dst) in enumerate(buchi.edges):
        cells = np.flatnonzero(enabled[k]).astype(index_dtype)
        if len(cells) == 0:
            continue
        base = (indptr[cells * q_count + src]
                + (edge_rank[k, cells] * n_moves[cells]).astype(index_dtype))
        inner = interior[cells]
        # interior cells: all moves, in order, no masks (the bulk of a large grid)
        c, b0 = cells[inner], base[inner]
        pos = (b0[:, None] + steps[None, :]).ravel()
        indices[pos] = ((c[:, None] + shifts[None, :]) * q_count + dst).ravel()
        data[pos] = np.tile(weights, len(c))
        # border cells: only the moves that stay inside the grid
        c, b0 = cells[~inner], base[~inner]
        ok = valid[:, c].T
        pos = (b0[:, None] + move_rank[:, c].T.astype(index_dtype))[ok]
        indices[pos] = ((c[:, None] + shifts[None, :]) * q_count + dst)[ok]
        data[pos] = np.broadcast_to(weights, ok.shape)[ok]
    return Product(grid=grid, buchi=buchi, csr=Csr(indptr, indices, data, n), enabled=enabled)

"""A weighted digraph as plain CSR arrays: what the product is, before any solver reads it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Csr"]


@dataclass(frozen=True)
class Csr:
    """A weighted directed graph as CSR arrays: the edges out of ``v`` are
    ``indices[indptr[v]:indptr[v + 1]]`` with weights ``data[...]`` (explicit zeros are
    edges: a hover costs nothing)."""

    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    n: int

    @property
    def nnz(self) -> int:
        return int(self.indptr[-1])

    def transposed(self) -> Csr:
        """Return the graph with every edge reversed.

        >>> g = Csr(np.array([0, 1, 1]), np.array([1]), np.array([2.0]), 2)
        >>> t = g.transposed()
        >>> t.indptr.tolist(), t.indices.tolist(), t.data.tolist()
        ([0, 0, 1], [0], [2.0])
        """
        rows = np.repeat(np.arange(self.n), np.diff(self.indptr))
        order = np.argsort(self.indices, kind="stable")
        indptr = np.zeros(self.n + 1, dtype=self.indptr.dtype)
        np.cumsum(np.bincount(self.indices, minlength=self.n), out=indptr[1:])
        return Csr(indptr, rows[order].astype(self.indices.dtype), self.data[order], self.n)

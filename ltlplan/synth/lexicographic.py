"""The accepting lasso of least margin length, then least cost, lexicographically.

A move's *margin length* is its length when the cell it leaves lies inside a safety margin
(``margin[cell]``), else 0; the product reads the label of the cell a move leaves, so this is
the product's own convention. Both objectives are summed over ``prefix + alpha * suffix``.

Lexicographic order on pairs is a total order compatible with addition, so Dijkstra on
(margin, cost) pairs is exact. It runs here as two compiled Dijkstras per search: the margin
distances first; then the cost distances over the *tight* moves only (those on some
margin-shortest path: ``d_m[u] + m(u, v) == d_m[v]``), since a path is margin-shortest exactly
when each of its moves is tight. No big-M weight is used: margin lengths are sums of
``res`` and ``res * sqrt 2``, which come arbitrarily close to each other, so no finite M is
exact in floating point.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ltlplan.spec.automaton import Automaton
from ltlplan.synth.lasso import TOLERANCE, MarginLasso, hover_state
from ltlplan.synth.search import SearchStats, predecessor_path, scaled, search_lasso
from ltlplan.transys.grid import GridTS
from ltlplan.transys.product import Product, build_product

__all__ = ["TOLERANCE", "LexicographicBackend", "LexicographicCosts", "MarginLasso",
           "lexicographic_lasso", "margin_weights"]

Pair = tuple[float, float]  # (margin length, cost)

def margin_weights(product: Product, margin: np.ndarray) -> sp.csr_matrix:
    """Return the product's matrix with each move weighted by its margin length: its length
    where the cell it leaves is in ``margin`` (a bool per grid cell), else an explicit 0
    (still an edge for scipy's searches)."""
    matrix = product.matrix
    rows = np.repeat(np.arange(matrix.shape[0]), np.diff(matrix.indptr))
    inside = np.asarray(margin, dtype=bool)[rows // product.num_q]
    data = np.where(inside, matrix.data, 0.0)
    return sp.csr_matrix((data, matrix.indices, matrix.indptr), shape=matrix.shape)


def _less(a: Pair, b: Pair) -> bool:
    """Lexicographic a < b, margins equal within :data:`TOLERANCE`, costs within 1e-9."""
    if a[0] < b[0] - TOLERANCE:
        return True
    return abs(a[0] - b[0]) <= TOLERANCE and a[1] < b[1] - 1e-9


def _rounded(margin: float) -> float:
    """A sort key equal for margins equal within :data:`TOLERANCE` (bar rounding edges)."""
    return round(margin / TOLERANCE) if math.isfinite(margin) else math.inf


def _tight(cost: sp.csr_matrix, marg: sp.csr_matrix, dm: np.ndarray) -> sp.csr_matrix:
    """Return ``cost`` restricted to the moves on margin-shortest paths from the sources."""
    rows = np.repeat(np.arange(cost.shape[0]), np.diff(cost.indptr))
    du, dv = dm[rows], dm[cost.indices]
    keep = np.isfinite(du) & np.isfinite(dv)
    keep[keep] = np.abs(du[keep] + marg.data[keep] - dv[keep]) <= TOLERANCE
    indptr = np.zeros(cost.shape[0] + 1, dtype=cost.indptr.dtype)
    np.cumsum(np.bincount(rows[keep], minlength=cost.shape[0]), out=indptr[1:])
    return sp.csr_matrix((cost.data[keep], cost.indices[keep], indptr), shape=cost.shape)


def _lex_search(cost: sp.csr_matrix, marg: sp.csr_matrix, sources, min_only: bool = False):
    """Return (margin distances, cost distances, predecessors[, nearest source]) of the
    lexicographic Dijkstra from ``sources`` (several: to the nearest one, ``min_only``)."""
    dm = dijkstra(marg, directed=True, indices=sources, min_only=min_only)
    tight = _tight(cost, marg, dm)
    out = dijkstra(tight, directed=True, indices=sources, return_predecessors=True,
                   min_only=min_only)
    return (dm, *out)


class LexicographicCosts:
    """(margin length, cost) pairs, in lists per candidate, in lexicographic order (see
    :class:`~ltlplan.synth.search.Costs`)."""

    zero = (0.0, 0.0)

    def totals(self, prefixes: list[Pair], alpha: float, cycles: list[Pair]) -> list[Pair]:
        sums = np.reshape(prefixes, (-1, 2)) + scaled(alpha, np.reshape(cycles, (-1, 2)))
        return [(float(m), float(c)) for m, c in sums]

    def total(self, prefix: Pair, alpha: float, cycle: Pair) -> Pair:
        return (float(prefix[0] + alpha * cycle[0]), float(prefix[1] + alpha * cycle[1]))

    def order(self, totals: list[Pair]) -> list[int]:
        return sorted(range(len(totals)), key=lambda i: (_rounded(totals[i][0]), totals[i][1]))

    def finite(self, total: Pair) -> bool:
        return math.isfinite(total[1])

    def less(self, a: Pair, b: Pair) -> bool:
        return _less(a, b)

    def budget(self, best: Pair | None, prefix: Pair, alpha: float) -> float:
        return math.inf  # the cycle search is not bounded: two objectives, no single limit

    def lasso(self, prefix: list[int], cycle: list[int], prefix_cost: Pair, cycle_cost: Pair,
              alpha: float) -> MarginLasso:
        return MarginLasso(tuple(prefix), tuple(cycle), float(prefix_cost[1]),
                           float(cycle_cost[1]), alpha, float(prefix_cost[0]),
                           float(cycle_cost[0]))


class LexicographicBackend:
    """The lasso search's searches as lexicographic Dijkstras (:func:`_lex_search`) on the
    CSR product and its margin weights."""

    name = "lexicographic"
    costs = LexicographicCosts()

    def __init__(self, product: Product, margin: np.ndarray) -> None:
        self.product, self.margin = product, np.asarray(margin, dtype=bool)
        self.initial = product.initial
        self.cost = product.matrix
        self.marg = margin_weights(product, self.margin)
        self._all: np.ndarray = np.zeros(0, dtype=np.int64)

    @classmethod
    def open(cls, grid: GridTS, automaton: Automaton, *, product: Product | None = None,
             margin: np.ndarray | None = None) -> LexicographicBackend:
        if margin is None:
            raise ValueError("the 'lexicographic' backend needs the margin cells")
        return cls(product if product is not None else build_product(grid, automaton), margin)

    def search_prefix(self) -> tuple[int, int]:
        self.dm, self.dc, self.pred = _lex_search(self.cost, self.marg, self.initial)
        reachable = np.isfinite(self.dc)
        cands = np.flatnonzero(reachable & self.product.accepting_mask)
        self._all = cands[np.lexsort((self.dc[cands], np.round(self.dm[cands] / TOLERANCE)))]
        return int(reachable.sum()), len(self._all)

    def hover(self) -> int | None:
        return hover_state(self.cost, self._all)

    def candidates(self, below: Pair | None) -> np.ndarray:
        if below is None:
            return self._all
        return np.array([a for a in self._all if _less(self.prefix_cost(a), below)],
                        dtype=np.int64)

    def prefix_cost(self, state: int) -> Pair:
        return (float(self.dm[state]), float(self.dc[state]))

    def prefix_costs(self, states: np.ndarray) -> list[Pair]:
        return [self.prefix_cost(a) for a in states]

    def closing_bounds(self, candidates: np.ndarray, best: Pair | None, alpha: float):
        cost, marg = self.cost, self.marg
        back_m, back_c, back_pred, _ = _lex_search(cost.T.tocsr(), marg.T.tocsr(), candidates,
                                                   min_only=True)
        bounds: list[Pair] = []
        via = np.full(len(candidates), -1)
        for k, a in enumerate(candidates):
            row = slice(cost.indptr[a], cost.indptr[a + 1])
            least = (math.inf, math.inf)
            for b, wc, wm in zip(cost.indices[row], cost.data[row], marg.data[row]):
                pair = (wm + back_m[b], wc + back_c[b])
                if np.isfinite(pair[1]) and (via[k] < 0 or _less(pair, least)):
                    least, via[k] = pair, b
            bounds.append(least)
        return bounds, via, back_pred

    def cycle(self, a: int, budget: float) -> tuple[list[int], Pair] | None:
        dm, dc, pred = _lex_search(self.cost, self.marg, a)
        best = None
        num_q = self.product.num_q
        for p, w in self.product.predecessors(a):
            if not np.isfinite(dc[p]):
                continue
            pair = (dm[p] + (w if self.margin[p // num_q] else 0.0), dc[p] + w)
            if best is None or _less(pair, best[0]):
                best = (pair, p)
        if best is None:
            return None
        pair, last = best
        return predecessor_path(pred, a, last), (float(pair[0]), float(pair[1]))


def lexicographic_lasso(product: Product, margin: np.ndarray, alpha: float = 1.0
                        ) -> tuple[MarginLasso | None, SearchStats]:
    """Return the accepting lasso of least margin length, then least cost (both over
    ``prefix + alpha * suffix``), or None; ``margin`` marks the grid cells inside a margin:
    :func:`~ltlplan.synth.search.search_lasso` by the ``"lexicographic"`` backend (the
    search of :func:`~ltlplan.synth.lasso.optimal_lasso`, on pairs).

    Round a margin cell between the start and ``a`` rather than through it:

    >>> from ltlplan.spec.automaton import buchi
    >>> from ltlplan.transys.grid import build_grid
    >>> from ltlplan.workspace import workspace_from_dict
    >>> p = build_product(build_grid(workspace_from_dict({"bounds": {"x": [0, 3], "y": [0, 2]},
    ...     "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 0.5, "y": 0.5},
    ...     "regions": [{"name": "a", "rect": {"min": [2, 0], "max": [3, 1]}}]})), buchi("F a"))
    >>> lasso, _ = lexicographic_lasso(p, np.arange(6) == 1)
    >>> lasso.margin_length, lasso.cost
    (0.0, 4.0)
    """
    return search_lasso(LexicographicBackend(product, margin), alpha)

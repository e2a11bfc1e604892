"""The cheapest accepting lasso of a product graph: the lasso value, the scalar cost order,
and the backends of :mod:`ltlplan.synth.search` on the CSR product: ``"csr"`` (scipy's
compiled Dijkstra) and ``"heap"`` (:mod:`ltlplan.synth.heap`, the same answers without
loading scipy, for small products)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ltlplan.spec.automaton import Automaton
from ltlplan.synth import heap
from ltlplan.synth.search import SearchStats, predecessor_path, scaled, search_lasso
from ltlplan.transys.grid import GridTS
from ltlplan.transys.product import Product, build_product

__all__ = ["TOLERANCE", "CsrBackend", "HeapBackend", "Lasso", "MarginLasso", "ScalarBackend", "ScalarCosts", "SearchStats",
           "optimal_lasso", "predecessor_path"]


@dataclass(frozen=True)
class Lasso:
    """A lasso of product states: ``prefix`` then ``suffix`` repeated forever.

    ``suffix[0]`` is accepting; ``prefix_cost`` sums the moves along the prefix and into
    ``suffix[0]``, ``suffix_cost`` the moves along the suffix and back to ``suffix[0]``.
    """

    prefix: tuple[int, ...]
    suffix: tuple[int, ...]
    prefix_cost: float
    suffix_cost: float
    alpha: float

    @property
    def cost(self) -> float:
        return self.prefix_cost + self.alpha * self.suffix_cost


#: Margin lengths (metres) closer than this are equal: sums of the same moves taken in
#: another order differ by rounding only.
TOLERANCE = 1e-7


@dataclass(frozen=True)
class MarginLasso(Lasso):
    """A :class:`Lasso` with the margin length of its prefix and of its suffix (metres)."""

    prefix_margin: float = 0.0
    suffix_margin: float = 0.0

    @property
    def margin_length(self) -> float:
        """``prefix_margin + alpha * suffix_margin``, the objective minimised first."""
        return self.prefix_margin + self.alpha * self.suffix_margin


class ScalarCosts:
    """Costs that are floats, in numpy arrays per candidate (see :class:`~ltlplan.synth.
    search.Costs`)."""

    zero = 0.0

    def totals(self, prefixes: np.ndarray, alpha: float, cycles: np.ndarray) -> np.ndarray:
        return prefixes + scaled(alpha, cycles)

    def total(self, prefix: float, alpha: float, cycle: float) -> float:
        return float(prefix + alpha * cycle)

    def order(self, totals: np.ndarray) -> np.ndarray:
        return np.argsort(totals, kind="stable")

    def finite(self, total: float) -> bool:
        return bool(np.isfinite(total))

    def less(self, a: float, b: float) -> bool:
        return bool(a < b)

    def budget(self, best: float | None, prefix: float, alpha: float) -> float:
        return np.inf if (best is None or alpha == 0) else (best - prefix) / alpha

    def lasso(self, prefix: list[int], cycle: list[int], prefix_cost: float, cycle_cost: float,
              alpha: float) -> Lasso:
        return Lasso(tuple(prefix), tuple(cycle), float(prefix_cost), float(cycle_cost), alpha)


def hover_state(matrix, candidates: np.ndarray) -> int | None:
    """Return the first of ``candidates`` with a zero-cost self-loop in ``matrix``, or None."""
    indptr, indices, data = matrix.indptr, matrix.indices, matrix.data
    for a in candidates:
        row = slice(indptr[a], indptr[a + 1])
        if np.any((indices[row] == a) & (data[row] == 0.0)):
            return int(a)
    return None


class ScalarBackend:
    """What the backends of float costs share: :class:`ScalarCosts`, the prefix costs read
    off the prefix search's distances ``dist``, and no margin."""

    name = "scalar"
    costs = ScalarCosts()
    product: Product | None = None
    dist: np.ndarray

    @classmethod
    def open(cls, grid: GridTS, automaton: Automaton, *, product: Product | None = None,
             margin: np.ndarray | None = None):
        if margin is not None:
            raise ValueError(f"the {cls.name!r} backend reads no margin (use 'lexicographic')")
        return cls.of(grid, automaton, product)

    @classmethod
    def of(cls, grid: GridTS, automaton: Automaton, product: Product | None):
        raise NotImplementedError

    def prefix_cost(self, state: int) -> float:
        return self.dist[state]

    def prefix_costs(self, states: np.ndarray) -> np.ndarray:
        return self.dist[states]


class CsrBackend(ScalarBackend):
    """The lasso search's searches as scipy Dijkstras on the CSR product."""

    name = "csr"

    def __init__(self, product: Product) -> None:
        self.product = product
        self.initial = product.initial
        self._all: np.ndarray = np.zeros(0, dtype=np.int64)

    @classmethod
    def of(cls, grid: GridTS, automaton: Automaton, product: Product | None) -> CsrBackend:
        return cls(product if product is not None else build_product(grid, automaton))

    def _dijkstra(self, reverse: bool, sources, limit: float = np.inf
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Return (distances, predecessors) from the nearest of ``sources`` over the
        product (its reverse when ``reverse``), no farther than ``limit``."""
        from scipy.sparse.csgraph import dijkstra

        matrix = self.product.matrix.T.tocsr() if reverse else self.product.matrix
        return dijkstra(matrix, directed=True, indices=sources, limit=limit,
                        return_predecessors=True, min_only=True)[:2]

    def search_prefix(self) -> tuple[int, int]:
        self.dist, self.pred = self._dijkstra(False, self.initial)
        reachable = np.isfinite(self.dist)
        cands = np.flatnonzero(reachable & self.product.accepting_mask)
        self._all = cands[np.argsort(self.dist[cands], kind="stable")]
        return int(reachable.sum()), len(self._all)

    def hover(self) -> int | None:
        return hover_state(self.product.csr, self._all)

    def candidates(self, below: float | None) -> np.ndarray:
        return self._all if below is None else self._all[self.dist[self._all] < below]

    def closing_bounds(self, candidates: np.ndarray, best: float | None, alpha: float):
        g = self.product.csr
        indptr, indices, data = g.indptr, g.indices, g.data
        back_dist, back_pred = self._dijkstra(True, candidates)
        bounds = np.full(len(candidates), np.inf)
        via = np.full(len(candidates), -1)
        for k, a in enumerate(candidates):
            row = slice(indptr[a], indptr[a + 1])
            if row.start == row.stop:
                continue
            closing = data[row] + back_dist[indices[row]]
            m = int(np.argmin(closing))
            bounds[k], via[k] = closing[m], indices[row][m]
        return bounds, via, back_pred

    def cycle(self, a: int, budget: float) -> tuple[list[int], float] | None:
        preds = self.product.predecessors(a)
        if not preds:
            return None
        d_a, p_a = self._dijkstra(False, a, budget)
        closing = [(d_a[p] + w, p) for p, w in preds if np.isfinite(d_a[p])]
        if not closing:
            return None
        cycle_cost, last = min(closing)
        return predecessor_path(p_a, a, last), float(cycle_cost)


class HeapBackend(CsrBackend):
    """The ``"csr"`` backend's searches by :func:`ltlplan.synth.heap.dijkstra` on the CSR
    arrays: the same lassos (scipy's order, to the tie), and no scipy to load, which costs a
    small product's whole search several times over."""

    name = "heap"
    _reverse: heap.Csr | None = None  # the reversed product, built when first searched

    def _dijkstra(self, reverse: bool, sources, limit: float = np.inf
                  ) -> tuple[np.ndarray, np.ndarray]:
        if reverse and self._reverse is None:
            self._reverse = self.product.csr.transposed()
        graph = self._reverse if reverse else self.product.csr
        return heap.dijkstra(graph, sources, limit)


def optimal_lasso(product: Product, alpha: float = 1.0) -> tuple[Lasso | None, SearchStats]:
    """Return the accepting lasso of least ``prefix + alpha * suffix`` cost, or None, with
    the search's statistics: :func:`~ltlplan.synth.search.search_lasso` by the ``"csr"``
    backend.

    A reach-and-stay task ends in a zero-cost hover loop, found without any further search;
    otherwise one Dijkstra on the reversed graph, from all candidate accepting states at
    once, bounds every candidate's cycle, and only an inexact bound that could still win
    needs its own Dijkstra.

    >>> from ltlplan.spec.automaton import buchi
    >>> from ltlplan.transys.grid import build_grid
    >>> from ltlplan.workspace import workspace_from_dict
    >>> grid = build_grid(workspace_from_dict({"bounds": {"x": [0, 3], "y": [0, 1]},
    ...     "regions": [{"name": "a", "rect": {"min": [2, 0], "max": [3, 1]}}],
    ...     "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 0.5, "y": 0.5}}))
    >>> p = build_product(grid, buchi("G F a & G F !a"))
    >>> lasso, _ = optimal_lasso(p)
    >>> lasso.prefix_cost, lasso.suffix_cost
    (2.0, 2.0)
    """
    return search_lasso(CsrBackend(product), alpha)

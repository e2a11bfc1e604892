"""The cheapest accepting lasso of a product graph, with compiled shortest-path kernels."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from ltlplan.transys.product import Product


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


@dataclass(frozen=True)
class SearchStats:
    """What the search explored: reachable product states and cycle searches run."""

    reachable_states: int
    accepting_candidates: int
    cycle_searches: int


def _path(predecessors: np.ndarray, source: int, target: int) -> list[int]:
    path = [target]
    while path[-1] != source:
        prev = int(predecessors[path[-1]])
        if prev < 0:
            raise RuntimeError("broken predecessor chain")
        path.append(prev)
    return path[::-1]


def optimal_lasso(product: Product, alpha: float = 1.0) -> tuple[Lasso | None, SearchStats]:
    """Return the accepting lasso of least ``prefix + alpha * suffix`` cost, or None.

    One Dijkstra from the initial state gives every prefix; accepting states are then tried
    in order of prefix cost, each with a Dijkstra bounded by what could still beat the best
    lasso so far, so the search stops as soon as no prefix is cheap enough.

    >>> from ltlplan.interfaces.spot import parse_formula, translate
    >>> from ltlplan.workspace import workspace_from_dict
    >>> from ltlplan.transys.grid import build_grid
    >>> from ltlplan.transys.product import build_product
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 3], "y": [0, 1]},
    ...     "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 0.5, "y": 0.5},
    ...     "regions": [{"name": "a", "rect": {"min": [2, 0], "max": [3, 1]}}]})
    >>> p = build_product(build_grid(ws), translate(parse_formula("G F a & G F !a")))
    >>> lasso, _ = optimal_lasso(p)
    >>> lasso.prefix_cost, lasso.suffix_cost
    (2.0, 2.0)
    """
    if alpha < 0 or not math.isfinite(alpha):
        raise ValueError("alpha must be a finite number >= 0")
    matrix = product.matrix
    init = product.initial
    dist, pred = dijkstra(matrix, directed=True, indices=init, return_predecessors=True)
    reachable = np.isfinite(dist)
    candidates = np.flatnonzero(reachable & product.accepting_mask)
    candidates = candidates[np.argsort(dist[candidates], kind="stable")]
    best: tuple[float, int, list[int], float] | None = None
    searches = 0
    indptr, indices, data = matrix.indptr, matrix.indices, matrix.data
    for a in candidates:
        a = int(a)
        if best is not None and dist[a] >= best[0]:
            break
        row = slice(indptr[a], indptr[a + 1])
        if np.any((indices[row] == a) & (data[row] == 0.0)):
            cycle, cycle_cost = [a], 0.0
        else:
            if alpha > 0 and best is not None:
                budget = (best[0] - dist[a]) / alpha
            else:
                budget = np.inf
            preds = product.predecessors(a)
            if not preds:
                continue
            searches += 1
            d_a, p_a = dijkstra(
                matrix, directed=True, indices=a, return_predecessors=True, limit=budget
            )
            closing = [(d_a[p] + w, p) for p, w in preds if np.isfinite(d_a[p])]
            if not closing:
                continue
            cycle_cost, last = min(closing)
            cycle = _path(p_a, a, last)
        total = dist[a] + alpha * cycle_cost
        if best is None or total < best[0]:
            best = (total, a, cycle, cycle_cost)
    stats = SearchStats(int(reachable.sum()), len(candidates), searches)
    if best is None:
        return None, stats
    _, a, cycle, cycle_cost = best
    prefix = _path(pred, init, a)[:-1]
    return Lasso(tuple(prefix), tuple(cycle), float(dist[a]), float(cycle_cost), alpha), stats

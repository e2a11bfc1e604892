"""Dijkstra over CSR arrays with the standard library's heap: the small products' search.

Below a few ten thousand product states a search is over in milliseconds whatever runs it,
and what a short ``ltlplan check`` pays for is loading scipy's sparse-graph package (about
0.3 s of CPU at every start, as much as numpy, shapely, Spot and the rest together). This
module answers what :func:`scipy.sparse.csgraph.dijkstra` answers for the lasso search, in
the same order (least distance first, ties by the greatest state number, a predecessor
changed only by a strictly shorter way), so a small product's plan is the one scipy gives.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable

import numpy as np

from ltlplan.transys.csr import Csr

__all__ = ["NO_PRED", "Csr", "dijkstra"]

#: The predecessor of a source or of an unreached state, as scipy writes it.
NO_PRED = -9999


def dijkstra(graph: Csr, sources: int | Iterable[int], limit: float = math.inf
             ) -> tuple[np.ndarray, np.ndarray]:
    """Return (distances, predecessors) of the least-cost ways from the nearest of
    ``sources``: ``inf`` and :data:`NO_PRED` where no way costs at most ``limit``, and
    :data:`NO_PRED` at the sources.

    >>> from ltlplan.transys.csr import Csr
    >>> g = Csr(np.array([0, 2, 3, 3]), np.array([1, 2, 2]), np.array([1.0, 5.0, 1.0]), 3)
    >>> d, p = dijkstra(g, 0)
    >>> d.tolist(), p.tolist()
    ([0.0, 1.0, 2.0], [-9999, 0, 1])
    >>> dijkstra(g, 0, limit=1.5)[0].tolist()
    [0.0, 1.0, inf]
    """
    starts = [int(sources)] if np.ndim(sources) == 0 else [int(s) for s in sources]
    indptr, indices, data = graph.indptr.tolist(), graph.indices.tolist(), graph.data.tolist()
    dist = [math.inf] * graph.n
    pred = [NO_PRED] * graph.n
    done = [False] * graph.n
    heap = []
    for s in starts:
        dist[s] = 0.0
        heap.append((0.0, -s))
    heapq.heapify(heap)
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        d, neg = pop(heap)
        v = -neg
        if done[v]:
            continue
        done[v] = True
        for k in range(indptr[v], indptr[v + 1]):
            w = indices[k]
            nd = d + data[k]
            if nd < dist[w] and nd <= limit and not done[w]:
                dist[w] = nd
                pred[w] = v
                push(heap, (nd, -w))
    return np.array(dist), np.array(pred, dtype=np.int64)

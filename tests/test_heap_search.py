"""The heap Dijkstra of small products against scipy's, which it stands in for."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra as scipy_dijkstra

from ltlplan.synth.heap import dijkstra
from ltlplan.transys.csr import Csr


@st.composite
def graphs(draw):
    """A random digraph whose weights tie often and include zeros (hovers)."""
    n = draw(st.integers(1, 40))
    edges = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1),
                                    st.sampled_from([0.0, 1.0, 1.5, 2.0, math.sqrt(2)])),
                          max_size=4 * n, unique_by=lambda e: e[:2]))
    rows = np.array([e[0] for e in edges], dtype=np.int64)
    cols = np.array([e[1] for e in edges], dtype=np.int64)
    data = np.array([e[2] for e in edges], dtype=float)
    order = np.lexsort((cols, rows))
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return Csr(indptr, cols[order], data[order], n)


def _scipy(graph: Csr, sources, limit):
    matrix = csr_matrix((graph.data, graph.indices, graph.indptr), shape=(graph.n, graph.n))
    return scipy_dijkstra(matrix, directed=True, indices=sources, limit=limit,
                          return_predecessors=True, min_only=True)[:2]


@settings(max_examples=300)
@given(graph=graphs(), data=st.data())
def test_distances_and_predecessors_are_scipys(graph, data):
    sources = data.draw(st.lists(st.integers(0, graph.n - 1), min_size=1, max_size=3,
                                 unique=True))
    limit = data.draw(st.sampled_from([math.inf, 0.0, 1.0, 2.5]))
    dist, pred = dijkstra(graph, sources, limit)
    want_dist, want_pred = _scipy(graph, sources, limit)
    assert np.array_equal(dist, want_dist)
    assert np.array_equal(pred, want_pred)


@settings(max_examples=100)
@given(graph=graphs())
def test_the_transposed_graph_reverses_every_edge(graph):
    edges = {(v, int(w), float(c)) for v in range(graph.n)
             for w, c in zip(graph.indices[graph.indptr[v]:graph.indptr[v + 1]],
                             graph.data[graph.indptr[v]:graph.indptr[v + 1]])}
    t = graph.transposed()
    back = {(int(w), v, float(c)) for v in range(t.n)
            for w, c in zip(t.indices[t.indptr[v]:t.indptr[v + 1]],
                            t.data[t.indptr[v]:t.indptr[v + 1]])}
    assert back == edges and t.nnz == graph.nnz

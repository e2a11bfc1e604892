"""The reachable, accepting part of a product as Graphviz DOT, for small grids."""

from __future__ import annotations

import itertools

import numpy as np
from scipy.sparse.csgraph import breadth_first_order, connected_components

from ltlplan.exceptions import InputError
from ltlplan.synth.lasso import Lasso
from ltlplan.transys.product import Product

MAX_DOT_STATES = 3000


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def product_dot(product: Product, lasso: Lasso | None, max_states: int = MAX_DOT_STATES) -> str:
    """Return DOT of the product states reachable from the start that can still reach an
    accepting cycle (the states some accepting lasso may pass); accepting states are double
    circles, the plan's lasso is drawn bold.

    Raises InputError when that part has more than ``max_states`` states.
    """
    matrix = product.matrix
    forward = breadth_first_order(matrix, product.initial, directed=True,
                                  return_predecessors=False)
    reach = np.zeros(matrix.shape[0], dtype=bool)
    reach[forward] = True
    # an accepting state counts only on a cycle: in a strong component with an edge inside
    _, comp = connected_components(matrix, directed=True, connection="strong")
    coo = matrix.tocoo()
    inner = np.zeros(matrix.shape[0], dtype=bool)
    inner[coo.row[comp[coo.row] == comp[coo.col]]] = True
    accepting = np.flatnonzero(reach & product.accepting_mask & inner)
    back = np.zeros(matrix.shape[0], dtype=bool)
    transposed = matrix.T.tocsr()
    for a in accepting:
        if not back[a]:
            back[breadth_first_order(transposed, int(a), directed=True,
                                     return_predecessors=False)] = True
    keep = np.flatnonzero(reach & back)
    if len(keep) > max_states:
        raise InputError(
            f"--dot: the accepting part of the product has {len(keep)} states, more than "
            f"{max_states}; use a coarser grid.resolution or smaller bounds"
        )
    grid, q_count = product.grid, product.num_q
    run = set()
    if lasso is not None:
        states = list(lasso.prefix) + list(lasso.suffix) + [lasso.suffix[0]]
        run = set(itertools.pairwise(states))
    lines = ["digraph product {", "  rankdir=LR;", '  node [shape=circle, fontsize=9];']
    kept = set(keep.tolist())
    for s in keep:
        cell, q = divmod(int(s), q_count)
        x, y = grid.centers([cell])[0]
        labels = ",".join(sorted(grid.labels(cell))) or "-"
        shape = "doublecircle" if product.buchi.accepting[q] else "circle"
        extra = ", style=filled, fillcolor=lightblue" if s == product.initial else ""
        label = _quote(f"({x:g},{y:g}) q{q}")[:-1] + "\\n" + _quote(labels)[1:]
        lines.append(f"  {int(s)} [label={label}, shape={shape}{extra}];")
    for s in keep:
        row = slice(matrix.indptr[s], matrix.indptr[s + 1])
        for t, w in zip(matrix.indices[row], matrix.data[row]):
            if int(t) in kept:
                bold = ", penwidth=3, color=blue" if (int(s), int(t)) in run else ""
                lines.append(f"  {int(s)} -> {int(t)} [label={_quote(f'{w:.3g}')}{bold}];")
    lines.append("}")
    return "\n".join(lines) + "\n"

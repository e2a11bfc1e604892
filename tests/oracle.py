"""An independent brute-force oracle for ltlplan, written from the contract alone.

Nothing here imports ltlplan's planning code: cells, labels, moves, the product with Spot's
Buchi automaton and the optimal lasso are all rebuilt with numpy, Spot and networkx.

* cells (i, j), centre (xmin + (i + 0.5) res, ymin + (j + 0.5) res);
* labels: regions closed (boundary included); an obstacle's AP and ``obs`` where the distance
  to the obstacle's centre is strictly below the radius in force (safety radius, or the
  physical radius when ``relaxed``). Distances are compared squared, which is exact for the
  dyadic coordinates the tests use;
* moves: 4- or 8-neighbours inside the bounds, weight = Euclidean distance, plus a hover
  self-loop of weight 0;
* product: (c, q) -> (c', q') when c -> c' is a move and q -> q' an edge whose guard holds for
  L(c); initial state (start cell, initial automaton state);
* optimum: min over reachable accepting a of dist(init, a) + alpha * cycle(a).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import networkx as nx
import numpy as np
import spot
from spot import buddy

OBS = "obs"


# --------------------------------------------------------------------------- grid and labels


def grid_shape(ws) -> tuple[int, int]:
    xmin, xmax, ymin, ymax = ws.bounds
    return (round((xmax - xmin) / ws.resolution), round((ymax - ymin) / ws.resolution))


def centre(ws, cell) -> tuple[float, float]:
    xmin, _, ymin, _ = ws.bounds
    i, j = cell
    return (xmin + (i + 0.5) * ws.resolution, ymin + (j + 0.5) * ws.resolution)


def start_cell(ws) -> tuple[int, int]:
    xmin, _, ymin, _ = ws.bounds
    nx_, ny_ = grid_shape(ws)
    x, y = ws.start[0], ws.start[1]
    i = math.floor((x - xmin) / ws.resolution)
    j = math.floor((y - ymin) / ws.resolution)
    return (min(max(i, 0), nx_ - 1), min(max(j, 0), ny_ - 1))


def all_aps(ws) -> list[str]:
    return sorted({OBS, *(o.name for o in ws.obstacles), *(r.name for r in ws.regions)})


def labels_of_points(ws, points, relaxed: bool = False) -> list[frozenset[str]]:
    """The APs true at each point, computed from the workspace's raw fields."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    out = [set() for _ in range(len(pts))]
    for ob in ws.obstacles:
        c = np.asarray(ob.center, dtype=float)
        r = float(ob.radius if relaxed else ob.safety_radius)
        d2 = ((pts - c) ** 2).sum(axis=1)
        for k in np.nonzero(d2 < r * r)[0]:
            out[k].update((ob.name, OBS))
    for reg in ws.regions:
        shape = reg.shape
        if hasattr(shape, "radius"):  # Disc(center, radius)
            c = np.asarray(shape.center, dtype=float)
            inside = ((pts - c) ** 2).sum(axis=1) <= float(shape.radius) ** 2
        else:  # Rect(min, max)
            lo = np.asarray(shape.min, dtype=float)
            hi = np.asarray(shape.max, dtype=float)
            inside = np.all((pts >= lo) & (pts <= hi), axis=1)
        for k in np.nonzero(inside)[0]:
            out[k].add(reg.name)
    return [frozenset(s) for s in out]


def cell_labels(ws, relaxed: bool = False) -> dict[tuple[int, int], frozenset[str]]:
    nx_, ny_ = grid_shape(ws)
    cells = [(i, j) for i in range(nx_) for j in range(ny_)]
    labs = labels_of_points(ws, [centre(ws, c) for c in cells], relaxed)
    return dict(zip(cells, labs))


def moves(ws, cell):
    """(neighbour, weight) for every move out of ``cell``, the hover self-loop included."""
    nx_, ny_ = grid_shape(ws)
    i, j = cell
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    if ws.connectivity == 8:
        steps += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    yield cell, 0.0
    cx, cy = centre(ws, cell)
    for di, dj in steps:
        n = (i + di, j + dj)
        if 0 <= n[0] < nx_ and 0 <= n[1] < ny_:
            px, py = centre(ws, n)
            yield n, math.hypot(px - cx, py - cy)


# --------------------------------------------------------------------------- automaton


def translate(formula: str):
    return spot.translate(formula, "BA", "sbacc")


def letter_bdd(aut, labels) -> object:
    """The BDD of one full letter over the automaton's APs."""
    d = aut.get_dict()
    b = buddy.bddtrue
    for ap in aut.ap():
        v = buddy.bdd_ithvar(d.varnum(ap))
        b = b & (v if ap.ap_name() in labels else buddy.bdd_not(v))
    return b


def guard_holds(cond, letter) -> bool:
    return (cond & letter) != buddy.bddfalse


# --------------------------------------------------------------------------- product


@dataclass
class Product:
    graph: nx.DiGraph
    init: tuple
    accepting: set


def build_product(ws, formula: str, relaxed: bool = False) -> Product:
    aut = translate(formula)
    labs = cell_labels(ws, relaxed)
    letters = {}
    for lab in set(labs.values()):
        letters[lab] = letter_bdd(aut, lab)
    acc = {q for q in range(aut.num_states()) if aut.state_is_accepting(q)}
    edges_of = {q: [(e.dst, e.cond) for e in aut.out(q)] for q in range(aut.num_states())}
    init = (start_cell(ws), aut.get_init_state_number())
    g = nx.DiGraph()
    g.add_node(init)
    stack = [init]
    seen = {init}
    while stack:
        c, q = stack.pop()
        letter = letters[labs[c]]
        succ_q = [dst for dst, cond in edges_of[q] if guard_holds(cond, letter)]
        if not succ_q:
            continue
        for n, w in moves(ws, c):
            for q2 in succ_q:
                t = (n, q2)
                g.add_edge((c, q), t, weight=w)
                if t not in seen:
                    seen.add(t)
                    stack.append(t)
    accepting = {s for s in g.nodes if s[1] in acc}
    return Product(g, init, accepting)


def lasso_table(ws, formula: str, relaxed: bool = False) -> dict:
    """For every reachable accepting product state a: (dist(init, a), cycle(a))."""
    p = build_product(ws, formula, relaxed)
    dist = nx.single_source_dijkstra_path_length(p.graph, p.init, weight="weight")
    table = {}
    for a in p.accepting:
        if a not in dist:
            continue
        back = nx.single_source_dijkstra_path_length(p.graph, a, weight="weight")
        best = math.inf
        for pred in p.graph.predecessors(a):
            if pred in back:
                best = min(best, back[pred] + p.graph[pred][a]["weight"])
        if best < math.inf:
            table[a] = (dist[a], best)
    return table


def optimal_cost(ws, formula: str, alpha: float = 1.0, relaxed: bool = False) -> float | None:
    """The optimal lasso cost, or None when no accepting lasso exists."""
    table = lasso_table(ws, formula, relaxed)
    if not table:
        return None
    return min(d + alpha * c for d, c in table.values())


def classify(ws, formula: str) -> str:
    if lasso_table(ws, formula, relaxed=False):
        return "feasible"
    if lasso_table(ws, formula, relaxed=True):
        return "possibly_feasible"
    return "infeasible"


# --------------------------------------------------------------------------- words


def letter_text(labels, aps) -> str:
    return " & ".join(ap if ap in labels else f"!{ap}" for ap in aps)


def lasso_word(prefix_labels, suffix_labels, aps) -> str:
    """Spot's word syntax for prefix; cycle{suffix}, every AP spelled in every letter."""
    cyc = "cycle{" + "; ".join(letter_text(lab, aps) for lab in suffix_labels) + "}"
    if not prefix_labels:
        return cyc
    return "; ".join(letter_text(lab, aps) for lab in prefix_labels) + "; " + cyc


def accepts(formula: str, word_text: str) -> bool:
    aut = spot.translate(formula)
    word = spot.parse_word(word_text, aut.get_dict())
    return bool(aut.intersects(word.as_automaton()))

"""The sortie search against a brute force: the product times an explicit energy dimension
(every level a state, every swap an edge), searched by scipy's Dijkstra, on tiny grids with
a coarse energy quantum; plans recomputed within budget."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ltlplan.spec.automaton import buchi
from ltlplan.synth.sorties import SWAP, graph_of, search_sorties
from ltlplan.transys.grid import build_grid
from ltlplan.transys.product import build_product
from ltlplan.workspace import workspace_from_dict

QUANTUM = 0.05  # Wh: 20 levels in a 1 Wh sortie


def _site(energy_wh: float, swap: float = 30.0) -> dict:
    return {"bounds": {"x": [0, 6], "y": [0, 2]}, "grid": {"resolution": 1, "connectivity": 4},
            "start": {"x": 0.5, "y": 0.5},
            "regions": [{"name": "pad", "rect": {"min": [0, 0], "max": [1, 1]}},
                        {"name": "pad2", "rect": {"min": [3, 0], "max": [4, 1]}},
                        {"name": "a", "rect": {"min": [5, 0], "max": [6, 1]}},
                        {"name": "b", "rect": {"min": [5, 1], "max": [6, 2]}},
                        {"name": "c", "rect": {"min": [1, 1], "max": [2, 2]}}],
            "actions": [{"name": "photo_a", "at": "a", "hover": 2, "photos": 2},
                        {"name": "photo_b", "at": "b", "hover": 3},
                        {"name": "photo_c", "at": "c", "hover": 1}],
            "stations": [{"region": "pad", "swap_time": swap},
                         {"region": "pad2", "swap_time": 2 * swap}],
            # 360 W: 0.1 Wh a second, flying at 1 m/s or hovering
            "vehicle": {"v_max": 2, "v_cruise": 1,
                        "battery": {"energy_wh": energy_wh, "reserve": 0.2},
                        "power": [[0, 360], [2, 360]]},
            }


def _graph(energy_wh, formula, swap=30.0, objective=None):
    data = _site(energy_wh, swap)
    ws = workspace_from_dict(data)
    aut = buchi(formula)
    product = build_product(build_grid(ws), aut)
    return ws, graph_of(ws, product, objective, quantum_wh=QUANTUM)


def _landed(graph) -> np.ndarray:
    """Per state: at a station, a stutter run through an accepting state (Python search)."""
    q_count, acc = graph.product.num_q, graph.product.buchi.accepting
    src = graph.src()
    out = np.zeros(graph.n, dtype=bool)
    for v in range(graph.n):
        cell = v // q_count
        if np.isnan(graph.swap_s[cell]):
            continue
        succ = {}
        for j in np.flatnonzero(src // q_count == cell):
            if graph.dst[j] // q_count == cell and graph.action[j] < 0:
                succ.setdefault(int(src[j]), set()).add(int(graph.dst[j]))

        def reach(x, succ=succ):
            seen, todo = set(), [x]
            while todo:
                for y in succ.get(todo.pop(), ()):
                    if y not in seen:
                        seen.add(y)
                        todo.append(y)
            return seen
        out[v] = any(acc[a % q_count] and a in reach(a) for a in reach(v) | {v})
    return out


def _explicit(graph, budget: int, flagged: bool, sink: int | None = None):
    """The explicit product x energy (x flag) graph; with ``sink``, a node T that every edge
    into (sink, any energy, flag 1) also reaches."""
    q_count, acc = graph.product.num_q, np.asarray(graph.product.buchi.accepting)
    levels, flags = budget + 1, 2 if flagged else 1
    node = lambda v, e, f: (v * levels + e) * flags + f
    total = graph.n * levels * flags + 1
    rows, cols, vals = [], [], []
    src = graph.src()
    for j in range(len(src)):
        v, w, q = int(src[j]), int(graph.dst[j]), int(graph.quanta[j])
        for e in range(levels - q):
            for f in range(flags):
                f2 = (f | int(acc[w % q_count])) if flagged else 0
                rows.append(node(v, e, f))
                cols.append(node(w, e + q, f2))
                vals.append(graph.weight[j])
                if sink is not None and w == sink and f2:
                    rows.append(node(v, e, f))
                    cols.append(total - 1)
                    vals.append(graph.weight[j])
    for v in range(graph.n):
        if not np.isnan(graph.swap_s[v // q_count]):
            for e in range(1, levels):
                for f in range(flags):
                    rows.append(node(v, e, f))
                    cols.append(node(v, 0, f))
                    vals.append(graph.swap_weight(v))
    # scipy drops explicit zeros of a summed COO: shift every weight by a tiny epsilon
    # that cannot reorder plans (weights here are multiples of 0.1 and counts are < 10^3)
    m = sp.coo_matrix((np.asarray(vals) + 1e-9, (rows, cols)), shape=(total, total)).tocsr()
    return m, node, total


def brute_force(graph, budget: int, alpha: float = 1.0) -> float | None:
    """The least prefix + alpha * cycle over lassos of sorties, by explicit expansion."""
    levels = budget + 1
    m, node, _ = _explicit(graph, budget, flagged=False)
    dist = dijkstra(m, indices=node(graph.product.initial, 0, 0))
    landed = _landed(graph)
    q_count = graph.product.num_q
    best = np.inf
    for v in range(graph.n):
        if np.isnan(graph.swap_s[v // q_count]):
            continue
        prefix = min(dist[node(v, e, 0)] for e in range(levels))
        if not np.isfinite(prefix):
            continue
        if landed[v]:
            best = min(best, prefix)
        mc, nodec, total = _explicit(graph, budget, flagged=True, sink=v)
        acc = int(graph.product.buchi.accepting[v % q_count])
        back = dijkstra(mc, indices=nodec(v, 0, acc))[total - 1]
        if np.isfinite(back):
            best = min(best, prefix + alpha * (graph.swap_weight(v) + back))
    return None if not np.isfinite(best) else round(best, 6)


CASES = [
    ("F photo_a & F photo_b", 1.25),
    ("F photo_a & F photo_b", 2.5),
    ("F (photo_b & F photo_a) & F photo_c", 1.25),
    ("(F photo_a | F photo_b) & G !pad2", 1.25),
    ("G F photo_a & G F photo_c", 1.25),
    ("G F photo_b & G F pad2", 1.25),
    ("F G a", 1.25),
    ("F photo_a & F photo_b", 0.6),
    ("(F photo_a | F photo_c) & G !pad2", 1.25),
    ("G F photo_a & G F photo_c", 2.5),
]


@pytest.mark.parametrize(("formula", "energy"), CASES)
@pytest.mark.parametrize(("objective", "alpha"), [("time", 1.0), ("energy", 1.0),
                                                  ("time", 0.5)])
def test_sorties_match_brute_force(formula, energy, objective, alpha):
    ws, graph = _graph(energy, formula, objective=objective)
    budget = int(np.floor(ws.battery.usable_wh / QUANTUM + 1e-9))
    found = search_sorties(graph, budget, alpha)
    expected = brute_force(graph, budget, alpha)
    got = None if found is None else round(found.cost, 6)
    if expected is None:
        assert found is None
        return
    assert got is not None
    # the brute force's weights carry 1e-9 per edge; its plans have fewer than 10^3 edges
    assert abs(got - expected) < 1e-5, (formula, energy, got, expected)
    # every sortie of the plan within budget, in quanta and in Wh, from and to a station
    steps = list(found.prefix) + list(found.cycle)
    used_q, used_wh = 0, 0.0
    for step in steps[1:]:
        if step.via == SWAP:
            assert not np.isnan(graph.swap_s[step.state // graph.product.num_q])
            used_q, used_wh = 0, 0.0
            continue
        used_q += int(graph.quanta[step.via])
        used_wh += float(graph.energy_wh[step.via])
        assert used_q <= budget and used_wh <= ws.battery.usable_wh + 1e-12
    assert not np.isnan(graph.swap_s[steps[-1].state // graph.product.num_q])


def test_action_edges_are_the_guards():
    """An action edge exists exactly where the region holds and the guard, read with the
    action's AP added to the cell's labels, enables the automaton edge."""
    ws, graph = _graph(1.25, "F (photo_b & F photo_a)")
    p = graph.product
    src = graph.src()
    have = {(int(s), int(d), int(a)) for s, d, a in zip(src, graph.dst, graph.action) if a >= 0}
    want = set()
    for a, action in enumerate(ws.actions):
        for cell in range(p.grid.num_cells):
            labels = p.grid.labels(cell)
            if action.at not in labels:
                continue
            ok = p.buchi.enabled([labels | {action.name}])[:, 0]
            for k, (q, q2) in enumerate(p.buchi.edges):
                if ok[k]:
                    want.add((cell * p.num_q + q, cell * p.num_q + q2, a))
    assert have == want and have


def test_less_battery_more_swaps():
    """Halving the pack never lowers the optimum and, here, needs more sorties."""
    counts = []
    for energy in (2.5, 1.25):
        ws, graph = _graph(energy, "F photo_a & F photo_b & F photo_c")
        budget = int(np.floor(ws.battery.usable_wh / QUANTUM + 1e-9))
        found = search_sorties(graph, budget)
        counts.append((found.cost, sum(s.via == SWAP for s in found.prefix)))
    assert counts[1][0] >= counts[0][0] and counts[1][1] > counts[0][1]


#: the weight of a metre of margin in the brute force: more than any plan's objective here
BIG = 1e4


@pytest.mark.parametrize(("formula", "energy"), [CASES[0], CASES[2], CASES[4], CASES[7]])
@pytest.mark.parametrize("objective", ["time", "energy"])
def test_margin_first_matches_a_brute_force(formula, energy, objective):
    """With margin cells (the physical-radii search), the least margin length comes first
    and then the objective: the brute force weighs a margin metre by BIG."""
    from dataclasses import replace

    from ltlplan.synth.sorties import MARGIN_QUANTUM, with_margin

    ws, graph = _graph(energy, formula, objective=objective)
    grid = graph.product.grid
    margin = np.zeros(grid.num_cells, dtype=bool)
    margin[[c for c in range(grid.num_cells) if c % grid.nx in (2, 4)]] = True
    marked = with_margin(graph, margin)
    budget = int(np.floor(ws.battery.usable_wh / QUANTUM + 1e-9))
    found = search_sorties(marked, budget)
    heavy = replace(graph, weight=graph.weight + BIG * marked.margin * MARGIN_QUANTUM)
    expected = brute_force(heavy, budget)
    if expected is None:
        assert found is None
        return
    assert found is not None and found.margin_length > 0
    assert abs(BIG * found.margin_length + found.cost - expected) < 1e-4, (found, expected)

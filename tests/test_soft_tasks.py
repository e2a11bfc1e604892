"""Soft tasks (issue 12) against an independent brute force: every subset's networkx product
(tests/oracle.py), a lexicographic Dijkstra on (margin, cost) pairs written here, and the
selection rule of the issue applied to all 2^k subsets, blindly."""

from __future__ import annotations

import heapq
import itertools
import json
import math
import random

import oracle
import pytest
from conftest import compat

from ltlplan.exceptions import InputError
from ltlplan.planning import CLASSES, PARTIAL, plan
from ltlplan.workspace import workspace_from_dict

TOL = 1e-7


# --------------------------------------------------------------------------- brute force


def _lex_dijkstra(graph, source, margin_cells, cost_first=False):
    """(margin, cost) distances from ``source``, pairs compared lexicographically
    ((cost, margin) with ``cost_first``)."""
    dist = {source: (0.0, 0.0)}
    heap = [(0.0, 0.0, 0, source)]
    tie = itertools.count(1)
    done = set()
    while heap:
        m, c, _, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        for v, data in graph[u].items():
            w = data["weight"]
            step = (w if u[0] in margin_cells else 0.0, w)
            cand = (m + step[1 if cost_first else 0], c + step[0 if cost_first else 1])
            old = dist.get(v)
            if old is None or _lex_lt(cand, old):
                dist[v] = cand
                heapq.heappush(heap, (cand[0], cand[1], next(tie), v))
    return dist


def _lex_lt(a, b) -> bool:
    return a[0] < b[0] - TOL or (abs(a[0] - b[0]) <= TOL and a[1] < b[1] - 1e-9)


def _margin_cells(site) -> set:
    names = {o.name for o in oracle.as_site(site).obstacles}
    safe, phys = oracle.cell_labels(site, False), oracle.cell_labels(site, True)
    return {c for c in safe if safe[c] & names and not phys[c] & names}


def brute_lasso(site, formula: str, relaxed: bool, alpha: float = 1.0, cost_first=False):
    """(margin length, cost) of the lexicographically least lasso, or None (with safety
    radii no cell is in a margin, so this is the cheapest lasso); ``cost_first``: (cost,
    margin length) of the cheapest lasso entering the least margin."""
    p = oracle.build_product(site, formula, relaxed)
    margin = _margin_cells(site) if relaxed else set()
    dist = _lex_dijkstra(p.graph, p.init, margin, cost_first)
    best = None
    for a in p.accepting:
        if a not in dist:
            continue
        back = _lex_dijkstra(p.graph, a, margin, cost_first)
        for pred in p.graph.predecessors(a):
            if pred not in back:
                continue
            w = p.graph[pred][a]["weight"]
            step = (w if pred[0] in margin else 0.0, w)
            if cost_first:
                step = step[::-1]
            cyc = (back[pred][0] + step[0], back[pred][1] + step[1])
            total = (dist[a][0] + alpha * cyc[0], dist[a][1] + alpha * cyc[1])
            if best is None or _lex_lt(total, best):
                best = total
    return best


def brute_selection(site, hard: str, soft: list[tuple[str, float]]):
    """(mode, kept indices, margin length, cost) by the issue's rule over all subsets."""
    def formula(subset):
        return " & ".join(f"({f})" for f in [hard, *(soft[i][0] for i in subset)])

    mode = "safe" if brute_lasso(site, hard, False) else "relaxed"
    m0 = brute_lasso(site, hard, mode == "relaxed")
    if m0 is None:
        return "none", (), None, None
    best = None
    for r in range(len(soft) + 1):
        for subset in itertools.combinations(range(len(soft)), r):
            found = brute_lasso(site, formula(subset), mode == "relaxed")
            if found is None or found[0] > m0[0] + TOL:
                continue
            weight = sum(soft[i][1] for i in subset)
            key = (-weight, found[1], subset)
            if best is None or _key_lt(key, best[0]):
                best = (key, subset, found)
    _, kept, (margin, cost) = best
    return mode, kept, margin, cost


def _key_lt(a, b) -> bool:
    if abs(a[0] - b[0]) > 1e-9:
        return a[0] < b[0]
    if abs(a[1] - b[1]) > 1e-9 * max(1.0, abs(b[1])):
        return a[1] < b[1]
    return a[2] < b[2]


# --------------------------------------------------------------------------- random sites

_TEMPLATES = ["F {a}", "F {a} & F {b}", "G F {a}", "!{a} U {b}", "G !{a}", "F ({a} & F {b})",
              "F G {a}", "G ({a} -> F {b})"]


def _random_site(rng: random.Random) -> tuple[dict, str, list[tuple[str, float]]]:
    towers = [{"name": f"t{k}", "center": [rng.uniform(1, 5), rng.uniform(0.5, 3.5)],
               "radius": rng.uniform(0.2, 0.5), "safety_radius": rng.uniform(0.6, 1.1)}
              for k in range(rng.randint(1, 3))]
    regions = []
    for name in "abcd":
        x, y = rng.uniform(0, 5.5), rng.uniform(0, 3.5)
        if rng.random() < 0.5:
            regions.append({"name": name, "disc": {"center": [x, y],
                                                   "radius": rng.uniform(0.3, 0.8)}})
        else:
            regions.append({"name": name, "rect": {"min": [x, y], "max": [x + 0.5, y + 0.5]}})
    data = compat({"bounds": {"x": [0, 6], "y": [0, 4]},
                   "grid": {"resolution": 0.5, "connectivity": rng.choice([4, 8])},
                   "start": {"x": 0.25, "y": 0.25}, "obstacles": towers, "regions": regions})
    hard = rng.choice(["G !obs", "G !obs & F a", "G !obs & G F a"])
    soft = []
    for _ in range(rng.randint(1, 4)):
        a, b = rng.sample("abcd", 2)
        soft.append((rng.choice(_TEMPLATES).format(a=a, b=b), float(rng.randint(1, 3))))
    return data, hard, soft


def _usable(data) -> bool:
    """The start cell must be free (the planner refuses it otherwise) and every region
    must label some cell."""
    try:
        workspace_from_dict(data)
    except InputError:
        return False
    labels = oracle.cell_labels(data, False)
    start = labels[oracle.start_cell(data)]
    return "obs" not in start


def _planned(data, hard, soft):
    ws = workspace_from_dict({**data, "spec": {"hard": hard, "soft": [
        {"name": f"s{k}", "formula": f, "weight": w} for k, (f, w) in enumerate(soft)]}})
    return plan(ws)


@pytest.mark.parametrize("seed", range(24))
def test_selection_matches_brute_force(seed):
    rng = random.Random(1200 + seed)
    data, hard, soft = _random_site(rng)
    while not _usable(data):
        data, hard, soft = _random_site(rng)
    mode, kept, margin, cost = brute_selection(data, hard, soft)
    result = _planned(data, hard, soft)
    got = tuple(k for k, t in enumerate(result.soft) if t["kept"])
    if mode == "none":
        assert result.classification == "infeasible" and got == ()
        return
    assert got == kept, (hard, soft)
    assert result.cost == pytest.approx(cost, abs=1e-9)
    assert result.margin_length == pytest.approx(margin, abs=1e-6)
    assert result.relaxed == (mode == "relaxed")
    given_up = len(kept) < len(soft)
    expected = ("possibly_feasible" if mode == "relaxed"
                else PARTIAL if given_up else "feasible")
    assert result.classification == expected
    weight = sum(w for k, (_, w) in enumerate(soft) if k not in kept)
    assert result.given_up_weight == pytest.approx(weight)
    assert all(t["reason"] for t in result.soft if not t["kept"])


def test_random_sites_cover_both_modes_and_partial():
    """The random battery above exercises the relaxed mode and the partial class."""
    seen = set()
    for seed in range(24):
        rng = random.Random(1200 + seed)
        data, hard, soft = _random_site(rng)
        while not _usable(data):
            data, hard, soft = _random_site(rng)
        mode, kept, _, _ = brute_selection(data, hard, soft)
        seen.add(mode)
        if mode == "safe" and len(kept) < len(soft):
            seen.add("partial")
        if {"safe", "relaxed", "partial"} <= seen:
            break
    assert {"safe", "relaxed", "partial"} <= seen


def test_earlier_task_wins_a_tie():
    """Two soft tasks of equal weight that cannot both hold, and equal cost: the first."""
    data = compat({"bounds": {"x": [0, 4], "y": [0, 1]},
                   "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 1.5, "y": 0.5},
                   "regions": [{"name": "a", "rect": {"min": [0, 0], "max": [1, 1]}},
                               {"name": "b", "rect": {"min": [2, 0], "max": [3, 1]}}]})
    for soft in ([("F a", 1.0), ("F b", 1.0)], [("F b", 1.0), ("F a", 1.0)]):
        hard = "G (a -> G !b) & G (b -> G !a)"
        result = _planned(data, hard, soft)
        assert [t["kept"] for t in result.soft] == [True, False]
        assert brute_selection(data, hard, soft)[1] == (0,)


def test_weight_beats_cost():
    """A heavier task far away is kept over a light one near the start."""
    data = compat({"bounds": {"x": [0, 8], "y": [0, 1]},
                   "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 3.5, "y": 0.5},
                   "regions": [{"name": "a", "rect": {"min": [0, 0], "max": [1, 1]}},
                               {"name": "b", "rect": {"min": [7, 0], "max": [8, 1]}}]})
    hard = "G (a -> G !b) & G (b -> G !a)"
    result = _planned(data, hard, [("F a", 1.0), ("F b", 2.0)])
    assert [t["kept"] for t in result.soft] == [False, True]
    assert result.cost == pytest.approx(brute_selection(data, hard, [("F a", 1.0),
                                                                      ("F b", 2.0)])[3])


# --------------------------------------------------------------------------- shipped site


def test_blocked_span_soft_keeps_span1_names_the_tree(cli):
    """Defaults (conservative labels, inflation): span 1 kept, span 2 given up for the tree,
    class partial, exit 6."""
    from pathlib import Path

    site = Path(__file__).resolve().parents[1] / "workspaces" / "soft" / "blocked_span.yaml"
    run = cli("check", site, "--json")
    assert run.returncode == CLASSES[PARTIAL] == 6
    out = json.loads(run.stdout)
    assert out["classification"] == PARTIAL
    soft = {t["name"]: t for t in out["soft"]}
    assert soft["span1"]["kept"] and not soft["span2"]["kept"]
    assert "tree" in soft["span2"]["reason"]
    assert out["given_up_weight"] == soft["span2"]["weight"]
    # span 2 alone (hard formula and span 2) is what the tree blocks: the hard formula with
    # span 1 is feasible, with span 2 it is not
    one = cli("check", site, "--formula", f"G !obs & {soft['span1']['formula']}")
    two = cli("check", site, "--formula", f"G !obs & {soft['span2']['formula']}")
    assert (one.returncode, two.returncode) == (0, 1)


def test_cli_soft_option_names_tasks_in_order(cli, write_ws):
    data = compat({"bounds": {"x": [0, 4], "y": [0, 1]},
                   "grid": {"resolution": 1, "connectivity": 4}, "start": {"x": 1.5, "y": 0.5},
                   "regions": [{"name": "a", "rect": {"min": [0, 0], "max": [1, 1]}},
                               {"name": "b", "rect": {"min": [2, 0], "max": [3, 1]}}],
                   "spec": "G (a -> G !b) & G (b -> G !a)"})
    path = write_ws(data)
    run = cli("plan", path, "--soft", "1", "F a", "--soft", "3", "F b", "--json")
    assert run.returncode == 6
    out = json.loads(run.stdout)
    assert [(t["name"], t["kept"]) for t in out["soft"]] == [("soft1", False), ("soft2", True)]
    assert out["given_up_weight"] == 1.0 and out["margin_length"] == 0.0
    text = cli("plan", path, "--soft", "1", "F a", "--soft", "3", "F b")
    assert "soft1" in text.stdout and "partial" in text.stdout
    bad = cli("plan", path, "--soft", "0", "F a")
    assert bad.returncode == 2


def test_workspace_soft_errors(write_ws, cli):
    base = compat({"bounds": {"x": [0, 2], "y": [0, 1]},
                   "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5},
                   "regions": [{"name": "a", "rect": {"min": [1, 0], "max": [2, 1]}}]})
    cases = [({"hard": "G !obs", "soft": [{"name": "x", "formula": "F a", "weight": -1}]},
              "spec.soft[0].weight"),
             ({"hard": "G !obs", "soft": [{"name": "X", "formula": "F a", "weight": 1}]},
              "spec.soft[0].name"),
             ({"soft": []}, "hard"),
             ({"hard": "G !obs", "soft": [{"name": "x", "formula": "F zz", "weight": 1}]},
              "spec.soft[0].formula")]
    for spec, needle in cases:
        run = cli("check", write_ws({**base, "spec": spec}))
        assert run.returncode == 2, spec
        assert needle in run.stderr.splitlines()[0] and "Traceback" not in run.stderr


def test_formula_replaces_the_soft_tasks(write_ws, cli):
    base = compat({"bounds": {"x": [0, 2], "y": [0, 1]},
                   "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5},
                   "regions": [{"name": "a", "rect": {"min": [1, 0], "max": [2, 1]}}],
                   "spec": {"hard": "G !obs", "soft": [
                       {"name": "x", "formula": "F a", "weight": 1},
                       {"name": "y", "formula": "G !a", "weight": 2}]}})
    path = write_ws(base)
    own = json.loads(cli("check", path, "--json").stdout)
    assert [t["kept"] for t in own["soft"]] == [False, True]
    replaced = json.loads(cli("check", path, "--formula", "G !obs", "--json").stdout)
    assert replaced["soft"] == [] and replaced["classification"] == "feasible"
    assert not math.isnan(own["given_up_weight"])

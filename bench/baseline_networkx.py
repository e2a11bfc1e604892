"""The P_MAS_TG-style baseline: the full product as a networkx DiGraph, then Dijkstra.

Written independently of ltlplan's internals (only the workspace reader is shared): the grid,
the labels, the automaton's guards and the product are built here with plain Python loops, the
way P_MAS_TG builds its product automaton, and the optimum is found the way its
``dijkstra_plan_networkX`` does:

* labels: a cell's APs are every obstacle (and ``obs``) whose centre is strictly closer to the
  cell centre than its safety radius, and every region containing the centre (boundary
  included); cell (i, j) has centre (xmin + (i + 0.5) res, ymin + (j + 0.5) res);
* moves: the 8 (or 4) neighbours with their Euclidean length, and a 0-weight hover self-loop;
* automaton: ``spot.translate(f, 'BA', 'sbacc')``; each guard is evaluated once per distinct
  label set, with buddy minterms over the automaton's APs;
* product: node (c, q) for every cell and automaton state; edge (c, q) -> (c', q') when c -> c'
  is a move and q -> q' is enabled by L(c) (the labels read on the move out of c);
* search: ``nx.dijkstra_predecessor_and_distance`` from the initial state (P_MAS_TG's call;
  it keeps predecessors rather than every path), then for every reachable accepting state a
  the cheapest cycle through a: 0 when a has a 0-weight self-loop (P_MAS_TG takes such a
  loop at once; ``--no-shortcut`` runs the Dijkstra anyway), otherwise a Dijkstra from a
  closed through a predecessor of a. The optimum is
  min over a of dist(init, a) + alpha * cycle(a).

``python bench/baseline_networkx.py WORKSPACE FORMULA [--budget S] [--max-rss-gib G] [--json]``
prints the cost (or a JSON line with cost, time and peak memory); beyond ``--budget`` seconds
it stops and reports a timeout, beyond ``--max-rss-gib`` of RSS it stops and says so.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import resource
import sys
import time

import networkx as nx
import spot

from ltlplan.workspace import load_workspace

buddy = importlib.import_module("buddy")  # after spot, which puts buddy on the path


class Timeout(Exception):
    """Raised when the baseline runs past its budget."""


class MemoryCap(Exception):
    """Raised when the baseline's RSS passes its cap (the machine is shared)."""


_MAX_RSS_MIB = math.inf


def _deadline_check(deadline: float) -> None:
    if time.perf_counter() > deadline:
        raise Timeout
    if _maxrss_mib() > _MAX_RSS_MIB:
        raise MemoryCap


def cell_labels(ws) -> list[frozenset[str]]:
    """Return the APs true at each cell centre, cell index ``j * nx + i``."""
    nx_, ny_ = ws.shape
    xmin, ymin, _, _ = ws.bounds
    res = ws.resolution
    obstacles = [(o.name, o.center[0], o.center[1], o.safety_radius) for o in ws.obstacles]
    regions = []
    for r in ws.regions:
        shape = r.shape
        if hasattr(shape, "radius"):
            regions.append((r.name, "disc", (shape.center[0], shape.center[1], shape.radius)))
        else:
            regions.append((r.name, "rect", (shape.min[0], shape.min[1], shape.max[0],
                                             shape.max[1])))
    labels = []
    for j in range(ny_):
        y = ymin + (j + 0.5) * res
        for i in range(nx_):
            x = xmin + (i + 0.5) * res
            aps = set()
            for name, ox, oy, safety in obstacles:
                if math.hypot(x - ox, y - oy) < safety:
                    aps.add(name)
                    aps.add("obs")
            for name, kind, p in regions:
                if kind == "disc":
                    inside = math.hypot(x - p[0], y - p[1]) <= p[2]
                else:
                    inside = p[0] <= x <= p[2] and p[1] <= y <= p[3]
                if inside:
                    aps.add(name)
            labels.append(frozenset(aps))
    return labels


def build_product(ws, formula: str, deadline: float = math.inf):
    """Return (graph, initial node, accepting automaton states) of the full product."""
    aut = spot.translate(formula, "BA", "sbacc")
    aps = [str(ap) for ap in aut.ap()]
    bdd_vars = {ap: aut.register_ap(ap) for ap in aps}
    labels = cell_labels(ws)
    _deadline_check(deadline)

    # successors of each automaton state under each distinct label set (projected onto the
    # automaton's APs), one guard evaluation per (edge, distinct label set)
    succ: dict[tuple[int, frozenset[str]], tuple[int, ...]] = {}
    keys = {lbl & frozenset(aps) for lbl in labels}
    for key in keys:
        m = buddy.bddtrue
        for ap, v in bdd_vars.items():
            m &= buddy.bdd_ithvar(v) if ap in key else buddy.bdd_nithvar(v)
        for q in range(aut.num_states()):
            dsts = []
            for e in aut.out(q):
                if (e.cond & m) != buddy.bddfalse and e.dst not in dsts:
                    dsts.append(e.dst)
            succ[(q, key)] = tuple(dsts)

    nx_, ny_ = ws.shape
    res = ws.resolution
    steps = [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)]
    if ws.connectivity == 8:
        steps += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    moves = [(di, dj, math.hypot(di, dj) * res) for di, dj in steps]
    num_q = aut.num_states()
    g = nx.DiGraph()
    for c in range(nx_ * ny_):
        for q in range(num_q):
            g.add_node((c, q))
    apset = frozenset(aps)
    for j in range(ny_):
        _deadline_check(deadline)
        for i in range(nx_):
            c = j * nx_ + i
            key = labels[c] & apset
            for q in range(num_q):
                dsts = succ[(q, key)]
                if not dsts:
                    continue
                for di, dj, w in moves:
                    ii, jj = i + di, j + dj
                    if 0 <= ii < nx_ and 0 <= jj < ny_:
                        c2 = jj * nx_ + ii
                        for q2 in dsts:
                            g.add_edge((c, q), (c2, q2), weight=w)

    x, y, _ = ws.start
    xmin, ymin, _, _ = ws.bounds
    si = min(max(math.floor((x - xmin) / res), 0), nx_ - 1)
    sj = min(max(math.floor((y - ymin) / res), 0), ny_ - 1)
    init = (sj * nx_ + si, aut.get_init_state_number())
    accepting = {q for q in range(num_q) if aut.state_is_accepting(q)}
    return g, init, accepting


def _free_loop(g: nx.DiGraph, a) -> bool:
    return g.has_edge(a, a) and g[a][a]["weight"] == 0


def shortest_cycle(g: nx.DiGraph, a, shortcut: bool = True) -> float:
    """Return the cost of the cheapest cycle through ``a`` (inf when there is none).

    With ``shortcut`` (P_MAS_TG's behaviour) a 0-weight self-loop is taken at once; without,
    every accepting state gets its own Dijkstra.
    """
    if shortcut and _free_loop(g, a):
        return 0.0  # P_MAS_TG: an accepting state in a (here free) self-loop
    _, dist = nx.dijkstra_predecessor_and_distance(g, a, weight="weight")
    best = math.inf
    for p in g.predecessors(a):
        if p in dist:
            best = min(best, dist[p] + g[p][a]["weight"])
    return best


def solve(path: str, formula: str, alpha: float = 1.0, budget: float = math.inf,
          shortcut: bool = True) -> dict:
    """Return {cost, states, edges, accepting, cycle_searches, build_s, search_s}."""
    t0 = time.perf_counter()
    deadline = t0 + budget
    ws = load_workspace(path)
    g, init, accepting = build_product(ws, formula, deadline)
    t1 = time.perf_counter()
    _deadline_check(deadline)
    _, dist = nx.dijkstra_predecessor_and_distance(g, init, weight="weight")
    best = math.inf
    searches = 0
    candidates = [s for s in dist if s[1] in accepting]
    for a in candidates:
        _deadline_check(deadline)
        if not (shortcut and _free_loop(g, a)):
            searches += 1
        cycle = shortest_cycle(g, a, shortcut)
        if math.isfinite(cycle):
            best = min(best, dist[a] + alpha * cycle)
    t2 = time.perf_counter()
    return {
        "cost": best if math.isfinite(best) else None,
        "states": g.number_of_nodes(),
        "reachable": len(dist),
        "edges": g.number_of_edges(),
        "accepting": len(candidates),
        "cycle_searches": searches,
        "build_s": t1 - t0,
        "search_s": t2 - t1,
    }


def _maxrss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="P_MAS_TG-style networkx baseline")
    ap.add_argument("workspace")
    ap.add_argument("formula")
    ap.add_argument("--alpha", type=float, default=1.0)
    ap.add_argument("--budget", type=float, default=120.0, help="seconds before giving up")
    ap.add_argument("--max-rss-gib", type=float, default=math.inf,
                    help="give up once the RSS passes this many GiB")
    ap.add_argument("--no-shortcut", action="store_true",
                    help="run a Dijkstra even from accepting states with a free hover loop "
                         "(P_MAS_TG takes the loop at once)")
    ap.add_argument("--json", action="store_true", help="print one JSON line")
    args = ap.parse_args(argv)
    global _MAX_RSS_MIB
    _MAX_RSS_MIB = args.max_rss_gib * 1024.0
    rss0 = _maxrss_mib()
    t0 = time.perf_counter()
    try:
        out = solve(args.workspace, args.formula, args.alpha, args.budget,
                    shortcut=not args.no_shortcut)
        out["status"] = "ok"
    except Timeout:
        out = {"status": "timeout", "cost": None}
    except MemoryCap:
        out = {"status": f"rss>{args.max_rss_gib:g}GiB", "cost": None}
    except MemoryError:
        out = {"status": "oom", "cost": None}
    out["time_s"] = time.perf_counter() - t0
    out["peak_mib"] = _maxrss_mib() - rss0
    out["base_mib"] = rss0
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")
    return 0 if out["status"] == "ok" else 2


if __name__ == "__main__":
    sys.exit(main())

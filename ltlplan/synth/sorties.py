"""The inspection search (issue 21): actions as self-loops of the product, and with a battery,
the optimal lasso of sorties between stations.

The product is the compiled CSR product of :mod:`ltlplan.transys.product`, with one more edge
(c, q) -> (c, q') per action whose region holds at cell c and automaton edge q -> q' enabled
by the cell's labels plus the action's AP: the action performed there. Every edge carries its
metres, seconds and energy (moves at ``v_cruise``, actions at hover power), and the objective's
weight (:class:`InspectionGraph`).

Without a battery the plan is the least lasso by the objective, as for any plan (hovering in
place is free and may last forever). With a battery the plan is a lasso *of sorties*: each
sortie flies from a station to a station using at most the usable energy, a landing ends it,
a battery swap (its ``swap_time``) starts the next; the plan either ends landed at a station
(the station's letter repeated forever must be accepted: a landed loop, cost 0), or repeats a
cycle of sorties from a landing back to the same landing, through an accepting state.

The search is a label-setting search over the product with energy as a second criterion: a
label is (objective, energy used since the last swap) at a product state; labels leave the
queue in increasing (objective, energy) order and a label is kept only when its energy is
below that of every label already kept at its state, so each state keeps its Pareto front.
That is the product times an energy dimension, searched without building the dimension: a
state holds as many labels as it has Pareto-optimal (objective, energy) pairs, one for most
states (time and energy are proportional along moves; they differ only by how hover time and
swaps are spread), where a dense energy dimension would hold every level. Energies are whole
quanta of a billionth of the pack (:meth:`~ltlplan.energy.power.Battery.quanta`), each edge
rounded up, so integer sums are exact and every plan within budget in them is within budget
in Wh. A landing is a label at a station cell; a swap turns it into (objective + swap time,
0). The prefix search runs once from the start; the cycle search once per landing the prefix
reaches, cheapest first, while prefix + alpha * (least swap time) can still win.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from numba import njit

from ltlplan.energy.power import Battery, PowerModel
from ltlplan.geometry.compiled import JIT_OPTIONS
from ltlplan.transys.product import Product

__all__ = ["MARGIN_QUANTUM", "InspectionGraph", "SortieLasso", "Step", "inspection_graph",
           "landed_loops", "search_sorties", "with_margin"]

#: The margin length's quantum (metres): margin lengths are summed as whole micrometres, so
#: that sums of the same moves in another order are equal (ties are exact).
MARGIN_QUANTUM = 1e-6

#: ``via`` of a step that swaps the battery at a station (no edge of the graph).
SWAP = -1


@dataclass(frozen=True)
class InspectionGraph:
    """The product with actions as CSR arrays: per edge its target ``dst``, ``metres``,
    ``seconds``, ``energy_wh``, whole ``quanta`` (rounded up; zeros without a battery), the
    objective's ``weight`` and the ``action`` performed (index into the actions, -1 for a
    move or a hover). ``swap_s[cell]`` is the swap time at a station cell, NaN elsewhere."""

    product: Product
    indptr: np.ndarray
    dst: np.ndarray
    metres: np.ndarray
    seconds: np.ndarray
    energy_wh: np.ndarray
    quanta: np.ndarray
    weight: np.ndarray
    action: np.ndarray
    swap_s: np.ndarray
    objective: str
    #: per edge its margin length in whole micrometres (its metres, rounded up, where the
    #: cell it leaves lies in a safety margin: the physical-radii search's first criterion;
    #: None: no margin, every edge 0)
    margin: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.product.csr.n

    def src(self) -> np.ndarray:
        """Return the source state of every edge."""
        return np.repeat(np.arange(self.n), np.diff(self.indptr))

    def swap_weight(self, state: int) -> float:
        """Return the objective's cost of a swap at ``state``'s cell (time: its seconds)."""
        swap = self.swap_s[state // self.product.num_q]
        return float(swap) if self.objective == "time" else 0.0


def _action_edges(product: Product, actions, region_cells) -> tuple[np.ndarray, ...]:
    """Return (src, dst, action index) of every action edge: per action, the cells its region
    holds at and the automaton edges its AP (with the cell's labels) enables."""
    grid, buchi, q_count = product.grid, product.buchi, product.num_q
    edges = np.asarray(buchi.edges, dtype=np.int64).reshape(-1, 2)
    out_src, out_dst, out_act = [], [], []
    for a, action in enumerate(actions):
        cells = np.flatnonzero(region_cells[action.at])
        if len(cells) == 0:
            continue
        ids, inverse = np.unique(grid.label_ids[cells], return_inverse=True)
        sets = [grid.label_sets[i] | {action.name} for i in ids]
        enabled = buchi.enabled(sets)[:, inverse]  # (automaton edges, cells)
        k, j = np.nonzero(enabled)
        out_src.append(cells[j] * q_count + edges[k, 0])
        out_dst.append(cells[j] * q_count + edges[k, 1])
        out_act.append(np.full(len(j), a, dtype=np.int64))
    if not out_src:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    return np.concatenate(out_src), np.concatenate(out_dst), np.concatenate(out_act)


def inspection_graph(product: Product, actions, region_cells: dict[str, np.ndarray],
                     v_cruise: float, power: PowerModel | None, battery: Battery | None,
                     objective: str, station_cells: np.ndarray | None = None,
                     swap_s: np.ndarray | None = None,
                     quantum_wh: float | None = None) -> InspectionGraph:
    """Return the product with the ``actions`` as self-loops and every edge's costs.

    ``region_cells[name]`` is a bool per cell where region ``name`` holds (the grid's
    labels); ``swap_s`` the swap time per cell (NaN off a station: ``station_cells``).
    ``quantum_wh`` overrides the battery's quantum (a test's coarse one).
    """
    csr = product.csr
    src_m = np.repeat(np.arange(csr.n, dtype=np.int64), np.diff(csr.indptr))
    src_a, dst_a, act_a = _action_edges(product, actions, region_cells)
    src = np.concatenate([src_m, src_a])
    order = np.argsort(src, kind="stable")
    hover = np.array([a.hover for a in actions] or [0.0])
    metres = np.concatenate([csr.data, np.zeros(len(src_a))])[order]
    action = np.concatenate([np.full(len(src_m), -1, dtype=np.int64), act_a])[order]
    seconds = np.where(action >= 0, hover[np.maximum(action, 0)], metres / v_cruise)
    if power is None:
        energy = np.full(len(src), np.nan)
    else:
        energy = np.where(action >= 0, power.hover_w * seconds,
                          power.watts_at(v_cruise) * seconds) / 3600.0
    quanta = np.zeros(len(src), dtype=np.int64)
    if battery is not None:
        quantum = battery.quantum_wh if quantum_wh is None else quantum_wh
        quanta = np.ceil(energy / quantum).astype(np.int64)
    weight = {"length": metres, "time": seconds, "energy": energy}[objective]
    indptr = np.zeros(csr.n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=csr.n), out=indptr[1:])
    cells = product.grid.num_cells
    swaps = np.full(cells, np.nan) if swap_s is None else np.asarray(swap_s, dtype=float)
    if station_cells is not None and swap_s is None:
        swaps[station_cells] = 0.0
    return InspectionGraph(product, indptr, np.concatenate([csr.indices, dst_a])[order]
                           .astype(np.int64), metres, seconds, energy, quanta, weight, action,
                           swaps, objective)


def with_margin(graph: InspectionGraph, cells: np.ndarray) -> InspectionGraph:
    """Return ``graph`` with each move's margin length: its metres (in whole
    :data:`MARGIN_QUANTUM`, rounded up) where the cell it leaves is in ``cells`` (a bool per
    grid cell), else 0; actions and hovers have none. The label search then minimises the
    margin length first, then the objective, lexicographically (as
    :mod:`ltlplan.synth.lexicographic` does for plans without a battery)."""
    from dataclasses import replace

    inside = np.asarray(cells, dtype=bool)[graph.src() // graph.product.num_q]
    moving = (graph.action < 0) & inside
    quanta = np.where(moving, np.ceil(graph.metres / MARGIN_QUANTUM - 1e-6), 0)
    return replace(graph, margin=quanta.astype(np.int64))


def landed_loops(graph: InspectionGraph) -> np.ndarray:
    """Return a bool per product state: a station cell where staying landed forever is an
    accepting run (the stutter edges of that cell reach an accepting state on a cycle)."""
    product = graph.product
    q_count = product.num_q
    accepting = np.asarray(product.buchi.accepting, dtype=bool)
    out = np.zeros(graph.n, dtype=bool)
    src = graph.src()
    stutter = (graph.dst == src) | (graph.dst // q_count == src // q_count)
    stutter &= graph.action < 0
    for cell in np.flatnonzero(~np.isnan(graph.swap_s)):
        lo, hi = cell * q_count, (cell + 1) * q_count
        sel = stutter & (src >= lo) & (src < hi)
        adj = np.zeros((q_count, q_count), dtype=bool)
        adj[src[sel] - lo, graph.dst[sel] - lo] = True
        reach = adj.copy()
        for _ in range(int(np.log2(q_count)) + 1):  # closure by squaring: paths up to 2^k
            reach |= (reach.astype(np.int64) @ reach.astype(np.int64)) > 0
        good = accepting & np.diag(reach)
        out[lo:hi] = good | (reach[:, good].any(axis=1) if good.any() else False)
    return out


@dataclass(frozen=True)
class Step:
    """One step of a run: the state reached, and the edge taken to it (``SWAP``: a battery
    swap in place; -2: the start)."""

    state: int
    via: int


@dataclass(frozen=True)
class SortieLasso:
    """The optimal lasso of sorties: ``prefix`` steps from the start to the junction (a
    landing, or the landed end), ``cycle`` steps from it back to it (empty: landed forever),
    the objective of each part and the total ``prefix + alpha * cycle``."""

    prefix: tuple[Step, ...]
    cycle: tuple[Step, ...]
    prefix_cost: float
    cycle_cost: float
    alpha: float
    #: the margin length (metres) of each part: 0 unless searched with margins
    prefix_margin: float = 0.0
    cycle_margin: float = 0.0

    @property
    def cost(self) -> float:
        return self.prefix_cost + self.alpha * self.cycle_cost

    @property
    def margin_length(self) -> float:
        """The margin length of prefix + alpha * cycle (metres)."""
        return self.prefix_margin + self.alpha * self.cycle_margin


@njit(**JIT_OPTIONS)
def _grow(arr, cap):
    out = np.empty(cap, arr.dtype)
    out[:len(arr)] = arr
    return out


@njit(**JIT_OPTIONS)
def _label_kernel(indptr, dst, weight, quanta, margin, swap_w, swap_ok, accepting, q_count,
                  budget, flagged, source, source_flag, source_cost, source_via, target,
                  limit_m, limit, stop):
    """The label-setting search (see the module's docstring) from one source label; returns
    the labels (state, flag, margin, cost, energy, parent, via), the first label kept per key
    (state, or state * 2 + flag when ``flagged``), and the least way into ``target`` with the
    flag set (margin, cost, label, edge), which stops the search once no label can beat it.
    Labels are ordered by (margin, cost, energy): the margin length (whole quanta; all 0
    without margins) first. The search stops at (``limit_m``, ``limit``), and once it keeps a
    label at a state ``stop`` marks (a landed end: no later label can start a cheaper plan)."""
    n = len(indptr) - 1
    keys = n * 2 if flagged else n
    best_e = np.full(keys, budget + 1, np.int64)
    first = np.full(keys, -1, np.int64)
    cap = 4096
    st = np.empty(cap, np.int64)
    fl = np.empty(cap, np.int64)
    mg = np.empty(cap, np.int64)
    co = np.empty(cap, np.float64)
    en = np.empty(cap, np.int64)
    pa = np.empty(cap, np.int64)
    vi = np.empty(cap, np.int64)
    st[0], fl[0], mg[0], co[0] = source, source_flag, 0, source_cost
    en[0], pa[0], vi[0] = 0, -1, source_via
    count = 1
    heap = [(np.int64(0), source_cost, np.int64(0), np.int64(0))]
    sink_m, sink_cost, sink_label, sink_edge = np.int64(2**62), np.inf, -1, -1
    while len(heap) > 0:
        m, c, e, ident = heapq.heappop(heap)
        if (m, c) >= (limit_m, limit) or (m, c) >= (sink_m, sink_cost):
            break
        v, f = st[ident], fl[ident]
        key = v * 2 + f if flagged else v
        if e >= best_e[key] or (flagged and f == 0 and e >= best_e[key + 1]):
            continue
        best_e[key] = e
        if first[key] < 0:
            first[key] = ident
        if stop[v]:
            break
        need = count + indptr[v + 1] - indptr[v] + 1
        if need > cap:
            cap = max(2 * cap, need)
            st, fl, mg, co = _grow(st, cap), _grow(fl, cap), _grow(mg, cap), _grow(co, cap)
            en, pa, vi = _grow(en, cap), _grow(pa, cap), _grow(vi, cap)
        for j in range(indptr[v], indptr[v + 1]):
            e2 = e + quanta[j]
            if e2 > budget:
                continue
            w = dst[j]
            f2 = (f | accepting[w % q_count]) if flagged else 0
            m2, c2 = m + margin[j], c + weight[j]
            if w == target and f2 == 1:
                if (m2, c2) < (sink_m, sink_cost):
                    sink_m, sink_cost, sink_label, sink_edge = m2, c2, ident, j
                continue
            if e2 < best_e[w * 2 + f2 if flagged else w]:
                st[count], fl[count], mg[count], co[count], en[count] = w, f2, m2, c2, e2
                pa[count], vi[count] = ident, j
                heapq.heappush(heap, (m2, c2, e2, np.int64(count)))
                count += 1
        cell = v // q_count
        if e > 0 and swap_ok[cell]:
            c2 = c + swap_w[cell]
            st[count], fl[count], mg[count], co[count], en[count] = v, f, m, c2, 0
            pa[count], vi[count] = ident, SWAP
            heapq.heappush(heap, (m, c2, np.int64(0), np.int64(count)))
            count += 1
    return (st[:count], fl[:count], mg[:count], co[:count], en[:count], pa[:count],
            vi[:count], first, sink_m, sink_cost, sink_label, sink_edge)


#: The margin bound of a search without one (whole quanta).
_NO_LIMIT = 2**62


class _Labels:
    """One run of :func:`_label_kernel` over a graph, and the steps to any of its labels."""

    def __init__(self, graph: InspectionGraph, budget: int, flagged: bool, source: int,
                 source_flag: int, source_cost: float, source_via: int, target: int = -1,
                 limit: tuple[int, float] = (_NO_LIMIT, np.inf),
                 stop: np.ndarray | None = None) -> None:
        q_count = graph.product.num_q
        swap_ok = ~np.isnan(graph.swap_s)
        swap_w = (np.where(swap_ok, graph.swap_s, 0.0) if graph.objective == "time"
                  else np.zeros(len(swap_ok)))
        accepting = np.asarray(graph.product.buchi.accepting, dtype=np.int64)
        margin = (np.zeros(len(graph.dst), dtype=np.int64) if graph.margin is None
                  else graph.margin)
        (self.state, self.flag, self.margin, self.cost, self.energy, self.parent, self.via,
         self.first, *sink) = _label_kernel(
            graph.indptr, graph.dst, graph.weight.astype(np.float64), graph.quanta, margin,
            swap_w, swap_ok, accepting, q_count, np.int64(budget), flagged, source,
            source_flag, float(source_cost), source_via, target, np.int64(limit[0]),
            float(limit[1]), np.zeros(graph.n, dtype=np.bool_) if stop is None else stop)
        self.sink = (int(sink[0]), float(sink[1]), int(sink[2]), int(sink[3]))

    def key(self, ident: int) -> tuple[int, float]:
        """Return label ``ident``'s (margin quanta, objective)."""
        return int(self.margin[ident]), float(self.cost[ident])

    def steps(self, ident: int) -> list[Step]:
        """Return the steps from the source to label ``ident``."""
        out = []
        while ident >= 0:
            out.append(Step(int(self.state[ident]), int(self.via[ident])))
            ident = int(self.parent[ident])
        return out[::-1]


def _cycle(graph: InspectionGraph, budget: int, landing: int, limit: tuple[int, float]
           ) -> tuple[tuple[int, float], list[Step]] | None:
    """Return the least cycle of sorties from a landing at state ``landing`` back to a landing
    there through an accepting state, as ((margin, objective), steps), or None below
    ``limit``."""
    acc = int(graph.product.buchi.accepting[landing % graph.product.num_q])
    labels = _Labels(graph, budget, True, landing, acc, graph.swap_weight(landing), SWAP,
                     target=landing, limit=limit)
    margin, cost, parent, edge = labels.sink
    if parent < 0 or (margin, cost) >= limit:
        return None
    return (margin, cost), [*labels.steps(parent), Step(landing, edge)]


def _cyclic_states(product: Product) -> np.ndarray:
    """Return a bool per automaton state: it lies on a cycle through an accepting state (a
    product cycle through (c, q) projects to such an automaton cycle; no other landing can
    start a repeated cycle of sorties)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    q_count = product.num_q
    edges = np.asarray(product.buchi.edges, dtype=np.int64).reshape(-1, 2)
    adj = csr_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(q_count,) * 2)
    _, comp = connected_components(adj, directed=True, connection="strong")
    accepting = np.asarray(product.buchi.accepting, dtype=bool)
    inner = comp[edges[:, 0]] == comp[edges[:, 1]]  # an edge within a component: a cycle
    live = np.zeros(q_count, dtype=bool)
    for c in np.unique(comp[edges[inner, 0]]):
        live[comp == c] = (accepting & (comp == c)).any()
    return live


def _cycle_limit(best: tuple[float, float], here: tuple[int, float], alpha: float
                 ) -> tuple[int, float]:
    """The (margin, objective) a cycle from a landing reached at ``here`` must stay below
    to make prefix + alpha * cycle beat ``best`` (lexicographic order scales by alpha)."""
    if alpha == 0:
        return _NO_LIMIT, np.inf
    return (int(np.ceil((best[0] - here[0]) / alpha - 1e-9)) if best[0] > here[0] else 0,
            (best[1] - here[1]) / alpha if best[0] == here[0] else np.inf)


def search_sorties(graph: InspectionGraph, budget: int, alpha: float = 1.0
                   ) -> SortieLasso | None:
    """Return the optimal lasso of sorties (see the module's docstring) within ``budget``
    quanta per sortie, or None when there is none: the least objective, or with margins
    (:func:`with_margin`) the least margin length and then the least objective."""
    product = graph.product
    landed = landed_loops(graph)
    labels = _Labels(graph, budget, False, product.initial, 0, 0.0, -2, stop=landed)
    stations = ~np.isnan(graph.swap_s)
    at_station = np.repeat(stations, product.num_q) & (labels.first >= 0)
    best = None  # ((margin, objective) of the lasso, label, cycle's pair, cycle)
    landings = []
    cyclic = _cyclic_states(product)
    for key in np.flatnonzero(at_station):
        first = int(labels.first[key])  # the cheapest: energy does not matter once landed
        here = labels.key(first)
        if cyclic[key % product.num_q]:
            landings.append((here, first))
        if landed[key] and (best is None or here < best[0]):
            best = (here, first, (0, 0.0), [])
    least_swap = (float(np.nanmin(graph.swap_s)) if graph.objective == "time" else 0.0)
    for here, ident in sorted(landings):
        if best is not None and (here[0], here[1] + alpha * least_swap) >= best[0]:
            break
        limit = (_NO_LIMIT, np.inf) if best is None else _cycle_limit(best[0], here, alpha)
        found = _cycle(graph, budget, int(labels.state[ident]), limit)
        if found is None:
            continue
        total = (here[0] + alpha * found[0][0], here[1] + alpha * found[0][1])
        if best is None or total < best[0]:
            best = (total, ident, found[0], found[1])
    if best is None:
        return None
    _, ident, (cycle_m, cycle_cost), cycle = best
    return SortieLasso(tuple(labels.steps(ident)), tuple(cycle), float(labels.cost[ident]),
                       cycle_cost, alpha, int(labels.margin[ident]) * MARGIN_QUANTUM,
                       cycle_m * MARGIN_QUANTUM)


def station_swaps(ws, grid) -> np.ndarray:
    """Return the swap time per cell of ``grid``: a station region's ``swap_time`` on the
    cells it holds at, the start's station (the one holding the start, else
    :data:`~ltlplan.energy.keys.HOME_SWAP_TIME`) at the start cell, NaN elsewhere."""
    from ltlplan.energy.keys import HOME_SWAP_TIME

    swaps = np.full(grid.num_cells, np.nan)
    for station in ws.stations:
        holds = np.array([station.region in s for s in grid.label_sets])[grid.label_ids]
        swaps[holds] = np.fmin(swaps[holds], station.swap_time)
    if np.isnan(swaps[grid.start]):
        swaps[grid.start] = HOME_SWAP_TIME
    return swaps


def graph_of(ws, product: Product, objective: str | None = None,
             quantum_wh: float | None = None) -> InspectionGraph:
    """Return the :class:`InspectionGraph` of a workspace's product: its actions, power,
    battery, stations and ``objective`` (default the workspace's)."""
    grid = product.grid
    names = {a.at for a in ws.actions}
    region_cells = {name: np.array([name in s for s in grid.label_sets])[grid.label_ids]
                    for name in names}
    return inspection_graph(product, ws.actions, region_cells, ws.vehicle.v_cruise, ws.power,
                            ws.battery, objective or ws.objective_kind,
                            swap_s=station_swaps(ws, grid), quantum_wh=quantum_wh)

"""The optimal lasso by compiled searches over the product, without building the product.

The search of :func:`ltlplan.synth.lasso.optimal_lasso` (one Dijkstra for the prefixes, the
zero-cost hover loop, one reversed multi-source Dijkstra for the cycle bounds, bounded
per-candidate cycle searches in order of their bound), but the successors of a product state
``cell * Q + q`` are generated on the fly from the grid's moves, the cell's label id and two
small tables: the distinct automaton successors of ``q`` under each label, and the distinct
predecessors. The costs are those of the CSR path; where several lassos tie, the one returned
may differ (it is a lasso of the product all the same).

Memory, for ``n = cells * Q`` states: 8 + 4 bytes per state for the prefix search (distances
float64, predecessors int32, int64 from 2^31 states on), as much again for the reversed search
when some candidate has no hover loop, and as much again for the cycle searches when one is
needed (their entries are reset through the list of states they touched, not per search);
the queues hold the search front only, and nothing is stored per edge (see
:func:`state_bytes`).

What keeps it exact and fast:

- The prefix search stops once it has settled an accepting state with a hover loop (every
  cheaper candidate is settled by then); the rest of the reachable product is only counted,
  by a flood fill, for the statistics. With such a loop known, the reversed search stops at
  the largest cycle budget any cheaper candidate has left.
- The reversed search runs over the states the prefix search reached: a cycle through a
  reachable state never leaves them.
- A cycle search is A* from the candidate back to itself, the reversed search's distance to
  the nearest candidate being its (consistent) heuristic; the initial state's cycle search,
  often needed for a recurrence (its initial state is accepting), is read off the complete
  prefix search, which is a search from it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ltlplan.geometry.compiled import JIT_OPTIONS
from ltlplan.spec.automaton import Automaton
from ltlplan.synth.lasso import Lasso, ScalarBackend
from ltlplan.synth.search import SearchStats, predecessor_path, search_lasso
from ltlplan.transys.grid import GridTS

__all__ = ["ImplicitBackend", "optimal_lasso_implicit", "product_edges", "state_bytes", "warm_up"]

_UNSEEN = -1  # predecessor of a state no search has reached
_FLOODED = -2  # predecessor of a state only the reachability count reached
_QUEUE_CAP = 4096  # initial entries of a queue (it grows by doubling)


# ================================================================ compiled kernels
#
# The searches run on preallocated queues and return 1 when one may overflow (checked before
# each expansion, with ``room`` free slots: at most moves x automaton successors are added);
# the Python driver then grows the queue and calls again, and the search resumes where it
# stopped. No array is reallocated inside a search loop: an array variable rebound in a loop
# made numba count references on every push (2.5x slower, measured on bench grid_320).
#
# Full searches use a bucket queue of width w = the least positive move weight (Dinitz): a
# state of bucket k = floor(d / w) cannot lower another of bucket k through a positive move,
# so the bucket's states are final once it is emptied, in whatever order they were expanded;
# zero-weight moves (a hover changing q) stay in the bucket, and a state improved after its
# expansion is pushed again (label correcting), so the distances are exactly Dijkstra's. The
# ring of buckets spans the largest move. Measured on bench grid_1000: 20% faster than a
# binary heap, whose sift-down dominated.

_DONE = 0
_GROW = 1


@njit(**JIT_OPTIONS)
def _cell_of(u, nq, nx, ny):
    """Return (cell, q, i, j, k) of state u (cell = (k * ny + j) * nx + i: k is the layer,
    0 on a plane grid), by unsigned division (cheaper than numba's signed floor division,
    which corrects the sign)."""
    c = np.int64(np.uint64(u) // np.uint64(nq))
    r = np.int64(np.uint64(c) // np.uint64(nx))
    k = np.int64(np.uint64(r) // np.uint64(ny))
    return c, u - c * nq, c - r * nx, r - k * ny, k


@njit(**JIT_OPTIONS)
def _inner(i, j, k, margin, nx, ny, nz, zmargin):
    """Return whether cell (i, j, k) is at least ``margin`` (the longest plane move) from
    every side and ``zmargin`` (the longest climb) from the lowest and highest layers: no
    move from it leaves the grid."""
    return (margin <= i < nx - margin and margin <= j < ny - margin
            and zmargin <= k < nz - zmargin)


@njit(**JIT_OPTIONS)
def _neighbour(c, i, j, k, m, sign, inner, nx, ny, nz, mdi, mdj, mdk, coffs):
    """Return the cell that move m leads to from cell c = (i, j, k) (that it comes from, for
    ``sign`` = -1), or -1 off the grid; an ``inner`` cell needs no test."""
    if inner:
        return c + sign * coffs[m]
    ii = i + sign * mdi[m]
    jj = j + sign * mdj[m]
    kk = k + sign * mdk[m]
    if ii < 0 or ii >= nx or jj < 0 or jj >= ny or kk < 0 or kk >= nz:
        return -1
    return (kk * ny + jj) * nx + ii


@njit(**JIT_OPTIONS)
def _forward_buckets(qk, qv, qs, st, width, hover_stop, nx, ny, nz, nq, labels, nl, fptr,
                     fdst, mdi, mdj, mdk, mw, coffs, margin, zmargin, room, dist, pred):
    """Dijkstra over the forward product into ``dist`` / ``pred`` from the queue's states.

    ``st`` = [bucket, live entries, found]: found is the least-distance state whose
    (q, label) row has ``hover_stop`` set, once its bucket is emptied the search stops there
    (-1 otherwise); every state cheaper than it is then final."""
    nb, cap = qk.shape
    k, live, found = st[0], st[1], st[2]
    while live > 0:
        r = k % nb
        while qs[r] > 0:
            if live + room > cap:
                st[0], st[1], st[2] = k, live, found
                return _GROW
            qs[r] -= 1
            live -= 1
            d = qk[r, qs[r]]
            u = qv[r, qs[r]]
            if d > dist[u]:
                continue
            c, q, i, j, kz = _cell_of(u, nq, nx, ny)
            row = q * nl + labels[c]
            if hover_stop[row] and (found < 0 or d < dist[found]):
                found = u
            inner = _inner(i, j, kz, margin, nx, ny, nz, zmargin)
            for m in range(mdi.shape[0]):
                base = _neighbour(c, i, j, kz, m, 1, inner, nx, ny, nz, mdi, mdj, mdk,
                                  coffs) * nq
                if base < 0:
                    continue
                nd = d + mw[m]
                for e in range(fptr[row], fptr[row + 1]):
                    v = base + fdst[e]
                    if nd < dist[v]:
                        dist[v] = nd
                        pred[v] = u
                        b = np.int64(nd / width) % nb
                        qk[b, qs[b]] = nd
                        qv[b, qs[b]] = v
                        qs[b] += 1
                        live += 1
        if found >= 0:
            break
        k += 1
    st[0], st[1], st[2] = k, live, found
    return _DONE


@njit(**JIT_OPTIONS)
def _reverse_buckets(qk, qv, qs, st, width, limit, nx, ny, nz, nq, labels, nl, bptr, bsrc,
                     mdi, mdj, mdk, mw, coffs, margin, zmargin, room, dist, pred):
    """Multi-source Dijkstra on the reversed product, over the states whose ``dist`` is
    not -inf on entry (the states the prefix search reached, see :func:`_fence`: a fence
    of -inf costs no second array read per relaxed edge): ``dist[s]`` is the cost from s
    to the nearest source, ``pred[s]`` the next state on that way (-1 at a source). States
    farther than ``limit`` are left unexpanded. ``st`` = [bucket, live entries]."""
    nb, cap = qk.shape
    k, live = st[0], st[1]
    while live > 0 and k * width <= limit:
        r = k % nb
        while qs[r] > 0:
            if live + room > cap:
                st[0], st[1] = k, live
                return _GROW
            qs[r] -= 1
            live -= 1
            d = qk[r, qs[r]]
            v = qv[r, qs[r]]
            if d > dist[v] or d > limit:
                continue
            c2, q2, i2, j2, k2 = _cell_of(v, nq, nx, ny)
            inner = _inner(i2, j2, k2, margin, nx, ny, nz, zmargin)
            for m in range(mdi.shape[0]):
                c = _neighbour(c2, i2, j2, k2, m, -1, inner, nx, ny, nz, mdi, mdj, mdk, coffs)
                if c < 0:
                    continue
                row = q2 * nl + labels[c]
                nd = d + mw[m]
                for e in range(bptr[row], bptr[row + 1]):
                    u = c * nq + bsrc[e]
                    if nd < dist[u]:
                        dist[u] = nd
                        pred[u] = v
                        b = np.int64(nd / width) % nb
                        qk[b, qs[b]] = nd
                        qv[b, qs[b]] = u
                        qs[b] += 1
                        live += 1
        k += 1
    st[0], st[1] = k, live
    return _DONE


@njit(**JIT_OPTIONS)
def _fence(pdist, ppred, out):
    """Set ``out`` to inf where the prefix search reached a state (finite ``pdist`` or
    flooded ``ppred``), to -inf elsewhere."""
    for s in range(out.shape[0]):
        out[s] = math.inf if pdist[s] < math.inf or ppred[s] == _FLOODED else -math.inf


@njit(**JIT_OPTIONS)
def _unfence(out):
    """Turn the fence's -inf back into inf (unreached: no way to a source)."""
    for s in range(out.shape[0]):
        if out[s] == -math.inf:
            out[s] = math.inf


@njit(**JIT_OPTIONS)
def _flood(stack, st, nx, ny, nz, nq, labels, nl, fptr, fdst, mdi, mdj, mdk, coffs, margin,
           zmargin, room, dist, pred):
    """Mark (pred = -2) every state reachable from the stack's that no search reached.
    ``st`` = [stack size]."""
    size = st[0]
    cap = stack.shape[0]
    while size > 0:
        if size + room > cap:
            st[0] = size
            return _GROW
        size -= 1
        u = stack[size]
        c, q, i, j, kz = _cell_of(u, nq, nx, ny)
        row = q * nl + labels[c]
        inner = _inner(i, j, kz, margin, nx, ny, nz, zmargin)
        for m in range(mdi.shape[0]):
            base = _neighbour(c, i, j, kz, m, 1, inner, nx, ny, nz, mdi, mdj, mdk,
                              coffs) * nq
            if base < 0:
                continue
            for e in range(fptr[row], fptr[row + 1]):
                v = base + fdst[e]
                if pred[v] == _UNSEEN and not dist[v] < math.inf:
                    pred[v] = _FLOODED
                    stack[size] = v
                    size += 1
    st[0] = size
    return _DONE


@njit(**JIT_OPTIONS)
def _count(dist, pred, nq, accepting):
    """Return (reached states, reached accepting states): finite distance or flooded."""
    reached = 0
    acc = 0
    for s in range(dist.shape[0]):
        if dist[s] < math.inf or pred[s] == _FLOODED:
            reached += 1
            if accepting[s % nq]:
                acc += 1
    return reached, acc


@njit(**JIT_OPTIONS)
def _closing_bounds(cands, nx, ny, nz, nq, labels, nl, fptr, fdst, mdi, mdj, mdk, mw, coffs,
                    back):
    """Per candidate: min over its moves out of weight + ``back`` (the reversed search's
    distances), and the state that attains it (-1 for none)."""
    bounds = np.full(cands.shape[0], np.inf)
    via = np.full(cands.shape[0], -1, dtype=np.int64)
    for k in range(cands.shape[0]):
        u = cands[k]
        c, q, i, j, kz = _cell_of(u, nq, nx, ny)
        row = q * nl + labels[c]
        for e in range(fptr[row], fptr[row + 1]):
            for m in range(mdi.shape[0]):
                c2 = _neighbour(c, i, j, kz, m, 1, False, nx, ny, nz, mdi, mdj, mdk, coffs)
                if c2 < 0:
                    continue
                v = c2 * nq + fdst[e]
                val = mw[m] + back[v]
                if via[k] < 0 or val < bounds[k]:
                    bounds[k] = val
                    via[k] = v
    return bounds, via


@njit(**JIT_OPTIONS)
def _heap_push(keys, vals, size, key, val):
    """Push (key, val) on the binary heap ``keys[:size]`` (room is the caller's); return
    the new size."""
    i = size
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        vals[i] = vals[parent]
        i = parent
    keys[i] = key
    vals[i] = val
    return size + 1


@njit(**JIT_OPTIONS)
def _heap_pop(keys, vals, size):
    """Remove the least key; return it, its value and the new size."""
    key, val = keys[0], vals[0]
    size -= 1
    if size > 0:
        k, v = keys[size], vals[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and keys[c + 1] < keys[c]:
                c += 1
            if keys[c] >= k:
                break
            keys[i] = keys[c]
            vals[i] = vals[c]
            i = c
        keys[i] = k
        vals[i] = v
    return key, val, size


@njit(**JIT_OPTIONS)
def _cycle_astar(keys, vals, touched, sti, stf, a, limit, back, hcap, nx, ny, nz, nq, labels,
                 nl, fptr, fdst, mdi, mdj, mdk, mw, coffs, room, dist, pred):
    """The cheapest cycle through ``a``, by A* from a back to a into ``dist`` / ``pred``
    (inf / -1 on entry), with the heuristic min(back, hcap): ``back`` is the reversed
    search's distance to the nearest candidate, a lower bound on the way to a, exact up to
    ``hcap`` (consistent, so A* settles states in order and stops exactly). Ways costing more
    than ``limit`` are not followed. ``sti`` = [heap size, touched, closing state or -1],
    ``stf`` = [closing cost or inf]; ``touched[:sti[1]]`` lists the states to reset."""
    size, nt, last = sti[0], sti[1], sti[2]
    best = stf[0]
    while size > 0:
        if size + room > keys.shape[0] or nt + room > touched.shape[0]:
            sti[0], sti[1], sti[2] = size, nt, last
            stf[0] = best
            return _GROW
        f, u, size = _heap_pop(keys, vals, size)
        g = dist[u]
        if f > g + min(back[u], hcap):
            continue
        if f >= best or f > limit:
            break
        c, q, i, j, kz = _cell_of(u, nq, nx, ny)
        row = q * nl + labels[c]
        for m in range(mdi.shape[0]):
            base = _neighbour(c, i, j, kz, m, 1, False, nx, ny, nz, mdi, mdj, mdk,
                              coffs) * nq
            if base < 0:
                continue
            nd = g + mw[m]
            for e in range(fptr[row], fptr[row + 1]):
                v = base + fdst[e]
                if v == a:
                    if nd < best:
                        best = nd
                        last = u
                elif nd < dist[v]:
                    fv = nd + min(back[v], hcap)
                    if not fv <= limit or fv >= best:
                        continue
                    if not dist[v] < math.inf:
                        touched[nt] = v
                        nt += 1
                    dist[v] = nd
                    pred[v] = u
                    size = _heap_push(keys, vals, size, fv, v)
    sti[0], sti[1], sti[2] = 0, nt, last
    stf[0] = best
    return _DONE


@njit(**JIT_OPTIONS)
def _moves_per_label(labels, nl, nx, ny, nz, mdi, mdj, mdk, coffs):
    """Return, per label id, the number of (cell, move) pairs that stay inside the grid."""
    out = np.zeros(nl, dtype=np.int64)
    for c in range(labels.shape[0]):
        r = c // nx
        for m in range(mdi.shape[0]):
            if _neighbour(c, c - r * nx, r % ny, r // ny, m, 1, False, nx, ny, nz, mdi, mdj,
                          mdk, coffs) >= 0:
                out[labels[c]] += 1
    return out


# ================================================================ Python side


class _Tables:
    """The search's inputs as arrays: the grid's moves, labels and the automaton's tables.

    ``fptr`` / ``fdst``: CSR over rows ``q * L + label`` of the distinct q' that an enabled
    edge q -> q' reaches; ``bptr`` / ``bsrc`` likewise of the distinct q with an enabled edge
    q -> q', over rows ``q' * L + label`` (the label of the cell the move leaves).
    """

    def __init__(self, grid: GridTS, automaton: Automaton, enabled_by_label: np.ndarray):
        nq, nl = automaton.num_states, len(grid.label_sets)
        self.nx, self.ny, self.nq, self.nl = grid.nx, grid.ny, nq, nl
        self.nz = grid.nz
        self.labels = np.ascontiguousarray(grid.label_ids, dtype=np.int32)
        self.mdi = np.array([di for di, _, _ in grid.moves], dtype=np.int64)
        self.mdj = np.array([dj for _, dj, _ in grid.moves], dtype=np.int64)
        self.mdk = np.asarray(grid.move_dk or [0] * len(grid.moves), dtype=np.int64)
        self.mw = np.array([w for _, _, w in grid.moves], dtype=np.float64)
        self.coffs = (self.mdk * grid.ny + self.mdj) * grid.nx + self.mdi
        self.margin = int(np.abs(np.concatenate([self.mdi, self.mdj, [0]])).max())
        self.zmargin = int(np.abs(np.concatenate([self.mdk, [0]])).max())
        positive = self.mw[self.mw > 0]
        self.width = float(positive.min()) if len(positive) else 1.0
        self.nb = math.ceil(float(self.mw.max(initial=0.0)) / self.width) + 3
        fwd: list[list[int]] = [[] for _ in range(nq * nl)]
        bwd: list[list[int]] = [[] for _ in range(nq * nl)]
        for k, (src, dst) in enumerate(automaton.edges):
            for lab in np.flatnonzero(enabled_by_label[k]):
                if dst not in fwd[src * nl + lab]:
                    fwd[src * nl + lab].append(dst)
                if src not in bwd[dst * nl + lab]:
                    bwd[dst * nl + lab].append(src)
        self.fptr, self.fdst = _csr(fwd)
        self.bptr, self.bsrc = _csr(bwd)
        self.room = len(grid.moves) * max(1, max(map(len, fwd + bwd), default=1))
        self.accepting = np.asarray(automaton.accepting, dtype=np.bool_)
        hover = bool(grid.moves) and grid.moves[0] == (0, 0, 0.0)
        # a hover loop closes (c, q) at no cost when q -> q is enabled by c's label
        self.hover_stop = np.array(
            [hover and self.accepting[q] and q in fwd[q * nl + lab]
             for q in range(nq) for lab in range(nl)], dtype=np.bool_)

    @property
    def forward(self) -> tuple:
        return (self.nx, self.ny, self.nz, self.nq, self.labels, self.nl, self.fptr,
                self.fdst, self.mdi, self.mdj, self.mdk)


def _csr(rows: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    ptr = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum([len(r) for r in rows], out=ptr[1:])
    flat = np.array([x for r in rows for x in r], dtype=np.int64)
    return ptr, flat


def _enabled(grid: GridTS, automaton: Automaton, enabled_by_label) -> np.ndarray:
    table = (automaton.enabled(grid.label_sets)
             if enabled_by_label is None else np.asarray(enabled_by_label, dtype=bool))
    if table.shape != (len(automaton.edges), len(grid.label_sets)):
        raise ValueError(f"enabled_by_label must be (edges, label sets) = "
                         f"{(len(automaton.edges), len(grid.label_sets))}, got {table.shape}")
    return table


def _index_dtype(n: int):
    return np.int32 if n < 2**31 - 1 else np.int64


def _grown(a: np.ndarray) -> np.ndarray:
    """Return ``a`` with its last axis twice as long, the old entries first."""
    out = np.empty(a.shape[:-1] + (2 * a.shape[-1],), dtype=a.dtype)
    out[..., :a.shape[-1]] = a
    return out


# ---------------------------------------------------------------- drivers of the kernels


def _buckets(t: _Tables, sources: np.ndarray, dist: np.ndarray) -> list[np.ndarray]:
    """Return a bucket queue [keys, states, sizes] holding ``sources`` at distance 0."""
    cap = max(_QUEUE_CAP, 2 * (len(sources) + t.room))
    queue = [np.empty((t.nb, cap)), np.empty((t.nb, cap), dtype=np.int64),
             np.zeros(t.nb, dtype=np.int64)]
    queue[0][0, :len(sources)] = 0.0
    queue[1][0, :len(sources)] = sources
    queue[2][0] = len(sources)
    dist[sources] = 0.0
    return queue


def _prefix(t: _Tables, init: int, dist: np.ndarray, pred: np.ndarray):
    """Run the prefix search; return (the hover state it stopped at or -1, the states left
    in its queue)."""
    queue = _buckets(t, np.array([init]), dist)
    st = np.array([0, 1, -1], dtype=np.int64)
    while _forward_buckets(*queue, st, t.width, t.hover_stop, *t.forward, t.mw, t.coffs,
                           t.margin, t.zmargin, t.room, dist, pred) == _GROW:
        queue[0], queue[1] = _grown(queue[0]), _grown(queue[1])
    front = np.concatenate([queue[1][b, :queue[2][b]] for b in range(t.nb)])
    return int(st[2]), front


def _flood_from(t: _Tables, front: np.ndarray, dist: np.ndarray, pred: np.ndarray) -> None:
    stack = np.empty(max(_QUEUE_CAP, 2 * (len(front) + t.room)), dtype=np.int64)
    stack[:len(front)] = front
    st = np.array([len(front)], dtype=np.int64)
    while _flood(stack, st, *t.forward, t.coffs, t.margin, t.zmargin, t.room, dist,
                 pred) == _GROW:
        stack = _grown(stack)


def _reverse(t: _Tables, sources: np.ndarray, limit: float, pdist: np.ndarray,
             ppred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the reversed search's (distances, next states) from ``sources``."""
    n = pdist.shape[0]
    back = np.empty(n)
    _fence(pdist, ppred, back)
    back_pred = np.full(n, _UNSEEN, dtype=ppred.dtype)
    queue = _buckets(t, sources, back)
    st = np.array([0, len(sources)], dtype=np.int64)
    while _reverse_buckets(*queue, st, t.width, limit, t.nx, t.ny, t.nz, t.nq, t.labels,
                           t.nl, t.bptr, t.bsrc, t.mdi, t.mdj, t.mdk, t.mw, t.coffs, t.margin,
                           t.zmargin, t.room, back, back_pred) == _GROW:
        queue[0], queue[1] = _grown(queue[0]), _grown(queue[1])
    _unfence(back)
    return back, back_pred


def _one_cycle(t: _Tables, a: int, budget: float, back: np.ndarray, hcap: float,
               cdist: np.ndarray, cpred: np.ndarray):
    """The cheapest cycle through ``a`` within ``budget`` as (states, cost), or None; leaves
    ``cdist`` / ``cpred`` as it found them (inf / -1)."""
    cap = max(_QUEUE_CAP, 2 * t.room)
    keys, vals = np.empty(cap), np.empty(cap, dtype=np.int64)
    touched = np.empty(cap, dtype=np.int64)
    keys[0], vals[0], touched[0], cdist[a] = 0.0, a, a, 0.0
    sti = np.array([1, 1, -1], dtype=np.int64)
    stf = np.array([np.inf])
    try:
        while _cycle_astar(keys, vals, touched, sti, stf, a, budget, back, hcap, *t.forward,
                           t.mw, t.coffs, t.room, cdist, cpred) == _GROW:
            if sti[0] + t.room > len(keys):
                keys, vals = _grown(keys), _grown(vals)
            if sti[1] + t.room > len(touched):
                touched = _grown(touched)
        if sti[2] < 0:
            return None
        return predecessor_path(cpred, a, int(sti[2])), float(stf[0])
    finally:
        cdist[touched[:sti[1]]] = np.inf
        cpred[touched[:sti[1]]] = _UNSEEN


# ---------------------------------------------------------------- public functions


def product_edges(grid: GridTS, automaton: Automaton, enabled_by_label=None) -> int:
    """Return the number of edges the CSR product (:func:`~ltlplan.transys.product.build_product`)
    would store: per automaton edge, one per move out of each cell whose label enables it.

    Two cells of G !obs: each has its hover and the move to the other.

    >>> from ltlplan.spec.automaton import buchi
    >>> from ltlplan.transys.grid import build_grid
    >>> from ltlplan.workspace import workspace_from_dict
    >>> product_edges(build_grid(workspace_from_dict({"bounds": {"x": [0, 2], "y": [0, 1]},
    ...     "start": {"x": 0.5, "y": 0.5}, "grid": {"resolution": 1, "connectivity": 4}})),
    ...     buchi("G !obs"))
    4
    """
    table = _enabled(grid, automaton, enabled_by_label)
    t = _Tables(grid, automaton, table)
    per_label = _moves_per_label(t.labels, t.nl, t.nx, t.ny, t.nz, t.mdi, t.mdj, t.mdk,
                                 t.coffs)
    return int((table.sum(axis=0).astype(np.int64) * per_label).sum())


def state_bytes(num_q: int, cells: int) -> int:
    """Return the most the search holds per product state, in bytes: three searches'
    float64 distances and int32 (int64 from 2^31 states on) predecessors; the queues and
    touched lists hold the search front only.

    >>> state_bytes(4, 10**6)
    36
    """
    return 3 * (8 + np.dtype(_index_dtype(num_q * cells)).itemsize)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel of the search, on a 3 x 3 grid, so
    that a later search pays for neither; returns nothing.

    >>> warm_up()
    """
    grid = GridTS(3, 3, 0.0, 0.0, 1.0, np.zeros(9, dtype=np.int32), (frozenset(),),
                  ((0, 0, 0.0), (1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0)), 0,
                  False)
    automaton = Automaton(1, 0, (True,), (), ((0, 0),), ((),))
    t = _Tables(grid, automaton, np.ones((1, 1), dtype=bool))
    dist, pred = np.full(9, np.inf), np.full(9, _UNSEEN, dtype=np.int32)
    _, front = _prefix(t, 0, dist, pred)
    _flood_from(t, front, dist, pred)
    _count(dist, pred, t.nq, t.accepting)
    back, _ = _reverse(t, np.array([4]), math.inf, dist, pred)
    _closing_bounds(np.array([4]), *t.forward, t.mw, t.coffs, back)
    _one_cycle(t, 4, math.inf, back, math.inf, np.full(9, np.inf),
               np.full(9, _UNSEEN, dtype=np.int32))
    _moves_per_label(t.labels, t.nl, t.nx, t.ny, t.nz, t.mdi, t.mdj, t.mdk, t.coffs)


class ImplicitBackend(ScalarBackend):
    """The lasso search's searches as the compiled kernels over the implicit product (see the
    module's docstring): the prefix search stops at the first hover loop, the reversed search
    at the largest budget a cheaper candidate has left, cycle searches are A*."""

    name = "implicit"

    def __init__(self, grid: GridTS, automaton: Automaton, enabled_by_label=None) -> None:
        self.t = _Tables(grid, automaton, _enabled(grid, automaton, enabled_by_label))
        self.n = grid.num_cells * self.t.nq
        self.initial = grid.start * self.t.nq + automaton.initial
        self._hover = -1
        self._radius = math.inf
        self._cycle_arrays: tuple[np.ndarray, np.ndarray] | None = None
        self._front: np.ndarray | None = None  # the prefix queue a deferred flood starts from

    @classmethod
    def of(cls, grid: GridTS, automaton: Automaton, product=None) -> ImplicitBackend:
        return cls(grid, automaton)  # a CSR product, if built, is not read

    def search_prefix(self) -> tuple[int, int]:
        t = self.t
        self.dist = np.full(self.n, np.inf)
        self.pred = np.full(self.n, _UNSEEN, dtype=_index_dtype(self.n))
        self._hover, front = _prefix(t, self.initial, self.dist, self.pred)
        self._front = None
        if self._hover >= 0 and t.nz > 1:
            # a grid of layers: the flood (a third of the search at 10^7 voxels) only when a
            # reversed search needs its fence; the statistics count what the prefix reached
            self._front = front
        elif self._hover >= 0:
            _flood_from(t, front, self.dist, self.pred)
        del front
        reached, reached_accepting = _count(self.dist, self.pred, t.nq, t.accepting)
        return int(reached), int(reached_accepting)

    def hover(self) -> int | None:
        return None if self._hover < 0 else int(self._hover)

    def candidates(self, below: float | None) -> np.ndarray:
        """The accepting states below ``below`` by distance (ties by state number, as the CSR
        backend orders them)."""
        below = math.inf if below is None else below
        t, dist = self.t, self.dist
        cols = [np.flatnonzero(dist[q::t.nq] < below) * t.nq + q
                for q in np.flatnonzero(t.accepting)]
        cands = np.sort(np.concatenate(cols)) if cols else np.zeros(0, dtype=np.int64)
        return cands[np.argsort(dist[cands], kind="stable")]

    def closing_bounds(self, candidates: np.ndarray, best: float | None, alpha: float):
        """The reversed search goes no farther than the largest budget any candidate has
        left (the radius, also the cap of the cycle searches' heuristic)."""
        if self._front is not None:
            _flood_from(self.t, self._front, self.dist, self.pred)
            self._front = None
        if best is not None and alpha > 0:
            self._radius = float(np.max((best - self.dist[candidates]) / alpha))
        self._back, back_pred = _reverse(self.t, candidates, self._radius, self.dist,
                                         self.pred)
        bounds, via = _closing_bounds(candidates, *self.t.forward, self.t.mw, self.t.coffs,
                                     self._back)
        return bounds, via, back_pred

    def cycle(self, a: int, budget: float) -> tuple[list[int], float] | None:
        """With a recurrence formula the initial state is often accepting and often on no
        cycle, which only a search of everything reachable shows: the prefix search is that
        search when it ran to the end (no hover loop stopped it)."""
        if a == self.initial and self._hover < 0:
            return _cycle_through_init(self.t, a, self.dist, self.pred, budget)
        if self._cycle_arrays is None:  # 12 bytes a state: only when a search needs them
            self._cycle_arrays = (np.full(self.n, np.inf),
                                  np.full(self.n, _UNSEEN, dtype=self.pred.dtype))
        return _one_cycle(self.t, a, budget, self._back, self._radius, *self._cycle_arrays)


def optimal_lasso_implicit(grid: GridTS, automaton: Automaton, alpha: float = 1.0,
                           enabled_by_label=None) -> tuple[Lasso | None, SearchStats]:
    """Return the accepting lasso of least ``prefix + alpha * suffix`` cost, or None, with
    the search's statistics: what :func:`~ltlplan.synth.lasso.optimal_lasso` returns on
    ``build_product(grid, automaton)``, at the same cost, without building the product
    (:func:`~ltlplan.synth.search.search_lasso` by the ``"implicit"`` backend).

    ``enabled_by_label`` (automaton edges x label sets, bool) defaults to
    ``automaton.enabled(grid.label_sets)``, as the CSR product reads it;
    the product edge (c, q) -> (c', q') exists when
    c -> c' is a grid move and some edge q -> q' is enabled by the label of c. States are
    ``cell * Q + q`` as in the CSR product.

    >>> from ltlplan.spec.automaton import buchi
    >>> from ltlplan.transys.grid import build_grid
    >>> from ltlplan.workspace import workspace_from_dict
    >>> square = {"bounds": {"x": [0, 3], "y": [0, 3]}, "start": {"x": 0.5, "y": 0.5},
    ...     "grid": {"resolution": 1, "connectivity": 8},
    ...     "regions": [{"name": "a", "rect": {"min": [2, 2], "max": [3, 3]}}]}
    >>> lasso, stats = optimal_lasso_implicit(build_grid(workspace_from_dict(square)),
    ...                                       buchi("F a"))
    >>> round(lasso.prefix_cost ** 2, 9), lasso.suffix_cost, stats.cycle_searches
    (8.0, 0.0, 0)
    """
    return search_lasso(ImplicitBackend(grid, automaton, enabled_by_label), alpha)


def _cycle_through_init(t: _Tables, init: int, dist: np.ndarray, pred: np.ndarray,
                        budget: float):
    """The cheapest cycle through the initial state within ``budget``, as (states, cost) or
    None, read off the complete prefix search (a search from the initial state)."""
    c0, q0 = divmod(init, t.nq)
    i0, r0 = c0 % t.nx, c0 // t.nx
    j0, k0 = r0 % t.ny, r0 // t.ny
    best = None
    for di, dj, dk, w in zip(t.mdi.tolist(), t.mdj.tolist(), t.mdk.tolist(), t.mw.tolist()):
        i, j, k = i0 - di, j0 - dj, k0 - dk
        if not (0 <= i < t.nx and 0 <= j < t.ny and 0 <= k < t.nz):
            continue
        c = (k * t.ny + j) * t.nx + i
        row = q0 * t.nl + int(t.labels[c])
        for q in t.bsrc[t.bptr[row]:t.bptr[row + 1]].tolist():
            p = c * t.nq + q
            if dist[p] <= budget and (best is None or dist[p] + w < best[0]):
                best = (float(dist[p] + w), p)
    if best is None:
        return None
    return predecessor_path(pred, init, best[1]), best[0]

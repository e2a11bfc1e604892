"""The allocation search of a team (issue 24) on a cost model: which vehicle does which task,
minimising the makespan (the latest vehicle's time), ties to the total time.

The model: vehicle ``k`` flies at ``speeds[k]``, ``start_to[k, j]`` metres from its start to
where task ``j`` is entered; ``exit_to[i, j]`` metres lead from where task ``i`` is left to
where ``j`` is entered, and task ``j`` takes ``inner[j]`` metres plus ``hold[j]`` seconds in
between (the caller measures the metres round the obstacles). A vehicle's time for an ordered
set of tasks is its legs and the tasks' own flights; the best order of a set is exact (Held-Karp dynamic programming over
subsets, up to :data:`DP_LIMIT` tasks, else cheapest insertion). The assignment is improved by
min-max local search (moves and swaps off the latest vehicle), so the work grows linearly in
the vehicles for a fixed number of tasks per vehicle. :func:`lower_bound` bounds every
allocation of the model from below.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["DP_LIMIT", "Model", "enumerate_allocations", "local_search", "lower_bound",
           "rank_allocations"]

#: Sets of at most this many tasks are ordered exactly (2^n n^2 steps).
DP_LIMIT = 10


@dataclass
class Model:
    """The allocation model (see the module's docstring); ``route`` is cached per
    (vehicle, task set)."""

    start_to: np.ndarray  # (K, T) metres
    speeds: np.ndarray  # (K,)
    exit_to: np.ndarray  # (T, T) metres
    inner: np.ndarray  # (T,) metres
    hold: np.ndarray  # (T,) seconds
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.start_to.shape

    def route(self, k: int, tasks: frozenset[int]) -> tuple[float, tuple[int, ...]]:
        """Return vehicle ``k``'s time (s) for ``tasks`` in their best order, and the order.

        >>> m = Model(np.array([[1., 3]]), np.ones(1), np.array([[3., 1], [1, 3]]),
        ...           np.ones(2), np.zeros(2))
        >>> m.route(0, frozenset({0, 1}))
        (4.0, (0, 1))
        """
        key = (k, tasks)
        if key not in self._cache:
            self._cache[key] = (_held_karp if len(tasks) <= DP_LIMIT else _insertion)(
                self, k, sorted(tasks))
        return self._cache[key]

    def times(self, assignment: Sequence[frozenset[int]]) -> list[float]:
        return [self.route(k, s)[0] for k, s in enumerate(assignment)]


def _legs(m: Model, k: int, tasks: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seconds from the start to each task, between tasks (exit -> entry), and within each."""
    v = float(m.speeds[k])
    first = m.start_to[k, tasks] / v
    between = m.exit_to[np.ix_(tasks, tasks)] / v
    own = m.inner[tasks] / v + m.hold[tasks]
    return first, between, own


def _held_karp(m: Model, k: int, tasks: list[int]) -> tuple[float, tuple[int, ...]]:
    """The exact best order of ``tasks`` (open path from the start)."""
    n = len(tasks)
    if n == 0:
        return 0.0, ()
    first, between, own = _legs(m, k, tasks)
    full = 1 << n
    best = np.full((full, n), np.inf)
    back = np.full((full, n), -1, dtype=np.int64)
    for i in range(n):
        best[1 << i, i] = first[i] + own[i]
    for mask in range(1, full):
        for last in range(n):
            here = best[mask, last]
            if not math.isfinite(here):
                continue
            for nxt in range(n):
                if mask >> nxt & 1:
                    continue
                cost = here + between[last, nxt] + own[nxt]
                up = mask | 1 << nxt
                if cost < best[up, nxt]:
                    best[up, nxt], back[up, nxt] = cost, last
    last, mask = int(np.argmin(best[full - 1])), full - 1
    total, order = float(best[mask, last]), []
    while last >= 0:
        order.append(tasks[last])
        last, mask = int(back[mask, last]), mask & ~(1 << last)
    return total, tuple(reversed(order))


def _insertion(m: Model, k: int, tasks: list[int]) -> tuple[float, tuple[int, ...]]:
    """Cheapest insertion: a good order of a set too big for :func:`_held_karp`."""
    first, between, own = _legs(m, k, tasks)
    order: list[int] = []
    left = list(range(len(tasks)))

    def cost(seq: list[int]) -> float:
        if not seq:
            return 0.0
        return float(first[seq[0]] + own[seq].sum()
                     + sum(between[a, b] for a, b in itertools.pairwise(seq)))

    while left:
        _, i, at = min((cost(order[:p] + [i] + order[p:]), i, p)
                           for i in left for p in range(len(order) + 1))
        order.insert(at, i)
        left.remove(i)
    return cost(order), tuple(tasks[i] for i in order)


def _key(times: list[float]) -> tuple[float, float]:
    return (max(times, default=0.0), sum(times))


def _leximax(times: list[float]) -> tuple[tuple[float, ...], float]:
    """The search's key: the times from the latest down, then their sum. It orders as the
    makespan does, and among equal makespans it prefers a lighter second latest vehicle,
    so that the search leaves a plateau where two vehicles tie for the latest."""
    return tuple(round(t, 9) for t in sorted(times, reverse=True)), sum(times)


def _greedy(m: Model) -> list[set[int]]:
    """Each task, farthest-first, to the vehicle whose makespan it raises least."""
    k_count, t_count = m.shape
    sets: list[set[int]] = [set() for _ in range(k_count)]
    reach = np.array([[m.route(k, frozenset({j}))[0] for j in range(t_count)]
                      for k in range(k_count)])
    for j in np.argsort(-reach.min(axis=0), kind="stable"):
        def after(k: int, j: int = int(j)) -> tuple[float, float]:
            trial = [frozenset(s | {j}) if i == k else frozenset(s) for i, s in enumerate(sets)]
            return _key(m.times(trial))
        sets[min(range(k_count), key=after)].add(int(j))
    return sets


def local_search(m: Model, rounds: int = 200, seen: dict | None = None
                 ) -> tuple[list[frozenset[int]], float, float]:
    """Return an allocation of the model (a task set per vehicle), its makespan and total:
    greedy, then the best move or swap between any two vehicles while the key of
    :func:`_leximax` falls. ``seen`` collects every allocation visited (a tuple of sets)
    with its (makespan, total): the runners-up a caller may try."""
    sets = [frozenset(s) for s in _greedy(m)]
    key = _leximax(m.times(sets))
    if seen is not None:
        seen[tuple(sets)] = _key(m.times(sets))
    for _ in range(rounds):
        best = None
        for worst, other in itertools.permutations(range(len(sets)), 2):
            best = _best_exchange(m, sets, worst, other, key, best, seen)
        if best is None:
            break
        key, sets = best
    makespan, total = _key(m.times(sets))
    return sets, makespan, total


def _best_exchange(m: Model, sets: list[frozenset[int]], worst: int, other: int, key,
                   best, seen: dict | None = None):
    """The best of ``best`` and every move of a task from ``worst`` to ``other`` or swap
    between them whose key is below ``key``."""
    for j in sorted(sets[worst]):
        moves = [(sets[worst] - {j}, sets[other] | {j})]
        moves += [(sets[worst] - {j} | {i}, sets[other] - {i} | {j}) for i in sets[other]]
        for a, b in moves:
            trial = list(sets)
            trial[worst], trial[other] = frozenset(a), frozenset(b)
            times = m.times(trial)
            trial_key = _leximax(times)
            if seen is not None:
                seen[tuple(trial)] = _key(times)
            if trial_key < key and (best is None or trial_key < best[0]):
                best = (trial_key, trial)
    return best


def lower_bound(m: Model) -> float:
    """Return a makespan no allocation of the model beats: the largest single task's best
    vehicle time, and the tasks' cheapest entries shared evenly by the vehicles.

    >>> m = Model(np.array([[1., 3], [1, 3]]), np.ones(2), np.array([[3., 1], [1, 3]]),
    ...           np.ones(2), np.zeros(2))
    >>> lower_bound(m)
    4.0
    """
    k_count, t_count = m.shape
    if t_count == 0:
        return 0.0
    fastest = float(m.speeds.max())
    alone = max(min(m.route(k, frozenset({j}))[0] for k in range(k_count))
                for j in range(t_count))
    work = 0.0
    for j in range(t_count):
        others = np.delete(m.exit_to[:, j], j)  # a task is not entered from its own exit
        d = min(float(m.start_to[:, j].min()), float(others.min(initial=np.inf)))
        work += (d + m.inner[j]) / fastest + m.hold[j]
    return max(alone, work / k_count)


def rank_allocations(k_count: int, t_count: int,
                     cost: Callable[[int, frozenset[int]], tuple[float, ...]]
                     ) -> list[tuple[tuple[float, ...], tuple[int, ...]]]:
    """Return every one of the ``k_count ** t_count`` assignments (a vehicle per task) with
    its key, best first: the given-up weight, the makespan, then the total time, from
    ``cost(k, tasks) -> (given_up_weight, seconds)`` (cached by the caller).

    >>> rank_allocations(2, 1, lambda k, s: (0.0, len(s) * (1.0 + k)))
    [((0.0, 1.0, 1.0), (0,)), ((0.0, 2.0, 2.0), (1,))]
    """
    out = []
    for assign in itertools.product(range(k_count), repeat=t_count):
        parts = [cost(k, frozenset(j for j, a in enumerate(assign) if a == k))
                 for k in range(k_count)]
        key = (sum(p[0] for p in parts), max(p[1] for p in parts), sum(p[1] for p in parts))
        out.append((key, assign))
    return sorted(out)


def enumerate_allocations(k_count: int, t_count: int,
                          cost: Callable[[int, frozenset[int]], tuple[float, ...]]
                          ) -> tuple[tuple[int, ...], tuple[float, ...]]:
    """Return the assignment (a vehicle per task) minimising the key of all ``k_count **
    t_count`` assignments (:func:`rank_allocations`), and the key.

    >>> enumerate_allocations(2, 2, lambda k, s: (0.0, float(len(s))))
    ((0, 1), (0.0, 1.0, 2.0))
    """
    key, assign = rank_allocations(k_count, t_count, cost)[0]
    return assign, key

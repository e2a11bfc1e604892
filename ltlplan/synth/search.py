"""The lasso search, once, over interchangeable backends.

The search: one search from the initial state gives every prefix; the reachable accepting
states are the candidates; a zero-cost hover loop closes a lasso at once (no cycle is
cheaper), and only the candidates whose prefix beats it stay. One reversed search from all
the remaining candidates at once gives each a lower bound on its cycle (its cheapest move out
plus the way back to the nearest candidate), exact when that nearest candidate is itself.
The candidates are settled in order of ``prefix + alpha * bound``, and only an inexact one
needs its own cycle search, bounded by what could still beat the best lasso so far.

A backend (:class:`Backend`) supplies only what differs: how it runs those searches, and its
cost type, through a :class:`Costs` algebra (a float, or a (margin, cost) pair). The backends,
by name, as cvxpy names its solvers (:data:`BACKENDS`; a backend's module is imported only
when asked for, so that no caller pays for numba unless it uses it):

- ``"csr"``: scipy's Dijkstra on the CSR product (:mod:`ltlplan.synth.lasso`);
- ``"heap"``: the same searches by the standard library's heap (:mod:`ltlplan.synth.heap`),
  for products too small to be worth loading scipy;
- ``"lexicographic"``: least margin length, then least cost, on the CSR product
  (:mod:`ltlplan.synth.lexicographic`);
- ``"implicit"``: compiled kernels over the product generated on the fly from the grid
  (:mod:`ltlplan.synth.implicit`), same costs as ``"csr"``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from ltlplan.spec.automaton import Automaton
    from ltlplan.synth.lasso import Lasso
    from ltlplan.transys.grid import GridTS
    from ltlplan.transys.product import Product

__all__ = ["BACKENDS", "Backend", "Costs", "SearchStats", "backend_class", "find_lasso",
           "predecessor_path", "scaled", "search_lasso"]

#: Backend name -> "module:class", imported when first asked for.
BACKENDS = {
    "csr": "ltlplan.synth.lasso:CsrBackend",
    "heap": "ltlplan.synth.lasso:HeapBackend",
    "lexicographic": "ltlplan.synth.lexicographic:LexicographicBackend",
    "implicit": "ltlplan.synth.implicit:ImplicitBackend",
}


@dataclass(frozen=True)
class SearchStats:
    """What the search explored: reachable product states, reachable accepting states, and
    the per-state cycle searches it still had to run."""

    reachable_states: int
    accepting_candidates: int
    cycle_searches: int


def predecessor_path(predecessors: np.ndarray, source: int, target: int) -> list[int]:
    """Return the states from ``source`` to ``target`` along a predecessor array (a search's
    tree: ``predecessors[v]`` is the state before ``v``, negative at the root).

    >>> predecessor_path(np.array([-1, 0, 1]), 0, 2)
    [0, 1, 2]
    """
    path = [target]
    while path[-1] != source:
        prev = int(predecessors[path[-1]])
        if prev < 0:
            raise RuntimeError("broken predecessor chain")
        path.append(prev)
    return path[::-1]


def scaled(alpha: float, cycles) -> np.ndarray:
    """Return ``alpha * cycles``, infinite where a cycle is (no cycle stays no cycle at
    alpha = 0, where 0 * inf would be nan).

    >>> scaled(0.0, [2.0, np.inf]).tolist()
    [0.0, inf]
    """
    cycles = np.asarray(cycles, dtype=float)
    return np.multiply(alpha, cycles, out=np.full_like(cycles, np.inf),
                       where=np.isfinite(cycles))


class Costs(Protocol):
    """A backend's cost type C and its order: what the driver adds and compares."""

    zero: Any  #: the cost of a hover loop, the least cycle there is

    def totals(self, prefixes: Any, alpha: float, cycles: Any) -> Any:
        """Return ``prefix + alpha * cycle`` per candidate (:func:`scaled`: no 0 * inf)."""

    def total(self, prefix: Any, alpha: float, cycle: Any) -> Any:
        """Return ``prefix + alpha * cycle`` for one lasso (a finite ``cycle``)."""

    def order(self, totals: Any) -> Sequence[int]:
        """Return the candidates' indices by increasing total, stable on ties."""

    def finite(self, total: Any) -> bool: ...

    def less(self, a: Any, b: Any) -> bool: ...

    def budget(self, best: Any, prefix: Any, alpha: float) -> float:
        """Return the most a cycle may cost after ``prefix`` to beat ``best`` (None: no
        lasso yet), as the backend's cycle search reads it."""

    def lasso(self, prefix: list[int], cycle: list[int], prefix_cost: Any, cycle_cost: Any,
              alpha: float) -> Lasso:
        """Return the backend's lasso value of these states and costs."""


class Backend(Protocol):
    """One way to run the lasso search's searches (see the module's docstring). The driver
    calls :meth:`search_prefix` first, then the rest in the order listed."""

    name: str
    costs: Costs
    initial: int
    #: the prefix search's predecessors (set by :meth:`search_prefix`)
    pred: np.ndarray
    #: the CSR product searched, or None for a backend that does not build one
    product: Product | None

    @classmethod
    def open(cls, grid: GridTS, automaton: Automaton, *, product: Product | None = None,
             margin: np.ndarray | None = None) -> Backend:
        """Return the backend for ``grid`` x ``automaton`` (``product``: the CSR product if
        already built; ``margin``: the cells inside a safety margin, where it reads them)."""

    def search_prefix(self) -> tuple[int, int]:
        """Search from the initial state; return (reached states, reached accepting ones)."""

    def hover(self) -> int | None:
        """Return the first reached accepting state in prefix order with a zero-cost hover
        loop, or None."""

    def candidates(self, below: Any) -> np.ndarray:
        """Return the reached accepting states whose prefix costs less than ``below`` (None:
        all), in prefix order (ties by state number)."""

    def prefix_cost(self, state: int) -> Any: ...

    def prefix_costs(self, states: np.ndarray) -> Any: ...

    def closing_bounds(self, candidates: np.ndarray, best: Any, alpha: float
                       ) -> tuple[Any, np.ndarray, np.ndarray]:
        """Return (per candidate a lower bound on its cycle, the state after the candidate
        that attains it, the reversed search's next states towards the nearest candidate,
        negative at a candidate), given the best total so far (or None)."""

    def cycle(self, state: int, budget: float) -> tuple[list[int], Any] | None:
        """Return the least cycle through ``state`` as (states, cost), or None (none, or
        none within ``budget``)."""


def search_lasso(backend: Backend, alpha: float = 1.0) -> tuple[Lasso | None, SearchStats]:
    """Return the accepting lasso of least ``prefix + alpha * suffix`` cost by the backend's
    cost order (or None) and the search's statistics: the one search of the module's
    docstring, run by ``backend``."""
    if alpha < 0 or not math.isfinite(alpha):
        raise ValueError("alpha must be a finite number >= 0")
    reached, reached_accepting = backend.search_prefix()
    hover = backend.hover()
    best = None
    if hover is not None:
        best = (backend.prefix_cost(hover), hover, [hover], backend.costs.zero)
    candidates = backend.candidates(None if best is None else best[0])
    best, searches = _settle(backend, candidates, alpha, best)
    stats = SearchStats(int(reached), int(reached_accepting), searches)
    if best is None:
        return None, stats
    _, a, cycle, cycle_cost = best
    prefix = predecessor_path(backend.pred, backend.initial, a)[:-1]
    return backend.costs.lasso(prefix, cycle, backend.prefix_cost(a), cycle_cost, alpha), stats


def _settle(backend: Backend, candidates: np.ndarray, alpha: float, best):
    """Return (best lasso as (total, state, cycle, cycle cost) or None, cycle searches run):
    the candidates in order of their bound, exact bounds taken as they are, the others by
    their own bounded cycle search, until no bound can beat the best."""
    if len(candidates) == 0:
        return best, 0
    costs = backend.costs
    bounds, via, back_pred = backend.closing_bounds(candidates,
                                                    None if best is None else best[0], alpha)
    totals = costs.totals(backend.prefix_costs(candidates), alpha, bounds)
    searches = 0
    for k in costs.order(totals):
        a = int(candidates[k])
        if not costs.finite(totals[k]) or (best is not None and not costs.less(totals[k],
                                                                               best[0])):
            break
        way = _to_source(back_pred, int(via[k]))
        if way[-1] == a:
            cycle, cycle_cost = [a, *way[:-1]], bounds[k]
        else:
            searches += 1
            budget = costs.budget(None if best is None else best[0], backend.prefix_cost(a),
                                  alpha)
            found = backend.cycle(a, budget)
            if found is None:
                continue
            cycle, cycle_cost = found
        total = costs.total(backend.prefix_cost(a), alpha, cycle_cost)
        if best is None or costs.less(total, best[0]):
            best = (total, a, cycle, cycle_cost)
    return best, searches


def _to_source(back_pred: np.ndarray, state: int) -> list[int]:
    """Return the states from ``state`` along the reversed search's way to its source."""
    way = [state]
    while back_pred[way[-1]] >= 0:
        way.append(int(back_pred[way[-1]]))
    return way


def backend_class(name: str) -> type:
    """Return the backend class named ``name`` (a key of :data:`BACKENDS`), importing its
    module.

    >>> backend_class("csr").name
    'csr'
    """
    if name not in BACKENDS:
        raise ValueError(f"unknown lasso search backend {name!r}: one of "
                         f"{', '.join(BACKENDS)}")
    module, cls = BACKENDS[name].split(":")
    return getattr(importlib.import_module(module), cls)


def find_lasso(name: str, grid: GridTS, automaton: Automaton, alpha: float = 1.0, *,
               product: Product | None = None, margin: np.ndarray | None = None
               ) -> tuple[Lasso | None, SearchStats, Product | None]:
    """Return the optimal lasso of ``grid`` x ``automaton`` by the backend ``name`` (or
    None), the search's statistics, and the CSR product it searched (None for a backend that
    builds none). ``margin`` (a bool per cell) is the lexicographic backend's.

    The backends agree on the cost (with no cell in a margin, the lexicographic one too):

    >>> from ltlplan.spec.automaton import buchi
    >>> from ltlplan.workspace import workspace_from_dict
    >>> from ltlplan.transys.grid import build_grid
    >>> grid = build_grid(workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 1]},
    ...     "start": {"x": 0.5, "y": 0.5}, "grid": {"resolution": 1},
    ...     "regions": [{"name": "a", "rect": {"min": [3, 0], "max": [4, 1]}}]}))
    >>> extra = {"lexicographic": {"margin": np.zeros(grid.num_cells, dtype=bool)}}
    >>> [find_lasso(name, grid, buchi("G F a & G F !a"), **extra.get(name, {}))[0].cost
    ...  for name in BACKENDS]
    [5.0, 5.0, 5.0, 5.0]
    """
    backend = backend_class(name).open(grid, automaton, product=product, margin=margin)
    lasso, stats = search_lasso(backend, alpha)
    return lasso, stats, backend.product

"""Soft tasks (issue 12): the set of soft tasks a plan keeps, and why the others are given up.

The hard formula must hold. Among the sets S of soft tasks such that ``hard & (& S)`` has an
accepting lasso, the kept set has the largest total weight; then the least cost; then the
lexicographically smallest sorted list of task indices. On a site where the hard formula is
only possibly feasible, the margin length (see :mod:`ltlplan.synth.lexicographic`) comes
first: a set counts only when its least margin length is the hard formula's own, since soft
tasks never justify entering a safety margin further.

Both predicates are monotone (a lasso of ``hard & (& S)`` is one of every subset's formula,
also on the subset's own conservative labels), so the search tries each task alone first
(a task infeasible alone is out of every set), then the sets of the rest in order of
decreasing weight, skipping any set that contains one found infeasible, and stops once a
set is feasible and every set of its weight is judged. The grid and its labels are built
once per distinct labelling (the formulas' polarities) and radii, not once per set.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from itertools import combinations

from ltlplan import robustness
from ltlplan.interfaces import spot as spot_tool
from ltlplan.planning.attempt import margin_cells, targets_of
from ltlplan.planning.diagnosis import infeasible_reason
from ltlplan.planning.result import FEASIBLE, PARTIAL
from ltlplan.spec.automaton import Automaton, buchi
from ltlplan.spec.formula import SoftTask, Spec, obstacle_warnings
from ltlplan.synth.lasso import TOLERANCE, Lasso
from ltlplan.synth.search import SearchStats, find_lasso
from ltlplan.transys.grid import GridTS, build_grid, label_polarity
from ltlplan.workspace import Workspace

__all__ = ["Search", "Selection", "SoftOutcome", "margin_cells", "select_soft",
           "soft_verdict", "subset_spec"]

#: A lasso search on a grid and an automaton, as :func:`ltlplan.synth.lasso.optimal_lasso`
#: over the built product (the default) or the implicit-product search.
Search = Callable[[GridTS, Automaton, float], tuple[Lasso | None, SearchStats]]


def _csr_search(grid: GridTS, automaton: Automaton, alpha: float):
    return find_lasso("csr", grid, automaton, alpha)[:2]


@dataclass(frozen=True)
class SoftOutcome:
    """One soft task in the result: whether it is kept, and if not, why."""

    name: str
    formula: str
    weight: float
    kept: bool
    reason: str | None = None

    def to_dict(self) -> dict:
        return {"name": self.name, "formula": self.formula, "weight": self.weight,
                "kept": self.kept, "reason": self.reason}


@dataclass(frozen=True)
class Selection:
    """The kept set (task indices, sorted), its formula, the tasks' outcomes, the mode the
    sets were judged in (``safe``: safety radii; ``relaxed``: margin length first; ``none``:
    the hard formula has no lasso), its plan's cost and margin length, and how many sets
    (products) were searched."""

    kept: tuple[int, ...]
    spec: Spec
    outcomes: tuple[SoftOutcome, ...]
    mode: str
    cost: float | None
    margin_length: float | None
    searched: int

    @property
    def given_up_weight(self) -> float:
        return float(sum(o.weight for o in self.outcomes if not o.kept))


def subset_spec(spec: Spec, kept) -> Spec:
    """Return the hard formula and the kept soft tasks as one Spec, without soft tasks.

    >>> from ltlplan.spec.formula import SoftTask
    >>> f = spot_tool.parse_formula
    >>> s = Spec("G !obs", f("G !obs"), "x", (SoftTask("a", "F a", f("F a"), 1.0, "y"),))
    >>> sorted(str(part) for part in subset_spec(s, [0]).formula)
    ['Fa', 'G!obs']
    """
    tasks = [spec.soft[i] for i in kept]
    if not tasks:
        return Spec(spec.text, spec.formula, spec.source)
    formula = spot_tool.conjunction(spec.formula, *(t.formula for t in tasks))
    text = " & ".join(f"({t})" for t in [spec.text, *(t.text for t in tasks)])
    return Spec(text, formula, spec.source)


class _Sets:
    """Searches of ``hard & (& S)`` on one site, sharing grids across sets."""

    def __init__(self, ws: Workspace, spec: Spec, alpha: float, inflate: float,
                 search: Search, inspection: str | None = None) -> None:
        self.ws, self.spec, self.alpha, self.inflate, self.search = (
            ws, spec, alpha, inflate, search)
        self.inspection = inspection
        self._grids: dict = {}
        self._results: dict = {}
        self.searched = 0

    def _site(self, polarity: dict[str, int], relaxed: bool):
        if self.inspection is not None:
            from ltlplan.planning.inspection import action_polarity

            polarity = action_polarity(self.ws, polarity)
        key = (tuple(label_polarity(self.ws, polarity).items()), relaxed)
        if key not in self._grids:
            targets = targets_of(self.ws.obstacles, polarity)
            planned = robustness.inflated(self.ws, self.inflate, keep=targets)
            grid = build_grid(planned, relaxed, polarity)
            margin = None
            if relaxed:
                safe = build_grid(planned, False, polarity)
                margin = margin_cells(safe, grid, [o.name for o in planned.obstacles
                                                   if o.name not in targets])
            self._grids[key] = (planned, grid, margin)
        return self._grids[key]

    def result(self, kept: tuple[int, ...], relaxed: bool) -> tuple[float, float] | None:
        """Return (margin length, cost) of the best lasso of the set, or None."""
        if (kept, relaxed) not in self._results:
            spec = subset_spec(self.spec, kept)
            _, grid, margin = self._site(spot_tool.polarities(spec.formula), relaxed)
            automaton = buchi(spec.formula)
            self.searched += 1
            if self.inspection is not None:  # issue 21: the objective's value, by sorties
                from ltlplan.planning.inspection import objective_value

                out = objective_value(self.ws, grid, automaton, self.alpha, self.inspection,
                                      margin)
            elif relaxed:
                lasso, _, _ = find_lasso("lexicographic", grid, automaton, self.alpha,
                                         margin=margin)
                out = None if lasso is None else (lasso.margin_length, lasso.cost)
            else:
                lasso, _ = self.search(grid, automaton, self.alpha)
                out = None if lasso is None else (0.0, lasso.cost)
            self._results[(kept, relaxed)] = out
        return self._results[(kept, relaxed)]

    def physical_grid(self, spec: Spec) -> tuple[Workspace, GridTS]:
        planned, grid, _ = self._site(spot_tool.polarities(spec.formula), True)
        return planned, grid


def _best_set(pool: list[int], ok: Callable[[tuple[int, ...]], bool], weights: list[float],
              cost: Callable[[tuple[int, ...]], float]) -> tuple[int, ...]:
    """Return the kept set: of largest weight among the feasible sets of ``pool`` (``ok``),
    then least ``cost``, then lexicographically least indices; sets containing a set found
    infeasible are skipped, and lighter sets once a feasible one is found.

    >>> _best_set([0, 1, 2], lambda s: s != (0, 1, 2), [1, 1, 1], lambda s: -s[-1])
    (0, 2)
    """
    every = [c for r in range(len(pool), -1, -1) for c in combinations(pool, r)]
    every.sort(key=lambda c: -sum(weights[i] for i in c))
    failed: list[frozenset[int]] = []
    best, best_weight = (), None
    for subset in every:
        weight = sum(weights[i] for i in subset)
        if best_weight is not None and weight < best_weight - 1e-9 * max(1.0, best_weight):
            break
        if any(f <= set(subset) for f in failed):
            continue
        if not ok(subset):
            failed.append(frozenset(subset))
            continue
        if best_weight is None or _better(cost(subset), subset, cost(best), best):
            best, best_weight = subset, weight
    return best


def _better(cost: float, subset: tuple[int, ...], other: float, best: tuple[int, ...]) -> bool:
    if abs(cost - other) > 1e-9 * max(1.0, abs(other)):
        return cost < other
    return subset < best


def select_soft(ws: Workspace, spec: Spec, alpha: float = 1.0, inflate: float = 0.0,
                search: Search | None = None, objective: str | None = None) -> Selection:
    """Return the soft tasks kept on the bare site ``ws`` (radii inflated by ``inflate`` when
    planning), judged at the workspace's resolution, and the formula to plan.

    ``search`` finds a lasso on a grid and an automaton (default: the ``"csr"`` backend of
    :func:`~ltlplan.synth.search.find_lasso`); the relaxed mode uses the
    ``"lexicographic"`` one. On an inspection (issue 21: actions, a battery, or an
    ``objective`` other than length) the sets are searched as it is planned, with the
    actions and in sorties, and their cost is the objective's value (``objective``, else the
    workspace's): seconds or Wh, not metres.
    """
    inspection = (objective or ws.objective_kind) if ws.is_inspection(objective) else None
    sets = _Sets(ws, spec, alpha, inflate, search or _csr_search, inspection)
    weights = [t.weight for t in spec.soft]
    for relaxed in (False, True):
        hard = sets.result((), relaxed)
        if hard is not None:
            break
    else:
        outcomes = tuple(_outcome(t, False, "the hard formula has no plan on this site")
                         for t in spec.soft)
        return Selection((), spec, outcomes, "none", None, None, sets.searched)

    def ok(subset: tuple[int, ...]) -> bool:
        found = sets.result(tuple(sorted(subset)), relaxed)
        return found is not None and found[0] <= hard[0] + TOLERANCE

    alone = [i for i in range(len(spec.soft)) if ok((i,))]
    kept = tuple(sorted(_best_set(alone, ok, weights,
                                  lambda subset: sets.result(subset, relaxed)[1])))
    reasons = {i: _given_up_reason(sets, spec, i, i in alone, kept, relaxed)
               for i in range(len(spec.soft)) if i not in kept}
    outcomes = tuple(_outcome(t, i in kept, reasons.get(i)) for i, t in enumerate(spec.soft))
    margin, cost = sets.result(kept, relaxed)
    return Selection(kept, subset_spec(spec, kept), outcomes,
                     "relaxed" if relaxed else "safe", cost, margin if relaxed else 0.0,
                     sets.searched)


def _outcome(task: SoftTask, kept: bool, reason: str | None) -> SoftOutcome:
    return SoftOutcome(task.name, task.text, task.weight, kept, reason)


def _given_up_reason(sets: _Sets, spec: Spec, i: int, alone: bool, kept: tuple[int, ...],
                     relaxed: bool) -> str:
    """Why task ``i`` is not kept: what stands in its way alone (as ``check`` says), else
    the kept tasks it cannot be done together with."""
    names = [spec.soft[k].name for k in kept]
    if alone:
        return (f"no plan does it together with the kept task{'s' * (len(names) > 1)} "
                f"{', '.join(names)}, which weigh more together" if names else
                "given up for heavier tasks")
    if relaxed:
        return "it needs more length inside safety margins than the hard formula alone"
    if sets.result((i,), True) is not None:
        return ("it can only be done by entering a safety margin, which a soft task never "
                "justifies")
    single = subset_spec(spec, (i,))
    planned, physical = sets.physical_grid(single)
    warned = bool(obstacle_warnings(single, planned))
    return infeasible_reason(planned, single, physical, warned, buchi(single.formula))


def soft_verdict(classification: str, reason: str, selection: Selection | None
                 ) -> tuple[str, str, tuple[dict, ...]]:
    """Return the class (``partial`` for a feasible plan that gives up a soft task), the
    reason (naming what is given up) and the soft tasks' JSON."""
    if selection is None:
        return classification, reason, ()
    soft = tuple(o.to_dict() for o in selection.outcomes)
    given_up = [o for o in selection.outcomes if not o.kept]
    if not given_up:
        return classification, reason, soft
    names = ", ".join(f"{o.name} (weight {o.weight:g})" for o in given_up)
    reason = f"{reason}; soft task{'s' * (len(given_up) > 1)} given up: {names}"
    return (PARTIAL if classification == FEASIBLE else classification), reason, soft

"""Checking a flown trajectory against the formula and the plan's goals."""

from __future__ import annotations

from collections.abc import Sequence

from ltlplan.interfaces import spot as spot_tool
from ltlplan.spec.automaton import collapse


def trajectory_lasso(
    letters: Sequence[tuple[str, ...]], cycle_start: int | None
) -> tuple[list[tuple[str, ...]], list[tuple[str, ...]]]:
    """Return the collapsed lasso word (prefix, cycle) of a flown trajectory.

    Without ``cycle_start`` the vehicle hovers at the end forever: the cycle is the last
    letter. With it, the letters from ``cycle_start`` on (the last lap) repeat forever.
    """
    if cycle_start is None or cycle_start >= len(letters) - 1:
        word = collapse(letters)
        return word[:-1], word[-1:]
    cycle = collapse(letters[cycle_start:])
    if len(cycle) > 1 and cycle[0] == cycle[-1]:
        cycle = cycle[:-1]
    return collapse(letters[:cycle_start]), cycle


def satisfies(formula, letters, cycle_start, aps) -> bool:
    """Return True when the trajectory's lasso word is accepted by Spot's automaton."""
    prefix, cycle = trajectory_lasso(letters, cycle_start)
    return spot_tool.lasso_word_accepted(formula, prefix, cycle, aps)


def goals_in_order(goals: Sequence[frozenset[str]], letters: Sequence[tuple[str, ...]]) -> bool:
    """Return True when each goal's APs all hold at some step, the goals in order.

    >>> goals_in_order([frozenset({"a"}), frozenset({"b"})], [(), ("a",), (), ("b",)])
    True
    >>> goals_in_order([frozenset({"b"}), frozenset({"a"})], [(), ("a",), (), ("b",)])
    False
    """
    k = 0
    for goal in goals:
        while k < len(letters) and not goal <= set(letters[k]):
            k += 1
        if k == len(letters):
            return False
    return True



def letters_3d(ws, points, solids=None, relaxed: bool = False, t=None
               ) -> list[tuple[str, ...]]:
    """Return the APs at each 3-D body position (``points`` (n, 3)) at times ``t``: region
    depths with their z bands, the solids' 3-D distances (moving ones where they are at
    ``t``; :func:`ltlplan.paths.follow.labels_3d`)."""
    from ltlplan.paths.follow import labels_3d

    return labels_3d(ws, points, solids, relaxed, t)

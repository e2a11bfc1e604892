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


def letters_3d(ws, points, solids=None, relaxed: bool = False) -> list[tuple[str, ...]]:
    """Return, for each 3-D body position of ``points`` (n, 3), the sorted tuple of APs that
    hold there: a region where its 3-D depth (:func:`ltlplan.geometry.solids.region_depth`,
    its z band included) is >= 0; an obstacle (and ``obs``) where the 3-D distance to its
    solid is below its safety radius (its physical radius when ``relaxed``). ``solids``
    default to :func:`ltlplan.geometry.solids.solids_of`.
    """
    import numpy as np

    from ltlplan.geometry.solids import region_depth, solids_of

    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    on: dict[str, np.ndarray] = {}
    for region in ws.regions:
        on[region.name] = np.asarray(region_depth(region, pts)) >= 0.0
    hit = np.zeros(len(pts), dtype=bool)
    for solid in (solids_of(ws) if solids is None else solids):
        if solid.kind == "region":
            continue
        radius = solid.physical_radius if relaxed else max(solid.safety_radius,
                                                           solid.physical_radius)
        inside = np.asarray(solid.distance(pts)) < radius
        on[solid.name] = on.get(solid.name, np.zeros(len(pts), bool)) | inside
        hit |= inside
    if hit.any():
        on["obs"] = hit
    names = sorted(on)
    return [tuple(n for n in names if on[n][i]) for i in range(len(pts))]

"""The mission's Büchi automaton as plain data, and what ltlplan means by reading a word.

Spot translates the formula (:mod:`ltlplan.interfaces.spot`); what leaves this module holds no
BDD and no Spot object, only states, edges and guards written as cubes over the APs, so that
the transition system and the search never depend on Spot.

This module is also the one place of ltlplan's own LTL semantics: a letter enabling a guard
(:func:`cube_holds`), one step (:meth:`Automaton.step`) and a run (:meth:`Automaton.run`),
the live states (:attr:`Automaton.live`), the acceptance of a lasso word
(:meth:`Automaton.accepts`), and resuming after a flown word (:meth:`Automaton.flown_states`,
:meth:`Automaton.resumed`). Spot stays the independent judge
(:func:`ltlplan.interfaces.spot.lasso_word_accepted`), never a second copy of these.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TypeVar

import numpy as np

from ltlplan.geometry import MASKED
from ltlplan.interfaces import spot as spot_tool

Cube = tuple[frozenset[str], frozenset[str]]
_L = TypeVar("_L", bound=Hashable)


def cube_holds(cubes: Sequence[Cube], letter: frozenset[str]) -> bool:
    """Return True when ``letter`` (the set of true APs) satisfies the guard ``cubes``: some
    cube's ``must`` APs all hold and none of its ``must_not`` APs does.

    >>> cube_holds([(frozenset({"a"}), frozenset({"b"}))], frozenset({"a", "c"}))
    True
    >>> cube_holds([(frozenset({"a"}), frozenset({"b"}))], frozenset({"a", "b"}))
    False
    """
    return any(must <= letter and not (must_not & letter) for must, must_not in cubes)


def collapse(letters: Iterable[_L]) -> list[_L]:
    """Return the letters with consecutive repeats merged (the word a stutter-invariant
    formula reads, and the word a flight's samples spell).

    >>> collapse([(), (), ("a",), ("a",), ()])
    [(), ('a',), ()]
    """
    out: list[_L] = []
    for letter in letters:
        if not out or out[-1] != letter:
            out.append(letter)
    return out


@dataclass(frozen=True)
class Automaton:
    """A state-based Büchi automaton.

    ``edges[k] = (src, dst)`` is enabled by a letter (a set of true APs) when some cube
    ``(must, must_not)`` of ``guards[k]`` has ``must`` inside the letter and ``must_not``
    outside it (:func:`cube_holds`).
    """

    num_states: int
    initial: int
    accepting: tuple[bool, ...]
    aps: tuple[str, ...]
    edges: tuple[tuple[int, int], ...]
    guards: tuple[tuple[Cube, ...], ...]

    def enabled(self, label_sets: Sequence[frozenset[str]]) -> np.ndarray:
        """Return a bool array (edges x label sets): whether each edge's guard holds.

        Each guard is evaluated once per distinct label set, never per grid cell.

        >>> aut = buchi("G !obs & F goal")
        >>> aut.enabled([frozenset(), frozenset({"obs"})]).any(axis=0).tolist()
        [True, False]
        """
        out = np.zeros((len(self.edges), len(label_sets)), dtype=bool)
        for j, labels in enumerate(label_sets):
            if MASKED in labels:  # a cell the grid's mask leaves out: no move from it
                continue
            for k, cubes in enumerate(self.guards):
                out[k, j] = cube_holds(cubes, labels)
        return out

    def step(self, states: Iterable[int], letter: frozenset[str]) -> frozenset[int]:
        """Return the states some edge leads to from one of ``states`` on ``letter``.

        >>> aut = buchi("G !obs & F goal")
        >>> sorted(aut.step({aut.initial}, frozenset())), aut.step({0, 1}, frozenset({"obs"}))
        ([1], frozenset())
        """
        states = frozenset(states)
        return frozenset(dst for (src, dst), cubes in zip(self.edges, self.guards)
                         if src in states and cube_holds(cubes, letter))

    def run(self, word: Iterable[frozenset[str]], states: Iterable[int] | None = None
            ) -> frozenset[int]:
        """Return the states some run can be in after reading ``word`` from ``states`` (the
        initial state when None); empty when no run reads it whole.

        >>> aut = buchi("G !obs & F goal")
        >>> aut.run([frozenset(), frozenset({"goal"})]) == {0}, aut.run([frozenset({"obs"})])
        (True, frozenset())
        """
        current = frozenset({self.initial} if states is None else states)
        for letter in word:
            current = self.step(current, letter)
        return current

    @cached_property
    def live(self) -> frozenset[int]:
        """The live states: those from which an accepting run exists (an accepting state on a
        cycle is reachable). Every guard a cube spells is some letter, so an edge with a
        cube can be taken.

        >>> aut = buchi("a U G b")
        >>> sorted(aut.live) == list(range(aut.num_states))
        True
        >>> buchi("F a & G !a").live
        frozenset()
        """
        succ: dict[int, set[int]] = {s: set() for s in range(self.num_states)}
        for (src, dst), cubes in zip(self.edges, self.guards):
            if cubes:
                succ[src].add(dst)

        def reach(start: Iterable[int]) -> set[int]:
            seen, todo = set(start), list(start)
            while todo:
                for nxt in succ[todo.pop()] - seen:
                    seen.add(nxt)
                    todo.append(nxt)
            return seen

        looping = {a for a in self.accepting_states.tolist() if a in reach(succ[a])}
        return frozenset(s for s in range(self.num_states) if reach({s}) & looping)

    def accepts(self, prefix: Sequence[frozenset[str]], cycle: Sequence[frozenset[str]]
                ) -> bool:
        """Return True when the lasso word ``prefix (cycle)^omega`` is accepted: some run
        from the initial state reaches a cycle of (state, position) pairs through an
        accepting state.

        >>> aut = buchi("G !obs & F goal")
        >>> aut.accepts([frozenset()], [frozenset({"goal"})]), aut.accepts([], [frozenset()])
        (True, False)
        """
        if not cycle:
            raise ValueError("a lasso word needs a non-empty cycle")
        # scipy only here: importing the automaton (every command does) need not pay for it
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        word = list(prefix) + list(cycle)
        n_pos = len(word)
        succ = np.arange(1, n_pos + 1)
        succ[-1] = len(prefix)
        edge_k, pos = np.nonzero(self.enabled(word))  # edges x positions
        src = np.array([self.edges[k][0] for k in edge_k], dtype=np.int64) * n_pos + pos
        dst = np.array([self.edges[k][1] for k in edge_k], dtype=np.int64) * n_pos + succ[pos]
        size = self.num_states * n_pos
        graph = coo_matrix((np.ones(len(src)), (src, dst)), shape=(size, size)).tocsr()
        reach = np.zeros(size, dtype=bool)
        frontier = [self.initial * n_pos]
        reach[frontier] = True
        while frontier:
            nxt = np.unique(graph[frontier].indices)
            nxt = nxt[~reach[nxt]]
            reach[nxt] = True
            frontier = nxt.tolist()
        _, comp = connected_components(graph, directed=True, connection="strong")
        sizes = np.bincount(comp, minlength=size)
        loops = np.zeros(size, dtype=bool)
        loops[src[src == dst]] = True
        accepting = np.repeat(np.asarray(self.accepting, dtype=bool), n_pos)
        # an accepting node on a cycle: in a strongly connected part of 2+ nodes, or a self-loop
        return bool((reach & accepting & ((sizes[comp] > 1) | loops)).any())

    def flown_states(self, letters: Iterable[Iterable[str]]) -> frozenset[int]:
        """Return the states some run can be in after reading the flown ``letters``
        (collapsed) except the last: the states from which the current letter (the one at
        the vehicle's position) is read next, as a product state (cell, q) reads its cell's
        label.

        >>> aut = buchi("G !obs & F goal")
        >>> aut.flown_states([(), ("goal",), ("goal",), ()]) == aut.run([frozenset(),
        ...     frozenset({"goal"})])
        True
        """
        return self.run(collapse(frozenset(raw) for raw in letters)[:-1])

    def resumed(self, states: Iterable[int]) -> Automaton:
        """Return this automaton with a new initial state (numbered ``num_states``, not
        accepting) whose edges are those leaving each of ``states``: its runs are the runs of
        this automaton from any of them (none when ``states`` is empty).

        >>> aut = buchi("G !obs & F goal")
        >>> r = aut.resumed({0, 1})
        >>> r.num_states, r.initial, r.accepting[-1]
        (3, 2, False)
        """
        states = frozenset(states)
        new = self.num_states
        edges, guards = list(self.edges), list(self.guards)
        for (src, dst), cubes in zip(self.edges, self.guards):
            if src in states:
                edges.append((new, dst))
                guards.append(cubes)
        return Automaton(num_states=new + 1, initial=new, accepting=(*self.accepting, False),
                         aps=self.aps, edges=tuple(edges), guards=tuple(guards))

    @property
    def accepting_states(self) -> np.ndarray:
        """Return the accepting states' numbers."""
        return np.flatnonzero(np.asarray(self.accepting, dtype=bool))

    def summary(self) -> dict:
        """Return the sizes reported in JSON: states, edges, accepting states."""
        return {"states": self.num_states, "edges": len(self.edges),
                "accepting": int(sum(self.accepting))}


def buchi(formula) -> Automaton:
    """Return the state-based Büchi automaton of ``formula`` (a Spot formula or its text).

    >>> aut = buchi("G !obs & F goal")
    >>> aut.num_states, sum(aut.accepting), aut.edges
    (2, 1, ((0, 0), (1, 0), (1, 1)))
    """
    if isinstance(formula, str):
        formula = spot_tool.parse_formula(formula)
    n, initial, accepting, aps, edges = spot_tool.buchi_parts(formula)
    return Automaton(num_states=n, initial=initial, accepting=accepting, aps=aps,
                     edges=tuple((s, d) for s, d, _ in edges),
                     guards=tuple(cubes for _, _, cubes in edges))

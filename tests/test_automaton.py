"""The plain automaton the product reads agrees with Spot's own BDD guards."""

from __future__ import annotations

import itertools
import random

import pytest
import spot
from hypothesis import event, given, settings
from hypothesis import strategies as st
from ltl_words import APS as WORD_APS
from ltl_words import automata, cycles, formulas, letters, words

from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.verify import word_accepted
from ltlplan.spec.automaton import Automaton, buchi, collapse

APS = ("a", "b", "c")
FORMULAS = [
    "G !c & F a",
    "G F a & G F (b | !c)",
    "!b U (a & X c)",
    "F (a & F (b & F c))",
    "G (a -> F b) & G !(b & c)",
    "F G a | G F (b xor c)",
]


def _spot_successors(aut, state: int, letter: frozenset[str]) -> set[int]:
    """Successors of ``state`` on ``letter`` by Spot's BDDs, written apart from ltlplan."""
    import buddy

    minterm = buddy.bddtrue
    for ap in aut.ap():
        var = aut.register_ap(str(ap))
        minterm &= buddy.bdd_ithvar(var) if str(ap) in letter else buddy.bdd_nithvar(var)
    return {e.dst for e in aut.out(state) if (e.cond & minterm) != buddy.bddfalse}


@pytest.mark.parametrize("text", FORMULAS)
def test_guards_as_cubes_enable_exactly_spots_edges(text):
    ours = buchi(text)
    theirs = spot.translate(spot.formula(text), "BA", "sbacc")
    assert ours.num_states == theirs.num_states()
    assert ours.initial == theirs.get_init_state_number()
    assert ours.accepting == tuple(bool(theirs.state_is_accepting(s))
                                   for s in range(theirs.num_states()))
    letters = [frozenset(c) for r in range(len(APS) + 1) for c in itertools.combinations(APS, r)]
    enabled = ours.enabled(letters)
    assert enabled.shape == (len(ours.edges), len(letters))
    for j, letter in enumerate(letters):
        for s in range(ours.num_states):
            mine = {d for k, (src, d) in enumerate(ours.edges) if src == s and enabled[k, j]}
            assert mine == _spot_successors(theirs, s, letter), (text, s, sorted(letter))


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(FORMULAS), st.sets(st.sampled_from(APS + ("obs",))))
def test_a_letter_with_extra_aps_reads_as_its_aps_in_the_formula(text, letter):
    """APs the formula does not name never change which edges a letter enables."""
    aut = buchi(text)
    known = frozenset(letter) & frozenset(aut.aps)
    assert (aut.enabled([frozenset(letter)]) == aut.enabled([known])).all()


def test_automaton_holds_only_plain_data():
    aut = buchi("G F a & G !b")
    assert isinstance(aut, Automaton)
    for cubes in aut.guards:
        for must, must_not in cubes:
            assert isinstance(must, frozenset) and isinstance(must_not, frozenset)
            assert not (must & must_not)


# ================================================================ the semantics against Spot


def _spot_automaton(text: str):
    """Spot's own state-based Büchi automaton of ``text``, numbered as :func:`buchi`'s."""
    return spot.translate(spot.formula(text), "BA", "sbacc")


def _as_spot(aut: Automaton):
    """Spot's automaton read from HOA text written here from the plain data: its guards are
    Spot's BDDs, its acceptance Spot's emptiness check."""
    def label(cubes) -> str:
        return " | ".join(" & ".join([*(str(aut.aps.index(a)) for a in sorted(must)),
                                      *(f"!{aut.aps.index(a)}" for a in sorted(must_not))])
                          or "t" for must, must_not in cubes)

    lines = ["HOA: v1", f"States: {aut.num_states}", f"Start: {aut.initial}",
             f"AP: {len(aut.aps)} " + " ".join(f'"{a}"' for a in aut.aps),
             "acc-name: Buchi", "Acceptance: 1 Inf(0)", "--BODY--"]
    for s in range(aut.num_states):
        lines.append(f"State: {s}" + (" {0}" if aut.accepting[s] else ""))
        lines += [f"[{label(cubes)}] {dst}" for (src, dst), cubes in zip(aut.edges, aut.guards)
                  if src == s]
    return spot.automaton("\n".join([*lines, "--END--", ""]))


def _spot_accepts_from(theirs, state: int, prefix, cycle) -> bool:
    """Whether Spot's automaton ``theirs``, started in ``state``, accepts the lasso word."""
    def spelled(letter) -> str:
        return " & ".join(a if a in letter else f"!{a}" for a in WORD_APS)

    text = "; ".join([*map(spelled, prefix), "cycle{" + "; ".join(map(spelled, cycle)) + "}"])
    theirs.set_init_state(state)
    return bool(theirs.intersects(spot.parse_word(text, theirs.get_dict()).as_automaton()))


@settings(max_examples=150)
@given(formulas, words, cycles)
def test_lasso_acceptance_agrees_with_spot(text, prefix, cycle):
    """``accepts`` (our guards, over the lasso's (state, position) graph) says what Spot's
    own check says: an independent automaton intersected with the word's."""
    expect = spot_tool.lasso_word_accepted(spot.formula(text), prefix, cycle, WORD_APS)
    event(f"accepted: {expect}")
    assert buchi(text).accepts(prefix, cycle) == expect


@settings(max_examples=150)
@given(automata(), words, cycles)
def test_lasso_acceptance_of_any_automaton_agrees_with_spot(aut, prefix, cycle):
    expect = _spot_accepts_from(_as_spot(aut), aut.initial, prefix, cycle)
    event(f"accepted: {expect}")
    assert aut.accepts(prefix, cycle) == expect


@settings(max_examples=80)
@given(st.one_of(formulas.map(buchi), automata()), words)
def test_stepping_reaches_the_states_spots_guards_reach(ours, word):
    """Each step and the whole run give the successors Spot's BDD guards give."""
    theirs = _as_spot(ours)
    states = {ours.initial}
    for letter in word:
        nxt = {d for s in states for d in _spot_successors(theirs, s, letter)}
        assert ours.step(states, letter) == nxt, (sorted(states), sorted(letter))
        states = nxt
    event(f"states at the end: {min(len(states), 2)}")
    assert ours.run(word) == states


@settings(max_examples=150)
@given(st.one_of(formulas.map(buchi), automata()))
def test_live_states_are_those_from_which_spot_finds_an_accepting_run(ours):
    theirs = _as_spot(ours)
    for s in range(ours.num_states):
        theirs.set_init_state(s)
        assert (s in ours.live) == (not theirs.is_empty()), s
    event(f"dead states: {ours.num_states > len(ours.live)}")


@settings(max_examples=100)
@given(formulas, words, st.lists(letters, min_size=1, max_size=3), cycles)
def test_resumed_after_a_flown_word_accepts_what_spot_accepts_after_it(text, flown, ahead,
                                                                       cycle):
    """Restarted from the states the flown word reached, the automaton accepts a lasso
    ``ahead (cycle)^omega`` (its first letter the current one) exactly when Spot accepts the
    flown word (collapsed, as the flight reads it) followed by it, for any formula."""
    aut = buchi(text)
    states = aut.flown_states(flown + ahead[:1])
    read = collapse(flown + ahead[:1])[:-1]
    expect = spot_tool.lasso_word_accepted(spot.formula(text), read + ahead, cycle, WORD_APS)
    event(f"accepted: {expect}, states: {min(len(states), 2)}")
    assert aut.resumed(states).accepts(ahead, cycle) == expect


@settings(max_examples=100)
@given(automata(), words, st.lists(letters, min_size=1, max_size=3), cycles)
def test_resumed_runs_are_the_runs_from_any_flown_state(aut, flown, ahead, cycle):
    """On any automaton (several states reached, dead ones among them), the resumed one
    accepts a lasso when Spot, started in one of the states the flown word reached,
    accepts it."""
    states = aut.flown_states(flown + ahead[:1])
    theirs = _as_spot(aut)
    expect = any(_spot_accepts_from(theirs, s, ahead, cycle) for s in sorted(states))
    event(f"accepted: {expect}, states: {min(len(states), 2)}")
    assert aut.resumed(states).accepts(ahead, cycle) == expect


STUTTER_FREE = ["G !a & F b", "F (a & F b)", "G F a & G F b", "a U b", "G (a -> F b)",
            "F G !a", "!b U (a & F b)"]  # stutter-invariant: the flown word is collapsed


@pytest.mark.parametrize("formula", STUTTER_FREE)
def test_resumed_automaton_accepts_the_continuations_of_the_flown_word(formula):
    """aut.resumed(aut.flown_states(u + [v0])) accepts v exactly when Spot accepts u . v, for
    random letter words u (flown) and lassos v (the continuation, starting at the current
    letter v0)."""
    aut = buchi(formula)
    aps = ["a", "b"]
    rng = random.Random(14)
    letters = [frozenset(s) for s in ([], ["a"], ["b"], ["a", "b"])]
    for _ in range(25):
        u = [rng.choice(letters) for _ in range(rng.randint(0, 4))]
        v = [rng.choice(letters) for _ in range(rng.randint(1, 3))]
        cycle = [rng.choice(letters) for _ in range(rng.randint(1, 3))]
        states = aut.flown_states(u + v[:1])
        expect = word_accepted(formula, u + v, cycle, aps)
        got = bool(states) and word_accepted(aut.resumed(states), v, cycle, aps)
        assert got == expect, (u, v, cycle)

"""The plain automaton the product reads agrees with Spot's own BDD guards."""

from __future__ import annotations

import itertools

import pytest
import spot
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlplan.spec.automaton import Automaton, buchi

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

"""Random LTL formulas and lasso words over three APs: what the property tests of the
automaton's semantics (stepping, live states, lasso acceptance, resumption, bad prefixes)
judge against Spot."""

from __future__ import annotations

from hypothesis import strategies as st

APS = ("a", "b", "c")

_UNARY = ("!", "X", "F", "G")
_BINARY = ("&", "|", "U", "R", "W", "->")

#: Formulas as text, up to six atoms deep in every operator Spot's LTL has.
formulas = st.recursive(
    st.sampled_from(APS),
    lambda sub: st.one_of(
        st.tuples(st.sampled_from(_UNARY), sub).map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(sub, st.sampled_from(_BINARY), sub).map(lambda t: f"({t[0]}) {t[1]} ({t[2]})"),
    ),
    max_leaves=6,
)
letters = st.frozensets(st.sampled_from(APS))
#: Finite words (a lasso's prefix, a flown word) and non-empty cycles.
words = st.lists(letters, max_size=5)
cycles = st.lists(letters, min_size=1, max_size=4)


@st.composite
def _cube(draw) -> tuple[frozenset[str], frozenset[str]]:
    # mostly free APs: a guard a random letter often enables, so that runs go on
    signs = draw(st.lists(st.sampled_from("+-..."), min_size=len(APS), max_size=len(APS)))
    return (frozenset(ap for ap, s in zip(APS, signs) if s == "+"),
            frozenset(ap for ap, s in zip(APS, signs) if s == "-"))


@st.composite
def automata(draw):
    """Plain Büchi automata over :data:`APS` no translation would give: any graph, any
    accepting states, so that states with no accepting run ahead (and sets of several
    states) are common."""
    from ltlplan.spec.automaton import Automaton

    n = draw(st.integers(1, 4))
    state = st.integers(0, n - 1)
    adjacent = draw(st.lists(st.booleans(), min_size=n * n, max_size=n * n))
    edges = [divmod(k, n) for k, on in enumerate(adjacent) if on]
    guards = [tuple(draw(st.lists(_cube(), min_size=1, max_size=2))) for _ in edges]
    accepting = tuple(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    return Automaton(num_states=n, initial=draw(state), accepting=accepting, aps=APS,
                     edges=tuple(edges), guards=tuple(guards))

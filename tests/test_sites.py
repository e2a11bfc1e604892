"""The shipped site library: each workspace's stated classification, and the feasible ones
flown noise-free to a satisfied formula, recomputed from the trajectory."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from ltlplan.geometry import labels_at
from ltlplan.interfaces.spot import lasso_word_accepted, parse_formula
from ltlplan.planning import check
from ltlplan.sim.simulate import simulate
from ltlplan.sim.trace import collapse

ROOT = Path(__file__).resolve().parent.parent
SITES = sorted((ROOT / "workspaces").glob("*.yaml"))


def expected(path: Path) -> str:
    match = re.search(r"Expected: (feasible|possibly_feasible|infeasible)", path.read_text())
    assert match, f"{path.name} states no expected classification"
    return match.group(1)


def test_every_site_has_a_spec_file():
    specs = {p.stem for p in (ROOT / "specs").glob("*.ltl")}
    assert {p.stem for p in SITES} <= specs


@pytest.mark.parametrize("site", SITES, ids=lambda p: p.stem)
def test_site_classification_is_the_stated_one(site):
    result = check(site, spec_file=ROOT / "specs" / f"{site.stem}.ltl")
    assert result.classification == expected(site), result.reason


@pytest.mark.parametrize("site", [s for s in SITES if expected(s) == "feasible"],
                         ids=lambda p: p.stem)
def test_feasible_site_is_flown_to_a_satisfied_formula(site):
    spec = ROOT / "specs" / f"{site.stem}.ltl"
    r = simulate(site, spec_file=spec, noise_scale=0)
    m = r.metrics[0]
    assert m.reached and m.spec_satisfied and m.min_clearance >= 0
    # recompute the verdict from the positions alone: labels, collapsed, hovering at the end
    ws = r.workspace
    xy = r.rollouts.states[: m.steps, 0, :2]
    word = collapse(labels_at(ws.obstacles, ws.regions, xy))
    formula = parse_formula(" ".join(
        line.split("#")[0] for line in spec.read_text().splitlines()))
    assert lasso_word_accepted(formula, word[:-1], word[-1:], ws.aps)
    assert not lasso_word_accepted(formula, [(), *word[:1]], [()], ws.aps) or len(word) == 1
    hard = np.min([ob.distance(xy) - ob.keep_out(relaxed=True) for ob in ws.obstacles], axis=0)
    assert hard.min() > 0


def test_blocked_span_is_only_blocked_for_the_blocked_span():
    site = ROOT / "workspaces" / "blocked_span.yaml"
    assert check(site, spec_file=ROOT / "specs" / "inspect_span1.ltl").classification == (
        "feasible")
    blocked = check(site, formula="G !obs & F (span2_start & (span2 U span2_end))")
    assert blocked.classification == "infeasible"
    # the reason names what stands in the way: the tree, not the towers or the conductor
    assert "without tree" in blocked.reason
    assert not any(f"without {o}" in blocked.reason for o in ("tower1", "tower2", "line_a"))


def test_recurrent_span_patrol_is_flown_lap_after_lap():
    site = ROOT / "workspaces" / "powerline.yaml"
    r = simulate(site, spec_file=ROOT / "specs" / "patrol_spans.ltl", noise_scale=0, laps=2)
    m = r.metrics[0]
    assert r.plan.suffix_cost > 0 and r.flight.last_lap_start is not None
    assert m.reached and m.spec_satisfied and m.min_clearance >= 0
    # each span is inspected end to end twice: count entries into its _end piece
    ws = r.workspace
    ends = {reg.name: reg for reg in ws.regions if reg.name.endswith("_end")}
    xy = r.rollouts.states[: m.steps, 0, :2]
    for name, region in ends.items():
        inside = region.contains(xy)
        entries = int(np.sum(inside[1:] & ~inside[:-1]))
        assert entries >= 2, name

"""Margins entered only as far as needed (issue 12): a possibly feasible plan minimises its
margin length first, then its cost, against an independent lexicographic Dijkstra over the
networkx product (tests/test_soft_tasks.py, tests/oracle.py)."""

from __future__ import annotations

import itertools
import random
from dataclasses import replace

import numpy as np
import oracle
import pytest
import shapely
from conftest import GAP_WS, compat
from test_soft_tasks import brute_lasso

from ltlplan import robustness
from ltlplan.geometry import tube_regions
from ltlplan.planning import plan
from ltlplan.planning.replan import replan, replan_site
from ltlplan.spec.automaton import buchi
from ltlplan.synth.lasso import optimal_lasso
from ltlplan.synth.lexicographic import lexicographic_lasso
from ltlplan.transys.grid import build_grid
from ltlplan.transys.product import build_product
from ltlplan.workspace import workspace_from_dict

# Two towers whose safety radii overlap across the gap between their physical radii: every
# way right enters a margin. The shortest relaxed path to the goal (top right) crosses the
# lens diagonally; the least-margin plan crosses it straight, where it is narrowest, and then
# climbs: longer, but inside the margin only briefly.
LENS = {
    "bounds": {"x": [0, 8], "y": [0, 4]},
    "grid": {"resolution": 0.25, "connectivity": 8},
    "start": {"x": 0.5, "y": 0.5},
    "obstacles": [{"name": "south", "center": [4, 0], "radius": 1.0, "safety_radius": 2.2},
                  {"name": "north", "center": [4, 4], "radius": 1.0, "safety_radius": 2.2}],
    "regions": [{"name": "goal", "rect": {"min": [6, 3.5], "max": [6.5, 4]}}],
    "spec": "G !obs & F goal",
}

#: LENS with a goal wide enough for the tube (issue 19: a goal is entered the inflation deep,
#: 0.28 m at the defaults, so the 0.5 m goal has no such point), its points that deep still
#: inside north's inflated safety radius only (possibly feasible with the defaults) and
#: holding whole 0.25 m cells (the conservative labels find the plan).
LENS_TUBE = {**LENS, "regions": [{"name": "goal",
                                   "rect": {"min": [5.45, 2.95], "max": [6.55, 4]}}]}


def test_detour_beats_the_diagonal():
    site = compat(LENS)
    result = plan(workspace_from_dict(site))
    assert result.classification == "possibly_feasible"
    margin, cost = brute_lasso(site, LENS["spec"], relaxed=True)
    assert result.margin_length == pytest.approx(margin, abs=1e-6)
    assert result.cost == pytest.approx(cost, abs=1e-9)
    # every shortest relaxed lasso enters more margin than the plan, which costs more
    short_cost, short_margin = brute_lasso(site, LENS["spec"], relaxed=True, cost_first=True)
    assert short_cost < result.cost - 0.1
    assert short_margin > result.margin_length + 1.0
    # and so does the path that leaves the tool: its waypoints keep the detour (a shortcut
    # never enters a margin its grid run keeps out of); shapely measures it here
    path = shapely.LineString([(LENS["start"]["x"], LENS["start"]["y"])]
                              + [(w.x, w.y) for w in result.waypoints])
    zone = shapely.union_all([shapely.Point(o["center"]).buffer(o["safety_radius"], 256)
                              for o in LENS["obstacles"]])
    flown = path.intersection(zone).length
    assert flown < short_margin - 1.0
    assert flown <= result.margin_length + 2 * LENS["grid"]["resolution"]
    entries = {e["obstacle"]: e for e in result.to_dict()["margin_entries"]}
    assert set(entries) == {"north", "south"}
    for name, e in entries.items():
        ob = next(o for o in LENS["obstacles"] if o["name"] == name)
        assert 0 < e["depth"] < ob["safety_radius"] - ob["radius"] and e["length"] > 0


def test_relaxed_replan_enters_the_least_margin_as_a_plan_does():
    """A relaxed replan takes a plan's attempt step: margin length first, then cost. From
    the start of LENS, where the cheapest relaxed lasso enters far more margin than the
    least-margin one, the replan has the brute force's least (margin length, cost), the
    plan's, not the cheapest lasso's, whether it searches the relaxed product only or both."""
    site = compat(LENS)
    ws = workspace_from_dict(site)
    result = plan(ws)
    assert result.classification == "possibly_feasible"
    pose = (LENS["start"]["x"], LENS["start"]["y"], 0.0)
    margin, cost = brute_lasso(site, LENS["spec"], relaxed=True)
    # the two objectives disagree here: a replan by cost alone would fail the checks below
    short_cost, short_margin = brute_lasso(site, LENS["spec"], relaxed=True, cost_first=True)
    assert short_margin > margin + 1.0
    for relaxed_only in (True, False):
        again = replan(replan_site(ws, result), ws.obstacles, pose, [()],
                       relaxed_only=relaxed_only)
        assert again.classification == "possibly_feasible" and again.relaxed
        assert again.verification is not None and again.verification.ok
        assert again.margin_length == pytest.approx(margin, abs=1e-6)
        assert again.cost == pytest.approx(cost, abs=1e-9)
        assert (again.margin_length, again.cost) == (pytest.approx(result.margin_length),
                                                     pytest.approx(result.cost))
        assert short_cost < again.cost - 0.1 and short_margin > again.margin_length + 1.0


def test_defaults_margin_is_the_conservative_labels():
    """With conservative labels and inflation the margin is what those labels say: the
    reported length is the one recomputed along the run from the inflated safety-radius
    grid, and no lasso of the relaxed product enters less (the plain cheapest one more)."""
    result = plan(workspace_from_dict(LENS_TUBE))
    assert result.classification == "possibly_feasible" and result.inflate > 0
    polarity = {"obs": -1, "goal": 1}
    # the site as the planner reads it (issue 19): both inflations, the goal through the tube
    ws = robustness.inflated(result.workspace, result.inflate, hard=result.inflate_hard)
    ws = replace(ws, resolution=result.grid["resolution"],
                 regions=tube_regions(ws.regions, polarity, result.inflate))
    safe, relaxed = build_grid(ws, False, polarity), build_grid(ws, True, polarity)
    names = {"north", "south"}
    margin = np.array([bool(safe.labels(c) & names) and not relaxed.labels(c) & names
                       for c in range(safe.num_cells)])
    run = [(p.x, p.y) for p in result.prefix + result.suffix[:1]]
    res = relaxed.resolution
    cells = [int((y - relaxed.ymin) // res) * relaxed.nx + int((x - relaxed.xmin) // res)
             for x, y in run]
    along = sum(np.hypot(x1 - x0, y1 - y0) for (x0, y0), (x1, y1), c in
                zip(run, run[1:], cells) if margin[c])
    assert result.margin_length == pytest.approx(along, abs=1e-9)
    product = build_product(relaxed, buchi(LENS["spec"]))
    plain, _ = optimal_lasso(product)
    lex, _ = lexicographic_lasso(product, margin)
    assert lex.margin_length == pytest.approx(result.margin_length, abs=1e-9)
    states = list(plain.prefix) + [plain.suffix[0]]
    plain_margin = sum(product.matrix[a, b] for a, b in itertools.pairwise(states)
                       if margin[a // product.num_q])
    assert plain_margin > result.margin_length


def test_gap_site_margin_length():
    site = compat(GAP_WS)
    result = plan(workspace_from_dict(site))
    margin, cost = brute_lasso(site, GAP_WS["spec"], relaxed=True)
    assert result.classification == "possibly_feasible"
    assert (result.margin_length, result.cost) == (pytest.approx(margin, abs=1e-6),
                                                   pytest.approx(cost, abs=1e-9))


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("formula", ["G !obs & F goal", "G !obs & G F goal & G F !goal"])
def test_alpha_zero_margin_first_is_the_brute_force(formula):
    """At alpha = 0 only the prefix counts, and a candidate without a cycle must stay out
    of the lexicographic search (its bound infinite, never 0 * inf = nan): margin length and
    cost are still the brute force's."""
    site = compat(LENS)
    result = plan(workspace_from_dict(site), formula=formula, alpha=0.0)
    assert result.classification == "possibly_feasible"
    margin, cost = brute_lasso(site, formula, relaxed=True, alpha=0.0)
    assert result.margin_length == pytest.approx(margin, abs=1e-6)
    assert result.cost == pytest.approx(cost, abs=1e-9)


@pytest.mark.parametrize("seed", range(12))
def test_random_possibly_feasible_sites(seed):
    """Random towers across a strip, random goals and recurrences, alpha random: wherever
    the site is possibly feasible, margin length and cost agree with the brute force."""
    rng = random.Random(9100 + seed)
    towers = [{"name": f"t{k}", "center": [rng.uniform(2, 4), y],
               "radius": rng.uniform(0.3, 0.6), "safety_radius": rng.uniform(1.0, 1.6)}
              for k, y in enumerate(sorted(rng.uniform(0, 3) for _ in range(rng.randint(2, 3))))]
    site = compat({"bounds": {"x": [0, 6], "y": [0, 3]},
                   "grid": {"resolution": 0.5, "connectivity": rng.choice([4, 8])},
                   "start": {"x": 0.25, "y": rng.choice([0.25, 1.25, 2.75])},
                   "obstacles": towers,
                   "regions": [{"name": "a", "rect": {"min": [5, 0], "max": [6, 1]}},
                               {"name": "b", "rect": {"min": [5, 2], "max": [6, 3]}}]})
    formula = rng.choice(["G !obs & F a", "G !obs & G F a & G F b", "G !obs & F (a & F b)"])
    alpha = rng.choice([0.5, 1.0, 2.0])
    if "obs" in oracle.cell_labels(site, False)[oracle.start_cell(site)]:
        pytest.skip("the start lies in a safety radius")
    kind = oracle.classify(site, formula)
    result = plan(workspace_from_dict(site), formula=formula, alpha=alpha)
    assert result.classification == kind
    if kind != "possibly_feasible":
        return
    margin, cost = brute_lasso(site, formula, relaxed=True, alpha=alpha)
    assert result.margin_length == pytest.approx(margin, abs=1e-6)
    assert result.cost == pytest.approx(cost, abs=1e-9)

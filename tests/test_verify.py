"""The verifier of continuous paths (issue 8, item 1) against independent recomputations:
dense sampling through ``labels_at``, shapely's distances and buffers, Spot itself."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point

from ltlplan.exceptions import InputError
from ltlplan.geometry import labels_at, segment_samples
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.verify import (
    lasso_letters,
    letter_runs,
    margin_entries,
    path_clearance,
    path_letters,
    verify_lasso,
    word_accepted,
)
from ltlplan.spec.automaton import buchi
from ltlplan.workspace import workspace_from_dict

PROPERTY = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])

# ================================================================ random sites and paths



def lattice(lo: float, hi: float):
    """Coordinates on a 1e-5 m lattice: none subnormal, yet corners and edges can meet."""
    return st.floats(lo, hi).map(lambda v: round(v, 5))


coord = lattice(0.0, 10.0)
line_coord = coord.map(lambda v: v + 5e-6)
radius = st.floats(0.2, 1.5)


@st.composite
def polygon(draw):
    """A simple polygon: star-shaped around a centre, convex or not."""
    cx, cy = draw(coord), draw(coord)
    n = draw(st.integers(3, 7))
    angles = np.sort(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n,
                                   unique=True)))
    if np.ptp(angles) < 1.0:
        angles = np.linspace(0, 2 * math.pi, n, endpoint=False)
    radii = draw(st.lists(st.floats(0.3, 2.5), min_size=n, max_size=n))
    pts = [[cx + r * math.cos(a), cy + r * math.sin(a)] for a, r in zip(angles, radii)]
    if not shapely.Polygon(pts).is_valid or shapely.Polygon(pts).area < 1e-3:
        return [[cx, cy], [cx + 1, cy], [cx, cy + 1]]
    return pts


@st.composite
def site(draw):
    """A workspace with point obstacles, area obstacles, lines, corridors, discs, rects and
    polygons, all in [0, 10]^2, the start far away in a corner."""
    data = {"bounds": {"x": [-10, 20], "y": [-10, 20]}, "grid": {"resolution": 1.0},
            "start": {"x": -9.5, "y": -9.5}}
    obstacles = []
    for k in range(draw(st.integers(0, 4))):
        r = draw(radius)
        obstacles.append({"name": f"o{k}", "center": [draw(coord), draw(coord)], "radius": r,
                          "safety_radius": r + draw(st.floats(0.0, 1.0))})
    for k in range(draw(st.integers(0, 2))):  # area obstacles: a wood, a building
        obstacles.append({"name": f"w{k}", "polygon": draw(polygon()),
                          "safety_buffer": draw(st.floats(0.05, 1.0))})
    lines, inspections = [], []
    for k in range(draw(st.integers(0, 2))):
        # off the paths' lattice: a corridor built on a line has zero-width spikes back to
        # the line (reported), and a leg along them reads a different word at every rounding
        pts = draw(st.lists(st.tuples(line_coord, line_coord), min_size=2, max_size=4,
                            unique=True).filter(lambda p: LineString(p).length > 0.1))
        clearance = draw(st.floats(0.2, 1.0))
        lines.append({"name": f"l{k}", "points": [list(p) for p in pts],
                      "clearance": clearance})
        if draw(st.booleans()) and LineString(pts).length > 2.0:
            width = draw(st.floats(0.3, 1.0))
            inspections.append({"name": f"c{k}", "line": f"l{k}", "from": 0.0, "to": 1.0,
                                "width": width, "side": draw(st.sampled_from(["left", "right"])),
                                "standoff": clearance + width / 2 + draw(st.floats(0.0, 1.0))})
    regions = []
    for k in range(draw(st.integers(0, 4))):
        kind = draw(st.sampled_from(["disc", "rect", "polygon"]))
        if kind == "disc":
            shape = {"center": [draw(coord), draw(coord)], "radius": draw(st.floats(0.2, 2.5))}
        elif kind == "rect":
            x, y = draw(coord), draw(coord)
            shape = {"min": [x, y], "max": [x + draw(st.floats(0.2, 3.0)),
                                            y + draw(st.floats(0.2, 3.0))]}
        else:
            shape = draw(polygon())
        regions.append({"name": f"r{k}", kind: shape})
    data.update(obstacles=obstacles, lines=lines, regions=regions)
    try:
        ws = workspace_from_dict({**data, "inspections": inspections})
    except InputError:  # a corridor too short for its width: the site without it
        ws = workspace_from_dict(data)
    return ws


path_point = st.tuples(lattice(-1.0, 11.0), lattice(-1.0, 11.0))
path = st.lists(path_point, min_size=1, max_size=8)


def inflated(ws, inflate: float):
    return [dataclasses.replace(o, radius=o.radius + inflate,
                                safety_radius=o.safety_radius + inflate) for o in ws.obstacles]


def sampled_word(ws, points, step, closed=False, relaxed=False, inflate=0.0):
    """The collapsed word of ``labels_at`` at points at most ``step`` apart along the path."""
    pts = np.asarray(points, dtype=float)
    if closed:
        pts = np.vstack([pts, pts[:1]])
    chunks = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        samples, _ = segment_samples(a, b[None, :], step)
        samples[-1] = b  # p + 1 (q - p) may round off q
        chunks.append(samples[1:])
    samples = np.vstack(chunks)
    if closed and len(pts) > 1:
        samples = samples[:-1]  # the first point is read once, at the start
    word = []
    for labels in labels_at(inflated(ws, inflate), ws.regions, samples, relaxed):
        letter = frozenset(labels)
        if not word or word[-1] != letter:
            word.append(letter)
    return word


def is_subsequence(short, long) -> bool:
    it = iter(long)
    return all(any(x == y for y in it) for x in short)


# ================================================================ (a) the exact word


@settings(PROPERTY, max_examples=150)
@given(site(), st.lists(path_point, min_size=2, max_size=8), st.booleans(), st.booleans(),
       st.sampled_from([0.0, 0.0, 0.3]))
def test_exact_word_matches_dense_sampling(ws, points, closed, relaxed, inflate):
    step = 0.004
    runs = letter_runs(ws, points, closed, relaxed, inflate)
    exact = [a for a, _ in runs]
    assert all(a != b for a, b in itertools.pairwise(exact))
    sampled = sampled_word(ws, points, step, closed, relaxed, inflate)
    assert is_subsequence(sampled, exact), (sampled, exact)
    if all(length > 1.01 * step for _, length in runs):
        event(f"sampling cannot miss a letter; {min(len(exact), 4)}+ letters")
        assert sampled == exact
    else:
        event("a letter shorter than the sampling step")
    # the run lengths add up to the path's length
    pts = list(points) + (list(points[:1]) if closed else [])
    total = LineString(pts).length if len(pts) > 1 else 0.0
    assert sum(m for _, m in runs) == pytest.approx(total, abs=1e-9)


@settings(PROPERTY, max_examples=60)
@given(site(), path, path)
def test_lasso_word_is_the_unrolled_path_word(ws, prefix, suffix):
    """``prefix (cycle)^k`` collapsed is the exact word of the path flown k laps: the
    junction and the seam are where the lasso convention could go wrong."""
    start = prefix[0]
    pre, cycle = lasso_letters(ws, start, prefix[1:], suffix)
    for laps in (1, 3):
        unrolled = [start, *prefix[1:], *(suffix * laps), suffix[0]]
        expected = pre + cycle * laps + [cycle[0]]
        collapsed = [a for k, a in enumerate(expected) if k == 0 or expected[k - 1] != a]
        assert path_letters(ws, unrolled) == collapsed
    assert all(a != b for a, b in zip(pre + cycle, (pre + cycle)[1:]))
    assert len(cycle) == 1 or cycle[-1] != cycle[0]


# ================================================================ (b) clearance


def _shapely_clearance(ws, points, attr):
    line = LineString(points) if len(points) > 1 else Point(points[0])
    values = [shapely.distance(line, o.geometry) - getattr(o, attr) for o in ws.obstacles]
    return min(values) if values else math.inf


@settings(PROPERTY, max_examples=150)
@given(site(), path, st.booleans())
def test_clearance_is_shapely_distance_minus_radius(ws, points, closed):
    clear = path_clearance(ws, points, closed)
    pts = list(points) + (list(points[:1]) if closed and len(points) > 1 else [])
    assert clear.value == pytest.approx(_shapely_clearance(ws, pts, "safety_radius"), abs=1e-9)
    assert clear.physical == pytest.approx(_shapely_clearance(ws, pts, "radius"), abs=1e-9)
    if not ws.obstacles:
        assert clear.obstacle is None and clear.leg is None
        return
    # the leg and obstacle named are where that minimum is reached
    ends = pts if len(pts) > 1 else pts * 2
    leg = LineString(ends[clear.leg:clear.leg + 2])
    ob = next(o for o in ws.obstacles if o.name == clear.obstacle)
    assert shapely.distance(leg, ob.geometry) - ob.safety_radius == pytest.approx(
        clear.value, abs=1e-9)


# ================================================================ (c) margins


@settings(PROPERTY, max_examples=150)
@given(site(), st.lists(path_point, min_size=2, max_size=8))
def test_margins_against_shapely_buffers(ws, points):
    line = LineString(points)
    pts = np.asarray(points, dtype=float)
    legs = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
    entries = {e.obstacle: e for e in margin_entries(ws, points)}
    assert [e.depth for e in entries.values()] == sorted(
        (e.depth for e in entries.values()), reverse=True)
    half_step = math.pi / 2 / 256 / 2  # a buffer's vertices lie on its arcs, 256 a quarter
    for o in ws.obstacles:
        depth = o.safety_radius - shapely.distance(line, o.geometry)
        if abs(depth) < 1e-9:
            continue  # grazing: either answer is right to rounding
        assert (o.name in entries) == (depth > 0)
        if depth <= 0:
            continue
        entry = entries[o.name]
        assert entry.depth == pytest.approx(depth, abs=1e-9)
        inner = o.geometry.buffer(o.safety_radius, quad_segs=256)
        outer = o.geometry.buffer(o.safety_radius / math.cos(half_step), quad_segs=256)
        # leg by leg: a path flying back over itself is inside twice as long
        inside_inner = float(shapely.length(shapely.intersection(legs, inner)).sum())
        inside_outer = float(shapely.length(shapely.intersection(legs, outer)).sum())
        # (1e-6: GEOS places a round join's vertices a little inside the circle)
        assert inside_inner - 1e-6 <= entry.length <= inside_outer + 1e-6
        assert entry.length == pytest.approx(inside_inner, abs=2e-2)


# ================================================================ (d) acceptance, by Spot


def _spot_accepts(formula: str, prefix, cycle, aps) -> bool:
    """Spot's own answer, the word spelled here rather than by ltlplan."""
    import spot

    aut = spot.translate(formula)

    def letter(a):
        return " & ".join(ap if ap in a else f"!{ap}" for ap in aps)

    text = "; ".join([letter(a) for a in prefix]
                     + ["cycle{" + "; ".join(letter(a) for a in cycle) + "}"])
    return bool(aut.intersects(spot.parse_word(text, aut.get_dict()).as_automaton()))


def _pole_site(pole_y: float):
    """A 2 m grid: cell centres (1, 1) and (5, 1); a pole whose safety disc (0.9 m) holds
    no cell centre, at distance ``pole_y - 1`` from the leg between them."""
    return workspace_from_dict({
        "bounds": {"x": [0, 6], "y": [0, 4]}, "grid": {"resolution": 2.0},
        "start": {"x": 1, "y": 1},
        "obstacles": [{"name": "pole", "center": [3, pole_y], "radius": 0.3,
                       "safety_radius": 0.9}],
        "regions": [{"name": "goal", "rect": {"min": [4, 0], "max": [6, 2]}}]})


@pytest.mark.parametrize("pole_y, accepted", [(1.7, False), (1.95, True)])
def test_a_leg_clipping_a_pole_between_cell_centres(pole_y, accepted):
    ws = _pole_site(pole_y)
    for formula in ("G !obs & F goal", "G !pole & F goal"):
        v = verify_lasso(ws, formula, (1, 1), [], [(5, 1)])
        pre, cycle = v.letters
        assert v.word is accepted
        assert _spot_accepts(formula, pre, cycle, ws.aps) is accepted
        assert word_accepted(buchi(formula), pre, cycle, ws.aps) is accepted
        assert (v.clearance >= 0) is accepted
        assert v.ok is accepted
    if not accepted:
        assert v.leg == 0 and v.nearest == "pole"
        assert v.message().startswith("leg 0 (1, 1)->(5, 1) passes 0.20 m inside obstacle "
                                      "pole's safety radius")
        assert [e.obstacle for e in v.margins] == ["pole"]
        assert v.to_dict()["word"] is False


@pytest.mark.parametrize("lift, accepted", [(0.0, True), (1e-9, False)])
def test_grazing_a_closed_region_is_a_letter(lift, accepted):
    """The leg on y = x - 1 meets the goal square only at its corner (2, 1): a letter of
    length 0, and F goal holds; lifted by 1e-9 m it misses."""
    ws = workspace_from_dict({
        "bounds": {"x": [0, 4], "y": [0, 4]}, "grid": {"resolution": 1.0},
        "start": {"x": 0, "y": 2},
        "regions": [{"name": "goal", "rect": {"min": [2, 0], "max": [3, 1]}}]})
    v = verify_lasso(ws, "F goal", (1, lift), [], [(3, 2 + lift)])
    assert _spot_accepts("F goal", *v.letters, ws.aps) is accepted
    assert v.word is accepted
    runs = letter_runs(ws, [(1, lift), (3, 2 + lift)])
    assert ([a for a, _ in runs] == [frozenset(), frozenset({"goal"}), frozenset()]) is accepted
    assert sum(m for _, m in runs) == pytest.approx(2 * math.sqrt(2))


@pytest.mark.parametrize("y, accepted", [(2.0, True), (2.0 - 1e-9, False)])
def test_grazing_an_open_safety_disc_is_no_letter(y, accepted):
    ws = workspace_from_dict({
        "bounds": {"x": [-3, 3], "y": [-3, 3]}, "grid": {"resolution": 1.0},
        "start": {"x": -2, "y": 2.5},
        "obstacles": [{"name": "t", "center": [0, 0], "radius": 1.0, "safety_radius": 2.0}]})
    v = verify_lasso(ws, "G !obs", (-2, y), [(2, y)], [(2, 2.5)])
    assert v.word is accepted
    assert _spot_accepts("G !obs", *v.letters, ws.aps) is accepted


@settings(PROPERTY, max_examples=80)
@given(st.sampled_from(["G !obs & F goal", "G F goal & G F base", "!goal U base",
                        "F G base", "G (goal -> X base)", "F (goal & F (base & F goal))"]),
       st.lists(st.sets(st.sampled_from(["goal", "base", "obs"])), max_size=4),
       st.lists(st.sets(st.sampled_from(["goal", "base", "obs"])), min_size=1, max_size=4))
def test_word_acceptance_agrees_with_spot(formula, prefix, cycle):
    """Every way the verifier judges a word (text, Spot formula, Spec-like object, the
    planner's plain automaton) agrees with Spot's own answer."""
    aps = ["base", "goal", "obs"]
    prefix = [frozenset(a) for a in prefix]
    cycle = [frozenset(a) for a in cycle]
    expected = _spot_accepts(formula, prefix, cycle, aps)
    parsed = spot_tool.parse_formula(formula)
    spec_like = type("SpecLike", (), {"formula": parsed})()
    for given_as in (formula, parsed, spec_like, buchi(formula)):
        assert word_accepted(given_as, prefix, cycle, aps) is expected


# ================================================================ the verdict's parts


def test_relaxed_judges_physical_radii():
    """Between two towers 1.5 m of physical gap, inside both safety radii: the word with
    safety radii is rejected, with physical radii accepted, and ``ok`` follows it."""
    ws = workspace_from_dict({
        "bounds": {"x": [0, 6], "y": [0, 2]}, "grid": {"resolution": 0.5},
        "start": {"x": 0.5, "y": 1.0},
        "obstacles": [{"name": "south", "center": [3, 0], "radius": 0.25, "safety_radius": 1.25},
                      {"name": "north", "center": [3, 2], "radius": 0.25,
                       "safety_radius": 1.25}],
        "regions": [{"name": "goal", "rect": {"min": [5, 0], "max": [6, 2]}}]})
    strict = verify_lasso(ws, "G !obs & F goal", (0.5, 1), [], [(5.5, 1)])
    relaxed = verify_lasso(ws, "G !obs & F goal", (0.5, 1), [], [(5.5, 1)], relaxed=True)
    assert not strict.word and not strict.ok
    assert relaxed.word and relaxed.ok
    assert relaxed.clearance == pytest.approx(-0.25)
    assert relaxed.physical_clearance == pytest.approx(0.75)
    assert {e.obstacle for e in relaxed.margins} == {"south", "north"}
    short = verify_lasso(ws, "G !obs & F goal", (0.5, 1), [], [(5.5, 1)], relaxed=True,
                         required=1.0)
    assert not short.ok and "physical radius + inflation" in short.message()


def test_a_leg_deep_inside_an_area_obstacle():
    """A leg 5 m inside a wood is far from every ring edge: still in its AP, at distance 0,
    and inside its safety buffer all along."""
    ws = workspace_from_dict({
        "bounds": {"x": [0, 40], "y": [0, 40]}, "grid": {"resolution": 1.0},
        "start": {"x": 1, "y": 1},
        "obstacles": [{"name": "wood", "polygon": [[10, 10], [30, 10], [30, 30], [10, 30]],
                       "safety_buffer": 2.0}]})
    wood = ws.obstacles[0]
    for points in ([(20, 15), (20, 25)], [(5, 20), (35, 20)], [(1, 1), (5, 5), (20, 20)]):
        line = LineString(points)
        assert path_letters(ws, points) == sampled_word(ws, points, 0.01)
        clear = path_clearance(ws, points)
        assert clear.value == pytest.approx(shapely.distance(line, wood.geometry) - 2.0)
        [entry] = margin_entries(ws, points)
        assert entry.depth == pytest.approx(2.0)
        inside = line.intersection(wood.geometry.buffer(2.0, quad_segs=256)).length
        assert entry.length == pytest.approx(inside, abs=1e-3)
        v = verify_lasso(ws, "G !obs", points[0], points[1:-1], points[-1:])
        assert not v.word and not v.ok and v.nearest == "wood"


def test_required_clearance_and_inflated_word():
    ws = _pole_site(2.0)  # the leg keeps 0.1 m beyond the safety radius
    v = verify_lasso(ws, "G !obs & F goal", (1, 1), [], [(5, 1)], required=0.25)
    assert v.word and v.clearance == pytest.approx(0.1) and not v.ok
    assert "+ inflation (0.25 m)" in v.message()
    inflated_word = verify_lasso(ws, "G !obs & F goal", (1, 1), [], [(5, 1)], inflate=0.25)
    assert not inflated_word.word


def test_no_obstacles_and_hovering():
    ws = workspace_from_dict({"bounds": {"x": [0, 2], "y": [0, 2]}, "grid": {"resolution": 1},
                              "start": {"x": 0.5, "y": 0.5},
                              "regions": [{"name": "goal", "disc": {"center": [1.5, 1.5],
                                                                    "radius": 0.3}}]})
    v = verify_lasso(ws, "F G goal", (0.5, 0.5), [(1.5, 1.5)], [(1.5, 1.5)])
    assert v.ok and v.clearance == math.inf and v.nearest is None
    assert v.letters == ((frozenset(),), (frozenset({"goal"}),))
    assert v.to_dict()["clearance"] is None
    assert LassoPath((0, 0), (), ((1, 1),)).lap() == [(0.0, 0.0), (1.0, 1.0), (1.0, 1.0)]


# ================================================================ (e) a shipped plan


def test_shipped_plan_verifies():
    from ltlplan.planning import plan

    result = plan("workspaces/paper_fig1.yaml")
    ws = result.workspace
    prefix, suffix = result.path.prefix, result.path.cycle
    v = verify_lasso(ws, result.spec, ws.start[:2], prefix, suffix)
    assert v.word and v.clearance > 0 and v.ok, v.message()
    assert v.margins == ()
    # the same verdict from the formula text and from the planner's automaton
    assert verify_lasso(ws, result.formula, ws.start[:2], prefix, suffix).word
    assert verify_lasso(ws, buchi(result.formula), ws.start[:2], prefix, suffix).word
    assert v.clearance == pytest.approx(
        _shapely_clearance(ws, LassoPath(ws.start[:2], prefix, suffix).lap(), "safety_radius"))

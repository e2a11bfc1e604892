"""ltlplan's optimal lasso against an independent networkx brute force (tests/oracle.py).

Random small workspaces x formula templates x alpha: the cost must equal the oracle's, the
listed run must be a legal lasso of the product whose costs add up, and Spot must accept the
run's word.
"""

from __future__ import annotations

import itertools
import math

import oracle
import pytest
from conftest import BASE_WS
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from ltlplan.exceptions import InputError
from ltlplan.planning import plan
from ltlplan.workspace import workspace_from_dict

TOL = 1e-9

# {a}, {b}: region names (maybe equal); {o}: an obstacle name, or 'obs' when there is none.
TEMPLATES = [
    "G F {a} & G F {b}",  # recurrence
    "G !obs & G F {a} & G F {b}",  # safe recurrence
    "!{b} U {a}",  # ordering
    "F({a} & F {b})",  # sequencing
    "G !obs & F({a} & F {b})",  # safe sequencing
    "G !obs & F {a}",  # safety + reach
    "G !{b} & F {a}",  # reach-avoid with a region
    "G !{o} & F {a}",  # reach-avoid with one obstacle
    "F G {a}",  # persistence
    "G !obs & F G {a}",
    "F {a} & G !{a}",  # unsatisfiable
    "G !obs & F obs",  # unsatisfiable
    "F {o}",  # reach an obstacle (allowed: the formula does not forbid it)
    "G({a} -> X !{a}) & G F {a}",  # no hovering inside a
    "F({a} & X X {b})",
    "G !obs & (!{a} U {b}) & F G !{b}",
]
ALPHAS = [0.5, 1.0, 2.0]


def _quarter(draw, lo: float, hi: float) -> float:
    """A multiple of 0.25 in [lo, hi] (lo and hi are multiples of 0.25)."""
    n = round((hi - lo) * 4)
    return lo + 0.25 * draw(st.integers(0, n))


@st.composite
def workspaces(draw, min_cells=3, max_cells=7, resolutions=(1.0, 0.5), max_obstacles=2):
    res = draw(st.sampled_from(resolutions))
    nx_ = draw(st.integers(min_cells, max_cells))
    ny_ = draw(st.integers(min_cells, max_cells))
    xmin = draw(st.sampled_from([0.0, -1.0, 2.5]))
    ymin = draw(st.sampled_from([0.0, -2.0, 1.5]))
    xmax, ymax = xmin + nx_ * res, ymin + ny_ * res
    obstacles = []
    for k in range(draw(st.integers(0, max_obstacles))):
        radius = draw(st.sampled_from([0.25, 0.5, 0.75, 1.0]))
        margin = draw(st.sampled_from([0.0, 0.25, 0.5, 0.75]))
        obstacles.append({
            "name": f"t{k}",
            "center": [_quarter(draw, xmin, xmax), _quarter(draw, ymin, ymax)],
            "radius": radius,
            "safety_radius": radius + margin,
        })
    regions = []
    for k, name in enumerate(["a", "b", "c"][: draw(st.integers(1, 3))]):
        if draw(st.booleans()):
            shape = {"disc": {
                "center": [_quarter(draw, xmin, xmax), _quarter(draw, ymin, ymax)],
                "radius": draw(st.sampled_from([0.25, 0.5, 0.75, 1.0, 1.25, 1.5])),
            }}
        else:
            x0 = _quarter(draw, xmin, xmax - 0.25)
            y0 = _quarter(draw, ymin, ymax - 0.25)
            x1 = _quarter(draw, x0 + 0.25, min(xmax, x0 + 3))
            y1 = _quarter(draw, y0 + 0.25, min(ymax, y0 + 3))
            shape = {"rect": {"min": [x0, y0], "max": [x1, y1]}}
        regions.append({"name": name, **shape})
    sx, sy = _quarter(draw, xmin, xmax), _quarter(draw, ymin, ymax)
    for o in obstacles:
        cx, cy = o["center"]
        assume((sx - cx) ** 2 + (sy - cy) ** 2 >= o["safety_radius"] ** 2)
    # ltlplan refuses a start whose *cell centre* is in a safety margin (not in the contract;
    # see test_start_cell_centre_in_margin_follows_contract), so keep such sites out of here.
    ci = min(max(math.floor((sx - xmin) / res), 0), nx_ - 1)
    cj = min(max(math.floor((sy - ymin) / res), 0), ny_ - 1)
    ccx, ccy = xmin + (ci + 0.5) * res, ymin + (cj + 0.5) * res
    for o in obstacles:
        cx, cy = o["center"]
        assume((ccx - cx) ** 2 + (ccy - cy) ** 2 >= o["safety_radius"] ** 2)
    data = {
        "bounds": {"x": [xmin, xmax], "y": [ymin, ymax]},
        "grid": {"resolution": res, "connectivity": draw(st.sampled_from([4, 8]))},
        "start": {"x": sx, "y": sy, "theta": 0.0},
        "obstacles": obstacles,
        "regions": regions,
    }
    return workspace_from_dict(data, "<hypothesis>")


@st.composite
def formulas(draw, ws, templates=TEMPLATES):
    names = [r.name for r in ws.regions]
    obstacles = [o.name for o in ws.obstacles] or ["obs"]
    template = draw(st.sampled_from(templates))
    return template.format(
        a=draw(st.sampled_from(names)), b=draw(st.sampled_from(names)),
        o=draw(st.sampled_from(obstacles)),
    )


# --------------------------------------------------------------------------- checks


def _close(a, b) -> bool:
    return math.isclose(a, b, rel_tol=TOL, abs_tol=TOL)


def _cell_of_point(ws, p):
    xmin, _, ymin, _ = ws.bounds
    i = round((p.x - xmin) / ws.resolution - 0.5)
    j = round((p.y - ymin) / ws.resolution - 0.5)
    assert _close(oracle.centre(ws, (i, j))[0], p.x) and _close(oracle.centre(ws, (i, j))[1], p.y), (
        f"run point ({p.x}, {p.y}) is not a cell centre"
    )
    return (i, j)


def _move_cost(ws, c, n) -> float:
    for m, w in oracle.moves(ws, c):
        if m == n:
            return w
    raise AssertionError(f"{c} -> {n} is not a move of the grid")


def check_run(ws, formula, result, relaxed):
    """The listed run is a legal lasso whose costs and labels follow the contract."""
    prefix = [_cell_of_point(ws, p) for p in result.prefix]
    suffix = [_cell_of_point(ws, p) for p in result.suffix]
    assert suffix, "a plan must have a non-empty suffix"
    run = prefix + suffix
    assert run[0] == oracle.start_cell(ws), "the run must start at the start cell"

    labels = oracle.cell_labels(ws, relaxed)
    for p, c in zip((*result.prefix, *result.suffix), run):
        assert tuple(p.labels) == tuple(sorted(p.labels)), "labels must be sorted"
        assert frozenset(p.labels) == labels[c], (
            f"labels at {c} = {sorted(p.labels)}, contract says {sorted(labels[c])}"
        )

    prefix_cost = sum(_move_cost(ws, a, b) for a, b in itertools.pairwise(prefix))
    if prefix:
        prefix_cost += _move_cost(ws, prefix[-1], suffix[0])
    suffix_cost = sum(_move_cost(ws, a, b) for a, b in itertools.pairwise(suffix))
    suffix_cost += _move_cost(ws, suffix[-1], suffix[0])
    assert _close(result.prefix_cost, prefix_cost), (result.prefix_cost, prefix_cost)
    assert _close(result.suffix_cost, suffix_cost), (result.suffix_cost, suffix_cost)
    assert _close(result.cost, result.prefix_cost + result.alpha * result.suffix_cost)

    # The lasso splits at an accepting product state a = (suffix[0], q): prefix = dist(init, a),
    # suffix = the shortest cycle through a.
    table = oracle.lasso_table(ws, formula, relaxed)
    assert any(
        cell == suffix[0] and _close(d, result.prefix_cost) and _close(cyc, result.suffix_cost)
        for (cell, _q), (d, cyc) in table.items()
    ), "no accepting product state at suffix[0] has this prefix/suffix cost"

    # Spot accepts the run's word; the negated formula does not (the check can fail).
    aps = oracle.all_aps(ws)
    word = oracle.lasso_word(
        [p.labels for p in result.prefix], [p.labels for p in result.suffix], aps
    )
    assert oracle.accepts(formula, word), f"Spot rejects the plan's word {word}"
    assert not oracle.accepts(f"!({formula})", word), f"!({formula}) accepts {word}"


def _collapse(seq):
    out = []
    for x in seq:
        if not out or out[-1] != x:
            out.append(x)
    return out


def check_waypoints(ws, result):
    """Waypoints keep every label change of the run, and, when the run keeps out of every
    safety radius, their straight segments do too (a grid step may clip by res/sqrt 2)."""
    run = [*result.prefix, *result.suffix]
    wps = list(result.waypoints)
    assert wps, "a plan must have waypoints"
    for w in wps:
        assert w.phase in ("prefix", "suffix")
        assert frozenset(w.labels) == oracle.labels_of_points(ws, [(w.x, w.y)], result.relaxed)[0]
    phases = [w.phase for w in wps]
    assert phases == sorted(phases), "prefix waypoints must come before suffix waypoints"
    want = _collapse([tuple(p.labels) for p in run])
    want_closed = _collapse([tuple(p.labels) for p in [*run, result.suffix[0]]])
    got = _collapse([tuple(w.labels) for w in wps])
    assert got in (want, want_closed), f"waypoint labels {got} lose label changes of {want}"

    if result.relaxed or any(oracle.OBS in p.labels for p in run):
        return
    res = ws.resolution
    for p, q in itertools.pairwise(wps):
        step = math.hypot(q.x - p.x, q.y - p.y)
        grid_step = step <= res * math.sqrt(2) + 1e-9
        for o in ws.obstacles:
            d = _segment_distance(o.center, (p.x, p.y), (q.x, q.y))
            allowed = o.safety_radius - (res / math.sqrt(2) if grid_step else 0.0)
            assert d >= allowed - 1e-9, (
                f"segment ({p.x}, {p.y})-({q.x}, {q.y}) comes {d:.4f} from {o.name}, "
                f"safety radius {o.safety_radius}"
            )


def _segment_distance(c, a, b) -> float:
    ax, ay = a
    bx, by = b
    cx, cy = c
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    t = 0.0 if den == 0 else max(0.0, min(1.0, ((cx - ax) * dx + (cy - ay) * dy) / den))
    return math.hypot(ax + t * dx - cx, ay + t * dy - cy)


def check_against_oracle(ws, formula, alpha):
    result = plan(ws, formula=formula, alpha=alpha)
    safe = oracle.optimal_cost(ws, formula, alpha)
    relaxed = oracle.optimal_cost(ws, formula, alpha, relaxed=True)
    if safe is not None:
        expected, cls = safe, "feasible"
    elif relaxed is not None:
        expected, cls = relaxed, "possibly_feasible"
    else:
        expected, cls = None, "infeasible"
    assert result.classification == cls, (result.classification, cls, result.reason)
    if expected is None:
        assert result.cost is None and result.prefix_cost is None and result.suffix_cost is None
        assert not result.prefix and not result.suffix
        return result
    assert result.cost is not None
    assert _close(result.cost, expected), f"ltlplan cost {result.cost}, oracle {expected}"
    assert result.relaxed == (cls == "possibly_feasible")
    check_run(ws, formula, result, relaxed=(cls == "possibly_feasible"))
    check_waypoints(ws, result)
    return result


# --------------------------------------------------------------------------- properties

SETTINGS = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.filter_too_much, HealthCheck.too_slow],
    "derandomize": True,
}


@settings(max_examples=150, **SETTINGS)
@given(data=st.data())
def test_cost_matches_oracle(data):
    ws = data.draw(workspaces(), label="workspace")
    formula = data.draw(formulas(ws), label="formula")
    alpha = data.draw(st.sampled_from(ALPHAS), label="alpha")
    event(check_against_oracle(ws, formula, alpha).classification)


@settings(max_examples=25, **SETTINGS)
@given(data=st.data())
def test_larger_sites_waypoints_and_cost(data):
    """Larger grids, where waypoints merge long straight runs, with obstacle-avoiding specs."""
    ws = data.draw(
        workspaces(min_cells=9, max_cells=13, resolutions=(0.5,), max_obstacles=3),
        label="workspace",
    )
    formula = data.draw(
        formulas(ws, ["G !obs & F {a}", "G !obs & G F {a} & G F {b}",
                      "G !obs & F({a} & F {b})"]),
        label="formula",
    )
    alpha = data.draw(st.sampled_from(ALPHAS), label="alpha")
    event(check_against_oracle(ws, formula, alpha).classification)


@st.composite
def walled_sites(draw):
    """A vertical line of towers between the start (left) and region a (right): the towers'
    safety discs often close the passage while their physical discs leave a gap."""
    res = draw(st.sampled_from([0.5, 1.0]))
    nx_, ny_ = draw(st.integers(6, 10)), draw(st.integers(2, 6))
    xmax, ymax = nx_ * res, ny_ * res
    xw = math.floor(xmax / 2 * 4) / 4
    spacing = draw(st.sampled_from([1.0, 1.5, 2.0]))
    radius = draw(st.sampled_from([0.25, 0.5, 0.75]))
    safety = max(radius, spacing / 2 + draw(st.sampled_from([-0.25, 0.0, 0.25, 0.5])))
    y0 = draw(st.sampled_from([0.0, 0.25, 0.5]))
    obstacles = [
        {"name": f"w{k}", "center": [xw, y0 + k * spacing], "radius": radius,
         "safety_radius": safety}
        for k in range(int((ymax - y0) // spacing) + 1)
    ]
    start = (0.25, _quarter(draw, 0, ymax))
    assume(xw - start[0] >= safety + res)
    data = {
        "bounds": {"x": [0, xmax], "y": [0, ymax]},
        "grid": {"resolution": res, "connectivity": draw(st.sampled_from([4, 8]))},
        "start": {"x": start[0], "y": start[1]},
        "obstacles": obstacles,
        "regions": [{"name": "a", "rect": {"min": [xmax - res, 0], "max": [xmax, ymax]}},
                    {"name": "b", "rect": {"min": [0, 0], "max": [res, ymax]}}],
    }
    return workspace_from_dict(data, "<hypothesis>")


@settings(max_examples=50, **SETTINGS)
@given(ws=walled_sites(),
       formula=st.sampled_from(["G !obs & F a", "G !obs & G F a & G F b",
                                "G !w0 & F a", "G !obs & F(a & F b)"]),
       alpha=st.sampled_from(ALPHAS))
def test_walls_relaxation_matches_oracle(ws, formula, alpha):
    """Possibly feasible plans: the relaxed (physical radius) optimum, relaxed labels."""
    event(check_against_oracle(ws, formula, alpha).classification)


# --------------------------------------------------------------------------- fixed examples


def _ws(data):
    return workspace_from_dict(data, "<test>")


@pytest.mark.parametrize("alpha", [0.0, *ALPHAS])
def test_base_site_against_oracle(alpha):
    ws = _ws(BASE_WS)
    for formula in ["G !obs & F goal", "G !obs & G F goal & G F base", "F tower",
                    "!goal U base & F goal", "G !obs & F G goal"]:
        check_against_oracle(ws, formula, alpha)


def test_word_check_can_fail():
    """Sanity of the word check itself: a corrupted word must be rejected."""
    ws = _ws(BASE_WS)
    formula = "G !obs & F goal"
    result = plan(ws, formula=formula)
    aps = oracle.all_aps(ws)
    prefix = [p.labels for p in result.prefix]
    suffix = [p.labels for p in result.suffix]
    assert any("goal" in lab for lab in prefix + suffix)
    assert oracle.accepts(formula, oracle.lasso_word(prefix, suffix, aps))
    strip = [tuple(x for x in lab if x != "goal") for lab in prefix]
    strip_s = [tuple(x for x in lab if x != "goal") for lab in suffix]
    assert not oracle.accepts(formula, oracle.lasso_word(strip, strip_s, aps))
    obs_s = [(*lab, "obs") for lab in suffix]
    assert not oracle.accepts(formula, oracle.lasso_word(prefix, obs_s, aps))
    assert oracle.accepts("!(G !obs & F goal)", oracle.lasso_word(prefix, obs_s, aps))


def test_oracle_hand_computed():
    """The oracle itself on a 3 x 1 corridor: reach 'a' at the far end costs 2 at res 1."""
    ws = _ws({
        "bounds": {"x": [0, 3], "y": [0, 1]},
        "grid": {"resolution": 1, "connectivity": 4},
        "start": {"x": 0.5, "y": 0.5},
        "regions": [{"name": "a", "rect": {"min": [2, 0], "max": [3, 1]}},
                    {"name": "b", "disc": {"center": [0.5, 0.5], "radius": 0.5}}],
    })
    assert oracle.optimal_cost(ws, "F a") == pytest.approx(2.0)
    # back and forth between a and b: prefix 2, cycle 4
    assert oracle.optimal_cost(ws, "G F a & G F b", alpha=0.5) == pytest.approx(2.0 + 2.0)
    assert oracle.optimal_cost(ws, "F a & G !a") is None
    # labels are read on the move out of a cell: X a needs one step, F a with a at start is 0
    assert oracle.optimal_cost(ws, "b & X b") == pytest.approx(0.0)


def test_boundary_labels_inclusive_and_strict():
    """Region boundaries count; an obstacle's safety circle through a centre does not."""
    ws = _ws({
        "bounds": {"x": [0, 4], "y": [0, 1]},
        "grid": {"resolution": 1, "connectivity": 4},
        "start": {"x": 0.5, "y": 0.5},
        # disc boundary through the centre (2.5, 0.5); safety circle through (3.5, 0.5) ... and
        # a Pythagorean 3-4-5 distance: centre (1.5, 0.5) is exactly 1.25 from (2.25, 1.5).
        "obstacles": [{"name": "t", "center": [2.25, 1.5], "radius": 0.5,
                       "safety_radius": 1.25}],
        "regions": [{"name": "a", "disc": {"center": [3.5, 0.5], "radius": 1.0}}],
    })
    labels = oracle.cell_labels(ws)
    assert "a" in labels[(2, 0)] and "t" not in labels[(1, 0)]
    result = plan(ws, formula="F a")
    run = [*result.prefix, *result.suffix]
    got = {(p.x, p.y): frozenset(p.labels) for p in run}
    for (x, y), lab in got.items():
        i, j = int(x - 0.5), int(y - 0.5)
        assert lab == labels[(i, j)], ((x, y), sorted(lab), sorted(labels[(i, j)]))
    check_against_oracle(ws, "F a", 1.0)
    check_against_oracle(ws, "F(t & X !t)", 1.0)


def test_start_cell_centre_in_margin_is_said_not_classified():
    """The pose (0.0, 0.5) is 1.03 m from t (safety 1.0) but the start cell's centre
    (0.25, 0.75) is 0.75 m away, so the start cell is labelled obs/t. That is a grid artefact:
    where it blocks the plan (G !obs) ltlplan says so, naming the start and a finer grid, rather
    than classifying the site; where it does not (F a) the plan is the oracle's, with a warning.
    """
    ws = _ws({
        "bounds": {"x": [0, 1.5], "y": [0, 1.5]},
        "grid": {"resolution": 0.5, "connectivity": 4},
        "start": {"x": 0.0, "y": 0.5},
        "obstacles": [{"name": "t", "center": [1.0, 0.75], "radius": 0.5, "safety_radius": 1.0}],
        "regions": [{"name": "a", "disc": {"center": [0.0, 0.0], "radius": 0.4}}],
    })
    assert "t" in oracle.cell_labels(ws)[oracle.start_cell(ws)]
    with pytest.raises(InputError, match=r"start: .*finer grid"):
        plan(ws, formula="G !obs & F a")
    check_against_oracle(ws, "F a", 1.0)
    assert any("finer grid" in w for w in plan(ws, formula="F a").warnings)


def test_waypoint_check_can_fail():
    """Sanity of check_waypoints: dropping the detour around the tower must be caught."""
    import dataclasses

    ws = _ws(BASE_WS)
    result = plan(ws, formula="G !obs & F goal")
    check_waypoints(ws, result)
    wps = result.waypoints
    cut = dataclasses.replace(result, waypoints=(wps[0], *wps[-2:]))
    # the straight line from (0.25, 0.25) to the goal passes within 0.75 of the tower (3, 2)
    with pytest.raises(AssertionError):
        check_waypoints(ws, cut)

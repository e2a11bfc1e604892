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
from conftest import BASE_WS, COMPAT, compat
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


def _snap(v: float) -> float:
    return round(v * 4) / 4


@st.composite
def polygons(draw, xmin, xmax, ymin, ymax):
    """A star-shaped polygon on the quarter lattice: corners sorted by angle about a centre
    with every angular gap below pi, hence simple (ltlplan refuses self-crossing ones).
    Its edges may pass exactly through cell centres: the oracle and Shapely both decide the
    inclusive boundary exactly on these dyadic coordinates."""
    cx, cy = _quarter(draw, xmin, xmax), _quarter(draw, ymin, ymax)
    steps = draw(st.lists(st.integers(0, 11), min_size=3, max_size=6, unique=True))
    corners = {}
    for k in steps:
        r = draw(st.sampled_from([0.5, 0.75, 1.0, 1.5, 2.0]))
        x, y = _snap(cx + r * math.cos(k * math.pi / 6)), _snap(cy + r * math.sin(k * math.pi / 6))
        if (x, y) != (cx, cy):
            corners.setdefault(round(math.atan2(y - cy, x - cx), 12), (x, y))
    angles = sorted(corners)
    assume(len(angles) >= 3)
    gaps = [b - a for a, b in itertools.pairwise(angles)] + [angles[0] + 2 * math.pi - angles[-1]]
    assume(max(gaps) < math.pi - 1e-9)
    return [list(corners[a]) for a in angles]


def _region(draw, name, xmin, xmax, ymin, ymax, polygon=True) -> dict:
    kind = draw(st.sampled_from(["disc", "rect", "polygon"] if polygon else ["disc", "rect"]))
    if kind == "disc":
        return {"name": name, "disc": {
            "center": [_quarter(draw, xmin, xmax), _quarter(draw, ymin, ymax)],
            "radius": draw(st.sampled_from([0.25, 0.5, 0.75, 1.0, 1.25, 1.5])),
        }}
    if kind == "polygon":
        return {"name": name, "polygon": draw(polygons(xmin, xmax, ymin, ymax))}
    x0 = _quarter(draw, xmin, xmax - 0.25)
    y0 = _quarter(draw, ymin, ymax - 0.25)
    x1 = _quarter(draw, x0 + 0.25, min(xmax, x0 + 3))
    y1 = _quarter(draw, y0 + 0.25, min(ymax, y0 + 3))
    return {"name": name, "rect": {"min": [x0, y0], "max": [x1, y1]}}


def _line(draw, name, xmin, xmax, ymin, ymax) -> dict:
    """A conductor of 1 or 2 segments between lattice points of the bounds."""
    pts = [[_quarter(draw, xmin, xmax), _quarter(draw, ymin, ymax)]]
    for _ in range(draw(st.integers(1, 2))):
        p = [_quarter(draw, xmin, xmax), _quarter(draw, ymin, ymax)]
        assume(p != pts[-1])
        pts.append(p)
    return {"name": name, "points": pts, "clearance": draw(st.sampled_from([0.25, 0.5]))}


def _start(draw, data) -> dict:
    """A start outside every keep-out whose cell centre is outside too: ltlplan refuses a
    start whose *cell centre* is in a safety margin (not in the contract; see
    test_start_cell_centre_in_margin_is_said_not_classified), so such sites stay out."""
    (xmin, xmax), (ymin, ymax) = data["bounds"]["x"], data["bounds"]["y"]
    sx, sy = _quarter(draw, xmin, xmax), _quarter(draw, ymin, ymax)
    data["start"] = {"x": sx, "y": sy, "theta": 0.0}
    site = oracle.read_site(data)
    assume(oracle.OBS not in oracle.labels_of_points(site, [(sx, sy)])[0])
    assume(oracle.OBS not in oracle.cell_labels(site)[oracle.start_cell(site)])
    # A line's clearance and a corridor's band are decided in floating point, by ltlplan and
    # by the oracle alike: keep cell centres 1e-6 (a corridor's round corner: 1 % of its
    # radius) away from those boundaries, where rounding rather than the contract would decide.
    # The same holds for the start itself, which ltlplan refuses inside a keep-out.
    assume(not oracle.doubtful_cells(site) and not oracle.doubtful_points(site, [(sx, sy)]))
    return data


@st.composite
def workspaces(draw, min_cells=3, max_cells=7, resolutions=(1.0, 0.5), max_obstacles=2,
               max_lines=1):
    """Small sites: towers, maybe a conductor, and disc, rect or polygon regions."""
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
    lines = [_line(draw, f"l{k}", xmin, xmax, ymin, ymax)
             for k in range(draw(st.integers(0, max_lines)))]
    regions = [_region(draw, name, xmin, xmax, ymin, ymax)
               for name in ["a", "b", "c"][: draw(st.integers(1, 3))]]
    data = {
        "bounds": {"x": [xmin, xmax], "y": [ymin, ymax]},
        "grid": {"resolution": res, "connectivity": draw(st.sampled_from([4, 8])), **COMPAT},
        "obstacles": obstacles,
        "lines": lines,
        "regions": regions,
    }
    return _start(draw, data)


@st.composite
def powerline_sites(draw):
    """A conductor of 1 or 2 spans across the site with an inspection corridor beside it,
    maybe a tower, and a base (disc, rect or polygon). Bends turn by at most ~62 degrees,
    where "one side" of the line, the README's definition of the band, is unambiguous."""
    res = draw(st.sampled_from([0.5, 1.0]))
    nx_ = draw(st.integers(round(5 / res), round(8 / res)))
    ny_ = draw(st.integers(round(5 / res), round(8 / res)))
    xmin, ymin = draw(st.sampled_from([0.0, -1.0])), draw(st.sampled_from([0.0, 1.5]))
    xmax, ymax = xmin + nx_ * res, ymin + ny_ * res
    ymid = _snap((ymin + ymax) / 2)
    # the line ends a metre or more inside the bounds, so that there is a way round it
    pts = [[_quarter(draw, xmin + 1, xmin + 2), _quarter(draw, ymid - 1, ymid + 1)]]
    for _ in range(draw(st.integers(1, 2))):
        x, y = pts[-1]
        pts.append([_quarter(draw, x + 2, x + 3.5), _quarter(draw, y - 1.25, y + 1.25)])
    assume(pts[-1][0] <= xmax - 1)
    # a band at least a cell wide holds a chain of cell centres: "s U s_end" can be flown
    width = draw(st.sampled_from([0.5, 1.0] if res == 0.5 else [1.0, 1.5]))
    clearance = draw(st.sampled_from([0.25, 0.5]))
    inspection = {
        "name": "s", "line": "l", "width": width,
        "from": draw(st.sampled_from([0.0, 0.1, 0.25])),
        "to": draw(st.sampled_from([0.6, 0.75, 0.9, 1.0])),
        # ltlplan refuses a corridor whose inner edge is inside the line's clearance
        "standoff": draw(st.sampled_from([s for s in (0.5, 0.75, 1.0, 1.5, 2.0)
                                          if s - width / 2 >= clearance])),
        "side": draw(st.sampled_from(["left", "right"])),
    }
    length = sum(math.dist(p, q) for p, q in itertools.pairwise(pts))
    assume((inspection["to"] - inspection["from"]) * length >= 2 * width)
    obstacles = []
    if draw(st.booleans()):
        obstacles.append({"name": "t0", "center": [_quarter(draw, xmin, xmax),
                                                   _quarter(draw, ymin, ymax)],
                          "radius": 0.25, "safety_radius": draw(st.sampled_from([0.25, 0.5]))})
    data = {
        "bounds": {"x": [xmin, xmax], "y": [ymin, ymax]},
        "grid": {"resolution": res, "connectivity": draw(st.sampled_from([4, 8])), **COMPAT},
        "obstacles": obstacles,
        "lines": [{"name": "l", "points": pts, "clearance": clearance}],
        "inspections": [inspection],
        "regions": [_region(draw, "base", xmin, xmax, ymin, ymax)],
    }
    return _start(draw, data)


@st.composite
def formulas(draw, data, templates=TEMPLATES):
    site = oracle.read_site(data)
    names = [name for name, _ in site.regions]
    obstacles = [o.name for o in site.obstacles] or ["obs"]
    template = draw(st.sampled_from(templates))
    return template.format(
        a=draw(st.sampled_from(names)), b=draw(st.sampled_from(names)),
        o=draw(st.sampled_from(obstacles)),
    )


# --------------------------------------------------------------------------- checks


def _close(a, b) -> bool:
    return math.isclose(a, b, rel_tol=TOL, abs_tol=TOL)


def _cell_of_point(site, p):
    xmin, _, ymin, _ = site.bounds
    i = round((p.x - xmin) / site.resolution - 0.5)
    j = round((p.y - ymin) / site.resolution - 0.5)
    cx, cy = oracle.centre(site, (i, j))
    assert _close(cx, p.x) and _close(cy, p.y), f"run point ({p.x}, {p.y}) is not a cell centre"
    return (i, j)


def _move_cost(site, c, n) -> float:
    for m, w in oracle.moves(site, c):
        if m == n:
            return w
    raise AssertionError(f"{c} -> {n} is not a move of the grid")


def check_run(site, formula, result, relaxed):
    """The listed run is a legal lasso whose costs and labels follow the contract."""
    prefix = [_cell_of_point(site, p) for p in result.prefix]
    suffix = [_cell_of_point(site, p) for p in result.suffix]
    assert suffix, "a plan must have a non-empty suffix"
    run = prefix + suffix
    assert run[0] == oracle.start_cell(site), "the run must start at the start cell"

    labels = oracle.cell_labels(site, relaxed)
    for p, c in zip((*result.prefix, *result.suffix), run):
        assert tuple(p.labels) == tuple(sorted(p.labels)), "labels must be sorted"
        assert frozenset(p.labels) == labels[c], (
            f"labels at {c} = {sorted(p.labels)}, contract says {sorted(labels[c])}"
        )

    prefix_cost = sum(_move_cost(site, a, b) for a, b in itertools.pairwise(prefix))
    if prefix:
        prefix_cost += _move_cost(site, prefix[-1], suffix[0])
    suffix_cost = sum(_move_cost(site, a, b) for a, b in itertools.pairwise(suffix))
    suffix_cost += _move_cost(site, suffix[-1], suffix[0])
    assert _close(result.prefix_cost, prefix_cost), (result.prefix_cost, prefix_cost)
    assert _close(result.suffix_cost, suffix_cost), (result.suffix_cost, suffix_cost)
    assert _close(result.cost, result.prefix_cost + result.alpha * result.suffix_cost)

    # The lasso splits at an accepting product state a = (suffix[0], q): prefix = dist(init, a),
    # suffix = the shortest cycle through a.
    table = oracle.lasso_table(site, formula, relaxed)
    assert any(
        cell == suffix[0] and _close(d, result.prefix_cost) and _close(cyc, result.suffix_cost)
        for (cell, _q), (d, cyc) in table.items()
    ), "no accepting product state at suffix[0] has this prefix/suffix cost"

    # Spot accepts the run's word; the negated formula does not (the check can fail).
    aps = oracle.all_aps(site)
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


def check_waypoints(site, result):
    """Waypoints keep every label change of the run, and, when the run keeps out of every
    keep-out, their straight segments do too (a grid step may clip by res/sqrt 2: every
    point of a step is within res/sqrt 2 of one of its ends, whatever the obstacle's shape)."""
    run = [*result.prefix, *result.suffix]
    wps = list(result.waypoints)
    assert wps, "a plan must have waypoints"
    for w in wps:
        assert w.phase in ("prefix", "suffix")
        want = oracle.labels_of_points(site, [(w.x, w.y)], result.relaxed)[0]
        assert frozenset(w.labels) == want, (w, sorted(want))
    phases = [w.phase for w in wps]
    assert phases == sorted(phases), "prefix waypoints must come before suffix waypoints"
    want = _collapse([tuple(p.labels) for p in run])
    want_closed = _collapse([tuple(p.labels) for p in [*run, result.suffix[0]]])
    got = _collapse([tuple(w.labels) for w in wps])
    assert got in (want, want_closed), f"waypoint labels {got} lose label changes of {want}"

    if any(oracle.OBS in p.labels for p in run):
        return
    res = site.resolution
    for p, q in itertools.pairwise(wps):
        step = math.hypot(q.x - p.x, q.y - p.y)
        grid_step = step <= res * math.sqrt(2) + 1e-9
        for o in site.obstacles:
            d = o.segment_distance((p.x, p.y), (q.x, q.y))
            allowed = o.keep_out(result.relaxed) - (res / math.sqrt(2) if grid_step else 0.0)
            assert d >= allowed - 1e-9, (
                f"segment ({p.x}, {p.y})-({q.x}, {q.y}) comes {d:.4f} from {o.name}, "
                f"keep-out {o.keep_out(result.relaxed)}"
            )


def check_against_oracle(data, formula, alpha):
    """Plan ``formula`` on the site ``data`` (a workspace mapping) with ltlplan and compare
    class, cost, run, labels, word and waypoints with the oracle's; return ltlplan's result."""
    site = oracle.read_site(data)
    result = plan(workspace_from_dict(data, "<oracle>"), formula=formula, alpha=alpha)
    safe = oracle.optimal_cost(site, formula, alpha)
    relaxed = None if safe is not None else oracle.optimal_cost(site, formula, alpha,
                                                                 relaxed=True)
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
    check_run(site, formula, result, relaxed=(cls == "possibly_feasible"))
    check_waypoints(site, result)
    return result


def _shapes(data) -> set[str]:
    kinds = {k for r in data.get("regions", []) for k in r if k != "name"}
    return kinds | {k for k in ("lines", "inspections") if data.get(k)}


# --------------------------------------------------------------------------- properties

SETTINGS = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.filter_too_much, HealthCheck.too_slow],
    "derandomize": True,
}


@settings(max_examples=200, **SETTINGS)
@given(data=st.data())
def test_cost_matches_oracle(data):
    ws = data.draw(workspaces(), label="workspace")
    formula = data.draw(formulas(ws), label="formula")
    alpha = data.draw(st.sampled_from(ALPHAS), label="alpha")
    for kind in _shapes(ws):
        event(kind)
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


POWERLINE_TEMPLATES = [
    "G !obs & F (s_start & (s U s_end))",  # inspect the span end to end
    "G !obs & F (s_start & (s U (s_end & F base)))",
    "G !obs & G F s_start & G F s_end",  # patrol
    "G !obs & F G s",
    "G !l & F ({a} & F {b})",
    "G !obs & (!s_end U s_start) & F s_end",
    "F l",  # reach the conductor (allowed: the formula does not forbid it)
    "G !{o} & G F {a}",
]


@settings(max_examples=30, **SETTINGS)
@given(data=st.data())
def test_powerline_sites_match_oracle(data):
    """Conductors, inspection corridors (left or right, bent or straight) and polygons."""
    ws = data.draw(powerline_sites(), label="workspace")
    formula = data.draw(formulas(ws, POWERLINE_TEMPLATES), label="formula")
    alpha = data.draw(st.sampled_from(ALPHAS), label="alpha")
    for kind in _shapes(ws):
        event(kind)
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
    return {
        "bounds": {"x": [0, xmax], "y": [0, ymax]},
        "grid": {"resolution": res, "connectivity": draw(st.sampled_from([4, 8])), **COMPAT},
        "start": {"x": start[0], "y": start[1]},
        "obstacles": obstacles,
        "regions": [{"name": "a", "rect": {"min": [xmax - res, 0], "max": [xmax, ymax]}},
                    {"name": "b", "rect": {"min": [0, 0], "max": [res, ymax]}}],
    }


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
    for formula in ["G !obs & F goal", "G !obs & G F goal & G F base", "F tower",
                    "!goal U base & F goal", "G !obs & F G goal"]:
        check_against_oracle(compat(BASE_WS), formula, alpha)


def test_word_check_can_fail():
    """Sanity of the word check itself: a corrupted word must be rejected."""
    formula = "G !obs & F goal"
    result = plan(_ws(BASE_WS), formula=formula)
    aps = oracle.all_aps(BASE_WS)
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
    site = {
        "bounds": {"x": [0, 3], "y": [0, 1]},
        "grid": {"resolution": 1, "connectivity": 4, **COMPAT},
        "start": {"x": 0.5, "y": 0.5},
        "regions": [{"name": "a", "rect": {"min": [2, 0], "max": [3, 1]}},
                    {"name": "b", "disc": {"center": [0.5, 0.5], "radius": 0.5}}],
    }
    assert oracle.optimal_cost(site, "F a") == pytest.approx(2.0)
    # back and forth between a and b, the cycle 4 (weighted 0.5): from the start when the
    # automaton's accepting state recurs there (prefix 0), else after a prefix of 2. Which
    # one depends on the automaton's shape, and Spot orders a conjunction's operands by when
    # each was first built in the process, so both are the optimum of some correct product
    assert oracle.optimal_cost(site, "G F a & G F b", alpha=0.5) in (
        pytest.approx(0.0 + 2.0), pytest.approx(2.0 + 2.0))
    assert oracle.optimal_cost(site, "F a & G !a") is None
    # labels are read on the move out of a cell: X a needs one step, F a with a at start is 0
    assert oracle.optimal_cost(site, "b & X b") == pytest.approx(0.0)


def test_boundary_labels_inclusive_and_strict():
    """Region boundaries count; an obstacle's safety circle through a centre does not."""
    data = {
        "bounds": {"x": [0, 4], "y": [0, 1]},
        "grid": {"resolution": 1, "connectivity": 4, **COMPAT},
        "start": {"x": 0.5, "y": 0.5},
        # disc boundary through the centre (2.5, 0.5); safety circle through (3.5, 0.5) ... and
        # a Pythagorean 3-4-5 distance: centre (1.5, 0.5) is exactly 1.25 from (2.25, 1.5).
        "obstacles": [{"name": "t", "center": [2.25, 1.5], "radius": 0.5,
                       "safety_radius": 1.25}],
        "regions": [{"name": "a", "disc": {"center": [3.5, 0.5], "radius": 1.0}}],
    }
    labels = oracle.cell_labels(data)
    assert "a" in labels[(2, 0)] and "t" not in labels[(1, 0)]
    result = plan(_ws(data), formula="F a")
    run = [*result.prefix, *result.suffix]
    got = {(p.x, p.y): frozenset(p.labels) for p in run}
    for (x, y), lab in got.items():
        i, j = int(x - 0.5), int(y - 0.5)
        assert lab == labels[(i, j)], ((x, y), sorted(lab), sorted(labels[(i, j)]))
    check_against_oracle(data, "F a", 1.0)
    check_against_oracle(data, "F(t & X !t)", 1.0)


def test_start_cell_centre_in_margin_is_said_not_classified():
    """The pose (0.0, 0.5) is 1.03 m from t (safety 1.0) but the start cell's centre
    (0.25, 0.75) is 0.75 m away, so the start cell is labelled obs/t. That is a grid artefact:
    where it blocks the plan (G !obs) ltlplan says so, naming the start and a finer grid, rather
    than classifying the site; where it does not (F a) the plan is the oracle's.
    """
    data = {
        "bounds": {"x": [0, 1.5], "y": [0, 1.5]},
        "grid": {"resolution": 0.5, "connectivity": 4, **COMPAT},
        "start": {"x": 0.0, "y": 0.5},
        "obstacles": [{"name": "t", "center": [1.0, 0.75], "radius": 0.5, "safety_radius": 1.0}],
        "regions": [{"name": "a", "disc": {"center": [0.0, 0.0], "radius": 0.4}}],
    }
    assert "t" in oracle.cell_labels(data)[oracle.start_cell(data)]
    with pytest.raises(InputError, match=r"start: .*finer grid"):
        plan(_ws(data), formula="G !obs & F a")
    check_against_oracle(data, "F a", 1.0)
    # F a does not keep the vehicle away from t: its start cell is nothing to warn about
    assert not any("finer grid" in w for w in plan(_ws(data), formula="F a").warnings)


def test_waypoint_check_can_fail():
    """Sanity of check_waypoints: dropping the detour around the tower must be caught."""
    import dataclasses

    site = oracle.read_site(BASE_WS)
    result = plan(_ws(BASE_WS), formula="G !obs & F goal")
    check_waypoints(site, result)
    wps = result.waypoints
    cut = dataclasses.replace(result, waypoints=(wps[0], *wps[-2:]))
    # the straight line from (0.25, 0.25) to the goal passes within 0.75 of the tower (3, 2)
    with pytest.raises(AssertionError):
        check_waypoints(site, cut)


def test_short_leg_bent_towards_the_corridor_follows_the_readme():
    """s_end is the last metre [2.32, 3.32] of the stretch [0, 0.75 * 4.42 m] and spans the
    bend at (3, 0.5) (arc length 2.36), which turns left by 18 degrees, towards the corridor
    (side left): its first leg is 0.04 m, shorter than 1.25 * sin(18 deg) = 0.39 m, so the
    second leg's strip reaches back past it. By the README the centre (3.5, 1.5) of cell
    (3, 1) is 1.09 m from s_end's stretch, on its left (the band is [0.25, 1.25]), and it is
    the only cell of s_end. (A single offset of the whole stretch, as Shapely's one-sided
    buffer makes it, drops that part of the band: ltlplan builds the band strip by strip.)"""
    data = {
        "bounds": {"x": [0, 6], "y": [0, 5]},
        "grid": {"resolution": 1.0, "connectivity": 8, **COMPAT},
        "start": {"x": 0.0, "y": 0.0},
        "lines": [{"name": "l", "points": [[1.0, 1.75], [3.0, 0.5], [5.0, 0.0]],
                   "clearance": 0.25}],
        "inspections": [{"name": "s", "line": "l", "width": 1.0, "from": 0.0, "to": 0.75,
                         "standoff": 0.75, "side": "left"}],
    }
    assert "s_end" in oracle.labels_of_points(data, [(3.5, 1.5)])[0]
    check_against_oracle(data, "G !obs & F (s_start & (s U s_end))", 1.0)

"""Why a flight failed: each outcome on hand-built and random trajectories, recomputed
independently (shapely for distances and containment, Spot for bad prefixes), the precedence
order, and simulate's exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
import spot
from click.testing import CliRunner
from hypothesis import event, given, settings
from hypothesis import strategies as st
from ltl_words import APS as WORD_APS
from ltl_words import formulas, letters

from ltlplan.cli import main
from ltlplan.control.modes import M_HOLD, M_NOMINAL
from ltlplan.sim.outcomes import MIN_PROGRESS, OUTCOMES, bad_prefix, run_outcome, stuck_index
from ltlplan.spec.automaton import buchi, collapse
from ltlplan.workspace import workspace_from_dict

PAPER = "workspaces/paper_fig1.yaml"
DT = 0.02

SITE = {
    "bounds": {"x": [0, 20], "y": [0, 10]},
    "grid": {"resolution": 0.5},
    "start": {"x": 1.0, "y": 5.0},
    "obstacles": [{"name": "tower", "center": [5, 5], "radius": 0.5, "safety_radius": 1.0}],
    "lines": [{"name": "wire", "points": [[10, 0], [10, 2.5]], "clearance": 0.8}],
    "regions": [
        {"name": "goal", "disc": {"center": [17, 5], "radius": 0.7}},
        {"name": "nofly", "rect": {"min": [8, 7], "max": [12, 10]}},
        {"name": "lane", "rect": {"min": [0, 3.5], "max": [20, 6.5]}},
        {"name": "base", "rect": {"min": [0, 0], "max": [2, 2]}},
        {"name": "entry", "rect": {"min": [0, 3.5], "max": [2, 6.5]}},
    ],
}
GOAL = [frozenset({"goal"})]
#: From the start to the goal along the lane, clear of the tower and the wire.
SAFE = [(1, 3.8), (8, 3.8), (17, 5)]


@pytest.fixture(scope="module")
def ws():
    return workspace_from_dict(SITE, "site")


def fly_line(points, speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Samples every DT of a polyline flown at ``speed``: times and positions."""
    pts = np.asarray(points, dtype=float)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.r_[0.0, np.cumsum(seg)]
    t = np.arange(0.0, cum[-1] / speed + DT / 2, DT)
    s = np.minimum(t * speed, cum[-1])
    xy = np.c_[np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])]
    return t, xy


def region(ws, name):
    return next(r for r in ws.regions if r.name == name).shape.geometry


def obstacle(ws, name):
    return next(o for o in ws.obstacles if o.name == name)


def spot_bad(formula: str, letters, aps) -> bool:
    """Spot's answer: is the finite word ``letters`` a bad prefix (no infinite continuation
    satisfies the formula)? The word's continuation is any letter forever."""
    aut = spot.translate(spot.formula(formula))
    spelled = [" & ".join(a if a in set(lt) else f"!{a}" for a in aps) for lt in letters]
    word = spot.parse_word("; ".join([*spelled, "cycle{1}"]), aut.get_dict())
    return not aut.intersects(word.as_automaton())


def random_walk(rng, n_legs: int = 4, box=((0.5, 19.5), (0.5, 9.5))):
    pts = [(1.0, 5.0)] + [(rng.uniform(*box[0]), rng.uniform(*box[1])) for _ in range(n_legs)]
    return fly_line(pts, speed=rng.uniform(0.5, 1.5))


# ---------------------------------------------------------------- unsafe


@pytest.mark.parametrize("seed", range(40))
def test_unsafe_names_the_zone_and_its_depth_as_shapely_measures_it(ws, seed):
    rng = np.random.default_rng(seed)
    y = rng.uniform(3.2, 6.8)  # passes the tower at every offset from hitting to clearing it
    t, xy = fly_line([(1, y), (17, 5)])
    relaxed = bool(seed % 2)
    out = run_outcome(ws, "F goal", GOAL, t, xy, t_done=t[-1], relaxed=relaxed)
    tower = obstacle(ws, "tower")
    d = shapely.distance(shapely.Point(5, 5), shapely.points(xy))
    radius = tower.radius if relaxed or d.min() < tower.radius else tower.safety_radius
    if d.min() >= (tower.radius if relaxed else tower.safety_radius):
        assert out.name != "unsafe"
        return
    assert out.name == "unsafe"
    zone = "physical_radius" if radius == tower.radius else "safety_radius"
    assert out.detail["obstacle"] == "tower" and out.detail["zone"] == zone
    assert out.detail["depth"] == pytest.approx(radius - d.min(), abs=1e-9)
    first = int(np.flatnonzero(d < radius)[0])
    assert out.detail["t"] == pytest.approx(t[first])


def test_a_line_clearance_is_unsafe_even_on_a_possibly_feasible_site(ws):
    t, xy = fly_line([(1, 5), (9.5, 3.0), (17, 5)])
    out = run_outcome(ws, "F goal", GOAL, t, xy, t_done=t[-1], relaxed=True)
    wire = shapely.LineString([(10, 0), (10, 2.5)])
    d = shapely.distance(wire, shapely.points(xy))
    assert d.min() < 0.8
    assert out.name == "unsafe" and out.detail["zone"] == "line_clearance"
    assert out.detail["obstacle"] == "wire"
    assert out.detail["depth"] == pytest.approx(0.8 - d.min(), abs=1e-9)


# ---------------------------------------------------------------- violated and left_region


def test_entering_a_forbidden_region_is_violated_when_shapely_says_it_entered(ws):
    t, xy = fly_line([(1, 5), (10, 8.5), (17, 5)])
    formula = "G !nofly & F goal"
    out = run_outcome(ws, formula, GOAL, t, xy, t_done=t[-1])
    inside = shapely.contains_xy(region(ws, "nofly"), xy[:, 0], xy[:, 1])
    first = int(np.flatnonzero(inside)[0])
    assert out.name == "violated" and out.detail["aps"] == ["nofly"]
    assert out.detail["t"] == pytest.approx(t[first])
    # the reason it is to blame: Spot says the formula forbids it outright
    assert spot.contains(spot.formula("G !nofly"), spot.formula(formula))


def test_leaving_the_region_an_until_keeps_is_left_region(ws):
    t, xy = fly_line([(1, 3.8), (7, 3.8), (7, 8), (7, 3.8), (17, 5)])
    out = run_outcome(ws, "lane U goal", GOAL, t, xy, t_done=t[-1])
    outside = ~shapely.contains_xy(region(ws, "lane"), xy[:, 0], xy[:, 1])
    first = int(np.flatnonzero(outside)[0])
    assert out.name == "left_region" and out.detail["regions"] == ["lane"]
    assert out.detail["t"] == pytest.approx(t[first])
    # staying in the lane until the goal succeeds
    t, xy = fly_line(SAFE)
    assert run_outcome(ws, "lane U goal", GOAL, t, xy, t_done=t[-1]).name == "success"


def test_slipping_out_of_a_corridor_another_attempt_could_retry_is_left_region(ws):
    # F (entry & (lane U goal)): leaving the lane is no bad prefix (the flight could go back
    # to the entry and try again), but flown once it rejects the word
    formula = "F (entry & (lane U goal))"
    t, xy = fly_line([(1, 3.8), (7, 3.8), (8, 3.3), (9, 3.8), (11, 3.3), (12, 3.8), (17, 5)])
    out = run_outcome(ws, formula, GOAL, t, xy, t_done=t[-1])
    lane = region(ws, "lane")
    outside = ~shapely.contains_xy(lane, xy[:, 0], xy[:, 1])
    first = int(np.flatnonzero(outside)[0])
    from ltlplan.geometry import labels_at

    word = collapse(labels_at(ws.obstacles, ws.regions, xy))
    assert not spot_bad(formula, word, ws.aps)
    assert out.name == "left_region" and out.detail["regions"] == ["lane"]
    assert out.detail["t"] == pytest.approx(t[first])
    t, xy = fly_line(SAFE)
    assert run_outcome(ws, formula, GOAL, t, xy, t_done=t[-1]).name == "success"


FORMULAS = ["G !nofly & F goal", "lane U goal", "G !nofly & (lane U goal)",
            "(!base U goal) & G !nofly", "G lane & F goal"]


@pytest.mark.parametrize("seed", range(30))
def test_the_blamed_letter_is_the_first_bad_prefix_by_spot(ws, seed):
    rng = np.random.default_rng(100 + seed)
    formula = FORMULAS[seed % len(FORMULAS)]
    t, xy = random_walk(rng)
    ws_free = workspace_from_dict({**SITE, "obstacles": [], "lines": []}, "free")
    aps = ws_free.aps
    from ltlplan.geometry import labels_at

    letters = labels_at((), ws_free.regions, xy)
    out = run_outcome(ws_free, formula, GOAL, t, xy, t_done=t[-1], letters=letters)
    word = collapse(letters)
    if out.name in ("violated", "left_region") and out.detail["t"] is not None:
        i = round(out.detail["t"] / DT)
        k = len(collapse(letters[: i + 1]))  # letters of the collapsed word up to there
        assert spot_bad(formula, word[:k], aps)
        assert not spot_bad(formula, word[: k - 1], aps)
        before, here = set(word[k - 2]) if k > 1 else set(), set(word[k - 1])
        named = set(out.detail.get("aps") or out.detail.get("regions"))
        changed = here - before if out.name == "violated" else before - here
        assert named and named <= changed
    else:
        assert not spot_bad(formula, word, aps)


@settings(max_examples=100)
@given(formulas, st.lists(letters, max_size=6))
def test_bad_prefix_is_where_spot_first_finds_no_continuation(text, flown):
    """On random formulas and flown samples (repeats included), the bad prefix is the first
    sample after which Spot finds no continuation of the collapsed word; None when every
    prefix can go on (or when nothing can: an unsatisfiable formula blames no flight)."""
    relevant = [lt & frozenset(buchi(text).aps) for lt in flown]
    opens = [i for i, lt in enumerate(relevant) if i == 0 or lt != relevant[i - 1]]
    word = collapse(relevant)
    first_bad = next((k for k in range(len(word) + 1) if spot_bad(text, word[:k], WORD_APS)),
                     None)
    got = bad_prefix(text, flown)
    event(f"bad prefix: {first_bad is not None and first_bad > 0}")
    if first_bad in (None, 0):
        assert got is None
    else:
        assert got is not None and got[0] in ("violated", "left_region")
        assert got[2] == opens[first_bad - 1]


# ---------------------------------------------------------------- precedence


def test_unsafe_comes_before_violated_even_when_the_violation_is_earlier(ws):
    t, xy = fly_line([(1, 5), (10, 8.5), (5, 5.6), (17, 5)])
    inside = shapely.contains_xy(region(ws, "nofly"), xy[:, 0], xy[:, 1])
    d = shapely.distance(shapely.Point(5, 5), shapely.points(xy))
    assert np.flatnonzero(inside)[0] < np.flatnonzero(d < 1.0)[0]
    out = run_outcome(ws, "G !obs & G !nofly & F goal", GOAL, t, xy, t_done=t[-1])
    assert out.name == "unsafe"


def test_abandoned_only_when_the_flight_ends_in_hold_and_after_unsafe(ws):
    t, xy = fly_line([(1, 5), (3, 5)])
    mode = np.full(len(t), M_NOMINAL)
    mode[len(t) // 2:] = M_HOLD
    out = run_outcome(ws, "F goal", GOAL, t, xy, mode=mode, t_done=None)
    assert out.name == "abandoned" and out.detail["t"] == pytest.approx(t[len(t) // 2])
    nominal = np.full(len(t), M_NOMINAL)
    assert run_outcome(ws, "F goal", GOAL, t, xy, mode=nominal, t_done=None).name == "timeout"
    t, xy = fly_line([(1, 5), (5, 5.2)])
    hold = np.full(len(t), M_HOLD)
    assert run_outcome(ws, "F goal", GOAL, t, xy, mode=hold, t_done=None).name == "unsafe"


def brute_stuck(t, s, window, eps):
    for i in range(len(t)):
        if t[i] - t[0] < window - 1e-9:
            continue
        j = max(k for k in range(i + 1) if t[k] <= t[i] - window + 1e-9)
        if s[: i + 1].max() - s[: j + 1].max() < eps:
            return i
    return None


@pytest.mark.parametrize("seed", range(10))
def test_stuck_index_against_a_brute_force(seed):
    rng = np.random.default_rng(seed)
    t = np.arange(0, 40, 0.25)
    s = np.cumsum(rng.choice([0.0, 0.0, 0.01, 0.3], size=len(t)) - rng.uniform(0, 0.05, len(t)))
    assert stuck_index(t, s, 5.0, min_progress=0.2) == brute_stuck(t, s, 5.0, 0.2)


def test_stuck_ends_the_run_there_so_a_later_violation_does_not_count(ws):
    # forward to (6, 7.6), hover 12 s, then into the no-fly zone and on to the goal
    t1, xy1 = fly_line([(1, 5), (6, 7.6)])
    hover = np.arange(1, int(12 / DT) + 1) * DT + t1[-1]
    t2, xy2 = fly_line([(6, 7.6), (10, 8.5), (17, 5)])
    t = np.r_[t1, hover, t2[1:] + hover[-1]]
    xy = np.r_[xy1, np.repeat(xy1[-1:], len(hover), 0), xy2[1:]]
    s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(xy, axis=0).T))]
    formula = "G !nofly & F goal"
    out = run_outcome(ws, formula, GOAL, t, xy, s, t_done=t[-1])
    assert out.name == "stuck"
    i = brute_stuck(t, s, ws.controller.stuck_time, MIN_PROGRESS)
    assert t1[-1] < t[i] <= t1[-1] + ws.controller.stuck_time
    assert out.t_end == pytest.approx(t[i])
    assert out.detail["position"] == pytest.approx(xy[i].tolist())
    assert out.detail["nearest"]["obstacle"] == "tower"
    # without s (or with the hover shorter than stuck_time) it is the violation
    assert run_outcome(ws, formula, GOAL, t, xy, t_done=t[-1]).name == "violated"
    out = run_outcome(ws, formula, GOAL, t, xy, s, t_done=t[-1], stuck_time=13.0)
    assert out.name == "violated"


def test_no_progress_after_the_flight_finished_is_not_stuck(ws):
    t, xy = fly_line(SAFE)
    done = t[-1]
    hover = np.arange(1, int(15 / DT)) * DT + done
    t = np.r_[t, hover]
    xy = np.r_[xy, np.repeat(xy[-1:], len(hover), 0)]
    s = np.minimum(t, done)
    assert run_outcome(ws, "F goal", GOAL, t, xy, s, t_done=done).name == "success"
    assert run_outcome(ws, "F goal", GOAL, t, xy, s, t_done=None).name == "stuck"


# ---------------------------------------------------------------- timeout and missed goals


def test_missed_goal_names_it_and_the_closest_approach_by_shapely(ws):
    t, xy = fly_line([*SAFE[:2], (15, 6.2), (12, 5)])
    out = run_outcome(ws, "F goal", GOAL, t, xy, t_done=t[-1])
    d = shapely.distance(region(ws, "goal"), shapely.points(xy))
    assert d.min() > 0
    assert out.name == "missed_goal" and out.detail["goal"] == ["goal"]
    assert out.detail["closest"] == pytest.approx(d.min())
    assert out.detail["t"] == pytest.approx(t[int(np.argmin(d))])
    assert run_outcome(ws, "F goal", GOAL, t, xy, t_done=None).name == "timeout"


def test_goals_in_the_wrong_order_miss_the_second(ws):
    goals = [frozenset({"goal"}), frozenset({"base"})]
    t, xy = fly_line([(1, 5), (1, 1), (8, 4), (17, 5)])  # base first, then the goal
    out = run_outcome(ws, "F (goal & F base)", goals, t, xy, t_done=t[-1])
    assert out.name == "missed_goal" and out.detail["index"] == 1
    after = np.flatnonzero(shapely.contains_xy(region(ws, "goal"), xy[:, 0], xy[:, 1]))[0]
    d = shapely.distance(region(ws, "base"), shapely.points(xy[after:]))
    assert out.detail["closest"] == pytest.approx(d.min())


def oracle(ws, t, xy):
    """The outcome of ``G !nofly & F goal`` on the SITE, from shapely alone."""
    for ob in ws.obstacles:
        if (shapely.distance(ob.geometry, shapely.points(xy)) < ob.safety_radius).any():
            return "unsafe"
    if shapely.contains_xy(region(ws, "nofly"), xy[:, 0], xy[:, 1]).any():
        return "violated"
    inside = shapely.contains_xy(region(ws, "goal"), xy[:, 0], xy[:, 1])
    return "success" if inside[-1] else "missed_goal" if not inside.any() else "success*"


@pytest.mark.parametrize("seed", range(60))
def test_random_flights_against_an_independent_oracle(ws, seed):
    rng = np.random.default_rng(1000 + seed)
    t, xy = random_walk(rng, n_legs=int(rng.integers(1, 5)))
    if rng.random() < 0.4:  # end in the goal
        t2, xy2 = fly_line([xy[-1], (17 + rng.uniform(-0.3, 0.3), 5 + rng.uniform(-0.3, 0.3))])
        t, xy = np.r_[t, t2[1:] + t[-1]], np.r_[xy, xy2[1:]]
    out = run_outcome(ws, "G !nofly & F goal", GOAL, t, xy, t_done=t[-1])
    want = oracle(ws, t, xy)
    # entered and left the goal again: F goal still holds, so that is a success as well
    assert out.name == want.rstrip("*")
    assert out.name in OUTCOMES and json.dumps(out.detail)


# ---------------------------------------------------------------- the CLI


def run_cli(*args):
    res = CliRunner().invoke(main, [str(a) for a in args])
    return res.exit_code, res.stdout, res.stderr


def test_min_success_bar_decides_between_5_and_0(tmp_path):
    base = ["-o", tmp_path / "o", "--no-plots", "--noise-scale", "0", "--json"]
    code, out, err = run_cli("simulate", PAPER, "--min-success", "1.0", *base)
    assert code == 0, err
    data = json.loads(out)
    assert data["outcome"] == "success" and "outcome_detail" in data
    # a flight out of time: fails any bar above 0, meets the bar 0
    short = tmp_path / "short.yaml"
    short.write_text(Path(PAPER).read_text() + "controller: {t_max: 3}\n")
    code, out, _ = run_cli("simulate", short, "--min-success", "0.01", *base)
    assert code == 5 and json.loads(out)["outcome"] == "timeout"
    assert run_cli("simulate", short, "--min-success", "0", *base)[0] == 0
    for bad in ("1.5", "-0.1", "nan"):
        code, _, err = run_cli("simulate", short, "--min-success", bad, *base)
        assert code == 2 and "--min-success" in err.splitlines()[0]


def test_runs_that_all_fail_no_longer_exit_0(tmp_path):
    short = tmp_path / "short.yaml"
    short.write_text(Path(PAPER).read_text() + "controller: {t_max: 3}\n")
    code, out, err = run_cli("simulate", short, "--runs", "3", "-o", tmp_path / "o",
                             "--no-plots", "--json")
    assert code == 5, err
    data = json.loads(out)
    assert data["success_rate"] == 0.0
    assert data["outcomes"]["timeout"] == 3 and sum(data["outcomes"].values()) == 3


def test_an_infeasible_site_exits_1_with_every_run_abandoned(tmp_path):
    code, out, _ = run_cli("simulate", "workspaces/enclosed.yaml", "--runs", "2", "-o",
                           tmp_path / "o", "--no-plots", "--json", "--min-success", "0")
    assert code == 1
    assert json.loads(out)["outcomes"]["abandoned"] == 2


def test_the_console_prints_the_outcome(tmp_path):
    code, out, _ = run_cli("simulate", PAPER, "--noise-scale", "0", "-o", tmp_path / "o",
                           "--no-plots")
    assert code == 0 and "outcome" in out and "success" in out


# ---------------------------------------------------------------- the overlay figure


def test_the_overlay_colours_each_run_by_its_outcome_with_a_legend():
    from types import SimpleNamespace

    from matplotlib.figure import Figure

    from ltlplan.plots import OUTCOME_COLORS, draw_runs

    names = ["success", "unsafe", "success", "timeout", "stuck"]
    runs = len(names)
    states = np.zeros((4, runs, 3))
    states[:, :, 0] = np.arange(4)[:, None]
    states[:, :, 1] = np.arange(runs)[None, :]  # run k flies along y = k
    result = SimpleNamespace(
        rollouts=SimpleNamespace(states=states, steps=np.full(runs, 4)),
        metrics=[SimpleNamespace(outcome=n) for n in names])
    ax = Figure().subplots()
    assert draw_runs(ax, result) == runs
    from matplotlib.colors import to_rgba

    for line in ax.get_lines():
        k = int(line.get_ydata()[0])
        assert to_rgba(line.get_color()) == to_rgba(OUTCOME_COLORS[names[k]])
    labels = {line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")}
    assert labels == {f"{n} ({names.count(n)} of {runs})" for n in set(names)}


def test_a_run_the_loop_ended_as_stuck_is_stuck_there(ws):
    t, xy = fly_line([(1, 5), (6, 7.6), (10, 8.5), (17, 5)])
    i = int(np.flatnonzero(xy[:, 0] >= 6)[0])  # before the no-fly zone
    out = run_outcome(ws, "G !nofly & F goal", GOAL, t, xy, t_done=None, stuck_at=i)
    assert out.name == "stuck" and out.t_end == pytest.approx(t[i])
    assert run_outcome(ws, "G !nofly & F goal", GOAL, t, xy, t_done=None).name == "violated"

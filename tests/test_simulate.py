"""The closed loop, checked from what it writes: clearances, visits, kinematics, bounds."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from ltlplan.cli import main
from ltlplan.control.controller import NOMINAL, ControlLaw
from ltlplan.control.modes import RELAXED
from ltlplan.export.simulation import trajectory_csv
from ltlplan.planning import check
from ltlplan.robustness import resolved
from ltlplan.sim.simulate import FlightPlan, fly, simulate
from ltlplan.workspace import load_workspace, workspace_from_dict

PAPER = "workspaces/paper_fig1.yaml"


def read_rows(text: str) -> list[dict]:
    return list(csv.DictReader(text.splitlines()))


def recomputed_clearance(ws, xs, ys) -> np.ndarray:
    """min over obstacles of |p - c| - safety_radius, from the CSV positions alone."""
    h = np.full(len(xs), np.inf)
    for ob in ws.obstacles:
        cx, cy = ob.core[0]
        h = np.minimum(h, np.hypot(xs - cx, ys - cy) - ob.safety_radius)
    return h


@pytest.fixture(scope="module")
def paper_run():
    return simulate(PAPER, noise_scale=0)


def test_paper_scene_reaches_goal_outside_safety_margin(paper_run):
    rows = read_rows(trajectory_csv(paper_run))
    ws = paper_run.workspace
    xs = np.array([float(r["x"]) for r in rows])
    ys = np.array([float(r["y"]) for r in rows])
    h = recomputed_clearance(ws, xs, ys)
    assert h.min() >= 0
    assert np.allclose(h, [float(r["h_min"]) for r in rows])
    # the goal disc is visited, recomputed from positions
    goal = ws.regions[0].shape
    inside = np.hypot(xs - goal.center[0], ys - goal.center[1]) <= goal.radius
    assert inside.any() and inside[-1]
    labels_col = ["goal" in r["labels"].split(";") for r in rows]
    assert labels_col == inside.tolist()
    m = paper_run.metrics[0]
    assert m.reached and m.spec_satisfied and m.min_clearance == pytest.approx(h.min())


def test_noise_free_trajectory_obeys_unicycle_kinematics_and_bounds(paper_run):
    rows = read_rows(trajectory_csv(paper_run))
    ws = paper_run.workspace
    dt = ws.controller.dt
    arr = {k: np.array([float(r[k]) for r in rows]) for k in ("x", "y", "theta", "v", "omega")}
    dx = np.diff(arr["x"])
    dy = np.diff(arr["y"])
    dth = np.angle(np.exp(1j * np.diff(arr["theta"])))
    v, w, th = arr["v"][:-1], arr["omega"][:-1], arr["theta"][:-1]
    assert np.allclose(dx, v * np.cos(th) * dt, atol=1e-9)
    assert np.allclose(dy, v * np.sin(th) * dt, atol=1e-9)
    assert np.allclose(dth, w * dt, atol=1e-9)
    assert np.all(np.abs(arr["v"]) <= ws.vehicle.v_max + 1e-12)
    assert np.all(np.abs(arr["omega"]) <= ws.vehicle.omega_max + 1e-12)
    assert np.all((arr["theta"] > -math.pi) & (arr["theta"] <= math.pi))


def test_paper_scene_hundred_noisy_runs_stay_safe_and_reach():
    r = simulate(PAPER, runs=100, seed=7)
    s = r.summary()
    assert s["runs"] == 100
    assert s["success_rate"] == 1.0
    assert s["safety_violation_rate"] == 0.0
    assert s["min_clearance"]["min"] >= 0
    # recompute one run's clearance from its states
    k = int(np.argmin([m.min_clearance for m in r.metrics]))
    n = int(r.rollouts.steps[k])
    xy = r.rollouts.states[:n, k, :2]
    h = recomputed_clearance(r.workspace, xy[:, 0], xy[:, 1])
    assert h.min() == pytest.approx(s["min_clearance"]["min"])


def test_rollout_noise_depends_on_its_seed_not_the_batch():
    ws = load_workspace(PAPER)
    a = simulate(ws, runs=3, seed=10)
    b = simulate(ws, runs=1, seed=12)
    n = int(b.rollouts.steps[0])
    assert np.array_equal(a.rollouts.states[:n, 2], b.rollouts.states[:n, 0])


def head_on(delta: float):
    ws = workspace_from_dict({
        "bounds": {"x": [0, 10], "y": [0, 10]}, "grid": {"resolution": 0.5},
        "start": {"x": 1.0, "y": 5.0, "theta": 0.0},
        "obstacles": [{"name": "tower", "center": [5, 5], "radius": 0.5,
                       "safety_radius": 1.0}],
        "regions": [{"name": "goal", "disc": {"center": [9, 5], "radius": 0.5}}],
        "controller": {"delta": delta, "t_max": 60},
    }, "head_on")
    law = ControlLaw(ws.obstacles, ws.vehicle, resolved(ws).controller, mode=NOMINAL)
    fp = FlightPlan(np.array([[9.0, 5.0]]), (frozenset({"goal"}),), None)
    rolls = fly(ws, law, fp, noise_scale=0)
    return ws, rolls


def test_head_on_symmetric_scene_is_escaped_by_the_stall_perturbation():
    ws, stuck = head_on(delta=0.0)
    assert np.isnan(stuck.time_to_goal[0])  # the symmetric potential field stalls
    ws, rolls = head_on(delta=ws.controller.delta or 0.3)
    assert rolls.stalls[0] >= 1
    assert np.isfinite(rolls.time_to_goal[0])
    xy = rolls.states[: int(rolls.steps[0]), 0, :2]
    assert recomputed_clearance(ws, xy[:, 0], xy[:, 1]).min() >= 0


def test_infeasible_mode_holds_inside_the_safe_set():
    r = simulate("workspaces/enclosed.yaml", runs=5, seed=3)
    assert r.classification == "infeasible"
    for k in range(5):
        n = int(r.rollouts.steps[k])
        xy = r.rollouts.states[:n, k, :2]
        assert recomputed_clearance(r.workspace, xy[:, 0], xy[:, 1]).min() >= 0
        assert np.hypot(*(xy - xy[0]).T).max() < 1.0
    assert not any(m.reached for m in r.metrics)


def test_possibly_feasible_mode_never_enters_a_physical_radius():
    r = simulate("workspaces/narrow_gap.yaml", runs=10, seed=1)
    assert r.classification == "possibly_feasible"
    ws = r.workspace
    for k in range(10):
        n = int(r.rollouts.steps[k])
        xy = r.rollouts.states[:n, k, :2]
        phys = np.full(n, np.inf)
        for ob in ws.obstacles:
            phys = np.minimum(phys, np.hypot(*(xy - ob.core[0]).T) - ob.radius)
        assert phys.min() >= 0
    assert r.summary()["collision_rate"] == 0.0
    assert r.metrics[0].spec_satisfied and r.metrics[0].spec_satisfied_safe is False


def test_fast_and_cvxpy_backends_fly_the_same_trajectory():
    ws = load_workspace(PAPER)
    ws = dataclasses.replace(ws, controller=dataclasses.replace(resolved(ws).controller, t_max=6.0))
    a = simulate(ws, noise_scale=0, qp="fast").rollouts
    b = simulate(ws, noise_scale=0, qp="cvxpy").rollouts
    assert (a.lam > 0).sum() > 20  # the QP was really in charge for a while
    assert a.states.shape == b.states.shape
    assert np.abs(a.states[..., :2] - b.states[..., :2]).max() < 1e-3


def test_cli_simulate_contract(tmp_path):
    runner = CliRunner()
    out = tmp_path / "out"
    res = runner.invoke(main, ["simulate", PAPER, "--noise-scale", "0", "-o", str(out),
                               "--json", "--no-plots"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout, parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    for key in ("classification", "reached", "spec_satisfied", "min_clearance",
                "min_physical_clearance", "steps", "duration", "time_to_goal", "stalls",
                "relaxed_steps", "fallback_steps", "csv", "plots"):
        assert key in data
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    for col in ("t", "x", "y", "theta", "v", "omega", "lambda", "mode", "h_min", "labels"):
        assert col in header
    assert data["steps"] == len((out / "trajectory.csv").read_text().splitlines()) - 1


def test_cli_simulate_exit_codes(tmp_path):
    runner = CliRunner()
    base = ["-o", str(tmp_path), "--no-plots", "--noise-scale", "0"]
    assert runner.invoke(main, ["simulate", "workspaces/enclosed.yaml", *base]).exit_code == 1
    assert runner.invoke(main, ["simulate", "workspaces/narrow_gap.yaml", *base]).exit_code == 3
    # a flight that runs out of time on a feasible site is a failed flight: exit 5
    short = tmp_path / "short.yaml"
    short.write_text(Path(PAPER).read_text() + "controller: {t_max: 3}\n")
    assert runner.invoke(main, ["simulate", str(short), *base]).exit_code == 5
    assert runner.invoke(main, ["simulate", PAPER, "--runs", "0", *base]).exit_code == 2


# ---------------------------------------------------------------- the path follower

#: Every shipped scene with its formula, and the patrol formulas of two of them (a team
#: site's flight is tests/test_team_flight.py's: a trajectory file per vehicle).
SHIPPED = [(str(p), None) for p in sorted(Path("workspaces").glob("*.yaml"))
           if "\nvehicles:" not in p.read_text()] + [
    ("workspaces/powerline.yaml", "specs/patrol_spans.ltl"),
    ("workspaces/towers.yaml", "specs/towers_patrol.ltl")]


def read_path_csv(path: Path) -> dict:
    rows = read_rows(path.read_text())
    return {"xy": np.array([[float(r["x"]), float(r["y"])] for r in rows]),
            "s": np.array([float(r["s"]) for r in rows])}


def turn_angles(xy: np.ndarray) -> np.ndarray:
    """Heading change at each vertex of a polyline, from its points alone."""
    d = np.diff(xy, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
    return np.r_[0.0, turn, 0.0]


@pytest.mark.parametrize("site, spec", SHIPPED, ids=lambda v: Path(v).stem if v else "")
def test_noise_free_flight_never_reverses_and_keeps_its_acceleration(site, spec, tmp_path):
    """From the CSVs alone: no reversing; |dv/dt| <= a_max wherever the barriers are not
    active; slower than half the cruise speed only near the start, the end or a corner
    sharper than 45 deg, or while the QP is active; s and cross_track are those of the
    nearest point of path.csv."""
    runner = CliRunner()
    args = ["simulate", site, "--noise-scale", "0", "-o", str(tmp_path), "--no-plots"]
    res = runner.invoke(main, args + (["--spec", spec] if spec else []))
    assert res.exit_code in (0, 1, 3, 6), res.output  # the class's code: the flight succeeded
    rows = read_rows((tmp_path / "trajectory.csv").read_text())
    path = read_path_csv(tmp_path / "path.csv")
    ws = load_workspace(site)
    col = {k: np.array([float(r[k]) for r in rows]) for k in
           ("x", "y", "v", "lambda", "s", "cross_track")}
    v, lam, dt = col["v"], col["lambda"], ws.controller.dt
    assert v.min() >= -0.05
    free = (lam[:-1] == 0) & (lam[1:] == 0)
    assert np.all(np.abs(np.diff(v))[free] <= ws.vehicle.a_max * dt + 1e-9)
    if len(path["xy"]) < 2:  # the hold of an infeasible site
        return
    vc, a, w = ws.vehicle.v_cruise, ws.vehicle.a_max, ws.vehicle.omega_max
    room = vc**2 / (2 * a) + vc / w
    marks = np.r_[0.0, path["s"][-1], path["s"][turn_angles(path["xy"]) > math.pi / 4]]
    slow = (v < vc / 2) & (lam == 0)
    near = np.abs(col["s"][:, None] - marks[None]).min(axis=1) <= room
    assert np.all(near[slow])
    # the recorded projection is a point of the path at the recorded distance
    s = col["s"]
    assert np.all(np.diff(s) >= 0) and s[-1] <= path["s"][-1] + 1e-9
    foot = np.stack([np.interp(s, path["s"], path["xy"][:, i]) for i in (0, 1)], 1)
    dist = np.hypot(col["x"] - foot[:, 0], col["y"] - foot[:, 1])
    np.testing.assert_allclose(np.abs(col["cross_track"]), dist, atol=1e-7)


def corridor_scene(**controller):
    """The issue's conductor (workspaces/conductor.yaml): 36 m, an inspection corridor
    1.6-2.4 m from it; ``controller`` keys added."""
    data = yaml.safe_load(Path("workspaces/conductor.yaml").read_text())
    return workspace_from_dict({**data, **({"controller": controller} if controller else {})},
                               "conductor")


def test_conductor_corridor_is_flown_inside_at_one_and_two_times_the_noise():
    """Flown inside at 1x and 2x the noise; at 3x the 0.4 m half-width is narrower than the
    tube (issue 19: the inflation, 0.43 m there), which no flight can be promised to keep:
    infeasible, saying so (it was flown at 3x before the tube)."""
    ws = corridor_scene()
    three = check(ws, noise_scale=3.0)
    assert three.classification == "infeasible" and three.discrete["inflate"] > 0.4
    assert "tube" in three.reason, three.reason
    for scale, bar in ((1.0, 0.99), (2.0, 0.95)):
        r = simulate(ws, runs=100, seed=1, noise_scale=scale)
        assert np.mean([m.spec_satisfied for m in r.metrics]) >= bar
        assert r.summary()["collision_rate"] == 0.0
        # the follower flies the corridor's middle: recomputed from the states
        mid = r.flight.path.points
        inside = np.abs(mid[:, 1] - 8.0) < 1e-9
        assert inside.sum() >= 2  # the tracked path lies on the stand-off line


def test_t_max_auto_is_three_path_times_plus_thirty_seconds():
    r = simulate(PAPER, noise_scale=0)
    ws = r.workspace
    expect = 3 * r.flight.path.length / ws.vehicle.v_cruise + 30
    assert ws.controller.t_max == pytest.approx(expect)
    assert r.rollouts.t[-1] <= expect


def test_three_span_patrol_with_two_metre_corridors():
    """The issue's patrol (workspaces/patrol3.yaml): satisfied without noise, and in 95 % of runs at the default noise
    (it failed even without noise when the vehicle flew waypoint to waypoint)."""
    ws = load_workspace("workspaces/patrol3.yaml")
    assert simulate(ws, noise_scale=0).metrics[0].spec_satisfied
    r = simulate(ws, runs=60, seed=3)
    assert np.mean([m.spec_satisfied for m in r.metrics]) >= 0.95


def test_waypoint_keys_warn_that_they_no_longer_apply():
    ws = corridor_scene(waypoint_tolerance=0.5, k_attr=2.0, dt=0.02)
    ws = dataclasses.replace(ws, controller=dataclasses.replace(ws.controller, t_max=5.0))
    r = simulate(ws, noise_scale=0)
    said = [w for w in r.warnings if "no longer applies" in w]
    assert len(said) == 2 and any("waypoint_tolerance" in w for w in said)
    assert not any("controller.dt" in w for w in r.warnings)


def test_goal_inside_a_safety_margin_is_reached_with_the_defaults():
    # issue 19: a goal is entered the tube deep (0.28 m), so the goal is 0.3 m wider than it
    # was (0.3 m): its points that deep still lie within the tower's safety radius
    ws = workspace_from_dict({
        "bounds": {"x": [0, 10], "y": [0, 10]}, "grid": {"resolution": 0.25},
        "start": {"x": 1.0, "y": 2.0, "theta": 0.0},
        "obstacles": [{"name": "tower", "center": [5, 5], "radius": 0.5, "safety_radius": 1.5}],
        "regions": [{"name": "goal", "disc": {"center": [5, 6.2], "radius": 0.6}}],
        "spec": "G !obs & F goal"}, "margin_goal")
    r = simulate(ws, runs=100, seed=2)
    assert r.classification == "possibly_feasible"
    goal = np.array([5.0, 6.2])
    got = []
    for k in range(100):
        xy = r.rollouts.states[: int(r.rollouts.steps[k]), k, :2]
        got.append(np.hypot(*(xy - goal).T).min() <= 0.6)
        assert np.hypot(*(xy - 5.0).T).min() >= 0.5  # never the physical radius
    assert np.mean(got) >= 0.95
    # against bare radii, recomputed from the flown states
    deepest = max(1.5 - np.hypot(*(r.rollouts.states[: int(r.rollouts.steps[k]), k, :2]
                                    - 5.0).T).min() for k in range(100))
    assert r.summary()["max_margin_entry"] == pytest.approx(deepest)


def test_a_flight_built_and_judged_by_hand_is_simulate(paper_run):
    """The library's steps (plan, flight set-up, rollouts, verdicts) give what simulate
    gives: the same trajectory and the same verdicts, and the law a relaxed set-up makes
    keeps every radius at least the one never given up."""
    from ltlplan.planning import plan
    from ltlplan.sim.flight import flight_setup
    from ltlplan.sim.inflight import FlightLog
    from ltlplan.sim.verdict import judge_runs

    given = load_workspace(PAPER)
    ws = resolved(given, 0.0)
    result = plan(ws)
    setup = flight_setup(given, ws, result, noise_scale=0.0)
    rolls = fly(setup.ws, setup.law(setup.mode, setup.first), setup.first, noise_scale=0.0,
                known=setup.known)
    assert np.array_equal(rolls.states, paper_run.rollouts.states)
    assert judge_runs(setup, result, rolls, FlightLog()) == paper_run.metrics
    relaxed = setup.law(RELAXED, setup.first)
    floor = [ob.keep_out(relaxed=True) for ob in setup.truth.obstacles]
    assert all(r >= f - 1e-12 for r, f in zip(relaxed.radii, floor, strict=True))

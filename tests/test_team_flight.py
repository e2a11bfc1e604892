"""The team's joint closed loop (issue 24, ltlplan.sim.team): members keep each other apart
with their barriers, a conflict flown without them is the team's ``unsafe``, a member far
from the others flies exactly its single flight, and a start delay is waited at the start.

The team plans are built by hand from single-vehicle plans (the flight reads only each
member's name, workspace, plan and delay, and the separation)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from ltlplan.planning import plan
from ltlplan.sim.outcomes import OUTCOMES
from ltlplan.sim.simulate import simulate
from ltlplan.sim.team import MEMBER_SEED_STRIDE, simulate_team
from ltlplan.workspace import workspace_from_dict

SEPARATION = 1.0


@dataclass(frozen=True)
class Member:
    name: str
    workspace: object
    result: object
    delay: float = 0.0


@dataclass(frozen=True)
class Team:
    members: tuple
    separation: float | None = SEPARATION


def _site(x, y, theta, goal):
    return workspace_from_dict({
        "bounds": {"x": [0, 10], "y": [0, 10]}, "grid": {"resolution": 0.5},
        "start": {"x": x, "y": y, "theta": theta},
        "obstacles": [{"name": "tower", "center": [8, 8.5], "radius": 0.3,
                       "safety_radius": 0.6}],
        "regions": [{"name": "goal", "disc": {"center": goal, "radius": 0.5}}],
        "spec": "G !obs & F goal"})


def _member(name, x, y, theta, goal, delay=0.0):
    ws = _site(x, y, theta, goal)
    return Member(name, ws, plan(ws), delay)


@pytest.fixture(scope="module")
def crossing():
    """Two members whose paths cross at (5, 5) at the same time when flown at once."""
    return Team((_member("a", 1, 5, 0.0, [9, 5]), _member("b", 5, 1, math.pi / 2, [5, 9])))


def _pairwise_min(sim) -> np.ndarray:
    """Per run, the least distance between the two members' bodies over time, recomputed
    from the recorded trajectories (each held at its last state after its end)."""
    a, b = (m.result.rollouts for m in sim.members)
    out = []
    for k in range(sim.runs):
        pa, pb = a.states[: a.steps[k], k, :2], b.states[: b.steps[k], k, :2]
        n = max(len(pa), len(pb))
        pa = np.vstack([pa, np.repeat(pa[-1:], n - len(pa), 0)])
        pb = np.vstack([pb, np.repeat(pb[-1:], n - len(pb), 0)])
        out.append(np.linalg.norm(pa - pb, axis=1).min())
    return np.array(out)


def test_crossing_members_keep_the_separation(crossing):
    sim = simulate_team(crossing, runs=3, seed=4)
    least = _pairwise_min(sim)
    assert (least >= SEPARATION).all()
    np.testing.assert_allclose(sim.min_distance, least)
    assert sim.outcomes == ("success",) * 3
    assert all(p == ("a", "b") for p in sim.min_pair)


def test_crossing_without_barriers_is_unsafe(crossing):
    sim = simulate_team(crossing, runs=3, seed=4, barriers=False)
    least = _pairwise_min(sim)
    assert (least < SEPARATION).all()
    # each member alone is fine: only the pair makes the team unsafe
    assert all(m.result.outcomes["success"] == 3 for m in sim.members)
    assert sim.outcomes == ("unsafe",) * 3
    summary = sim.summary()
    assert summary["outcomes"]["unsafe"] == 3
    assert summary["min_separation"]["distance"] == pytest.approx(least.min())


def test_members_far_apart_fly_their_single_flights():
    team = Team((_member("a", 1, 5, 0.0, [9, 5]), _member("b", 9.5, 0.5, math.pi / 2,
                                                         [9.5, 1.6])))
    sim = simulate_team(team, runs=2, seed=7)
    for i, flight in enumerate(sim.members):
        alone = simulate(team.members[i].workspace, runs=2, seed=7 + i * MEMBER_SEED_STRIDE)
        got = flight.result
        assert [m.outcome for m in got.metrics] == [m.outcome for m in alone.metrics]
        assert got.rollouts.steps.tolist() == alone.rollouts.steps.tolist()
        np.testing.assert_array_equal(got.rollouts.states, alone.rollouts.states)


def test_a_delayed_member_waits_at_its_start(crossing):
    delay = 12.0  # longer than controller.stuck_time: the wait is no stuck flight
    team = Team((crossing.members[0],
                 Member("b", crossing.members[1].workspace, crossing.members[1].result, delay)))
    sim = simulate_team(team, runs=2, seed=1)
    b = sim.members[1].result
    dt = b.workspace.controller.dt
    wait = round(delay / dt)
    start = np.asarray(b.workspace.start)
    for k in range(2):
        np.testing.assert_array_equal(b.rollouts.states[:wait, k], np.repeat(start[None], wait, 0))
        assert not np.allclose(b.rollouts.states[wait + 20, k, :2], start[:2])
        assert b.metrics[k].time_to_goal > delay
    assert sim.outcomes == ("success",) * 2


TEAM_SITE = {
    "name": "team-cross", "bounds": {"x": [0, 10], "y": [0, 10]}, "grid": {"resolution": 0.5},
    "vehicles": [{"name": "a", "start": {"x": 1, "y": 5, "theta": 0}},
                 {"name": "b", "start": {"x": 5, "y": 1, "theta": 1.5708}}],
    "team": {"separation": SEPARATION},
    "regions": [{"name": "east", "disc": {"center": [9, 5], "radius": 0.5}},
                {"name": "north", "disc": {"center": [5, 9], "radius": 0.5}}],
    "spec": {"hard": "true", "tasks": [{"name": "go_east", "formula": "F east"},
                                       {"name": "go_north", "formula": "F north"}]}}


def _read_csv(path):
    import csv

    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_simulate_on_a_team_site_writes_each_vehicle(cli, write_ws, tmp_path):
    import json

    site = write_ws(TEAM_SITE)
    run = cli("simulate", site, "--runs", "2", "--seed", "3", "--json", "-o", "out",
              "--no-plots")
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert [v["name"] for v in summary["vehicles"]] == ["a", "b"]
    rows = _read_csv(tmp_path / "out" / "runs.csv")
    assert [int(r["seed"]) for r in rows] == [3, 4]
    tracks = {v: np.array([[float(r["x"]), float(r["y"])] for r in
                           _read_csv(tmp_path / "out" / f"trajectory-{v}.csv")])
              for v in ("a", "b")}
    n = max(len(p) for p in tracks.values())
    a, b = (np.vstack([p, np.repeat(p[-1:], n - len(p), 0)]) for p in tracks.values())
    least = np.linalg.norm(a - b, axis=1).min()
    assert float(rows[0]["min_pair_distance"]) == pytest.approx(least)
    for r in rows:
        worst = next(o for o in OUTCOMES if o in (r["a_outcome"], r["b_outcome"]))
        unsafe = float(r["min_pair_distance"]) < SEPARATION
        assert r["team_outcome"] == ("unsafe" if unsafe else worst)
    assert summary["outcomes"]["success"] == sum(r["team_outcome"] == "success" for r in rows)


def test_team_plan_flown_home_as_its_timed_paths(write_ws):
    from ltlplan.planning.team import plan_team
    from ltlplan.workspace import load_workspace

    team = plan_team(load_workspace(write_ws(TEAM_SITE)))
    sim = simulate_team(team, runs=1, seed=0)
    assert sim.outcomes == ("success",)
    for mp, flight in zip(team.members, sim.members, strict=True):
        rolls = flight.result.rollouts
        end = rolls.states[rolls.steps[0] - 1, 0, :2]
        # the way home of the timed path is flown: the flight ends where the timed path does
        assert mp.timed.done is not None
        assert np.linalg.norm(end - mp.timed.points[-1, :2]) < 0.5
        assert flight.delay == mp.delay


def test_simulate_on_a_team_site_refuses_a_single_drones_options(cli, write_ws, tmp_path):
    site = write_ws(TEAM_SITE)
    for extra in (["--formula", "F east"], ["--map", "m.html"]):
        run = cli("simulate", site, *extra, "-o", "out")
        assert run.returncode == 2, run.stderr
        assert "Traceback" not in run.stderr
        assert not (tmp_path / "out").exists()


def test_run_k_is_seeded_seed_plus_k_whatever_the_block(crossing):
    both = simulate_team(crossing, runs=2, seed=5)
    second = simulate_team(crossing, runs=1, seed=6)
    assert both.outcomes[1] == second.outcomes[0]
    assert both.min_distance[1] == second.min_distance[0]
    for a, b in zip(both.members, second.members, strict=True):
        n = int(b.result.rollouts.steps[0])
        assert int(a.result.rollouts.steps[1]) == n
        np.testing.assert_array_equal(a.result.rollouts.states[:n, 1], b.result.rollouts.states[:n, 0])

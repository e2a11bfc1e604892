"""Issue 14: obstacles unknown to the plan, sensed in flight, and replanning from where the
vehicle is. Every flight is judged from its files (trajectory.csv, runs.csv, path.csv,
JSON), with the geometry recomputed from the workspace's numbers by numpy and shapely."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml
from click.testing import CliRunner

from ltlplan.cli import main
from ltlplan.planning import check, plan
from ltlplan.robustness import inflation
from ltlplan.workspace import load_workspace

TOWER = "workspaces/unknown/unknown_tower.yaml"
PASSAGE = "workspaces/unknown/closed_passage.yaml"


def rows(path: Path) -> list[dict]:
    return list(csv.DictReader(io.StringIO(path.read_text())))


def site(path: str) -> dict:
    return yaml.safe_load(Path(path).read_text())


def run_cli(args: list[str]) -> tuple[int, dict]:
    res = CliRunner().invoke(main, ["simulate", *args, "--no-plots", "--json"])
    # stdout alone: warnings go to stderr
    return res.exit_code, json.loads(res.stdout) if res.stdout.strip().startswith("{") else {}


def obstacle_shapes(doc: dict) -> list[tuple[str, object, float, float]]:
    """(name, core geometry, physical radius, safety radius) of every obstacle and line."""
    out = [(o["name"], shapely.Point(o["center"]), o["radius"],
            o.get("safety_radius", o["radius"])) for o in doc.get("obstacles", [])]
    out += [(ln["name"], shapely.LineString(ln["points"]), ln["clearance"], ln["clearance"])
            for ln in doc.get("lines", [])]
    return out


def test_unknown_obstacle_is_invisible_to_check():
    """check classifies and costs the site as if the hidden tower were not there."""
    ws = load_workspace(TOWER)
    without = site(TOWER)
    without["obstacles"] = [o for o in without["obstacles"] if o.get("known", True)]
    from ltlplan.workspace import workspace_from_dict

    a, b = check(ws), check(workspace_from_dict(without))
    assert a.classification == b.classification == "feasible"
    assert a.discrete["cost"] == pytest.approx(b.discrete["cost"])
    assert [o.name for o in ws.unknown] == ["hidden_tower"]


def test_unknown_tower_is_sensed_avoided_and_replanned(tmp_path):
    """Noise-free: the tower is sensed within sensor_range of the look-ahead point (not
    before), its safety radius is never entered, at least one replan, the formula (G !obs &
    F goal) holds on the recorded positions, and the replanned path keeps the tower's safety
    radius plus the inflation while the plan's path did not."""
    code, out = run_cli([TOWER, "--noise-scale", "0", "-o", str(tmp_path)])
    assert code == 0, out
    doc = site(TOWER)
    ws = load_workspace(TOWER)
    traj = rows(tmp_path / "trajectory.csv")
    xy = np.array([[float(r["x"]), float(r["y"])] for r in traj])
    th = np.array([float(r["theta"]) for r in traj])
    look = ws.vehicle.lookahead
    q = xy + look * np.c_[np.cos(th), np.sin(th)]
    hidden = next(o for o in doc["obstacles"] if o.get("known") is False)
    centre = np.array(hidden["center"])
    surface_gap = np.hypot(*(q - centre).T) - hidden["radius"]
    sensed = np.array(["hidden_tower" in r["sensed"].split(";") for r in traj])
    first = int(np.argmax(sensed))
    assert sensed.any() and sensed[first:].all()
    assert surface_gap[first] <= doc["vehicle"]["sensor_range"] + 1e-9
    assert np.all(surface_gap[:first] > doc["vehicle"]["sensor_range"])
    # never inside any safety radius; the goal entered: the formula's word, geometrically
    for _, core, _, safety in obstacle_shapes(doc):
        assert shapely.distance(core, shapely.points(xy)).min() >= safety
    goal = doc["regions"][0]["disc"]
    assert (np.hypot(*(xy - goal["center"]).T) <= goal["radius"]).any()
    replans = np.array([int(r["replans"]) for r in traj])
    assert replans[-1] >= 1 and np.all(np.diff(replans) >= 0)
    assert len(out["replans"]) == replans[-1] and out["final_classification"] == "feasible"
    t_first = float(traj[int(np.argmax(replans >= 1))]["t"])
    assert out["replans"][0]["t"] == pytest.approx(t_first, abs=ws.controller.dt + 1e-9)
    assert out["outcome"] == "success" and out["spec_satisfied"]
    # the plan's path goes through the tower's margin, the adopted one keeps it; path.csv
    # holds the plan's path up to where it was left
    paths = rows(tmp_path / "path.csv")
    by = {}
    for r in paths:
        by.setdefault(int(r["path"]), []).append((float(r["x"]), float(r["y"])))
    assert len(by) >= 2
    planned = plan(ws, noise_scale=0.0)
    whole_plan = [ws.start[:2]] + [(w.x, w.y) for w in planned.waypoints]
    need = hidden["safety_radius"] + inflation(ws, noise_scale=0.0)  # the flight's
    final = shapely.LineString(by[max(by)])
    assert shapely.distance(final, shapely.Point(centre)) >= need - 1e-6
    assert shapely.distance(shapely.LineString(whole_plan), shapely.Point(centre)) < need
    # the recorded arc length runs along the joined paths
    s = np.array([float(r["s"]) for r in traj])
    assert np.all(np.diff(s) >= 0)


def test_unknown_tower_noisy_runs_succeed(tmp_path):
    """With noise, at least 95 % of 200 runs succeed, each having replanned."""
    code, out = run_cli([TOWER, "--runs", "200", "-o", str(tmp_path)])
    runs = rows(tmp_path / "runs.csv")
    assert len(runs) == 200
    ok = sum(r["outcome"] == "success" for r in runs)
    assert ok >= 190, out.get("outcomes")
    assert all(int(r["replans"]) >= 1 for r in runs)
    assert code == 0 and out["replans"]["total"] >= 200


def test_closed_passage_holds_safe_and_exits_infeasible(tmp_path):
    """The sensed obstacle closes the only gap: no safety radius (or line clearance) is ever
    entered, the run ends in hold, final_classification infeasible, exit 1."""
    code, out = run_cli([PASSAGE, "--noise-scale", "0", "-o", str(tmp_path)])
    assert code == 1
    assert out["classification"] == "feasible"
    assert out["final_classification"] == "infeasible" and out["outcome"] == "abandoned"
    assert out["replans"] and out["replans"][-1]["classification"] == "infeasible"
    traj = rows(tmp_path / "trajectory.csv")
    xy = np.array([[float(r["x"]), float(r["y"])] for r in traj])
    for _, core, _, safety in obstacle_shapes(site(PASSAGE)):
        assert shapely.distance(core, shapely.points(xy)).min() >= safety
    assert traj[-1]["mode"] == "hold"


def test_sensor_range_too_short_is_an_input_error(tmp_path):
    """A range shorter than the margin plus the inflation plus v_max dt: exit 2, the key named."""
    doc = site(TOWER)
    doc["vehicle"]["sensor_range"] = 0.3
    bad = tmp_path / "short.yaml"
    bad.write_text(yaml.safe_dump(doc))
    res = CliRunner().invoke(main, ["simulate", str(bad), "-o", str(tmp_path / "o"),
                                    "--no-plots", "--noise-scale", "0"])
    assert res.exit_code == 2 and "vehicle.sensor_range" in res.output
    assert not (tmp_path / "o" / "trajectory.csv").exists()


def test_sensed_obstacle_off_the_path_does_not_replan(tmp_path):
    """An unknown obstacle sensed beside the path, clear of it by more than the inflation:
    sensed, no replan."""
    doc = site(TOWER)
    hidden = next(o for o in doc["obstacles"] if o.get("known") is False)
    hidden["center"] = [10, 1.5]
    ws_file = tmp_path / "beside.yaml"
    ws_file.write_text(yaml.safe_dump(doc))
    code, out = run_cli([str(ws_file), "--noise-scale", "0", "-o", str(tmp_path / "o")])
    assert code == 0 and out["outcome"] == "success"
    traj = rows(tmp_path / "o" / "trajectory.csv")
    xy = np.array([[float(r["x"]), float(r["y"])] for r in traj])
    gap = np.hypot(*(xy - hidden["center"]).T).min() - hidden["safety_radius"]
    assert math.isfinite(gap) and gap > inflation(load_workspace(str(ws_file)), 0.0)
    assert "hidden_tower" in traj[-1]["sensed"] and out["replans"] == []


def test_trajectory_figure_marks_each_sensing_and_replan(tmp_path):
    """The figure marks one cross per obstacle sensed and one diamond per replan of each run,
    counted against the result's replans and sensing times."""
    from matplotlib.figure import Figure

    from ltlplan.plots import draw_unknown, save_trajectories
    from ltlplan.sim.simulate import simulate

    result = simulate(TOWER, runs=3, seed=4)
    ax = Figure().subplots()
    marked_sensed, marked_replans = draw_unknown(ax, result)
    replans = [len(result.log.replans(k)) for k in range(3)]
    assert marked_replans == sum(replans) >= 3
    assert marked_sensed == sum(len(result.sensed(k)) for k in range(3)) >= 3
    hatched = [p for p in ax.patches if p.get_hatch()]
    assert len(hatched) == len(result.log.unknown) == 1
    assert save_trajectories(result, tmp_path / "t.png").stat().st_size > 0


STUCK = "workspaces/unknown/stuck_wall.yaml"


def _first_stuck(t: np.ndarray, s: np.ndarray, since: float, window: int) -> int | None:
    """The first step, ``window`` steps or more after ``since``, over whose last ``window``
    steps the recorded arc length gained less than 5 cm (the loop's stuck test)."""
    for i in range(window, len(s)):
        if t[i] >= since + window * (t[1] - t[0]) - 1e-9 and s[i] - s[i - window] < 0.05:
            return i
    return None


@pytest.mark.parametrize("known", [False, True])
def test_stuck_run_replans_first_and_ends_stuck_a_stuck_time_later(tmp_path, known):
    """Against the wall the formula does not forbid, the vehicle stops at its clearance (never
    inside it). Unknown: the first stuck step recomputed from the CSV's arc length is the
    replan logged as ``stuck``, and the run ends at the first stuck step at least stuck_time
    after that replan, as ``stuck``. Known (no sensed obstacle, nothing to replan on): the run
    ends at its first stuck step."""
    doc = site(STUCK)
    doc["lines"][0]["known"] = known
    ws_file = tmp_path / "wall.yaml"
    ws_file.write_text(yaml.safe_dump(doc))
    code, out = run_cli([str(ws_file), "--noise-scale", "0", "-o", str(tmp_path / "o")])
    assert out["outcome"] == "stuck" and code == 5
    traj = rows(tmp_path / "o" / "trajectory.csv")
    t = np.array([float(r["t"]) for r in traj])
    s = np.array([float(r["s"]) for r in traj])
    xy = np.array([[float(r["x"]), float(r["y"])] for r in traj])
    wall = shapely.LineString(doc["lines"][0]["points"])
    assert shapely.distance(wall, shapely.points(xy)).min() >= doc["lines"][0]["clearance"]
    dt = t[1] - t[0]
    window = round(doc["controller"]["stuck_time"] / dt)
    if known:
        assert out["replans"] == []
        assert _first_stuck(t, s, 0.0, window) == len(t) - 1
        return
    reasons = [r["reason"] for r in out["replans"]]
    assert reasons[0].startswith("sensed") and reasons.count("stuck") == 1
    sensed_at, stuck_at = out["replans"][0]["t"], out["replans"][reasons.index("stuck")]["t"]
    first = _first_stuck(t, s, sensed_at, window)
    assert first is not None and t[first] + dt == pytest.approx(stuck_at, abs=dt + 1e-9)
    last = _first_stuck(t, s, stuck_at, window)
    assert last is not None and abs(last - (len(t) - 1)) <= 1
    assert t[-1] >= stuck_at + doc["controller"]["stuck_time"] - dt
    replans = np.array([int(r["replans"]) for r in traj])
    assert replans[-1] == len(out["replans"]) == 2

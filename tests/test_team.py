"""Issue 24, the team's planning: the exact allocation against an enumeration of its own
(every assignment, each vehicle planned alone by plan()), the separation against dense
sampling of the timed paths, the CLI's files and JSON, the workspace's errors."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys

import numpy as np
import pymap3d
import pytest
import yaml

from ltlplan.planning import plan
from ltlplan.planning.team import DELAY_TOL, _delays, _least_delay, min_separation, plan_team
from ltlplan.workspace import workspace_from_dict

BASE = {"bounds": {"x": [0, 12], "y": [0, 8]}, "grid": {"resolution": 1}}


def _site(rng: np.random.Generator, tasks: int, vehicles: int) -> dict:
    boxes = [(int(rng.integers(0, 10)), int(rng.integers(0, 6))) for _ in range(tasks)]
    starts = [(0.5 + 11 * k / max(1, vehicles - 1), 0.5 + 7 * (k % 2)) for k in range(vehicles)]
    return {**BASE,
            "regions": [{"name": f"r{i}", "rect": {"min": [x, y], "max": [x + 2, y + 2]}}
                        for i, (x, y) in enumerate(boxes)],
            "vehicles": [{"name": f"v{k}", "start": {"x": x, "y": y},
                          "vehicle": {"v_max": 1.0 + k}} for k, (x, y) in enumerate(starts)],
            "spec": {"hard": "G !obs", "tasks": [{"name": f"t{i}", "formula": f"F r{i}"}
                                                 for i in range(tasks)]}}


def _alone(doc: dict, k: int, tasks: list[int]) -> float:
    """Vehicle k planned alone for its tasks: its own single-drone document."""
    v = doc["vehicles"][k]
    single = {key: val for key, val in doc.items() if key not in ("vehicles", "spec")}
    single.update(start=v["start"], vehicle=v["vehicle"])
    formula = " & ".join(["G !obs", *(f"F r{i}" for i in tasks)])
    r = plan(workspace_from_dict(single), formula=formula)
    return r.path.length() / (0.8 * v["vehicle"]["v_max"])  # its waypoints flown once


@pytest.mark.parametrize("seed", [1, 2])
def test_exact_allocation_is_the_enumerations_optimum(seed):
    doc = _site(np.random.default_rng(seed), tasks=3, vehicles=2)
    cache: dict = {}
    best = None
    for assign in itertools.product(range(2), repeat=3):
        times = []
        for k in range(2):
            mine = tuple(i for i, a in enumerate(assign) if a == k)
            if (k, mine) not in cache:
                cache[(k, mine)] = _alone(doc, k, list(mine))
            times.append(cache[(k, mine)])
        key = (max(times), sum(times))
        best = key if best is None or key < best else best
    team = plan_team(workspace_from_dict(doc), method="exact")
    assert team.makespan == pytest.approx(best[0], rel=1e-9)
    assert team.total_time == pytest.approx(best[1], rel=1e-9)
    done = sorted(t for m in team.members for t in m.tasks)
    assert done == ["t0", "t1", "t2"]  # each task exactly once
    assert all(m.result.verified["word"] for m in team.members)
    assert 0 < team.lower_bound <= team.makespan  # a true bound holds on the optimum
    scalable = plan_team(workspace_from_dict(doc), method="scalable")
    assert scalable.makespan >= team.makespan - 1e-9
    assert sorted(t for m in scalable.members for t in m.tasks) == done


def _crossing(separation: float) -> dict:
    """Two drones whose straight ways cross at the same time if started together."""
    return {**BASE,
            "regions": [{"name": "east", "rect": {"min": [10, 3], "max": [12, 5]}},
                        {"name": "north", "rect": {"min": [5, 6], "max": [7, 8]}}],
            "vehicles": [{"name": "a", "start": {"x": 0.5, "y": 4.0}},
                         {"name": "b", "start": {"x": 6.0, "y": 0.5}}],
            "team": {"separation": separation},
            "spec": {"hard": "G !obs", "tasks": [{"name": "te", "formula": "F east"},
                                                 {"name": "tn", "formula": "F north"}]}}


def _sampled(team) -> tuple[float, float]:
    end = max(float(m.timed.t[-1]) for m in team.members) + 5
    t = np.linspace(0, end, 400_001)
    pa, pb = (m.timed.position(t) for m in team.members)
    d = np.linalg.norm(pa - pb, axis=1)
    return float(d.min()), float(t[np.argmin(d)])


def _head_on(separation: float) -> dict:
    """Two drones flying the same corridor end to end in opposite directions."""
    return {**BASE,
            "regions": [{"name": "w", "rect": {"min": [2, 3], "max": [4, 5]}},
                        {"name": "e", "rect": {"min": [8, 3], "max": [10, 5]}}],
            "vehicles": [{"name": "a", "start": {"x": 0.5, "y": 4.0}},
                         {"name": "b", "start": {"x": 11.5, "y": 4.0}}],
            "team": {"separation": separation},
            "spec": {"hard": "G !obs", "tasks": [{"name": "we", "formula": "F (w & F e)"},
                                                 {"name": "ew", "formula": "F (e & F w)"}]}}


def test_separation_holds_when_sampled_densely():
    free = plan_team(workspace_from_dict({k: v for k, v in _head_on(2.0).items()
                                          if k != "team"}))
    close, _ = _sampled(free)
    assert free.min_separation["distance"] == pytest.approx(close, abs=1e-3)
    assert close < 2.0 and all(m.delay == 0 for m in free.members)
    team = plan_team(workspace_from_dict(_head_on(2.0)))
    assert sorted(t for m in team.members for t in m.tasks) == ["ew", "we"]
    sampled, _ = _sampled(team)
    assert sampled >= 2.0 - 1e-6
    assert team.min_separation["distance"] == pytest.approx(sampled, abs=1e-3)
    # the separated plan is no faster than the free one, and no slower than the free
    # allocation delayed (the search weighs delays against other allocations)
    assert team.makespan >= free.makespan - 1e-9
    paths = [m.timed for m in free.members]
    delays = _delays(paths, 2.0, max(m.workspace.vehicle.v_cruise for m in free.members))
    assert any(d > 0 for d in delays)
    assert team.makespan <= max(p.finish + d for p, d in zip(paths, delays)) + 1e-9


def test_start_delay_is_the_least_clear_one():
    free = plan_team(workspace_from_dict({k: v for k, v in _head_on(2.0).items()
                                          if k != "team"}))
    paths = [m.timed for m in free.members]
    extra = _least_delay(paths, 1, 2.0, step=0.5, limit=100.0)
    assert extra is not None
    sep = min_separation([paths[0], paths[1].delayed(extra)])["distance"]
    assert sep >= 2.0
    # brute force: no delay on a fine grid below it (less the tolerance) is clear
    for d in np.arange(0.0, extra - DELAY_TOL, 0.01):
        assert min_separation([paths[0], paths[1].delayed(d)])["distance"] < 2.0


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "ltlplan.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, check=False)


def test_cli_writes_one_file_per_vehicle_and_the_json(tmp_path):
    doc = {**_crossing(2.0), "origin": {"lat": 47.4, "lon": 8.5, "alt": 400.0},
           "altitude": 30.0}
    site = tmp_path / "team.yaml"
    site.write_text(yaml.safe_dump(doc))
    run = _cli("plan", site, "-o", tmp_path / "m.plan", "--json", "-q", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert [v["name"] for v in data["vehicles"]] == ["a", "b"]
    homes = 0
    for v in data["vehicles"]:
        plan_file = json.loads((tmp_path / f"m-{v['name']}.plan").read_text())
        assert plan_file["mission"]["items"]
        times = [w["t"] for w in v["waypoints"]]
        assert times == sorted(times) and times[0] >= v["delay"]
        # the file's last NAV_WAYPOINT (home, after the plan) is where the timed path ends
        nav = [i["params"] for i in plan_file["mission"]["items"] if i["command"] == 16]
        east, north, _ = pymap3d.geodetic2enu(nav[-1][4], nav[-1][5], 400.0, 47.4, 8.5, 400.0)
        assert math.dist((east, north), v["timed_path"]["points"][-1]) < 0.05
        homes += v["home_s"] > 0
    assert homes  # some vehicle flies a way home: the timed paths include it
    assert data["makespan"] == max(v["finish"] for v in data["vehicles"])
    assert data["min_separation"]["distance"] >= 2.0
    single = _cli("plan", site, "--formula", "G !obs", cwd=tmp_path)
    assert single.returncode == 2 and "spec.tasks" in single.stderr


@pytest.mark.parametrize(("change", "key"), [
    (lambda d: d.update(start={"x": 1, "y": 1}), "team.yaml: start:"),
    (lambda d: d["vehicles"][1].update(start={"x": 50, "y": 1}), "vehicles[1].start:"),
    (lambda d: d["vehicles"][1].update(name="a"), "vehicles[1].name:"),
    (lambda d: d["vehicles"][0].update(vehicle={"v_max": -1}), "vehicles[0].vehicle.v_max:"),
    (lambda d: d["vehicles"][0].update(colour="red"), "vehicles[0].colour:"),
    (lambda d: d["spec"]["tasks"][0].update(weight=-1), "spec.tasks[0].weight:"),
    (lambda d: d["spec"]["tasks"][1].update(name="te"), "spec.tasks[1].name:"),
    (lambda d: d.update(team={"separation": 0}), "team.separation:"),
    (lambda d: d["vehicles"][1].update(start={"x": 1.0, "y": 4.0}), "vehicles[1].start:"),
    (lambda d: (d.pop("vehicles"), d.update(start={"x": 1, "y": 1})), "team.yaml: team:"),
])
def test_workspace_errors_name_the_file_and_key(tmp_path, change, key):
    doc = _crossing(2.0)
    change(doc)
    site = tmp_path / "team.yaml"
    site.write_text(yaml.safe_dump(doc))
    run = _cli("plan", site, cwd=tmp_path)
    assert run.returncode == 2, run.stderr
    first = run.stderr.splitlines()[0]
    assert key in first and "Traceback" not in run.stderr


def test_tasks_on_a_single_drone_site_are_its_mission():
    doc = {**BASE, "start": {"x": 0.5, "y": 0.5},
           "regions": [{"name": "g", "rect": {"min": [9, 5], "max": [11, 7]}}],
           "spec": {"hard": "G !obs", "tasks": [{"name": "tg", "formula": "F g"}]}}
    ws = workspace_from_dict(doc)
    assert ws.vehicles == () and "F g" in ws.spec
    assert math.isclose(plan(ws).cost, plan(ws, formula="G !obs & F g").cost)


def _sortie_site() -> dict:
    """One battery vehicle that needs two sorties for both photos (and a slow one)."""
    return {"bounds": {"x": [0, 6], "y": [0, 2]}, "grid": {"resolution": 1, "connectivity": 4},
            "regions": [{"name": "pad", "rect": {"min": [0, 0], "max": [1, 1]}},
                        {"name": "a", "rect": {"min": [5, 0], "max": [6, 1]}},
                        {"name": "b", "rect": {"min": [5, 1], "max": [6, 2]}}],
            "actions": [{"name": "photo_a", "at": "a", "hover": 2},
                        {"name": "photo_b", "at": "b", "hover": 3}],
            "stations": [{"region": "pad", "swap_time": 1}],
            "vehicle": {"v_max": 2, "v_cruise": 1, "power": [[0, 360], [2, 360]]},
            "vehicles": [{"name": "v", "start": {"x": 0.5, "y": 0.5},
                          "vehicle": {"battery": {"energy_wh": 2.0, "reserve": 0.2}}},
                         {"name": "w", "start": {"x": 1.5, "y": 1.5},
                          "vehicle": {"v_max": 0.06, "v_cruise": 0.05}}],
            "spec": {"hard": "G !obs", "tasks": [{"name": "ta", "formula": "F photo_a"},
                                                 {"name": "tb", "formula": "F photo_b"}]}}


def test_sorties_are_timed_with_their_hovers_and_swaps():
    team = plan_team(workspace_from_dict(_sortie_site()), method="exact")
    v = team.members[0]
    sorties = v.result.sortie_plan
    assert v.tasks == ("ta", "tb") and len(sorties) >= 2
    # each sortie takes off and lands inside the pad (a cell that only touches it is no station)
    assert all(0 <= w.x <= 1 and 0 <= w.y <= 1 for s in sorties
               for w in (s.waypoints[0], s.waypoints[-1]))
    # recomputed from the sorties: legs at v_cruise, each action's hover, a swap between
    flown = sum(math.dist((p.x, p.y), (q.x, q.y)) for s in sorties
                for p, q in itertools.pairwise(s.waypoints))
    hovers = sum(a.hover for s in sorties for _, a in s.actions)
    assert v.timed.finish - v.delay == pytest.approx(flown / 1.0 + hovers + len(sorties) - 1)
    assert team.makespan == pytest.approx(v.timed.finish)
    times = v.timed.waypoint_times()
    end = len(sorties[0].waypoints) - 1  # the landing, then the next take-off there
    assert times[end + 1] - times[end] == pytest.approx(1.0)
    assert v.result.verified["mission"] == {"hard": True, "ta": True, "tb": True}


def test_a_long_task_list_is_flown_in_order_and_checked_against_the_mission():
    from ltlplan.interfaces.spot import lasso_word_accepted, parse_formula

    doc = {**BASE,
           "regions": [{"name": f"r{i}", "rect": {"min": [2 * i + 1, 1 + i % 2 * 4],
                                                   "max": [2 * i + 2, 2 + i % 2 * 4]}}
                       for i in range(5)],
           "vehicles": [{"name": "solo", "start": {"x": 0.5, "y": 0.5}}],
           "spec": {"hard": "G !obs", "tasks": [{"name": f"t{i}", "formula": f"F r{i}"}
                                                for i in range(5)]}}
    ws = workspace_from_dict(doc)
    team = plan_team(ws)
    (m,) = team.members
    assert "& F(" in m.result.formula  # sequenced: F (p & F (...)), not the conjunction
    mission = m.result.verified["mission"]
    assert set(mission) == {"hard", "t0", "t1", "t2", "t3", "t4"} and all(mission.values())
    # the same word against the whole conjunction as one automaton (small enough here)
    whole = parse_formula("G !obs & " + " & ".join(f"F r{i}" for i in range(5)))
    assert lasso_word_accepted(whole, *m.result.verification.letters, ws.aps)


def _walled() -> dict:
    """A wall splits the site: 'west' cannot reach the east half; 'caged' is inside an
    obstacle, no vehicle can do it."""
    return {**BASE,
            "obstacles": [{"name": "wall", "polygon": [[5.5, 0], [6.5, 0], [6.5, 8], [5.5, 8]],
                           "safety_buffer": 0.2},
                          {"name": "rock", "center": [2.5, 6.5], "radius": 1.2, "safety_radius": 1.4}],
            "regions": [{"name": "e", "rect": {"min": [9, 3], "max": [11, 5]}},
                        {"name": "w", "rect": {"min": [1, 1], "max": [3, 3]}},
                        {"name": "cage", "disc": {"center": [2.5, 6.5], "radius": 0.3}}],
            "vehicles": [{"name": "west", "start": {"x": 0.5, "y": 4.0}},
                         {"name": "east", "start": {"x": 11.5, "y": 0.5}}],
            "spec": {"hard": "G !obs", "tasks": [{"name": "te", "formula": "F e"},
                                                 {"name": "tw", "formula": "F w"},
                                                 {"name": "tc", "formula": "F cage"}]}}


def test_team_check_names_who_can_do_what_as_plan_does(tmp_path):
    from ltlplan.planning.team import check_team

    doc = _walled()
    found = check_team(workspace_from_dict(doc))
    for t in found["tasks"]:  # against plan() of every (vehicle, task), one by one
        formula = {n: f for n, f in ((x["name"], x["formula"]) for x in doc["spec"]["tasks"])}
        able = []
        for v in doc["vehicles"]:
            single = {k: val for k, val in doc.items() if k not in ("vehicles", "spec")}
            r = plan(workspace_from_dict({**single, "start": v["start"]}),
                     formula=f"G !obs & {formula[t['name']]}")
            able += [v["name"]] if r.feasible and r.lasso is not None else []
        assert t["vehicles"] == able
    assert found["classification"] == "infeasible" and "tc" in found["reason"]
    site = tmp_path / "team.yaml"
    site.write_text(yaml.safe_dump(doc))
    run = _cli("check", site, "--json", cwd=tmp_path)
    assert run.returncode == 1 and json.loads(run.stdout)["classification"] == "infeasible"

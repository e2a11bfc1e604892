"""Issue 24's quality bar: workspaces/team_line.yaml (3 vehicles, 9 span tasks on an imported
line) planned by ``ltlplan plan``: each task exactly once, every written mission file's path
accepted by its vehicle's formula (recomputed from the files by Spot), the least pairwise
distance over time >= the separation (recomputed by dense sampling of the timed paths), the
makespan against one vehicle doing all nine (the baseline, planned in the same run); then a
6 vehicles x 30 span tasks site planned by the scalable method, its time and gap.

    python bench/bench_team.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ltlplan.export.reread import read_back
from ltlplan.interfaces.spot import lasso_word_accepted, parse_formula
from ltlplan.paths.verify import lasso_letters
from ltlplan.planning.team import plan_team
from ltlplan.workspace import load_workspace, workspace_from_dict

SITE = ROOT / "workspaces" / "team_line.yaml"


def _sampled_min(team) -> float:
    horizon = max(float(m.timed.t[-1]) for m in team.members) + 1.0
    t = np.linspace(0.0, horizon, 200_001)
    pos = [m.timed.position(t) for m in team.members]
    return min(float(np.linalg.norm(a - b, axis=1).min())
               for i, a in enumerate(pos) for b in pos[i + 1:])


def _files_accepted(ws, data: dict) -> bool:
    """Every vehicle's .plan read back and its path's word checked against its own spec."""
    ok = True
    for v in data["vehicles"]:
        mws = ws.for_member(v["name"])
        tasks = [f for n, f, _ in ws.tasks if n in v["tasks"]]
        formula = parse_formula(" & ".join([f"({ws.spec})", *(f"({f})" for f in tasks)]))
        for f in v["files"]:
            back = read_back(Path(f).read_text(), "qgc", ws.origin, len(v["waypoints"]))
            pts = list(back.waypoints) + list(back.way)
            prefix, cycle = lasso_letters(mws, mws.start[:2], pts[:-1], pts[-1:])
            ok &= lasso_word_accepted(formula, prefix, cycle, mws.aps)
    return ok


def site_bar() -> None:
    ws = load_workspace(SITE)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", "ltlplan.cli", "plan", str(SITE), "--json",
                              "-o", f"{d}/m.plan", "-q"], capture_output=True, text=True, check=False,
                             env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
        wall = time.perf_counter() - t0
        if run.returncode != 0:
            print(run.stderr)
            raise SystemExit(f"plan exited {run.returncode}")
        data = json.loads(run.stdout)
        accepted = _files_accepted(ws, data)
    tasks = [t for v in data["vehicles"] for t in v["tasks"]]
    once = sorted(tasks) == sorted(n for n, _, _ in ws.tasks)
    team = plan_team(ws)
    sampled = _sampled_min(team)
    alone = replace(ws, vehicles=ws.vehicles[:1], team_separation=None)
    t1 = time.perf_counter()
    baseline = plan_team(alone, method="scalable", home=False)
    t_base = time.perf_counter() - t1
    ratio = data["makespan"] / baseline.makespan
    print(f"team_line: {len(ws.vehicles)} vehicles, {len(ws.tasks)} tasks, plan {wall:.1f} s")
    for v in data["vehicles"]:
        print(f"  {v['name']}: {', '.join(v['tasks'])}; {v['time_s']:.1f} s, delay "
              f"{v['delay']:.1f} s, files {len(v['files'])}")
    print(f"  each task exactly once: {once}; files accepted by their formulas: {accepted}")
    print(f"  min separation: {data['min_separation']['distance']:.2f} m (closed form), "
          f"{sampled:.2f} m (sampled), required {ws.team_separation:g} m")
    print(f"  makespan {data['makespan']:.1f} s vs one vehicle {baseline.makespan:.1f} s "
          f"({t_base:.1f} s to plan): {100 * ratio:.1f} % (bar <= 40 %)")


def big_site(vehicles: int = 6, spans: int = 15) -> dict:
    """A straight line of ``spans`` spans, both sides inspected (2 x spans tasks), the
    vehicles spread along the south side."""
    length = 60.0 * spans
    towers = [[60.0 * i, 0.0] for i in range(spans + 1)]
    inspections, tasks = [], []
    for i in range(spans):
        for side in ("left", "right"):
            name = f"s{i + 1}_{side}"
            inspections.append({"name": name, "line": "l", "from": i / spans,
                                "to": (i + 1) / spans, "standoff": 6.0, "side": side,
                                "width": 3.0})
            tasks.append({"name": name, "formula": f"F ({name}_start & ({name} U {name}_end))"})
    return {"bounds": {"x": [-20, length + 20], "y": [-20, 20]},
            "grid": {"resolution": 1.0, "mask": {"buffer": 10.0}},
            "obstacles": [{"name": f"t{i}", "center": p, "radius": 1.0, "safety_radius": 2.0}
                          for i, p in enumerate(towers)],
            "lines": [{"name": "l", "points": [towers[0], towers[-1]], "clearance": 1.0}],
            "inspections": inspections,
            "vehicle": {"v_max": 8.0},
            "vehicles": [{"name": f"v{k}", "start": {"x": length * (k + 0.5) / vehicles,
                                                      "y": -16.0 if k % 2 else 16.0}}
                         for k in range(vehicles)],
            "team": {"separation": 5.0},
            "spec": {"hard": "G !obs", "tasks": tasks}}


def scale_bar() -> None:
    ws = workspace_from_dict(big_site(), "<6 x 30>")
    t0 = time.perf_counter()
    team = plan_team(ws, method="scalable")
    wall = time.perf_counter() - t0
    print(f"6 vehicles x 30 tasks: {wall:.1f} s (bar < 60 s), makespan {team.makespan:.1f} s, "
          f"lower bound {team.lower_bound:.1f} s, gap {100 * team.gap:.1f} %, min separation "
          f"{team.min_separation['distance']:.2f} m")


if __name__ == "__main__":
    site_bar()
    scale_bar()

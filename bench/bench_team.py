"""Issue 24's quality bars, each site planned by ``ltlplan plan --json -o`` in a subprocess
and judged from what it wrote:

- each task done by exactly one vehicle;
- every vehicle's mission file (QGC .plan) read back by ``json`` and ``pymap3d`` (not
  ltlplan's reader), its path's word (the file's points, the way home included, staying at
  the last) accepted by its mission (``hard`` and each of its tasks, by Spot one formula at
  a time: exact for their conjunction);
- the least pairwise distance over time >= the separation, by dense sampling of the timed
  paths in the JSON (``np.interp``, not ltlplan's closed form);
- the makespan (lasso times, the way home not counted) against the best single vehicle
  doing every task (the baseline, planned in the same run, timed the same way), and
  against the lower bound.

Sites: workspaces/team/line.yaml (3 vehicles, 9 span sides of an imported line; bar:
makespan <= 40 % of one vehicle's) and a generated line of 6 vehicles x 30 span sides
(bar: the whole process under 60 s).

    python bench/bench_team.py
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pymap3d
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ltlplan.paths.verify import lasso_letters
from ltlplan.planning.team import mission_word_accepted, plan_team
from ltlplan.workspace import load_workspace

SITE = ROOT / "workspaces" / "team" / "line.yaml"
NAV_WAYPOINT = 16


def _file_points(path: str, ws) -> list[tuple[float, float]]:
    """The NAV_WAYPOINTs of a QGC .plan, in local metres (pymap3d, the site's origin)."""
    items = json.loads(Path(path).read_text())["mission"]["items"]
    o = ws.origin
    out = []
    for it in items:
        if it["command"] == NAV_WAYPOINT:
            lat, lon = it["params"][4], it["params"][5]
            e, n, _ = pymap3d.geodetic2enu(lat, lon, o.alt, o.lat, o.lon, o.alt)
            out.append((float(e), float(n)))
    return out


def _files_accepted(ws, data: dict) -> dict[str, bool]:
    """Per vehicle: every file's word accepted by its mission (hard and each task)."""
    out = {}
    for v in data["vehicles"]:
        mws = ws.for_member(v["name"])
        ok = True
        for f in v["files"]:
            pts = _file_points(f, ws)
            prefix, cycle = lasso_letters(mws, mws.start[:2], pts[:-1], pts[-1:])
            ok &= all(mission_word_accepted(ws, v["tasks"], prefix, cycle).values())
        out[v["name"]] = bool(ok and v["files"])
    return out


def _sampled_min(data: dict, samples: int = 400_001) -> float:
    """The least pairwise distance of the JSON's timed paths, sampled densely (a vehicle
    stays at its last point; a recurrent one would repeat its cycle: none here)."""
    paths = [v["timed_path"] for v in data["vehicles"]]
    assert all(p["cycle"] is None for p in paths), "a recurrent plan: sample its cycles"
    end = max(p["t"][-1] for p in paths) + 1.0
    t = np.linspace(0.0, end, samples)
    pos = [np.stack([np.interp(t, p["t"], np.asarray(p["points"])[:, d]) for d in (0, 1)],
                    axis=1) for p in paths]
    return min(float(np.linalg.norm(a - b, axis=1).min())
               for i, a in enumerate(pos) for b in pos[i + 1:])


def _run_plan(site: Path, out: str) -> tuple[dict, float, float]:
    """The JSON of ``ltlplan plan`` on ``site``, its wall and CPU seconds (user + system:
    the machine may be shared)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "ltlplan.cli", "plan", str(site), "--json",
                          "-o", f"{out}/m.plan", "-q"], capture_output=True, text=True,
                         check=False, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    if run.returncode != 0:
        print(run.stderr)
        raise SystemExit(f"plan exited {run.returncode}")
    return json.loads(run.stdout), wall, cpu


def _baseline(ws) -> tuple[float, str]:
    """The best single vehicle's lasso time for every task (no separation to keep): each
    vehicle planned alone for all of them, timed as the team is."""
    best = None
    for m in ws.vehicles:
        alone = plan_team(replace(ws, vehicles=(m,), team_separation=None), method="scalable",
                          home=False)  # the way home is not in the makespan
        if best is None or alone.makespan < best[0]:
            best = (alone.makespan, m.name)
    return best


def judge(name: str, ws, site: Path, bar: str, baseline: bool = True) -> None:
    with tempfile.TemporaryDirectory() as d:
        data, wall, cpu = _run_plan(site, d)
        accepted = _files_accepted(ws, data)
    tasks = sorted(t for v in data["vehicles"] for t in v["tasks"])
    once = tasks == sorted(n for n, _, _ in ws.tasks)
    sampled = _sampled_min(data)
    t1 = time.perf_counter()
    base, who = _baseline(ws) if baseline else (None, None)
    t_base = time.perf_counter() - t1
    sep = ws.team_separation
    print(f"{name}: {len(ws.vehicles)} vehicles, {len(ws.tasks)} tasks, `ltlplan plan` "
          f"{wall:.1f} s whole process, {cpu:.1f} s CPU ({data['method']}; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    for v in data["vehicles"]:
        print(f"  {v['name']}: {len(v['tasks'])} tasks {', '.join(v['tasks'])}; "
              f"{v['time_s']:.1f} s + delay {v['delay']:.1f} s (home {v['home_s']:.1f} s "
              f"after), mission accepted from its file: {accepted[v['name']]}")
    print(f"  each task exactly once: {once}; every file accepted: {all(accepted.values())}")
    print(f"  min separation: {data['min_separation']['distance']:.2f} m closed form, "
          f"{sampled:.2f} m sampled (required {sep:g} m): {sampled >= sep - 1e-6}")
    print(f"  makespan {data['makespan']:.1f} s, lower bound {data['lower_bound']:.1f} s "
          f"(gap {100 * data['gap']:.1f} %)", flush=True)
    if base is not None:
        print(f"  best single vehicle ({who}) {base:.1f} s ({t_base:.1f} s to plan): "
              f"makespan {100 * data['makespan'] / base:.1f} % of it ({bar})", flush=True)


def big_site(vehicles: int = 6, spans: int = 15) -> dict:
    """A straight line of ``spans`` spans, both sides inspected west to east (2 x spans
    tasks), the vehicles spread along it, alternately north and south."""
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
    return {"origin": {"lat": 47.4, "lon": 8.5, "alt": 400.0}, "altitude": 30.0,
            "bounds": {"x": [-20, length + 20], "y": [-20, 20]},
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


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        site = Path(d) / "line_6x30.yaml"
        site.write_text(yaml.safe_dump(big_site()))
        judge("line_6x30", load_workspace(site), site, "bar: plan < 60 s", baseline=False)
    judge("team_line", load_workspace(SITE), SITE, "bar <= 40 %")


if __name__ == "__main__":
    main()

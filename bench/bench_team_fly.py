"""A team flown together (issue 24): the team site's plan (``plan_team``) flown ``--runs``
times in one closed loop, each drone's barriers holding the others outside
``team.separation`` (``joint``), beside the same plan, the same seeds, each drone flown as
its own single flight on the plan's start delays, blind to the others (``alone``: the
baseline, what the timed plan's separation alone gives).

Per side: the team's success rate, the runs in which some pair came inside the separation
and the least pair distance, both recomputed here from the recorded trajectories (numpy,
each drone held at its last state after its end), each drone's success rate, and the
seconds flown. The issue's bar: ``joint`` >= 95 % team success and no pair ever inside.

A stress pair of rows flies the same plan ``--stress-runs`` times keeping
``--stress-separation`` (twice the site's by default), more than the plan's delays keep: the
pairs now meet in the air, and only the barriers part them (at the cost of the missions
where a drone is pushed out of its corridor).

    python bench/bench_team_fly.py [--runs 200] [--block 20] [--site workspaces/team/line.yaml]
        [--stress-runs 20] [--stress-separation METRES]
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def closest(sim) -> np.ndarray:
    """Per run, the least distance between two drones' bodies over the flight."""
    out = np.full(sim.runs, np.inf)
    tracks = [m.result.rollouts for m in sim.members]
    for k in range(sim.runs):
        paths = [r.states[: r.steps[k], k, :2] for r in tracks]
        n = max(len(p) for p in paths)
        paths = [np.vstack([p, np.repeat(p[-1:], n - len(p), 0)]) for p in paths]
        for a, b in itertools.combinations(paths, 2):
            out[k] = min(out[k], float(np.linalg.norm(a - b, axis=1).min()))
    return out


def side(team, runs: int, block: int, seed: int, barriers: bool) -> dict:
    """Fly ``runs`` runs by blocks (run k seeded ``seed + k`` whatever its block)."""
    from ltlplan.sim.team import simulate_team

    t0 = time.perf_counter()
    outcomes, least, members = [], [], {m.name: [] for m in team.members}
    for start in range(0, runs, block):
        n = min(block, runs - start)
        sim = simulate_team(team, runs=n, seed=seed + start, barriers=barriers)
        outcomes += sim.outcomes
        least.append(closest(sim))
        for mf in sim.members:
            members[mf.name] += [m.outcome for m in mf.result.metrics]
        del sim
    least = np.concatenate(least)
    sep = team.separation
    return {"success": outcomes.count("success") / runs,
            "inside": int((least < sep).sum()) if sep is not None else 0,
            "least": float(least.min()),
            "members": {k: v.count("success") / runs for k, v in members.items()},
            "outcomes": {o: outcomes.count(o) for o in sorted(set(outcomes))},
            "seconds": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--block", type=int, default=20, help="runs flown at once (memory)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--site", default=str(ROOT / "workspaces" / "team" / "line.yaml"))
    parser.add_argument("--stress-runs", type=int, default=20)
    parser.add_argument("--stress-separation", type=float, default=None)
    args = parser.parse_args(argv)

    from ltlplan.planning.team import plan_team
    from ltlplan.workspace import load_workspace

    t0 = time.perf_counter()
    team = plan_team(load_workspace(args.site))
    print(f"{args.site}: {len(team.members)} drones, separation {team.separation} m, "
          f"makespan {team.makespan:.0f} s, planned closest pair "
          f"{team.min_separation and round(team.min_separation['distance'], 2)} m, "
          f"delays {[round(m.delay, 1) for m in team.members]} s "
          f"(planned in {time.perf_counter() - t0:.1f} s)")
    rows = {name: side(team, args.runs, args.block, args.seed, barriers)
            for name, barriers in (("joint", True), ("alone", False))}
    if args.stress_runs and team.separation is not None:
        sep = args.stress_separation or 2.0 * team.separation
        stressed = replace(team, separation=sep)
        rows |= {f"{name}@{sep:g}m": side(stressed, args.stress_runs, args.block, args.seed,
                                          barriers)
                 for name, barriers in (("joint", True), ("alone", False))}
    print(f"{'side':11} {'team success':>12} {'runs inside':>11} {'least pair m':>12} "
          f"{'seconds':>8}  per drone success / outcomes")
    for name, r in rows.items():
        drones = ", ".join(f"{k} {v:.1%}" for k, v in r["members"].items())
        print(f"{name:11} {r['success']:12.1%} {r['inside']:11d} {r['least']:12.3f} "
              f"{r['seconds']:8.1f}  {drones}; {r['outcomes']}")
    joint = rows["joint"]
    ok = joint["success"] >= 0.95 and joint["inside"] == 0
    print(f"bar (joint >= 95 % team success, no pair inside the separation): "
          f"{'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

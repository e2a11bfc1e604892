"""Patrol turns benchmark (issue 20, item 11): a patrol that turns back 180 deg inside the
corridors the formula keeps it in, flown, beside the shipped three-span patrol.

``workspaces/flights/patrol_turns.yaml`` inspects three spans both ways from 2 m wide
corridors 8 m from the line (``G F (s_start & (s U s_end)) & G F (s_end & (s U s_start))``
per span); the plan's turns lie 1 cm inside the corridors' end caps. The issue's figures:
without noise the formula satisfied; at the default noise at least 95 % of 200 runs a
``success``. ``workspaces/patrol3.yaml`` (one way per span, 3.5 m stand-off) is flown the
same way in the same run, as the baseline.

For each site this prints the class, the noise-free flight's outcome and whether its word
satisfies the formula, then the success rate of ``--runs`` noisy runs (seeds 0 ..) and the
count of every other outcome, with the wall time of the batch.

    python bench/bench_patrol_turns.py [--runs 200] [--laps 1] [--noise-scale 1]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ltlplan.sim.simulate import simulate

ROOT = Path(__file__).resolve().parent.parent
SITES = {"patrol_turns": ROOT / "workspaces" / "flights" / "patrol_turns.yaml",
         "patrol3 (baseline)": ROOT / "workspaces" / "patrol3.yaml"}


def fly(site: Path, runs: int, laps: int, noise_scale: float) -> dict:
    """The noise-free flight's verdict and the noisy batch's outcomes for ``site``."""
    clean = simulate(site, noise_scale=0.0, laps=laps)
    t0 = time.perf_counter()
    noisy = simulate(site, runs=runs, noise_scale=noise_scale, laps=laps)
    wall = time.perf_counter() - t0
    m = clean.metrics[0]
    return {"class": clean.classification, "clean": m.outcome,
            "clean_satisfied": m.spec_satisfied, "success_rate": noisy.success_rate,
            "outcomes": {k: v for k, v in noisy.outcomes.items() if v and k != "success"},
            "wall": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--laps", type=int, default=1)
    ap.add_argument("--noise-scale", type=float, default=1.0)
    args = ap.parse_args()
    print(f"{args.runs} runs, {args.laps} lap(s), noise x{args.noise_scale:g}")
    print(f"{'site':20} {'class':10} {'noise-free':22} {'success':>8}  other outcomes"
          "            wall")
    for name, site in SITES.items():
        r = fly(site, args.runs, args.laps, args.noise_scale)
        clean = f"{r['clean']} ({'satisfied' if r['clean_satisfied'] else 'rejected'})"
        other = ", ".join(f"{k} {v}" for k, v in r["outcomes"].items()) or "-"
        print(f"{name:20} {r['class']:10} {clean:22} {r['success_rate']:8.1%}  {other:24}"
              f"{r['wall']:6.1f} s")


if __name__ == "__main__":
    main()

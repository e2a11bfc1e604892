"""3-D solids at full size (issue 23): the certified bound against the measured error, and
distance throughput beside the 2-D baseline measured in the same run.

``python bench/bench_solids.py [--points N]`` prints, for a 3-wire, 4-span 110 kV-like line
(heights 22-26 m, sag 2-8 m) and a million voxel centres of a 400 x 100 x 40 m box:

- the certified ``error`` beside the largest distance from the true curves (dense
  catenaries at nine sags per span) to the polyline ribbon (it must be below the bound);
- the seconds of ``Solid.distance`` exact and with ``cutoff`` (5 m) beside the 2-D
  ``Obstacle.distance`` of the same points (the baseline: what a 2-D site pays);
- the certified segment distance's largest gap to a dense brute force over random legs.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ltlplan.geometry import Obstacle
from ltlplan.geometry.solids import catenary_points, solid_of


def _line() -> Obstacle:
    core = ((0.0, 50.0), (100.0, 55.0), (200.0, 48.0), (300.0, 60.0), (400.0, 50.0))
    return Obstacle("l", core, 4.0, 4.0, relaxable=False, heights=(22.0, 26.0, 24.0, 25.0, 22.0),
                    sag=((2.0, 8.0),) * 4, wires=((-3.0, 0.0), (3.0, 0.0), (0.0, 4.0)),
                    crossing="allowed")


def _true(line: Obstacle, sags: int = 9, n: int = 4001) -> np.ndarray:
    out = []
    core = np.asarray(line.core)
    for k in range(len(core) - 1):
        d = core[k + 1] - core[k]
        normal = np.array([-d[1], d[0]]) / np.hypot(*d)
        for dy, dz in line.wires:
            p = (*(core[k] + dy * normal), line.heights[k] + dz)
            q = (*(core[k + 1] + dy * normal), line.heights[k + 1] + dz)
            out += [catenary_points(p, q, s, n) for s in np.linspace(*line.sag[k], sags)]
    return np.vstack(out)


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=1_000_000)
    args = parser.parse_args()
    line = _line()
    solid = solid_of(line)
    dense = _true(line)
    # the exact distance to the polyline ribbon, before the bound is taken off
    measured = float(np.min([sh.nearest(dense)[0] for sh in solid.sheets], axis=0).max())
    print(f"certified error {solid.error * 1000:.2f} mm; measured largest gap of the true "
          f"curves to the ribbon {measured * 1000:.2f} mm")
    pts = np.random.default_rng(0).uniform([0, 0, 0], [400, 100, 40], (args.points, 3))
    _, base = _timed(lambda: line.distance(pts[:, :2]))
    exact, t_exact = _timed(lambda: solid.distance(pts))
    cut, t_cut = _timed(lambda: solid.distance(pts, cutoff=5.0))
    agree = np.allclose(cut[exact < 5], exact[exact < 5]) and (cut[exact >= 5] >= 5).all()
    print(f"{args.points} points: 2-D baseline {base:.2f} s; 3-D exact {t_exact:.2f} s, "
          f"cutoff 5 m {t_cut:.2f} s (agree below the cutoff: {agree})")
    rng = np.random.default_rng(1)
    worst, slack = -np.inf, 0.0
    for _ in range(50):
        a, b = rng.uniform([0, 0, 0], [400, 100, 40], (2, 3))
        bound = solid.segment_distance(a, b)
        d = b - a
        s = np.clip((dense - a) @ d / (d @ d), 0, 1)
        brute = float(np.linalg.norm(dense - (a + s[:, None] * d), axis=1).min())
        worst = max(worst, bound - brute)
        slack = max(slack, brute - bound)
    print(f"segment bound minus the true curves' distance (dense), 50 legs: worst "
          f"{worst:.2e} m (must be <= 0), loosest {slack:.3f} m")


if __name__ == "__main__":
    main()

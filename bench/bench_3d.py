"""3-D planning at scale, and the line-crossing site's figures.

A site of ``--side`` x ``--side`` metres at 1 m with ``--layers`` altitude layers (default
1000 x 1000 x 10 = 10^7 voxels, no mask: every voxel is kept): a power line across the map
(``crossing: allowed``, a catenary 12-16 m up), hedges and a shed with heights, two goal
regions (one with a z band) on the far side of the line, and the sequencing formula
``G !obs & F (a & F b)``. Each plan runs in a fresh process (``ltlplan plan SITE --json``),
timed whole (start-up, numba's cached kernels, the grid, the search, waypoints and the 3-D
verification), beside the baseline measured in the same run: the same site in 2-D (no heights:
the line a wall, so its goals are beyond a line ``crossing`` would forbid; the 2-D site
places them on the near side so that it has a plan of the same length), 10^6 cells. The
issue's target: 10^7 kept voxels in under 15 s.

``--figures DIR`` also writes the line-crossing site's plan view and its profile along the
line (alt-core's profile figure, which ``plan --plot`` writes beside the plan view on a
3-D site).

    python bench/bench_3d.py
    python bench/bench_3d.py --side 300 --layers 10 --figures /tmp/fig
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

TARGET_VOXELS = 10**7
TARGET_S = 15.0
FORMULA = "G !obs & F (a & F b)"


def site(side: int, layers: int, three: bool) -> dict:
    """The bench site (see the module's docstring); ``three`` False: its 2-D twin."""
    s = float(side)
    line = {"name": "line", "points": [[0, s / 2], [s, s / 2 + 0.1 * s]], "clearance": 3}
    data = {
        "version": 1,
        "bounds": {"x": [0, side], "y": [0, side]},
        "grid": {"resolution": 1},
        "start": {"x": 0.05 * s + 0.5, "y": 0.1 * s + 0.5},
        "obstacles": [
            {"name": "hedge", "polygon": [[0.3 * s, 0], [0.3 * s + 1, 0], [0.3 * s + 1, 0.4 * s],
                                          [0.3 * s, 0.4 * s]], "safety_buffer": 0.5},
            {"name": "shed", "center": [0.6 * s, 0.2 * s], "radius": 4, "safety_radius": 5},
        ],
        "lines": [line],
        "regions": [{"name": "a", "rect": {"min": [0.7 * s, 0.8 * s], "max": [0.7 * s + 10,
                                                                          0.8 * s + 10]}},
                    {"name": "b", "rect": {"min": [0.2 * s, 0.85 * s], "max": [0.2 * s + 10,
                                                                           0.85 * s + 10]}}],
        "spec": FORMULA,
    }
    if three:
        data["altitude"] = {"min": 2, "max": 2 * layers, "resolution": 2}
        data["start"]["z"] = 2
        data["obstacles"][0]["height"] = 2
        data["obstacles"][1]["height"] = 6
        line.update({"heights": [16, 16], "sag": 4, "crossing": "allowed"})
        data["regions"][1]["z"] = [4, 14]
    else:  # the goals on the near side: a plan as long, none crossing the wall
        for r in data["regions"]:
            r["rect"]["min"][1] -= 0.6 * s
            r["rect"]["max"][1] -= 0.6 * s
    return data


def run_plan(path: Path) -> tuple[float, float, dict]:
    """Plan ``path`` in a fresh process; return (wall seconds, its CPU seconds, the plan's
    JSON). The CPU time shows what a shared machine's wall time hides."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "ltlplan.cli", "plan", str(path), "--json"],
                          capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"plan {path} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return wall, cpu, json.loads(proc.stdout)


def figures(out: Path) -> None:
    """The line-crossing site of tests/test_plan3d.py: plan view and profile."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from test_plan3d import CROSS

    out.mkdir(parents=True, exist_ok=True)
    path = out / "line_crossing.yaml"
    path.write_text(yaml.safe_dump(CROSS))
    proc = subprocess.run([sys.executable, "-m", "ltlplan.cli", "plan", str(path), "--plot",
                           str(out / "line_crossing.png")], capture_output=True, text=True,
                          check=False)
    print(f"figures: exit {proc.returncode}; {sorted(p.name for p in out.iterdir())}"
          f"{(' ' + proc.stderr[-400:]) if proc.returncode else ''}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--side", type=int, default=1000)
    ap.add_argument("--layers", type=int, default=10)
    ap.add_argument("--figures", type=Path, default=None)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    rows = []
    for three in (False, True):
        path = tmp / f"site_{'3d' if three else '2d'}.yaml"
        path.write_text(yaml.safe_dump(site(args.side, args.layers, three)))
        if not rows:
            run_plan(path)  # warm numba's cache and the OS's once
        wall, cpu, out = run_plan(path)
        grid = out["grid"]
        rows.append((("3-D" if three else "2-D baseline"), grid["cells_kept"], wall, cpu,
                     out["classification"], out["cost"], out["timings"]["total"],
                     out["verified"]["ok"] if out.get("verified") else None))
    print(f"{'site':<14}{'kept cells':>12}{'wall s':>9}{'cpu s':>8}{'plan s':>9}  class"
          "      cost     ok")
    for name, kept, wall, cpu, cls, cost, total, ok in rows:
        cost_text = "-" if cost is None else f"{cost:.1f}"
        print(f"{name:<14}{kept:>12,}{wall:>9.2f}{cpu:>8.2f}{total:>9.2f}  {cls:<10}"
              f"{cost_text:>8}  {ok}")
    kept, wall, cpu = rows[1][1], rows[1][2], rows[1][3]
    verdict = "met" if kept >= TARGET_VOXELS and wall < TARGET_S else "NOT met"
    print(f"target: {TARGET_VOXELS:.0e} kept voxels in under {TARGET_S:g} s whole-process: "
          f"{kept:,} in {wall:.2f} s wall ({cpu:.2f} s CPU), {verdict}; "
          f"{wall / rows[0][2]:.2f}x the 2-D baseline's wall ({rows[0][1]:,} cells)")
    if args.figures is not None:
        figures(args.figures)


if __name__ == "__main__":
    main()

"""Write the scale benchmark's seeded instances, ``bench/instances/grid_N.yaml``.

Each instance is an N x N workspace at resolution 1 with 8-connectivity: three horizontal walls
(rows of overlapping disc obstacles) that leave a gap at alternating ends, so the free space is
a serpentine, a short vertical wall in the second band, three goal discs ``a`` (top band), ``b``
(bottom band, far from the start) and ``c`` (third band) of radius 1.5, and the start at
(1.5, 1.5). Disc radii grow with N (safety radius ``R = max(1, round(N / 50))``) so that a wall
stays at about 40 discs at any N.

Obstacle centres are integers and safety radii integers, so a cell centre (half-integers) is
never exactly on a safety circle; goal centres are cell centres and their radius 1.5, so no cell
centre is exactly on a goal circle either. Labels therefore do not depend on rounding.

Run ``python bench/make_instances.py`` (``--check`` also verifies, independently of ltlplan,
that every goal is reachable from the start through free cells).
"""

from __future__ import annotations

import argparse
import math
import random
from pathlib import Path

import numpy as np

SIZES = (20, 40, 80, 160, 320, 1000)
SEED = 20240611
GOAL_RADIUS = 1.5
OUT = Path(__file__).resolve().parent / "instances"


def _row(x0: int, x1: int, step: int) -> list[int]:
    """Return integer positions from x0 to x1 (both included) at most ``step`` apart."""
    if x1 <= x0:
        return [x0]
    count = math.ceil((x1 - x0) / step)
    return sorted({round(x0 + (x1 - x0) * k / count) for k in range(count + 1)})


def layout(n: int, seed: int = SEED) -> dict:
    """Return the workspace document (a dict ready for YAML) of the N x N instance."""
    rng = random.Random(seed * 10007 + n)
    safety = max(1, round(n / 50))
    radius = round(0.6 * safety, 3)
    jitter = math.floor(0.03 * n)
    obstacles: list[dict] = []

    def wall(name: str, points: list[tuple[int, int]]) -> None:
        for k, (x, y) in enumerate(points):
            obstacles.append({"name": f"{name}_{k}", "center": [x, y], "radius": radius,
                              "safety_radius": safety})

    ys = [round(n * k / 4) + rng.randint(-jitter, jitter) for k in (1, 2, 3)]
    for k, y in enumerate(ys, start=1):
        gap = max(3, round(n * rng.uniform(0.08, 0.14)))  # free cells left at the open end
        if k % 2:  # attached to the left edge, open on the right
            xs = _row(0, n - gap - safety, safety)
        else:  # attached to the right edge, open on the left
            xs = _row(gap + safety, n, safety)
        wall(f"wall{k}", [(x, y) for x in xs])
    # a vertical wall rising from wall 1 into the second band, open at its top
    xv = round(n * rng.uniform(0.4, 0.6))
    top = ys[1] - safety - max(3, round(n * 0.06))
    wall("wall4", [(xv, y) for y in _row(ys[0] + safety, max(ys[0] + safety, top), safety)])

    start = (1.5, 1.5)
    centres = np.array([o["center"] for o in obstacles], dtype=float)
    clearance = safety + GOAL_RADIUS  # > R + sqrt(2): all 9 goal cells free

    def place(y_lo: float, y_hi: float, x_lo: float, x_hi: float) -> list[float]:
        for _ in range(100_000):
            x = math.floor(rng.uniform(x_lo, x_hi)) + 0.5
            y = math.floor(rng.uniform(y_lo, y_hi)) + 0.5
            if not (1.5 <= x <= n - 1.5 and 1.5 <= y <= n - 1.5):  # 3 x 3 cells inside
                continue
            if np.hypot(centres[:, 0] - x, centres[:, 1] - y).min() >= clearance:
                return [x, y]
        raise RuntimeError(f"N={n}: no room for a goal in y [{y_lo}, {y_hi}]")

    goals = {
        "a": place(ys[2], n, 0.1 * n, 0.9 * n),
        "b": place(0, ys[0], 0.5 * n, 0.95 * n),
        "c": place(ys[1], ys[2], 0.1 * n, 0.9 * n),
    }
    return {
        "name": f"grid-{n}",
        "bounds": {"x": [0, n], "y": [0, n]},
        "grid": {"resolution": 1, "connectivity": 8},
        "start": {"x": start[0], "y": start[1], "theta": 0.0},
        "obstacles": obstacles,
        "regions": [{"name": g, "disc": {"center": c, "radius": GOAL_RADIUS}}
                    for g, c in goals.items()],
    }


def _num(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def to_yaml(doc: dict, seed: int) -> str:
    """Return the document as compact YAML, one obstacle or region per line."""
    n = doc["bounds"]["x"][1]
    s = doc["start"]
    lines = [
        (f"# Scale benchmark instance, N = {n}: written by bench/make_instances.py "
         f"(seed {seed}); do not edit."),
        f"# {len(doc['obstacles'])} disc obstacles in 4 walls, goals a, b, c.",
        f"name: {doc['name']}",
        f"bounds: {{x: [0, {n}], y: [0, {n}]}}",
        "grid: {resolution: 1, connectivity: 8}",
        f"start: {{x: {_num(s['x'])}, y: {_num(s['y'])}, theta: {_num(s['theta'])}}}",
        "obstacles:",
    ]
    for o in doc["obstacles"]:
        cx, cy = o["center"]
        lines.append(f"  - {{name: {o['name']}, center: [{cx}, {cy}], radius: "
                     f"{_num(o['radius'])}, safety_radius: {_num(o['safety_radius'])}}}")
    lines.append("regions:")
    for r in doc["regions"]:
        cx, cy = r["disc"]["center"]
        lines.append(f"  - {{name: {r['name']}, disc: {{center: [{_num(cx)}, {_num(cy)}], "
                     f"radius: {_num(r['disc']['radius'])}}}}}")
    return "\n".join(lines) + "\n"


def check_reachable(doc: dict) -> None:
    """Raise unless every goal has a free cell reachable from the start's cell (8-connected).

    Written from the YAML alone (not with ltlplan): a cell is blocked when its centre is
    strictly within an obstacle's safety radius.
    """
    from scipy import ndimage

    n = doc["bounds"]["x"][1]
    i = np.arange(n) + 0.5
    x, y = np.meshgrid(i, i)  # [row j, column i]
    blocked = np.zeros((n, n), dtype=bool)
    for o in doc["obstacles"]:
        cx, cy = o["center"]
        blocked |= np.hypot(x - cx, y - cy) < o["safety_radius"]
    parts, _ = ndimage.label(~blocked, structure=np.ones((3, 3), dtype=int))
    s = doc["start"]
    home = parts[int(s["y"]), int(s["x"])]
    if home == 0:
        raise RuntimeError(f"N={n}: the start cell is blocked")
    for r in doc["regions"]:
        cx, cy = r["disc"]["center"]
        inside = np.hypot(x - cx, y - cy) <= r["disc"]["radius"]
        if not (parts[inside] == home).any():
            raise RuntimeError(f"N={n}: goal {r['name']} is not reachable from the start")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--check", action="store_true", help="verify that the goals are reachable")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for n in args.sizes:
        doc = layout(n, args.seed)
        if args.check:
            check_reachable(doc)
        path = args.out / f"grid_{n}.yaml"
        path.write_text(to_yaml(doc, args.seed), encoding="utf-8")
        goals = ", ".join(f"{r['name']} {r['disc']['center']}" for r in doc["regions"])
        print(f"{path}: {len(doc['obstacles'])} obstacles; {goals}")


if __name__ == "__main__":
    main()

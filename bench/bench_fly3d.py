"""The issue-23 flight bar: an inspection corridor 3 m above a sagging conductor
(``offset: 3``), flown ``--runs`` noisy times (default 200) inside its 3-D tube, beside two
baselines measured in the same run.

The site is ``workspaces/conductor.yaml`` with heights: 25 m towers, the conductor attached
at 20 m with a 2 m mid-span sag (``crossing: allowed``, so that only its clearance tube
round the catenary is forbidden), and the corridor at its 2 m stand-off raised 3 m
(``offset: 3``), 3 m wide at a 3 m stand-off, its z band +-1.5 m round the offset catenary.
Two 3-D paths are flown: the one the 3-D planner plans for the corridor (``plan``, flown by
``simulate``'s own 3-D loop), and a hand-built one along the corridor's midline (every
metre, the conductor's curve plus the offset, from ``conductor_curves``) as the baseline.

A run is *inside its tube* when every sample of its body, start to end, has a 3-D depth
(``region_depth``) >= 0 in the corridor; a run is *safe* when its 3-D clearance to every
solid, recomputed from the trajectory by the solids' distances, keeps the physical radius.

Baselines, same corridor, same noise level:
- ``2-D``: today's compiled 2-D loop along the midline in the plane, judged in the plane's
  corridor (the 2-D bar that the 3-D flight should match);
- ``flat``: the 3-D loop at one constant altitude (the 2-D export's single ``altitude``, the
  band's centre at mid-span), judged in the 3-D tube: what the sag costs a flat mission.

    python bench/bench_fly3d.py            # 200 runs
    python bench/bench_fly3d.py --runs 50
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import numpy as np
import yaml

from ltlplan import robustness
from ltlplan.control.controller import ControlLaw
from ltlplan.control.law3d import path3
from ltlplan.geometry.solids import conductor_curves, region_depth, solids_of
from ltlplan.sim.flight import FlightPlan, fly
from ltlplan.sim.fly3d import fly3d
from ltlplan.workspace import workspace_from_dict

ROOT = Path(__file__).resolve().parents[1]
#: The corridor's ends are left this far inside (m along the line): a flight starts and
#: hovers there, and noise at a cap's very edge is not what the bar is about.
INSET = 0.5


def sites() -> tuple[dict, dict]:
    """The 2-D conductor site with a crew's 3 m corridor, and the same with heights and
    ``offset: 3``."""
    flat = yaml.safe_load((ROOT / "workspaces" / "conductor.yaml").read_text())
    # a corridor as a crew gives it: 3 m wide, its inner edge 1.5 m from the line (beyond
    # the line's 1 m clearance); in the air 3 m above the conductor
    flat["inspections"][0].update({"width": 3.0, "standoff": 3.0})
    tall = copy.deepcopy(flat)
    for ob in tall["obstacles"]:
        ob["height"] = 25.0
    tall["lines"][0].update({"heights": [20.0, 20.0], "sag": 2.0, "crossing": "allowed"})
    tall["inspections"][0]["offset"] = 3.0
    tall["altitude"] = {"min": 15.0, "max": 27.0, "resolution": 0.5}
    return flat, tall


def midline(data: dict, n: int = 33) -> np.ndarray:
    """Points (n, 2) along the first inspection's midline (its line's first span, at the
    stand-off on its side), INSET inside its ends."""
    insp = data["inspections"][0]
    line = next(li for li in data["lines"] if li["name"] == insp["line"])
    a, b = (np.asarray(p, dtype=float) for p in line["points"][:2])
    L = float(np.hypot(*(b - a)))
    u = (b - a) / L
    side = np.array([u[1], -u[0]]) if insp.get("side", "right") == "right" else \
        np.array([-u[1], u[0]])
    s = np.linspace(insp["from"] * L + INSET, insp["to"] * L - INSET, n)
    return a + s[:, None] * u + insp["standoff"] * side


def conductor_z(ws, xy: np.ndarray) -> np.ndarray:
    """The conductor's height below each point (by its curve's nearest point in the plan)."""
    line = next(ob for ob in ws.obstacles if getattr(ob, "heights", None))
    curve = conductor_curves(line)[0].points
    d = np.hypot(xy[:, None, 0] - curve[None, :, 0], xy[:, None, 1] - curve[None, :, 1])
    return curve[np.argmin(d, axis=1), 2]


def depths_3d(ws, rolls, name: str) -> np.ndarray:
    """Per run, the least 3-D depth of its body in the region ``name`` (< 0: it left)."""
    region = next(r for r in ws.regions if r.name == name)
    return np.array([float(region_depth(region, rolls.points(k)).min())
                     for k in range(len(rolls.steps))])


def safe_3d(solids, rolls) -> np.ndarray:
    out = []
    for k in range(len(rolls.steps)):
        pts = rolls.points(k)
        out.append(all((s.distance(pts) >= s.physical_radius).all() for s in solids
                       if s.kind != "region"))
    return np.array(out)


def fly_3d(ws, xyz: np.ndarray, runs: int, seed: int, noise: float):
    heading = float(np.arctan2(xyz[1, 1] - xyz[0, 1], xyz[1, 0] - xyz[0, 0]))
    start = np.array([xyz[0, 0], xyz[0, 1], heading, xyz[0, 2]])
    return fly3d(ws, path3(xyz), runs=runs, seed=seed, start=start, noise_scale=noise)


def baseline_2d(flat: dict, xy: np.ndarray, runs: int, seed: int, noise: float
                ) -> np.ndarray:
    """Today's 2-D loop along ``xy``: per run, every sample inside the plane's corridor."""
    heading = float(np.arctan2(xy[1, 1] - xy[0, 1], xy[1, 0] - xy[0, 0]))
    data = copy.deepcopy(flat)
    data["start"] = {"x": float(xy[0, 0]), "y": float(xy[0, 1]), "theta": heading}
    ws = workspace_from_dict(data)
    m = robustness.margins(ws, noise)
    ws = robustness.resolved(ws, noise, float(np.hypot(*np.diff(xy, axis=0).T).sum()))
    law = ControlLaw(ws.obstacles, ws.vehicle, ws.controller, rho=m.rho, rho_hard=m.rho_hard)
    rolls = fly(ws, law, FlightPlan(xy[1:], (), None), runs=runs, seed=seed,
                noise_scale=noise)
    region = next(r for r in ws.regions if r.name == "span")
    import shapely

    shape = region.shape.geometry
    inside = []
    for k in range(runs):
        pts = rolls.states[:int(rolls.steps[k]), k, :2]
        inside.append(bool(shapely.covers(shape, shapely.points(pts)).all()))
    return np.array(inside)


def planned(tall: dict, xyz: np.ndarray, runs: int, seed: int, noise: float) -> str:
    """The corridor planned in 3-D from the hand path's first point and flown by
    ``simulate``'s own flight (:func:`ltlplan.sim.flight.fly`, the 3-D loop): a line of
    figures, or why there is none (the 3-D planner may not handle the site yet)."""
    from ltlplan.planning import plan
    from ltlplan.sim.flight import flight_setup

    data = copy.deepcopy(tall)
    data["start"] = {"x": float(xyz[0, 0]), "y": float(xyz[0, 1]), "theta": 0.0,
                     "z": float(xyz[0, 2])}
    ws = workspace_from_dict(data)
    try:
        result = plan(ws)
    except Exception as exc:  # noqa: BLE001 -- a bench reports, it does not stop
        return f"not planned: {type(exc).__name__}: {str(exc).splitlines()[0][:100]}"
    if result.classification == "infeasible":
        return f"infeasible: {str(result.reason)[:110]}"
    setup = flight_setup(ws, robustness.resolved(ws, noise), result, noise)
    rolls = fly(setup.ws, setup.law(setup.mode, setup.first), setup.first, runs=runs,
                seed=seed, noise_scale=noise)
    depth = np.array([float(region_depth(next(r for r in ws.regions if r.name == "span"),
                                         rolls.points3(k)).min()) for k in range(runs)])
    return (f"{result.classification}, {(depth >= 0).mean():6.1%} inside (least depth "
            f"{depth.min():+.3f} m)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise-scale", type=float, default=1.0,
                    help="multiplies the site's noise (sigma, sigma_z), in all three flights")
    ap.add_argument("--no-plan", action="store_true",
                    help="skip planning the corridor in 3-D and flying the plan")
    args = ap.parse_args()
    flat, tall = sites()
    ws = workspace_from_dict(tall)
    xy = midline(tall)
    z = conductor_z(ws, xy) + 3.0
    xyz = np.c_[xy, z]
    solids = solids_of(ws)
    noise = args.noise_scale
    t0 = time.perf_counter()
    rolls = fly_3d(ws, xyz, args.runs, args.seed, noise)
    t3 = time.perf_counter() - t0
    depth = depths_3d(ws, rolls, "span")
    safe = safe_3d(solids, rolls)
    reached = np.isfinite(rolls.time_to_goal)
    level = np.c_[xy, np.full(len(xy), float(np.mean([z.min(), z.max()])))]
    flat_depth = depths_3d(ws, fly_3d(ws, level, args.runs, args.seed, noise), "span")
    t0 = time.perf_counter()
    base = baseline_2d(flat, xy, args.runs, args.seed, noise)
    t2 = time.perf_counter() - t0
    print(f"corridor 3 m above the conductor (sag {z.max() - z.min():.2f} m along it), "
          f"{args.runs} noisy runs, seed {args.seed}, noise x{noise:g}")
    print(f"  3-D flight, 3-D tube : {(depth >= 0).mean():6.1%} inside   (bar >= 95 %)  "
          f"least depth {depth.min():+.3f} m  safe {safe.mean():6.1%}  reached "
          f"{reached.mean():6.1%}  |v_z| max {np.abs(rolls.v_z).max():.3f} m/s  {t3:.1f} s")
    print(f"  2-D loop, 2-D tube   : {base.mean():6.1%} inside   (today's loop, same "
          f"corridor in the plane)  {t2:.1f} s")
    print(f"  flat 3-D, 3-D tube   : {(flat_depth >= 0).mean():6.1%} inside   (one altitude, "
          f"{level[0, 2]:.2f} m; least depth {flat_depth.min():+.3f} m)")
    if not args.no_plan:
        print(f"  3-D plan, flown      : {planned(tall, xyz, args.runs, args.seed, noise)}")
        # the flight issue's own corridor: 0.8 m wide at 2 m, its band +-0.4 m (less the
        # tube, 0.12 m), thinner than the site's 0.5 m layers
        thin = copy.deepcopy(tall)
        thin["inspections"][0].update({"width": 0.8, "standoff": 2.0})
        txy = midline(thin)
        tz = conductor_z(workspace_from_dict(thin), txy) + 3.0
        t0 = time.perf_counter()
        line = planned(thin, np.c_[txy, tz], args.runs, args.seed, noise)
        print(f"  3-D plan, 0.8 m band : {line}  {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()

"""Figures: the site with the plan and the flown path (as the paper's Figure 1), and time
series of the closed loop.

Figures are :class:`matplotlib.figure.Figure` objects rendered straight to a file: no pyplot,
no backend switch, so importing or calling this module leaves an application's matplotlib
state alone. Every shape draws itself (the shape protocol's ``draw``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely
from matplotlib.figure import Figure

from ltlplan import robustness
from ltlplan.export.files import Staging
from ltlplan.paths.lasso import LassoPath
from ltlplan.workspace import Workspace

#: The suffixes of an inspection corridor's end parts (``span1_start`` of ``span1``).
_PART_SUFFIXES = ("_start", "_end")


def _is_part(name: str, names: set[str]) -> bool:
    """True for the end part of another region (drawn, but its name would crowd that one's)."""
    return any(name.endswith(s) and name[: -len(s)] in names for s in _PART_SUFFIXES)


def draw_site(ax, ws: Workspace) -> None:
    """Draw bounds, obstacles (filled, safety margins dashed) and regions on ``ax``."""
    xmin, ymin, xmax, ymax = ws.bounds
    for ob in ws.obstacles:
        ob.draw(ax)
    names = {region.name for region in ws.regions}
    for region in ws.regions:
        region.shape.draw(ax, color="tab:green")
        if not _is_part(region.name, names):
            ax.annotate(region.name, region.interior_point(), ha="center", va="center",
                        fontsize=8, color="darkgreen")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _site_figure(ws: Workspace):
    xmin, ymin, xmax, ymax = ws.bounds
    fig = Figure(figsize=(7, 7 * (ymax - ymin) / (xmax - xmin) + 0.5))
    ax = fig.subplots()
    draw_site(ax, ws)
    return fig, ax


#: The colour of each run outcome in the ``--runs`` overlay (successes blue, as one run's).
OUTCOME_COLORS = {"success": "tab:blue", "unsafe": "tab:red", "violated": "tab:purple",
                  "left_region": "tab:pink", "abandoned": "tab:gray", "stuck": "tab:brown",
                  "timeout": "tab:orange", "missed_goal": "tab:olive"}


def draw_runs(ax, result) -> int:
    """Draw every flown path of a simulation on ``ax``, coloured by its outcome with one
    legend entry per outcome (and its count); return the number of runs.

    Failed runs are drawn over the successes, stronger, so that a few stand out of many.
    """
    rolls = result.rollouts
    runs = rolls.states.shape[1]
    names = [m.outcome for m in result.metrics]
    labelled: set[str] = set()
    for k in sorted(range(runs), key=lambda k: names[k] != "success"):
        n = int(rolls.steps[k])
        xy = rolls.states[:n, k, :2]
        name = names[k]
        label = None
        if name not in labelled:
            labelled.add(name)
            label = (f"trajectory ({name})" if runs == 1
                     else f"{name} ({names.count(name)} of {runs})")
        faint = 0.25 if name == "success" else 0.6
        ax.plot(xy[:, 0], xy[:, 1], color=OUTCOME_COLORS.get(name, "black"),
                lw=1.6 if runs == 1 else 0.5, alpha=1.0 if runs == 1 else faint, label=label,
                zorder=2 if name == "success" else 3)
    return runs


def draw_tracked_path(ax, result) -> None:
    """Draw the path the closed loop tracked and its tube (the planner's inflation around
    it: the room the loop was planned to need) on ``ax``."""
    path = getattr(result.flight, "path", None)
    if path is None or len(path.points) < 2:
        return
    tube = robustness.inflation(result.workspace)
    line = shapely.LineString(path.points)
    if tube > 0:
        area = line.buffer(tube)
        for k, part in enumerate(getattr(area, "geoms", [area])):
            ax.fill(*part.exterior.xy, color="tab:orange", alpha=0.15, lw=0,
                    label=f"tube ({tube:.2f} m)" if k == 0 else None, zorder=1)
    ax.plot(path.points[:, 0], path.points[:, 1], color="tab:orange", lw=1.0,
            label="tracked path" + (" (smoothed)" if path.smoothed else ""), zorder=1.5)


def draw_unknown(ax, result) -> tuple[int, int]:
    """Hatch the obstacles unknown to the plan (their physical extent) and mark, on every
    flown path, where the vehicle was when it sensed each (a cross) and where it adopted a
    replan (a diamond); return the numbers of sensings and replans marked."""
    ws, log, rolls = result.workspace, result.log, result.rollouts
    unknown = set(log.unknown)
    label = "unknown to the plan"
    for ob in ws.obstacles:
        if ob.name in unknown:
            area = ob.geometry.buffer(ob.radius) if ob.radius > 0 else ob.geometry
            for part in getattr(area, "geoms", [area]):
                if part.geom_type == "Polygon":
                    ax.fill(*part.exterior.xy, fill=False, hatch="////", color="black",
                            lw=0.8, zorder=2.5, label=label)
                    label = None
    for i, path in enumerate(log.paths[1:] if rolls.states.shape[1] == 1 else ()):
        ax.plot(path.points[:, 0], path.points[:, 1], color="tab:cyan", lw=1.0, ls="--",
                label=None if i else "replanned path", zorder=1.5)
    names = [ob.name for ob in ws.obstacles]
    cols = [names.index(u) for u in log.unknown if u in names]
    sensed = rolls.sensed_step
    dt = ws.controller.dt
    where_sensed, where_replanned = [], []
    for k in range(rolls.states.shape[1]):
        if sensed is not None:
            where_sensed += [rolls.states[sensed[k, j], k, :2] for j in cols
                             if 0 <= sensed[k, j] < rolls.states.shape[0]]
        for a in log.adopted[k][1:] if log.adopted else ():
            # the adoption happens after the step that raised it: the position then
            i = min(max(round(a.t / dt), 0), int(rolls.steps[k]) - 1)
            where_replanned.append(rolls.states[i, k, :2])
    marks = ((where_sensed, {"marker": "x", "color": "black", "ms": 7}, "sensed"),
             (where_replanned, {"marker": "D", "color": "tab:cyan", "ms": 5, "mec": "black"},
              "replanned"))
    for pts, style, label in marks:
        if pts:
            xy = np.asarray(pts)
            ax.plot(xy[:, 0], xy[:, 1], ls="none", label=f"{label} ({len(pts)})", zorder=4,
                    **style)
    return len(where_sensed), len(where_replanned)


def save_trajectories(result, path: str | Path) -> Path:
    """Save the site, the waypoints, the tracked path with its tube and every flown path
    of a simulation as a PNG; obstacles unknown to the plan hatched, with where each was
    sensed and where each replan happened."""
    ws = result.workspace
    fig, ax = _site_figure(ws)
    draw_tracked_path(ax, result)
    wps = result.plan.waypoints
    if wps:
        ax.plot([w.x for w in wps], [w.y for w in wps], "k:", lw=1, label="plan")
        ax.plot([w.x for w in wps], [w.y for w in wps], "ko", ms=3)
    runs = draw_runs(ax, result)
    draw_unknown(ax, result)
    ax.plot(*ws.start[:2], "b^", ms=8, label="start")
    ax.set_title(f"{ws.name or Path(ws.path).stem}: {result.plan.formula}"
                 + (f" ({runs} runs)" if runs > 1 else ""))
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def draw_margins(ax, ws: Workspace, points) -> float:
    """Shade the stretches of the polyline ``points`` inside some obstacle's bare safety
    radius (issue 12: a possibly feasible plan enters margins only as far as needed);
    return their length in metres."""
    if len(points) < 2 or not ws.obstacles:
        return 0.0
    zone = shapely.union_all([o.geometry.buffer(o.safety_radius) for o in ws.obstacles])
    inside = shapely.LineString(points).intersection(zone)
    parts = [g for g in getattr(inside, "geoms", [inside]) if g.geom_type == "LineString"]
    for k, g in enumerate(p for p in parts if not p.is_empty):
        x, y = g.xy
        ax.plot(x, y, color="tab:orange", lw=6, alpha=0.45, solid_capstyle="butt",
                label=None if k else "inside a safety margin")
    return float(sum(g.length for g in parts))


def save_plan(result, path: str | Path) -> Path:
    """Save the site with a plan's grid run (prefix solid, suffix dashed) and waypoints."""
    ws = result.workspace
    fig, ax = _site_figure(ws)
    run = list(result.prefix) + list(result.suffix[:1])
    if run:
        ax.plot([p.x for p in run], [p.y for p in run], color="tab:blue", lw=1.5,
                label="prefix")
    if len(result.suffix) > 1:
        loop = list(result.suffix) + [result.suffix[0]]
        ax.plot([p.x for p in loop], [p.y for p in loop], color="tab:purple", lw=1.5,
                ls="--", label="suffix (repeated)")
    wps = result.waypoints
    if wps:
        ax.plot([w.x for w in wps], [w.y for w in wps], "ko", ms=3, label="waypoints")
        if result.relaxed:
            draw_margins(ax, ws, LassoPath.of(wps, ws.start[:2]).lap())
    ax.plot(*ws.start[:2], "b^", ms=8, label="start")
    cost = "no plan" if result.cost is None else f"cost {result.cost:.2f}"
    ax.set_title(f"{ws.name or Path(ws.path).stem}: {result.classification}, {cost}")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def save_timeseries(result, path: str | Path, k: int = 0) -> Path:
    """Save h_min, speed (against the cruise speed), omega, cross-track error and lambda of
    rollout ``k`` against time as a PNG."""
    # only here: a module-level import would make ``plan --plot`` load numba and the loop
    from ltlplan.sim.verdict import clearances

    rolls = result.rollouts
    n = int(rolls.steps[k])
    t = rolls.t[:n]
    h_safe, _ = clearances(result.workspace, rolls.states[:n, k, :2], t)
    cross = rolls.cross_track[:n, k] if rolls.cross_track is not None else np.zeros(n)
    fig = Figure(figsize=(7, 8.5))
    axes = fig.subplots(5, 1, sharex=True)
    series = [(h_safe, "h_min [m]"), (rolls.v[:n, k], "v [m/s]"),
              (rolls.omega[:n, k], "omega [rad/s]"), (cross, "cross-track [m]"),
              (rolls.lam[:n, k], "lambda")]
    for ax, (values, label) in zip(axes, series):
        ax.plot(t, values, lw=1.2)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].axhline(0.0, color="tab:red", ls="--", lw=1)
    axes[1].axhline(result.workspace.vehicle.v_cruise, color="tab:green", ls="--", lw=1,
                    label="cruise speed")
    axes[1].legend(loc="lower right", fontsize=8)
    axes[3].axhline(0.0, color="gray", lw=0.8)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return _save(fig, path)


def _save(fig: Figure, path: str | Path) -> Path:
    """Write the figure as a PNG at ``path``, whole or not at all; return the path."""
    with Staging() as stage:
        fig.savefig(stage.path(path), dpi=120, bbox_inches="tight")
        stage.commit()
    return Path(path)

"""Figures: the site with the plan and the flown path (as the paper's Figure 1), and time
series of the closed loop.

Figures are :class:`matplotlib.figure.Figure` objects rendered straight to a file: no pyplot,
no backend switch, so importing or calling this module leaves an application's matplotlib
state alone. Every shape draws itself (the shape protocol's ``draw``).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import shapely
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from matplotlib.transforms import Bbox
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from shapely.plotting import patch_from_polygon

from ltlplan import robustness
from ltlplan.export.files import Staging
from ltlplan.geometry.shapes import deepest_point
from ltlplan.maps import scene
from ltlplan.maps.scene import nice_step
from ltlplan.paths.lasso import LassoPath
from ltlplan.style import COLORS, OUTCOME_COLORS, is_part, obstacle_kind, region_roles
from ltlplan.workspace import Workspace

__all__ = ["OUTCOME_COLORS", "draw_runs", "draw_site", "draw_unknown", "place_labels",
           "plan_figure", "save_plan", "save_timeseries", "save_trajectories", "site_figure"]

#: The page the figures are made for: A4 portrait, less margins (inches).
PAGE = (7.5, 10.0)
#: Marker size (points) of a point obstacle, whatever its true size at the figure's scale.
TOWER_MS = 4.0
#: Longest side over shortest above which a site is split into panels along its long side.
STRIP_ASPECT = 4.0


def _kind_label(kind: str) -> str:
    return {"obstacle": "tower, pole or tree (safety radius dashed)", "area": "wood or building",
            "line": "line (clearance dashed)", "nofly": "no-fly area", "goal": "goal region",
            "corridor": "inspection corridor", "region": "other region"}[kind]


def _fill(ax, geometry, label=None, **style) -> None:
    """Add a shapely (multi)polygon as patches; the first carries the legend ``label``."""
    for part in getattr(geometry, "geoms", [geometry]):
        if part.geom_type == "Polygon" and not part.is_empty:
            ax.add_patch(patch_from_polygon(part, label=label, **style))
            label = None


def _draw_obstacle(ax, ob, labelled: set[str]) -> tuple[str, tuple[float, float], str]:
    """Draw one obstacle in the scheme's colour; return its label's text, anchor, colour."""
    kind = obstacle_kind(ob)
    color = COLORS[kind]
    label = None if kind in labelled else _kind_label(kind)
    labelled.add(kind)
    if ob.is_point:
        ax.add_patch(Circle(ob.center, ob.radius, color=color, alpha=0.8, lw=0))
        ax.add_patch(Circle(ob.center, ob.safety_radius, fill=False, ls="--", color=color,
                            lw=0.9))
        # a marker too: at line scale a tower's true size is below a point
        ax.plot(*ob.center, "o", ms=TOWER_MS, color=color, mec="white", mew=0.4,
                label=label, zorder=3)
        return ob.name, ob.center, "black", False
    _fill(ax, ob.geometry.buffer(ob.safety_radius), fill=False, ls="--", color=color, lw=0.9)
    if ob.is_line:
        core = np.asarray(ob.core, dtype=float)
        ax.plot(core[:, 0], core[:, 1], color=color, lw=2.0, label=label, zorder=2)
        return ob.name, ob.core[0], color, False
    _fill(ax, ob.geometry, label=label, color=color, alpha=0.5, lw=0)
    return ob.name, deepest_point(ob.geometry), "black", True


def _draw_region(ax, region, role: str, named: bool, labelled: set[str]):
    """Draw one region in its role's colour (a no-fly area red and hatched)."""
    color = COLORS[role]
    label = None if role in labelled else _kind_label(role)
    labelled.add(role)
    geometry = region.shape.geometry
    if role == "nofly":
        _fill(ax, geometry, label=label, facecolor=color, alpha=0.12, lw=0)
        _fill(ax, geometry, fill=False, hatch="xx", edgecolor=color, lw=1.2, ls="--")
    else:
        _fill(ax, geometry, label=label, facecolor=color, alpha=0.25 if named else 0.15,
              edgecolor=color, lw=0.8)
    if named:
        return region.name, region.interior_point(), color, True
    return None


def _in_window(window, item, geometry):
    """The label ``item`` with its anchor inside the window: as it is, or moved onto the part
    of ``geometry`` the window shows (a tower centred just off the site); None when the
    window shows none of it."""
    x0, y0, x1, y1 = window
    text, (x, y), color, centred = item
    if x0 <= x <= x1 and y0 <= y <= y1:
        return item
    seen = geometry.intersection(shapely.box(x0, y0, x1, y1))
    if seen.is_empty:
        return None
    p = seen.representative_point()
    return text, (p.x, p.y), color, centred


def draw_site(ax, ws: Workspace, formula: str | None = None, window=None,
              labels: bool = True) -> list:
    """Draw the site in the colour scheme of :mod:`ltlplan.style` on ``ax``: obstacles
    (filled, safety radii dashed, towers marked at a readable size), lines with their
    clearance, regions by role (no-fly red and hatched); limits to ``window`` (default the
    bounds). Return the labels ``(text, anchor, colour, centred)`` of what lies in the window; with
    ``labels`` they are placed too (:func:`place_labels`), else the caller places them once
    its figure is laid out."""
    window = tuple(ws.bounds) if window is None else tuple(window)
    labelled: set[str] = set()
    found = [_in_window(window, _draw_obstacle(ax, ob, labelled),
                        ob.geometry.buffer(max(ob.radius, 1e-6))) for ob in ws.obstacles]
    roles = region_roles(ws, formula)
    names = {region.name for region in ws.regions}
    for region in ws.regions:
        item = _draw_region(ax, region, roles[region.name], not is_part(region.name, names),
                            labelled)
        found.append(item and _in_window(window, item, region.shape.geometry))
    ax.set_xlim(window[0], window[2])
    ax.set_ylim(window[1], window[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    found = [f for f in found if f is not None]
    if labels:
        place_labels(ax, found)
    return found


#: Offsets (points) tried for a label, nearest first: beside its anchor, then on rings.
_RINGS = (0.0, 9.0, 16.0, 26.0, 38.0, 52.0, 70.0)
_ANGLES = np.radians([90, 270, 0, 180, 45, 135, 315, 225, 67.5, 112.5, 247.5, 292.5])


def _renderer(fig):
    if not hasattr(fig.canvas, "get_renderer"):
        FigureCanvasAgg(fig)
    return fig.canvas.get_renderer()


def _overlaps(box, boxes) -> bool:
    return any(box.x0 < b.x1 and b.x0 < box.x1 and box.y0 < b.y1 and b.y0 < box.y1
               for b in boxes)


def place_labels(ax, items, fontsize: float = 6.0, avoid=()) -> list:
    """Place each ``(text, anchor, colour, centred)`` label on ``ax`` where it overlaps no
    label placed before it, no box of ``avoid`` and no point anchor's marker, and stays
    inside the axes: on its anchor when ``centred`` (an area's name inside it), else beside
    it, else on rings farther out with a thin leader line back to the anchor. A label that
    finds no room anywhere is left out (its thing stays drawn). Return the text artists.

    Call it last: the offsets are in points, so a later change of the axes' size or limits
    moves labels against their anchors.
    """
    renderer = _renderer(ax.figure)
    frame = ax.get_window_extent(renderer)
    placed = [b.expanded(1.0, 1.0) for b in avoid]
    half = TOWER_MS * ax.figure.dpi / 72  # a marker's half-width and a little, in pixels
    for _, anchor, _, centred in items:
        if not centred:
            x, y = ax.transData.transform(anchor)
            placed.append(Bbox([[x - half, y - half], [x + half, y + half]]))
    texts = []
    scale = ax.figure.dpi / 72
    for text, anchor, color, centred in items:
        # measured once: each candidate's box is then arithmetic, not a drawn artist
        probe = ax.annotate(text, anchor, fontsize=fontsize)
        size = probe.get_window_extent(renderer)
        probe.remove()
        w, h = size.width * 1.04, size.height * 1.1
        ax0, ay0 = ax.transData.transform(anchor)
        rings = _RINGS if centred else _RINGS[1:]
        for r, angle in [(q, a) for q in rings for a in (_ANGLES if q else [0.0])]:
            dx, dy = r * np.cos(angle), r * np.sin(angle)
            fx = 0.5 if abs(dx) < 1e-6 else (0.0 if dx > 0 else 1.0)
            fy = 0.5 if abs(dy) < 1e-6 else (0.0 if dy > 0 else 1.0)
            x0, y0 = ax0 + dx * scale - fx * w, ay0 + dy * scale - fy * h
            box = Bbox([[x0, y0], [x0 + w, y0 + h]])
            if (box.x0 >= frame.x0 and box.x1 <= frame.x1 and box.y0 >= frame.y0
                    and box.y1 <= frame.y1 and not _overlaps(box, placed)):
                placed.append(box)
                texts.append(ax.annotate(
                    text, anchor, xytext=(dx, dy), textcoords="offset points",
                    ha={0.0: "left", 0.5: "center", 1.0: "right"}[fx],
                    va={0.0: "bottom", 0.5: "center", 1.0: "top"}[fy], fontsize=fontsize,
                    color=color, zorder=6, arrowprops=None if r <= 9 else {
                        "arrowstyle": "-", "lw": 0.4, "color": "0.35", "shrinkA": 0,
                        "shrinkB": 2}))
                break
    return texts


def _windows(ws: Workspace) -> tuple[list, str]:
    """The panels of a site: one window (its bounds), or windows along its long side that
    fill the page at a readable scale; and the direction they are cut along (``x``/``y``)."""
    xmin, ymin, xmax, ymax = ws.bounds
    w, h = xmax - xmin, ymax - ymin
    along = "x" if w >= h else "y"
    long, short = max(w, h), max(min(w, h), 1e-9)
    if long / short <= STRIP_ASPECT:
        return [tuple(ws.bounds)], along
    n = max(2, round(math.sqrt(PAGE[1] * long / short / PAGE[0])))
    cut = np.linspace(xmin if along == "x" else ymin, xmax if along == "x" else ymax, n + 1)
    pad = 0.02 * long / n  # panels overlap a little: nothing falls between two
    if along == "x":
        return [(a - pad, ymin, b + pad, ymax) for a, b in itertools.pairwise(cut)], along
    return [(xmin, a - pad, xmax, b + pad) for a, b in itertools.pairwise(cut)], along


def _scale_bar(ax, window) -> None:
    """A scale bar at the panel's lower left (its length a round number of metres)."""
    length = nice_step(window[2] - window[0], 6)
    bar = AnchoredSizeBar(ax.transData, length, f"{length:g} m", "lower left", pad=0.3,
                          sep=2, frameon=True, size_vertical=0,
                          fontproperties={"size": 6})
    bar.patch.set_alpha(0.8)
    bar.patch.set_linewidth(0)
    ax.add_artist(bar)


def _site_figure(ws: Workspace, formula: str | None = None):
    """Return the figure, its panels' axes and each panel's labels (not placed yet): one
    panel for a compact site, several along the line for a long one, each with a scale bar.
    """
    windows, along = _windows(ws)
    w0 = windows[0]
    aspect = (w0[3] - w0[1]) / (w0[2] - w0[0])
    n = len(windows)
    if n == 1:
        size = (PAGE[0], min(PAGE[0] * aspect + 1.2, PAGE[1]))
    elif along == "x":
        size = (PAGE[0], min(n * PAGE[0] * aspect + 1.6, PAGE[1] + 1.0))
    else:
        size = (PAGE[0], min(PAGE[0] / n * aspect + 1.6, PAGE[1] + 1.0))
    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(n if along == "x" else 1, 1 if along == "x" else n, squeeze=False)
    axes = list(axes.ravel())
    found = []
    for ax, window in zip(axes, windows, strict=True):
        found.append(draw_site(ax, ws, formula, window=window, labels=False))
        ax.tick_params(labelsize=6)
        if n > 1:
            _scale_bar(ax, window)
            ax.set_xlabel("")
            ax.set_ylabel("")
    return fig, axes, found


def _finish(fig, axes, found, title: str) -> None:
    """Title, one legend below the panels (outside the data), then the labels: placed last,
    once the layout is fixed, clear of each other and of the scale bars."""
    fig.suptitle(title, fontsize=9)
    seen: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, handle)
    if seen:
        fig.legend(list(seen.values()), list(seen.keys()), loc="outside lower center",
                   ncols=3, fontsize=7, frameon=False)
    fig.draw_without_rendering()
    fig.set_layout_engine("none")  # freeze the layout: the labels' offsets hold from here
    renderer = _renderer(fig)
    for ax, items in zip(axes, found, strict=True):
        avoid = [a.get_window_extent(renderer) for a in ax.artists]
        place_labels(ax, items, avoid=avoid)


def draw_runs(ax, result) -> int:
    """Draw every flown path of a simulation on ``ax``, coloured by its outcome with one
    legend entry per outcome (and its count); return the number of runs.

    Failed runs are drawn over the successes, stronger, so that a few stand out of many; of
    many runs, at most :data:`~ltlplan.maps.scene.MAX_FLIGHTS` are drawn (every failure
    first), each decimated, and the legend counts them all.
    """
    rolls = result.rollouts
    runs = rolls.states.shape[1]
    names = [m.outcome for m in result.metrics]
    labelled: set[str] = set()
    for k in sorted(scene.flights_drawn(names), key=lambda k: names[k] != "success"):
        n = int(rolls.steps[k])
        xy = scene.decimated(rolls.states[:n, k, :2], 2000)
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
    if tube > 0:
        _fill(ax, shapely.LineString(path.points).buffer(tube), label=f"tube ({tube:.2f} m)",
              color=COLORS["tube"], alpha=0.2, lw=0, zorder=1)
    ax.plot(path.points[:, 0], path.points[:, 1], color=COLORS["tube"], lw=1.0,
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
            _fill(ax, area, label=label, fill=False, hatch="////", color=COLORS["sensed"],
                  lw=0.8, zorder=2.5)
            label = None
    for i, path in enumerate(log.paths[1:] if rolls.states.shape[1] == 1 else ()):
        ax.plot(path.points[:, 0], path.points[:, 1], color=COLORS["replan"], lw=1.0, ls="--",
                label=None if i else "replanned path", zorder=1.5)
    where_sensed, where_replanned = scene.flight_events(result)
    marks = ((where_sensed, {"marker": "x", "color": COLORS["sensed"], "ms": 7}, "sensed"),
             (where_replanned, {"marker": "D", "color": COLORS["replan"], "ms": 5,
                                "mec": "black"}, "replanned"))
    for pts, style, label in marks:
        if pts:
            xy = np.asarray(pts)
            ax.plot(xy[:, 0], xy[:, 1], ls="none", label=f"{label} ({len(pts)})", zorder=4,
                    **style)
    return len(where_sensed), len(where_replanned)


def draw_tracks(ax, ws: Workspace, duration: float) -> list:
    """Draw each moving object's track over [0, ``duration``] s (dotted, a dot per time
    mark); return the time marks' labels ``(text, anchor, colour, centred)`` to place."""
    found = []
    for i, track in enumerate(scene.moving_tracks(ws, duration)):
        ax.plot(track.points[:, 0], track.points[:, 1], ls=":", lw=1.4, marker="o", ms=3,
                color=COLORS["moving"], zorder=3,
                label=None if i else "moving object's track (time marks)")
        found += [(f"{track.name} {t:g} s", tuple(p), COLORS["moving"], False)
                  for t, p in zip(track.times, track.points, strict=True)]
    return found


def _start(ax, ws: Workspace) -> None:
    ax.plot(*ws.start[:2], "^", color=COLORS["start"], ms=7, label="start", zorder=5)


def _title(ws: Workspace) -> str:
    return ws.name or Path(ws.path).stem


def save_trajectories(result, path: str | Path) -> Path:
    """Save the site, the waypoints, the tracked path with its tube and the flown paths of a
    simulation (at most :data:`~ltlplan.maps.scene.MAX_FLIGHTS`, failures first) as a PNG;
    obstacles unknown to the plan hatched, with where each was sensed and where each replan
    happened, and moving objects' tracks with time marks."""
    ws = result.workspace
    fig, axes, found = _site_figure(ws, result.plan.formula)
    wps = result.plan.waypoints
    runs = len(result.metrics)
    for ax, items in zip(axes, found, strict=True):
        draw_tracked_path(ax, result)
        if wps:
            ax.plot([w.x for w in wps], [w.y for w in wps], ":", color=COLORS["plan"], lw=1,
                    marker="o", ms=2.5, label="plan (waypoints)")
        draw_runs(ax, result)
        draw_unknown(ax, result)
        items += draw_tracks(ax, ws, scene.flight_duration(result))
        _start(ax, ws)
    _finish(fig, axes, found, f"{_title(ws)}: {result.plan.formula}"
            + (f" ({runs} runs)" if runs > 1 else ""))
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
        ax.plot(x, y, color=COLORS["margin"], lw=6, alpha=0.45, solid_capstyle="butt",
                label=None if k else "inside a safety margin")
    return float(sum(g.length for g in parts))


def _draw_plan(ax, result) -> None:
    run = list(result.prefix) + list(result.suffix[:1])
    if run:
        ax.plot([p.x for p in run], [p.y for p in run], color=COLORS["plan"], lw=1.3,
                label="plan: prefix", zorder=4)
    if len(result.suffix) > 1:
        loop = list(result.suffix) + [result.suffix[0]]
        ax.plot([p.x for p in loop], [p.y for p in loop], color=COLORS["plan"], lw=1.3,
                ls="--", label="plan: suffix (repeated)", zorder=4)
    wps = result.waypoints
    if wps:
        ax.plot([w.x for w in wps], [w.y for w in wps], "o", color=COLORS["plan"], ms=2.5,
                mfc="white", mew=0.8, label="waypoints", zorder=4.5)
        if result.relaxed:
            draw_margins(ax, result.workspace, LassoPath.of(wps, result.workspace.start[:2]).lap())


def site_figure(ws: Workspace, formula: str | None = None) -> Figure:
    """Return the figure of the site alone, laid out as :func:`save_plan`'s."""
    fig, axes, found = _site_figure(ws, formula)
    for ax in axes:
        _start(ax, ws)
    _finish(fig, axes, found, _title(ws))
    return fig


def save_plan(result, path: str | Path) -> Path:
    """Save :func:`plan_figure` as a PNG (or PDF, SVG by the suffix); return the path."""
    return _save(plan_figure(result), path)


def plan_figure(result) -> Figure:
    """Return the figure of the site with a plan's grid run (prefix solid, suffix dashed)
    and waypoints: in panels along a long site, the legend below them, every label clear of
    the others."""
    ws = result.workspace
    fig, axes, found = _site_figure(ws, result.formula)
    duration = scene.plan_duration(ws, list(result.waypoints))
    for ax, items in zip(axes, found, strict=True):
        _draw_plan(ax, result)
        items += draw_tracks(ax, ws, duration)
        _start(ax, ws)
    cost = "no plan" if result.cost is None else f"cost {result.cost:.2f}"
    _finish(fig, axes, found, f"{_title(ws)}: {result.classification}, {cost}")
    return fig


def save_timeseries(result, path: str | Path, k: int = 0) -> Path:
    """Save, against time, rollout ``k``'s distance to the nearest safety radius, speed
    against the cruise speed, turn rate, distance off the path and the controller's mode as
    a PNG with a title saying which run it is and how it ended."""
    # only here: a module-level import would make ``plan --plot`` load numba and the loop
    from ltlplan.control.modes import MODE_NAMES
    from ltlplan.sim.verdict import clearances

    rolls = result.rollouts
    n = int(rolls.steps[k])
    t = rolls.t[:n]
    h_safe, _ = clearances(result.workspace, rolls.states[:n, k, :2], t)
    cross = rolls.cross_track[:n, k] if rolls.cross_track is not None else np.zeros(n)
    fig = Figure(figsize=(7, 8.5), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True)
    series = [(h_safe, "clearance to the\nnearest safety radius [m]"),
              (rolls.v[:n, k], "speed [m/s]"), (rolls.omega[:n, k], "turn rate [rad/s]"),
              (cross, "distance off the\npath [m] (left > 0)"),
              (rolls.mode[:n, k], "controller mode")]
    for ax, (values, label) in zip(axes, series, strict=True):
        ax.plot(t, values, lw=1.2, color=COLORS["plan"], drawstyle="steps-post"
                if ax is axes[-1] else "default")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].axhline(0.0, color=COLORS["nofly"], ls="--", lw=1, label="safety radius reached")
    axes[0].legend(loc="upper right", fontsize=7)
    axes[1].axhline(result.workspace.vehicle.v_cruise, color=COLORS["goal"], ls="--", lw=1,
                    label="cruise speed")
    axes[1].legend(loc="lower right", fontsize=7)
    axes[3].axhline(0.0, color="gray", lw=0.8)
    axes[4].set_yticks(range(len(MODE_NAMES)), MODE_NAMES, fontsize=7)
    axes[-1].set_xlabel("time since take-off [s]")
    outcome = result.metrics[k].outcome
    fig.suptitle(f"{_title(result.workspace)}: run {k} of {len(result.metrics)}, {outcome}",
                 fontsize=10)
    return _save(fig, path)


def _save(fig: Figure, path: str | Path) -> Path:
    """Write the figure as a PNG at ``path``, whole or not at all; return the path."""
    with Staging() as stage:
        fig.savefig(stage.path(path), dpi=120, bbox_inches="tight")
        stage.commit()
    return Path(path)


def save_flight_profile(result, path: str | Path) -> Path:
    """Save the side view of a 3-D simulation (the plan view is :func:`save_trajectories`'):
    the site's profile (:func:`ltlplan.plots_profile.draw_profile`: ground, towers,
    conductor curves and their tube, corridor bands) with the tracked path's altitude and
    the flown altitudes (at most :data:`~ltlplan.maps.scene.MAX_FLIGHTS` runs, failures
    first, coloured by outcome), each projected on the profile's axis."""
    from ltlplan.plots_profile import draw_profile, profile_line

    ws, rolls = result.workspace, result.rollouts
    tracked = np.asarray(result.flight.path.points, dtype=float).reshape(-1, 3)
    fig = Figure(figsize=(10, 4))
    ax = fig.subplots()
    draw_profile(ax, ws, tracked)
    line = profile_line(ws)
    axis = shapely.LineString(line.core if line is not None else tracked[:, :2])
    names = [m.outcome for m in result.metrics]
    labelled: set[str] = set()
    for k in sorted(scene.flights_drawn(names), key=lambda k: names[k] != "success"):
        pts = scene.decimated(rolls.points3(k), 2000)
        s = shapely.line_locate_point(axis, shapely.points(pts[:, :2]))
        label = None if names[k] in labelled else f"flown ({names[k]})"
        labelled.add(names[k])
        ax.plot(s, pts[:, 2], color=OUTCOME_COLORS.get(names[k], "black"), lw=0.8,
                alpha=0.8 if len(names) == 1 else 0.4, label=label, zorder=3)
    ax.legend(loc="upper right", fontsize=6)
    ax.set_title(f"{_title(ws)}: profile of the flight")
    return _save(fig, path)


def save_team_trajectories(sim, ws: Workspace, path: str | Path) -> Path:
    """Save a team's flight (:class:`~ltlplan.sim.team.TeamSimulation`) over its site
    ``ws`` as a PNG: every vehicle's flown paths (at most
    :data:`~ltlplan.maps.scene.MAX_FLIGHTS` each) and its start in its colour
    (:data:`~ltlplan.style.TEAM_COLORS`, as the team plan's figure), and the closest approach of a pair, each of the
    two with a circle of the separation round it."""
    from ltlplan.style import TEAM_COLORS

    formula = " & ".join(f"({mf.result.plan.formula})" for mf in sim.members)
    fig, axes, found = _site_figure(ws, formula)
    k_min = int(np.argmin(sim.min_distance)) if np.isfinite(sim.min_distance).any() else None
    for ax in axes:
        for i, mf in enumerate(sim.members):
            color, rolls = TEAM_COLORS[i % len(TEAM_COLORS)], mf.result.rollouts
            names = [m.outcome for m in mf.result.metrics]
            for j, k in enumerate(scene.flights_drawn(names)):
                xy = scene.decimated(rolls.states[: int(rolls.steps[k]), k, :2], 2000)
                ax.plot(xy[:, 0], xy[:, 1], color=color, lw=0.9, alpha=0.8, zorder=4,
                        label=None if j else f"vehicle {mf.name}")
            ax.plot(*rolls.states[0, 0, :2], "^", color=color, ms=7, zorder=5)
        if k_min is not None and sim.separation is not None:
            _closest_pair(ax, sim, k_min)
    _finish(fig, axes, found, f"{_title(ws)}: {len(sim.members)} vehicles"
            + (f" ({sim.runs} runs)" if sim.runs > 1 else ""))
    return _save(fig, path)


def _closest_pair(ax, sim, k: int) -> None:
    """Mark where run ``k``'s closest pair was at its closest, a separation round each."""
    step = round(sim.min_time[k] / sim.members[0].result.workspace.controller.dt)
    for mf in sim.members:
        if mf.name not in sim.min_pair[k]:
            continue
        states = mf.result.rollouts.states
        x, y = states[min(step, len(states) - 1), k, :2]
        ax.add_patch(Circle((x, y), sim.separation, fill=False, ls="--", lw=0.8,
                            color=COLORS["tube"], zorder=6,
                            label=f"separation {sim.separation:g} m"))
        ax.plot(x, y, "x", color="black", ms=5, zorder=6,
                label=f"closest pair ({sim.min_distance[k]:.2f} m, t {sim.min_time[k]:.1f} s)")

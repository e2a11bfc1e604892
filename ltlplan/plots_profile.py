"""The side view of a 3-D site (issue 23): the profile along a line, what a crew checks first.

Metres along the line's plan (horizontal) against height above the ground (vertical): the
ground, the towers and other obstacles with a height near the line, every conductor curve at
both sag extremes with the sweep between them, the clearance tube round them, the corridors'
bands, and a path's altitude (its points projected on the line, only where the path is
within :func:`path_band` of it; a crossing of the line marked with its clearance). A site without a line with
heights is drawn along the path instead.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import shapely

from ltlplan.export.files import Staging
from ltlplan.geometry.solids import line_sheets
from ltlplan.style import COLORS
from ltlplan.workspace import Workspace

__all__ = ["draw_profile", "path_band", "profile_line", "save_profile"]

#: Obstacles within this many metres (plan) of the line, beyond their radius, are drawn.
NEAR = 10.0


def profile_line(ws: Workspace, name: str | None = None):
    """Return the line the profile follows: the one named, else the first with heights
    (None when there is none)."""
    lines = [o for o in ws.obstacles if o.is_line and o.heights is not None]
    if name is not None:
        found = [o for o in ws.obstacles if o.is_line and o.name == name]
        if not found:
            raise ValueError(f"no line named {name!r}")
        return found[0]
    return lines[0] if lines else None


def _along(axis, xy: np.ndarray) -> np.ndarray:
    return shapely.line_locate_point(axis, shapely.points(np.asarray(xy, float).reshape(-1, 2)))


def _draw_line(ax, line, axis) -> float:
    """Draw a line's conductors, sweep and tube; return the highest point drawn."""
    color, top = COLORS["line"], 0.0
    done = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(np.asarray(line.core), axis=0).T))])
    spans = [k for k in range(len(line.core) - 1) if done[k + 1] > done[k]]
    for i, sheet in enumerate(line_sheets(line)):
        s = done[spans[i // len(line.wires)]] + sheet.t
        ax.fill_between(s, sheet.bottom - line.safety_radius, sheet.top + line.safety_radius,
                        color=color, alpha=0.12, lw=0,
                        label="clearance tube" if i == 0 else None)
        if not sheet.flat:
            ax.fill_between(s, sheet.bottom, sheet.top, color=color, alpha=0.35, lw=0,
                            label="sag sweep" if i == 0 else None)
        ax.plot(s, sheet.top, color=color, lw=1.2, label=f"{line.name} (sag min)" if i == 0
                else None)
        if not sheet.flat:
            ax.plot(s, sheet.bottom, color=color, lw=1.2, ls="--",
                    label=f"{line.name} (sag max)" if i == 0 else None)
        top = max(top, float(sheet.top.max()) + line.safety_radius)
    return top


def _draw_obstacles(ax, ws: Workspace, axis, near) -> float:
    """Draw every obstacle with a height within :data:`NEAR` of the axis or of ``near`` (the
    path's plan, or None) as a bar from the ground to its top at its place along the axis;
    return the tallest."""
    top = 0.0
    named = False
    for o in ws.obstacles:
        if o.is_line or o.height is None:
            continue
        gap = float(shapely.distance(axis, o.geometry))
        flown = near is not None and float(shapely.distance(near, o.geometry)) <= o.radius + NEAR
        if gap > o.radius + NEAR and not flown:
            continue
        ring = np.asarray(o.core, dtype=float).reshape(-1, 2)
        s = _along(axis, ring)
        lo, hi = float(s.min()) - o.radius, float(s.max()) + o.radius
        ax.fill_between([lo, hi], 0, o.height, color=COLORS["obstacle"], alpha=0.6, lw=0,
                        label=None if named else "obstacles (plan gap in m)")
        ax.annotate(f"{o.name} ({gap:.0f})", ((lo + hi) / 2, o.height), ha="center",
                    va="bottom", fontsize=6)
        named = True
        top = max(top, o.height)
    return top


def _draw_corridors(ax, ws: Workspace, line, axis) -> None:
    labelled = False
    for r in ws.regions:
        if not r.z_profile or getattr(r.shape, "line", None) != tuple(map(tuple, line.core)):
            continue
        if r.name.endswith(("_start", "_end")):
            continue
        s, z = np.asarray(r.z_profile).T
        keep = (s >= r.shape.start) & (s <= r.shape.stop)
        ax.fill_between(s[keep], z[keep] - r.z_half, z[keep] + r.z_half,
                        color=COLORS["corridor"], alpha=0.25, lw=0,
                        label=None if labelled else "corridor bands")
        labelled = True


#: Metres between the points a leg is drawn through (its projection on a line is no line).
_STEP = 0.5


def _dense(path: np.ndarray) -> np.ndarray:
    parts = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(1, int(np.ceil(np.linalg.norm(b[:2] - a[:2]) / _STEP)))
        parts.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.vstack(parts)


def _vertex_rows(path: np.ndarray) -> np.ndarray:
    """The rows of :func:`_dense` that are the path's own points."""
    counts = [max(1, int(np.ceil(np.linalg.norm(b[:2] - a[:2]) / _STEP)))
              for a, b in itertools.pairwise(path)]
    return np.concatenate([[0], np.cumsum(counts)]).astype(int)


def path_band(ws: Workspace, line) -> float:
    """Return the plan distance from the line within which the profile draws a path: the
    line's safety radius, or the outer edge of its widest corridor, whichever is farther."""
    edges = [float(shapely.hausdorff_distance(shapely.LineString(line.core),
                                              r.shape.geometry.exterior))
             for r in ws.regions if r.z_profile and getattr(r.shape, "line", None)
             == tuple(map(tuple, line.core))]
    return max([line.safety_radius, *edges])


def _draw_crossings(ax, line, axis, path: np.ndarray) -> None:
    """Mark where the path's plan crosses the line's, with its 3-D clearance there (the
    distance to the conductors less the safety radius)."""
    from ltlplan.geometry.solids import solid_of

    solid = solid_of(line)
    for a, b in itertools.pairwise(path):
        leg = shapely.LineString([a[:2], b[:2]])
        for q in shapely.get_coordinates(shapely.intersection(leg, axis)):
            t = float(np.hypot(*(q - a[:2])) / max(float(np.hypot(*(b[:2] - a[:2]))), 1e-12))
            p = a + t * (b - a)
            gap = float(solid.distance(p[None])[0]) - line.safety_radius
            s = float(_along(axis, p[:2])[0])
            ax.plot([s], [p[2]], "x", color=COLORS["plan"], ms=7)
            ax.annotate(f"crossing, clearance {gap:+.1f} m", (s, p[2]), xytext=(3, 3),
                        textcoords="offset points", fontsize=6)


def draw_profile(ax, ws: Workspace, points=None, line: str | None = None) -> None:
    """Draw the side view on a matplotlib Axes: along the line ``line`` (default: the
    first with heights) or, without one, along the path ``points`` (n, 3)."""
    path = None if points is None else np.asarray(points, dtype=float).reshape(-1, 3)
    chosen = profile_line(ws, line)
    if chosen is None and path is None:
        raise ValueError("a profile needs a line with heights or a path")
    axis = shapely.LineString(chosen.core if chosen is not None else path[:, :2])
    top = _draw_line(ax, chosen, axis) if chosen is not None else 0.0
    if chosen is not None:
        _draw_corridors(ax, ws, chosen, axis)
    plan = None if path is None or len(path) < 2 else shapely.LineString(path[:, :2])
    top = max(top, _draw_obstacles(ax, ws, axis, plan))
    if path is not None:
        dense = _dense(path)
        s = (_along(axis, dense[:, :2]) if chosen is not None else
             np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(dense[:, :2], axis=0).T))]))
        z = dense[:, 2].copy()
        ends, vz = (s[_vertex_rows(path)], path[:, 2])
        if chosen is not None:
            # away from the line a projection would draw the path where it is not (through
            # the clearance tube it passes metres aside of): drawn only within the band
            far = shapely.distance(axis, shapely.points(dense[:, :2])) > path_band(ws, chosen)
            z[far] = np.nan
            ends = _along(axis, path[:, :2])
            vz = np.where(shapely.distance(axis, shapely.points(path[:, :2]))
                          > path_band(ws, chosen), np.nan, path[:, 2])
            _draw_crossings(ax, chosen, axis, path)
        ax.plot(s, z, color=COLORS["plan"], lw=1.5, label="path altitude (near the line)"
                if chosen is not None else "path altitude")
        ax.plot(ends, vz, ".", color=COLORS["plan"], ms=4)
        top = max(top, float(path[:, 2].max()))
    band = ws.band
    if band is not None:
        for z in (band.min, band.max):
            ax.axhline(z, color="gray", lw=0.6, ls=":")
        top = max(top, band.max)
    ax.axhspan(-0.05 * (top + 1), 0, color="#b08d57", alpha=0.5, lw=0, label="ground")
    ax.set_ylim(-0.05 * (top + 1), top * 1.08 + 1)
    ax.set_xlim(0, axis.length)
    what = f"along {chosen.name}" if chosen is not None else "along the path"
    ax.set_xlabel(f"metres {what} (plan)")
    ax.set_ylabel("height above ground [m]")
    ax.legend(loc="upper right", fontsize=6)


def save_profile(ws: Workspace, output: str | Path, points=None, line: str | None = None
                 ) -> Path:
    """Save the side view (:func:`draw_profile`) as an image file; return its path."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4))
    ax = fig.subplots()
    draw_profile(ax, ws, points, line)
    ax.set_title(f"{ws.name or Path(ws.path).stem}: profile")
    with Staging() as stage:
        fig.savefig(stage.path(output), dpi=120, bbox_inches="tight")
        stage.commit()
    return Path(output)

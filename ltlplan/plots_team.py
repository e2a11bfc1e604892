"""The figure of a team plan (issue 24): the site, each vehicle's path in its own colour
(:data:`~ltlplan.style.TEAM_COLORS`) with its start, and the separation tube round it (half
the separation each side: two tubes that never overlap at one time keep the pair apart)."""

from __future__ import annotations

from pathlib import Path

import shapely
from matplotlib.figure import Figure

from ltlplan.planning.team import TeamPlan
from ltlplan.plots import _finish, _save, _site_figure, _title
from ltlplan.style import TEAM_COLORS

__all__ = ["save_team", "team_figure"]


def _tube(ax, points, radius: float, color: str, label: str | None) -> None:
    line = (shapely.Point(points[0]) if len(points) < 2 else shapely.LineString(points))
    ring = line.buffer(radius)
    for poly in getattr(ring, "geoms", [ring]):
        x, y = poly.exterior.xy
        ax.fill(x, y, color=color, alpha=0.15, lw=0, label=label, zorder=3)
        label = None


def team_figure(team: TeamPlan) -> Figure:
    """Return the figure of the site with every vehicle's timed path, its start and tube."""
    ws = team.members[0].workspace
    formula = " & ".join(f"({m.result.formula})" for m in team.members)
    fig, axes, found = _site_figure(ws, formula)
    for ax in axes:
        for k, m in enumerate(team.members):
            color = TEAM_COLORS[k % len(TEAM_COLORS)]
            pts = m.timed.points
            if team.separation:
                _tube(ax, pts, team.separation / 2, color,
                      f"separation tube ({team.separation:g} m)" if k == 0 else None)
            ax.plot(pts[:, 0], pts[:, 1], color=color, lw=1.3, zorder=4,
                    label=f"{m.name}: {', '.join(m.tasks) or 'no task'}")
            ax.plot(*m.workspace.start[:2], "^", color=color, ms=7, zorder=5)
    closest = team.min_separation
    near = "" if closest is None else (f", closest {closest['distance']:.1f} m at "
                                       f"{closest['t']:.0f} s")
    _finish(fig, axes, found, f"{_title(ws)}: {len(team.members)} vehicles, makespan "
            f"{team.makespan:.0f} s{near}")
    return fig


def save_team(team: TeamPlan, path: str | Path) -> Path:
    """Save :func:`team_figure` (PNG, PDF or SVG by the suffix); return the path."""
    return _save(team_figure(team), path)

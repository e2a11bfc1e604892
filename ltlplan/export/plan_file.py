"""Writing a plan to a file: waypoints (csv, json) or a mission (qgc, wpl, geojson, kml)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ltlplan.exceptions import InputError
from ltlplan.export.mission import MissionSpec, write_mission
from ltlplan.geometry import labels_at, segment_samples
from ltlplan.planning import PlanResult
from ltlplan.workspace import Workspace


def plan_format(path: str | Path, fmt: str | None = None) -> str:
    """Return the format of a plan file: ``fmt``, else the one its suffix names.

    >>> plan_format("mission.plan"), plan_format("w.csv")
    ('qgc', 'csv')
    """
    from ltlplan.export.mission import SUFFIXES
    from ltlplan.export.waypoints import FORMATS_BY_SUFFIX, format_for

    return format_for(path, fmt, {**FORMATS_BY_SUFFIX, **SUFFIXES})


def check_plan_file(ws: Workspace, fmt: str) -> None:
    """Raise InputError when the workspace lacks what a file format needs (before planning)."""
    if fmt in ("csv", "json"):
        return
    if ws.origin is None:
        raise InputError(f"{ws.path}: origin: the '{fmt}' format needs `origin: {{lat, lon, "
                         "alt}` in the workspace (the geodetic origin of x=east, y=north)")
    if ws.altitude is None:
        raise InputError(f"{ws.path}: altitude: the '{fmt}' format needs `altitude` (the "
                         "flight altitude above home, metres)")


def write_plan(result: PlanResult, path: str | Path, fmt: str | None = None, laps: int = 1,
               end: str = "rtl") -> list[str]:
    """Write a plan's waypoints (csv, json) or mission (qgc, wpl, geojson, kml) atomically.

    Returns the warnings (say, an ending replaced because it would break the formula).
    """
    ws = result.workspace
    fmt = plan_format(path, fmt)
    check_plan_file(ws, fmt)
    if result.lasso is None:
        raise InputError(f"{path}: there is no plan to write ({result.classification})")
    spec = None
    if fmt not in ("csv", "json"):
        spec = MissionSpec(ws.origin, ws.altitude, ws.start[:2], laps=laps, end=end)

    def labels_along(p, q):
        pts, _ = segment_samples(p, np.array([q], dtype=float), ws.resolution / 4)
        return labels_at(ws.obstacles, ws.regions, pts, result.relaxed)

    home = labels_at(ws.obstacles, ws.regions, [ws.start[:2]], result.relaxed)[0]
    path_xy = [(pt.x, pt.y) for pt in result.prefix + result.suffix]
    return write_mission(path, fmt, result.waypoints, spec, formula=result.formula,
                         aps=result.aps, labels_along=labels_along, home_labels=home,
                         path_xy=path_xy, source=ws.path)

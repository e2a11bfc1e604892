"""The one table of plan file formats, and writing a plan in one of them.

Each row of :data:`FORMATS` says a format's name, its default suffix, whether it needs the
workspace's geodetic ``origin`` (and ``altitude``), and the function that renders it. The CLI's
``--format`` choices, the suffix defaults and the checks made before planning all read it, so
a new format is its render function and one row here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ltlplan.exceptions import InputError
from ltlplan.export.files import Staging, write_atomic
from ltlplan.export.mission import (
    LabelsAlong,
    MissionSpec,
    geojson_text,
    kml_text,
    mission_items,
    qgc_plan_text,
    require_origin,
    wpl_text,
)
from ltlplan.export.waypoints import waypoints_csv, waypoints_json
from ltlplan.geometry import labels_at, segment_samples
from ltlplan.paths.waypoints import Waypoint
from ltlplan.planning import PlanResult
from ltlplan.workspace import Workspace


@dataclass(frozen=True)
class MissionJob:
    """What a format's render function may need: the waypoints, and for the geographic
    formats the mission (``spec``), the formula its ending is checked against (over ``aps``,
    with ``labels_along`` the letters on a straight leg and ``home_labels`` those at home) and
    the drawn path ``path_xy`` (local metres)."""

    waypoints: Sequence[Waypoint]
    spec: MissionSpec | None = None
    formula: object = None
    aps: Sequence[str] = ()
    labels_along: LabelsAlong | None = None
    home_labels: Sequence[str] = ()
    path_xy: Sequence[tuple[float, float]] | None = None


@dataclass(frozen=True)
class PlanFormat:
    """A plan file format: ``render(job)`` returns the file's text and the warnings."""

    name: str
    suffix: str
    needs_origin: bool
    description: str
    render: Callable[[MissionJob], tuple[str, list[str]]]


def _mission(text_of):
    def render(job: MissionJob) -> tuple[str, list[str]]:
        items, warnings = mission_items(job.waypoints, job.spec, job.formula, job.aps,
                                        job.labels_along, job.home_labels)
        return text_of(items, job.spec), warnings
    return render


FORMATS: dict[str, PlanFormat] = {f.name: f for f in (
    PlanFormat("csv", ".csv", False, "waypoints, x,y,labels,phase",
               lambda job: (waypoints_csv(job.waypoints), [])),
    PlanFormat("json", ".json", False, "waypoints as JSON",
               lambda job: (waypoints_json(job.waypoints), [])),
    PlanFormat("qgc", ".plan", True, "QGroundControl mission", _mission(qgc_plan_text)),
    PlanFormat("wpl", ".waypoints", True, "QGC WPL 110 mission (ArduPilot, PX4)",
               _mission(wpl_text)),
    PlanFormat("geojson", ".geojson", True, "GeoJSON map of the plan",
               lambda job: (geojson_text(job.waypoints, job.spec, job.path_xy), [])),
    PlanFormat("kml", ".kml", True, "KML map of the plan",
               lambda job: (kml_text(job.waypoints, job.spec, job.path_xy), [])),
)}


def plan_format(path: str | Path, fmt: str | None = None) -> str:
    """Return the format of a plan file: ``fmt``, else the one its suffix names.

    >>> plan_format("mission.plan"), plan_format("w.csv")
    ('qgc', 'csv')
    """
    if fmt is not None:
        if fmt not in FORMATS:
            raise InputError(f"--format: unknown format {fmt!r}; known: {', '.join(FORMATS)}")
        return fmt
    suffix = Path(path).suffix.lower()
    for f in FORMATS.values():
        if f.suffix == suffix:
            return f.name
    raise InputError(f"{path}: cannot tell the format from the suffix '{suffix}'; pass "
                     f"--format ({', '.join(FORMATS)})")


def check_plan_file(ws: Workspace, fmt: str) -> None:
    """Raise InputError when the workspace lacks what a file format needs (before planning)."""
    if not FORMATS[fmt].needs_origin:
        return
    if ws.origin is None:
        raise InputError(f"{ws.path}: origin: the '{fmt}' format needs `origin: {{lat, lon, "
                         "alt}` in the workspace (the geodetic origin of x=east, y=north)")
    if ws.altitude is None:
        raise InputError(f"{ws.path}: altitude: the '{fmt}' format needs `altitude` (the "
                         "flight altitude above home, metres)")


def write_mission(path: str | Path, fmt: str, job: MissionJob,
                  stage: Staging | None = None) -> list[str]:
    """Write ``job`` to ``path`` atomically in ``fmt`` (or stage it in ``stage``, renamed
    with the command's other outputs); return the warnings, each starting with ``path``.

    >>> import tempfile, os
    >>> from ltlplan.workspace import Origin
    >>> spec = MissionSpec(Origin(47.397742, 8.545594, 488.0), 30.0, (0.0, 0.0))
    >>> out = os.path.join(tempfile.mkdtemp(), "m.plan")
    >>> write_mission(out, "qgc", MissionJob([Waypoint(5.0, 0.0, ("goal",), "suffix")], spec,
    ...               formula="F goal"))
    []
    """
    form = FORMATS[plan_format(path, fmt)]
    if form.needs_origin:
        require_origin(job.spec, form.name, str(path))
    text, warnings = form.render(job)
    if stage is None:
        write_atomic(path, text)
    else:
        stage.text(path, text)
    return [f"{path}: {w}" for w in warnings]


def write_plan(result: PlanResult, path: str | Path, fmt: str | None = None, laps: int = 1,
               end: str = "rtl", stage: Staging | None = None) -> list[str]:
    """Write a plan's waypoints (csv, json) or mission (qgc, wpl, geojson, kml) atomically
    (or into ``stage``).

    Returns the warnings (say, an ending replaced because it would break the formula).
    """
    ws = result.workspace
    fmt = plan_format(path, fmt)
    check_plan_file(ws, fmt)
    if result.lasso is None:
        raise InputError(f"{path}: there is no plan to write ({result.classification})")
    if not FORMATS[fmt].needs_origin:
        return write_mission(path, fmt, MissionJob(result.waypoints), stage)

    def labels_along(p, q):
        pts, _ = segment_samples(p, np.array([q], dtype=float), ws.resolution / 4)
        return labels_at(ws.obstacles, ws.regions, pts, result.relaxed)

    job = MissionJob(
        result.waypoints, MissionSpec(ws.origin, ws.altitude, ws.start[:2], laps=laps, end=end),
        formula=result.formula, aps=result.aps, labels_along=labels_along,
        home_labels=labels_at(ws.obstacles, ws.regions, [ws.start[:2]], result.relaxed)[0],
        path_xy=[(pt.x, pt.y) for pt in result.prefix + result.suffix])
    return write_mission(path, fmt, job, stage)

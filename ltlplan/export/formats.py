"""The one table of plan file formats, and writing a plan in one of them.

Each row of :data:`FORMATS` says a format's name, its default suffix, whether it needs the
workspace's geodetic ``origin`` (and ``altitude``), and the function that renders it. The CLI's
``--format`` choices, the suffix defaults and the checks made before planning all read it, so
a new format is its render function and one row here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from ltlplan.exceptions import InputError, LtlplanError
from ltlplan.export.files import Staging, write_atomic
from ltlplan.export.geo import LATLON_DECIMALS
from ltlplan.export.mission import (
    MissionSpec,
    geojson_text,
    kml_text,
    mission_items,
    qgc_plan_text,
    require_origin,
    wpl_text,
)
from ltlplan.export.waypoints import waypoints_csv, waypoints_json
from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.waypoints import Waypoint, has_z
from ltlplan.planning import PlanResult
from ltlplan.planning.ending import Ending, plan_ending
from ltlplan.workspace import Workspace

#: The formats an autopilot flies: for a possibly feasible plan, written only when allowed.
FLIGHT_FORMATS = ("qgc", "wpl", "kmz")


class MarginError(LtlplanError):
    """A flight file refused: the plan is possibly feasible, its path enters safety margins
    (exit code 3, the possibly feasible class's)."""

    exit_code = 3


@dataclass(frozen=True)
class MissionJob:
    """What a format's render function may need: the waypoints, and for the geographic
    formats the mission (``spec``), its planned ``ending``
    (:func:`~ltlplan.planning.ending.plan_ending`; None: ``spec.end`` as it is), the drawn
    path ``path_xy`` (local metres) and the safety ``margins`` it enters (dicts with
    ``obstacle`` and ``depth``; the map formats carry them)."""

    waypoints: Sequence[Waypoint]
    spec: MissionSpec | None = None
    ending: Ending | None = None
    path_xy: Sequence[tuple[float, float]] | None = None
    margins: Sequence[dict] = ()
    #: the kmz format's: the workspace's actions (WaypointAction) and the drone's enums
    actions: Sequence = ()
    drone: object = None


@dataclass(frozen=True)
class PlanFormat:
    """A plan file format: ``render(job)`` returns the file's text and the warnings."""

    name: str
    suffix: str
    needs_origin: bool
    description: str
    render: Callable[[MissionJob], tuple[str | bytes, list[str]]]


def _mission(text_of):
    def render(job: MissionJob) -> tuple[str, list[str]]:
        items = mission_items(job.waypoints, job.spec, job.ending)
        return text_of(items, job.spec), list(job.ending.warnings) if job.ending else []
    return render


def _map(text_of):
    def render(job: MissionJob) -> tuple[str, list[str]]:
        text = text_of(job.waypoints, job.spec, job.path_xy, job.ending, job.margins)
        return text, list(job.ending.warnings) if job.ending else []
    return render


def _kmz(job: MissionJob) -> tuple[bytes, list[str]]:
    from ltlplan.export.wpml import kmz_bytes, place_actions

    data = kmz_bytes(job.waypoints, job.spec, job.ending,
                     place_actions(job.waypoints, job.actions), job.drone)
    return data, list(job.ending.warnings) if job.ending else []


FORMATS: dict[str, PlanFormat] = {f.name: f for f in (
    PlanFormat("csv", ".csv", False, "waypoints, x,y,labels,phase",
               lambda job: (waypoints_csv(job.waypoints), [])),
    PlanFormat("json", ".json", False, "waypoints as JSON",
               lambda job: (waypoints_json(job.waypoints), [])),
    PlanFormat("qgc", ".plan", True, "QGroundControl mission", _mission(qgc_plan_text)),
    PlanFormat("wpl", ".waypoints", True, "QGC WPL 110 mission (ArduPilot, PX4)",
               _mission(wpl_text)),
    PlanFormat("geojson", ".geojson", True, "GeoJSON map of the plan", _map(geojson_text)),
    PlanFormat("kml", ".kml", True, "KML map of the plan", _map(kml_text)),
    PlanFormat("kmz", ".kmz", True, "DJI WPML mission (DJI Pilot 2, FlightHub 2)", _kmz),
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
    if ws.altitude is None and not ws.is_3d:  # a 3-D plan's waypoints carry their own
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
    >>> write_mission(out, "qgc", MissionJob([Waypoint(5.0, 0.0, ("goal",), "suffix")], spec))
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


def mission_path(result: PlanResult, ending: Ending | None = None) -> list[tuple[float, float]]:
    """Return the mission's flight path in local metres: home, the waypoints, back to the
    first suffix waypoint when the suffix is a loop, then the way home of ``ending``."""
    return replace(result.path, home=ending.path.home if ending is not None else ()).vertices()


def margin_entries(result: PlanResult, ending: Ending | None = None) -> list[dict]:
    """Return the safety margins the mission's path (:func:`mission_path`) enters, deepest
    first: ``{obstacle, depth, length}`` (metres inside the bare safety radius, metres of
    path inside it)."""
    from ltlplan.paths.verify import margin_entries as entries

    path = mission_path(result, ending)
    return [{"obstacle": e.obstacle, "depth": float(e.depth), "length": float(e.length)}
            for e in entries(result.workspace, path)]


def check_margins(result: PlanResult, fmt: str, allow_margin: bool, source: str = "",
                  ending: Ending | None = None) -> None:
    """Raise :class:`MarginError` when ``fmt`` is flown by an autopilot, the plan is possibly
    feasible and ``allow_margin`` is False: the message names each safety margin the
    mission's path enters, how deep and over how much path."""
    if fmt not in FLIGHT_FORMATS or not result.relaxed or allow_margin:
        return
    margins = margin_entries(result, ending)
    where = f"{source}: " if source else ""
    inside = ", ".join(f"{m['obstacle']} ({m['depth']:.2f} m deep over {m['length']:.2f} m)"
                       for m in margins)
    enters = f"its path enters the safety margins of {inside}" if margins else (
        "it was planned with physical radii")
    raise MarginError(
        f"{where}not written: the plan is possibly feasible: {enters}, and an autopilot "
        "flying this file has no barrier function to keep it out; --allow-margin writes it "
        "anyway")


def _actions(ws: Workspace) -> list:
    from ltlplan.export.wpml import WaypointAction

    # a workspace without the actions key (older readers) performs none
    return [WaypointAction.of(a, ws.obstacles) for a in getattr(ws, "actions", ())]


def write_plan(result: PlanResult, path: str | Path, fmt: str | None = None, laps: int = 1,
               end: str = "auto", stage: Staging | None = None, allow_margin: bool = False,
               ending: Ending | None = None, drone=None) -> list[str]:
    """Write a plan's waypoints (csv, json) or mission (qgc, wpl, geojson, kml) atomically
    (or into ``stage``).

    The mission ends with ``ending``, by default :func:`plan_ending` of ``end`` after
    ``laps`` laps; its waypoints and acceptance radii are those an autopilot keeps the word
    with (:func:`~ltlplan.planning.acceptance.flown_mission`), put where their 7-decimal
    coordinates put them (:func:`~ltlplan.export.reread.snap`); ``drone`` (a
    :class:`~ltlplan.export.wpml.DroneInfo`) is the kmz format's aircraft. A possibly
    feasible plan is written as a flight file (qgc, wpl, kmz) only with ``allow_margin``
    (else :class:`MarginError`, nothing written). The text is read back by an independent
    parser and judged again (:func:`check_written`). Returns the warnings (say, a waypoint
    moved deeper into its goal).
    """
    ws = result.workspace
    fmt = plan_format(path, fmt)
    check_plan_file(ws, fmt)
    if result.lasso is None:
        raise InputError(f"{path}: there is no plan to write ({result.classification})")
    if not FORMATS[fmt].needs_origin:
        job = MissionJob(result.waypoints)
        check_written(result, None, path, fmt, FORMATS[fmt].render(job)[0], job, laps)
        return write_mission(path, fmt, job, stage)
    if ending is None:
        ending = plan_ending(result, end, ws.start[:2], laps)
    ending.check_writable(path)
    check_margins(result, fmt, allow_margin, str(path), ending)
    job, warnings = _flown_job(result, ending, laps, path, fmt, drone)
    form = FORMATS[fmt]
    check_written(result, job.ending, path, fmt, form.render(job)[0], job, laps)
    return warnings + write_mission(path, fmt, job, stage)


def _flown_job(result: PlanResult, ending: Ending, laps: int, path, fmt: str = "qgc", drone=None
               ) -> tuple[MissionJob, list]:
    """The mission job of a geographic file: waypoints moved deeper where the position
    error needs it, snapped to their written coordinates, with their acceptance radii."""
    from ltlplan.export.reread import snap
    from ltlplan.planning.acceptance import acceptance_radii, flown_mission, position_error_of

    ws = result.workspace
    flown = flown_mission(result, ending, laps)
    wps, way, cause = snap(result, ending, flown.waypoints, flown.way, laps, ws.origin)
    if cause is not None:
        raise InputError(f"{path}: not written: rounded to {LATLON_DECIMALS} decimals, {cause}")
    radii, notes = acceptance_radii(result, wps, way, laps, position_error_of(result))
    ending = replace(ending, waypoints=way)
    spec = MissionSpec(ws.origin, export_altitude(ws), ws.start[:2], laps=laps, end=ending.kind,
                       cruise_speed=ws.vehicle.v_cruise, acceptances=radii,
                       obstacles=ws.obstacles, relaxed=result.relaxed)
    # the drawn path is the verified polyline through the waypoints, not the grid run
    job = MissionJob(tuple(wps), spec, ending=ending, margins=margin_entries(result, ending),
                     path_xy=mission_points(result, wps, ending, spec.home_xy),
                     actions=_actions(ws) if fmt == "kmz" else (), drone=drone)
    return job, [f"{path}: {w}" for w in (*flown.moved, *notes)]


def export_altitude(ws: Workspace) -> float | None:
    """The ``altitude`` of a site's mission files: the workspace's, or on a 3-D site the
    start's z (the take-off climbs there; each waypoint is written at its own z)."""
    return ws.start3[2] if ws.is_3d and ws.altitude is None else ws.altitude


def mission_points(result: PlanResult, waypoints, ending: Ending, home) -> list:
    """The drawn path of a mission of ``waypoints``: home, them, back to the first suffix
    one when the suffix is a loop, then the way home of ``ending`` (on a 3-D plan points
    (x, y, z): from home at the take-off height, the way home at the last waypoint's)."""
    if has_z(waypoints):
        z = float(waypoints[-1].z)
        start = (*home, export_altitude(result.workspace))
        way_z = list(getattr(ending, "heights", ()) or ()) or [z] * len(ending.path.home)
        return replace(LassoPath.of(waypoints, start, z=True),
                       home=tuple((*p, h) for p, h in zip(ending.path.home, way_z,
                                                          strict=True))).vertices()
    return replace(LassoPath.of(waypoints, home), home=ending.path.home).vertices()


def _check_altitudes(path, fmt: str, back, job: MissionJob) -> None:
    """Raise :class:`InputError` when a 3-D plan's file, read back, does not put each point
    at its own height above home (to 1 mm; KML's 3 decimals within 1 mm too)."""
    from ltlplan.export.mission import altitude_of

    spec = job.spec
    if fmt == "kmz":
        from ltlplan.export.wpml import sortie_of

        meant = list(sortie_of(job.waypoints, spec, job.ending).heights)
    else:
        meant = [float(w.z) for w in job.waypoints]
        if fmt not in ("csv", "json") and job.ending is not None:
            last = altitude_of(job.waypoints[-1], spec)
            meant += (list(job.ending.heights) if getattr(job.ending, "heights", ())
                      else [last] * len(job.ending.path.home))
    got = list(back.alts)
    if len(got) != len(meant) or any(abs(a - b) > 1e-3 for a, b in zip(got, meant)):
        raise InputError(f"{path}: not written: read back, its altitudes are not the "
                         f"{len(meant)} written")


def check_written(result: PlanResult, ending: Ending | None, path, fmt: str, text: str,
                  job: MissionJob, laps: int = 1) -> None:
    """Raise :class:`InputError` (exit 2, nothing written) naming ``path`` and what breaks
    when the file's ``text``, read back by an independent parser
    (:func:`~ltlplan.export.reread.read_back`), does not say ``job``'s points (to 1 mm) or
    its mission does not verify (:func:`~ltlplan.planning.acceptance.mission_verifies`)."""
    from ltlplan.export.reread import moved_to, read_back
    from ltlplan.planning.acceptance import mission_verifies

    origin = job.spec.origin if job.spec is not None else None
    back = read_back(text, fmt, origin, len(job.waypoints))
    meant = [(w.x, w.y) for w in job.waypoints]
    way = list(job.ending.path.home) if job.ending is not None else []
    if fmt in ("csv", "json"):
        way = []
    got = list(back.waypoints) + list(back.way)
    if fmt == "kmz":  # points in flying order, laps unrolled: compared as the file flies
        from ltlplan.export.wpml import sortie_of

        meant, way = list(sortie_of(job.waypoints, job.spec, job.ending).points), []
        back = replace(back, waypoints=tuple((w.x, w.y) for w in job.waypoints),
                       way=tuple(job.ending.path.home))
    if len(got) != len(meant) + len(way) or any(
            math.dist(a, b) > 1e-3 for a, b in zip(got, meant + way, strict=True)):
        raise InputError(f"{path}: not written: read back, its {len(got)} points are not the "
                         f"{len(meant) + len(way)} written")
    if has_z(job.waypoints):
        _check_altitudes(path, fmt, back, job)
    cause = mission_verifies(result, ending, moved_to(job.waypoints, back.waypoints),
                             back.way, laps)
    if cause is not None:
        raise InputError(f"{path}: not written: read back, {cause}")

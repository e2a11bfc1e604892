"""Mission files of an inspection (issue 21): one ``.plan`` or ``.waypoints`` per sortie, with
the actions as MAVLink commands.

Each sortie's file starts at its station (home: the take-off point), takes off, sets the
cruise speed, flies its waypoints and at each hover point performs its action:

- the nose: ``NAV_WAYPOINT`` (16) param4 yaw and ``CONDITION_YAW`` (115), the heading given
  or the bearing to the point of interest; a point of interest (``heading: {toward}``) also
  as ``DO_SET_ROI_LOCATION`` (195), cleared by ``DO_SET_ROI_NONE`` (197) after the hover;
- the gimbal: ``DO_GIMBAL_MANAGER_PITCHYAW`` (1000) for PX4, ``DO_MOUNT_CONTROL`` (205, mode
  MAVLink targeting) for ArduPilot (``--autopilot``, which also sets the ``.plan``'s
  ``firmwareType``);
- the photos: ``IMAGE_START_CAPTURE`` (2000), param2 the interval that spreads them evenly
  over the hover, param3 their count;
- the hover: ``NAV_LOITER_TIME`` (19) at the hover point for ``hover`` seconds (the photos are
  taken meanwhile).

A sortie ends with ``NAV_LAND`` (21) at its last waypoint, in its landing station, or with
``RTL`` (20) when it lands where it took off (its home).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ltlplan.exceptions import InputError
from ltlplan.export.files import Staging
from ltlplan.export.geo import latlon, latlon_many
from ltlplan.export.mission import (
    CMD_DO_CHANGE_SPEED,
    CMD_NAV_LAND,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_TAKEOFF,
    CMD_NAV_WAYPOINT,
    DEFAULT_ACCEPTANCE,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    NAN,
    SPEED_TYPE_GROUND,
    MissionItem,
    MissionSpec,
    qgc_plan_text,
    wpl_text,
)
from ltlplan.export.sorties import sortie_paths, stale_sortie_files

__all__ = ["AUTOPILOTS", "sortie_items", "sortie_mission_text", "write_sortie_missions"]

CMD_NAV_LOITER_TIME = 19
CMD_CONDITION_YAW = 115
CMD_DO_SET_ROI_LOCATION = 195
CMD_DO_SET_ROI_NONE = 197
CMD_DO_MOUNT_CONTROL = 205
CMD_DO_GIMBAL_MANAGER_PITCHYAW = 1000
CMD_IMAGE_START_CAPTURE = 2000
MAV_MOUNT_MODE_MAVLINK_TARGETING = 2.0
#: ``--autopilot`` -> the ``.plan``'s firmwareType (MAV_AUTOPILOT_PX4, _ARDUPILOTMEGA)
AUTOPILOTS = {"px4": 12, "ardupilot": 3}


def _bearing(frm, to) -> float:
    """Degrees clockwise from north (local y) from ``frm`` to ``to``.

    >>> _bearing((0, 0), (1, 0)), _bearing((0, 0), (0, -1))
    (90.0, 180.0)
    """
    return math.degrees(math.atan2(to[0] - frm[0], to[1] - frm[1])) % 360.0


def _heading(action, at, obstacles) -> float | None:
    if action.toward is not None:
        return _bearing(at, obstacles[action.toward].center)
    return action.heading


def _action_items(action, at, lat, lon, spec: MissionSpec, autopilot: str,
                  obstacles) -> list[MissionItem]:
    """The commands of one action at its hover point ``at`` (local) = (``lat``, ``lon``)."""
    alt = spec.altitude
    items = []
    heading = _heading(action, at, obstacles)
    if action.toward is not None:
        tlat, tlon = latlon(*obstacles[action.toward].center, spec.origin)
        items.append(MissionItem(CMD_DO_SET_ROI_LOCATION, FRAME_GLOBAL_RELATIVE_ALT,
                                 (0.0, 0.0, 0.0, 0.0), tlat, tlon, alt, role="roi"))
    if heading is not None:
        items.append(MissionItem(CMD_CONDITION_YAW, FRAME_MISSION, (heading, 0.0, 0.0, 0.0),
                                 role="yaw"))
    if action.gimbal_pitch is not None:
        if autopilot == "px4":
            items.append(MissionItem(CMD_DO_GIMBAL_MANAGER_PITCHYAW, FRAME_MISSION,
                                     (action.gimbal_pitch, NAN, NAN, NAN), role="gimbal"))
        else:
            items.append(MissionItem(CMD_DO_MOUNT_CONTROL, FRAME_MISSION,
                                     (action.gimbal_pitch, 0.0, 0.0, 0.0), 0.0, 0.0,
                                     MAV_MOUNT_MODE_MAVLINK_TARGETING, role="gimbal"))
    if action.photos:
        items.append(MissionItem(CMD_IMAGE_START_CAPTURE, FRAME_MISSION,
                                 (0.0, action.hover / action.photos, float(action.photos),
                                  0.0), role="photos"))
    items.append(MissionItem(CMD_NAV_LOITER_TIME, FRAME_GLOBAL_RELATIVE_ALT,
                             (action.hover, 0.0, 0.0, NAN), lat, lon, alt, role="hover"))
    if action.toward is not None:
        items.append(MissionItem(CMD_DO_SET_ROI_NONE, FRAME_MISSION, role="roi_none"))
    return items


def sortie_items(sortie, spec: MissionSpec, autopilot: str = "px4",
                 obstacles: dict | None = None) -> list[MissionItem]:
    """Return the mission items of one sortie (see the module's docstring): home at its first
    waypoint, ``spec`` for the origin, altitude, cruise speed and acceptance radius.

    >>> from ltlplan.energy.keys import Action
    >>> from ltlplan.paths.waypoints import Waypoint
    >>> from ltlplan.workspace import Origin
    >>> from types import SimpleNamespace as S
    >>> wps = (Waypoint(0, 0, (), "prefix"), Waypoint(30, 0, (), "prefix"),
    ...        Waypoint(0, 0, (), "prefix"))
    >>> s = S(waypoints=wps, actions=((1, Action("p", "v", 10.0, 5, -30.0, 90.0)),))
    >>> spec = MissionSpec(Origin(47.4, 8.5, 488.0), 30.0, (0.0, 0.0), cruise_speed=4.0)
    >>> [i.command for i in sortie_items(s, spec)]
    [16, 22, 178, 16, 16, 115, 1000, 2000, 19, 16, 20]
    """
    obstacles = obstacles or {}
    origin, alt = spec.origin, spec.altitude
    wps = sortie.waypoints
    at = {}
    for k, action in sortie.actions:
        at.setdefault(k, []).append(action)
    coords = latlon_many([(w.x, w.y) for w in wps], origin)
    home_lat, home_lon = coords[0]
    items = [MissionItem(CMD_NAV_WAYPOINT, FRAME_GLOBAL, (0.0, 0.0, 0.0, 0.0),
                         home_lat, home_lon, origin.alt, role="home"),
             MissionItem(CMD_NAV_TAKEOFF, FRAME_GLOBAL_RELATIVE_ALT, (0.0, 0.0, 0.0, NAN),
                         home_lat, home_lon, alt, role="takeoff")]
    if spec.cruise_speed is not None:
        items.append(MissionItem(CMD_DO_CHANGE_SPEED, FRAME_MISSION,
                                 (SPEED_TYPE_GROUND, spec.cruise_speed, -1.0, 0.0),
                                 role="speed"))
    for k, (lat, lon) in enumerate(coords):
        acts = at.get(k, [])
        yaw = next((h for h in (_heading(a, (wps[k].x, wps[k].y), obstacles) for a in acts)
                    if h is not None), NAN)
        items.append(MissionItem(CMD_NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT,
                                 (0.0, spec.acceptance, 0.0, yaw), lat, lon, alt,
                                 role="waypoint", waypoint=k))
        for action in acts:
            items.extend(_action_items(action, (wps[k].x, wps[k].y), lat, lon, spec,
                                       autopilot, obstacles))
    if (wps[-1].x, wps[-1].y) == (wps[0].x, wps[0].y):
        items.append(MissionItem(CMD_NAV_RETURN_TO_LAUNCH, FRAME_MISSION, role="rtl"))
    else:
        lat, lon = coords[-1]
        items.append(MissionItem(CMD_NAV_LAND, FRAME_GLOBAL_RELATIVE_ALT, (0.0, 0.0, 0.0, NAN),
                                 lat, lon, 0.0, role="land"))
    return items


def sortie_mission_text(fmt: str, sortie, spec: MissionSpec, autopilot: str = "px4",
                        obstacles: dict | None = None) -> str:
    """Return one sortie's file in ``fmt`` (``qgc``: ``.plan``, ``wpl``: ``.waypoints``)."""
    items = sortie_items(sortie, spec, autopilot, obstacles)
    if fmt == "wpl":
        return wpl_text(items, spec)
    plan = json.loads(qgc_plan_text(items, spec))
    plan["mission"]["firmwareType"] = AUTOPILOTS[autopilot]
    return json.dumps(plan, indent=4) + "\n"


def sortie_kmz(sortie, spec: MissionSpec, obstacles: dict, drone=None) -> bytes:
    """Return one sortie as a DJI WPML KMZ: its waypoints, its actions where it performs
    them, finishing by going home when it lands where it took off, else by landing."""
    from ltlplan.export.wpml import KmzSortie, WaypointAction, kmz_sorties

    wps = sortie.waypoints
    actions: dict[int, list] = {}
    for k, action in sortie.actions:
        actions.setdefault(k, []).append(WaypointAction.of(action, tuple(obstacles.values())))
    home = (wps[-1].x, wps[-1].y) == (wps[0].x, wps[0].y)
    kmz = KmzSortie(tuple((w.x, w.y) for w in wps), actions, "rtl" if home else "land")
    return kmz_sorties([kmz], spec, drone)[0]


def _sortie_spec(ws, sortie, **options) -> MissionSpec:
    """The mission spec of one sortie: taking off (its ``home``) at its first waypoint."""
    home = (sortie.waypoints[0].x, sortie.waypoints[0].y)
    return MissionSpec(ws.origin, ws.altitude, home, cruise_speed=ws.vehicle.v_cruise,
                       obstacles=ws.obstacles, **options)


def write_sortie_missions(result, path: str | Path, fmt: str, stage: Staging,
                          autopilot: str = "px4", drone=None) -> tuple[list[Path], list[Path]]:
    """Stage one file per sortie of ``result`` for ``-o path`` (:func:`~ltlplan.export.
    sorties.sortie_paths`) in ``fmt`` (qgc, wpl, or kmz for ``drone``, a
    :class:`~ltlplan.export.wpml.DroneInfo`); return (the files, the stale siblings the
    caller removes once the stage is committed).

    As a single mission file is, the sorties are put where their 7-decimal coordinates put
    them and judged again (:func:`check_sorties`), and each file's text is read back by an
    independent parser (:func:`read_sortie`) into the same points, hovers and photos, and
    the sorties as read judged once more; a failure is an InputError naming the file, and
    nothing is written."""
    ws = result.workspace
    paths = sortie_paths(path, len(result.sortie_plan))
    sorties = snapped_sorties(result)
    check_sorties(result, sorties, paths[0], "rounded to 7 decimals")
    obstacles = {o.name: o for o in ws.obstacles}
    texts, read = [], []
    for sortie, out in zip(sorties, paths):
        spec = _sortie_spec(ws, sortie, acceptance=(
            min(DEFAULT_ACCEPTANCE, result.tube) if result.tube > 0 else DEFAULT_ACCEPTANCE))
        text = (sortie_kmz(sortie, spec, obstacles, drone) if fmt == "kmz"
                else sortie_mission_text(fmt, sortie, spec, autopilot, obstacles))
        read.append(_read_as_written(sortie, read_sortie(fmt, text, ws.origin), out))
        texts.append(text)
    check_sorties(result, read, paths[0], "read back")
    for out, text in zip(paths, texts):
        stage.text(out, text)
    return paths, stale_sortie_files(path, paths)


def snapped_sorties(result) -> list:
    """Return the sorties of ``result`` with every waypoint moved to where its written
    7-decimal coordinates put it (:func:`~ltlplan.export.geo.snapped`)."""
    from dataclasses import replace

    from ltlplan.export.geo import snapped

    out = []
    for s in result.sortie_plan:
        pts = snapped([(w.x, w.y) for w in s.waypoints], result.workspace.origin)
        out.append(replace(s, waypoints=tuple(replace(w, x=float(x), y=float(y))
                                              for w, (x, y) in zip(s.waypoints, pts))))
    return out


def _at_station(ws, point, resolution: float) -> bool:
    """Whether ``point`` is in a station region, or in the start's cell (a station too),
    give or take the centimetre of the written coordinates."""
    import shapely

    names = {s.region for s in ws.stations}
    p = shapely.Point(point)
    return (math.dist(point, ws.start[:2]) <= resolution * math.sqrt(0.5) + 0.02
            or any(r.shape.geometry.distance(p) <= 0.02 for r in ws.regions if r.name in names))


def check_sorties(result, sorties, path, what: str) -> None:
    """Raise InputError (``path: not written: what, cause``) unless the ``sorties`` verify
    as the plan did (:func:`~ltlplan.planning.inspection.verify_sorties`: the robust word,
    the clearance, the tube), and with a battery each one's energy recomputed from its legs
    and hovers by the power model is within the usable energy, from a station to one."""
    from ltlplan.interfaces import spot as spot_tool
    from ltlplan.planning.attempt import targets_of
    from ltlplan.planning.inspection import action_polarity, sortie_energy_wh, verify_sorties

    ws, v = result.workspace, result.verification
    polarity = action_polarity(ws, spot_tool.polarities(result.spec.formula))
    again = verify_sorties(ws, result.spec.formula, list(sorties), v.required,
                           targets_of(ws.obstacles, polarity), v.relaxed, v.tube, polarity)
    cause = None if again.ok else again.message()
    for s in sorties if ws.battery is not None else ():
        pts = [(w.x, w.y) for w in s.waypoints]
        need = sortie_energy_wh(ws, pts, sum(a.hover for _, a in s.actions))
        if cause is None and need > ws.battery.usable_wh + 1e-9:
            cause = (f"sortie {s.index} needs {need:.4f} Wh, more than the "
                     f"{ws.battery.usable_wh:.4f} Wh a sortie may use")
        res = result.grid["resolution"]
        if cause is None and not (_at_station(ws, pts[0], res) and _at_station(ws, pts[-1], res)):
            cause = f"sortie {s.index} does not fly from a station to a station"
    if cause is not None:
        raise InputError(f"{path}: not written: {what}, {cause}")


def read_sortie(fmt: str, text: str | bytes, origin) -> tuple[list, float, int]:
    """Return what one sortie's file says, read by a parser other than its writer (json
    for ``.plan``, pymavlink's ``mavwp`` for ``.waypoints``, zipfile and lxml for
    ``.kmz``): its waypoints in local metres, the seconds it hovers and its photos."""
    from ltlplan.export.reread import read_back

    points = list(read_back(text, fmt, origin, 10**9).waypoints)
    if fmt == "qgc":
        items = json.loads(text)["mission"]["items"]
        hover = sum(float(it["params"][0]) for it in items if it["command"] == CMD_NAV_LOITER_TIME)
        photos = sum(int(it["params"][2]) for it in items
                     if it["command"] == CMD_IMAGE_START_CAPTURE)
        return points, hover, photos
    if fmt == "wpl":
        return (points, *_wpl_counts(text))
    return (points, *_kmz_counts(text))


def _wpl_counts(text: str) -> tuple[float, int]:
    from ltlplan.export.reread import wpl_items

    items = wpl_items(text)
    return (sum(float(w.param1) for w in items if w.command == CMD_NAV_LOITER_TIME),
            sum(int(w.param3) for w in items if w.command == CMD_IMAGE_START_CAPTURE))


def _kmz_counts(data: bytes) -> tuple[float, int]:
    import io
    import zipfile

    from lxml import etree

    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        root = etree.fromstring(zf.read("wpmz/waylines.wpml"))
    hover = sum(float(e.text) for e in root.iter("{*}hoverTime"))
    photos = sum(1 for e in root.iter("{*}actionActuatorFunc") if e.text == "takePhoto")
    return hover, photos


def _read_as_written(sortie, back: tuple[list, float, int], path) -> object:
    """The sortie at the points its file reads back as; InputError when the file says
    other points (to 1 mm), hovers or photos than the sortie it was written from."""
    from dataclasses import replace

    points, hover, photos = back
    meant = [(w.x, w.y) for w in sortie.waypoints]
    want_hover = sum(a.hover for _, a in sortie.actions)
    want_photos = sum(a.photos for _, a in sortie.actions)
    if len(points) != len(meant) or any(math.dist(a, b) > 1e-3 for a, b in zip(points, meant)):
        raise InputError(f"{path}: not written: read back, its {len(points)} points are not "
                         f"the {len(meant)} written")
    if abs(hover - want_hover) > 1e-6 or photos != want_photos:
        raise InputError(f"{path}: not written: read back, it hovers {hover:g} s taking "
                         f"{photos} photos, not {want_hover:g} s and {want_photos}")
    return replace(sortie, waypoints=tuple(replace(w, x=float(p[0]), y=float(p[1]))
                                           for w, p in zip(sortie.waypoints, points)))


def sortie_waypoint_rows(result) -> list[dict]:
    """Return every sortie's waypoints as rows ``{sortie, x, y, labels, phase, action}``: the
    one-file formats' view of an inspection (a ``sortie`` field on each row)."""
    rows = []
    for sortie in result.sortie_plan:
        at = {k: a.name for k, a in sortie.actions}
        rows.extend({"sortie": sortie.index, **w.to_dict(), "action": at.get(k)}
                    for k, w in enumerate(sortie.waypoints))
    return rows


def sortie_waypoints_text(result, fmt: str) -> str:
    """Return :func:`sortie_waypoint_rows` as CSV (``sortie,x,y,labels,phase,action``,
    labels joined by ``;``) or JSON (``fmt`` ``csv`` or ``json``)."""
    import csv
    import io

    from ltlplan.export.files import dumps

    rows = sortie_waypoint_rows(result)
    if fmt == "json":
        return dumps(rows) + "\n"
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(["sortie", "x", "y", "labels", "phase", "action"])
    for r in rows:
        out.writerow([r["sortie"], repr(float(r["x"])), repr(float(r["y"])),
                      ";".join(r["labels"]), r["phase"], r["action"] or ""])
    return buf.getvalue()




def sortie_map_text(result, fmt: str) -> str:
    """Return an inspection's sorties as one GeoJSON (``fmt`` ``geojson``) or KML (``kml``)
    file: each sortie's features as :func:`~ltlplan.export.mission.geojson_text` and
    :func:`~ltlplan.export.mission.kml_text` write a flight's (its take-off point as
    ``home``), each carrying a ``sortie`` field (a property; KML: ExtendedData, the sortie's
    placemarks in a Folder of their own)."""
    import xml.etree.ElementTree as ET

    from ltlplan.export.mission import geojson_text, kml_text, require_origin

    ws = result.workspace
    require_origin(_sortie_spec(ws, result.sortie_plan[0]), fmt)
    texts = [(s.index, (geojson_text if fmt == "geojson" else kml_text)(
        list(s.waypoints), _sortie_spec(ws, s))) for s in result.sortie_plan]
    if fmt == "geojson":
        features = []
        for index, text in texts:
            for f in json.loads(text)["features"]:
                f["properties"]["sortie"] = index
                features.append(f)
        return json.dumps({"type": "FeatureCollection", "features": features}, indent=2) + "\n"
    ns = "http://www.opengis.net/kml/2.2"
    ET.register_namespace("", ns)
    root = ET.Element(f"{{{ns}}}kml")
    doc = ET.SubElement(root, f"{{{ns}}}Document")
    ET.SubElement(doc, f"{{{ns}}}name").text = f"{ws.name or 'ltlplan'}: sorties"
    for index, text in texts:
        folder = ET.SubElement(doc, f"{{{ns}}}Folder")
        ET.SubElement(folder, f"{{{ns}}}name").text = f"sortie {index}"
        for pm in ET.fromstring(text).iter(f"{{{ns}}}Placemark"):
            data = pm.find(f"{{{ns}}}ExtendedData")
            if data is None:
                data = ET.SubElement(pm, f"{{{ns}}}ExtendedData")
            field = ET.SubElement(data, f"{{{ns}}}Data", name="sortie")
            ET.SubElement(field, f"{{{ns}}}value").text = str(index)
            folder.append(pm)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"

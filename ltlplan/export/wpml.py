"""DJI WPML missions: a KMZ holding ``wpmz/template.kml`` and ``wpmz/waylines.wpml``.

DJI's enterprise drones (M300/M350 RTK, M30, Mavic 3E, ...) fly waypoint missions written in
the Waypoint Markup Language, a KML extension in the namespace ``http://www.dji.com/wpmz/1.0.2``
(the reference: https://developer.dji.com/doc/cloud-api-tutorial/en/api-reference/dji-wpml/
overview.html, its pages ``template-kml``, ``waylines-wpml`` and ``common-element``). The
KMZ is a ZIP archive; ``template.kml`` is what DJI Pilot 2 and FlightHub 2 edit,
``waylines.wpml`` what the aircraft executes. Both are written, from the same points and
actions, with every element the reference marks required:

* ``wpml:missionConfig``: ``flyToWaylineMode`` ``safely`` (climb over the take-off point,
  then fly level to the first waypoint), ``finishAction`` from the plan's ending (``rtl``
  goHome after the verified way home, ``land`` autoLand, ``loiter`` noAction: the aircraft
  hovers where it stops), ``exitOnRCLost`` executeLostAction with ``executeRCLostAction``
  goBack, ``takeOffSecurityHeight`` and ``globalRTHHeight`` the flight altitude,
  ``globalTransitionalSpeed`` the cruise speed, ``droneInfo`` and ``payloadInfo`` the
  profile's enums (:class:`DroneInfo`; ``--drone``).
* one wayline (``Folder``, template and wayline id 0), heights relative to the take-off
  point (``executeHeightMode`` / ``heightMode`` ``relativeToStartPoint``), each waypoint
  at the mission altitude, turn mode ``toPointAndStopWithDiscontinuityCurvature``: the
  aircraft flies straight legs and stops on each point, so it flies the verified polyline
  and cuts no corner; heading ``followWayline`` between points.
* at a waypoint where an action is performed, one ``wpml:actionGroup`` triggered on
  ``reachPoint``: ``rotateYaw`` to the action's heading (degrees from true north, or the
  bearing to its point of interest), ``gimbalRotate`` to its pitch (absolute, north based),
  then ``hover`` and ``takePhoto`` in turn, the photos evenly spaced over the hover (each
  after a slice ``hover / photos``, so the first waits for the yaw and the gimbal).

A suffix flown ``laps`` times is unrolled (WPML has no jump). Latitudes and longitudes are
written with the 7 decimals of :mod:`ltlplan.export.geo`, heights in metres above take-off.
"""

from __future__ import annotations

import io
import math
import time
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from lxml import etree

from ltlplan.exceptions import InputError
from ltlplan.export.geo import LATLON_DECIMALS, latlon_many
from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.waypoints import Waypoint, has_z

if TYPE_CHECKING:
    from ltlplan.export.mission import MissionSpec
    from ltlplan.planning.ending import Ending

__all__ = ["DroneInfo", "KmzSortie", "WaypointAction", "kmz_bytes", "kmz_sorties",
           "place_actions", "sortie_of"]

KML_NS = "http://www.opengis.net/kml/2.2"
WPML_NS = "http://www.dji.com/wpmz/1.0.2"
TEMPLATE = "wpmz/template.kml"
WAYLINES = "wpmz/waylines.wpml"
#: finishAction by the plan's ending kind
FINISH = {"rtl": "goHome", "land": "autoLand", "loiter": "noAction"}
#: takeOffSecurityHeight's range with a remote controller (the reference, metres)
TAKEOFF_HEIGHT = (1.2, 1500.0)
#: globalTransitionalSpeed's range (the reference, m/s)
TRANSITIONAL_SPEED = (0.0, 15.0)
#: the speed written when the mission sets none (m/s)
DEFAULT_SPEED = 5.0
TURN_MODE = "toPointAndStopWithDiscontinuityCurvature"


@dataclass(frozen=True)
class DroneInfo:
    """The WPML enums of a drone and its payload (``droneInfo``, ``payloadInfo``), the lens
    its photos are stored from (``imageFormat``) and its top speed (``autoFlightSpeed`` is
    at most this). The default is an M30 with its own camera (enums 67/0 and 52).

    >>> DroneInfo.from_profile({"drone_enum": 60, "payload_enum": 43}).drone_sub_enum
    0
    """

    drone_enum: int = 67
    drone_sub_enum: int = 0
    payload_enum: int = 52
    payload_position: int = 0
    image_format: str = "wide"
    v_max: float | None = None

    @classmethod
    def from_profile(cls, wpml: Mapping | None, v_max: float | None = None) -> DroneInfo:
        """Return the enums of a profile's ``wpml`` block (None: the default drone)."""
        if not wpml:
            return cls(v_max=v_max)
        keys = ("drone_enum", "drone_sub_enum", "payload_enum", "payload_position")
        ints = {k: int(wpml[k]) for k in keys if k in wpml}
        fmt = str(wpml.get("image_format", cls.image_format))
        return cls(**ints, image_format=fmt, v_max=v_max)


@dataclass(frozen=True)
class WaypointAction:
    """What the aircraft does on reaching a waypoint: hover ``hover`` seconds taking
    ``photos`` photos, the gimbal at ``gimbal_pitch`` degrees (-90 straight down; None: as
    it is), the nose at ``heading`` degrees clockwise from true north, or toward the local
    point ``toward`` (x east, y north; None for both: as it flies); ``at`` is the region
    it is performed in."""

    name: str
    hover: float = 0.0
    photos: int = 0
    gimbal_pitch: float | None = None
    heading: float | None = None
    toward: tuple[float, float] | None = None
    at: str | None = None

    @classmethod
    def of(cls, action, obstacles=()) -> WaypointAction:
        """Return the action of a workspace ``actions:`` item (a mapping, or an object with
        those attributes): ``heading`` a number or ``{toward: OBSTACLE}``, the obstacle
        looked up by name in ``obstacles`` (its centre is the point of interest)."""
        def get(key, default=None):
            if isinstance(action, Mapping):
                return action.get(key, default)
            return getattr(action, key, default)

        heading, toward = get("heading"), None
        target = heading.get("toward") if isinstance(heading, Mapping) else None
        if target is None and heading is not None and not isinstance(heading, (int, float)):
            target = getattr(heading, "toward", None)
        if target is not None:
            found = {o.name: o for o in obstacles}.get(str(target))
            if found is None:
                raise InputError(f"actions: {get('name')}: heading.toward: no obstacle named "
                                 f"{target!r}")
            toward, heading = tuple(float(v) for v in found.center), None
        pitch, at = get("gimbal_pitch"), get("at")
        return cls(str(get("name")), float(get("hover", 0.0) or 0.0),
                   int(get("photos", 0) or 0), None if pitch is None else float(pitch),
                   None if heading is None else float(heading), toward,
                   None if at is None else str(getattr(at, "name", at)))


@dataclass(frozen=True)
class KmzSortie:
    """One flight from take-off to its finish: the points (local metres) in flying order,
    the actions performed at each (by index into ``points``), and the ``finish`` (an
    ending kind of :data:`FINISH`)."""

    points: tuple[tuple[float, float], ...]
    actions: Mapping[int, Sequence[WaypointAction]] = field(default_factory=dict)
    finish: str = "rtl"
    #: each point's height above take-off (a 3-D plan's); empty: the mission altitude
    heights: tuple[float, ...] = ()


def place_actions(waypoints: Sequence[Waypoint], actions: Sequence[WaypointAction]
                  ) -> dict[int, list[WaypointAction]]:
    """Return the actions performed at each waypoint (by index): each action at the first
    waypoint whose labels hold its name (its AP holds while it is performed), else at the
    first waypoint inside its region ``at``; an action found at neither is left out.

    >>> wps = [Waypoint(0, 0, (), "prefix"), Waypoint(5, 0, ("photo_t1", "v1"), "suffix")]
    >>> sorted(place_actions(wps, [WaypointAction("photo_t1", hover=5)]))
    [1]
    >>> sorted(place_actions(wps, [WaypointAction("photo_t2", at="v1")]))
    [1]
    """
    out: dict[int, list[WaypointAction]] = {}
    for act in actions:
        hits = [k for k, w in enumerate(waypoints) if act.name in w.labels]
        hits = hits or [k for k, w in enumerate(waypoints) if act.at and act.at in w.labels]
        if hits:
            out.setdefault(hits[0], []).append(act)
    return out


def sortie_of(waypoints: Sequence[Waypoint], spec: MissionSpec, ending: Ending | None = None,
              actions: Mapping[int, Sequence[WaypointAction]] | None = None) -> KmzSortie:
    """Return the one sortie of a plan: the waypoints in flying order (the suffix unrolled
    ``spec.laps`` times, as the ``.plan``'s DO_JUMP flies it), then the ending's way home;
    each visit of a waypoint performs its ``actions``; consecutive repeats are merged."""
    from ltlplan.export.mission import altitude_of

    if not waypoints:
        raise ValueError("a mission needs at least one waypoint")
    path = LassoPath.of(waypoints)
    order = path.order(spec.laps, close=False)
    kind = spec.end if ending is None else ending.kind
    home = ending.path.home if ending is not None and kind == "rtl" else ()
    actions = actions or {}
    points: list[tuple[float, float]] = []
    heights: list[float] = []
    acts: dict[int, list[WaypointAction]] = {}
    for k in order:
        p = (float(waypoints[k].x), float(waypoints[k].y))
        z = altitude_of(waypoints[k], spec)
        if not points or points[-1] != p or heights[-1] != z:
            points.append(p)
            heights.append(z)
        acts.setdefault(len(points) - 1, []).extend(actions.get(k, ()))
    way_z = tuple(getattr(ending, "heights", ()) or ()) if home else ()
    for i, p in enumerate(home):
        z = float(way_z[i]) if i < len(way_z) else heights[-1]
        if points[-1] != tuple(p) or heights[-1] != z:
            points.append((float(p[0]), float(p[1])))
            heights.append(z)
    own = has_z(waypoints)  # a 3-D plan: each point at its own height
    return KmzSortie(tuple(points), {k: v for k, v in acts.items() if v}, kind,
                     tuple(heights) if own else ())


# ================================================================ XML


def _w(tag: str) -> str:
    return f"{{{WPML_NS}}}{tag}"


def _sub(parent, tag: str, text=None, ns: str = WPML_NS):
    el = etree.SubElement(parent, f"{{{ns}}}{tag}")
    if text is not None:
        el.text = _text(text)
    return el


def _text(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(round(value, 9)) if not value.is_integer() else str(int(value))
    return str(value)


def _fields(parent, items: Sequence[tuple[str, object]]) -> None:
    for tag, value in items:
        _sub(parent, tag, value)


@dataclass(frozen=True)
class _Mission:
    """What both files share: the flight altitude, speed, finish and drone."""

    altitude: float
    speed: float
    finish: str
    drone: DroneInfo


def _mission_config(doc, m: _Mission) -> None:
    cfg = _sub(doc, "missionConfig")
    lo, hi = TAKEOFF_HEIGHT
    _fields(cfg, [
        ("flyToWaylineMode", "safely"), ("finishAction", FINISH[m.finish]),
        ("exitOnRCLost", "executeLostAction"), ("executeRCLostAction", "goBack"),
        ("takeOffSecurityHeight", float(min(max(m.altitude, lo), hi))),
        ("globalTransitionalSpeed", float(min(m.speed, TRANSITIONAL_SPEED[1]))),
        ("globalRTHHeight", float(m.altitude)),
    ])
    drone = _sub(cfg, "droneInfo")
    _fields(drone, [("droneEnumValue", m.drone.drone_enum),
                    ("droneSubEnumValue", m.drone.drone_sub_enum)])
    payload = _sub(cfg, "payloadInfo")
    _fields(payload, [("payloadEnumValue", m.drone.payload_enum),
                      ("payloadPositionIndex", m.drone.payload_position)])


def _bearing(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Degrees clockwise from north of the way from local point ``a`` to ``b``.

    >>> _bearing((0, 0), (1, 0)), _bearing((0, 0), (0, -1))
    (90.0, 180.0)
    """
    return math.degrees(math.atan2(b[0] - a[0], b[1] - a[1])) % 360.0


def _signed(deg: float) -> float:
    """An angle in [-180, 180), as ``aircraftHeading`` takes it.

    >>> _signed(270.0), _signed(90.0)
    (-90.0, 90.0)
    """
    return (deg + 180.0) % 360.0 - 180.0


def _heading(act: WaypointAction, at: tuple[float, float]) -> float | None:
    if act.toward is not None:
        return _bearing(at, act.toward)
    return None if act.heading is None else float(act.heading) % 360.0


def _action(group, ident: int, func: str, params: Sequence[tuple[str, object]]) -> None:
    el = _sub(group, "action")
    _fields(el, [("actionId", ident), ("actionActuatorFunc", func)])
    _fields(_sub(el, "actionActuatorFuncParam"), params)


def _steps(act: WaypointAction, at, facing: float, drone: DroneInfo) -> list[tuple[str, list]]:
    """Return (actuator function, params) of one action, in order; ``facing`` is the
    heading the aircraft arrives with (to turn the short way)."""
    pos = ("payloadPositionIndex", drone.payload_position)
    steps: list[tuple[str, list]] = []
    heading = _heading(act, at)
    if heading is not None:
        turn = _signed(heading - facing)
        steps.append(("rotateYaw", [("aircraftHeading", _signed(heading)),
                                    ("aircraftPathMode",
                                     "clockwise" if turn >= 0 else "counterClockwise")]))
    if act.gimbal_pitch is not None:
        steps.append(("gimbalRotate", [
            ("gimbalHeadingYawBase", "north"), ("gimbalRotateMode", "absoluteAngle"),
            ("gimbalPitchRotateEnable", 1), ("gimbalPitchRotateAngle", float(act.gimbal_pitch)),
            ("gimbalRollRotateEnable", 0), ("gimbalRollRotateAngle", 0),
            ("gimbalYawRotateEnable", 0), ("gimbalYawRotateAngle", 0),
            ("gimbalRotateTimeEnable", 0), ("gimbalRotateTime", 0), pos]))
    slices = max(act.photos, 1)
    for k in range(slices):
        if act.hover > 0:
            steps.append(("hover", [("hoverTime", float(act.hover) / slices)]))
        if k < act.photos:
            steps.append(("takePhoto", [pos, ("fileSuffix", f"{act.name}_{k + 1}"),
                                        ("useGlobalPayloadLensIndex", 1)]))
    return steps


def _action_group(pm, group_id: int, index: int, acts, at, facing, drone) -> bool:
    steps = [s for act in acts for s in _steps(act, at, facing, drone)]
    if not steps:
        return False
    group = _sub(pm, "actionGroup")
    _fields(group, [("actionGroupId", group_id), ("actionGroupStartIndex", index),
                    ("actionGroupEndIndex", index), ("actionGroupMode", "sequence")])
    _sub(_sub(group, "actionTrigger"), "actionTriggerType", "reachPoint")
    for k, (func, params) in enumerate(steps):
        _action(group, k, func, params)
    return True


def _facings(points: Sequence[tuple[float, float]]) -> list[float]:
    """The heading the aircraft arrives at each point with (following the wayline)."""
    out, last = [], 0.0
    for k, p in enumerate(points):
        if k > 0:
            last = _bearing(points[k - 1], p)
        out.append(last)
    return out


def _placemarks(folder, sortie: KmzSortie, coords, m: _Mission, executable: bool) -> None:
    """One Placemark per point: its coordinates, index and height, and its action group."""
    facings = _facings(sortie.points)
    group_id = 0
    for k, (lat, lon) in enumerate(coords):
        height = float(sortie.heights[k]) if sortie.heights else float(m.altitude)
        pm = _sub(folder, "Placemark", ns=KML_NS)
        point = _sub(pm, "Point", ns=KML_NS)
        _sub(point, "coordinates", f"{lon:.{LATLON_DECIMALS}f},{lat:.{LATLON_DECIMALS}f}",
             ns=KML_NS)
        _sub(pm, "index", k)
        if executable:
            _fields(pm, [("executeHeight", height), ("waypointSpeed", m.speed)])
            heading = _sub(pm, "waypointHeadingParam")
            _fields(heading, [("waypointHeadingMode", "followWayline"),
                              ("waypointHeadingPathMode", "followBadArc")])
            turn = _sub(pm, "waypointTurnParam")
            _fields(turn, [("waypointTurnMode", TURN_MODE), ("waypointTurnDampingDist", 0)])
        else:
            _fields(pm, [("useGlobalHeight", 0 if sortie.heights else 1),
                         ("ellipsoidHeight", height), ("height", height), ("useGlobalSpeed", 1),
                         ("useGlobalHeadingParam", 1), ("useGlobalTurnParam", 1)])
        acts = sortie.actions.get(k, ())
        if _action_group(pm, group_id, k, acts, sortie.points[k], facings[k], m.drone):
            group_id += 1


def _root():
    root = etree.Element(f"{{{KML_NS}}}kml", nsmap={None: KML_NS, "wpml": WPML_NS})
    return root, _sub(root, "Document", ns=KML_NS)


def _waylines(sortie: KmzSortie, coords, m: _Mission) -> bytes:
    root, doc = _root()
    _mission_config(doc, m)
    folder = _sub(doc, "Folder", ns=KML_NS)
    _fields(folder, [("templateId", 0), ("executeHeightMode", "relativeToStartPoint"),
                     ("waylineId", 0), ("autoFlightSpeed", m.speed)])
    _placemarks(folder, sortie, coords, m, executable=True)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _template(sortie: KmzSortie, coords, m: _Mission, created_ms: int) -> bytes:
    root, doc = _root()
    _fields(doc, [("author", "ltlplan"), ("createTime", created_ms),
                  ("updateTime", created_ms)])
    _mission_config(doc, m)
    folder = _sub(doc, "Folder", ns=KML_NS)
    _fields(folder, [("templateType", "waypoint"), ("templateId", 0)])
    system = _sub(folder, "waylineCoordinateSysParam")
    _fields(system, [("coordinateMode", "WGS84"), ("heightMode", "relativeToStartPoint"),
                     ("positioningType", "GPS")])
    _fields(folder, [("autoFlightSpeed", m.speed), ("globalHeight", float(m.altitude)),
                     ("gimbalPitchMode", "manual")])
    heading = _sub(folder, "globalWaypointHeadingParam")
    _fields(heading, [("waypointHeadingMode", "followWayline"),
                      ("waypointHeadingPathMode", "followBadArc")])
    _fields(folder, [("globalWaypointTurnMode", TURN_MODE)])
    payload = _sub(folder, "payloadParam")
    _fields(payload, [("payloadPositionIndex", m.drone.payload_position),
                      ("imageFormat", m.drone.image_format)])
    _placemarks(folder, sortie, coords, m, executable=False)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _speed(spec: MissionSpec, drone: DroneInfo) -> float:
    speed = DEFAULT_SPEED if spec.cruise_speed is None else float(spec.cruise_speed)
    if drone.v_max is not None and speed > drone.v_max:
        raise InputError(f"vehicle.v_cruise: {speed:g} m/s is above the drone's top speed "
                         f"{drone.v_max:g} m/s (autoFlightSpeed)")
    return speed


def _zip(members: Sequence[tuple[str, bytes]], stamp: float) -> bytes:
    buf = io.BytesIO()
    when = time.gmtime(max(stamp, 315532800))[:6]  # ZIP dates start in 1980
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members:
            info = zipfile.ZipInfo(name, date_time=when)
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, data)
    return buf.getvalue()


def kmz_sorties(sorties: Sequence[KmzSortie], spec: MissionSpec,
                drone: DroneInfo | None = None, stamp: float | None = None) -> list[bytes]:
    """Return one KMZ (bytes) per sortie: the points at ``spec.altitude`` above take-off,
    converted with the workspace origin, at ``spec.cruise_speed``; ``drone`` the enums
    written (default :class:`DroneInfo`); ``stamp`` the creation time (Unix seconds,
    default now)."""
    from ltlplan.export.mission import require_origin

    origin = require_origin(spec, "kmz")
    drone = drone or DroneInfo()
    speed = _speed(spec, drone)
    stamp = time.time() if stamp is None else float(stamp)
    out = []
    for sortie in sorties:
        if sortie.finish not in FINISH:
            raise ValueError(f"finish must be one of {', '.join(FINISH)}, got {sortie.finish!r}")
        m = _Mission(spec.altitude, speed, sortie.finish, drone)
        coords = latlon_many(sortie.points, origin)
        out.append(_zip([(TEMPLATE, _template(sortie, coords, m, int(stamp * 1000))),
                         (WAYLINES, _waylines(sortie, coords, m))], stamp))
    return out


def kmz_bytes(waypoints: Sequence[Waypoint], spec: MissionSpec, ending: Ending | None = None,
              actions: Mapping[int, Sequence[WaypointAction]] | None = None,
              drone: DroneInfo | None = None, stamp: float | None = None) -> bytes:
    """Return the KMZ of a plan flown as one sortie (:func:`sortie_of`, :func:`kmz_sorties`).

    >>> import zipfile, io
    >>> from ltlplan.export.mission import MissionSpec
    >>> from ltlplan.workspace import Origin
    >>> spec = MissionSpec(Origin(47.397742, 8.545594, 488.0), 30.0, (0.0, 0.0), cruise_speed=4)
    >>> data = kmz_bytes([Waypoint(50.0, 0.0, ("a",), "prefix")], spec, stamp=0)
    >>> sorted(zipfile.ZipFile(io.BytesIO(data)).namelist())
    ['wpmz/template.kml', 'wpmz/waylines.wpml']
    """
    return kmz_sorties([sortie_of(waypoints, spec, ending, actions)], spec, drone, stamp)[0]

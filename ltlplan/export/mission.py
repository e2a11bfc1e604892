"""Mission files for autopilots and maps: QGroundControl ``.plan``, ``QGC WPL 110``, GeoJSON, KML.

A plan's waypoints (local metres, x east, y north) become a MAVLink mission::

    seq 0   home                 NAV_WAYPOINT, frame GLOBAL (altitude AMSL)
    seq 1   take off             NAV_TAKEOFF to ``altitude`` above home
    seq 2   DO_CHANGE_SPEED to the cruise speed (ground speed)
    seq 3.. one NAV_WAYPOINT per waypoint, ``altitude`` above home (frame GLOBAL_RELATIVE_ALT),
            param2 its acceptance radius (``MissionSpec.acceptances``: at most the goal's
            depth less the position error, :mod:`ltlplan.planning.acceptance`)
            DO_JUMP back to the first suffix waypoint (a recurrent suffix, ``laps`` >= 2)
            the way home, as NAV_WAYPOINTs (``rtl``)
    last    the ending: RETURN_TO_LAUNCH, LAND at the last waypoint, or LOITER_UNLIM there

**DO_JUMP repeat count.** ``param1`` is the target's sequence number (home = 0, as in
ArduPilot's mission and QGroundControl's ``doJumpId``), ``param2`` the number of *jumps*:
PX4 (``do_jump_current_count < do_jump_repeat_count``) and ArduPilot
(``jump_times_run < num_times``) both jump ``param2`` times, so the looped items are flown
``param2 + 1`` times. ltlplan wants the suffix flown ``laps`` times in all and writes
``param2 = laps - 1``; with ``laps = 1`` no DO_JUMP is written.

**The ending** (its kind and the way home) is planned and judged by
:func:`ltlplan.planning.ending.plan_ending`; this module writes it. The ``.plan``'s geofence
holds every obstacle as an exclusion circle or polygon (:func:`geofence`).

Altitudes: the home row and ``plannedHomePosition`` carry the origin's altitude (AMSL); every
other item is relative to home (MAV_FRAME_GLOBAL_RELATIVE_ALT). GeoJSON and KML carry AMSL
(origin ``alt`` + ``altitude``). A 3-D plan's waypoints carry their own ``z`` (metres above
the ground, which is flat at home's altitude: above home): each is written at it (AMSL =
origin ``alt`` + z in GeoJSON and KML), the take-off climbs to ``altitude`` (the start's z),
and the way home and a loiter stay at the last waypoint's z.

Uploading through MAVSDK rather than QGroundControl: QGC renumbers for PX4 (which keeps no
home item) and lowers DO_JUMP's param1 by one. MAVSDK's ``.plan`` import drops home for PX4
but keeps param1, so the loop would restart one item late (right for ArduPilot, where MAVSDK
inserts ``plannedHomePosition`` as seq 0). MAVSDK's WPL import keeps the home row as item 0
for PX4 (a waypoint on the ground) and inserts a second copy of it for ArduPilot (DO_JUMP
then lands one item early). For MAVSDK, use the ``.plan`` with ArduPilot; for PX4, use QGC.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from ltlplan.exceptions import InputError
from ltlplan.export.files import dumps
from ltlplan.export.geo import LATLON_DECIMALS, latlon, latlon_many
from ltlplan.geometry import Obstacle
from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.waypoints import Waypoint, has_z
from ltlplan.workspace import Origin

if TYPE_CHECKING:
    from ltlplan.planning.ending import Ending

ENDINGS = ("rtl", "land", "loiter")  # what a file writes (``auto`` picks one of them)
MAX_LAPS = 1000

# MAV_FRAME
FRAME_GLOBAL = 0
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
# MAV_CMD
CMD_NAV_WAYPOINT = 16
CMD_NAV_LOITER_UNLIM = 17
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_DO_JUMP = 177
CMD_DO_CHANGE_SPEED = 178
SPEED_TYPE_GROUND = 1.0  # DO_CHANGE_SPEED param1: 0 airspeed, 1 ground speed
# .plan header values
QGC_FIRMWARE_TYPE = 12  # MAV_AUTOPILOT_PX4; QGC uses it only for its offline editing settings
QGC_VEHICLE_TYPE = 2  # MAV_TYPE_QUADROTOR
GROUND_STATION = "ltlplan"

KML_NS = "http://www.opengis.net/kml/2.2"

NAN = float("nan")
_NO_YAW = (0.0, 0.0, 0.0, NAN)  # hold 0 s, default radii, yaw NaN = keep the heading mode
#: Polygon edges per quarter circle of a line's geofence band.
FENCE_QUAD_SEGS = 4
#: The acceptance radius written when the mission does not say (autopilots' floor, metres).
DEFAULT_ACCEPTANCE = 0.5


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item (MISSION_ITEM_INT) in degrees and metres.

    ``params`` are param1..param4 (NaN = unset; written as JSON ``null`` in ``.plan``);
    ``lat``, ``lon``, ``alt`` are x, y, z (0 for items without a position, frame MISSION).
    ``role`` (home, takeoff, speed, waypoint, jump, return, rtl, land, loiter) and
    ``waypoint`` (the index in the plan's waypoints, for role waypoint) describe the item and
    are not written.
    """

    command: int
    frame: int
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    lat: float = 0.0
    lon: float = 0.0
    alt: float = 0.0
    autocontinue: bool = True
    role: str = ""
    waypoint: int | None = None


@dataclass(frozen=True)
class MissionSpec:
    """What a mission file needs beyond the waypoints.

    ``origin`` ties the local frame to the Earth (None when the workspace has none: the
    geographic formats then refuse); ``altitude`` is the flight altitude above home in
    metres; ``home_xy`` the start position (local metres); the recurrent suffix is flown
    ``laps`` times; ``end`` is ``rtl``, ``land`` or ``loiter``; ``cruise_speed`` (m/s) is
    set by a DO_CHANGE_SPEED after take-off (None: no such item); ``acceptance`` is each
    waypoint's acceptance radius (m) unless ``acceptances`` gives one per waypoint then per
    way home point (:func:`ltlplan.planning.acceptance.flown_mission`); ``obstacles`` go into the ``.plan``'s geofence with
    the radius in force (their physical one when ``relaxed``). Bad values are an
    :class:`InputError` naming the key.

    >>> MissionSpec(Origin(47.4, 8.5, 488.0), altitude=30, home_xy=(0, 0)).end
    'rtl'
    """

    origin: Origin | None
    altitude: float
    home_xy: tuple[float, float]
    laps: int = 1
    end: str = "rtl"
    cruise_speed: float | None = None
    acceptance: float = DEFAULT_ACCEPTANCE
    obstacles: tuple[Obstacle, ...] = ()
    relaxed: bool = False
    acceptances: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        alt = self.altitude
        if isinstance(alt, bool) or not isinstance(alt, (int, float)) or not (
            math.isfinite(alt) and alt > 0
        ):
            raise InputError(
                f"altitude: must be a finite number of metres above home > 0, got {alt!r}"
            )
        laps = self.laps
        if isinstance(laps, bool) or not isinstance(laps, int) or not 1 <= laps <= MAX_LAPS:
            raise InputError(f"laps: must be a whole number from 1 to {MAX_LAPS}, got {laps!r}")
        if self.end not in ENDINGS:
            raise InputError(f"end: must be one of {', '.join(ENDINGS)}, got {self.end!r}")
        if len(self.home_xy) != 2:
            raise ValueError(f"home_xy must be (x, y), got {self.home_xy!r}")
        hx, hy = (float(v) for v in self.home_xy)
        if not (math.isfinite(hx) and math.isfinite(hy)):
            raise ValueError(f"home_xy must be finite, got {self.home_xy!r}")
        object.__setattr__(self, "altitude", float(alt))
        object.__setattr__(self, "home_xy", (hx, hy))
        if self.origin is not None and not isinstance(self.origin, Origin):
            raise TypeError(f"origin must be an Origin or None, got {type(self.origin).__name__}")
        for key in ("cruise_speed", "acceptance"):
            value = getattr(self, key)
            if value is None and key == "cruise_speed":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and value > 0
            ):
                raise InputError(f"{key}: must be a finite number > 0, got {value!r}")
            object.__setattr__(self, key, float(value))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        radii = tuple(float(r) for r in self.acceptances)
        if not all(math.isfinite(r) and r > 0 for r in radii):
            raise InputError(f"acceptances: must be finite numbers > 0, got {radii!r}")
        object.__setattr__(self, "acceptances", radii)

    def radius(self, k: int) -> float:
        """The acceptance radius of item ``k`` (waypoints, then way home points)."""
        return self.acceptances[k] if k < len(self.acceptances) else self.acceptance


def require_origin(spec: MissionSpec | None, fmt: str | None, source: str = "") -> Origin:
    """Return the mission's origin; without one, an InputError naming ``source``."""
    if spec is None or spec.origin is None:
        where = f"{source}: " if source else ""
        what = f"the '{fmt}' format needs" if fmt else "mission files need"
        raise InputError(
            f"{where}origin: {what} `origin: {{lat, lon, alt}}` in the workspace"
        )
    return spec.origin


def altitude_of(w: Waypoint, spec: MissionSpec) -> float:
    """The height above home a waypoint is written at: its own ``z`` (a 3-D plan's), else
    the mission's ``altitude``.

    >>> spec = MissionSpec(None, 30.0, (0.0, 0.0))
    >>> altitude_of(Waypoint(0, 0, (), "prefix"), spec), altitude_of(
    ...     Waypoint(0, 0, (), "prefix", z=12.5), spec)
    (30.0, 12.5)
    """
    z = getattr(w, "z", None)
    return spec.altitude if z is None else float(z)


def _path(waypoints: Sequence[Waypoint]) -> LassoPath:
    if not waypoints:
        raise ValueError("a mission needs at least one waypoint")
    return LassoPath.of(waypoints)


def mission_items(
    waypoints: Sequence[Waypoint],
    spec: MissionSpec,
    ending: Ending | None = None,
) -> list[MissionItem]:
    """Return the mission's items; ``items[i]`` has sequence number ``i``.

    ``items[0]`` is home (the start position, AMSL), then the take-off, a DO_CHANGE_SPEED to
    ``spec.cruise_speed`` (when set), one NAV_WAYPOINT per waypoint (param2 = its acceptance
    radius, :meth:`MissionSpec.radius`), a DO_JUMP over a recurrent suffix (``laps`` >= 2 and more
    than one distinct suffix point; ``param1`` = the first suffix item's seq,
    ``param2 = laps - 1`` jumps), and the ending: ``ending`` (from
    :func:`ltlplan.planning.ending.plan_ending`: its kind, and for ``rtl`` the way home
    flown as waypoints before the RTL item), else ``spec.end`` as it is.

    >>> o = Origin(47.397742, 8.545594, 488.0)
    >>> wps = [Waypoint(0.0, 0.0, (), "prefix"), Waypoint(50.0, 0.0, ("goal",), "suffix")]
    >>> [i.role for i in mission_items(wps, MissionSpec(o, 30.0, (0.0, 0.0), cruise_speed=4))]
    ['home', 'takeoff', 'speed', 'waypoint', 'waypoint', 'rtl']
    """
    origin = require_origin(spec, None)
    path = _path(waypoints)
    kind = spec.end if ending is None else ending.kind
    way = ending.path.home if ending is not None else ()

    alt = spec.altitude
    last_alt = altitude_of(waypoints[-1], spec)

    def at(k: int) -> tuple[float, float, float, float]:
        return (0.0, spec.radius(k), 0.0, NAN)  # no hold, its acceptance radius, no yaw
    home_lat, home_lon = latlon(*spec.home_xy, origin)
    coords = latlon_many([(w.x, w.y) for w in waypoints] + list(way), origin)
    items = [
        MissionItem(CMD_NAV_WAYPOINT, FRAME_GLOBAL, (0.0, 0.0, 0.0, 0.0),
                    home_lat, home_lon, origin.alt, role="home"),
        MissionItem(CMD_NAV_TAKEOFF, FRAME_GLOBAL_RELATIVE_ALT, _NO_YAW,
                    home_lat, home_lon, alt, role="takeoff"),
    ]
    if spec.cruise_speed is not None:
        items.append(MissionItem(CMD_DO_CHANGE_SPEED, FRAME_MISSION,
                                 (SPEED_TYPE_GROUND, spec.cruise_speed, -1.0, 0.0),
                                 role="speed"))
    first_suffix_seq = len(items) + len(path.prefix)
    for k, (lat, lon) in enumerate(coords[:len(waypoints)]):
        items.append(MissionItem(CMD_NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT, at(k),
                                 lat, lon, altitude_of(waypoints[k], spec), role="waypoint",
                                 waypoint=k))
    if path.recurs and spec.laps > 1:
        items.append(MissionItem(CMD_DO_JUMP, FRAME_MISSION,
                                 (float(first_suffix_seq), float(spec.laps - 1), 0.0, 0.0),
                                 role="jump"))
    # a 3-D way home flies each of its points at its own altitude
    way_z = tuple(getattr(ending, "heights", ()) or ()) if ending is not None else ()
    for k, (lat, lon) in enumerate(coords[len(waypoints):], start=len(waypoints)):
        i = k - len(waypoints)
        items.append(MissionItem(CMD_NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT, at(k),
                                 lat, lon, way_z[i] if i < len(way_z) else last_alt,
                                 role="return"))
    last_lat, last_lon = coords[len(waypoints) - 1]
    if kind == "rtl":
        items.append(MissionItem(CMD_NAV_RETURN_TO_LAUNCH, FRAME_MISSION, role="rtl"))
    elif kind == "land":
        items.append(MissionItem(CMD_NAV_LAND, FRAME_GLOBAL_RELATIVE_ALT, _NO_YAW,
                                 last_lat, last_lon, 0.0, role="land"))
    else:
        items.append(MissionItem(CMD_NAV_LOITER_UNLIM, FRAME_GLOBAL_RELATIVE_ALT, _NO_YAW,
                                 last_lat, last_lon, last_alt, role="loiter"))
    return items


def geofence(spec: MissionSpec) -> dict:
    """Return the QGroundControl ``geoFence`` of the mission's obstacles: each an exclusion
    circle (a point core) or polygon (a line's band) of the radius in force, its safety
    radius (its physical one for a plan allowed into the margins, ``spec.relaxed``: a fence
    at the safety radius would trip the failsafe on the path's own legs). A band's polygon
    has :data:`FENCE_QUAD_SEGS` edges per quarter turn and holds the whole band.

    >>> from ltlplan.geometry import Obstacle
    >>> o = Origin(47.397742, 8.545594, 488.0)
    >>> s = MissionSpec(o, 30.0, (0.0, 0.0), obstacles=(Obstacle("t", ((0.0, 0.0),), 1, 2),))
    >>> geofence(s)["circles"]
    [{'circle': {'center': [47.397742, 8.545594], 'radius': 2.0}, 'inclusion': False, \
'version': 1}]
    """
    origin = require_origin(spec, "qgc")
    circles, polygons = [], []
    for ob in spec.obstacles:
        radius = float(ob.keep_out(spec.relaxed))
        if ob.is_point:
            lat, lon = latlon(*ob.center, origin)
            circles.append({"circle": {"center": [lat, lon], "radius": radius},
                            "inclusion": False, "version": 1})
        else:
            # few vertices (autopilots store a few hundred fence points at most), each edge
            # outside the band: the polygon circumscribes it
            grown = radius / math.cos(math.pi / (4 * FENCE_QUAD_SEGS))
            band = ob.geometry.buffer(grown, quad_segs=FENCE_QUAD_SEGS)
            ring = list(band.exterior.coords)[:-1]
            polygons.append({"inclusion": False,
                             "polygon": [list(p) for p in latlon_many(ring, origin)],
                             "version": 1})
    return {"circles": circles, "polygons": polygons, "version": 2}


def _check_home(items: Sequence[MissionItem]) -> MissionItem:
    if not items or items[0].frame != FRAME_GLOBAL or items[0].command != CMD_NAV_WAYPOINT:
        raise ValueError("items[0] must be the home position (from mission_items)")
    return items[0]


def qgc_plan_text(items: Sequence[MissionItem], spec: MissionSpec) -> str:
    """Return a QGroundControl ``.plan`` (JSON) of the items from :func:`mission_items`.

    Home goes to ``plannedHomePosition`` ``[lat, lon, alt AMSL]``; every other item is a
    ``SimpleItem`` with seven ``params`` (param1-4, lat, lon, alt; NaN as ``null``) and
    ``doJumpId`` = its sequence number, which DO_JUMP's param1 names. ``geoFence`` (the
    spec's obstacles, :func:`geofence`), ``rallyPoints`` and ``groundStation`` are always
    written (MAVSDK, resp. QGC, refuse a file without them); the mission's ``hoverSpeed`` and
    ``cruiseSpeed`` (QGC's time estimates) are the cruise speed when the spec sets one.

    >>> o = Origin(47.397742, 8.545594, 488.0)
    >>> spec = MissionSpec(o, 30.0, (0.0, 0.0))
    >>> items = mission_items([Waypoint(0.0, 0.0, (), "prefix")], spec)
    >>> import json; json.loads(qgc_plan_text(items, spec))["mission"]["plannedHomePosition"]
    [47.397742, 8.545594, 488.0]
    """
    home = _check_home(items)
    # QGC's own defaults without a cruise speed
    cruise, hover = (15, 5) if spec.cruise_speed is None else (spec.cruise_speed,) * 2
    plan_items = []
    for seq, item in enumerate(items[1:], start=1):
        plan_items.append({
            "autoContinue": bool(item.autocontinue),
            "command": int(item.command),
            "doJumpId": seq,
            "frame": int(item.frame),
            "params": [float(p) for p in item.params] + [
                round(float(item.lat), LATLON_DECIMALS),
                round(float(item.lon), LATLON_DECIMALS),
                float(item.alt),
            ],
            "type": "SimpleItem",
        })
    plan = {
        "fileType": "Plan",
        "geoFence": geofence(spec),
        "groundStation": GROUND_STATION,
        "mission": {
            "cruiseSpeed": cruise,
            "firmwareType": QGC_FIRMWARE_TYPE,
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": hover,
            "items": plan_items,
            "plannedHomePosition": [
                round(float(home.lat), LATLON_DECIMALS),
                round(float(home.lon), LATLON_DECIMALS),
                float(home.alt),
            ],
            "vehicleType": QGC_VEHICLE_TYPE,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return dumps(plan, indent=4) + "\n"


def _param(value: float) -> str:
    value = float(value)
    if not math.isfinite(value):
        return "0"  # WPL readers differ on "nan"; 0 is what Mission Planner writes
    return str(int(value)) if value.is_integer() else repr(value)


def wpl_text(items: Sequence[MissionItem], spec: MissionSpec) -> str:
    """Return the items from :func:`mission_items` as a ``QGC WPL 110`` file.

    Row 0 is home (current = 1, frame 0, altitude AMSL); each row holds 12 TAB-separated
    fields ``seq current frame command p1 p2 p3 p4 lat lon alt autocontinue``, integer
    columns as integers, lat/lon with 7 decimals, LF line ends. An unset (NaN) param is
    written as 0.

    >>> o = Origin(47.397742, 8.545594, 488.0)
    >>> spec = MissionSpec(o, 30.0, (0.0, 0.0))
    >>> items = mission_items([Waypoint(0.0, 0.0, (), "prefix")], spec)
    >>> print(wpl_text(items, spec).splitlines()[1].replace("\\t", " "))
    0 1 0 16 0 0 0 0 47.3977420 8.5455940 488.000000 1
    """
    _check_home(items)
    lines = ["QGC WPL 110"]
    for seq, item in enumerate(items):
        fields = [
            str(seq), "1" if seq == 0 else "0", str(int(item.frame)), str(int(item.command)),
            *(_param(p) for p in item.params),
            f"{float(item.lat):.{LATLON_DECIMALS}f}", f"{float(item.lon):.{LATLON_DECIMALS}f}",
            f"{float(item.alt):.6f}", "1" if item.autocontinue else "0",
        ]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def _default_path(waypoints: Sequence[Waypoint], spec: MissionSpec) -> list[tuple[float, float]]:
    if has_z(waypoints):  # a 3-D plan: from the take-off height
        return replace(LassoPath.of(waypoints, z=True),
                       start=(*spec.home_xy, spec.altitude)).vertices()
    return replace(_path(waypoints), start=spec.home_xy).vertices()


def _dedupe(points) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for p in points:
        q = tuple(float(v) for v in p[:3])  # a 3-D path's points keep their z
        if not all(math.isfinite(v) for v in q):
            raise ValueError(f"path point {p!r} is not finite")
        if not out or out[-1] != q:
            out.append(q)
    return out


def _features(waypoints: Sequence[Waypoint], spec: MissionSpec, path_xy, fmt: str):
    """Return (home, [(waypoint, lat, lon)], path [(lat, lon, alt above home)]) for the map
    formats (the path at ``spec.altitude`` but where its points carry their own z)."""
    origin = require_origin(spec, fmt)
    _path(waypoints)
    home = latlon(*spec.home_xy, origin)
    coords = latlon_many([(w.x, w.y) for w in waypoints], origin)
    path = _dedupe(_default_path(waypoints, spec) if path_xy is None else path_xy)
    line = latlon_many([p[:2] for p in path], origin) if len(path) > 1 else []
    line = [(la, lo, p[2] if len(p) > 2 else spec.altitude) for (la, lo), p in zip(line, path)]
    return home, list(zip(waypoints, coords, strict=True)), line


def _margin_text(margins: Sequence[dict]) -> str:
    return "; ".join(f"{m['obstacle']} {m['depth']:.2f} m deep" for m in margins)


def _ending_points(waypoints: Sequence[Waypoint], ending) -> list[tuple[float, float]]:
    return [(float(waypoints[-1].x), float(waypoints[-1].y)), *ending.path.home]


def _ending_heights(waypoints: Sequence[Waypoint], ending, spec: MissionSpec) -> list[float]:
    """The altitude of each of :func:`_ending_points`: the last waypoint's, then a 3-D way
    home's own (``ending.heights``), else the last waypoint's again."""
    last = altitude_of(waypoints[-1], spec)
    way = list(getattr(ending, "heights", ()) or ()) or [last] * len(ending.path.home)
    return [last, *way]


def geojson_text(
    waypoints: Sequence[Waypoint], spec: MissionSpec, path_xy=None, ending: Ending | None = None,
    margins: Sequence[dict] = (),
) -> str:
    """Return a GeoJSON FeatureCollection: home, one Point per waypoint, the path, and the
    ending when given.

    Coordinates are ``[lon, lat, alt]`` (RFC 7946 order), lat/lon with 7 decimals, alt AMSL:
    the origin's ``alt`` for home, ``alt + altitude`` for the waypoints and the path. Each
    waypoint's properties hold ``index``, ``labels``, ``phase``, its local ``x``/``y`` and
    ``alt_rel`` (above home). The path is ``path_xy`` when given (local metres), else home,
    the waypoints, and back to the first suffix waypoint when the suffix is a loop; its
    properties hold ``margin_entries``, the safety margins it enters (``margins``: dicts
    with ``obstacle`` and ``depth``, metres). The ending (``role: ending``) is the way home
    from the last waypoint (a LineString) or the last waypoint (a Point), with its ``kind``,
    ``clearance`` and ``note``.

    >>> o = Origin(47.397742, 8.545594, 488.0)
    >>> text = geojson_text([Waypoint(50.0, 0.0, ("a",), "prefix")], MissionSpec(o, 30, (0, 0)))
    >>> import json; json.loads(text)["features"][1]["geometry"]["coordinates"]
    [8.5462563, 47.397742, 518.0]
    """
    (home_lat, home_lon), wps, path = _features(waypoints, spec, path_xy, "geojson")
    ground = spec.origin.alt
    features = [{
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": [home_lon, home_lat, ground]},
        "properties": {"name": "home", "role": "home", "x": spec.home_xy[0],
                       "y": spec.home_xy[1], "alt_rel": 0.0},
    }]
    for k, (w, (lat, lon)) in enumerate(wps):
        rel = altitude_of(w, spec)
        features.append({
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": [lon, lat, ground + rel]},
            "properties": {"name": f"waypoint {k}", "role": "waypoint", "index": k,
                           "labels": list(w.labels), "phase": w.phase,
                           "x": float(w.x), "y": float(w.y), "alt_rel": rel},
        })
    if path:
        features.append({
            "type": "Feature",
            "geometry": {"type": "LineString",
                         "coordinates": [[lon, lat, ground + rel] for lat, lon, rel in path]},
            "properties": {"name": "path", "role": "path", "alt_rel": spec.altitude,
                           "margin_entries": [dict(m) for m in margins]},
        })
    if ending is not None:
        line = latlon_many(_ending_points(waypoints, ending), spec.origin)
        ups = [ground + z for z in _ending_heights(waypoints, ending, spec)]
        geometry = ({"type": "LineString", "coordinates": [[lo, la, up] for (la, lo), up
                                                           in zip(line, ups, strict=True)]}
                    if len(line) > 1 else
                    {"type": "Point", "coordinates": [line[0][1], line[0][0], ups[0]]})
        features.append({"type": "Feature", "geometry": geometry,
                         "properties": {"name": "ending", "role": "ending", **ending.to_dict(),
                                        "alt_rel": spec.altitude}})
    collection = {
        "type": "FeatureCollection",
        "altitude_reference": "metres above mean sea level (origin alt + altitude)",
        "features": features,
    }
    return dumps(collection) + "\n"


def trajectory_geojson_text(xy_array, spec: MissionSpec) -> str:
    """Return a flown trajectory as a GeoJSON FeatureCollection with one LineString.

    ``xy_array`` has one row per sample, its first two columns x (east) and y (north) in
    metres (more columns, such as a heading, are ignored); the line is at the flight altitude
    AMSL (origin ``alt`` + ``altitude``), coordinates ``[lon, lat, alt]`` with 7 decimals.

    >>> import json, numpy as np
    >>> o = Origin(47.397742, 8.545594, 488.0)
    >>> xy = np.array([[0.0, 0.0], [50.0, 0.0]])
    >>> t = json.loads(trajectory_geojson_text(xy, MissionSpec(o, 30, (0, 0))))
    >>> t["features"][0]["geometry"]["coordinates"][1]
    [8.5462563, 47.397742, 518.0]
    """
    import numpy as np

    origin = require_origin(spec, "geojson")
    pts = np.asarray(xy_array, dtype=float)
    if pts.ndim != 2 or pts.shape[1] < 2 or len(pts) == 0:
        raise ValueError(f"the trajectory must be an (n >= 1, 2) array, got shape {pts.shape}")
    pts = pts[:, :2]
    if not np.isfinite(pts).all():
        raise ValueError("the trajectory holds NaN or infinite coordinates")
    flight = origin.alt + spec.altitude
    coords = [[lon, lat, flight] for lat, lon in latlon_many(pts, origin)]
    if len(coords) == 1:
        coords = coords * 2  # a LineString needs two positions
    feature = {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": coords},
        "properties": {"name": "trajectory", "role": "trajectory", "samples": len(pts),
                       "alt_rel": spec.altitude},
    }
    return dumps({"type": "FeatureCollection",
                  "altitude_reference": "metres above mean sea level (origin alt + altitude)",
                  "features": [feature]}, indent=None) + "\n"


_XML_INVALID = re.compile("[^\u0009\u000a\u000d\u0020-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def _xml_text(text: str) -> str:
    """Return ``text`` without the characters XML 1.0 cannot hold (ElementTree escapes the rest)."""
    return _XML_INVALID.sub("\ufffd", str(text))


def _kml_coords(points: Sequence[tuple[float, float, float]]) -> str:
    return " ".join(f"{lon:.{LATLON_DECIMALS}f},{lat:.{LATLON_DECIMALS}f},{alt:.3f}"
                    for lat, lon, alt in points)


def kml_text(waypoints: Sequence[Waypoint], spec: MissionSpec, path_xy=None,
             ending: Ending | None = None, margins: Sequence[dict] = ()) -> str:
    """Return a KML 2.2 document for Google Earth: home, the waypoints, the path (its
    ExtendedData ``margin_entries`` names each safety margin it enters and how deep), and the
    ending (``kind``, ``clearance``, ``note``).

    Written with :mod:`xml.etree.ElementTree` (labels are escaped, never pasted into markup).
    Altitudes are ``absolute`` (above mean sea level: origin ``alt`` + ``altitude``; KML's
    ``relativeToGround`` means above terrain, not above home). Coordinates are
    ``lon,lat,alt``. Each waypoint Placemark has ``labels`` and ``phase`` in ExtendedData.
    The path is as in :func:`geojson_text`.

    >>> o = Origin(47.397742, 8.545594, 488.0)
    >>> text = kml_text([Waypoint(50.0, 0.0, ("a",), "prefix")], MissionSpec(o, 30, (0, 0)))
    >>> "<coordinates>8.5462563,47.3977420,518.000</coordinates>" in text
    True
    """
    (home_lat, home_lon), wps, path = _features(waypoints, spec, path_xy, "kml")
    ground = spec.origin.alt

    def sub(parent, tag: str, text: str | None = None):
        el = ET.SubElement(parent, tag)
        if text is not None:
            el.text = _xml_text(text)
        return el

    def placemark(parent, name: str, description: str, data: dict, geometry: str, points):
        pm = sub(parent, "Placemark")
        sub(pm, "name", name)
        sub(pm, "description", description)
        if data:
            ext = sub(pm, "ExtendedData")
            for key, value in data.items():
                d = sub(ext, "Data")
                d.set("name", key)
                sub(d, "value", value)
        geom = sub(pm, geometry)
        sub(geom, "altitudeMode", "absolute")
        sub(geom, "coordinates", _kml_coords(points))

    root = ET.Element("kml", {"xmlns": KML_NS})  # plain tags in the default namespace
    doc = sub(root, "Document")
    sub(doc, "name", "ltlplan mission")
    sub(doc, "description",
        f"altitudes above mean sea level; flight altitude {spec.altitude:g} m above home")
    placemark(doc, "home", "start position, on the ground", {"role": "home"}, "Point",
              [(home_lat, home_lon, ground)])
    folder = sub(doc, "Folder")
    sub(folder, "name", "waypoints")
    for k, (w, (lat, lon)) in enumerate(wps):
        labels = ", ".join(w.labels) or "none"
        placemark(folder, f"{k}: {labels}", f"waypoint {k} ({w.phase}); labels: {labels}",
                  {"index": str(k), "labels": ";".join(w.labels), "phase": w.phase,
                   "x": repr(float(w.x)), "y": repr(float(w.y))},
                  "Point", [(lat, lon, ground + altitude_of(w, spec))])
    if path:
        placemark(doc, "path", "the planned path at the flight altitude",
                  {"role": "path", "margin_entries": _margin_text(margins)},
                  "LineString", [(lat, lon, ground + rel) for lat, lon, rel in path])
    if ending is not None:
        ups = [ground + z for z in _ending_heights(waypoints, ending, spec)]
        line = latlon_many(_ending_points(waypoints, ending), spec.origin)
        clearance = "" if ending.clearance is None else repr(float(ending.clearance))
        placemark(doc, "ending", ending.note,
                  {"role": "ending", "kind": ending.kind, "clearance": clearance},
                  "LineString" if len(line) > 1 else "Point",
                  [(lat, lon, up) for (lat, lon), up in zip(line, ups, strict=True)])
    ET.indent(root)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            + ET.tostring(root, encoding="unicode") + "\n")

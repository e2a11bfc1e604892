"""The workspace (site) format, version 1: YAML in, a frozen :class:`Workspace` out.

Each top-level key has one reader function in ``_READERS``; a new key is one more entry
there and one more field on :class:`Workspace`. Every error names the file and the key path.
"""

from __future__ import annotations

import difflib
import itertools
import math
import re
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import shapely
import yaml

from ltlplan.energy.keys import (
    Action,
    Station,
    read_actions,
    read_battery,
    read_objective,
    read_power,
    read_stations,
)
from ltlplan.energy.power import Battery, PowerModel
from ltlplan.exceptions import InputError
from ltlplan.geometry import (
    OBS,
    POLYGON_RADIUS,
    Corridor,
    Disc,
    Obstacle,
    Polygon,
    PolygonObstacle,
    Rect,
    Region,
    line_length,
)
from ltlplan.textfile import read_text

NAME_RE = re.compile(r"[a-z_][a-z0-9_]*\Z")


#: Magnitudes beyond this are no site's metres or seconds; refusing them keeps every
#: product and quotient of the reader finite.
MAX_MAGNITUDE = 1e12


def _is_finite_number(value: Any) -> bool:
    """True for an int or float (not a bool) that is finite and of a sane magnitude."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value) and abs(value) <= MAX_MAGNITUDE
    except OverflowError:  # an int beyond float range
        return False


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


@dataclass(frozen=True)
class Domain:
    """The values a parameter may take: a number above ``gt`` (or at least ``ge``), at most
    ``le``, an integer when ``integer``; or one of ``choices`` for a word.

    >>> Domain(gt=0).describe()
    'a number > 0'
    """

    gt: float | None = None
    ge: float | None = None
    le: float | None = None
    integer: bool = False
    choices: tuple[str, ...] = ()
    #: the word ``auto`` is admitted too: the value is then derived (see the field's docs)
    auto: bool = False

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.auto:
            return "'auto' or " + Domain(self.gt, self.ge, self.le, self.integer).describe()
        bounds = [f"> {self.gt:g}" if self.gt is not None else "",
                  f">= {self.ge:g}" if self.ge is not None else "",
                  f"<= {self.le:g}" if self.le is not None else ""]
        what = "a whole number" if self.integer else "a number"
        return " ".join([what, " and ".join(b for b in bounds if b)]).strip()

    def admits(self, value: Any) -> bool:
        if self.auto and value == AUTO:
            return True
        if self.choices:
            return value in self.choices
        if not _is_finite_number(value):
            return False
        return ( (not self.integer or float(value).is_integer())
                and (self.gt is None or value > self.gt)
                and (self.ge is None or value >= self.ge)
                and (self.le is None or value <= self.le))


def param(default: Any, **domain: Any) -> Any:
    """A dataclass field with its default and its :class:`Domain`, checked by the reader."""
    return field(default=default, metadata={"domain": Domain(**domain)})


#: The word that asks for a parameter's derived value.
AUTO = "auto"
#: The ways grid cells can be labelled (``grid.labels``), the default first.
LABELINGS = ("conservative", "center")

POSITIVE = {"gt": 0.0}
NONNEGATIVE = {"ge": 0.0}


@dataclass(frozen=True)
class Vehicle:
    """Unicycle limits and the look-ahead distance of the barrier point."""

    v_max: float = param(1.0, **POSITIVE)
    omega_max: float = param(2.0, **POSITIVE)
    # the look-ahead map J(theta) is singular at l = 0: no barrier would see omega
    lookahead: float = param(0.2, **POSITIVE)
    #: the path follower's speed; ``auto`` is 0.8 v_max
    v_cruise: float = param(AUTO, auto=True, **POSITIVE)
    #: the bound on changes of commanded speed (m/s^2); ``auto`` is v_max per second
    a_max: float = param(AUTO, auto=True, **POSITIVE)
    #: how far from the look-ahead point an obstacle with ``known: false`` is sensed (m)
    sensor_range: float = param(5.0, **POSITIVE)
    #: how far an autopilot flying a mission file may be from where it thinks it is (m):
    #: added to the tube of files flown without ltlplan's controller
    position_error: float = param(0.3, **NONNEGATIVE)

    def __post_init__(self) -> None:
        if self.v_cruise == AUTO:
            object.__setattr__(self, "v_cruise", 0.8 * self.v_max)
        if self.a_max == AUTO:
            object.__setattr__(self, "a_max", self.v_max)


@dataclass(frozen=True)
class Noise:
    """White-noise intensities of w_x, w_y, w_theta (per square-root second)."""

    sigma: tuple[float, float, float] = param((0.02, 0.02, 0.01), **NONNEGATIVE)


@dataclass(frozen=True)
class Controller:
    """Closed-loop parameters (see the README's controller section)."""

    dt: float = param(0.02, **POSITIVE)
    #: ``auto``: three times the tracked path's length over v_cruise, plus 30 s
    t_max: float | str = param(AUTO, auto=True, **POSITIVE)
    alpha: float = param(1.0, **POSITIVE)
    #: ``auto``: derived from the noise and ``risk`` (see :mod:`ltlplan.robustness`)
    rho: float | str = param(AUTO, auto=True, **NONNEGATIVE)
    #: the chance per flight of entering a safety radius that ``rho: auto`` allows
    risk: float = param(1e-3, gt=0.0, le=0.5)
    #: the same for a physical radius or a line clearance
    risk_hard: float = param(1e-6, gt=0.0, le=0.5)
    #: seconds the risk is spread over; ``auto``: the planned flight, laps included (see
    #: :func:`ltlplan.robustness.horizon`)
    horizon: float | str = param(AUTO, auto=True, **POSITIVE)
    #: no progress along the path for this long ends a run as ``stuck``
    stuck_time: float = param(10.0, **POSITIVE)
    k_attr: float = param(1.0, **POSITIVE)
    eta: float = param(0.5, **NONNEGATIVE)
    influence: float = param(1.5, **NONNEGATIVE)
    blend: str = param("hard", choices=("hard", "smooth"))
    k1: float = param(1.0, **POSITIVE)
    k2: float = param(100.0, **POSITIVE)
    waypoint_tolerance: float = param(0.3, **POSITIVE)
    stall_window: float = param(2.0, **POSITIVE)
    stall_distance: float = param(0.05, **NONNEGATIVE)
    delta: float = param(0.3, **NONNEGATIVE)
    hold_time: float = param(1.0, **NONNEGATIVE)


def _finite(value, key: str) -> float:
    if isinstance(value, bool):
        raise InputError(f"origin: {key} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"origin: {key} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise InputError(f"origin: {key} must be a finite number, got {value!r}")
    return number


@dataclass(frozen=True)
class Origin:
    """The geodetic origin of the local frame: degrees (WGS84) and metres above mean sea level.

    ``alt`` is the ground height at the origin (AMSL); the home position and every flight
    altitude are measured from it. Values out of range are an :class:`InputError`.

    >>> Origin(47.397742, 8.545594, 488.0)
    Origin(lat=47.397742, lon=8.545594, alt=488.0)
    """

    lat: float
    lon: float
    alt: float = 0.0

    def __post_init__(self) -> None:
        lat = _finite(self.lat, "lat")
        lon = _finite(self.lon, "lon")
        alt = _finite(self.alt, "alt")
        if not -90.0 < lat < 90.0:
            raise InputError(f"origin: lat must lie strictly between -90 and 90, got {lat}")
        if not -180.0 <= lon <= 180.0:
            raise InputError(f"origin: lon must lie within [-180, 180], got {lon}")
        object.__setattr__(self, "lat", lat)
        object.__setattr__(self, "lon", lon)
        object.__setattr__(self, "alt", alt)

    @classmethod
    def from_dict(cls, data, source: str = "origin") -> Origin:
        """Return the origin of a workspace's ``origin: {lat, lon, alt}`` mapping.

        ``alt`` defaults to 0 (sea level); an unknown or missing key is an :class:`InputError`
        naming ``source``.

        >>> Origin.from_dict({"lat": 47.4, "lon": 8.5, "alt": 488})
        Origin(lat=47.4, lon=8.5, alt=488.0)
        """
        if not isinstance(data, dict):
            raise InputError(f"{source}: must be a mapping {{lat, lon, alt}}, got {data!r}")
        unknown = sorted(map(str, set(data) - {"lat", "lon", "alt"}))
        if unknown:
            raise InputError(f"{source}: unknown key(s) {', '.join(map(str, unknown))}; "
                             "expected lat, lon, alt")
        missing = [k for k in ("lat", "lon") if k not in data]
        if missing:
            raise InputError(f"{source}: missing {' and '.join(missing)}; "
                             "write `origin: {lat: ..., lon: ..., alt: ...}`")
        return cls(data["lat"], data["lon"], data.get("alt", 0.0))


@dataclass(frozen=True)
class Workspace:
    """A site: bounds, grid, start pose, obstacles, regions and an optional default spec."""

    bounds: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax, as every shape's
    resolution: float
    connectivity: int
    start: tuple[float, float, float]  # x, y, theta
    obstacles: tuple[Obstacle, ...] = ()
    regions: tuple[Region, ...] = ()
    #: obstacles and lines with ``known: false``: invisible to check and plan, sensed in flight
    unknown: tuple[Obstacle, ...] = ()
    spec: str | None = None
    name: str | None = None
    path: str = "<workspace>"
    #: soft tasks of a ``spec: {hard, soft}`` mapping: (name, formula, weight), in order
    soft: tuple[tuple[str, str, float], ...] = ()
    vehicle: Vehicle = field(default_factory=Vehicle)
    noise: Noise = field(default_factory=Noise)
    controller: Controller = field(default_factory=Controller)
    origin: Origin | None = None
    altitude: float | None = None
    #: how cells are labelled: ``conservative`` (three-valued, sound for the continuous
    #: path) or ``center`` (the paper's cell-centre labels, for comparison with other planners)
    labels: str = "conservative"
    #: metres added to every safety radius and line clearance when planning, or ``auto``
    #: (the controller's look-ahead plus rho / alpha, see :mod:`ltlplan.robustness`)
    inflate: float | str = AUTO
    #: the finest resolution refinement may reach (default: a quarter of ``resolution``)
    min_resolution: float | None = None
    #: ``grid.mask.buffer``: keep only the cells within this many metres of an obstacle's
    #: core, a region or the start (None: every cell)
    mask_buffer: float | None = None
    #: where each AP was defined (``regions[2].name``), for messages about a name
    name_keys: dict[str, str] = field(default_factory=dict, compare=False, repr=False)
    #: the parameter keys the file set (``controller.k_attr``), for warnings about keys
    given: frozenset[str] = field(default_factory=frozenset, compare=False, repr=False)
    #: ``grid.resolution`` as given (None: ``resolution``): refinement replaces
    #: ``resolution`` only, and a message about its grid must not name that grid.resolution
    grid_resolution: float | None = field(default=None, compare=False, repr=False)
    #: issue 21: actions (each an AP), the battery and power model, the landing stations
    #: and the objective (None: ``length`` without actions or battery, else ``time``)
    actions: tuple[Action, ...] = ()
    battery: Battery | None = None
    power: PowerModel | None = None
    stations: tuple[Station, ...] = ()
    objective: str | None = None
    #: issue 24: the team's drones (empty on a single-drone site), the tasks of
    #: ``spec: {hard, tasks}`` as (name, formula, weight or None), ``team.separation``
    vehicles: tuple[TeamMember, ...] = ()
    tasks: tuple[tuple[str, str, float | None], ...] = ()
    team_separation: float | None = None

    def __post_init__(self) -> None:
        if self.min_resolution is None:
            object.__setattr__(self, "min_resolution", self.resolution / 4)
        if self.grid_resolution is None:
            object.__setattr__(self, "grid_resolution", self.resolution)

    def for_member(self, name: str) -> Workspace:
        """Return the single-drone workspace of team member ``name``: its start, vehicle,
        noise, stations and battery, the hard spec, no vehicles and no tasks."""
        for m in self.vehicles:
            if m.name == name:
                return m.workspace
        known = ", ".join(m.name for m in self.vehicles) or "none"
        raise InputError(f"{self.path}: vehicles: no vehicle named {name!r} (vehicles: {known})")

    @property
    def resolution_name(self) -> str:
        """Name the resolution planned at: ``grid.resolution 0.5``, or the refined one.

        >>> from dataclasses import replace
        >>> ws = Workspace((0, 0, 2, 2), 0.5, 8, (0.5, 0.5, 0.0))
        >>> ws.resolution_name, replace(ws, resolution=0.125).resolution_name
        ('grid.resolution 0.5', 'the refined resolution 0.125 (grid.resolution 0.5)')
        """
        if self.resolution == self.grid_resolution:
            return f"grid.resolution {self.resolution:g}"
        return (f"the refined resolution {self.resolution:g} "
                f"(grid.resolution {self.grid_resolution:g})")

    @property
    def aps(self) -> list[str]:
        """The atomic propositions the workspace defines, sorted (``obs`` included)."""
        return sorted({OBS, *(o.name for o in self.obstacles), *(r.name for r in self.regions),
                       *(a.name for a in self.actions)})

    @property
    def objective_kind(self) -> str:
        """The objective planned for: ``objective``, else ``length`` for a site with neither
        actions nor battery, else ``time``."""
        if self.objective is not None:
            return self.objective
        return "time" if self.actions or self.battery is not None else "length"

    def is_inspection(self, objective: str | None = None) -> bool:
        """True when the site is planned as an inspection (issue 21): it has actions or a
        battery, or the objective (``objective``, else the workspace's) is not length."""
        kind = objective or self.objective_kind
        return bool(self.actions) or self.battery is not None or kind != "length"

    @property
    def shape(self) -> tuple[int, int]:
        """The grid's cell counts (nx, ny)."""
        xmin, ymin, xmax, ymax = self.bounds
        return (round((xmax - xmin) / self.resolution), round((ymax - ymin) / self.resolution))


@dataclass(frozen=True)
class TeamMember:
    """One drone of a team (``vehicles[k]``): its name, start pose, vehicle, noise, landing
    stations and battery; ``workspace`` is its single-drone site (:meth:`Workspace.for_member`)."""

    name: str
    start: tuple[float, float, float]
    vehicle: Vehicle
    noise: Noise
    stations: tuple[Station, ...] = ()
    battery: Battery | None = None
    workspace: Workspace | None = field(default=None, compare=False, repr=False)


#: Names Spot reads as its constants, never as a proposition
_SPOT_CONSTANTS = ("true", "false")


def _can_name(text: str, ap: bool = True) -> bool:
    """Whether ``text``, quoted, is a name an AP can have (with ``ap``) or a soft task's."""
    return bool(NAME_RE.match(text)) and not (ap and text in (OBS, *_SPOT_CONSTANTS))


@dataclass(frozen=True)
class Unquoted:
    """A ``name:`` that YAML read as a boolean, number, date or null (``name: off`` is
    False), kept with the ``text`` written so that the advice can quote it."""

    text: str
    value: Any

    def advice(self, ap: bool = True) -> str:
        """Return what to write instead (``ap``: the name is a proposition's).

        >>> Unquoted("off", False).advice()
        "YAML reads off as the boolean false, not a name; quote it: name: 'off'"
        >>> Unquoted("12", 12).advice()
        "YAML reads 12 as a number, not a name; a name starts with a letter: name: 'n12'"
        """
        if self.value is None and not self.text:
            return "no name given; write one, e.g. name: goal"
        v = self.value
        kind = (f"the boolean {str(v).lower()}" if isinstance(v, bool) else
                "null" if v is None else "a number" if isinstance(v, (int, float))
                else f"a {type(v).__name__}")
        said = f"YAML reads {self.text} as {kind}, not a name"
        lower = self.text.lower()
        if _can_name(lower, ap):
            return f"{said}; quote it: name: '{lower}'"
        if NAME_RE.match(lower):  # Spot's true or false
            return (f"YAML reads {self.text} as {kind}, and Spot reads '{lower}' as its "
                    "constant, not a proposition; rename it")
        fix = f": name: 'n{lower}'" if NAME_RE.match(f"n{lower}") else ""
        return f"{said}; a name starts with a letter{fix}"


class _Reader:
    """Reads one YAML document, raising InputError with ``file: key: problem. fix``."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.names: dict[str, str] = {}  # every AP defined so far, and where
        self.given: set[str] = set()

    def fail(self, where: str, message: str) -> InputError:
        return InputError(f"{self.path}: {where}: {message}" if where
                          else f"{self.path}: {message}")

    def mapping(self, value: Any, where: str, known: list[str], required=()) -> dict:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected a mapping with keys {', '.join(known)}")
        for key in value:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f"did you mean '{close[0]}'?" if close else f"known keys: {', '.join(known)}"
                raise self.fail(f"{where}.{key}" if where else str(key), f"unknown key; {hint}")
        for key in required:
            if key not in value:
                raise self.fail(where or "top level", f"missing key '{key}'")
        return value

    def number(self, value: Any, where: str, minimum=None, strict=False) -> float:
        if not _is_finite_number(value):
            raise self.fail(where, f"expected a number, got {_short(value)}")
        if minimum is not None and (value <= minimum if strict else value < minimum):
            raise self.fail(where, f"must be {'>' if strict else '>='} {minimum}, got {value}")
        return float(value)

    def point(self, value: Any, where: str) -> tuple[float, float]:
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise self.fail(where, f"expected a point [x, y], got {value!r}")
        return (self.number(value[0], f"{where}[0]"), self.number(value[1], f"{where}[1]"))

    def interval(self, value: Any, where: str) -> tuple[float, float]:
        lo, hi = self.point(value, where)
        if not lo < hi:
            raise self.fail(where, f"expected [min, max] with min < max, got {value!r}")
        return lo, hi

    def items(self, value: Any, where: str) -> list:
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(where, "expected a list")
        return value

    def name(self, value: Any, where: str) -> str:
        if isinstance(value, Unquoted):
            raise self.fail(where, value.advice())
        if not isinstance(value, str) or not NAME_RE.match(value):
            why = ""
            if isinstance(value, str) and value[:1].isupper():
                why = (
                    f" (Spot reads a capital letter as an operator: '{value}' would be "
                    f"'{value[0]} {value[1:]}')"
                )
            lower = str(value).lower()
            fix = f"; use e.g. '{lower}'" if _can_name(lower) else ""
            raise self.fail(where, f"name {value!r} must match [a-z_][a-z0-9_]*{why}{fix}")
        if value in self.names:
            raise self.fail(where, f"'{value}' is already defined at {self.names[value]}; "
                            "names must be unique")
        self.names[value] = where
        if value == OBS:
            raise self.fail(where, "'obs' is reserved: it is the union of all obstacles")
        return value

    def dataclass_block(self, value: Any, where: str, cls):
        """Read a block of parameters, each checked against the domain declared on its field."""
        specs = {f.name: f.metadata["domain"] for f in fields(cls)}
        data = self.mapping(value, where, list(specs))
        out = {}
        for key, raw in data.items():
            default = getattr(cls(), key)
            domain = specs[key]
            if isinstance(default, tuple):
                if not isinstance(raw, list) or len(raw) != len(default):
                    raise self.fail(f"{where}.{key}", f"expected a list of {len(default)} numbers")
                out[key] = tuple(self.param(v, f"{where}.{key}[{i}]", domain)
                                 for i, v in enumerate(raw))
            else:
                out[key] = self.param(raw, f"{where}.{key}", domain)
        return cls(**out)

    def param(self, value: Any, where: str, domain: Domain) -> Any:
        if not domain.admits(value):
            raise self.fail(where, f"must be {domain.describe()}, got {_short(value)}")
        self.given.add(where)
        return value if domain.choices or value == AUTO else float(value)


def _read_bounds(r: _Reader, value, out: dict) -> None:
    b = r.mapping(value, "bounds", ["x", "y"], required=["x", "y"])
    (xmin, xmax), (ymin, ymax) = r.interval(b["x"], "bounds.x"), r.interval(b["y"], "bounds.y")
    out["bounds"] = (xmin, ymin, xmax, ymax)


def _read_grid(r: _Reader, value, out: dict) -> None:
    g = r.mapping(value, "grid", ["resolution", "connectivity", "labels", "inflate",
                                  "min_resolution", "mask"], required=["resolution"])
    if "mask" in g:  # only the cells near the site's shapes and the start are states
        m = r.mapping(g["mask"], "grid.mask", ["buffer"], required=["buffer"])
        out["mask_buffer"] = r.number(m["buffer"], "grid.mask.buffer", minimum=0)
    out["resolution"] = r.number(g["resolution"], "grid.resolution", minimum=0, strict=True)
    if "labels" in g:
        out["labels"] = r.param(g["labels"], "grid.labels", Domain(choices=LABELINGS))
    if "inflate" in g:
        out["inflate"] = r.param(g["inflate"], "grid.inflate", Domain(ge=0.0, auto=True))
    if "min_resolution" in g:
        finest = r.number(g["min_resolution"], "grid.min_resolution", minimum=0, strict=True)
        if finest > out["resolution"]:
            raise r.fail("grid.min_resolution", f"{finest:g} is coarser than grid.resolution "
                         f"{out['resolution']:g}; it is the finest refinement may reach")
        out["min_resolution"] = finest
    conn = g.get("connectivity", 8)
    if conn not in (4, 8) or isinstance(conn, bool):
        raise r.fail("grid.connectivity", f"must be 4 or 8, got {conn!r}")
    out["connectivity"] = int(conn)


def _read_start(r: _Reader, value, out: dict) -> None:
    s = r.mapping(value, "start", ["x", "y", "theta"], required=["x", "y"])
    out["start"] = (
        r.number(s["x"], "start.x"),
        r.number(s["y"], "start.y"),
        r.number(s.get("theta", 0.0), "start.theta"),
    )


def _polygon_obstacle(r: _Reader, o: dict, where: str) -> PolygonObstacle:
    """An area obstacle, ``{name, polygon, safety_buffer[, radius]}``: the polygon collides,
    the buffer is its safety radius."""
    r.mapping(o, where, ["name", "polygon", "safety_buffer", "radius", "known"],
              required=["name", "polygon", "safety_buffer"])
    shape = _polygon(r, o["polygon"], f"{where}.polygon")
    radius = r.number(o.get("radius", POLYGON_RADIUS), f"{where}.radius", minimum=0,
                      strict=True)
    buffer = r.number(o["safety_buffer"], f"{where}.safety_buffer")
    if buffer < radius:
        raise r.fail(f"{where}.safety_buffer", f"must be >= radius ({radius:g}), got {buffer:g}")
    return PolygonObstacle.from_points(r.name(o["name"], f"{where}.name"),
                                       shapely.get_coordinates(shape.geometry.exterior),
                                       buffer, radius)


def _read_obstacles(r: _Reader, value, out: dict) -> None:
    obstacles = []
    for k, item in enumerate(r.items(value, "obstacles")):
        where = f"obstacles[{k}]"
        if isinstance(item, dict) and "polygon" in item:
            area = _polygon_obstacle(r, item, where)
            if _known(r, item, where):
                obstacles.append(area)
            else:
                out["unknown"] = out.get("unknown", ()) + (area,)
            continue
        o = r.mapping(item, where, ["name", "center", "radius", "safety_radius", "known",
                                    "velocity"], required=["name", "center", "radius"])
        radius = r.number(o["radius"], f"{where}.radius", minimum=0, strict=True)
        safety = r.number(o.get("safety_radius", radius), f"{where}.safety_radius")
        if safety < radius:
            raise r.fail(f"{where}.safety_radius", f"must be >= radius ({radius}), got {safety}")
        ob = Obstacle(
            name=r.name(o["name"], f"{where}.name"),
            core=(r.point(o["center"], f"{where}.center"),),
            radius=radius,
            safety_radius=safety,
            velocity=(r.point(o["velocity"], f"{where}.velocity") if "velocity" in o
                      else (0.0, 0.0)),
        )
        if _known(r, o, where):
            obstacles.append(ob)
        else:
            out["unknown"] = out.get("unknown", ()) + (ob,)
    out["obstacles"] = tuple(obstacles) + out.get("obstacles", ())


def _known(r: _Reader, item: dict, where: str) -> bool:
    """The ``known`` flag of an obstacle or line (default true)."""
    known = item.get("known", True)
    if not isinstance(known, bool):
        raise r.fail(f"{where}.known", f"must be true or false, got {known!r}")
    return known


def _read_regions(r: _Reader, value, out: dict) -> None:
    regions = []
    shapes = ["disc", "rect", "polygon"]
    for k, item in enumerate(r.items(value, "regions")):
        where = f"regions[{k}]"
        reg = r.mapping(item, where, ["name", *shapes, "velocity"], required=["name"])
        given = [s for s in shapes if s in reg]
        if len(given) != 1:
            raise r.fail(where, f"give exactly one shape of {', '.join(shapes)}")
        kind = given[0]
        if kind == "disc":
            d = r.mapping(reg["disc"], f"{where}.disc", ["center", "radius"],
                          required=["center", "radius"])
            shape = Disc(r.point(d["center"], f"{where}.disc.center"),
                         r.number(d["radius"], f"{where}.disc.radius", minimum=0, strict=True))
        elif kind == "polygon":
            shape = _polygon(r, reg["polygon"], f"{where}.polygon")
        else:
            d = r.mapping(reg["rect"], f"{where}.rect", ["min", "max"], required=["min", "max"])
            lo = r.point(d["min"], f"{where}.rect.min")
            hi = r.point(d["max"], f"{where}.rect.max")
            if not (lo[0] < hi[0] and lo[1] < hi[1]):
                raise r.fail(f"{where}.rect", "min must be below max in both coordinates")
            shape = Rect(lo, hi)
        velocity = (r.point(reg["velocity"], f"{where}.velocity") if "velocity" in reg
                    else (0.0, 0.0))
        regions.append(Region(r.name(reg["name"], f"{where}.name"), shape, velocity))
    out["regions"] = out.get("regions", ()) + tuple(regions)


def moving_warnings(ws: Workspace) -> list[str]:
    """Return a warning per region with a ``velocity``: the plan reads it where it is at
    t = 0 (only ``simulate`` tracks it)."""
    return [f"{ws.path}: {ws.name_keys.get(r.name, 'regions').removesuffix('.name')}"
            f".velocity: '{r.name}' moves at {math.hypot(*r.velocity):g} m/s; the plan uses "
            "it where it is at t = 0 (simulate tracks it and replans)"
            for r in ws.regions if r.moving] + [
        f"{ws.path}: {ws.name_keys.get(o.name, 'obstacles').removesuffix('.name')}"
        f".velocity: '{o.name}' moves at {math.hypot(*o.velocity):g} m/s; the plan uses it "
        "where it is at t = 0 (the flight's barrier follows it)"
        for o in ws.obstacles + ws.unknown if getattr(o, "moving", False)]


def _polygon(r: _Reader, value, where: str) -> Polygon:
    pts = [r.point(v, f"{where}[{i}]") for i, v in enumerate(r.items(value, where))]
    if len(pts) < 3:
        raise r.fail(where, "a polygon needs at least 3 points [x, y]")
    shape = Polygon.from_points(pts)
    if not shape.geometry.is_valid or shape.geometry.area <= 0:
        raise r.fail(where, "the polygon crosses itself or has no area; list its corners in order")
    return shape


def _read_lines(r: _Reader, value, out: dict) -> None:
    lines = []
    for k, item in enumerate(r.items(value, "lines")):
        where = f"lines[{k}]"
        d = r.mapping(item, where, ["name", "points", "clearance", "known"],
                      required=["name", "points", "clearance"])
        pts = [r.point(v, f"{where}.points[{i}]")
               for i, v in enumerate(r.items(d["points"], f"{where}.points"))]
        if len(pts) < 2 or line_length(pts) <= 0:
            raise r.fail(f"{where}.points", "a line needs at least 2 distinct points [x, y]")
        clearance = r.number(d["clearance"], f"{where}.clearance", minimum=0, strict=True)
        # a live conductor's minimum approach distance is never relaxed
        line = Obstacle(r.name(d["name"], f"{where}.name"), tuple(pts), clearance,
                        clearance, relaxable=False)
        if _known(r, d, where):
            lines.append(line)
        else:
            out["unknown"] = out.get("unknown", ()) + (line,)
    out["obstacles"] = out.get("obstacles", ()) + tuple(lines)


def _read_inspections(r: _Reader, value, out: dict) -> None:
    out["_inspections"] = r.items(value, "inspections")


def _inspection_regions(r: _Reader, items: list, obstacles) -> tuple[Region, ...]:
    lines = {o.name: o for o in obstacles if o.is_line}
    regions = []
    keys = ["name", "line", "from", "to", "standoff", "side", "width"]
    for k, item in enumerate(items):
        where = f"inspections[{k}]"
        d = r.mapping(item, where, keys, required=["name", "line", "standoff", "width"])
        name = r.name(d["name"], f"{where}.name")
        if not isinstance(d["line"], str) or d["line"] not in lines:
            known = ", ".join(lines) or "none defined"
            raise r.fail(f"{where}.line", f"no line named {d['line']!r} (lines: {known})")
        line = lines[d["line"]]
        lo = r.number(d.get("from", 0.0), f"{where}.from", minimum=0)
        hi = r.number(d.get("to", 1.0), f"{where}.to", minimum=0)
        if not lo < hi <= 1:
            raise r.fail(f"{where}", f"need 0 <= from < to <= 1, got from {lo}, to {hi}")
        standoff = r.number(d["standoff"], f"{where}.standoff", minimum=0, strict=True)
        width = r.number(d["width"], f"{where}.width", minimum=0, strict=True)
        if standoff - width / 2 < line.safety_radius:
            raise r.fail(f"{where}.standoff",
                         f"the corridor's inner edge ({standoff - width / 2:g} m from the line) "
                         f"lies within the line's clearance {line.safety_radius:g} m; "
                         "increase standoff or reduce width")
        side = d.get("side", "right")
        if side not in ("left", "right"):
            raise r.fail(f"{where}.side", f"must be 'left' or 'right', got {side!r}")
        length = line_length(line.core)
        start, stop = lo * length, hi * length
        if stop - start < width:
            raise r.fail(where, f"the stretch is {stop - start:.3g} m, shorter than width {width}")
        band = Corridor(line.core, start, stop, standoff, width, side)
        shapes = {name: band, f"{name}_start": band.head(), f"{name}_end": band.tail()}
        for ap, shape in shapes.items():
            if ap != name:
                r.name(ap, f"{where}.name (its '{ap[len(name):]}' part)")
            regions.append(Region(ap, shape))
    return tuple(regions)


def _read_origin(r: _Reader, value, out: dict) -> None:
    try:
        out["origin"] = Origin.from_dict(value)
    except InputError as err:
        raise InputError(f"{r.path}: {err}") from None


def _read_altitude(r: _Reader, value, out: dict) -> None:
    out["altitude"] = r.number(value, "altitude", minimum=0, strict=True)


def _read_spec(r: _Reader, value, out: dict) -> None:
    if isinstance(value, dict):
        _read_soft_spec(r, value, out)
        return
    if value is not None and not isinstance(value, str):
        raise r.fail("spec", "expected an LTL formula as a string (quote it), or a mapping "
                     "{hard, soft}")
    out["spec"] = value


def _read_soft_spec(r: _Reader, value: dict, out: dict) -> None:
    """``spec: {hard: LTL, soft: [{name, formula, weight}, ...]}`` (issue 12), and
    ``tasks: [{name, formula, weight?}]`` (issue 24)."""
    r.mapping(value, "spec", ["hard", "soft", "tasks"], required=["hard"])
    if "tasks" in value:
        out["tasks"] = _read_tasks(r, value["tasks"])
    if not isinstance(value["hard"], str):
        raise r.fail("spec.hard", "expected an LTL formula as a string (quote it)")
    soft, seen = [], set()
    for k, item in enumerate(r.items(value.get("soft"), "spec.soft")):
        where = f"spec.soft[{k}]"
        item = r.mapping(item, where, ["name", "formula", "weight"],
                         required=["name", "formula", "weight"])
        name = item["name"]
        if isinstance(name, Unquoted):
            raise r.fail(f"{where}.name", name.advice(ap=False))
        # a task's name is not an AP (it may repeat one, span1 for span1's corridor)
        if not isinstance(name, str) or not NAME_RE.match(name) or name in seen:
            raise r.fail(f"{where}.name", f"name {name!r} must match [a-z_][a-z0-9_]* and "
                         "be unique among the soft tasks")
        if not isinstance(item["formula"], str):
            raise r.fail(f"{where}.formula", "expected an LTL formula as a string (quote it)")
        seen.add(name)
        soft.append((name, item["formula"],
                     r.number(item["weight"], f"{where}.weight", minimum=0, strict=True)))
    out["spec"], out["soft"] = value["hard"], tuple(soft)


def _read_tasks(r: _Reader, value) -> tuple[tuple[str, str, float | None], ...]:
    """``spec.tasks``: each ``{name, formula, weight?}``; a weight makes the task soft."""
    tasks, seen = [], set()
    for k, item in enumerate(r.items(value, "spec.tasks")):
        where = f"spec.tasks[{k}]"
        item = r.mapping(item, where, ["name", "formula", "weight"], required=["name", "formula"])
        name = item["name"]
        if isinstance(name, Unquoted):
            raise r.fail(f"{where}.name", name.advice(ap=False))
        if not isinstance(name, str) or not NAME_RE.match(name) or name in seen:
            raise r.fail(f"{where}.name", f"name {name!r} must match [a-z_][a-z0-9_]* and "
                         "be unique among the tasks")
        if not isinstance(item["formula"], str):
            raise r.fail(f"{where}.formula", "expected an LTL formula as a string (quote it)")
        seen.add(name)
        weight = (None if item.get("weight") is None else
                  r.number(item["weight"], f"{where}.weight", minimum=0, strict=True))
        tasks.append((name, item["formula"], weight))
    return tuple(tasks)


def _read_team(r: _Reader, value, out: dict) -> None:
    d = r.mapping(value, "team", ["separation"], required=["separation"])
    out["team_separation"] = r.number(d["separation"], "team.separation", minimum=0,
                                      strict=True)


def _read_team_alone(r: _Reader, value, out: dict) -> None:
    raise r.fail("team", "team keys need vehicles: give the site's vehicles [{name, start}] "
                 "in place of its start")


def _fold_tasks(out: dict) -> None:
    """A single-drone site's tasks are its mission: the unweighted ones conjoined to the
    hard spec, the weighted ones soft."""
    tasks = out.get("tasks", ())
    hard = [f"({f})" for _, f, w in tasks if w is None]
    if hard:
        out["spec"] = " & ".join([f"({out['spec']})", *hard])
    out["soft"] = out.get("soft", ()) + tuple((n, f, w) for n, f, w in tasks if w is not None)


#: The keys a ``vehicles[k]`` entry may hold.
MEMBER_KEYS = ["name", "start", "vehicle", "noise", "stations", "battery"]


def _member_data(r: _Reader, data: dict, item, k: int) -> tuple[str, dict]:
    """The name of ``vehicles[k]`` and the single-drone document it flies: the site's keys,
    its own start, stations and battery, its vehicle and noise over the site's."""
    where = f"vehicles[{k}]"
    m = r.mapping(item, where, MEMBER_KEYS, required=["name", "start"])
    name = m["name"]
    if isinstance(name, Unquoted):
        raise r.fail(f"{where}.name", name.advice(ap=False))
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise r.fail(f"{where}.name", f"name {name!r} must match [a-z_][a-z0-9_]*")
    doc = {key: v for key, v in data.items() if key not in ("vehicles", "team")}
    doc["start"] = m["start"]
    for key in ("vehicle", "noise"):
        if key in m:
            if not isinstance(m[key], dict):
                raise r.fail(f"{where}.{key}", "expected a mapping of the keys it overrides")
            doc[key] = {**(data.get(key) or {}), **m[key]}
    if "battery" in m:
        doc["vehicle"] = {**(doc.get("vehicle") or {}), "battery": m["battery"]}
    if "stations" in m:
        doc["stations"] = m["stations"]
    spec = data.get("spec")
    if isinstance(spec, dict):
        doc["spec"] = {"hard": spec.get("hard")}
    return name, doc


#: The keys of a member's own (an error in them is named under ``vehicles[k].``).
_MEMBER_OWN = ("start", "vehicle", "noise", "stations")


def _member_workspace(r: _Reader, doc: dict, k: int) -> Workspace:
    """The single-drone workspace of ``vehicles[k]``, its errors named under that key."""
    try:
        return workspace_from_dict(doc, r.path)
    except InputError as err:
        text, head = str(err), f"{r.path}: "
        rest = text.removeprefix(head)
        if rest.startswith(_MEMBER_OWN):
            raise InputError(f"{head}vehicles[{k}].{rest}", err.detail) from None
        raise


def _team_workspace(r: _Reader, data: dict) -> Workspace:
    """A site with ``vehicles:``: the site read with the first member's start, its
    members each read as a single-drone site."""
    if "start" in data:
        raise r.fail("start", "a site with vehicles gives each its own start "
                     "(vehicles[k].start); remove the top-level start")
    items = r.items(data["vehicles"], "vehicles")
    if not items:
        raise r.fail("vehicles", "give at least one vehicle {name, start}")
    members, seen = [], set()
    for k, item in enumerate(items):
        name, doc = _member_data(r, data, item, k)
        if name in seen:
            raise r.fail(f"vehicles[{k}].name", f"'{name}' names two vehicles; names must "
                         "be unique")
        seen.add(name)
        ws = _member_workspace(r, doc, k)
        members.append(TeamMember(name, ws.start, ws.vehicle, ws.noise, ws.stations,
                                  ws.battery, ws))
    site = {key: v for key, v in data.items() if key not in ("vehicles", "team")}
    site["start"] = items[0]["start"]
    ws = workspace_from_dict(site, r.path)
    out: dict[str, Any] = {"vehicles": tuple(members), "spec": members[0].workspace.spec,
                           "soft": members[0].workspace.soft}
    if "team" in data:
        _read_team(r, data["team"], out)
    _check_starts(r, out.get("team_separation"), members)
    return replace(ws, **out)


def _check_starts(r: _Reader, separation: float | None, members: list) -> None:
    """Two drones starting closer than the separation: no delay can part them."""
    if separation is None:
        return
    for (i, a), (j, b) in itertools.combinations(enumerate(members), 2):
        d = math.dist(a.start[:2], b.start[:2])
        if d < separation:
            raise r.fail(f"vehicles[{j}].start", f"'{b.name}' starts {d:.3g} m from "
                         f"'{a.name}' (vehicles[{i}]), closer than team.separation "
                         f"{separation:g} m; move a start")


#: The workspace format versions this reader knows.
VERSIONS = (1,)


def _read_version(r: _Reader, value, out: dict) -> None:
    if isinstance(value, bool) or value not in VERSIONS:
        known = ", ".join(str(v) for v in VERSIONS)
        raise r.fail("version", f"unknown workspace version {value!r}; known: {known}")


def _read_name(r: _Reader, value, out: dict) -> None:
    if isinstance(value, Unquoted):  # the site's title: what was written, ``name: 2024``
        value = None if value.value is None else value.text
    out["name"] = None if value is None else str(value)


def _read_vehicle(r: _Reader, value, out: dict) -> None:
    """``vehicle``: the unicycle's parameters, and ``battery`` and ``power`` (issue 21)."""
    rest = dict(value) if isinstance(value, dict) else value
    if isinstance(rest, dict):
        if "battery" in rest:
            out["battery"] = read_battery(r, rest.pop("battery"))
        if "power" in rest:
            out["power"] = read_power(r, rest.pop("power"))
    out["vehicle"] = r.dataclass_block(rest, "vehicle", Vehicle)


def _read_later(key):
    def read(r: _Reader, value, out: dict) -> None:
        out[f"_{key}"] = value
    return read


def _read_inspection_keys(r: _Reader, out: dict) -> None:
    """``actions`` and ``stations``, once every region is known; ``vehicle.power`` needed
    with a battery, and for the energy objective."""
    regions = out.get("regions", ())
    if "_actions" in out:
        out["actions"] = read_actions(r, out.pop("_actions"), regions, out.get("obstacles", ()))
    if "_stations" in out:
        out["stations"] = read_stations(r, out.pop("_stations"), regions)
    if "power" not in out and ("battery" in out or out.get("objective") == "energy"):
        why = "vehicle.battery" if "battery" in out else "objective: energy"
        raise r.fail("vehicle.power", f"{why} needs a power model: a table [[v, W], ...] "
                     "or {hover_w: W}")


def _block(cls, key):
    def read(r: _Reader, value, out: dict) -> None:
        out[key] = r.dataclass_block(value, key, cls)
    return read


_READERS = {
    "version": _read_version,
    "name": _read_name,
    "bounds": _read_bounds,
    "grid": _read_grid,
    "start": _read_start,
    "obstacles": _read_obstacles,
    "regions": _read_regions,
    "lines": _read_lines,
    "inspections": _read_inspections,
    "origin": _read_origin,
    "altitude": _read_altitude,
    "spec": _read_spec,
    "vehicle": _read_vehicle,
    "actions": _read_later("actions"),
    "stations": _read_later("stations"),
    "objective": lambda r, value, out: out.update(objective=read_objective(r, value)),
    "noise": _block(Noise, "noise"),
    "controller": _block(Controller, "controller"),
    "vehicles": lambda r, value, out: None,  # read by _team_workspace
    "team": _read_team_alone,
}
_REQUIRED = ["bounds", "grid", "start"]


def _validate(r: _Reader, ws: Workspace) -> None:
    xmin, ymin, xmax, ymax = ws.bounds
    for axis, extent in (("x", xmax - xmin), ("y", ymax - ymin)):
        cells = extent / ws.resolution
        if not math.isfinite(cells) or abs(cells - round(cells)) > 1e-9:
            raise r.fail(
                f"bounds.{axis}",
                f"extent {extent:g} is not a whole number of cells of {ws.resolution:g} "
                f"({cells:.6g}); change grid.resolution or the bounds",
            )
    x, y, _ = ws.start
    if not (xmin <= x <= xmax and ymin <= y <= ymax):
        raise r.fail("start", f"({x:g}, {y:g}) is outside the bounds")
    for o in ws.obstacles + ws.unknown:
        d = float(o.distance([(x, y)])[0])
        if d < o.safety_radius:
            raise r.fail(
                "start",
                f"({x:g}, {y:g}) is {d:.3g} m from '{o.name}', inside its safety radius "
                f"{o.safety_radius:g}; move the start",
            )
    c = ws.controller
    if ws.vehicle.v_cruise > ws.vehicle.v_max:
        raise r.fail("vehicle.v_cruise", f"{ws.vehicle.v_cruise:g} m/s is above v_max "
                     f"{ws.vehicle.v_max:g} m/s")
    if ws.power is not None and ws.power.speeds and ws.vehicle.v_cruise > ws.power.speeds[-1]:
        raise r.fail("vehicle.power", f"the table ends at {ws.power.speeds[-1]:g} m/s, below "
                     f"v_cruise {ws.vehicle.v_cruise:g} m/s; add a row for it")
    if c.t_max != AUTO and c.dt > c.t_max:
        raise r.fail("controller.dt", f"the step {c.dt:g} s is longer than t_max {c.t_max:g} s")
    if c.stall_window < c.dt:
        raise r.fail("controller.stall_window",
                     f"{c.stall_window:g} s is shorter than one step (dt {c.dt:g} s)")


def workspace_from_dict(data: Any, path: str = "<workspace>") -> Workspace:
    """Return the :class:`Workspace` described by a parsed YAML document.

    >>> ws = workspace_from_dict({"bounds": {"x": [0, 2], "y": [0, 2]},
    ...                           "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5}})
    >>> ws.shape
    (2, 2)
    """
    r = _Reader(path)
    if isinstance(data, dict) and "version" in data:
        _read_version(r, data["version"], {})  # before anything a later version may change
    if isinstance(data, dict) and "vehicles" in data:  # issue 24: a team
        r.mapping(data, "", list(_READERS), required=["bounds", "grid", "vehicles"])
        return _team_workspace(r, data)
    r.mapping(data, "", list(_READERS), required=_REQUIRED)
    out: dict[str, Any] = {}
    for key, reader in _READERS.items():  # fixed order: lines before inspections
        if key in data:
            reader(r, data[key], out)
    inspections = out.pop("_inspections", [])
    if inspections:
        out["regions"] = out.get("regions", ()) + _inspection_regions(
            r, inspections, out.get("obstacles", ()))
    _read_inspection_keys(r, out)
    _fold_tasks(out)
    ws = Workspace(path=path, name_keys=dict(r.names), given=frozenset(r.given), **out)
    _validate(r, ws)
    return ws


class _UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """libyaml's safe loader where present (sites with hundreds of obstacles load 10x
    faster), refusing a key given twice in one mapping instead of keeping the last."""


def _unique_mapping(loader, node, deep=False):
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        line = key_node.start_mark.line + 1
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, f"a key must be a name, not {type(key).__name__}",
                key_node.start_mark) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (lines {seen[key]} and {line})",
                key_node.start_mark)
        seen[key] = line
    mapping = loader.construct_mapping(node, deep=deep)
    for key_node, value_node in node.value:
        if (key_node.value == "name" and isinstance(value_node, yaml.ScalarNode)
                and not isinstance(mapping["name"], str)):
            mapping["name"] = Unquoted(value_node.value, mapping["name"])
    return mapping


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def load_workspace(path: str | Path, vehicle=None) -> Workspace:
    """Return the :class:`Workspace` in a YAML file; any problem is an :class:`InputError`.

    ``vehicle``, when given, maps the file's ``vehicle`` block (None when absent) to the
    block read instead (a drone profile under the file's own keys: ``--drone``)."""
    path = str(path)
    text = read_text(path, "workspace")
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else "YAML"
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise InputError(f"{path}: {where}: invalid YAML: {problem}") from None
    if data is None:
        what = "the file is empty" if not text.strip() else "the file holds no YAML value"
        raise InputError(f"{path}: {what}; a workspace needs at least bounds, grid and start")
    if vehicle is not None and isinstance(data, dict):
        data = {**data, "vehicle": vehicle(data.get("vehicle"))}
    return workspace_from_dict(data, path)


def as_workspace(workspace: Workspace | str | Path) -> Workspace:
    """Return ``workspace`` itself, or the workspace loaded from that path."""
    return workspace if isinstance(workspace, Workspace) else load_workspace(workspace)

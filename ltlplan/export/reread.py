"""What a written file says, read back by a reader other than the writer, and judged again.

Mission files carry lat/lon rounded to 7 decimals (about 1 cm): a waypoint 8 mm inside a
goal, or a leg passing 5 mm beyond a margin, may not survive that. So every file is read back
from its text with an independent parser (:mod:`json` for ``.plan``, GeoJSON and JSON,
pymavlink's ``mavwp`` for ``QGC WPL``, lxml for KML, :mod:`csv` for CSV), its coordinates
turned back into local metres, and the mission judged as the plan was
(:func:`~ltlplan.planning.acceptance.mission_verifies`: the word by Spot, the clearance,
the ending). Before writing, the points are put where their rounding puts them
(:func:`snap`), and where that breaks the mission each is nudged to the one of its four
neighbouring 7-decimal positions that is deepest in its goals and farthest from what it
keeps clear of.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, replace

import shapely

from ltlplan.export.geo import geodetic_to_enu, grid_neighbours, snapped
from ltlplan.paths.waypoints import Waypoint
from ltlplan.planning.acceptance import MissionSite, flight_order, mission_verifies
from ltlplan.workspace import Origin

Point2 = tuple[float, float]
CMD_NAV_WAYPOINT = 16


@dataclass(frozen=True)
class ReadBack:
    """A file's waypoints and way home (local metres) and its acceptance radii (none for
    the formats without them), as read from its text."""

    waypoints: tuple[Point2, ...]
    way: tuple[Point2, ...] = ()
    radii: tuple[float, ...] = ()
    #: each point's altitude above home (metres), waypoints then way home, as the file
    #: says it (AMSL formats less the origin's altitude); empty for CSV and JSON of a 2-D plan
    alts: tuple[float, ...] = ()


def _local(origin: Origin, latlon: Sequence[tuple[float, float]]) -> tuple[Point2, ...]:
    return tuple(geodetic_to_enu(lat, lon, origin.alt, origin)[:2] for lat, lon in latlon)


def _qgc(text: str, origin: Origin, n: int) -> ReadBack:
    items = json.loads(text)["mission"]["items"]
    wps = [it["params"] for it in items if it["command"] == CMD_NAV_WAYPOINT]
    pts = _local(origin, [(p[4], p[5]) for p in wps])
    return ReadBack(pts[:n], pts[n:], tuple(float(p[1]) for p in wps),
                    tuple(float(p[6]) for p in wps))


def wpl_items(text: str) -> list:
    """Return the mission items of a WPL text as pymavlink's loader reads them (it reads
    only files)."""
    from pymavlink import mavwp

    fd, name = tempfile.mkstemp(suffix=".waypoints")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        loader = mavwp.MAVWPLoader()
        loader.load(name)
    finally:
        os.unlink(name)
    return [loader.wp(i) for i in range(loader.count())]


def _wpl(text: str, origin: Origin, n: int) -> ReadBack:
    items = wpl_items(text)
    wps = [w for w in items[1:] if w.command == CMD_NAV_WAYPOINT]
    pts = _local(origin, [(w.x, w.y) for w in wps])
    return ReadBack(pts[:n], pts[n:], tuple(float(w.param2) for w in wps),
                    tuple(float(w.z) for w in wps))


def _geojson(text: str, origin: Origin, n: int) -> ReadBack:
    features = json.loads(text)["features"]
    wps = [f["geometry"]["coordinates"] for f in features
           if f["properties"].get("role") == "waypoint"]
    ending = [f["geometry"] for f in features if f["properties"].get("role") == "ending"]
    way = ending[0]["coordinates"][1:] if ending and ending[0]["type"] == "LineString" else []
    return ReadBack(_local(origin, [(c[1], c[0]) for c in wps]),
                    _local(origin, [(c[1], c[0]) for c in way]),
                    alts=tuple(float(c[2]) - origin.alt for c in [*wps, *way]))


def _kml(text: str, origin: Origin, n: int) -> ReadBack:
    from lxml import etree

    ns = {"k": "http://www.opengis.net/kml/2.2"}
    root = etree.fromstring(text.encode("utf-8"))

    def coords(el) -> list[tuple[float, float, float]]:
        raw = el.findtext(".//k:coordinates", namespaces=ns).split()
        return [(float(c.split(",")[1]), float(c.split(",")[0]), float(c.split(",")[2]))
                for c in raw]

    wps = [coords(pm)[0] for pm in root.iterfind("k:Document/k:Folder/k:Placemark", ns)]
    ending = [pm for pm in root.iterfind("k:Document/k:Placemark", ns)
              if pm.findtext("k:name", namespaces=ns) == "ending"]
    way = coords(ending[0])[1:] if ending else []
    return ReadBack(_local(origin, [c[:2] for c in wps]), _local(origin, [c[:2] for c in way]),
                    alts=tuple(c[2] - origin.alt for c in [*wps, *way]))


def _kmz(data: bytes, origin: Origin, n: int) -> ReadBack:
    """A DJI WPML KMZ's points in flying order (its waylines; the laps unrolled and the
    way home flown as waypoints, so all of them are ``waypoints`` here)."""
    import io
    import zipfile

    from lxml import etree

    ns = {"k": "http://www.opengis.net/kml/2.2"}
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        root = etree.fromstring(zf.read("wpmz/waylines.wpml"))
    marks = list(root.iterfind(".//k:Placemark", ns))
    raw = [pm.findtext("k:Point/k:coordinates", namespaces=ns).split(",") for pm in marks]
    wp = "{http://www.dji.com/wpmz/1.0.2}executeHeight"
    return ReadBack(_local(origin, [(float(c[1]), float(c[0])) for c in raw]),
                    alts=tuple(float(pm.findtext(wp)) for pm in marks))


def _csv(text: str, origin, n: int) -> ReadBack:
    rows = list(csv.DictReader(io.StringIO(text)))
    return ReadBack(tuple((float(r["x"]), float(r["y"])) for r in rows),
                    alts=tuple(float(r["z"]) for r in rows if "z" in r))


def _json(text: str, origin, n: int) -> ReadBack:
    rows = json.loads(text)
    return ReadBack(tuple((float(w["x"]), float(w["y"])) for w in rows),
                    alts=tuple(float(w["z"]) for w in rows if "z" in w))


READERS = {"qgc": _qgc, "wpl": _wpl, "geojson": _geojson, "kml": _kml, "csv": _csv,
           "json": _json, "kmz": _kmz}


def read_back(text: str | bytes, fmt: str, origin: Origin | None, n: int) -> ReadBack:
    """Return what the file ``text`` of format ``fmt`` says, ``n`` being its number of
    waypoints (the rest of a mission's NAV_WAYPOINTs are the way home).

    >>> read_back("x,y,labels,phase\\n1.5,2.0,a,prefix\\n", "csv", None, 1).waypoints
    ((1.5, 2.0),)
    """
    return READERS[fmt](text, origin, n)


def moved_to(waypoints: Sequence[Waypoint], points: Sequence[Point2]) -> list[Waypoint]:
    """Return the waypoints at ``points``, their labels and phases kept."""
    return [replace(w, x=float(p[0]), y=float(p[1])) for w, p in zip(waypoints, points,
                                                                     strict=True)]


def _signed(g, geom) -> float:
    """How far ``geom`` is inside ``g`` (its distance to the boundary), or minus how much
    of it is outside."""
    if g.covers(geom):
        return float(g.boundary.distance(geom))
    return -float(shapely.difference(geom, g).length or g.boundary.distance(geom))


def _score(site: MissionSite, was, now) -> float:
    """How robustly ``now`` (a point or a leg, moved) keeps what ``was`` has: its signed
    depth in the formula's regions holding on ``was`` (those it may need), its signed
    distance from those not touching ``was`` (those it may forbid), its clearance beyond
    what the mission keeps clear of; whichever is least."""
    scores = [float(shapely.distance(now, g) - r) for g, r in site.obstacles]
    for _, g, sign in site.regions:
        if sign >= 0 and g.covers(was):
            scores.append(_signed(g, now))
        elif sign <= 0 and not shapely.intersects(g, was):
            scores.append(float(shapely.distance(now, g)) if not shapely.intersects(g, now)
                          else -float(shapely.intersection(now, g).length or 1.0))
    return min(scores, default=0.0)


def _nudge(site: MissionSite, home: Point2, pts: list[Point2], order: list[int],
           origin: Origin) -> list[Point2]:
    """Each point moved to the 7-decimal neighbour that scores best (:func:`_score`) with
    the legs it is flown on, the others where they are (twice round, greedy)."""
    seq = [-1, *order]
    legs: list[set[int]] = [set() for _ in pts]
    for a, b in itertools.pairwise(seq):
        for k in (a, b):
            if k >= 0:
                legs[k].add((a, b))

    def at(k: int, chosen) -> Point2:
        return home if k < 0 else chosen[k]

    chosen = list(pts)
    options = [grid_neighbours(*p, origin) for p in pts]
    for _ in range(2):
        for k, p in enumerate(pts):
            def score(q, k=k, p=p) -> float:
                trial = {**dict(enumerate(chosen)), k: q}
                point = _score(site, shapely.Point(p), shapely.Point(q))
                near = [_score(site, _line(at(a, pts), at(b, pts)),
                               _line(at(a, trial), at(b, trial))) for a, b in legs[k]]
                return min([point, *near])
            chosen[k] = max(options[k], key=score)
    return chosen


def _line(p: Point2, q: Point2):
    return shapely.LineString([p, q]) if p != q else shapely.Point(p)


def snap(result, ending, waypoints: Sequence[Waypoint], way: Sequence[Point2], laps: int,
         origin: Origin) -> tuple[list[Waypoint], tuple[Point2, ...], str | None]:
    """Return the waypoints and way home where their written coordinates put them, nudged
    where that breaks the mission (:func:`_nudge`), and None, or the cause when even the
    nudged mission breaks it."""
    pts = [(w.x, w.y) for w in waypoints] + [tuple(p) for p in way]
    n = len(waypoints)
    near = snapped(pts, origin)
    cause = mission_verifies(result, ending, moved_to(waypoints, near[:n]), near[n:], laps)
    if cause is None:
        return moved_to(waypoints, near[:n]), tuple(near[n:]), None
    home = tuple(float(v) for v in result.workspace.start[:2])
    order = flight_order(waypoints, way, max(laps, 2))
    site = MissionSite(result, [home, *(pts[k] for k in order)])
    nudged = _nudge(site, home, pts, order, origin)
    wps = moved_to(waypoints, nudged[:n])
    return wps, tuple(nudged[n:]), mission_verifies(result, ending, wps, nudged[n:], laps)

"""Map features to a workspace: towers, lines and their spans, trees and areas, in the local
frame of an origin, with a start, a base and a spec that inspects every span.

:func:`import_site` returns the workspace as YAML text (PyYAML writes every value; each
feature's line carries a comment naming its source, ``# osm way 123, site.osm``) and what it
mapped; :func:`write_site` writes it atomically. Nothing here plans: ``ltlplan check`` on the
file written says whether the mission can be flown.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
import yaml
from shapely.geometry import LineString, Point
from shapely.geometry import Polygon as ShapelyPolygon

from ltlplan.exceptions import InputError
from ltlplan.gis.clearances import ClearanceTable, load_standoffs, load_table, parse_voltages
from ltlplan.gis.readers import Feature, read_features
from ltlplan.gis.views import mission, views
from ltlplan.interfaces.spot import name_is_plain_ap

__all__ = ["Defaults", "ImportResult", "import_site", "write_site"]

_NO_ALT = ("origin altitude not given: 0 m above sea level assumed; mission altitudes are "
           "relative to home, but give --origin LAT,LON,ALT for AMSL heights in GeoJSON and KML")
#: A name Spot reads as an AP but the workspace keeps for itself (the union of obstacles).
_RESERVED = {"obs"}


@dataclass(frozen=True)
class Defaults:
    """Sizes used where the map says nothing (metres)."""

    tower_radius: float = 3.0  # a lattice tower's footprint, half its base width
    pole_radius: float = 0.5
    tree_radius: float = 3.0  # a crown
    tree_buffer: float = 1.0
    area_buffer: float = 2.0  # woods, forests, buildings; substations add the line distance
    width: float = 3.0  # an inspection corridor's width
    #: beyond a tower's safety radius and half the width: the planner's inflation (about
    #: 0.3 m at the default noise) and a grid cell, so a span's ends stay clear of its towers
    standoff_margin: float = 1.5
    altitude: float = 30.0
    base_radius: float = 2.0
    #: a GeoJSON or KML tower belongs to a line when it lies this close to one of its vertices
    snap: float = 1.0


@dataclass(frozen=True)
class ImportResult:
    """The workspace written (``text``, and ``data`` as PyYAML reads it back), how many of
    each kind were mapped (``counts``), the tagged features skipped by tag (``skipped``) and
    the warnings."""

    text: str
    data: dict
    counts: dict[str, int]
    skipped: dict[str, int]
    warnings: tuple[str, ...] = ()

    def summary(self) -> str:
        """One line: what was mapped and what was skipped."""
        mapped = ", ".join(f"{n} {k if n != 1 else k[:-1]}" for k, n in self.counts.items())
        total = sum(self.skipped.values())
        tags = ", ".join(f"{k} {n}" for k, n in sorted(self.skipped.items(),
                                                          key=lambda kv: (-kv[1], kv[0])))
        features = "feature" if total == 1 else "features"
        return f"imported {mapped}; skipped {total} {features}" + (f" ({tags})" if total else "")

    def to_dict(self) -> dict:
        return {"schema": "ltlplan.import/1", "counts": self.counts, "skipped": self.skipped,
                "warnings": list(self.warnings)}


# ================================================================ features to local shapes


def _kind(f: Feature) -> str | None:
    """Return what a feature becomes: support, tree, line, area, or None (skipped)."""
    t, geom = f.tags, f.geometry.geom_type
    if geom == "Point":
        if t.get("power") in ("tower", "pole"):
            return "support"
        return "tree" if t.get("natural") == "tree" else None
    if geom in ("LineString", "MultiLineString"):
        return "line" if t.get("power") in ("line", "minor_line") else None
    area = (t.get("natural") == "wood" or t.get("landuse") == "forest"
            or t.get("power") == "substation" or t.get("building", "no") != "no")
    return "area" if area and geom in ("Polygon", "MultiPolygon") else None


def _skip_key(f: Feature) -> str:
    for key in ("power", "natural", "landuse", "building", "highway", "waterway", "amenity"):
        if key in f.tags:
            return f"{key}={f.tags[key]}"
    return f.geometry.geom_type.lower()


class _Frame:
    """The local east-north frame (metres) at a geodetic origin, by pymap3d (ENU, WGS84)."""

    def __init__(self, lat: float, lon: float, alt: float) -> None:
        self.lat, self.lon, self.alt = lat, lon, alt

    def _enu(self, lonlat: np.ndarray) -> np.ndarray:
        import pymap3d

        e, n, _ = pymap3d.geodetic2enu(lonlat[:, 1], lonlat[:, 0], np.full(len(lonlat),
                                       self.alt), self.lat, self.lon, self.alt)
        return np.column_stack([np.asarray(e, dtype=float), np.asarray(n, dtype=float)])

    def local(self, geom):
        """Return a lon/lat geometry in local metres."""
        return shapely.transform(geom, self._enu)


def _origin(features: list[Feature], given) -> tuple[tuple[float, float, float], list[str]]:
    """Return (lat, lon, alt): ``given``, else the centre of the mapped features' box."""
    if given is not None:
        lat, lon, *alt = given
        if alt:
            return (float(lat), float(lon), float(alt[0])), []
        return (float(lat), float(lon), 0.0), [_NO_ALT]
    lon0, lat0, lon1, lat1 = shapely.GeometryCollection([f.geometry for f in features]).bounds
    return (round((lat0 + lat1) / 2, 7), round((lon0 + lon1) / 2, 7), 0.0), [_NO_ALT]


def _number(value: str | None) -> float | None:
    m = re.match(r"\s*([0-9]+(?:\.[0-9]+)?)\s*(m)?\s*$", value or "")
    return float(m.group(1)) if m else None


# ================================================================ names


class _Names:
    """Unique AP names: lower case, ``[a-z_][a-z0-9_]*``, never ``obs`` nor a word Spot reads
    as an operator or a constant inside a formula (``xor``, ``true``, ``first_match``)."""

    def __init__(self) -> None:
        self.used: set[str] = set()

    @staticmethod
    def clean(text: str) -> str:
        """Return ``text`` as an AP stem (may be empty).

        >>> _Names.clean("Line 110 kV Nord-Süd"), _Names.clean("T 12")
        ('line_110_kv_nord_s_d', 't_12')
        """
        return re.sub(r"_+", "_", re.sub(r"[^a-z0-9]", "_", text.lower())).strip("_")

    def take(self, f: Feature, kind: str, suffixes: tuple[str, ...] = ()) -> str:
        """Return a new name for a feature (from ``name``, ``ref``, else ``kind_<id>``);
        ``suffixes`` are names derived from it that must be free as well."""
        stem = self.clean(f.tags.get("name") or f.tags.get("ref") or "")
        if not stem:
            ids = re.findall(r"[A-Za-z0-9]+", f.ident)
            stem = f"{kind}_{self.clean(ids[-1] if ids else 'x')}"
        # Spot is asked, not a list of its words: `kind_` before a plain stem keeps it plain
        if stem[0].isdigit() or stem in _RESERVED or not name_is_plain_ap(stem):
            stem = f"{kind}_{stem}"
        name, k = stem, 1
        while any(n in self.used for n in (name, *(name + s for s in suffixes))):
            k += 1
            name = f"{stem}_{k}"
        self.used.update((name, *(name + s for s in suffixes)))
        return name


# ================================================================ the mapped site


@dataclass
class _Line:
    name: str
    feature: Feature
    points: list[tuple[float, float]]
    clearance: float
    supports: list[_Support] = field(default_factory=list)  # in order along the line
    #: the drone stand-off of its voltage (never below ``clearance``)
    drone: float = 0.0


@dataclass
class _Support:
    name: str
    feature: Feature
    xy: tuple[float, float]
    radius: float
    safety: float = 0.0
    along: dict[str, float] = field(default_factory=dict)  # line name -> metres along it


def _line_clearance(f: Feature, table: ClearanceTable, warnings: list[str]) -> float:
    volts = parse_voltages(f.tags.get("voltage"))
    found = table.lookup(max(volts)) if volts else None
    if found is None:
        why = (f"voltage {max(volts) / 1000:g} kV is above the table" if volts
               else "no voltage tag")
        warnings.append(f"{f.file}: {f.source}: {why}; using the table's largest distance "
                        f"{table.largest:g} m ({table.standard})")
        return table.largest
    return found


def _lines(items, frame: _Frame, names: _Names, table, warnings,
           standoffs: ClearanceTable | None = None) -> list[_Line]:
    lines = []
    for f in items:
        geom = frame.local(f.geometry)
        parts = shapely.get_parts(shapely.line_merge(geom) if geom.geom_type != "LineString"
                                  else geom)
        clearance = _line_clearance(f, table, warnings)
        drone = clearance
        if standoffs is not None:  # a voltage the table lacks was warned of just above
            volts = parse_voltages(f.tags.get("voltage"))
            found = standoffs.lookup(max(volts)) if volts else None
            drone = max(clearance, standoffs.largest if found is None else found)
        for part in parts:
            # rounded as written, so that spans' fractions are those of the line read back
            pts = [tuple(_xy(p)) for p in shapely.get_coordinates(part)]
            if len(pts) >= 2 and part.length > 0:
                lines.append(_Line(names.take(f, "line"), f, pts, clearance, drone=drone))
    return lines


def _supports(items, frame: _Frame, names: _Names, defaults: Defaults) -> list[_Support]:
    out = []
    for f in items:
        p = frame.local(f.geometry)
        size = _number(f.tags.get("width")) or _number(f.tags.get("diameter"))
        pole = f.tags.get("power") == "pole"
        radius = size / 2 if size else (defaults.pole_radius if pole else defaults.tower_radius)
        out.append(_Support(names.take(f, "pole" if pole else "tower"), f, tuple(_xy((p.x, p.y))),
                            radius))
    return out


def _attach(lines: list[_Line], supports: list[_Support], defaults: Defaults,
            table: ClearanceTable, warnings: list[str]) -> None:
    """Put each support on the lines it carries (one of the line's OSM nodes, else within
    ``snap`` of a vertex), ordered along each line; set its safety radius from the highest
    clearance of those lines."""
    for line in lines:
        vertices = np.asarray(line.points)
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(vertices, axis=0).T))])
        node_ids = line.feature.nodes if line.feature.file else ()
        for s in supports:
            k = -1
            if s.feature.nodes and node_ids and s.feature.file == line.feature.file:
                k = next((i for i, n in enumerate(node_ids) if n == s.feature.nodes[0]), -1)
            if k < 0 or k >= len(vertices):
                d = np.hypot(*(vertices - s.xy).T)
                k = int(d.argmin()) if d.min() <= defaults.snap else -1
            if k >= 0:
                s.along[line.name] = float(along[k])
                line.supports.append(s)
        line.supports.sort(key=lambda s, name=line.name: s.along[name])
    by_name = {line.name: line for line in lines}
    for s in supports:
        if s.along:
            s.safety = s.radius + max(by_name[n].clearance for n in s.along)
        else:
            s.safety = s.radius + table.largest
            warnings.append(f"{s.feature.file}: {s.feature.source}: {s.name} carries no line "
                            f"of the files; its safety radius uses the table's largest "
                            f"distance {table.largest:g} m")


def _area_parts(geom) -> list[ShapelyPolygon]:
    """Return hole-free polygons whose union is the (made valid) area: each hole is cut
    open by a vertical line through it, since an obstacle polygon has one ring."""
    geom = shapely.make_valid(geom)
    todo = [g for g in shapely.get_parts(geom) if g.geom_type == "Polygon" and g.area > 0]
    out = []
    while todo:
        poly = todo.pop()
        if not poly.interiors:
            out.append(shapely.normalize(shapely.remove_repeated_points(poly, 1e-6)))
            continue
        x = poly.interiors[0].centroid.x
        y0, y1 = poly.bounds[1] - 1.0, poly.bounds[3] + 1.0
        halves = [shapely.box(poly.bounds[0] - 1, y0, x, y1),
                  shapely.box(x, y0, poly.bounds[2] + 1, y1)]
        for half in halves:
            piece = poly.intersection(half)
            todo.extend(g for g in shapely.get_parts(piece)
                        if g.geom_type == "Polygon" and g.area > 0)
    return sorted(out, key=lambda p: (round(p.bounds[0], 3), round(p.bounds[1], 3)))


def _area_kind(f: Feature) -> str:
    t = f.tags
    if t.get("power") == "substation":
        return "substation"
    if t.get("natural") == "wood":
        return "wood"
    return "forest" if t.get("landuse") == "forest" else "building"


def _areas(items, frame, names: _Names, defaults: Defaults, table) -> list[tuple]:
    """Return (name, polygon, buffer, feature) per hole-free part of each area."""
    out = []
    for f in items:
        kind = _area_kind(f)
        buffer = defaults.area_buffer
        if kind == "substation":
            volts = parse_voltages(f.tags.get("voltage"))
            buffer += (table.lookup(max(volts)) if volts else None) or table.largest
        for part in _area_parts(frame.local(f.geometry)):
            out.append((names.take(f, kind), part, buffer, f))
    return out


def _trees(items, frame, names: _Names, defaults: Defaults) -> list[tuple]:
    out = []
    for f in items:
        p = frame.local(f.geometry)
        crown = _number(f.tags.get("diameter_crown"))
        radius = crown / 2 if crown else defaults.tree_radius
        out.append((names.take(f, "tree"), (p.x, p.y), radius, radius + defaults.tree_buffer, f))
    return out


@dataclass(frozen=True)
class _Span:
    line: _Line
    k: int
    a: _Support
    b: _Support
    standoff: float
    width: float


def _spans(lines: list[_Line], names: _Names, defaults: Defaults, standoff: float | None,
           width: float, warnings: list[str]) -> list[_Span]:
    """Return the spans between consecutive supports of each line, in line order."""
    out = []
    for line in lines:
        sup = line.supports
        if len(sup) < 2:
            warnings.append(f"{line.feature.file}: {line.feature.source}: {line.name} has "
                            f"{len(sup)} tower(s) or pole(s) on it, so no span to inspect")
            continue
        # the drone's stand-off from each tower's body, and the towers' safety radii
        worst = max(max(s.safety for s in sup), max(s.radius + line.drone for s in sup))
        off = standoff if standoff is not None else math.ceil(
            2 * (worst + width / 2 + defaults.standoff_margin)) / 2
        if off - width / 2 <= worst:
            warnings.append(f"{line.name}: stand-off {off:g} m brings the corridors within "
                            f"{worst:g} m of a tower: their ends may be unreachable")
        k = 0
        for a, b in itertools.pairwise(sup):
            if b.along[line.name] - a.along[line.name] < 2 * width:
                warnings.append(f"{line.name}: the span {a.name}-{b.name} is shorter than "
                                f"twice the corridor width; not inspected")
                continue
            k += 1
            for side in ("left", "right"):
                names.used.update(f"{line.name}_s{k}_{side}{s}" for s in ("", "_start", "_end"))
            out.append(_Span(line, k, a, b, off, width))
    return out


def _local_extent(lines, supports, trees, areas, spans) -> tuple[float, ...]:
    geoms = [LineString(li.points) for li in lines]
    geoms += [Point(s.xy).buffer(s.safety) for s in supports]
    geoms += [Point(t[1]).buffer(t[3]) for t in trees]
    geoms += [a[1].buffer(a[2]) for a in areas]
    geoms += [LineString(sp.line.points).buffer(sp.standoff + sp.width) for sp in spans]
    return shapely.GeometryCollection(geoms).bounds


def _default_resolution(width: float) -> float:
    """Return a third of the corridor width rounded down to three significant digits: never
    coarser than a third, and a short decimal whose multiples are exact to write.

    >>> _default_resolution(2.0), _default_resolution(3.0), _default_resolution(0.05)
    (0.666, 1.0, 0.0166)
    """
    third = width / 3
    exp = math.floor(math.log10(third)) - 2
    digits = math.floor(third / 10.0**exp + 1e-9)  # 1e-9: 3 / 3 / 0.01 is 99.99...
    return float(f"{digits}e{exp}")


def _multiple(k: int, resolution: float) -> float:
    """Return ``k * resolution`` as the bounds write it: rounded to 6 decimals when that keeps
    it ``k`` cells from 0 (so that the reader finds a whole number of cells between two
    corners), else in full (a resolution such as 1/3 has no short multiple).

    >>> _multiple(-155, 0.666), _multiple(3, 1 / 3)
    (-103.23, 1.0)
    """
    value = k * resolution
    short = round(value, 6)
    # the reader allows 1e-9 cells of error over an extent: 1e-10 at each corner is safe
    return (short if abs(short / resolution - k) < 1e-10 else value) + 0.0  # no -0.0


def _bounds(extent, resolution: float, pad: float) -> tuple[float, float, float, float]:
    """Return the extent grown by ``pad`` with its corners on multiples of the resolution."""
    x0, y0, x1, y1 = extent
    lo = [_multiple(math.floor((v - pad) / resolution), resolution) for v in (x0, y0)]
    hi = [_multiple(math.ceil((v + pad) / resolution), resolution) for v in (x1, y1)]
    return (lo[0], lo[1], hi[0], hi[1])


@dataclass(frozen=True)
class _Anchor:
    """What the base is put beside: a point, the safety radius round it, the heading that
    points away from its line, its name in messages and its feature."""

    xy: tuple[float, float]
    safety: float
    heading: float
    label: str
    feature: Feature


def _anchor(lines: list[_Line], supports: list[_Support]) -> _Anchor:
    """Return the first tower of the first line that has one (else the first support, else
    the first vertex of the first line: a line mapped without its towers)."""
    first = next((li.supports[0] for li in lines if li.supports), None)
    first = first or (supports[0] if supports else None)
    if first is None:
        (ax, ay), (bx, by) = lines[0].points[:2]
        heading = math.atan2(ay - by, ax - bx)  # behind the line's start, off its end
        return _Anchor(lines[0].points[0], lines[0].clearance, heading,
                       f"the first vertex of {lines[0].name}", lines[0].feature)
    line = next((li for li in lines if first in li.supports), None)
    heading = 0.0
    if line is not None:
        pts = np.asarray(line.points)
        k = int(np.hypot(*(pts - first.xy).T).argmin())
        other = pts[k + 1] if k + 1 < len(pts) else pts[k - 1]
        heading = math.atan2(first.xy[1] - other[1], first.xy[0] - other[0])
    return _Anchor(first.xy, first.safety, heading, first.name, first.feature)


def _base(anchor: _Anchor, obstacles, defaults: Defaults, bounds, resolution: float):
    """Return the base's centre: beside the anchor, behind it along its line if clear, else
    turning around it, at least ``base_radius`` plus two cells beyond every safety radius."""
    need = defaults.base_radius + 2 * resolution + 1.0
    x0, y0, x1, y1 = bounds
    for ring in range(1, 6):
        dist = anchor.safety + need * ring
        for turn in range(16):
            a = anchor.heading + (turn + 1) // 2 * (1 if turn % 2 else -1) * math.pi / 8
            c = (anchor.xy[0] + dist * math.cos(a), anchor.xy[1] + dist * math.sin(a))
            inside = x0 + need <= c[0] <= x1 - need and y0 + need <= c[1] <= y1 - need
            if inside and all(float(shapely.distance(Point(c), g)) >= r + need
                              for g, r in obstacles):
                return c
    raise InputError(f"{anchor.feature.file}: {anchor.feature.source}: no clear place for "
                     f"the base beside {anchor.label}; give the site more room")


# ================================================================ the workspace as YAML


def _flow(value) -> str:
    """Return ``value`` as one line of flow-style YAML (PyYAML writes it)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=10**9, sort_keys=False,
                          allow_unicode=True)
    return text.removesuffix("...\n").strip()


def _xy(p) -> list[float]:
    return [round(float(p[0]), 4) + 0.0, round(float(p[1]), 4) + 0.0]  # no -0.0


def _comment(f: Feature, name: str | None = None) -> str:
    """Return where a feature came from, with the name it was given when its AP ``name``
    differs from it (the workspace has no other place for a display name).

    >>> _comment(Feature({"name": "xor"}, None, "osm node 7", "7", "/a/site.osm"), "tower_xor")
    'osm node 7, site.osm, named "xor"'
    """
    text = f"{f.source}, {Path(f.file).name}"
    given = f.tags.get("name") or f.tags.get("ref")
    if name is not None and given and given != name:
        text += f", named {json.dumps(given, ensure_ascii=False)}"  # quoted, one line
    return text


def _spec(spans: list[_Span]) -> str:
    """Inspect every span (its left corridor) in line order, then return to base."""
    tail = "F base"
    for sp in reversed(spans):
        n = f"{sp.line.name}_s{sp.k}_left"
        tail = f"F ({n}_start & ({n} U ({n}_end & {tail})))"
    return f"G !obs & {tail}"


def _items(lines, spans, supports, trees, areas, base_r) -> dict[str, list[tuple]]:
    """Return the workspace's lists as (item, comment) pairs."""
    out: dict[str, list[tuple]] = {"lines": [], "inspections": [], "obstacles": []}
    for li in lines:
        out["lines"].append(({"name": li.name, "points": [_xy(p) for p in li.points],
                              "clearance": li.clearance}, _comment(li.feature, li.name)))
    for sp in spans:
        length = LineString(sp.line.points).length
        lo, hi = sp.a.along[sp.line.name] / length, sp.b.along[sp.line.name] / length
        for side in ("left", "right"):
            out["inspections"].append(({
                "name": f"{sp.line.name}_s{sp.k}_{side}", "line": sp.line.name,
                "from": round(lo, 9), "to": round(hi, 9), "standoff": sp.standoff,
                "side": side, "width": sp.width},
                f"span {sp.a.name}-{sp.b.name}: {_comment(sp.a.feature)} to "
                + sp.b.feature.source))
    for s in supports:
        out["obstacles"].append(({"name": s.name, "center": _xy(s.xy), "radius": s.radius,
                                  "safety_radius": round(s.safety, 4)},
                                 _comment(s.feature, s.name)))
    for name, xy, radius, safety, f in trees:
        out["obstacles"].append(({"name": name, "center": _xy(xy), "radius": radius,
                                  "safety_radius": safety}, _comment(f, name)))
    for name, poly, buffer, f in areas:
        ring = shapely.get_coordinates(poly.exterior)[:-1]
        out["obstacles"].append(({"name": name, "polygon": [_xy(p) for p in ring],
                                  "safety_buffer": buffer}, _comment(f, name)))
    return out


def _render(head: dict, lists: dict[str, list[tuple]], tail: dict, header: list[str]) -> str:
    rows = [f"# {h}" for h in header]
    rows += [f"{k}: {_flow(v)}" for k, v in head.items()]
    for key, items in lists.items():
        if items:
            rows.append(f"{key}:")
            rows += [f"  - {_flow(item)}  # {comment}" for item, comment in items]
    rows += [f"{k}: {_flow(v)}" for k, v in tail.items()]
    return "\n".join(rows) + "\n"


def _features(paths, chosen=None) -> tuple[dict[str, list[Feature]], Counter]:
    """Return the features of every file (or the ``chosen`` ones) by kind, and the skipped
    ones counted by tag."""
    if not paths:
        raise InputError("import: give at least one file")
    kinds: dict[str, list[Feature]] = {"support": [], "tree": [], "line": [], "area": []}
    skipped: Counter = Counter()
    every = (f for path in paths for f in read_features(path))
    for f in every if chosen is None else chosen:
        kind = _kind(f)
        if kind is None:
            skipped[_skip_key(f)] += 1
        else:
            kinds[kind].append(f)
    if not kinds["line"] and not kinds["support"]:
        found = ", ".join(f"{k} {n}" for k, n in skipped.most_common(5)) or "nothing tagged"
        raise InputError(f"{', '.join(map(str, paths))}: no power line, tower or pole to "
                         f"import (found: {found}); select power=line|minor_line|tower|pole")
    return kinds, skipped


def _stations(given, frame: _Frame, obstacles, defaults: Defaults) -> list[tuple]:
    """Return (name, xy) of each ``--station LAT,LON``: clear of every obstacle by the
    base's room, else an InputError naming it."""
    out = []
    for k, (lat, lon, *_) in enumerate(given, start=1):
        p = frame.local(Point(float(lon), float(lat)))
        need = defaults.base_radius + 1.0
        for g, r in obstacles:
            if float(shapely.distance(p, g)) < r + need:
                raise InputError(f"--station {lat:g},{lon:g}: within {r + need:g} m of an "
                                 "obstacle (its safety distance and the landing site's room); "
                                 "move it")
        out.append((f"station_{k}", (p.x, p.y)))
    return out


def _regions(base, anchor, stations, found, defaults: Defaults) -> list[tuple]:
    """The regions written: the base, the stations, the towers' views."""
    out = [({"name": "base", "disc": {"center": _xy(base), "radius": defaults.base_radius}},
            f"beside {anchor.label}")]
    out += [({"name": n, "disc": {"center": _xy(xy), "radius": defaults.base_radius}},
             "a station given with --station") for n, xy in stations]
    out += [({"name": v.name, "disc": {"center": list(v.center), "radius": v.radius}},
             f"view of {v.tower}, {v.side} of {v.line}") for v in found]
    return out


def _header(paths, table, note: str, spans, found, clearances) -> list[str]:
    """The comment lines that open the workspace: sources, tables, what the spec does."""
    header = [f"Imported by `ltlplan import` from {', '.join(Path(str(p)).name for p in paths)}",
              f"clearances: {table.standard} ({table.path})",
              note or ("spec: every span's left corridor in line order, then base; the "
                       "right ones are <line>_s<k>_right" if spans
                       else "spec: no span between two supports: base")]
    if found:
        header.insert(2, f"drone stand-off: {load_standoffs(clearances).standard}; views "
                      "<tower>_view_left|right")
    return header


def _lift(head: dict, lists, mapped, heights, resolution, warnings) -> None:
    """Write the heights of a 3-D import (``heights`` its rules; None: a 2-D site) and its
    flight band (ten metres above the tallest top) in place of the export altitude."""
    if heights is None:
        return
    from ltlplan.gis.heights import lift, trees_and_areas

    lines, supports, trees, areas = mapped
    tallest = lift(lists, lines, supports, heights)
    trees_and_areas(lists, {t[0]: t[4] for t in trees} | {a[0]: a[3] for a in areas})
    if head["altitude"] != Defaults().altitude:
        warnings.append("--altitude is the 2-D export altitude: a 3-D site's waypoints "
                        "carry their own; ignored")
    step = max(1.0, resolution)
    head["altitude"] = {"min": step, "max": step * math.ceil((tallest + 10.0) / step),
                        "resolution": step}


def import_site(paths, origin=None, altitude: float | None = None,
                resolution: float | None = None, clearances: str | Path | None = None,
                standoff: float | None = None, width: float | None = None,
                defaults: Defaults = Defaults(), drone: str | None = None,
                stations: tuple = (), features=None, heights=None) -> ImportResult:
    """Return the workspace of the power infrastructure in GIS files (merged into one site).

    ``origin`` is (lat, lon) or (lat, lon, alt) (default: the features' centre, alt 0 with a
    warning); ``resolution`` defaults to a third of the corridor ``width``; ``clearances`` is a
    table file replacing the shipped one (its ``drone_standoff`` table, when it has one, the
    drone stand-offs). Each tower gets view regions and a photo action, stations (the start,
    then each (lat, lon) of ``stations``) and the spec photographing every tower; ``drone``
    names a profile whose vehicle keys are written. ``features`` (default: every feature of
    the files) are the :class:`~ltlplan.gis.readers.Feature` of the files to map, when a
    caller maps a part of them (a campaign's line sections); ``heights`` (rules,
    :mod:`ltlplan.gis.heights`) makes the site 3-D. Bad files are an
    :class:`InputError` naming the file and the feature; the workspace text is checked by the workspace reader before it is
    returned, so what :func:`write_site` writes always loads.
    """
    from ltlplan.spec.formula import resolve_spec
    from ltlplan.workspace import workspace_from_dict

    kinds, skipped = _features([str(p) for p in paths], features)
    width = width or defaults.width
    # half the width is the most a corridor allows; a third lets the conservative labels
    # find whole cells along a corridor at any heading, so no refinement is needed
    resolution = resolution or _default_resolution(width)
    warnings: list[str] = []
    if resolution > width / 2:
        warnings.append(f"resolution {resolution:g} m is above half the corridor width "
                        f"({width / 2:g} m): the corridors may have no whole cell")
    (lat, lon, alt), notes = _origin([f for fs in kinds.values() for f in fs], origin)
    warnings += notes
    frame, names, table = _Frame(lat, lon, alt), _Names(), load_table(clearances)
    names.used.update(["base", *(f"station_{k}" for k in range(1, len(stations) + 1))])
    lines = _lines(kinds["line"], frame, names, table, warnings, load_standoffs(clearances))
    supports = _supports(kinds["support"], frame, names, defaults)
    if not lines and not supports:  # every line had fewer than two distinct points
        f = kinds["line"][0]
        raise InputError(f"{f.file}: {f.source}: the line has fewer than two distinct points "
                         "and no tower or pole is given; nothing to import")
    _attach(lines, supports, defaults, table, warnings)
    spans = _spans(lines, names, defaults, standoff, width, warnings)
    trees = _trees(kinds["tree"], frame, names, defaults)
    areas = _areas(kinds["area"], frame, names, defaults, table)
    extent = _local_extent(lines, supports, trees, areas, spans)
    pad = defaults.base_radius * 2 + (spans[0].standoff if spans else 10.0) + 4 * resolution
    x0, y0, x1, y1 = _bounds(extent, resolution, pad)
    obstacles = ([(LineString(li.points), li.clearance) for li in lines]
                 + [(Point(s.xy), s.safety) for s in supports]
                 + [(Point(t[1]), t[3]) for t in trees] + [(a[1], a[2]) for a in areas])
    anchor = _anchor(lines, supports)
    base = _base(anchor, obstacles, defaults, (x0, y0, x1, y1), resolution)
    given = _stations(stations, frame, obstacles, defaults)
    found = views(lines, spans, obstacles, names, warnings)
    plan = mission(found, names, ["base", *(n for n, _ in given)], drone, warnings)
    head = {"version": 1, "name": Path(str(paths[0])).name.split(".")[0],
            "origin": {"lat": lat, "lon": lon, "alt": alt},
            "altitude": float(altitude if altitude is not None else defaults.altitude),
            "bounds": {"x": [x0, x1], "y": [y0, y1]},
            # the mask keeps the band the bounds give round the data along the whole line,
            # not the empty square round a long one (the scale issue's grid mask)
            "grid": {"resolution": resolution, "connectivity": 8,
                     "mask": {"buffer": round(pad, 3)}},
            "start": {"x": round(base[0], 4), "y": round(base[1], 4), "theta": 0.0}}
    lists = _items(lines, spans, supports, trees, areas, defaults.base_radius)
    _lift(head, lists, (lines, supports, trees, areas), heights, resolution, warnings)
    lists["regions"] = _regions(base, anchor, given, found, defaults)
    lists.update(plan.lists)
    tail = ({"vehicle": plan.vehicle} if plan.vehicle else {}) | {
        "spec": plan.spec or _spec(spans)}
    text = _render(head, lists, tail, _header(paths, table, plan.note, spans, found, clearances))
    data = yaml.safe_load(text)
    # what check and plan read first: the names as APs and the spec, so that a name Spot
    # cannot read is this function's bug, never the user's first `check`
    resolve_spec(workspace_from_dict(data, "<imported workspace>"))
    poles = sum(s.feature.tags.get("power") == "pole" for s in supports)
    counts = {"lines": len(lines), "towers": len(supports) - poles, "poles": poles,
              "spans": len(spans), "trees": len(trees), "areas": len(areas)}
    return ImportResult(text, data, counts, dict(skipped), tuple(warnings))


def write_site(result: ImportResult, output: str | Path) -> Path:
    """Write the workspace text to ``output`` atomically; return the path."""
    from ltlplan.export.files import write_atomic

    return write_atomic(output, result.text)

"""GIS files in, :class:`Feature` values out: OSM XML, Overpass JSON, GeoJSON and KML.

Every reader returns the same plain values: a feature's tags (OSM tags, GeoJSON properties,
KML ExtendedData), its geometry as a shapely geometry in WGS84 (lon, lat) degrees, where it
came from, and for OSM the node ids along it (a tower belongs to a line when it is one of the
line's nodes). OSM XML is read by osmium, which also assembles areas from closed ways and
multipolygon relations; Overpass JSON is the same OSM data as JSON, so it is handed to osmium
as OSM objects. GeoJSON is ``json`` and shapely, KML is fastkml.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import shapely
from shapely.geometry import shape

from ltlplan.exceptions import InputError
from ltlplan.textfile import read_text, sniff_text

__all__ = ["FORMATS", "Feature", "detect_format", "read_features"]

#: The formats read, by name, with the suffixes that name them.
FORMATS = {"osm": (".osm", ".xml"), "overpass": (), "geojson": (".geojson",), "kml": (".kml",)}


@dataclass(frozen=True)
class Feature:
    """One map feature: ``tags``, ``geometry`` (shapely, lon/lat degrees), ``source`` (``osm
    way 123``, ``geojson feature way/123``, ``kml placemark T1``), ``ident`` (its id, for a
    name of last resort), ``nodes`` (OSM node ids, one per vertex; empty elsewhere), ``file``."""

    tags: dict
    geometry: object
    source: str
    ident: str
    file: str
    nodes: tuple[int, ...] = ()


def _fail(path: str, where: str, message: str) -> InputError:
    return InputError(f"{path}: {where}: {message}")


def detect_format(path: str | Path, head: bytes) -> str:
    """Return the format of a file from its suffix, else from its first bytes.

    >>> detect_format("site.json", b'{"version": 0.6, "elements": []}')
    'overpass'
    >>> detect_format("x", b'<?xml version="1.0"?><kml xmlns="...">')
    'kml'
    """
    suffix = Path(path).suffix.lower()
    text = sniff_text(head).lstrip(" \t\r\n")
    if text.startswith("{"):
        return "overpass" if re.search(r'"elements"\s*:', text) else "geojson"
    if text.startswith("<"):
        for name in ("osm", "kml"):
            if re.search(rf"<({name}|[A-Za-z0-9]+:{name})[\s>]", text):
                return name
    for name, suffixes in FORMATS.items():
        if suffix in suffixes:
            return name
    raise InputError(f"{path}: not one of the formats read (OSM XML .osm, Overpass JSON, "
                     "GeoJSON, KML); export the site in one of them")


def read_features(path: str | Path) -> list[Feature]:
    """Return the features of one file, in file order; an :class:`InputError` names the file
    (and the feature) when it is not one of the formats or its coordinates are not WGS84."""
    path = str(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as err:
        raise InputError(f"{path}: cannot read: {err.strerror}") from None
    fmt = detect_format(path, head)
    features = {"osm": _read_osm_xml, "overpass": _read_overpass, "geojson": _read_geojson,
                "kml": _read_kml}[fmt](path)
    for f in features:
        _check_wgs84(f)
    return features


def _check_wgs84(f: Feature) -> None:
    xy = shapely.get_coordinates(f.geometry)
    if len(xy) == 0:
        return
    lon, lat = xy[:, 0], xy[:, 1]
    bad = ~((abs(lon) <= 180.0) & (abs(lat) <= 90.0))
    if bad.any():
        x, y = xy[bad.argmax()]
        raise _fail(f.file, f.source, f"coordinates ({x:g}, {y:g}) are not WGS84 longitude, "
                    "latitude in degrees; export the file in EPSG:4326")


# ================================================================ OSM (osmium)


def _osmium():
    import osmium

    return osmium


def _osm_features(path: str, source_file: str) -> list[Feature]:
    """Return the tagged nodes, the ways that are lines and the areas of an OSM file."""
    osmium = _osmium()
    wkb = osmium.geom.WKBFactory()
    out = []
    for o in osmium.FileProcessor(path).with_areas():
        tags = dict(o.tags)
        if not tags:
            continue
        if o.is_node():
            out.append(Feature(tags, shapely.Point(o.location.lon, o.location.lat),
                               f"osm node {o.id}", str(o.id), source_file, (o.id,)))
        elif o.is_way() and not (o.is_closed() and not _is_line_tagged(tags)):
            coords = [(n.location.lon, n.location.lat) for n in o.nodes]
            out.append(Feature(tags, shapely.LineString(coords), f"osm way {o.id}", str(o.id),
                               source_file, tuple(n.ref for n in o.nodes)))
        elif o.is_area() and not _is_line_tagged(tags):
            kind = "way" if o.from_way() else "relation"
            out.append(Feature(tags, shapely.from_wkb(wkb.create_multipolygon(o)),
                               f"osm {kind} {o.orig_id()}", str(o.orig_id()), source_file))
    return out


def _is_line_tagged(tags: dict) -> bool:
    return tags.get("power") in ("line", "minor_line", "cable")


def _read_osm_xml(path: str) -> list[Feature]:
    try:
        return _osm_features(path, path)
    except RuntimeError as err:  # osmium reports a file it cannot parse so
        raise InputError(f"{path}: not a readable OSM XML file ({err})") from None


def _load_json(path: str):
    try:
        return json.loads(read_text(path, "JSON file"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"{path}: not valid JSON ({err})") from None


def _read_overpass(path: str) -> list[Feature]:
    """Overpass JSON (``out body``, ``out geom`` or ``out skel``): written out as OSM objects
    through osmium, then read as an OSM file, so that both OSM forms map the same way."""
    data = _load_json(path)
    elements = data.get("elements") if isinstance(data, dict) else None
    if not isinstance(elements, list):
        raise InputError(f"{path}: not Overpass JSON (no 'elements' list)")
    nodes, ways, relations = _overpass_objects(path, elements)
    osmium = _osmium()
    from osmium.osm import mutable

    folder = tempfile.mkdtemp(prefix="ltlplan-overpass-")
    tmp = os.path.join(folder, "overpass.osm")
    try:
        writer = osmium.SimpleWriter(tmp)
        try:
            for oid in sorted(nodes):  # osmium assembles areas from sorted input
                lon, lat, tags = nodes[oid]
                writer.add_node(mutable.Node(id=oid, location=(lon, lat), tags=tags))
            for oid in sorted(ways):
                writer.add_way(mutable.Way(id=oid, nodes=ways[oid][0], tags=ways[oid][1]))
            for oid in sorted(relations):
                members, tags = relations[oid]
                writer.add_relation(mutable.Relation(id=oid, members=members, tags=tags))
        finally:
            writer.close()
        return _osm_features(tmp, path)
    except RuntimeError as err:
        raise InputError(f"{path}: Overpass data osmium cannot read ({err})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        os.rmdir(folder)


def _overpass_objects(path: str, elements: list):
    """Return nodes {id: (lon, lat, tags)}, ways {id: (refs, tags)} and relations
    {id: (members, tags)} of Overpass elements; ``out geom`` geometry fills missing nodes."""
    nodes, ways, relations = {}, {}, {}
    for k, e in enumerate(elements):
        where = f"elements[{k}]"
        if not isinstance(e, dict) or e.get("type") not in ("node", "way", "relation"):
            continue
        try:
            oid, tags = int(e["id"]), {str(a): str(b) for a, b in e.get("tags", {}).items()}
            if e["type"] == "node":
                nodes[oid] = (float(e["lon"]), float(e["lat"]), tags)
            elif e["type"] == "way":
                refs = [int(n) for n in e["nodes"]]
                for ref, g in zip(refs, e.get("geometry") or [], strict=False):
                    if g and ref not in nodes:
                        nodes[ref] = (float(g["lon"]), float(g["lat"]), {})
                ways[oid] = (refs, tags)
            else:
                members = [(str(m["type"])[0], int(m["ref"]), str(m.get("role", "")))
                           for m in e.get("members", [])]
                relations[oid] = (members, tags)
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise _fail(path, f"{where} ({e.get('type')} {e.get('id')})",
                        f"malformed element ({type(err).__name__}: {err})") from None
    for oid, (refs, _) in ways.items():
        missing = [r for r in refs if r not in nodes]
        if missing:
            raise _fail(path, f"way {oid}", f"node {missing[0]} is not in the file; query "
                        "with `(._;>;); out body;` or `out geom;`")
    return nodes, ways, relations


# ================================================================ GeoJSON

#: The CRS names an RFC 7946 file may still carry (older GeoJSON) that mean WGS84 lon/lat.
_WGS84_NAMES = ("CRS84", "EPSG::4326", "EPSG:4326", "CRS:84")


def _read_geojson(path: str) -> list[Feature]:
    data = _load_json(path)
    if not isinstance(data, dict) or data.get("type") not in ("FeatureCollection", "Feature"):
        raise InputError(f"{path}: not GeoJSON (expected a FeatureCollection or a Feature)")
    crs = (data.get("crs") or {}).get("properties", {}).get("name", "") if isinstance(
        data.get("crs"), dict) else ""
    if crs and not any(crs.upper().endswith(n) for n in _WGS84_NAMES):
        raise InputError(f"{path}: crs {crs} is not WGS84; GeoJSON (RFC 7946) is longitude, "
                         "latitude in WGS84: export it in EPSG:4326")
    items = data["features"] if data["type"] == "FeatureCollection" else [data]
    if not isinstance(items, list):
        raise InputError(f"{path}: features: expected a list")
    out = []
    for k, item in enumerate(items):
        props = item.get("properties") or {} if isinstance(item, dict) else {}
        ident = str(item.get("id", props.get("@id", props.get("osm_id", k))))
        source = f"geojson feature {ident}"
        try:
            geom = shape(item["geometry"]) if item.get("geometry") else None
        except (KeyError, TypeError, ValueError, AttributeError,
                shapely.errors.GEOSException) as err:
            raise _fail(path, f"features[{k}] ({ident})", f"bad geometry ({err})") from None
        if geom is None or geom.is_empty:
            continue
        tags = {str(a): str(b) for a, b in props.items() if b is not None}
        out.append(Feature(tags, _drop_z(geom), source, ident, path))
    return out


def _drop_z(geom):
    return shapely.force_2d(geom)


# ================================================================ KML (fastkml)


def _kml_tags(placemark) -> dict:
    """Return a placemark's ExtendedData (Data and SchemaData/SimpleData) as tags, with its
    <name> as ``name`` when the data has none."""
    tags = {}
    data = placemark.extended_data
    for el in (data.elements if data is not None else []):
        if hasattr(el, "data"):  # SchemaData
            for simple in el.data:
                tags[str(simple.name)] = str(simple.value)
        elif getattr(el, "name", None) is not None and el.value is not None:
            tags[str(el.name)] = str(el.value)
    if placemark.name and "name" not in tags:
        tags["name"] = str(placemark.name)
    return tags


def _fastkml():
    """Return fastkml's kml module, Placemark and find_all. lxml is a dependency (fastkml's
    parser: it recovers from bad markup and reads huge files); without it fastkml falls back
    to ElementTree and warns at import that its pretty print is off, which is fastkml's KML
    writing: ltlplan writes none, so that one warning is not the user's to read."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Package `lxml` missing", category=UserWarning)
        from fastkml import kml
        from fastkml.features import Placemark
        from fastkml.utils import find_all
    return kml, Placemark, find_all


def _read_kml(path: str) -> list[Feature]:
    kml, Placemark, find_all = _fastkml()

    try:
        doc = kml.KML.parse(path, strict=False)
    except Exception as err:  # noqa: BLE001 - lxml and fastkml raise many kinds for bad XML
        raise InputError(f"{path}: not a readable KML file ({type(err).__name__}: "
                         f"{err})") from None
    out = []
    for k, pm in enumerate(find_all(doc, of_type=Placemark)):
        ident = str(pm.id or (pm.name or k))
        source = f"kml placemark {ident}"
        if pm.geometry is None:
            continue
        try:
            geom = _drop_z(shape(pm.geometry))
        except (TypeError, ValueError, AttributeError, shapely.errors.GEOSException) as err:
            raise _fail(path, source, f"bad geometry ({err})") from None
        if not geom.is_empty:
            out.append(Feature(_kml_tags(pm), geom, source, ident, path))
    return out


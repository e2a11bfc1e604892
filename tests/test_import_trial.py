"""`ltlplan import` on what a crew's trial met (issue 20, item 5): corridor widths whose third
is no short decimal, a line mapped without its towers, features named with LTL words, KML
without lxml's pretty print, and poles counted apart from towers.

Every input is a small synthetic site written here: a 110 kV line east along one latitude
with its supports on its vertices (GeoJSON, or the same placemarks in KML).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point

from ltlplan.gis import import_site
from ltlplan.interfaces.spot import name_is_plain_ap
from ltlplan.planning import check
from ltlplan.workspace import load_workspace

LAT, LON0 = 47.3977, 8.5450
#: ~38 m between supports: spans longer than twice any corridor width tried here
STEP = 0.0005


def _lons(n: int) -> list[float]:
    return [round(LON0 + k * STEP, 7) for k in range(n)]


def _feature(ident: str, tags: dict, geometry: dict) -> dict:
    return {"type": "Feature", "id": ident, "properties": tags, "geometry": geometry}


def _site(supports: list[tuple[str, str]], line_name: str = "feeder",
          trees: list[str] = (), n_vertices: int | None = None) -> dict:
    """A line through as many vertices as supports (or ``n_vertices``), each support
    (name, power) on its vertex; trees north of the line, clear of its corridors."""
    lons = _lons(n_vertices or len(supports))
    feats = [_feature("way/9", {"power": "line", "voltage": "110000", "name": line_name},
                      {"type": "LineString", "coordinates": [[x, LAT] for x in lons]})]
    for k, (name, power) in enumerate(supports):
        feats.append(_feature(f"node/{k + 1}", {"power": power, "name": name},
                              {"type": "Point", "coordinates": [lons[k], LAT]}))
    for k, name in enumerate(trees):
        feats.append(_feature(f"node/{100 + k}", {"natural": "tree", "name": name}, {
            "type": "Point", "coordinates": [lons[0] + (k + 0.5) * STEP / 2, LAT + 0.0004]}))
    return {"type": "FeatureCollection", "features": feats}


def _write(tmp_path: Path, name: str, site: dict) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(site))
    return path


TOWERS3 = [("t1", "tower"), ("t2", "tower"), ("t3", "tower")]


# ================================================================ widths and resolutions


def _import_and_load(tmp_path: Path, width: float, resolution: float | None):
    src = _write(tmp_path, "w.geojson", _site(TOWERS3))
    result = import_site([src], origin=(LAT, LON0 + STEP, 400.0), width=width,
                         resolution=resolution)
    out = tmp_path / "w.yaml"
    out.write_text(result.text)
    return load_workspace(out), result


@given(width=st.floats(0.6, 8.0), given_res=st.one_of(st.none(), st.floats(0.25, 1.5)))
@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_every_width_and_resolution_imports_to_a_workspace_that_loads(tmp_path, width,
                                                                      given_res):
    ws, _ = _import_and_load(tmp_path, width, given_res)
    # the bounds are a whole number of cells (the reader refuses otherwise) covering the line
    nx, ny = ws.shape
    assert nx * ws.resolution == pytest.approx(ws.bounds[2] - ws.bounds[0])
    assert ny * ws.resolution == pytest.approx(ws.bounds[3] - ws.bounds[1])
    if given_res is not None:
        assert ws.resolution == given_res  # a resolution the user gives is kept
    else:  # the default never exceeds a third of the width, and is within 1 % of it
        assert width / 3 * 0.99 <= ws.resolution <= width / 3 * (1 + 1e-9)


@pytest.mark.parametrize("width, resolution", [(2.0, None), (2.5, None), (1.7, None),
                                               (4.4, None), (2.5, 0.7), (2.0, 1 / 3)])
def test_imported_workspaces_of_awkward_widths_check_feasible(tmp_path, width, resolution):
    ws, imported = _import_and_load(tmp_path, width, resolution)
    assert {i["width"] for i in imported.data["inspections"]} == {width}
    assert check(ws).classification == "feasible"


def test_width_2_on_the_cli_writes_a_workspace_check_accepts(cli, tmp_path):
    # the trial's own case: this fixture at width 2 made bounds of 345.333 m in cells of 2/3
    src = Path(__file__).parent / "data" / "gis" / "line_a.osm"
    run = cli("import", src, "-o", "site.yaml", "--width", "2", "--origin", "47.3977,8.5456,488")
    assert run.returncode == 0, run.stderr
    assert "whole number of cells" not in run.stderr
    run = cli("check", "site.yaml", "--json")
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["classification"] == "feasible"


# ================================================================ a line without towers


def test_a_line_without_towers_imports_with_the_start_beside_its_first_vertex(cli, tmp_path):
    src = _write(tmp_path, "bare.geojson", _site([], n_vertices=3))
    run = cli("import", src, "-o", "bare.yaml", "--origin", "47.3977,8.5455,400")
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr and "internal error" not in run.stderr
    assert "no span to inspect" in run.stderr
    ws = load_workspace(tmp_path / "bare.yaml")
    line = next(o for o in ws.obstacles if o.name == "feeder")
    (base,) = [r for r in ws.regions if r.name == "base"]
    start = Point(ws.start[:2])
    assert base.shape.geometry.contains(start)
    first = Point(line.core[0])
    # beside the first vertex: nearer to it than to any other vertex, clear of the conductor
    assert start.distance(first) < min(start.distance(Point(p)) for p in line.core[1:])
    assert LineString(line.core).distance(start) > line.safety_radius + 2.0
    assert start.distance(first) < line.safety_radius + 5 * (2.0 + 2 * ws.resolution + 1.0)
    assert ws.spec == "G !obs & F base"
    assert check(ws).classification == "feasible"


def test_a_line_of_one_point_and_no_tower_is_refused_naming_file_and_feature(cli, tmp_path):
    site = _site([], n_vertices=1)
    site["features"][0]["geometry"]["coordinates"] *= 2  # two equal vertices
    src = _write(tmp_path, "dot.geojson", site)
    run = cli("import", src, "-o", "dot.yaml")
    assert run.returncode == 2, run.stderr
    first = run.stderr.strip().splitlines()[0]
    assert first.startswith(f"error: {src}: geojson feature way/9: ") and "two distinct" in first
    assert not (tmp_path / "dot.yaml").exists()


# ================================================================ LTL words as names

WORDS = ["xor", "U", "G", "F", "X", "W", "R", "M", "true", "false", "1", "0"]


def test_features_named_with_ltl_words_import_to_a_workspace_check_runs_on(cli, tmp_path):
    supports = [(w, "tower") for w in WORDS[:6]]
    src = _write(tmp_path, "words.geojson", _site(supports, line_name="xor",
                                                  trees=[*WORDS[6:], "first_match", "obs"]))
    run = cli("import", src, "-o", "words.yaml", "--origin", "47.3977,8.5462,400")
    assert run.returncode == 0, run.stderr
    ws = load_workspace(tmp_path / "words.yaml")
    assert len(ws.aps) == len(set(ws.aps))
    for name in ws.aps:
        assert name_is_plain_ap(name), name  # Spot reads each as that one AP
    assert len(ws.obstacles) == len(WORDS) + 2 + 1  # every support and tree, and the line
    text = (tmp_path / "words.yaml").read_text()
    for word in [*WORDS, "first_match"]:  # the given name kept beside the AP, for a reader
        assert f'named "{word}"' in text, word
    run = cli("check", "words.yaml", "--json")
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["classification"] == "feasible"


# ================================================================ KML without lxml


def _kml(site: dict) -> str:
    """The same features as KML placemarks, tags as ExtendedData."""
    marks = []
    for f in site["features"]:
        data = "".join(f'<Data name="{k}"><value>{v}</value></Data>'
                       for k, v in f["properties"].items())
        g = f["geometry"]
        if g["type"] == "Point":
            shape = f"<Point><coordinates>{g['coordinates'][0]},{g['coordinates'][1]}" \
                    "</coordinates></Point>"
        else:
            shape = "<LineString><coordinates>" + " ".join(
                f"{x},{y}" for x, y in g["coordinates"]) + "</coordinates></LineString>"
        marks.append(f'<Placemark id="{f["id"].replace("/", "-")}"><ExtendedData>{data}'
                     f"</ExtendedData>{shape}</Placemark>")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/'
            f'2.2"><Document>{"".join(marks)}</Document></kml>\n')


def test_lxml_is_a_declared_dependency_not_only_a_test_tool_s():
    toml = (Path(__file__).parent.parent / "pyproject.toml").read_text()
    deps = re.search(r"^dependencies = \[(.*?)^\]", toml, re.DOTALL | re.MULTILINE).group(1)
    assert re.search(r'"lxml[>=<~ ]', deps)


def test_kml_imports_without_a_warning_even_where_lxml_is_missing(tmp_path):
    src = tmp_path / "site.kml"
    src.write_text(_kml(_site(TOWERS3)))
    args = ["import", str(src), "-o", "site.yaml", "--origin", "47.3977,8.5455,400"]
    # a Python in which `import lxml` fails, as on an install without the test tools
    code = ("import sys; sys.modules['lxml'] = None\nfrom ltlplan.cli import main\n"
            f"sys.argv = ['ltlplan', *{args!r}]\nmain()\n")
    env = dict(os.environ, NO_COLOR="1")
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120, env=env, check=False)
    assert run.returncode == 0, run.stderr
    assert "Package `lxml` missing" not in run.stderr
    # nothing but ltlplan's own lines: its warnings and the summary
    for line in run.stderr.splitlines():
        assert line.startswith(("warning: ", "imported ")), run.stderr
    written = yaml.safe_load((tmp_path / "site.yaml").read_text())
    with_lxml = import_site([src], origin=(47.3977, 8.5455, 400.0))
    assert written == with_lxml.data  # the same workspace with either parser


# ================================================================ poles apart from towers


def test_poles_are_counted_apart_from_towers(cli, tmp_path):
    supports = [("t1", "tower"), ("p1", "pole"), ("p2", "pole"), ("t2", "tower")]
    src = _write(tmp_path, "mixed.geojson", _site(supports))
    run = cli("import", src, "-o", "mixed.yaml", "--json", "--origin", "47.3977,8.5457,400")
    assert run.returncode == 0, run.stderr
    counts = json.loads(run.stdout)["counts"]
    assert (counts["towers"], counts["poles"], counts["spans"], counts["lines"]) == (2, 2, 3, 1)
    ws = load_workspace(tmp_path / "mixed.yaml")
    radii = {o.name: o.radius for o in ws.obstacles}
    assert [radii[n] for n, _ in supports] == [3.0, 0.5, 0.5, 3.0]  # each read as its kind
    run = cli("import", src, "-o", "mixed.yaml", "--origin", "47.3977,8.5457,400")
    assert "1 line, 2 towers, 2 poles, 3 spans" in run.stderr

"""Workspace keys of 3-D sites (issue 23): read, defaulted, refused with the file and key;
2-D sites unchanged."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import BASE_WS, ws_dict

from ltlplan.exceptions import InputError
from ltlplan.geometry.solids import catenary_points
from ltlplan.workspace import load_workspace, workspace_from_dict

FILE = "sites/site3d.yaml"
WORKSPACES = Path(__file__).resolve().parent.parent / "workspaces"


def _line(**changes):
    line = {"name": "span", "points": [[0, 1], [3, 1], [6, 1.5]], "clearance": 0.4,
            "heights": [10, 12, 10]}
    line.update(changes)
    return line


def _site(**changes):
    return ws_dict(**changes)


def _error(data) -> str:
    with pytest.raises(InputError) as info:
        workspace_from_dict(data, FILE)
    first = str(info.value).splitlines()[0]
    assert first.startswith(FILE + ": "), first
    return first


def test_two_d_sites_stay_two_d():
    """Every shipped site but the 3-D ones (workspaces/altitude/) reads as today's 2-D site."""
    for path in sorted(WORKSPACES.rglob("*.yaml")):
        if path.parent.name == "altitude":
            continue
        try:
            ws = load_workspace(path)
        except InputError:
            continue  # not a site (a flight or a spec file)
        assert not ws.is_3d and ws.band is None, path
        assert ws.start3 == (*ws.start[:2], 0.0)
        for o in ws.obstacles + ws.unknown:
            assert o.height is None and o.heights is None and o.crossing == "forbidden"
        assert all(r.z is None and not r.z_profile for r in ws.regions)


def test_a_number_altitude_stays_two_d():
    ws = workspace_from_dict(_site(altitude=30), FILE)
    assert not ws.is_3d and ws.altitude == 30.0 and ws.band is None
    assert ws == workspace_from_dict({**_site(), "altitude": 30}, FILE)


def test_keys_are_read():
    ws = workspace_from_dict(_site(
        start={"x": 0.25, "y": 0.25, "z": 3},
        obstacles=[{"name": "hedge", "center": [3, 2.5], "radius": 0.5, "height": 2},
                   {"name": "shed", "polygon": [[4, 3], [5, 3], [5, 4]], "safety_buffer": 0.3,
                    "height": 3.5}],
        lines=[_line(sag=[[1, 2], [0.5, 0.5]], wires=[[-1, 0], [1, 0]],
                     crossing="allowed")],
        altitude={"min": 1, "max": 20, "resolution": 1},
        noise={"sigma_z": 0.05}, vehicle={"v_z_max": 2.5}), FILE)
    assert ws.is_3d and ws.start3 == (0.25, 0.25, 3.0)
    assert ws.band.layers[[0, -1]].tolist() == [1.0, 20.0] and len(ws.band.layers) == 20
    hedge, shed, line = ws.obstacles
    assert hedge.height == 2.0 and shed.height == 3.5
    assert line.heights == (10.0, 12.0, 10.0) and line.sag == ((1.0, 2.0), (0.5, 0.5))
    assert line.wires == ((-1.0, 0.0), (1.0, 0.0)) and line.crossing == "allowed"
    assert ws.noise.sigma_z == 0.05 and ws.vehicle.v_z_max == 2.5


@pytest.mark.parametrize("sag,expected", [
    (2, ((2.0, 2.0), (2.0, 2.0))),
    ([1, 3], ((1.0, 1.0), (3.0, 3.0))),  # a flat list as long as the spans: per span
    ([[1, 2], [0, 3]], ((1.0, 2.0), (0.0, 3.0))),
])
def test_sag_forms(sag, expected):
    ws = workspace_from_dict(_site(lines=[_line(sag=sag)]), FILE)
    assert ws.obstacles[-1].sag == expected


def test_sag_range_for_every_span():
    line = _line(points=[[0, 1], [3, 1], [6, 1.5], [6, 3.5]], heights=[10, 12, 10, 10],
                 sag=[1, 2])
    assert workspace_from_dict(_site(lines=[line]), FILE).obstacles[-1].sag == ((1.0, 2.0),) * 3


def test_defaults():
    ws = workspace_from_dict(_site(lines=[_line()]), FILE)
    line = ws.obstacles[-1]
    assert line.sag == ((0.0, 0.0),) * 2 and line.wires == ((0.0, 0.0),)
    assert line.crossing == "forbidden" and ws.noise.sigma_z == 0.02
    assert ws.vehicle.v_z_max == 1.0
    band = ws.band  # one layer above the ground to two above the top (12 + 0.4)
    assert band.min == band.resolution == 1.0 and band.max == 15.0
    assert ws.start3[2] == band.min


def test_corridor_follows_the_conductor():
    line = _line(points=[[0, 1], [6, 1]], heights=[10, 14], sag=[1, 3])
    ws = workspace_from_dict(_site(lines=[line], inspections=[
        {"name": "insp", "line": "span", "standoff": 1.0, "width": 0.8, "offset": 3}]), FILE)
    corridor = next(r for r in ws.regions if r.name == "insp")
    assert corridor.z_half == 0.4 and corridor.z is None
    s, z = np.asarray(corridor.z_profile).T
    mid = catenary_points((0, 1, 10), (6, 1, 14), 2.0, 65)
    assert np.allclose(z, mid[:, 2] + 3) and np.allclose(s, mid[:, 0])
    fixed = workspace_from_dict(_site(lines=[line], inspections=[
        {"name": "insp", "line": "span", "standoff": 1.0, "width": 0.8, "z": [2, 4]}]), FILE)
    assert next(r for r in fixed.regions if r.name == "insp_end").z == (2.0, 4.0)


def test_region_z():
    regions = [{"name": "goal", "disc": {"center": [5.25, 3.25], "radius": 0.5}, "z": [2, 5]}]
    ws = workspace_from_dict(_site(regions=regions), FILE)
    assert ws.is_3d and ws.regions[0].z == (2.0, 5.0)


def test_start_in_the_hedge_is_refused_but_above_it_is_fine():
    hedge = [{"name": "hedge", "center": [0.5, 0.5], "radius": 0.5, "height": 2}]
    assert "start" in _error(_site(obstacles=hedge, start={"x": 0.5, "y": 0.5, "z": 1}))
    ws = workspace_from_dict(_site(obstacles=hedge, start={"x": 0.5, "y": 0.5, "z": 3}), FILE)
    assert ws.start3 == (0.5, 0.5, 3.0)


BAD = [
    (_site(obstacles=[{"name": "t", "center": [3, 2], "radius": 0.5, "height": 0}]),
     "obstacles[0].height"),
    (_site(obstacles=[{"name": "t", "center": [3, 2], "radius": 0.5, "height": "tall"}]),
     "obstacles[0].height"),
    (_site(lines=[_line(heights=[10, 12])]), "lines[0].heights"),
    (_site(lines=[_line(heights=[10, -1, 10])]), "lines[0].heights[1]"),
    (_site(lines=[{**_line(), "heights": None, "sag": 1}]), "lines[0].heights"),
    (_site(lines=[{k: v for k, v in _line(sag=2).items() if k != "heights"}]),
     "lines[0].sag"),
    (_site(lines=[_line(sag=[1, 2, 3])]), "lines[0].sag"),
    (_site(lines=[_line(sag=[[2, 1], [1, 1]])]), "lines[0].sag"),
    (_site(lines=[_line(sag=-1)]), "lines[0].sag"),
    (_site(lines=[_line(sag=30)]), "lines[0].sag"),  # below the ground
    (_site(lines=[_line(wires=[[0]])]), "lines[0].wires[0]"),
    (_site(lines=[_line(wires=[[0, -11]])]), "lines[0].wires[0]"),
    (_site(lines=[_line(crossing="over")]), "lines[0].crossing"),
    (_site(regions=[{"name": "g", "rect": {"min": [0, 0], "max": [1, 1]}, "z": [3, 2]}]),
     "regions[0].z"),
    (_site(regions=[{"name": "g", "rect": {"min": [0, 0], "max": [1, 1]}, "z": [-1, 2]}]),
     "regions[0].z"),
    (_site(altitude={"min": 5, "max": 2, "resolution": 1}), "altitude"),
    (_site(altitude={"min": 0, "max": 2, "resolution": 0}), "altitude.resolution"),
    (_site(altitude={"min": 0, "max": 2}), "altitude"),
    (_site(altitude={"min": 0, "max": 2, "resolution": 1, "step": 1}), "altitude.step"),
    (_site(start={"x": 0.25, "y": 0.25, "z": -1}), "start.z"),
    (_site(start={"x": 0.25, "y": 0.25, "z": 50},
           altitude={"min": 0, "max": 20, "resolution": 1}), "start.z"),
    (_site(noise={"sigma_z": -1}), "noise.sigma_z"),
    (_site(vehicle={"v_z_max": 0}), "vehicle.v_z_max"),
    (_site(lines=[_line()], inspections=[{"name": "i", "line": "span", "standoff": 1,
                                          "width": 0.8, "offset": -20}]),
     "inspections[0].offset"),
    (_site(lines=[_line()], inspections=[{"name": "i", "line": "span", "standoff": 1,
                                          "width": 0.8, "offset": 1, "z": [1, 2]}]),
     "inspections[0].offset"),
    (_site(lines=[{k: v for k, v in _line().items() if k != "heights"}],
           inspections=[{"name": "i", "line": "span", "standoff": 1, "width": 0.8,
                         "offset": 1}]), "inspections[0].offset"),
]


@pytest.mark.parametrize("data,key", BAD)
def test_bad_values_name_the_file_and_key(data, key):
    first = _error(data)
    assert f": {key}:" in first or f": {key}." in first, first


@pytest.mark.parametrize("data,key", [BAD[2], BAD[9], BAD[15]])
def test_bad_values_exit_2(data, key, cli, write_ws):
    path = write_ws(data, "bad3d.yaml")
    proc = cli("check", path)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    first = next(ln for ln in proc.stderr.splitlines() if ln.strip())
    assert "bad3d.yaml" in first and key in first, first


def test_base_site_is_still_the_base_site():
    ws = workspace_from_dict(ws_dict(), FILE)
    assert ws == workspace_from_dict(dict(BASE_WS), FILE)
    assert ws.obstacles[0].wires == ((0.0, 0.0),) and ws.obstacles[0].height is None


# ================================================================ import --3d

GIS = Path(__file__).resolve().parent / "data" / "gis"


def test_import_3d_heights(tmp_path):
    from ltlplan.gis import import_site
    from ltlplan.gis.heights import Heights

    text = (GIS / "line_a.osm").read_text(encoding="utf-8")
    tagged = text.replace('<tag k="power" v="tower"/>',
                          '<tag k="power" v="tower"/><tag k="height" v="42 m"/>', 1)
    assert tagged != text
    osm = tmp_path / "tagged.osm"
    osm.write_text(tagged, encoding="utf-8")
    rules = Heights(crossing="allowed")
    result = import_site([osm], heights=rules)
    ws = workspace_from_dict(result.data, "imported.yaml")
    assert ws.is_3d and ws.band.max >= 42 + 10
    towers = {o.name: o for o in ws.obstacles if o.is_point and o.height is not None}
    tops = sorted(o.height for o in towers.values())
    assert tops == [30.0, 30.0, 42.0]  # the tag, else 110 kV's class
    line = next(o for o in ws.obstacles if o.is_line)
    assert line.crossing == "allowed"
    first = next(o for o in towers.values() if np.allclose(o.center, line.core[0]))
    assert line.heights[0] == pytest.approx(0.75 * first.height)
    for k, (lo, hi) in enumerate(line.sag):  # L^2 / 8C, C from 2000 m to 1000 m
        length = math.dist(line.core[k], line.core[k + 1])
        assert lo == pytest.approx(length ** 2 / 16000, abs=1e-3)
        assert hi == pytest.approx(length ** 2 / 8000, abs=1e-3)


def test_import_without_3d_writes_no_height():
    from ltlplan.gis import import_site

    result = import_site([GIS / "line_a.osm"])
    assert not workspace_from_dict(result.data, "imported.yaml").is_3d
    assert "height" not in result.text and "sag" not in result.text


def test_import_3d_flag_via_cli(cli, tmp_path):
    proc = cli("import", GIS / "line_a.osm", "-o", tmp_path / "site.yaml", "--3d")
    assert proc.returncode == 0, proc.stderr
    assert load_workspace(tmp_path / "site.yaml").is_3d


def test_corridor_band_survives_the_tube():
    from dataclasses import replace

    from ltlplan.geometry.labels import tube_regions
    from ltlplan.geometry.solids import band_depth

    line = _line(points=[[0, 1], [6, 1]], heights=[10, 14], sag=[1, 3])
    ws = workspace_from_dict(_site(lines=[line], inspections=[
        {"name": "insp", "line": "span", "standoff": 1.0, "width": 0.8, "offset": 3}]), FILE)
    corridor = next(r for r in ws.regions if r.name == "insp")
    shrunk = next(r for r in tube_regions(ws.regions, {"insp": 1}, 0.1) if r.name == "insp")
    assert type(shrunk.shape).__name__ != "Corridor"
    pts = np.array([[3.0, 0.0, 14.0], [3.0, 0.0, 20.0]])
    assert np.array_equal(band_depth(shrunk, pts), band_depth(corridor, pts))
    assert band_depth(replace(corridor, z_half=0.0), pts[:1])[0] < band_depth(corridor, pts[:1])[0]

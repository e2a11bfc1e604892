"""Each sortie's mission file is written at its snapped coordinates, read back by a parser
other than the writer and judged again before it is kept (issue 21), as a single mission
file is: the test reads every file with its own parser (json, pymavlink, zipfile and
ElementTree) into the sortie's snapped points to 1e-7 degrees, and a file that would say
something else, or sorties the battery cannot fly, leave nothing written."""

from __future__ import annotations

import io
import json
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import replace

import pytest
from pymavlink import mavwp

from ltlplan.energy.power import Battery
from ltlplan.exceptions import InputError
from ltlplan.export import sortie_missions
from ltlplan.export.files import Staging
from ltlplan.export.geo import latlon_many
from ltlplan.planning import plan

SITE = "workspaces/inspection/two_towers.yaml"
KML = "{http://www.opengis.net/kml/2.2}"


@pytest.fixture(scope="module")
def planned():
    return plan(SITE)


def _latlons(fmt: str, path) -> list[tuple[float, float]]:
    """The waypoints' (lat, lon) of a sortie file, by the test's own parser."""
    if fmt == "qgc":
        items = json.loads(path.read_text())["mission"]["items"]
        return [(it["params"][4], it["params"][5]) for it in items if it["command"] == 16]
    if fmt == "wpl":
        loader = mavwp.MAVWPLoader()
        loader.load(str(path))
        return [(loader.wp(i).x, loader.wp(i).y) for i in range(1, loader.count())
                if loader.wp(i).command == 16]
    with zipfile.ZipFile(io.BytesIO(path.read_bytes())) as zf:
        root = ET.fromstring(zf.read("wpmz/waylines.wpml"))
    out = []
    for pm in root.iter(f"{KML}Placemark"):
        lon, lat = pm.find(f"{KML}Point/{KML}coordinates").text.strip().split(",")[:2]
        out.append((float(lat), float(lon)))
    return out


@pytest.mark.parametrize(("fmt", "suffix"), [("qgc", "plan"), ("wpl", "waypoints"),
                                             ("kmz", "kmz")])
def test_each_sortie_file_says_its_snapped_points_and_verifies_read_back(planned, tmp_path,
                                                                         fmt, suffix):
    ws = planned.workspace
    with Staging() as stage:
        paths, _ = sortie_missions.write_sortie_missions(planned, tmp_path / f"m.{suffix}",
                                                         fmt, stage)
        stage.commit()
    snapped = sortie_missions.snapped_sorties(planned)
    assert len(paths) == len(snapped) == len(planned.sortie_plan) >= 2
    for path, sortie in zip(paths, snapped):
        got = _latlons(fmt, path)
        want = latlon_many([(w.x, w.y) for w in sortie.waypoints], ws.origin)
        assert len(got) == len(want)
        assert all(abs(a - c) <= 1e-7 and abs(b - d) <= 1e-7
                   for (a, b), (c, d) in zip(got, want)), path
        back = sortie_missions.read_sortie(fmt, path.read_bytes() if fmt == "kmz"
                                           else path.read_text(), ws.origin)
        assert back[1] == pytest.approx(sum(a.hover for _, a in sortie.actions))
        assert back[2] == sum(a.photos for _, a in sortie.actions)
    # the snapped sorties are what was judged: they verify, within the battery
    sortie_missions.check_sorties(planned, snapped, paths[0], "test")


def test_a_file_that_reads_back_as_other_points_is_not_written(planned, tmp_path,
                                                               monkeypatch):
    text_of = sortie_missions.sortie_mission_text

    def shifted(fmt, sortie, spec, *args):
        moved = replace(sortie, waypoints=(replace(sortie.waypoints[0],
                                                   x=sortie.waypoints[0].x + 1.0),
                                           *sortie.waypoints[1:]))
        return text_of(fmt, moved, spec, *args)

    monkeypatch.setattr(sortie_missions, "sortie_mission_text", shifted)
    with Staging() as stage, pytest.raises(InputError, match="not written: read back"):
        sortie_missions.write_sortie_missions(planned, tmp_path / "m.plan", "qgc", stage)
    assert not list(tmp_path.iterdir())


def test_sorties_the_battery_cannot_fly_are_not_written(planned, tmp_path):
    ws = planned.workspace
    need = max(s.energy_wh for s in planned.sortie_plan)
    small = replace(planned, workspace=replace(ws, battery=Battery(0.9 * need / 0.8, 0.2)))
    with Staging() as stage, pytest.raises(InputError) as err:
        sortie_missions.write_sortie_missions(small, tmp_path / "m.plan", "qgc", stage)
    assert "rounded to 7 decimals" in str(err.value) and "Wh" in str(err.value)
    assert not list(tmp_path.iterdir())

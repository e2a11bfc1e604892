"""An inspection's mission files, one per sortie: read back with pymavlink, MAVSDK and
pymap3d, each sortie's energy recomputed from the file's legs and hovers with the power
model is within the battery, each starts and ends at a station; the CLI's file set, its
stale siblings and its infeasible reason."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest
import shapely
import yaml
from pymavlink import mavwp
from test_mission_files import assert_item_matches, px4  # noqa: F401 (a fixture)

from ltlplan.export.files import Staging
from ltlplan.export.sortie_missions import sortie_items, write_sortie_missions
from ltlplan.planning import plan
from ltlplan.workspace import load_workspace, workspace_from_dict

SITE = "workspaces/inspection/two_towers.yaml"


@pytest.fixture(scope="module")
def planned():
    return plan(SITE)


def _local(ws, lat, lon):
    e, n, _ = pymap3d.geodetic2enu(lat, lon, ws.origin.alt, ws.origin.lat, ws.origin.lon,
                                   ws.origin.alt)
    return float(e), float(n)


def _flight(ws, plan_json: dict):
    """(take-off point, legs' points, hover seconds, landing point) of a .plan file."""
    mission = plan_json["mission"]
    home = _local(ws, *mission["plannedHomePosition"][:2])
    points, hovers, land = [home], 0.0, None
    for item in mission["items"]:
        cmd, p = item["command"], item["params"]
        if cmd in (16, 19, 21):
            points.append(_local(ws, p[4], p[5]))
        if cmd == 19:
            hovers += p[0]
        if cmd == 21:
            land = points[-1]
        if cmd == 20:
            points.append(home)
            land = home
    return home, points, hovers, land


def _station_shapes(ws):
    names = {s.region for s in ws.stations}
    return [r.shape.geometry for r in ws.regions if r.name in names]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_each_sortie_file_is_within_the_battery_from_station_to_station(planned, tmp_path,
                                                                         autopilot):
    ws = planned.workspace
    assert len(planned.sortie_plan) >= 2  # the site needs a landing between the towers
    with Staging() as stage:
        paths, _ = write_sortie_missions(planned, tmp_path / "m.plan", "qgc", stage, autopilot)
        stage.commit()
    assert [p.name for p in paths] == [f"m-{k}.plan" for k in range(1, len(paths) + 1)]
    start = shapely.Point(ws.start[:2])
    stations = [*_station_shapes(ws), start.buffer(1e-6)]
    photos = 0
    for path in paths:
        data = json.loads(path.read_text())
        assert data["mission"]["firmwareType"] == {"px4": 12, "ardupilot": 3}[autopilot]
        home, points, hovers, land = _flight(ws, data)
        pts = np.asarray(points)
        metres = float(np.hypot(*np.diff(pts, axis=0).T).sum())
        wh = (ws.power.watts_at(ws.vehicle.v_cruise) * metres / ws.vehicle.v_cruise
              + ws.power.watts_at(0.0) * hovers) / 3600
        assert wh <= ws.battery.usable_wh
        assert land is not None
        for p in (home, land):
            assert any(s.buffer(0.01).contains(shapely.Point(p)) for s in stations)
        cmds = [i["command"] for i in data["mission"]["items"]]
        assert ({1000} if autopilot == "px4" else {205}) <= set(cmds)
        assert not ({205} if autopilot == "px4" else {1000}) & set(cmds)
        photos += sum(i["params"][2] for i in data["mission"]["items"] if i["command"] == 2000)
        assert cmds[-1] in (20, 21)
    assert photos == sum(a.photos for a in ws.actions)


def test_sortie_files_load_in_mavsdk_and_pymavlink(planned, tmp_path, px4):  # noqa: F811
    ws = planned.workspace
    for sortie in planned.sortie_plan:
        with Staging() as stage:
            write_sortie_missions(planned, tmp_path / "m.plan", "qgc", stage)
            write_sortie_missions(planned, tmp_path / "m.waypoints", "wpl", stage)
            stage.commit()
    from ltlplan.export.mission import MissionSpec

    sortie = planned.sortie_plan[-1]
    spec = MissionSpec(ws.origin, ws.altitude, (sortie.waypoints[0].x, sortie.waypoints[0].y),
                       cruise_speed=ws.vehicle.v_cruise,
                       acceptance=min(0.5, planned.tube), obstacles=ws.obstacles)
    items = sortie_items(sortie, spec, "px4", {o.name: o for o in ws.obstacles})
    k = len(planned.sortie_plan)
    parsed = px4.call("import_qgroundcontrol_mission", str(tmp_path / f"m-{k}.plan"))
    assert len(parsed) == len(items) - 1
    for p, item in zip(parsed, items[1:], strict=True):
        assert_item_matches(p, item, f"seq {p.seq} ({item.role})")
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(tmp_path / f"m-{k}.waypoints")) == len(items)
    for seq in range(len(items)):
        assert loader.wp(seq).command == items[seq].command


def test_cli_writes_one_file_per_sortie_and_removes_stale_ones(tmp_path, cli):
    for stale in ("m.plan", "m-7.plan"):
        (tmp_path / stale).write_text("old")
    (tmp_path / "m-x.plan").write_text("not ours")
    run = cli("plan", Path(SITE).resolve(), "-o", "m.plan", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    n = len(data["sorties"])
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["m-x.plan", *(f"m-{k}.plan" for k in range(1, n + 1))])
    assert data["objective"]["kind"] == "time" and data["energy_wh"] > 0
    assert math.isclose(sum(s["energy_wh"] for s in data["sorties"]), data["energy_wh"])
    for s in data["sorties"]:
        assert s["reserve_left_wh"] >= 0 and s["energy_wh"] <= 0.8 * 3.2
    swaps = sum(90 if s["from"] == "base" else 120 for s in data["sorties"][1:])
    assert math.isclose(data["time_s"], sum(s["time_s"] for s in data["sorties"]) + swaps)


def test_a_tower_no_battery_reaches_is_infeasible_naming_it(tmp_path, cli):
    data = yaml.safe_load(Path(SITE).read_text())
    data["vehicle"]["battery"]["energy_wh"] = 1.5
    out = tmp_path / "w.yaml"
    out.write_text(yaml.safe_dump(data))
    run = cli("plan", out, "--json")
    assert run.returncode == 1
    reason = json.loads(run.stdout)["reason"]
    assert "photo_2" in reason and "1.2 Wh" in reason and "Wh, and a sortie may use" in reason


def test_a_larger_pack_flies_fewer_sorties():
    data = yaml.safe_load(Path(SITE).read_text())
    counts = []
    for energy in (6.0, 3.2):
        data["vehicle"]["battery"]["energy_wh"] = energy
        result = plan(workspace_from_dict(data, SITE))
        counts.append(len(result.sortie_plan))
    assert counts[0] < counts[1]
    assert load_workspace(SITE).battery.energy_wh == 3.2


def test_sorties_flown_drain_the_battery_and_a_small_pack_is_the_battery_outcome(planned):
    from dataclasses import replace

    from ltlplan.energy.power import Battery
    from ltlplan.sim.sorties import simulate_sorties

    ws = planned.workspace
    flown = simulate_sorties(ws, planned, runs=3, seed=0)
    assert flown.outcomes == ("success",) * 3
    hover_wh = [ws.power.hover_wh(sum(a.hover for _, a in s.actions))
                for s in planned.sortie_plan]
    for k, s in enumerate(planned.sortie_plan):
        # the flight's energy: at least its hovers', near the plan's (turns, the landing hold)
        assert (flown.energy_used[:, k] > hover_wh[k]).all()
        assert np.allclose(flown.energy_used[:, k], s.energy_wh, rtol=0.15)
        assert np.allclose(flown.energy_left[:, k], ws.battery.usable_wh
                           - flown.energy_used[:, k])
    small = replace(planned, workspace=replace(ws, battery=Battery(2.0, 0.2)))
    assert simulate_sorties(ws, small, runs=2).outcomes == ("battery",) * 2


def test_the_battery_panel_drops_by_each_sortie_s_recomputed_energy(planned, tmp_path):
    from ltlplan.planning.inspection import sortie_energy_wh
    from ltlplan.plots_energy import battery_curve, save_sorties

    ws = planned.workspace
    t, e = battery_curve(planned)
    assert (np.diff(t) >= 0).all() and e.min() >= ws.battery.energy_wh * ws.battery.reserve
    refills = np.r_[np.flatnonzero(np.diff(e) > 0), len(e) - 1]
    for s, end in zip(planned.sortie_plan, refills, strict=True):
        need = sortie_energy_wh(ws, [(w.x, w.y) for w in s.waypoints],
                                sum(a.hover for _, a in s.actions))
        assert e[end] == pytest.approx(ws.battery.energy_wh - need)
    out = save_sorties(planned, tmp_path / "s.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_csv_is_one_file_with_a_sortie_field(tmp_path, cli):
    import csv

    run = cli("plan", Path(SITE).resolve(), "-o", "w.csv", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    with open(tmp_path / "w.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted({int(r["sortie"]) for r in rows}) == [s["index"] for s in data["sorties"]]
    for s in data["sorties"]:
        mine = [r for r in rows if int(r["sortie"]) == s["index"]]
        assert [(float(r["x"]), float(r["y"])) for r in mine] == [
            (w["x"], w["y"]) for w in s["waypoints"]]
        assert [r["action"] for r in mine if r["action"]] == s["actions"]
    assert [p.name for p in tmp_path.iterdir()] == ["w.csv"]


def test_cli_writes_one_kmz_per_sortie_with_its_points_and_photos(tmp_path, cli):
    from test_wpml import flown, read_kmz

    run = cli("plan", Path(SITE).resolve(), "-o", "m.kmz", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    ws = load_workspace(SITE)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"m-{k}.kmz" for k in range(1, len(data["sorties"]) + 1))
    for s in data["sorties"]:
        points = flown(read_kmz((tmp_path / f"m-{s['index']}.kmz").read_bytes())
                       ["wpmz/waylines.wpml"])
        got = np.array([_local(ws, p["lat"], p["lon"]) for p in points])
        want = np.array([(w["x"], w["y"]) for w in s["waypoints"]])
        assert got.shape == want.shape and np.abs(got - want).max() < 0.02  # 1e-7 deg
        photos = [a for p in points for f, a in p["actions"] if f == "takePhoto"]
        assert len(photos) == sum(a.photos for a in ws.actions if a.name in s["actions"])


@pytest.mark.parametrize("suffix", ["geojson", "kml"])
def test_geojson_and_kml_are_one_file_with_a_sortie_field(tmp_path, cli, suffix):
    from lxml import etree

    run = cli("plan", Path(SITE).resolve(), "-o", f"m.{suffix}", "--json")
    assert run.returncode == 0, run.stderr
    sorties = json.loads(run.stdout)["sorties"]
    ws = load_workspace(SITE)
    assert [p.name for p in tmp_path.iterdir()] == [f"m.{suffix}"]
    text = (tmp_path / f"m.{suffix}").read_text()
    got: dict[int, list] = {}
    if suffix == "geojson":
        for f in json.loads(text)["features"]:
            if f["properties"]["role"] == "waypoint":
                lon, lat = f["geometry"]["coordinates"][:2]
                got.setdefault(f["properties"]["sortie"], []).append(_local(ws, lat, lon))
    else:
        ns = {"k": "http://www.opengis.net/kml/2.2"}
        for pm in etree.fromstring(text.encode()).iterfind(".//k:Placemark", ns):
            data = {d.get("name"): d.findtext("k:value", namespaces=ns)
                    for d in pm.iterfind("k:ExtendedData/k:Data", ns)}
            point = pm.findtext("k:Point/k:coordinates", namespaces=ns)
            if point and "phase" in data:
                lon, lat = map(float, point.split(",")[:2])
                got.setdefault(int(data["sortie"]), []).append(_local(ws, lat, lon))
    assert sorted(got) == [s["index"] for s in sorties]
    for s in sorties:
        want = np.array([(w["x"], w["y"]) for w in s["waypoints"]])
        assert np.abs(np.array(got[s["index"]]) - want).max() < 0.02  # 7-decimal rounding

"""Planning on 3-D sites, and 2-D sites planned exactly as before.

- 2-D sites: a handful of shipped workspaces give the same plan JSON (timings aside) and the
  same mission files, byte for byte, as the code before altitude (digests recorded from
  commit 68fbc1f).
- A 2 m hedge across the map is flown over at the lowest layer whose voxels clear it by the
  radius in force (computed here from the layers, the hedge's top and the radius), a 40 m
  tower is flown round.
- A line across the whole map, too low to pass under: 2-D infeasible; 3-D feasible with
  ``crossing: allowed`` (over it), infeasible with ``forbidden``; every segment of the written mission (read back from the
  ``.plan`` with :mod:`json` and the geodetic formulas here) keeps the line's clearance
  from the conductor, a catenary sampled densely here from its own equation.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.optimize import brentq

from ltlplan.planning.plan import plan
from ltlplan.workspace import workspace_from_dict

ROOT = Path(__file__).resolve().parent.parent
#: sha256 (16 hex digits) of each plan's JSON without ``timings``, sorted keys, and of the
#: files ``plan workspaces/towers.yaml -o m.SUFFIX`` wrote, at commit 68fbc1f
BEFORE = {
    "paper_fig1": "275d0d1dd487b0d7",
    "towers": "c2fd41b86a32f927",
    "powerline": "1d158602e2273c84",
    "patrol3": "51417daa1ac05be2",
    "substation": "503e7ca7b5e55f24",
    "towers.plan": "5d9717b746faa45c",
    "towers.waypoints": "3f202b6d31f85686",
    "towers.geojson": "b6d3cfaa816f54ed",
    "towers.kml": "cd93796f207e42c9",
    "towers.csv": "8ca370ee75414f8b",
}


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


@pytest.mark.parametrize("name", ["paper_fig1", "towers", "powerline", "patrol3",
                                  "substation"])
def test_2d_plans_unchanged(cli_subprocess, name: str) -> None:
    # a fresh process each: where lassos tie, the one returned follows the automaton's shape,
    # which Spot's formula cache makes depend on what the process translated before
    run = cli_subprocess("plan", ROOT / "workspaces" / f"{name}.yaml", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    data.pop("timings")
    data.pop("makespan")  # issue 24's addition to every plan's JSON, not altitude's
    assert "z" not in data["waypoints"][0]
    assert _digest(json.dumps(data, sort_keys=True).encode()) == BEFORE[name]


def test_2d_mission_files_unchanged(cli_subprocess, tmp_path) -> None:
    for suffix in ("plan", "waypoints", "geojson", "kml", "csv"):
        out = tmp_path / f"m.{suffix}"
        run = cli_subprocess("plan", ROOT / "workspaces" / "towers.yaml", "-o", out)
        assert run.returncode == 0, run.stderr
        assert _digest(out.read_bytes()) == BEFORE[f"towers.{suffix}"], suffix


HEDGE = {
    "bounds": {"x": [0, 24], "y": [0, 6]}, "grid": {"resolution": 1},
    "start": {"x": 2.5, "y": 3.5, "z": 1},
    "altitude": {"min": 1, "max": 8, "resolution": 1},
    "obstacles": [{"name": "hedge", "polygon": [[11.5, -1], [12.5, -1], [12.5, 7], [11.5, 7]],
                   "height": 2, "safety_buffer": 0.5}],
    "regions": [{"name": "goal", "rect": {"min": [20, 2], "max": [24, 5]}}],
}


def _lowest_clearing_layer(layers, spacing: float, top: float, keep: float) -> float:
    """The lowest layer whose voxels (its altitude +- spacing / 2) keep ``keep`` above
    ``top``."""
    return min(z for z in layers if z - spacing / 2 - top >= keep)


def test_hedge_flown_over_at_the_lowest_clearing_layer() -> None:
    r = plan(workspace_from_dict(HEDGE, "<hedge>"), "F goal & G !obs")
    assert r.classification == "feasible" and r.verification.ok
    keep = 0.5 + r.inflate
    want = _lowest_clearing_layer(r.grid["layers"], 1.0, 2.0, keep)
    zs = [w.z for w in r.waypoints]
    assert max(zs) == want, (zs, want)
    # the hedge spans the map: the path crosses its footprint, above it
    assert min(w.x for w in r.waypoints) < 11.5 and max(w.x for w in r.waypoints) > 12.5
    assert json.loads(json.dumps(r.to_dict()))["waypoints"][0]["z"] == zs[0]


def test_tower_flown_round() -> None:
    site = {
        "bounds": {"x": [0, 30], "y": [0, 20]}, "grid": {"resolution": 1},
        "start": {"x": 2.5, "y": 10.5, "z": 5},
        "altitude": {"min": 5, "max": 50, "resolution": 5},
        "obstacles": [{"name": "tower", "center": [15, 10], "radius": 1, "safety_radius": 2,
                       "height": 40}],
        "regions": [{"name": "goal", "rect": {"min": [26, 8], "max": [30, 13]}}],
    }
    r = plan(workspace_from_dict(site, "<tower>"), "F goal & G !obs")
    assert r.classification == "feasible" and r.verification.ok
    assert max(w.z for w in r.waypoints) < 40  # never above the tower's top
    pts = np.array([(2.5, 10.5)] + [(w.x, w.y) for w in r.waypoints])
    for a, b in itertools.pairwise(pts):  # round it in plan view
        t = np.linspace(0, 1, 400)[:, None]
        d = np.hypot(*((a + t * (b - a)) - (15, 10)).T).min()
        assert d >= 2 - 1e-9


CROSS = {
    "bounds": {"x": [0, 40], "y": [0, 30]}, "grid": {"resolution": 1},
    "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
    "start": {"x": 5.5, "y": 5.5, "z": 2},
    "altitude": {"min": 2, "max": 30, "resolution": 2},
    "lines": [{"name": "line", "points": [[0, 15], [40, 15]], "clearance": 3,
               "heights": [6, 6], "sag": 1, "crossing": "allowed"}],
    "regions": [{"name": "goal", "rect": {"min": [30, 24], "max": [38, 29]}}],
    "spec": "F goal & G !obs",
}


def _catenary(x0: float, x1: float, h: float, sag: float, n: int = 20001) -> np.ndarray:
    """Points (n, 2) (x, z) of the catenary between two attachments at height h, its
    lowest point ``sag`` below them mid-span: z = h - sag + a (cosh((x - m) / a) - 1)."""
    half = (x1 - x0) / 2
    a = brentq(lambda a: a * (math.cosh(half / a) - 1) - sag, half / 50, 1e6)
    x = np.linspace(x0, x1, n)
    return np.column_stack([x, h - sag + a * (np.cosh((x - x0 - half) / a) - 1)])


def _enu(lat: float, lon: float, origin: dict) -> tuple[float, float]:
    """East, north metres of (lat, lon) from the origin (WGS-84 local tangent plane to
    first order: ample over 50 m)."""
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    phi = math.radians(origin["lat"])
    n = a / math.sqrt(1 - e2 * math.sin(phi) ** 2)
    m = n * (1 - e2) / (1 - e2 * math.sin(phi) ** 2)
    return (math.radians(lon - origin["lon"]) * n * math.cos(phi),
            math.radians(lat - origin["lat"]) * m)


def test_line_across_the_map(cli, tmp_path) -> None:
    flat = {k: v for k, v in CROSS.items() if k != "altitude"}
    flat["start"] = {"x": 5.5, "y": 5.5}
    flat["lines"] = [{"name": "line", "points": [[0, 15], [40, 15]], "clearance": 3}]
    assert plan(workspace_from_dict(flat, "<2d>")).classification == "infeasible"
    forbidden = {**CROSS, "lines": [{**CROSS["lines"][0], "crossing": "forbidden"}]}
    assert plan(workspace_from_dict(forbidden, "<forbidden>")).classification == "infeasible"
    site = tmp_path / "cross.yaml"
    site.write_text(yaml.safe_dump(CROSS))
    run = cli("plan", site, "-o", tmp_path / "m.plan", "--json")
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["classification"] == "feasible"
    items = json.loads((tmp_path / "m.plan").read_text())["mission"]["items"]
    pts = [(*_enu(it["params"][4], it["params"][5], CROSS["origin"]), it["params"][6])
           for it in items if it["command"] == 16]
    pts = [(5.5, 5.5, 2.0)] + pts  # from the start, at its height
    # over the conductor: it hangs too low (5 m at mid-span, the band's floor 2 m) to pass under
    assert max(p[2] for p in pts) > 6 + 3
    curve = _catenary(0.0, 40.0, 6.0, 1.0)
    wire = np.column_stack([curve[:, 0], np.full(len(curve), 15.0), curve[:, 1]])
    for a, b in itertools.pairwise(pts):
        a, b = np.asarray(a), np.asarray(b)
        ab = b - a
        t = np.clip(((wire - a) @ ab) / max(float(ab @ ab), 1e-12), 0, 1)
        d = np.linalg.norm(wire - (a + t[:, None] * ab), axis=1).min()
        assert d >= 3.0, (a, b, d)


@pytest.mark.parametrize("suffix", ["waypoints", "geojson", "kml", "csv", "json", "kmz"])
def test_3d_mission_files_carry_each_altitude(cli, tmp_path, suffix: str) -> None:
    """Every format writes each waypoint at its own height (read back here: WPL's alt
    column, GeoJSON's third coordinate less the origin's altitude, ...) and the file is
    written at all (the project reads it back and verifies it in 3-D before it keeps it)."""
    site = tmp_path / "cross.yaml"
    site.write_text(yaml.safe_dump(CROSS))
    out = tmp_path / f"m.{suffix}"
    run = cli("plan", site, "-o", out, "--json")
    assert run.returncode == 0, run.stderr
    zs = [w["z"] for w in json.loads(run.stdout)["waypoints"]]
    way = json.loads(run.stdout).get("ending", {}).get("heights", [])
    ground = CROSS["origin"]["alt"]
    if suffix == "waypoints":
        rows = [r.split("\t") for r in out.read_text().splitlines()[1:]]
        got = [float(r[10]) for r in rows if r[3] == "16" and r[2] == "3"]
        # after the waypoints, the way home at its own heights
        assert got[len(zs):] == pytest.approx(way, abs=1e-3)
        got = got[:len(zs)]
    elif suffix == "geojson":
        feats = json.loads(out.read_text())["features"]
        got = [f["geometry"]["coordinates"][2] - ground for f in feats
               if f["properties"]["role"] == "waypoint"]
    elif suffix == "kml":
        import re

        marks = re.findall(r"<Folder>.*</Folder>", out.read_text(), re.DOTALL)[0]
        got = [float(c.split(",")[2]) - ground
               for c in re.findall(r"<coordinates>([^<]+)</coordinates>", marks)]
    elif suffix == "csv":
        import csv

        got = [float(r["z"]) for r in csv.DictReader(out.read_text().splitlines())]
    elif suffix == "json":
        got = [w["z"] for w in json.loads(out.read_text())]
    else:
        import re
        import zipfile

        text = zipfile.ZipFile(out).read("wpmz/waylines.wpml").decode()
        got = [float(v) for v in re.findall(r"<wpml:executeHeight>([^<]+)<", text)]
        assert got and set(got) <= set(zs) | set(way) and max(got) == max(zs + way)
        return
    assert got == pytest.approx(zs, abs=1e-3)
    assert max(zs) > min(zs)  # the plan climbs: the heights are the waypoints' own


def test_memory_guard_counts_voxels() -> None:
    """The guard refuses by voxels: a budget the plane's cells fit in but not its layers."""
    from ltlplan.exceptions import InputError
    from ltlplan.planning.resources import check_resources, estimate_bytes

    ws = workspace_from_dict(HEDGE, "<hedge>")
    nx, ny = ws.shape
    layers = len(ws.band.layers)
    budget = estimate_bytes(nx * ny * layers, 3, 8) - 1
    assert estimate_bytes(nx * ny, 3, 8) <= budget
    with pytest.raises(InputError, match=f"{nx} x {ny} x {layers} layers"):
        check_resources(ws, 3, budget)
    check_resources(ws, 3, budget + 1)


def test_shipped_line_crossing_climbs_over_the_conductor() -> None:
    """workspaces/altitude/line_crossing.yaml: feasible in 3-D, its plan crossing the line
    above the conductor's clearance (a catenary sampled densely here from its own equation),
    over the hedge's buffer; the same site without heights is infeasible."""
    from ltlplan.workspace import load_workspace

    path = ROOT / "workspaces" / "altitude" / "line_crossing.yaml"
    site = yaml.safe_load(path.read_text())
    r = plan(load_workspace(path))
    assert r.classification == "feasible", r.reason
    pts = np.asarray(r.path3d.polyline()[0], dtype=float)
    line = site["lines"][0]
    xz = _catenary(0.0, 40.0, line["heights"][0], line["sag"], n=4001)
    wire = np.column_stack([xz[:, 0], np.full(len(xz), 15.0), xz[:, 1]])
    crossings = 0
    for a, b in itertools.pairwise(pts):
        crossings += (a[1] - 15) * (b[1] - 15) < 0
        legs = a + np.linspace(0, 1, 401)[:, None] * (b - a)
        near = np.min(np.linalg.norm(legs[:, None, :] - wire[None, ::10], axis=2))
        if near < line["clearance"] + 2:  # close: measured against the dense curve
            d = np.min(np.linalg.norm(legs[:, None, :] - wire[None], axis=2))
            assert d >= line["clearance"], (a, b, d)
        over = legs[(legs[:, 1] >= 8 - 1) & (legs[:, 1] <= 9 + 1)]  # the hedge and its buffer
        assert np.all(over[:, 2] >= 2 + 1), (a, b)
    assert crossings >= 2  # there and back
    flat = {k: v for k, v in site.items() if k != "altitude"}
    flat["start"] = {k: v for k, v in site["start"].items() if k != "z"}
    flat["lines"] = [{k: line[k] for k in ("name", "points", "clearance")}]
    flat["obstacles"] = [{k: v for k, v in o.items() if k != "height"} for o in site["obstacles"]]
    assert plan(workspace_from_dict(flat, "<flat>")).classification == "infeasible"


HEDGE_WALL = {"bounds": {"x": [0, 10], "y": [0, 4]}, "grid": {"resolution": 0.5},
              "origin": {"lat": 47.3977, "lon": 8.5456, "alt": 488.0},
              "start": {"x": 1.0, "y": 2.0, "z": 1.0},
              "altitude": {"min": 1, "max": 5, "resolution": 0.5},
              "obstacles": [{"name": "hedge", "polygon": [[4.5, 0], [5.5, 0], [5.5, 4],
                                                          [4.5, 4]],
                             "safety_buffer": 0.3, "height": 2.0}],
              "regions": [{"name": "goal", "rect": {"min": [8, 1], "max": [9.5, 3]},
                           "z": [0.5, 1.6]}],
              "spec": "G !obs & F goal"}


@pytest.mark.parametrize("end", ["auto", "rtl"])
def test_3d_way_home_climbs_over_the_hedge(end: str) -> None:
    """A hedge 2 m tall across the whole site between the goal (low, 0.5-1.6 m) and home:
    the way home must climb over it. It is found (rtl), ends at home at the start's
    height, rises above the hedge's top, and keeps the safety radius: recomputed here on
    dense samples by shapely's plan distance to the hedge and the height gap over its
    top."""
    import shapely

    from ltlplan.planning.ending import plan_ending

    ws = workspace_from_dict(HEDGE_WALL)
    r = plan(ws)
    assert r.classification == "feasible"
    e = plan_ending(r, end, ws.start[:2])
    assert e.kind == "rtl", e.warnings
    assert len(e.heights) == len(e.waypoints)
    assert e.waypoints[-1] == (1.0, 2.0) and e.heights[-1] == pytest.approx(1.0)
    last = r.waypoints[-1]
    way = np.array([(last.x, last.y, last.z),
                    *((x, y, z) for (x, y), z in zip(e.waypoints, e.heights))])
    assert way[:, 2].max() > 2.0
    dense = np.vstack([np.linspace(a, b, 400) for a, b in itertools.pairwise(way)])
    hedge = shapely.Polygon(HEDGE_WALL["obstacles"][0]["polygon"])
    plan_gap = shapely.distance(hedge, shapely.points(dense[:, :2]))
    gap = np.hypot(plan_gap, np.maximum(0.0, dense[:, 2] - 2.0))
    assert gap.min() >= ws.obstacles[0].safety_radius


def test_3d_way_home_written_at_its_altitudes(cli, tmp_path) -> None:
    """The written WPL file (read back here by its columns) flies the way home after the
    mission's waypoints at each of its points' own altitude, the climb over the hedge
    included."""
    from ltlplan.planning.ending import plan_ending

    site = tmp_path / "wall.yaml"
    site.write_text(yaml.safe_dump(HEDGE_WALL))
    out = tmp_path / "m.waypoints"
    run = cli("plan", site, "-o", out, "--end", "rtl")
    assert run.returncode == 0, run.stderr
    ws = workspace_from_dict(HEDGE_WALL)
    e = plan_ending(plan(ws), "rtl", ws.start[:2])
    rows = [r.split("\t") for r in out.read_text().splitlines()[1:]]
    nav = [float(r[10]) for r in rows if r[3] == "16" and r[2] == "3"]
    assert nav[-len(e.heights):] == pytest.approx(list(e.heights), abs=1e-3)
    assert any(r[3] == "20" for r in rows)  # the RTL item after the way home


def test_memory_guard_prices_the_relaxed_voxel_product() -> None:
    """The relaxed search's CSR product on voxels: its edges, built here, are within the
    guard's bound (voxel moves x automaton states per product state), and a budget that
    the plane's pricing would pass but the bound does not is refused in one line, before
    anything is built."""
    from ltlplan.exceptions import InputError
    from ltlplan.planning.resources import check_resources, csr_moves, estimate_bytes
    from ltlplan.spec.automaton import buchi
    from ltlplan.transys.grid3d import build_grid3d
    from ltlplan.transys.product import build_product

    ws = workspace_from_dict(HEDGE, "<hedge>")
    automaton = buchi("G !obs & F goal")
    q = automaton.num_states
    grid = build_grid3d(ws, True)
    product = build_product(grid, automaton)
    assert product.csr.nnz <= grid.num_cells * q * (csr_moves(ws, q, True) + 1)
    cells = grid.num_cells
    budget = estimate_bytes(cells, q, csr_moves(ws, q, True), True) - 1
    assert estimate_bytes(cells, q, ws.connectivity, True) <= budget
    with pytest.raises(InputError) as err:
        check_resources(ws, q, budget, relaxed=True)
    assert "\n" not in str(err.value) and "layers" in str(err.value)
    check_resources(ws, q, budget)  # the search proper (not relaxed) fits


def test_thin_sagging_corridor_planned_inside_its_band() -> None:
    """A 1 m corridor 1 m above a conductor sagging 2 m over 20 m, layers 0.5 m apart as
    given (the band less the tube holds none): planned feasible, and every point of the
    flown path from the start to the corridor's end, sampled every 5 cm, lies in the
    corridor's prism and band (region_depth >= 0): the layers the planner picks hold the
    band and the 3-D shortcuts do not cut the catenary's chord out of it."""
    from ltlplan.geometry.solids import region_depth

    data = {"bounds": {"x": [0, 20], "y": [0, 8]}, "grid": {"resolution": 0.25},
            "altitude": {"min": 10, "max": 15, "resolution": 0.5},
            "lines": [{"name": "l", "points": [[0, 4], [20, 4]], "clearance": 1,
                       "heights": [12, 12], "sag": 2, "crossing": "allowed"}],
            "inspections": [{"name": "span", "line": "l", "from": 0.1, "to": 0.9,
                             "standoff": 2.5, "side": "right", "width": 1.0, "offset": 1}],
            "spec": "G !obs & F (span_start & (span U span_end))"}
    probe = workspace_from_dict({**data, "start": {"x": 1, "y": 1}}, "<thin>")
    span = next(r for r in probe.regions if r.name == "span")
    # the start inside the corridor, at its band's centre there (2.6 m along the line)
    data["start"] = {"x": 2.6, "y": 1.5, "z": float(np.interp(2.6, *np.array(
        span.z_profile).T))}
    ws = workspace_from_dict(data, "<thin>")
    r = plan(ws)
    assert r.classification == "feasible", r.reason
    pts = np.array([ws.start3, *((w.x, w.y, w.z) for w in r.waypoints)])
    dense = np.vstack([np.linspace(a, b, max(2, int(np.linalg.norm(b - a) / 0.05) + 1))
                       for a, b in itertools.pairwise(pts)])
    assert region_depth(span, dense).min() >= 0

"""An inspection goes through the classes every plan does (issue 21): a gap only the physical
radii open is possibly feasible, a gap too narrow for the grid is found by refining, hover
points lie the tube deep in their regions (recomputed with shapely), the battery is named
only when the site allows a plan, and the memory guard counts the inspection's arrays."""

from __future__ import annotations

import copy

import pytest
import shapely
from conftest import GAP_WS
from test_refine_gaps import _towers

from ltlplan.exceptions import InputError
from ltlplan.planning import plan
from ltlplan.planning.resources import estimate_bytes
from ltlplan.workspace import workspace_from_dict


def _gap() -> dict:
    """The shared gap site with a small inflation (0.1 m): the physical radii leave the gap
    open for it, the safety radii close it."""
    site = copy.deepcopy(GAP_WS)
    site["grid"]["inflate"] = 0.1
    return site


def _with_photo(data: dict, battery: float | None = None) -> dict:
    """The site with a ``photo`` action in ``goal`` (and a battery: a station at the start)."""
    site = copy.deepcopy(data)
    site["actions"] = [{"name": "photo", "at": "goal", "hover": 2, "photos": 1}]
    site.setdefault("vehicle", {}).update({"v_max": 2, "v_cruise": 1})
    if battery is not None:
        sx, sy = site["start"]["x"], site["start"]["y"]
        site["regions"] = [*site["regions"], {"name": "pad", "disc": {
            "center": [sx, sy], "radius": 0.3}}]
        site["stations"] = [{"region": "pad", "swap_time": 10}]
        site["vehicle"].update({"battery": {"energy_wh": battery, "reserve": 0.2},
                                "power": [[0, 100], [2, 100]]})
    return site


def _hover_depths(result) -> list[float]:
    """How deep each hover point lies in its action's region (shapely)."""
    ws = result.workspace
    regions = {r.name: r.shape.geometry for r in ws.regions}
    out = []
    for s in result.sortie_plan or ():
        for k, action in s.actions:
            p = shapely.Point(s.waypoints[k].x, s.waypoints[k].y)
            g = regions[action.at]
            out.append(g.exterior.distance(p) if g.contains(p) else -g.distance(p))
    return out


def test_a_gap_only_the_physical_radii_open_is_possibly_feasible_with_actions_too():
    bare = plan(workspace_from_dict(_gap()), formula="G !obs & F goal")
    photo = plan(workspace_from_dict(_with_photo(_gap())), formula="G !obs & F photo")
    assert bare.classification == photo.classification == "possibly_feasible", photo.reason
    assert photo.relaxed and photo.verified["margins"], photo.verified
    assert photo.reason == bare.reason
    # the least margin length first, as for any plan: ending at the photo costs no more
    # margin than ending in the goal
    assert photo.margin_length == pytest.approx(bare.margin_length, abs=1e-6)
    flown = plan(workspace_from_dict(_with_photo(_gap(), battery=1.0)),
                 formula="G !obs & F photo")
    assert flown.classification == "possibly_feasible", flown.reason
    assert flown.sortie_plan and flown.verified["ok"]
    # there and back through the gap: twice the margin of the way there
    assert flown.margin_length == pytest.approx(2 * bare.margin_length, abs=1e-6)
    assert all(d >= flown.tube - 1e-9 for d in _hover_depths(flown)), _hover_depths(flown)


def test_a_gap_too_narrow_for_the_grid_is_found_by_refining_with_actions_too():
    data = _towers(0.45)
    bare = plan(workspace_from_dict(data), formula="G !obs & F goal")
    photo = plan(workspace_from_dict(_with_photo(data, battery=1.0)),
                 formula="G !obs & F photo")
    assert bare.classification == photo.classification == "feasible", photo.reason
    assert photo.grid["resolution"] == bare.grid["resolution"] < data["grid"]["min_resolution"]
    assert photo.verified["ok"] and photo.sortie_plan
    depths = _hover_depths(photo)
    assert depths and min(depths) >= photo.tube - 1e-9 > 0


def test_the_battery_is_named_only_where_the_site_allows_a_plan():
    data = _towers(0.45)
    small = plan(workspace_from_dict(_with_photo(data, battery=0.05)),
                 formula="G !obs & F photo")
    assert small.classification == "infeasible"
    assert small.reason.startswith("no battery can fly photo"), small.reason
    assert "Wh" in small.reason
    closed = _with_photo(_towers(-0.5), battery=1.0)  # walled in: no battery helps
    shut = plan(workspace_from_dict(closed), formula="G !obs & F photo")
    assert shut.classification == "infeasible"
    assert "battery" not in shut.reason, shut.reason


def test_the_memory_guard_counts_the_inspection_search():
    data = _with_photo(GAP_WS, battery=1.0)
    ws = workspace_from_dict(data, "site.yaml")
    nx, ny = ws.shape
    plain = estimate_bytes(nx * ny, 3, ws.connectivity)
    inspect = estimate_bytes(nx * ny, 3, ws.connectivity, inspection=True)
    assert inspect > 2 * plain
    with pytest.raises(InputError) as err:
        plan(ws, formula="G !obs & F photo", max_memory=(plain + inspect) // 2)
    first = str(err.value).splitlines()[0]
    assert first.startswith("site.yaml: grid.resolution:") and "GiB" in first

"""The path value: its polylines against a walk spelled out here from the definition (start,
prefix, the cycle laps times and closed when it recurs, the way home), and the plans,
replans and endings that expose it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from ltlplan.export.formats import mission_path
from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.verify import lasso_letters, verify_lasso
from ltlplan.planning import plan
from ltlplan.planning.ending import Ending, plan_ending
from ltlplan.planning.replan import Replan

# few distinct coordinates, so that repeats (hovering, a loop through one point) are common
_POINT = st.tuples(st.sampled_from([0.0, 1.0, 2.5]), st.sampled_from([0.0, 1.0]))
_POINTS = st.lists(_POINT, max_size=5).map(tuple)


def _walk(start, prefix, cycle, laps, home):
    """The vertices flown, by hand: every lap in full, the loop closed only when it visits
    two places or more."""
    places = {tuple(p) for p in cycle}
    laps_flown = laps if len(places) > 1 else 1
    closing = [cycle[0]] if len(places) > 1 else []
    return [start, *prefix, *(list(cycle) * laps_flown), *closing, *home]


def _runs(points):
    return [p for p, _ in itertools.groupby(points)]


@given(start=_POINT, prefix=_POINTS, cycle=_POINTS.filter(bool), laps=st.integers(1, 4),
       home=_POINTS)
def test_polyline_is_the_walk_without_repeats(start, prefix, cycle, laps, home):
    path = LassoPath(start, prefix, cycle, laps, home)
    walk = _walk(start, prefix, cycle, laps, home)
    assert path.vertices() == walk
    assert path.recurs == (len(set(cycle)) > 1)
    pts, lap = path.polyline()
    assert [tuple(p) for p in pts.tolist()] == _runs(walk)
    assert all(np.any(a != b) for a, b in itertools.pairwise(pts))
    line = shapely.LineString(pts) if len(pts) > 1 else shapely.Point(pts[0])
    assert path.length() == pytest.approx(line.length)
    if not path.recurs:
        assert lap is None
        return
    # from the vertex opening the last lap, the polyline flies one lap and then home
    last_lap = _runs([*cycle, cycle[0], *home])
    rest = [tuple(p) for p in pts[lap:].tolist()]
    assert rest == last_lap


@given(start=_POINT, prefix=_POINTS, cycle=_POINTS.filter(bool), laps=st.integers(1, 3))
def test_order_indexes_the_vertices_and_a_lap_closes_always(start, prefix, cycle, laps):
    path = LassoPath(start, prefix, cycle, laps)
    both = list(prefix) + list(cycle)
    assert [both[i] for i in path.order()] == path.vertices()[1:]
    assert path.lap() == [start, *prefix, *cycle, cycle[0]]
    assert path.vertices(close=False) == [start, *prefix,
                                          *(list(cycle) * (laps if path.recurs else 1))]


def test_of_splits_by_phase_and_refuses_disorder():
    from ltlplan.paths.waypoints import Waypoint

    wps = [Waypoint(1, 0, (), "prefix"), Waypoint(2, 0, (), "suffix"),
           Waypoint(2, 1, (), "suffix")]
    path = LassoPath.of(wps, (0, 0), laps=2)
    assert (path.start, path.prefix, path.cycle, path.laps) == (
        (0.0, 0.0), ((1.0, 0.0),), ((2.0, 0.0), (2.0, 1.0)), 2)
    with pytest.raises(ValueError, match="before the suffix"):
        LassoPath.of(wps[::-1])
    with pytest.raises(ValueError, match="phase"):
        LassoPath.of([Waypoint(1, 0, (), "middle")])


@pytest.fixture(scope="module")
def towers():
    return plan("workspaces/towers.yaml", spec_file="specs/towers_patrol.ltl")


def test_a_plan_and_its_ending_expose_the_mission_path(towers):
    r = towers
    path = r.path
    assert path.start == tuple(r.workspace.start[:2])
    assert list(path.prefix + path.cycle) == [(w.x, w.y) for w in r.waypoints]
    ending = plan_ending(r, "rtl", r.workspace.start[:2], laps=2)
    assert ending.path.start is None and ending.path.home == ending.waypoints
    assert Ending("land", ((1.0, 1.0),)).path.home == ()
    # the exported mission's path is the plan's walk followed by the way home
    wps = [(w.x, w.y) for w in r.waypoints]
    cycle = [(w.x, w.y) for w in r.waypoints if w.phase == "suffix"]
    assert mission_path(r, ending) == [path.start, *wps, cycle[0], *ending.waypoints]


def test_the_letters_are_the_verified_word(towers):
    r = towers
    ws = r.workspace
    assert r.path.letters(ws, r.relaxed) == lasso_letters(ws, r.path.start, r.path.prefix,
                                                         r.path.cycle, r.relaxed)
    assert tuple(map(tuple, r.path.letters(ws, r.relaxed))) == r.verification.letters
    with pytest.raises(ValueError, match="start"):
        Replan("feasible", "", r.waypoints).path.letters(ws)


def test_a_replan_path_verifies_from_where_the_vehicle_is(towers):
    """A replan carries no start: its path from the start handed to it is the plan's."""
    r = towers
    again = Replan("feasible", "", r.waypoints, r.relaxed, formula=r.buchi).path
    assert again.start is None
    moved = LassoPath(r.path.start, again.prefix, again.cycle)
    v = verify_lasso(r.workspace, r.buchi, moved.start, moved.prefix, moved.cycle,
                     required=r.inflate, relaxed=r.relaxed)
    assert v.ok and v.path == tuple(moved.lap())

"""The tracked path: the plan's lasso as one polyline, moved onto corridor middles and rounded,
checked against the site independently of how it was built."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely

from ltlplan.geometry import Corridor
from ltlplan.paths.follow import margin_depths, tracked_path
from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.verify import verify_lasso
from ltlplan.planning import plan
from ltlplan.robustness import inflation
from ltlplan.workspace import load_workspace

SITES = [("workspaces/powerline.yaml", "specs/patrol_spans.ltl"),
         ("workspaces/powerline.yaml", None), ("workspaces/substation.yaml", None),
         ("workspaces/towers.yaml", "specs/towers_patrol.ltl"), ("workspaces/paper_fig1.yaml", None)]


@pytest.fixture(scope="module", params=SITES, ids=lambda p: f"{p[0]}-{p[1]}")
def planned(request):
    site, spec = request.param
    ws = load_workspace(site)
    return ws, plan(ws, spec_file=spec)


def test_polyline_flies_the_suffix_laps_times_and_closes_it():
    pts, lap = LassoPath((0.0, 0.0), ((1.0, 0.0),), ((2.0, 0.0), (2.0, 1.0), (3.0, 1.0)),
                         3).polyline()
    assert pts[0].tolist() == [0.0, 0.0] and pts[-1].tolist() == [2.0, 0.0]
    assert len(pts) == 2 + 3 * 3 + 1
    assert pts[lap].tolist() == [2.0, 0.0] and lap == len(pts) - 4
    one, none = LassoPath((0.0, 0.0), ((1.0, 0.0),), ((2.0, 0.0),), 5).polyline()
    assert one.tolist() == [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]] and none is None


def test_smoothed_path_verifies_on_its_own(planned):
    """The path handed to the loop is a lasso that verify_lasso, run here again, accepts,
    at least as clear of every obstacle as the plan's waypoints."""
    ws, result = planned
    path = tracked_path(ws, result, laps=2)
    assert path.verified
    start = ws.start[:2]
    got = verify_lasso(ws, result.spec.formula, start, path.prefix, path.suffix,
                       required=inflation(ws), relaxed=result.relaxed)
    assert got.word
    pre = [(w.x, w.y) for w in result.waypoints if w.phase == "prefix"]
    suf = [(w.x, w.y) for w in result.waypoints if w.phase == "suffix"]
    plain = verify_lasso(ws, result.spec.formula, start, pre, suf, required=inflation(ws),
                         relaxed=result.relaxed)
    assert got.clearance >= min(plain.clearance, inflation(ws)) - 1e-9
    # the flown polyline is the lasso: start, prefix, then the loop twice, closed
    loop = np.asarray(path.suffix)
    assert np.allclose(path.points[0], start)
    if len(loop) > 1:
        assert np.allclose(path.points[-1], loop[0])
        tail = path.points[-2 * len(loop) - 1:]
        assert np.allclose(tail[:-1], np.vstack([loop, loop]))
        assert path.s[np.searchsorted(path.s, path.lap_start)] == pytest.approx(path.lap_start)


def test_corridor_stretches_lie_on_the_corridor_middle(planned):
    """Every vertex of the tracked path inside a corridor lies on its stand-off line (from
    the corridor's own midline, measured with shapely), except within two turn radii of
    where it enters or leaves (the rounded corners)."""
    ws, result = planned
    path = tracked_path(ws, result)
    corridors = [r for r in ws.regions if isinstance(r.shape, Corridor)
                 and not r.name.endswith(("_start", "_end"))]
    if not corridors:
        pytest.skip("no corridor on this site")
    room = 2 * ws.vehicle.v_cruise / ws.vehicle.omega_max
    on = 0
    for region in corridors:
        mid = shapely.LineString(region.shape.midline())
        inside = region.contains(path.points)
        edges = np.flatnonzero(np.diff(inside.astype(int)) != 0)
        ends = np.r_[path.s[edges], path.s[np.minimum(edges + 1, len(path.s) - 1)]]
        far = np.abs(path.s[:, None] - ends[None]).min(axis=1) > room if len(ends) else True
        deep = inside & far
        d = shapely.distance(mid, shapely.points(path.points[deep]))
        assert np.all(d < 1e-6), region.name
        on += int(deep.sum())
    assert on > 0


def test_rounded_corners_keep_the_turn_radius(planned):
    """Consecutive vertices on arcs lie on circles no tighter than half the turn radius."""
    ws, result = planned
    path = tracked_path(ws, result)
    radius = ws.vehicle.v_cruise / ws.vehicle.omega_max
    a, b, c = path.points[:-2], path.points[1:-1], path.points[2:]
    ab, bc, ca = (np.hypot(*(q - p).T) for p, q in ((a, b), (b, c), (c, a)))
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    turn = np.abs(np.angle(np.exp(1j * (np.arctan2(*(c - b).T[::-1])
                                        - np.arctan2(*(b - a).T[::-1])))))
    arc = (turn > 1e-6) & (turn < np.radians(10)) & (np.maximum(ab, bc) < radius)
    circum = ab * bc * ca / np.maximum(2 * cross, 1e-300)
    assert np.all(circum[arc] >= 0.5 * radius - 1e-9)


def test_unsmoothed_path_is_the_waypoints():
    ws = load_workspace("workspaces/towers.yaml")
    result = plan(ws)
    path = tracked_path(ws, result, smooth=False)
    wps = [(w.x, w.y) for w in result.waypoints]
    assert not path.smoothed
    pts = [tuple(p) for p in path.points.tolist()]
    assert pts[0] == tuple(ws.start[:2]) and all(p in pts for p in wps)


def test_margin_depths_match_a_dense_sampling():
    ws = load_workspace("workspaces/narrow_gap.yaml")
    rng = np.random.default_rng(5)
    pts = np.c_[np.linspace(0.5, 11.5, 7), 5 + rng.uniform(-0.8, 0.8, 7)]
    got = margin_depths(ws, pts)
    t = np.linspace(0, 1, 2001)[:, None]
    dense = np.vstack([a + t * (b - a) for a, b in itertools.pairwise(pts)])
    for ob in ws.obstacles:
        depth = ob.safety_radius - ob.distance(dense).min()
        if depth > 0:
            assert got[ob.name] == pytest.approx(depth, abs=1e-4)
        else:
            assert ob.name not in got

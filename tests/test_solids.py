"""3-D solids (issue 23): catenaries against their closed form, certified conductor and
prism distances against dense brute force (numpy, shapely)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlplan.geometry import Obstacle, PolygonObstacle, Rect, Region
from ltlplan.geometry.solids import (
    Band,
    catenary_points,
    conductor_curves,
    line_sheets,
    region_depth,
    segment_segment_distance,
    solid_of,
)

FAST = settings(max_examples=25, deadline=None, derandomize=True)


def _point_segments(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Brute force: each point's (n, 3) least distance to the segments a[i]-b[i]."""
    d = b - a
    den = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    s = np.clip(np.einsum("kij,ij->ki", points[:, None, :] - a, d) / den, 0.0, 1.0)
    gap = points[:, None, :] - (a + s[..., None] * d)
    return np.sqrt(np.einsum("kij,kij->ki", gap, gap)).min(axis=1)


def _dense(p, q, n=4001) -> np.ndarray:
    return np.asarray(p, float) + np.linspace(0, 1, n)[:, None] * (np.asarray(q, float)
                                                                    - np.asarray(p, float))


# ================================================================ catenaries

spans = st.tuples(st.floats(20, 400), st.floats(-15, 15), st.floats(0.05, 0.08))


@FAST
@given(spans)
def test_catenary_sag_ends_and_ode(span):
    length, dh, ratio = span
    sag = ratio * length / 2
    p0, p1 = (0.0, 0.0, 30.0), (length * 0.6, length * 0.8, 30.0 + dh)
    pts = catenary_points(p0, p1, sag, 2001)
    assert np.allclose(pts[0], p0) and np.allclose(pts[-1], p1)
    assert pts[1000, 2] == pytest.approx(30.0 + dh / 2 - sag, abs=1e-7)
    # a catenary: z'' / sqrt(1 + z'^2) is the constant 1 / a along the span
    t = np.hypot(pts[:, 0], pts[:, 1])
    h = t[1] - t[0]
    z1 = np.gradient(pts[:, 2], h)
    z2 = np.diff(pts[:, 2], 2) / h ** 2
    k = z2 / np.sqrt(1 + z1[1:-1] ** 2)
    assert np.ptp(k[5:-5]) < 1e-4 * k.mean()


def test_symmetric_span_matches_closed_form():
    length, a = 300.0, 900.0
    sag = a * (math.cosh(length / (2 * a)) - 1)
    pts = catenary_points((0, 0, 25), (length, 0, 25), sag, 7)
    x = pts[:, 0] - length / 2
    assert np.allclose(pts[:, 2], 25 + a * (np.cosh(x / a) - math.cosh(length / (2 * a))))


def test_zero_sag_is_the_chord():
    pts = catenary_points((0, 0, 10), (10, 0, 20), 0.0, 11)
    assert np.allclose(pts[:, 2], np.linspace(10, 20, 11))


def _line(sag=((3.0, 6.0), (2.0, 2.0)), wires=((0.0, 0.0),), crossing="allowed"):
    return Obstacle("l", ((0.0, 0.0), (120.0, 10.0), (200.0, -20.0)), 4.0, 4.0,
                    relaxable=False, heights=(20.0, 26.0, 18.0), sag=sag, wires=wires,
                    crossing=crossing)


def _true_curves(line, sags_per_span=9, n=3001) -> np.ndarray:
    """Dense points of every true curve of the sweep (several sags of each range)."""
    out = []
    core = np.asarray(line.core)
    for k in range(len(core) - 1):
        d = core[k + 1] - core[k]
        normal = np.array([-d[1], d[0]]) / np.hypot(*d)
        for dy, dz in line.wires:
            p = (*(core[k] + dy * normal), line.heights[k] + dz)
            q = (*(core[k + 1] + dy * normal), line.heights[k + 1] + dz)
            for s in np.linspace(*line.sag[k], sags_per_span):
                out.append(catenary_points(p, q, s, n))
    return np.vstack(out)


def test_polyline_error_bound_holds():
    line = _line()
    dense = _true_curves(line, sags_per_span=2)
    curves = conductor_curves(line)
    a = np.vstack([c.points[:-1] for c in curves])
    b = np.vstack([c.points[1:] for c in curves])
    gap = _point_segments(dense, a, b)
    assert gap.max() <= max(c.error for c in curves)


def test_sweep_holds_every_intermediate_sag():
    line = _line(sag=((2.0, 7.0), (1.0, 4.0)))
    for sheet in line_sheets(line):
        assert (sheet.top >= sheet.bottom - 1e-12).all()
    # every curve of the range lies in the ribbon: its distance to the solid is 0
    solid = solid_of(line)
    assert solid.distance(_true_curves(line, n=301)).max() == 0.0


def test_band_layers():
    assert Band(0.5, 3.0, 0.5).layers.tolist() == [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]


# ================================================================ certified distances

coords = st.floats(-30, 230)
heights = st.floats(0, 40)
segments = st.tuples(coords, st.floats(-40, 40), heights, coords, st.floats(-40, 40), heights)


@FAST
@given(segments, st.booleans())
def test_conductor_segment_distance_is_certified(seg, wires):
    line = _line(wires=((-2.0, 0.0), (2.0, 0.0), (0.0, 3.0)) if wires else ((0.0, 0.0),))
    solid = solid_of(line)
    a, b = np.array(seg[:3]), np.array(seg[3:])
    bound = solid.segment_distance(a, b)
    dense = _true_curves(line, sags_per_span=5, n=801)
    brute = float(_point_segments(dense, a[None], b[None]).min())
    assert bound <= brute + 1e-9
    # tight: the dense curves are 0.25 m apart at most, the sweep's sags 0.75 m
    assert brute - bound <= 2 * solid.error + 0.8


@FAST
@given(st.lists(st.tuples(coords, st.floats(-40, 40), heights), min_size=1, max_size=30))
def test_conductor_point_distance_and_cutoff(points):
    solid = solid_of(_line(sag=((3.0, 3.0), (2.0, 2.0))))
    pts = np.asarray(points)
    d = solid.distance(pts)
    dense = _true_curves(_line(sag=((3.0, 3.0), (2.0, 2.0))), sags_per_span=1, n=20001)
    brute = np.array([float(np.sqrt(((dense - p) ** 2).sum(axis=1)).min()) for p in pts])
    assert (d <= brute + 1e-9).all()
    assert (brute - d <= 2 * solid.error + 0.01).all()
    cut = solid.distance(pts, cutoff=5.0)
    assert (cut <= d + 1e-12).all()
    assert np.allclose(cut[d < 5.0], d[d < 5.0]) and (cut[d >= 5.0] >= 5.0 - 1e-12).all()


def test_gradient_is_the_distance_gradient():
    rng = np.random.default_rng(3)
    for solid in (solid_of(_line()),
                  solid_of(Obstacle("t", ((5.0, 5.0),), 1.0, 1.5, height=8.0)),
                  solid_of(PolygonObstacle.from_points("s", [(0, 0), (6, 0), (3, 5)], 1.0))):
        pts = rng.uniform([-20, -30, 0], [220, 30, 40], (200, 3))
        d, g = solid.distance_and_gradient(pts)
        h = 1e-5
        for axis in range(3):
            step = np.zeros(3)
            step[axis] = h
            fd = (solid.distance(pts + step) - solid.distance(pts - step)) / (2 * h)
            ok = d > 0.1
            assert np.allclose(fd[ok], g[ok, axis], atol=1e-4)


def _prism_brute(polygon, top, a, b, n=20001) -> float:
    pts = _dense(a, b, n)
    plan = shapely.distance(shapely.points(pts[:, :2]), polygon)
    dz = np.maximum(np.maximum(-pts[:, 2], pts[:, 2] - top), 0.0)
    return float(np.hypot(plan, dz).min())


polygons = st.sampled_from([
    [(0, 0), (6, 0), (6, 4), (0, 4)],
    [(0, 0), (8, 1), (3, 6)],
    [(0, 0), (6, 0), (6, 6), (3, 2), (0, 6)],  # not convex
])
near = st.floats(-8, 14)


@FAST
@given(polygons, st.floats(0.5, 10), st.tuples(near, near, st.floats(-1, 16), near, near,
                                                st.floats(-1, 16)))
def test_prism_segment_distance_matches_extruded_shapely(corners, top, seg):
    polygon = shapely.Polygon(corners)
    solid = solid_of(replace_height(PolygonObstacle.from_points("p", corners, 1.0), top))
    a, b = np.array(seg[:3]), np.array(seg[3:])
    exact = solid.segment_distance(a, b)
    brute = _prism_brute(polygon, top, a, b)
    length = float(np.linalg.norm(b - a))
    assert exact <= brute + 1e-9
    assert brute - exact <= length / 20000 + 1e-9
    pts = _dense(a, b, 50)
    plan = shapely.distance(shapely.points(pts[:, :2]), polygon)
    dz = np.maximum(np.maximum(-pts[:, 2], pts[:, 2] - top), 0.0)
    assert np.allclose(solid.distance(pts), np.hypot(plan, dz))


def replace_height(obstacle, height):
    from dataclasses import replace
    return replace(obstacle, height=height)


@FAST
@given(st.floats(0.3, 3), st.floats(0.5, 10), st.tuples(near, near, st.floats(-1, 16), near,
                                                         near, st.floats(-1, 16)))
def test_disc_prism_segment_distance(radius, top, seg):
    solid = solid_of(Obstacle("t", ((3.0, 2.0),), radius, radius, height=top))
    a, b = np.array(seg[:3]), np.array(seg[3:])
    brute = float(segment_segment_distance(a, b, [[3.0, 2.0, 0.0]], [[3.0, 2.0, top]])[0])
    pts = _dense(a, b, 20001)
    dense = float(np.hypot(np.hypot(pts[:, 0] - 3, pts[:, 1] - 2),
                           np.maximum(np.maximum(-pts[:, 2], pts[:, 2] - top), 0)).min())
    assert solid.segment_distance(a, b) == pytest.approx(brute, abs=1e-9)
    assert brute <= dense + 1e-9 and dense - brute <= np.linalg.norm(b - a) / 20000 + 1e-9


@FAST
@given(st.tuples(*[st.floats(-5, 5)] * 12))
def test_segment_segment_distance_brute_force(v):
    p0, p1, q0, q1 = (np.array(v[i:i + 3]) for i in range(0, 12, 3))
    exact = float(segment_segment_distance(p0, p1, [q0], [q1])[0])
    a, b = _dense(p0, p1, 1501), _dense(q0, q1, 1501)
    brute = float(_point_segments(a, q0[None], q1[None]).min())
    brute = min(brute, float(_point_segments(b, p0[None], p1[None]).min()))
    assert exact <= brute + 1e-9
    assert brute - exact <= (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / 1500


def test_unbounded_and_forbidden_are_plan_distances():
    wall = solid_of(_line(crossing="forbidden"))
    assert wall.is_prism and math.isinf(wall.top)
    pts = np.array([[60.0, 30.0, 500.0], [60.0, 30.0, 0.0]])
    assert np.allclose(wall.distance(pts), _line().distance(pts[:, :2]))
    tree = solid_of(Obstacle("t", ((0.0, 0.0),), 1.0, 1.0))
    assert tree.distance([[3, 4, 900]]).tolist() == [5.0]


def test_region_depth_is_the_prism_depth():
    r = Region("g", Rect((0.0, 0.0), (4.0, 4.0)), z=(2.0, 6.0))
    pts = np.random.default_rng(1).uniform([-2, -2, 0], [6, 6, 8], (400, 3))
    depth = region_depth(r, pts)
    inside = (np.all((pts[:, :2] >= 0) & (pts[:, :2] <= 4), axis=1)
              & (pts[:, 2] >= 2) & (pts[:, 2] <= 6))
    assert ((depth >= 0) == inside).all()
    box = shapely.box(0, 0, 4, 4)
    plan = shapely.distance(shapely.points(pts[inside, :2]), box.exterior)
    zgap = np.minimum(pts[inside, 2] - 2, 6 - pts[inside, 2])
    assert np.allclose(depth[inside], np.minimum(plan, zgap))

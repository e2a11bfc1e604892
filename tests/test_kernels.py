"""The compiled kernels of the closed loop, checked against independent computations.

Barriers against shapely's distances and nearest points; region tests against shapely; the whole control law against a numpy transcription of its formulas with cvxpy
solving the QPs; the unicycle step against its formula; and the rollouts for independence of
threads, batch and the polygon band. (The compiled QP solver and the max-min LP are checked
by tests/test_qp.py, which runs on them.)
"""

from __future__ import annotations

import dataclasses
import itertools
import threading

import numpy as np
import pytest
import shapely

from ltlplan.control.controller import ControlLaw, barriers
from ltlplan.control.modes import FALLBACK, HOLD, MODE_NAMES, NOMINAL, RELAXED
from ltlplan.control.qp import max_min_rate_batch, solve_qp_batch
from ltlplan.geometry import Disc, Obstacle, Polygon, Rect, Region, corridor
from ltlplan.geometry import compiled as gc
from ltlplan.robustness import resolved
from ltlplan.sim import rollout, unicycle
from ltlplan.sim.dynamics import unicycle_step, wrap_angle
from ltlplan.sim.simulate import FlightPlan, fly, simulate
from ltlplan.workspace import load_workspace

PAPER = "workspaces/paper_fig1.yaml"

OBSTACLES = (
    Obstacle("tower", ((2.0, 5.0),), 0.5, 1.0),
    # a conductor with a sharp joint and a straight one; not relaxable
    Obstacle("line", ((0.0, 0.0), (4.0, 1.0), (1.0, 3.0), (6.0, 3.0)), 1.5, 1.5, False),
    Obstacle("span", ((7.0, 7.0), (9.0, 9.5)), 0.3, 0.8),
)


def probe_points(rng, obstacles, count=400):
    """Random points, plus points on and near every core and its joints."""
    pts = [rng.uniform(-2, 10, (count, 2))]
    for ob in obstacles:
        core = np.array(ob.core)
        pts.append(core)
        pts.append(core + rng.normal(scale=0.05, size=core.shape))
        for a, b in itertools.pairwise(core):
            t = rng.uniform(0, 1, (10, 1))
            pts.append(a + t * (b - a))  # on the segment
            pts.append(a + t * (b - a) + rng.normal(scale=0.3, size=(10, 2)))
        if len(core) > 2:
            # equidistant from two segments at a joint: the bisector
            a, j, b = core[:3]
            u = (a - j) / np.linalg.norm(a - j) + (b - j) / np.linalg.norm(b - j)
            pts.append(j + np.outer(rng.uniform(0.1, 2, 10), u / np.linalg.norm(u)))
    return np.vstack(pts)


# ---------------------------------------------------------------- barriers


def test_barriers_match_obstacle_distance_and_normal():
    rng = np.random.default_rng(1)
    q = probe_points(rng, OBSTACLES)
    look = 0.2
    bars = barriers(OBSTACLES, q, look)
    for k, ob in enumerate(OBSTACLES):
        # independent of the project's geometry: shapely's distance and nearest point
        core = shapely.Point(ob.core[0]) if len(ob.core) == 1 else shapely.LineString(ob.core)
        dist = shapely.distance(core, shapely.points(q))
        np.testing.assert_allclose(bars.dist[:, k], dist, rtol=0, atol=1e-9)
        nearest = shapely.get_coordinates(shapely.shortest_line(core, shapely.points(q)))[::2]
        away = dist > 1e-6
        normal = (q - nearest) / np.where(away, dist, 1.0)[:, None]
        # at a joint's bisector both segments are nearest and the normals differ
        on_bisector = np.zeros(len(q), dtype=bool)
        if len(ob.core) > 2:
            seg_d = np.stack([shapely.distance(shapely.LineString(pair), shapely.points(q))
                              for pair in itertools.pairwise(ob.core)], 1)
            on_bisector = np.sort(seg_d, 1)[:, 1] - seg_d.min(1) < 1e-9
        ok = away & ~on_bisector
        np.testing.assert_allclose(bars.normal[ok, k], normal[ok], rtol=0, atol=1e-6)
        on_core = bars.dist[:, k] == 0
        assert on_core.sum() >= len(ob.core) and np.all(dist[on_core] < 1e-12)
        np.testing.assert_array_equal(bars.normal[on_core, k], [[1.0, 0.0]] * on_core.sum())
        np.testing.assert_allclose(np.linalg.norm(bars.normal[:, k], axis=1), 1.0, atol=1e-12)
        # the gradient really is the distance's: a step along it grows the distance by it
        # (on the random points, off the cores: joints' bisectors have no gradient)
        h = 1e-6
        rand = slice(0, 400)
        stepped = ob.distance(q[rand] + h * bars.normal[rand, k])
        np.testing.assert_allclose(stepped - dist[rand], h, rtol=1e-3)
        np.testing.assert_allclose(bars.h_safe[:, k], dist - (ob.safety_radius + look), atol=1e-12)
        np.testing.assert_allclose(bars.h_hard[:, k], dist - (ob.keep_out(True) + look),
                                   atol=1e-12)
    assert bars.soft.tolist() == [True, False, True]


def test_obstacle_arrays_layout():
    arrays = gc.obstacle_arrays(OBSTACLES)
    assert arrays.ptr.tolist() == [0, 1, 4, 5]
    assert arrays.seg[0].tolist() == [2.0, 5.0, 2.0, 5.0]  # a point is a degenerate segment
    assert arrays.seg[1:4].tolist() == [[0, 0, 4, 1], [4, 1, 1, 3], [1, 3, 6, 3]]
    assert arrays.safety.tolist() == [1.0, 1.5, 0.8]
    assert arrays.hard.tolist() == [0.5, 1.5, 0.3]
    assert arrays.soft.tolist() == [True, False, True]


# ---------------------------------------------------------------- regions


def make_regions():
    band = corridor([(5, 18), (20, 18), (35, 18)], 2.0, 28.0, 3.0, 1.0, "right")
    holed = shapely.box(0, 0, 10, 10).difference(shapely.box(3, 3, 6, 6))
    multi = shapely.union(shapely.box(0, 0, 2, 2), shapely.box(5, 5, 7, 8))
    regions = [
        Region("disc", Disc((1.0, 2.0), 1.5)),
        Region("rect", Rect((0.0, 0.0), (4.0, 3.0))),
        Region("poly", Polygon.from_points([(1, 6), (8, 4), (10, 12), (7, 19), (1, 17)])),
        Region("band", Polygon(band)),
        Region("holed", Polygon(holed)),
        Region("multi", Polygon(multi)),
        Region("line", Polygon(shapely.LineString([(0, 0), (1, 1)]))),  # not a polygon
    ]
    return regions, gc.region_arrays(regions)


def test_region_kinds():
    _, (rkind, rdat, rptr, _) = make_regions()
    assert rkind.tolist() == [gc.KIND_DISC, gc.KIND_RECT] + [gc.KIND_POLYGON] * 4 + [gc.KIND_PYTHON]
    assert rdat[0, :3].tolist() == [1.0, 2.0, 1.5] and rdat[1].tolist() == [0, 0, 4, 3]
    # the holed square: two closed rings of four edges; the multipolygon: two of four
    assert rptr[5] - rptr[4] == 8 and rptr[6] - rptr[5] == 8 and rptr[7] == rptr[6]


def region_probe(rng, region):
    """Random points over the region's bounds, and points on its boundary."""
    g = region.shape.geometry
    x0, y0, x1, y1 = g.bounds
    pts = [rng.uniform([x0 - 1, y0 - 1], [x1 + 1, y1 + 1], (3000, 2))]
    boundary = shapely.get_coordinates(g.boundary)
    pts.append(boundary)
    pts.append((boundary[:-1] + boundary[1:]) / 2)
    return np.vstack(pts), len(pts[0])


def test_region_containment_matches_shapely():
    regions, arrays = make_regions()
    rkind = arrays.kind
    rng = np.random.default_rng(2)
    for r, region in enumerate(regions):
        pts, n_random = region_probe(rng, region)
        if isinstance(region.shape, Rect):
            # corners, edges and their midpoints are exact floats: the closed boundary counts
            lo, hi = np.array(region.shape.min), np.array(region.shape.max)
            pts = np.vstack([pts, [lo, hi, [lo[0], hi[1]], [(lo[0] + hi[0]) / 2, lo[1]]]])
        if isinstance(region.shape, Disc):
            c, rad = np.array(region.shape.center), region.shape.radius
            pts = np.vstack([pts, c + [[rad, 0], [0, rad], [-rad, 0]]])
        out = np.empty(len(pts), dtype=np.int64)
        gc.regions_batch(r, pts, arrays, 1e-9, out)
        truth = region.contains(pts)
        if not isinstance(region.shape, Disc):  # a disc's shapely geometry is a 128-gon
            exact = shapely.intersects_xy(region.shape.geometry, pts[:, 0], pts[:, 1])
            assert np.array_equal(truth, exact)
        decided = out >= 0
        assert np.array_equal(out[decided] == 1, truth[decided]), region.name
        if rkind[r] == gc.KIND_PYTHON:
            assert not decided.any()
            continue
        if rkind[r] in (gc.KIND_DISC, gc.KIND_RECT):
            assert decided.all()
            continue
        # polygons: all but the boundary points are decided, and those are left to shapely
        assert decided[:n_random].mean() > 0.999
        assert truth[:n_random].any() and not truth[:n_random].all()
        on_boundary = shapely.distance(region.shape.geometry.boundary,
                                       shapely.points(pts)) < 1e-12
        assert on_boundary.sum() >= 8
        assert not decided[on_boundary].any()


# ---------------------------------------------------------------- the control law


def reference_inputs(law: ControlLaw, states, target, perturb):
    """The control law transcribed in numpy, barriers from geometry.py, QPs by cvxpy."""
    veh, p = law.vehicle, law.params
    obstacles = law.obstacles
    theta = states[:, 2]
    c, s = np.cos(theta), np.sin(theta)
    q = states[:, :2] + veh.lookahead * np.stack([c, s], 1)
    pairs = [ob.distance_and_normal(q) for ob in obstacles]
    dist = np.stack([d for d, _ in pairs], 1)
    normal = np.stack([n for _, n in pairs], 1)
    hard = np.array([ob.keep_out(relaxed=True) for ob in obstacles])
    bare = np.array([ob.safety_radius for ob in obstacles])
    soft = np.flatnonzero(hard < bare)
    safety = bare if law.radii is None else np.maximum(law.radii, hard)
    h_safe, h_hard = dist - (safety + veh.lookahead), dist - (hard + veh.lookahead)
    rho, rho_h = law.rho_safe, law.rho_keep
    rho_row = np.where(hard < bare, rho, rho_h)
    count, K = len(states), len(obstacles)

    def to_inputs(mu):
        return c * mu[:, 0] + s * mu[:, 1], (-s * mu[:, 0] + c * mu[:, 1]) / veh.lookahead

    # CPFF, scaled into the input box
    mu = -p.k_attr * (q - target)
    d = np.maximum(dist, 1e-9)
    d_infl = safety + p.influence
    gain = np.where(d <= d_infl, p.eta * (1.0 / d - 1.0 / d_infl) / d**2, 0.0)
    mu_nom = mu + np.einsum("bk,bkc->bc", gain, normal) + perturb
    v, w = to_inputs(mu_nom)
    scale = np.minimum.reduce([np.ones(count), veh.v_max / np.maximum(np.abs(v), 1e-300),
                               veh.omega_max / np.maximum(np.abs(w), 1e-300)])
    mu_nom = mu_nom * scale[:, None]
    # blend
    h_min = h_safe.min(axis=1)
    a = (np.hypot(veh.v_max, veh.lookahead * veh.omega_max) + max(rho, rho_h)) / p.alpha
    lam = (np.clip((2 * a - h_min) / a, 0, 1) if p.blend == "smooth"
           else (h_min < a).astype(float))
    box = np.stack([np.c_[c, s], np.c_[-c, -s], np.c_[-s, c], np.c_[s, -c]], 1)
    box_b = np.tile([veh.v_max, veh.v_max, veh.lookahead * veh.omega_max,
                     veh.lookahead * veh.omega_max], (count, 1))
    relaxed = np.zeros(count, dtype=bool)
    fallback = np.zeros(count, dtype=bool)
    mu_qp = np.full((count, 2), np.nan)
    todo = lam > 0
    if todo.any():
        A = np.concatenate([box, -normal], 1)[todo]
        rows = np.minimum(p.alpha * h_safe - rho_row, p.alpha * h_hard - rho_h)
        b = np.concatenate([box_b, rows], 1)[todo]
        res = solve_qp_batch(mu_nom[todo], A, b, backend="cvxpy")
        mu_qp[todo] = res.x
        failed = np.zeros(count, dtype=bool)
        failed[todo] = ~res.feasible
        fallback |= failed
        todo = failed
    if todo.any():
        z = np.zeros((count, 1))
        A = np.concatenate([np.concatenate([box, np.zeros((count, 4, 1))], 2),
                            np.concatenate([-normal, np.zeros((count, K, 1))], 2),
                            np.concatenate([-normal[:, soft], -np.ones((count, len(soft), 1))], 2),
                            np.broadcast_to([[[0.0, 0.0, -1.0]]], (count, 1, 3))], 1)
        b = np.concatenate([box_b, p.alpha * h_hard - rho_h, p.alpha * h_safe[:, soft] - rho,
                            z], 1)
        res = solve_qp_batch(np.c_[mu_nom, z][todo], A[todo], b[todo],
                             weights=[p.k1, p.k1, p.k2], backend="cvxpy")
        mu_qp[todo] = res.x[:, :2]
        got = np.zeros(count, dtype=bool)
        got[todo] = res.feasible
        relaxed |= got
        failed = np.zeros(count, dtype=bool)
        failed[todo] = ~res.feasible
        todo = failed
    if todo.any():
        fallback |= todo
        n = normal[todo]
        ct, st = c[todo, None], s[todo, None]
        rates = np.stack([n[..., 0] * ct + n[..., 1] * st,
                          veh.lookahead * (-n[..., 0] * st + n[..., 1] * ct)], 2)
        u = max_min_rate_batch(rates, p.alpha * h_hard[todo], [-veh.v_max, -veh.omega_max],
                               [veh.v_max, veh.omega_max])
        mu_qp[todo] = np.stack([ct[:, 0] * u[:, 0] - veh.lookahead * st[:, 0] * u[:, 1],
                                st[:, 0] * u[:, 0] + veh.lookahead * ct[:, 0] * u[:, 1]], 1)
    on = lam > 0
    mu = mu_nom.copy()
    mu[on] = lam[on, None] * mu_qp[on] + (1 - lam[on, None]) * mu_nom[on]
    v, w = to_inputs(mu)
    return (np.clip(v, -veh.v_max, veh.v_max), np.clip(w, -veh.omega_max, veh.omega_max), lam,
            relaxed, fallback)


@pytest.mark.parametrize("mode, blend, alpha, seed", [
    (NOMINAL, "hard", 1.0, 1), (RELAXED, "hard", 1.0, 2), (NOMINAL, "smooth", 4.0, 3),
    (RELAXED, "smooth", 4.0, 4), (HOLD, "hard", 4.0, 5)])
def test_law_matches_numpy_reference(mode, blend, alpha, seed):
    """The compiled law against its transcription; relaxed laws keep shifted safety radii
    (one below the physical radius, which then counts), and rho_hard differs from rho."""
    ws = load_workspace(PAPER)
    params = dataclasses.replace(resolved(ws).controller, blend=blend, alpha=alpha, k2=3.0)
    rng = np.random.default_rng(seed)
    count = 70
    # around the obstacles, many inside their barriers (alpha = 4 drives the chain to its
    # end), and anywhere
    centers = np.array([[2.0, 5.0], [2.5, 1.5], [8.0, 8.2]])
    xy = centers[rng.integers(0, 3, count)] + rng.uniform(-1.6, 1.6, (count, 2))
    xy[::3] = rng.uniform([-2, -2], [12, 12], (len(xy[::3]), 2))
    states = np.c_[xy, rng.uniform(-np.pi, np.pi, count)]
    target = rng.uniform(0, 10, (count, 2))
    perturb = rng.normal(scale=0.2, size=(count, 2)) * (rng.random((count, 1)) < 0.3)
    radii = (0.7, 1.5, 0.2) if mode == RELAXED else None
    law = ControlLaw(OBSTACLES, ws.vehicle, params, mode=mode, rho=0.05, rho_hard=0.12,
                     radii=radii)
    got = law.inputs(states, target, perturb)
    ref = reference_inputs(law, states, target, perturb)
    np.testing.assert_allclose(got.v, ref[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(got.omega, ref[1], rtol=0, atol=1e-6)
    np.testing.assert_allclose(got.lam, ref[2], rtol=0, atol=1e-12)
    assert np.array_equal(got.relaxed, ref[3]) and np.array_equal(got.fallback, ref[4])
    # the states exercise what they should
    assert 0 < (got.lam > 0).sum() < count
    if blend == "smooth":
        assert ((got.lam > 0) & (got.lam < 1)).any()
    if alpha > 1:
        assert got.fallback.any() and not got.fallback.all()
    # and the cvxpy backend of the same compiled law agrees with the fast one
    other = dataclasses.replace(law, backend="cvxpy").inputs(states, target, perturb)
    np.testing.assert_allclose(other.v, got.v, rtol=0, atol=1e-6)
    np.testing.assert_allclose(other.omega, got.omega, rtol=0, atol=1e-6)
    assert np.array_equal(other.fallback, got.fallback)


def test_law_without_obstacles_is_the_clipped_attraction():
    ws = load_workspace(PAPER)
    law = ControlLaw((), ws.vehicle, resolved(ws).controller)
    states = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    got = law.inputs(states, np.array([[0.5, 0.0], [9.0, 1.0]]))
    assert got.lam.tolist() == [0.0, 0.0] and not got.fallback.any()
    # q = (0.2, 0): mu = (0.3, 0) is inside the box, v = 0.3
    np.testing.assert_allclose([got.v[0], got.omega[0]], [0.3, 0.0], atol=1e-15)
    assert abs(got.v[1]) <= 1 and abs(got.omega[1]) <= 2


# ---------------------------------------------------------------- dynamics


def test_unicycle_step_and_wrap_match_their_formulas():
    rng = np.random.default_rng(4)
    B = 500
    states = np.c_[rng.normal(size=(B, 2)), rng.uniform(-np.pi, np.pi, B)]
    states[:5, 2] = [np.pi, -np.pi + 1e-16, 3.1, -3.1, 0.0]
    v, w = rng.normal(size=B), rng.normal(scale=40, size=B)
    noise = rng.normal(size=(B, 3))
    sigma = np.array([0.02, 0.03, 0.5])
    dt = 0.02
    for xi, sg in ((None, None), (noise, sigma)):
        out = unicycle_step(states, v, w, dt, xi, sg)
        th = states[:, 2]
        ref = np.c_[states[:, 0] + v * np.cos(th) * dt, states[:, 1] + v * np.sin(th) * dt,
                    th + w * dt]
        if xi is not None:
            ref = ref + np.sqrt(dt) * xi * sg
        ref[:, 2] = np.mod(ref[:, 2] + np.pi, 2 * np.pi) - np.pi
        ref[ref[:, 2] == -np.pi, 2] = np.pi
        np.testing.assert_allclose(out[:, :2], ref[:, :2], rtol=0, atol=1e-15)
        np.testing.assert_array_equal(out[:, 2], ref[:, 2])
    angles = np.r_[np.linspace(-20, 20, 4001), np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.0,
                   np.nextafter(np.pi, 4), np.nextafter(-np.pi, -4)]
    wrapped = np.array([unicycle.wrap(a) for a in angles])
    ref = np.mod(angles + np.pi, 2 * np.pi) - np.pi
    ref[ref == -np.pi] = np.pi
    np.testing.assert_array_equal(wrapped, ref)
    np.testing.assert_array_equal(wrap_angle(angles), ref)
    assert wrap_angle(angles.reshape(-1, 1)).shape == (len(angles), 1)
    assert np.all((wrapped > -np.pi) & (wrapped <= np.pi))


# ---------------------------------------------------------------- rollouts


def fields(rolls):
    return {f: getattr(rolls, f) for f in rolls.__dataclass_fields__}


def assert_same_rollouts(a, b):
    for name, value in fields(a).items():
        assert np.array_equal(value, getattr(b, name), equal_nan=True), name


def test_rollouts_do_not_depend_on_the_threads(monkeypatch):
    ws = load_workspace("workspaces/narrow_gap.yaml")
    base = simulate(ws, runs=7, seed=5)
    law = base.law
    assert law.mode == RELAXED
    threads = []
    original = rollout.fly_serial

    def spy(ids, *args):
        threads.append(threading.current_thread().name)
        return original(ids, *args)

    monkeypatch.setattr(rollout, "fly_serial", spy)
    with rollout.RolloutPool(threads=1, chunk=2) as pool:
        one = fly(ws, law, base.flight, runs=7, seed=5, pool=pool)
    assert set(threads) == {threading.main_thread().name}
    threads.clear()
    with rollout.RolloutPool(threads=2, chunk=2) as pool:  # 7 rollouts in 4 tasks
        two = fly(ws, law, base.flight, runs=7, seed=5, pool=pool)
        workers = pool._pool
    # four tasks for the first block of steps, on the pool (which worker takes each is up
    # to the OS; later blocks have fewer rollouts left)
    assert len(threads) >= 4
    assert all(t.startswith("ltlplan-fly") for t in threads)
    assert workers is not None and workers._shutdown  # the pool was closed on exit
    assert_same_rollouts(one, two)
    assert_same_rollouts(one, base.rollouts)


def test_lockstep_rollouts_are_the_single_ones():
    ws = load_workspace(PAPER)
    batch = simulate(ws, runs=4, seed=20).rollouts
    for k in range(4):
        single = simulate(ws, runs=1, seed=20 + k).rollouts
        n = int(single.steps[0])
        assert batch.steps[k] == n
        for name in ("states", "v", "omega", "lam", "mode", "target"):
            assert np.array_equal(getattr(batch, name)[:n, k], getattr(single, name)[:n, 0])
        for name in ("time_to_goal", "lap_step", "stalls", "relaxed_steps", "fallback_steps"):
            assert np.array_equal(getattr(batch, name)[k], getattr(single, name)[0],
                                  equal_nan=True)
        # past its end a rollout is frozen at its final state
        assert not batch.alive[n:, k].any() and batch.alive[:n, k].all()
        assert np.all(batch.states[n:, k] == batch.states[n:n + 1, k])
        assert np.all(batch.v[n:, k] == 0) and np.all(batch.target[n:, k] == single.target[-1, 0])


def test_backends_agree_through_the_whole_fallback_chain():
    """From starts inside the barriers (which simulate refuses) with alpha = 4, the chain
    runs to the max-min input; cvxpy and OSQP answering the law's requests fly the same."""
    ws0 = load_workspace(PAPER)
    ws = dataclasses.replace(ws0, start=(1.7, 4.9, 0.3), controller=dataclasses.replace(
        ws0.controller, t_max=3.0, alpha=4.0))
    fp = FlightPlan(np.array([[8.0, 8.0]]), (frozenset({"goal"}),), None)
    for mode in (NOMINAL, RELAXED):
        a, b, c = (fly(ws, ControlLaw(ws.obstacles, ws.vehicle, resolved(ws).controller, mode=mode,
                                      backend=backend), fp, runs=2, seed=3)
                   for backend in ("fast", "cvxpy", "osqp"))
        for other, tol in ((b, 1e-9), (c, 1e-6)):
            assert np.abs(a.states - other.states).max() < tol
            assert np.array_equal(a.mode, other.mode)
            assert np.array_equal(a.fallback_steps, other.fallback_steps)
            assert np.array_equal(a.relaxed_steps, other.relaxed_steps)
        # the max-min input was used: fallbacks beyond those the relaxed QP answered
        assert np.all(a.fallback_steps > (a.relaxed_steps if mode == NOMINAL else 0))
        modes = a.mode[a.alive]
        assert (modes == MODE_NAMES.index(FALLBACK)).any()
        assert (modes == MODE_NAMES.index(mode)).any()


def test_unknown_backend_is_refused():
    ws = load_workspace(PAPER)
    law = ControlLaw(ws.obstacles, ws.vehicle, resolved(ws).controller, backend="gurobi")
    with pytest.raises(ValueError, match="fast, cvxpy, osqp"):
        law.inputs(np.zeros((1, 3)), np.zeros((1, 2)))


def test_region_disc_contains_point_exactly_like_geometry():
    # the compiled disc test is geometry's: hypot(p - c) <= r, boundary included
    region = Region("d", Disc((0.1, 0.2), 0.3))
    arrays = gc.region_arrays([region])
    pts = np.array([[0.4, 0.2], [0.1, 0.5], [0.1, -0.1 + 1e-17], [0.4000000001, 0.2]])
    out = np.empty(len(pts), dtype=np.int64)
    gc.regions_batch(0, pts, arrays, 1e-9, out)
    assert (out == 1).tolist() == region.contains(pts).tolist()
    assert (out >= 0).all()


def test_osqp_backend_is_registered_and_flies_the_fast_trajectories():
    """The third backend, registered in one place, is offered and flies like the fast one
    (the paper scene, where the QP is in charge for a while, and a noisy substation run)."""
    from ltlplan.control.qp import backend_help, backend_names

    assert "osqp" in backend_names() and backend_help()["osqp"]
    for site, spec, runs, t_max in ((PAPER, None, 1, 6.0),
                                    ("workspaces/substation.yaml", "specs/substation.ltl", 2,
                                     25.0)):
        ws0 = load_workspace(site)
        ws = dataclasses.replace(ws0, controller=dataclasses.replace(ws0.controller,
                                                                       t_max=t_max))
        noise = 0.0 if runs == 1 else 1.0
        a = simulate(ws, spec_file=spec, runs=runs, noise_scale=noise, qp="fast").rollouts
        b = simulate(ws, spec_file=spec, runs=runs, noise_scale=noise, qp="osqp").rollouts
        assert (a.lam > 0).sum() > 20  # the QP was really in charge for a while
        assert a.states.shape == b.states.shape
        assert np.abs(a.states[..., :2] - b.states[..., :2]).max() < 1e-6
        assert np.array_equal(a.mode, b.mode)


def test_hot_kernels_count_no_references():
    """Why the per-step kernels are compiled without reference counting (HOT_OPTIONS): with
    it, numba increfs and decrefs the array arguments of every call (atomic operations that
    doubled a step's cost in bench_sim); without it, the compiled code holds none. If a
    numba release stops emitting them, the first assertion fails and the option can go."""
    from numba import njit

    from ltlplan.control import qp_fast

    sig = qp_fast._QP_ITEM_SIG
    opts = {k: v for k, v in gc.JIT_OPTIONS.items() if k != "cache"}
    counted = njit(sig, **opts)(qp_fast.qp_item.py_func)
    hot = njit(sig, **opts, _nrt=False)(qp_fast.qp_item.py_func)

    def refcounts(dispatcher):
        ir = next(iter(dispatcher.inspect_llvm().values()))
        return ir.count("call void @NRT_incref") + ir.count("call void @NRT_decref")

    assert refcounts(counted) > 0
    assert refcounts(hot) == 0
    assert gc.HOT_OPTIONS["_nrt"] is False


# ---------------------------------------------------------------- the path follower


def zigzag(rng, n=12):
    """A random polyline with corners of every sharpness."""
    steps = rng.uniform(0.3, 2.0, n)[:, None] * np.c_[np.cos(h := rng.uniform(-3, 3, n)),
                                                        np.sin(h)]
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])


def test_path_locate_is_the_nearest_point_of_its_window():
    """Against a brute force over a dense sampling of the window [s0, s0 + reach]."""
    from ltlplan.control import law as kn
    from ltlplan.control.controller import path_arrays

    rng = np.random.default_rng(8)
    ws = load_workspace(PAPER)
    for _ in range(5):
        pa = path_arrays(zigzag(rng), ws.vehicle, 0.6)
        for _ in range(60):
            s0 = rng.uniform(0, pa.length)
            reach = rng.uniform(0.01, 1.5)
            p = rng.uniform(-2, 2, 2) + np.array(kn.path_point(pa.xy, pa.s, 0, s0))
            seg0 = int(np.searchsorted(pa.s, s0, side="right") - 1)
            seg, s, e = kn.path_locate(p[0], p[1], pa.xy, pa.s, seg0, s0, reach)
            grid = np.linspace(s0, min(s0 + reach, pa.length), 4001)
            pts = np.stack([np.interp(grid, pa.s, pa.xy[:, i]) for i in (0, 1)], 1)
            d = np.hypot(*(pts - p).T)
            assert s0 - 1e-12 <= s <= s0 + reach + 1e-12
            assert abs(e) == pytest.approx(d.min(), abs=2e-3 * reach + 1e-9)
            foot = np.array(kn.path_point(pa.xy, pa.s, 0, s))
            assert abs(e) == pytest.approx(np.hypot(*(p - foot)), abs=1e-9)
            # the sign: left of the segment's direction is positive
            a, b = pa.xy[seg], pa.xy[seg + 1]
            side = (b - a)[0] * (p - a)[1] - (b - a)[1] * (p - a)[0]
            assert e == 0 or np.sign(e) == np.sign(side) or abs(side) < 1e-9


def test_follower_never_reverses_and_changes_speed_by_at_most_a_max_dt():
    from ltlplan.control import law as kn
    from ltlplan.control.controller import path_arrays

    rng = np.random.default_rng(9)
    ws = load_workspace(PAPER)
    law = ControlLaw(ws.obstacles, ws.vehicle, resolved(ws).controller)
    lp = law.kernel_params()
    pa = path_arrays(zigzag(rng), ws.vehicle, law.carrot)
    dt = 0.02
    for _ in range(2000):
        sp = rng.uniform(0, pa.length)
        seg = int(min(np.searchsorted(pa.s, sp, side="right") - 1, len(pa.s) - 2))
        x, y = np.array(kn.path_point(pa.xy, pa.s, seg, sp)) + rng.normal(scale=0.3, size=2)
        th = rng.uniform(-np.pi, np.pi)
        v_prev = rng.uniform(0, ws.vehicle.v_max)
        stop_s = pa.stops[np.searchsorted(pa.stops, sp)]
        v, w = kn.follow(x, y, np.cos(th), np.sin(th), sp, seg, stop_s, 0.0, v_prev,
                         rng.random() < 0.1, pa, lp, dt)
        assert v >= 0 or v >= v_prev - ws.vehicle.a_max * dt - 1e-12
        assert abs(v - v_prev) <= ws.vehicle.a_max * dt + 1e-12
        assert abs(w) <= ws.vehicle.omega_max
        assert v <= max(kn.profile_at(pa.prof, pa.step, sp), v_prev - ws.vehicle.a_max * dt) \
            + 1e-12


def test_speed_profile_brakes_within_a_max_and_stops_at_the_end():
    from ltlplan.control import controller as ct

    rng = np.random.default_rng(10)
    ws = load_workspace(PAPER)
    pa = ct.path_arrays(zigzag(rng), ws.vehicle, 0.6)
    v, h = pa.prof, pa.step
    brake = ct.BRAKE_SHARE * ws.vehicle.a_max
    # v^2 may fall by at most 2 a ds from one sample to the next
    assert np.all(v[:-1] ** 2 - v[1:] ** 2 <= 2 * brake * h + 1e-9)
    assert v.max() <= ws.vehicle.v_cruise + 1e-12 and v.min() >= ct.CREEP - 1e-12
    assert v[-1] == pytest.approx(ct.CREEP)
    # at a corner too sharp to cut the profile is down to a creep
    for s in pa.stops:
        assert np.interp(s, np.arange(len(v)) * h, v) <= ct.CREEP + 2 * brake * h


def test_filter_passes_the_nominal_input_where_no_barrier_is_near():
    ws = load_workspace(PAPER)
    law = ControlLaw(ws.obstacles, ws.vehicle, resolved(ws).controller)
    rng = np.random.default_rng(11)
    states = np.c_[rng.uniform(6, 10, (50, 2)), rng.uniform(-np.pi, np.pi, 50)]
    v, w = rng.uniform(0, 1, 50), rng.uniform(-2, 2, 50)
    got = law.filtered(states, v, w)
    assert np.all(got.lam == 0)
    np.testing.assert_allclose(got.v, v, atol=1e-12)
    np.testing.assert_allclose(got.omega, w, atol=1e-12)
    # and near the tower the QP keeps the barrier's rate
    near = np.c_[rng.uniform(0.8, 3.2, (50, 2)) + [0, 3.8], rng.uniform(-np.pi, np.pi, 50)]
    ok = np.hypot(near[:, 0] - 2, near[:, 1] - 5) > 1.5
    out = law.filtered(near[ok], np.ones(ok.sum()), np.zeros(ok.sum()))
    assert (out.lam > 0).any()

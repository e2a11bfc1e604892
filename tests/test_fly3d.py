"""Tests of the 3-D flight (issue 23): the vertical channel, the 3-D barriers and QP, the 3-D
follower and closed loop, and that 2-D sites fly exactly as before.

Clearances are recomputed from the recorded trajectories with shapely (the plan-view
distance to an obstacle's footprint) and the height above its top, independently of the
solids the law used; QP answers are checked against their barrier rows recomputed from the
returned inputs.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from ltlplan.control.law3d import (
    ControlLaw3,
    barriers3,
    follow3,
    inputs_of_mu,
    locate3,
    path3,
    velocity_of_q,
)
from ltlplan.geometry.solids import solids_of
from ltlplan.sim.dynamics import NoiseStream, unicycle3_step, unicycle_step
from ltlplan.sim.fly3d import fly3d
from ltlplan.workspace import workspace_from_dict


def independent_distance(ws, name: str, pts: np.ndarray) -> np.ndarray:
    """The 3-D distance of body positions to an obstacle's core extruded over [0, height]:
    shapely's plan-view distance to the core and the height above its top (the solids the
    law used are not asked)."""
    ob = next(o for o in ws.obstacles if o.name == name)
    core = shapely.Point(ob.core[0]) if len(ob.core) == 1 else shapely.LineString(ob.core)
    dh = shapely.distance(core, shapely.points(pts[:, :2]))
    return np.hypot(dh, np.maximum(pts[:, 2] - ob.height, 0.0))


def site(**extra):
    """A 10 x 6 m site with a hedge 1 m high (core a point, radii 0.8 and 1.2) and a
    conductor at 3 m sagging 0.5 m that may be crossed (clearance 0.5)."""
    data = {"bounds": {"x": [0, 10], "y": [-3, 3]}, "grid": {"resolution": 0.5},
            "start": {"x": 0.5, "y": 0.0, "theta": 0.0, "z": 3.0},
            "obstacles": [{"name": "hedge", "center": [5.0, 0.0], "radius": 0.8,
                           "safety_radius": 1.2, "height": 1.0}],
            "lines": [{"name": "wire", "points": [[2.0, -2.0], [8.0, -2.0]],
                       "clearance": 0.5, "heights": [3.0, 3.0], "sag": 0.5,
                       "crossing": "allowed"}]}
    data.update(extra)
    return workspace_from_dict(data)


# ---------------------------------------------------------------- dynamics


def test_noise_stream_of_2d_sites_is_todays_and_3d_adds_a_column():
    """Three columns (a 2-D site) are the generator's draws as they always were; four (a
    3-D site) draw from the same per-rollout generators."""
    three = NoiseStream(7, 2, block=16).draw_block(np.array([0, 1]))
    for k in range(2):
        assert np.array_equal(three[k], np.random.default_rng(7 + k).standard_normal((16, 3)))
    four = NoiseStream(7, 2, block=16, columns=4).draw_block(np.array([1]))
    assert np.array_equal(four[0], np.random.default_rng(8).standard_normal((16, 4)))


def test_vertical_channel_leaves_the_planar_step_bit_for_bit():
    rng = np.random.default_rng(0)
    st = rng.normal(size=(50, 4))
    v, w, vz = rng.normal(size=50), rng.normal(size=50), rng.normal(size=50)
    noise = rng.normal(size=(50, 4))
    sigma = np.array([0.02, 0.03, 0.01])
    out = unicycle3_step(st, v, w, vz, 0.02, noise, sigma, 0.05)
    assert np.array_equal(out[:, :3], unicycle_step(st[:, :3], v, w, 0.02, noise[:, :3], sigma))
    assert np.allclose(out[:, 3], st[:, 3] + vz * 0.02 + math.sqrt(0.02) * 0.05 * noise[:, 3],
                       rtol=0, atol=1e-15)


# ---------------------------------------------------------------- the 3-D QP


def test_qp_answers_satisfy_their_3d_barrier_rows():
    """Near a hedge and a conductor, nominal velocities driving at them: every answer of the hard
    QP (lambda = 1) keeps -g . mu <= alpha h - rho for each solid, mu recomputed from the
    returned (v, omega, v_z), and the input bounds."""
    ws = site()
    solids = solids_of(ws)
    assert [o.kind for o in solids] == ["obstacle", "line"] and not solids[1].relaxable
    law = ControlLaw3(solids, ws.vehicle, ws.controller, v_z_max=0.5, rho=0.05, rho_hard=0.08)
    rng = np.random.default_rng(3)
    B = 400
    states = np.c_[rng.uniform(3.0, 7.0, B), rng.uniform(-2.8, 1.5, B),
                   rng.uniform(-np.pi, np.pi, B), rng.uniform(0.5, 4.0, B)]
    c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
    q = np.c_[states[:, 0] + law.look * c, states[:, 1] + law.look * s, states[:, 3]]
    bar = barriers3(solids, q, law.look)
    keep = bar.h_hard.min(axis=1) > 0.05
    states, q = states[keep], q[keep]
    bar = barriers3(solids, q, law.look)
    # toward the hedge's top, or the conductor's mid-span
    aim = np.where((q[:, 1] > -1.0)[:, None], [5.0, 0.0, 1.0], [5.0, -2.0, 2.6])
    nominal = aim - q
    inp = law.filtered(states, nominal, bar)
    mu = velocity_of_q(states[:, 2], np.c_[inp.v, inp.omega, inp.v_z], law.look)
    hard = (inp.lam == 1.0) & ~inp.fallback
    assert hard.sum() > 100
    rho = np.where(bar.soft, law.rho, law.rho_hard)
    for j in range(len(solids)):
        lhs = -(bar.grad[:, j] * mu).sum(axis=1)
        bound = np.minimum(law.params.alpha * bar.h_safe[:, j] - rho[j],
                           law.params.alpha * bar.h_hard[:, j] - law.rho_hard)
        assert np.all(lhs[hard] <= bound[hard] + 1e-7)
    assert np.all(np.abs(inp.v_z) <= 0.5) and np.all(np.abs(inp.v) <= ws.vehicle.v_max)
    # where the QP was not needed, the nominal input passes, clipped to the bounds
    free = inp.lam == 0.0
    u = inputs_of_mu(states[free, 2], nominal[free], law.look)
    limits = np.array([ws.vehicle.v_max, ws.vehicle.omega_max, 0.5])
    assert free.any()
    assert np.allclose(np.c_[inp.v, inp.omega, inp.v_z][free], np.clip(u, -limits, limits))


def test_follower_projection_moves_forward_along_a_climb():
    path = path3([[0, 0, 1], [2, 0, 1], [2, 0, 3], [4, 0, 3]])
    assert path.length == 6.0
    sp, d = locate3(path, np.array([[2.05, 0.0, 2.0]]), np.array([2.5]), 1.0)
    assert math.isclose(sp[0], 3.0) and math.isclose(d[0], 0.05)
    ws = site()
    law = ControlLaw3((), ws.vehicle, ws.controller, v_z_max=0.4)
    u = follow3(law, np.array([[2.0, 0.0, 0.0, 1.5]]), np.array([2.5]), np.array([6.0]),
                np.array([0.0]), np.array([0.0]), np.array([False]), path, 0.02)
    assert 0 < u[0, 2] <= 0.4  # it climbs, within the bound


# ---------------------------------------------------------------- the closed loop


def test_flight_over_a_low_obstacle_keeps_its_3d_clearance():
    """A path over the 1 m hedge at 3 m: the body flies over it (not round it), and its 3-D
    clearance recomputed from the trajectory keeps the safety radius in every run."""
    ws = site()
    path = path3([[2.5, 0, 3.0], [7.5, 0, 3.0]])
    r = fly3d(ws, path, runs=3, seed=5, start=np.array([2.5, 0, 0, 3.0]), t_max=15.0)
    ob = ws.obstacles[0]
    for k in range(3):
        pts = r.points(k)
        assert np.isfinite(r.time_to_goal[k])
        over = np.abs(pts[:, 0] - 5.0) < 0.2
        assert over.any() and np.all(np.abs(pts[over, 1]) < ob.radius)
        assert independent_distance(ws, "hedge", pts).min() >= ob.safety_radius


def test_climb_rate_bound_holds_in_the_recorded_inputs():
    """A steep climb with v_z_max = 0.3: the recorded v_z reaches the bound and never
    exceeds it, and the altitude changes no faster than the bound plus the noise allows."""
    ws = site(vehicle={"v_max": 1.0, "v_z_max": 0.3})
    path = path3([[0.5, 0, 2.5], [1.5, 0, 4.5], [3.0, 1.0, 4.5]])
    r = fly3d(ws, path, runs=2, seed=1, start=np.array([0.5, 0, 0, 2.5]), t_max=30.0)
    vz = r.v_z[r.alive]
    assert np.abs(vz).max() <= 0.3 + 1e-12 and np.isclose(np.abs(vz).max(), 0.3)
    assert np.isfinite(r.time_to_goal).all()
    z = r.states[:, :, 3]
    dz = np.diff(z, axis=0)[r.alive[:-1]]
    assert np.abs(dz).max() <= 0.3 * 0.02 + 6 * 0.02 * math.sqrt(0.02)


# ---------------------------------------------------------------- 2-D sites as today

#: ``simulate("workspaces/paper_fig1.yaml", runs=2, seed=3)``: the states of each run at
#: steps 0, n/3, 2n/3 and n-1, as main (68fbc1f, before the 3-D flight) flew them.
MAIN_RUN = [
    [[0.5, 4.0, 0.0], [2.583149600475, 3.741912506539, 0.377477260594],
     [5.669476362187, 6.128619304338, 0.6548255155],
     [7.94531776909, 7.939903783475, 0.666275553545]],
    [[0.5, 4.0, 0.0], [2.590910687073, 3.742015763402, 0.354659762492],
     [5.6961098635, 6.153924576279, 0.648075337891],
     [7.90341896414, 7.958085971538, 0.771331466773]],
]


def test_2d_site_flies_exactly_as_before():
    from ltlplan.sim.simulate import simulate

    r = simulate("workspaces/paper_fig1.yaml", runs=2, seed=3)
    ro = r.rollouts
    for k in range(2):
        n = int(ro.steps[k])
        got = ro.states[[0, n // 3, 2 * n // 3, n - 1], k]
        assert np.allclose(got, MAIN_RUN[k], rtol=0, atol=1e-9)


# ---------------------------------------------------------------- outcomes and files in 3-D


def goal_site():
    return site(regions=[{"name": "goal", "rect": {"min": [8.5, -0.5], "max": [9.5, 0.5]},
                          "z": [2.0, 4.0]}])


def test_outcome_reads_the_word_and_the_clearance_in_3d():
    """The same plan-view track judged at three altitudes: through the goal's z band it
    succeeds; above the band it never enters the goal (in the plane it would); low through
    the hedge it is unsafe, naming the hedge's physical radius."""
    from ltlplan.sim.outcomes import run_outcome

    ws = goal_site()
    t = np.linspace(0.0, 12.0, 241)
    xy = np.c_[np.linspace(0.5, 9.0, 241), np.zeros(241)]
    goals = [frozenset({"goal"})]

    def judged(z):
        pts = np.c_[xy, np.full(241, z)]
        return run_outcome(ws, "G !obs & F goal", goals, t, xy, t_done=12.0, points3=pts)

    assert judged(3.0).name == "success"
    assert judged(5.0).name != "success"
    low = judged(1.5)
    assert low.name == "unsafe" and low.detail["obstacle"] == "hedge"
    assert low.detail["zone"] == "physical_radius" and len(low.detail["position"]) == 3


def test_simulate_on_a_site_with_heights_writes_z():
    """simulate on a 3-D site flies the 3-D loop: the trajectory CSV, re-read with the csv
    module, has z and v_z; its h_min is the 3-D clearance recomputed from x, y, z; v_z keeps
    the bound."""
    import csv
    import io

    from ltlplan.export.simulation import trajectory_csv
    from ltlplan.sim.flight import Rollouts3D
    from ltlplan.sim.simulate import simulate

    ws = goal_site()
    r = simulate(ws, "G !obs & F goal", runs=1, seed=2)
    assert isinstance(r.rollouts, Rollouts3D) and r.metrics[0].outcome == "success"
    rows = list(csv.DictReader(io.StringIO(trajectory_csv(r, 0))))
    pts = np.array([[float(w["x"]), float(w["y"]), float(w["z"])] for w in rows])
    h = independent_distance(ws, "hedge", pts) - ws.obstacles[0].safety_radius
    got = np.array([float(w["h_min"]) for w in rows])
    line = solids_of(ws)[1]
    h = np.minimum(h, line.distance(pts) - line.safety_radius)
    assert np.allclose(got, h, atol=1e-6)
    assert max(abs(float(w["v_z"])) for w in rows) <= ws.vehicle.v_z_max


def test_flown_word_agrees_with_the_3d_verifier():
    """The word of densely sampled 3-D legs (per-sample labels, repeats collapsed) is the
    exact word alt-core's verifier reads from the legs' crossings (the hedge's zone, the
    conductor's, the goal's z band)."""
    from ltlplan.paths.verify3d import path_letters3d
    from ltlplan.sim.trace import letters_3d
    from ltlplan.spec.automaton import collapse

    ws = goal_site()
    rng = np.random.default_rng(11)
    words = set()
    for _ in range(12):
        a = np.r_[rng.uniform(0.5, 3.0), rng.uniform(-2.8, 1.5), rng.uniform(0.5, 4.5)]
        b = np.r_[rng.uniform(8.6, 9.4), rng.uniform(-2.8, 0.4), rng.uniform(0.5, 4.5)]
        dense = np.linspace(a, b, 4001)
        flown = [frozenset(x) for x in collapse(letters_3d(ws, dense))]
        assert flown == [frozenset(x) for x in path_letters3d(ws, np.vstack([a, b]))]
        words.add(tuple(flown))
    assert len(words) >= 3  # the legs meet different zones


def test_moving_obstacle_is_kept_clear_where_it_is():
    """A cylinder (no height) crossing the path at 0.3 m/s: every run keeps its safety
    radius from where the cylinder is at each step, recomputed with shapely from the core
    moved by velocity * t."""
    ws = site(obstacles=[{"name": "cart", "center": [5.0, -2.5], "radius": 0.3,
                          "safety_radius": 0.5, "velocity": [0.0, 0.3]}], lines=[])
    path = path3([[0.5, 0, 3.0], [9.5, 0, 3.0]])
    r = fly3d(ws, path, runs=2, seed=4, t_max=40.0)
    for k in range(2):
        pts, t = r.points(k), r.t[:int(r.steps[k])]
        core = shapely.points(np.c_[np.full(len(t), 5.0), -2.5 + 0.3 * t])
        d = shapely.distance(core, shapely.points(pts[:, :2]))
        assert np.isfinite(r.time_to_goal[k]) and d.min() >= 0.5  # its safety radius


def test_relaxed_flight_enters_the_margins_the_plan_enters_and_no_further():
    """Two towers whose safety radii overlap across the only gap: possibly feasible; the
    relaxed 3-D flight passes the gap (its barriers at the shifted radii), inside the safety
    margins but clear of the physical radii, recomputed with shapely."""
    from ltlplan.sim.simulate import simulate

    towers = [{"name": n, "center": [5.0, y], "radius": 0.3, "safety_radius": 1.8,
               "height": 40.0} for n, y in (("t1", 1.6), ("t2", -1.6))]
    ws = site(bounds={"x": [0, 10], "y": [-2, 2]}, grid={"resolution": 0.25},
              altitude={"min": 2.0, "max": 4.0, "resolution": 1.0}, obstacles=towers,
              lines=[], regions=[{"name": "goal",
                                  "rect": {"min": [8.5, -0.5], "max": [9.5, 0.5]}}])
    r = simulate(ws, "G !obs & F goal", runs=2, seed=1)
    assert r.classification == "possibly_feasible" and r.law.mode == "relaxed"
    for k, m in enumerate(r.metrics):
        assert m.outcome == "success"
        pts = r.rollouts.points3(k)
        d = np.min([shapely.distance(shapely.Point(t["center"]), shapely.points(pts[:, :2]))
                    for t in towers], axis=0)
        assert d.min() >= 0.3 and d.min() < 1.8


def test_cli_simulate_on_a_site_with_heights_writes_the_profile(cli, tmp_path):
    """``ltlplan simulate`` on a 3-D site writes the side view beside the plan view, and a
    trajectory CSV with the altitude."""
    import csv

    import matplotlib.image
    import yaml

    site_file = tmp_path / "s3.yaml"
    data = {"bounds": {"x": [0, 10], "y": [-3, 3]}, "grid": {"resolution": 0.5},
            "start": {"x": 0.5, "y": 0.0, "theta": 0.0, "z": 3.0},
            "altitude": {"min": 1.0, "max": 5.0, "resolution": 1.0},
            "obstacles": [{"name": "hedge", "center": [5.0, 0.0], "radius": 0.8,
                           "safety_radius": 1.2, "height": 1.0}],
            "regions": [{"name": "goal", "rect": {"min": [8.5, -0.5], "max": [9.5, 0.5]},
                         "z": [2, 4]}],
            "spec": "G !obs & F goal"}
    site_file.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    run = cli("simulate", site_file, "-o", out)
    assert run.returncode == 0, run.stderr
    assert matplotlib.image.imread(out / "profile.png").shape[1] > 100
    assert (out / "trajectory.png").exists()
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and min(float(r["z"]) for r in rows) > 2.0  # over the hedge, in the band


def test_a_path_into_a_barrier_stalls_and_escapes_round_it():
    """A path at 2 m straight through the hedge's safety zone (its top at 2.2 m): the
    barrier stops the flight head-on, the stall escape sends it round along the barrier's
    tangent, and every run arrives with the safety radius kept (recomputed with shapely)."""
    ws = site(lines=[])
    r = fly3d(ws, path3([[2.0, 0, 2.0], [8.0, 0, 2.0]]), runs=2, seed=3,
              start=np.array([2.0, 0, 0, 2.0]), t_max=40.0)
    assert np.all(r.stalls >= 1) and np.isfinite(r.time_to_goal).all()
    for k in range(2):
        assert independent_distance(ws, "hedge", r.points(k)).min() >= 1.2


def test_3d_law_gives_the_same_inputs_on_every_qp_backend():
    """The hard 3-D QP answered by the fast solver and by the cvxpy reference (and the
    relaxed one by OSQP and by cvxpy) give the same inputs near the hedge and the wire."""
    ws = site()
    solids = solids_of(ws)
    rng = np.random.default_rng(8)
    B = 120
    states = np.c_[rng.uniform(3.0, 7.0, B), rng.uniform(-2.8, 1.5, B),
                   rng.uniform(-np.pi, np.pi, B), rng.uniform(0.5, 4.0, B)]
    q = np.c_[states[:, 0] + 0.2 * np.cos(states[:, 2]),
              states[:, 1] + 0.2 * np.sin(states[:, 2]), states[:, 3]]
    nominal = np.array([5.0, 0.0, 1.0]) - q
    got = []
    for backend in ("fast", "cvxpy"):
        law = ControlLaw3(solids, ws.vehicle, ws.controller, v_z_max=0.5, rho=0.05,
                          rho_hard=0.08, backend=backend)
        inp = law.filtered(states, nominal, law.barriers(q))
        got.append(np.c_[inp.v, inp.omega, inp.v_z, inp.relaxed, inp.fallback])
    assert got[0][:, 3].any()  # some answers came from the relaxed QP
    assert np.allclose(got[0], got[1], rtol=0, atol=1e-7)


def test_fallback_maximises_the_least_hard_barrier_rate():
    """Where both QPs are infeasible (the look-ahead point deep in the hedge's hard zone), the
    fallback's input does at least as well on min_j (dh_j/dt + alpha h_j) as any of 4000
    random inputs of the box (rates recomputed from the returned input)."""
    ws = site(lines=[])
    solids = solids_of(ws)
    law = ControlLaw3(solids, ws.vehicle, ws.controller, v_z_max=0.5, rho=0.05, rho_hard=0.08)
    # look-ahead points a few cm from the hedge's core, below its top: no input of the box
    # leaves fast enough for the hard rows
    q = np.array([[5.03, 0.01, 0.5], [4.98, -0.02, 0.8], [5.0, 0.04, 0.2]])
    theta = np.array([2.5, 0.3, -1.0])
    states = np.c_[q[:, 0] - 0.2 * np.cos(theta), q[:, 1] - 0.2 * np.sin(theta), theta,
                   q[:, 2]]
    bar = law.barriers(q)
    inp = law.filtered(states, np.zeros((3, 3)), bar)
    lp = inp.fallback & ~inp.relaxed  # both QPs infeasible: the max-min LP's input
    assert inp.fallback.all() and lp.any()
    rng = np.random.default_rng(0)
    box = np.array([ws.vehicle.v_max, ws.vehicle.omega_max, 0.5])
    trial = rng.uniform(-1, 1, (4000, 3)) * box
    # below the hedge's top its barrier does not change with z: the least-norm input keeps 0
    assert np.all(inp.v_z[lp] == 0.0)
    for i in np.flatnonzero(lp):
        def least(u, i=i):
            mu = velocity_of_q(np.full(len(u), states[i, 2]), u, law.look)
            return (mu @ bar.grad[i].T + law.params.alpha * bar.h_hard[i]).min(axis=1)
        best = least(np.array([[inp.v[i], inp.omega[i], inp.v_z[i]]]))[0]
        assert best >= least(trial).max() - 1e-7

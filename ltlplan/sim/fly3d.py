"""The closed loop in 3-D: rollouts of the unicycle with a vertical channel along a 3-D path,
stepped in lockstep over numpy batches with the 3-D law (:mod:`ltlplan.control.law3d`).

A 2-D site never comes here: it flies the compiled loop (:mod:`ltlplan.sim.flight`) exactly
as before. Obstacles are the site's solids (:func:`ltlplan.geometry.solids.solids_of`);
they do not move and are all on the map (moving and unknown obstacles are 2-D only).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np

from ltlplan import robustness
from ltlplan.control.law3d import (
    SIGMA_Z,
    V_Z_MAX,
    ControlLaw3,
    Path3,
    follow3,
    locate3,
    path3,
    path_point3,
    velocity_of_q,
)
from ltlplan.control.modes import NOMINAL, RELAXED
from ltlplan.paths.follow import solid_distance_at
from ltlplan.sim.dynamics import NoiseStream, unicycle3_step
from ltlplan.sim.records import END_TOL, STOP_TOL, STUCK_PROGRESS, step_count
from ltlplan.workspace import AUTO, Workspace

__all__ = ["Rollouts3", "fly3d", "fly_plan_3d", "law3d", "start3", "vertical_limits"]


@dataclass(frozen=True)
class Rollouts3:
    """The raw outcome of 3-D rollouts: per-step arrays (S, B, ...), as
    :class:`ltlplan.sim.flight.Rollouts` with the state (x, y, theta, z) and v_z.

    Rows past a rollout's end (``alive`` False) repeat its final state with zero inputs."""

    t: np.ndarray
    states: np.ndarray  # (S, B, 4)
    v: np.ndarray
    omega: np.ndarray
    v_z: np.ndarray
    lam: np.ndarray
    mode: np.ndarray
    alive: np.ndarray
    s: np.ndarray  # (S, B) arc length of the body's projection on the path (3-D)
    cross_track: np.ndarray  # (S, B) 3-D distance to the path
    steps: np.ndarray
    time_to_goal: np.ndarray  # NaN where the path's end was never reached
    lap_step: np.ndarray
    stuck_step: np.ndarray
    relaxed_steps: np.ndarray
    fallback_steps: np.ndarray
    stalls: np.ndarray

    def points(self, k: int) -> np.ndarray:
        """The body positions (n, 3) = (x, y, z) of rollout ``k`` over its own steps."""
        n = int(self.steps[k])
        return self.states[:n, k][:, [0, 1, 3]]


def vertical_limits(ws: Workspace) -> tuple[float, float]:
    """Return (v_z_max, sigma_z) of the workspace's vertical channel (their defaults where
    the workspace has no such keys)."""
    return (float(getattr(ws.vehicle, "v_z_max", V_Z_MAX)),
            float(getattr(ws.noise, "sigma_z", SIGMA_Z)))


def start3(ws: Workspace) -> np.ndarray:
    """Return the start state (x, y, theta, z) of a 3-D flight."""
    x, y, theta = (float(v) for v in ws.start[:3])
    z = float(ws.start3[2]) if hasattr(ws, "start3") else 0.0
    return np.array([x, y, theta, z])


def law3d(ws: Workspace, solids, mode: str = NOMINAL, noise_scale: float = 1.0,
          path_length: float | None = None, backend: str = "fast") -> ControlLaw3:
    """Return the 3-D law of ``ws`` over ``solids`` with the robust margins of
    :func:`ltlplan.robustness.margins` (``controller.rho`` when it is a number)."""
    m = robustness.margins(ws, noise_scale, path_length=path_length)
    rho, rho_hard = m.rho, m.rho_hard
    if ws.controller.rho != AUTO:
        rho = rho_hard = float(ws.controller.rho)
    v_z_max, _ = vertical_limits(ws)
    return ControlLaw3(tuple(solids), ws.vehicle, ws.controller, v_z_max=v_z_max, rho=rho,
                       rho_hard=rho_hard, mode=mode, backend=backend)


def _solids(ws: Workspace):
    from ltlplan.geometry.solids import solids_of

    return solids_of(ws)


class _Track:
    """Each rollout's place on the path: projection, next stop, arrival, progress window."""

    def __init__(self, path: Path3, runs: int, reach: float, carrot: float) -> None:
        self.path, self.reach, self.carrot = path, reach, carrot
        self.sp = np.zeros(runs)
        self.ns = np.zeros(runs, dtype=np.int64)
        self.reached = np.full(runs, -1, dtype=np.int64)
        self.lap = np.full(runs, -1, dtype=np.int64)

    def update(self, ids: np.ndarray, pos: np.ndarray, step: int) -> np.ndarray:
        """Locate the bodies ``pos`` of rollouts ``ids`` at ``step`` and pass their stops;
        return their 3-D cross-track distances."""
        path, stops = self.path, self.path.stops
        sp, cross = locate3(path, pos, self.sp[ids], self.reach)
        ns = self.ns[ids]
        last = len(stops) - 1
        for _ in range(len(stops)):
            stop_pt = path_point3(path, stops[ns])
            close = (sp >= stops[ns] - self.carrot) & (
                np.linalg.norm(pos - stop_pt, axis=1) < STOP_TOL)
            move = (ns < last) & (close | (sp >= stops[ns] - END_TOL))
            if not move.any():
                break
            sp = np.where(move, np.maximum(sp, stops[ns]), sp)
            ns = ns + move
        end_pt = path.points[-1]
        close_end = (ns == last) & (np.linalg.norm(pos - end_pt, axis=1) < STOP_TOL)
        arrive = (self.reached[ids] < 0) & ((sp >= path.length - END_TOL) | close_end)
        self.reached[ids[arrive]] = step
        lap = (self.lap[ids] < 0) & (0.0 <= path.lap) & (path.lap <= sp)
        self.lap[ids[lap]] = step
        self.sp[ids], self.ns[ids] = sp, ns
        return cross

    def stop_s(self, ids: np.ndarray) -> np.ndarray:
        return self.path.stops[self.ns[ids]]

    def passed_s(self, ids: np.ndarray) -> np.ndarray:
        ns = self.ns[ids]
        return np.where(ns > 0, self.path.stops[np.maximum(ns - 1, 0)], 0.0)


def fly3d(ws: Workspace, path: Path3, runs: int = 1, seed: int = 0, noise_scale: float = 1.0,
          mode: str = NOMINAL, solids=None, law: ControlLaw3 | None = None,
          start: np.ndarray | None = None, t_max: float | None = None) -> Rollouts3:
    """Return ``runs`` rollouts of the 3-D closed loop along ``path``, stepped in lockstep.

    Each rollout starts at ``start`` (x, y, theta, z) (default: the workspace's start), flies
    the 3-D follower's input through the 3-D safety filter (in the hold mode the potential
    field to the start's look-ahead point) and ends ``hold_time`` after reaching the path's
    end, where it made no progress for ``stuck_time``, or at ``t_max`` (default: the
    robustness horizon of the path). Rollout k's noise comes from its own generator seeded
    ``seed + k`` (four columns: w_x, w_y, w_theta, w_z), whatever the batch.
    """
    if law is None:
        law = law3d(ws, _solids(ws) if solids is None else solids, mode, noise_scale,
                    path.length)
    p = ws.controller
    dt = float(p.dt)
    _, sigma_z = vertical_limits(ws)
    sigma = np.asarray(ws.noise.sigma, dtype=float) * noise_scale
    sigma_z *= noise_scale
    noisy = bool((sigma > 0).any() or sigma_z > 0)
    S = step_count(robustness.horizon(ws, path.length) if t_max is None else t_max, dt)
    x0 = start3(ws) if start is None else np.asarray(start, dtype=float)
    state = np.tile(x0, (runs, 1))
    rec = _Recording(S, runs)
    reach = 2.0 * law.vehicle.v_max * dt + 4.0 * max(float(sigma.max()), sigma_z) * math.sqrt(dt)
    track = _Track(path, runs, reach, law.carrot)
    stream = NoiseStream(seed, runs, columns=4) if noisy else None
    draws = np.zeros((runs, stream.block if stream else 1, 4))
    v_prev = np.zeros(runs)
    done = np.zeros(runs, bool)
    stuck_at = np.full(runs, -1, dtype=np.int64)
    hold_steps, stuck_steps = round(p.hold_time / dt), round(p.stuck_time / dt)
    look = law.look
    hold_q = x0[[0, 1, 3]] + look * np.array([math.cos(x0[2]), math.sin(x0[2]), 0.0])
    stall = _Stall(runs, p, dt, law.activation)
    for step in range(S):
        ids = np.flatnonzero(~done)
        if not ids.size:
            break
        if stream is not None and step % stream.block == 0:
            draws[ids] = stream.draw_block(ids)
        X = state[ids]
        c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
        q = np.c_[X[:, 0] + look * c, X[:, 1] + look * s, X[:, 3]]
        bar = law.barriers(q, step * dt)
        pos = X[:, [0, 1, 3]]
        if law.holds:
            cross = np.zeros(len(ids))
            mu_nom = law.potential(X, q, hold_q, bar)
        else:
            cross = track.update(ids, pos, step)
            u_nom = follow3(law, X, track.sp[ids], track.stop_s(ids), track.passed_s(ids),
                            v_prev[ids], track.reached[ids] >= 0, path, dt)
            mu_nom = velocity_of_q(X[:, 2], u_nom, look) + stall.perturbation(
                ids, step, q, bar, track, rec.s)
        inp = law.filtered(X, mu_nom, bar)
        rec.write(step, ids, X, inp, law.recorded_mode(inp.fallback), track.sp[ids], cross)
        noise = draws[ids, step % draws.shape[1]] if stream is not None else None
        state[ids] = unicycle3_step(X, inp.v, inp.omega, inp.v_z, dt, noise, sigma, sigma_z)
        v_prev[ids] = inp.v
        rec.steps[ids] = step + 1
        ra = track.reached[ids]
        finished = (ra >= 0) & (step - ra >= hold_steps)
        if not law.holds and stuck_steps > 0 and step >= stuck_steps:
            lazy = (ra < 0) & (track.sp[ids] - rec.s[step - stuck_steps, ids] < STUCK_PROGRESS)
            stuck_at[ids[lazy]] = step
            finished |= lazy
        done[ids[finished]] = True
    return rec.rollouts(dt, state, track, stuck_at, stall.count)


class _Stall:
    """The 2-D loop's stall escape in 3-D: a rollout following its path, short of the end
    and not perturbed, that gained less than ``stall_distance`` over ``stall_window`` with a
    safety barrier within the activation distance stalls; for one window its nominal
    look-ahead velocity gains ``delta`` along the nearest barrier's horizontal tangent,
    turned toward the carrot (ties: left)."""

    def __init__(self, runs: int, p, dt: float, activation: float) -> None:
        self.window = max(1, round(p.stall_window / dt))
        self.stall, self.delta, self.activation = float(p.stall_distance), float(p.delta), \
            float(activation)
        self.since = np.full(runs, self.window + 1, dtype=np.int64)
        self.left = np.zeros(runs, dtype=np.int64)
        self.dir = np.zeros((runs, 3))
        self.count = np.zeros(runs, dtype=np.int64)

    def perturbation(self, ids, step, q, bar, track, s_rec) -> np.ndarray:
        """The perturbations (len(ids), 3) of this step, stalls detected and counted."""
        W = self.window
        self.since[ids] += 1
        if not bar.h_safe.shape[1] or step < W:
            return np.zeros((len(ids), 3))
        near = np.argmin(bar.h_safe, axis=1)
        rows = np.arange(len(ids))
        gained = track.sp[ids] - s_rec[step - W, ids]
        new = ((track.reached[ids] < 0) & (self.left[ids] == 0) & (self.since[ids] > W)
               & (gained < self.stall) & (bar.h_safe[rows, near] < self.activation))
        if new.any():
            g = bar.grad[rows[new], near[new]]
            tangent = np.c_[-g[:, 1], g[:, 0], np.zeros(len(g))]
            norm = np.linalg.norm(tangent, axis=1)
            tangent = np.where(norm[:, None] > 1e-9, tangent / np.maximum(norm, 1e-300)[:, None],
                               np.array([0.0, 0.0, 1.0]))  # a barrier right below: climb
            k = ids[new]
            carrot = path_point3(track.path, np.minimum(track.sp[k] + track.carrot,
                                                        track.stop_s(k)))
            away = (tangent * (carrot - q[new])).sum(axis=1) < -1e-9
            self.dir[k] = np.where(away[:, None], -tangent, tangent)
            self.left[k], self.since[k] = W, 0
            self.count[k] += 1
        on = self.left[ids] > 0
        self.left[ids[on]] -= 1
        return np.where(on[:, None], self.delta * self.dir[ids], 0.0)


class _Recording:
    """The per-step arrays of :class:`Rollouts3`, filled as the loop goes."""

    def __init__(self, S: int, runs: int) -> None:
        self.x = np.zeros((S, runs, 4))
        self.u = np.zeros((S, runs, 3))
        self.lam = np.zeros((S, runs))
        self.mode = np.zeros((S, runs), dtype=np.int8)
        self.alive = np.zeros((S, runs), bool)
        self.s = np.zeros((S, runs))
        self.cross = np.zeros((S, runs))
        self.steps = np.zeros(runs, dtype=np.int64)
        self.relaxed = np.zeros(runs, dtype=np.int64)
        self.fallback = np.zeros(runs, dtype=np.int64)

    def write(self, step, ids, X, inp, mode, sp, cross) -> None:
        self.x[step, ids] = X
        self.u[step, ids] = np.c_[inp.v, inp.omega, inp.v_z]
        self.lam[step, ids], self.mode[step, ids] = inp.lam, mode
        self.alive[step, ids] = True
        self.s[step, ids], self.cross[step, ids] = sp, cross
        self.relaxed[ids] += inp.relaxed
        self.fallback[ids] += inp.fallback

    def rollouts(self, dt, state, track, stuck_at, stalls) -> Rollouts3:
        used = int(self.steps.max()) if len(self.steps) else 0
        x, s = self.x[:used], self.s[:used]
        for k, n in enumerate(self.steps):
            # rows past a rollout's end repeat its final state and arc length
            x[n:, k], s[n:, k] = state[k], track.sp[k]
        ttg = np.where(track.reached >= 0, track.reached * dt, np.nan)
        mode = self.mode[:used]
        return Rollouts3(np.arange(used) * dt, x, self.u[:used, :, 0], self.u[:used, :, 1],
                         self.u[:used, :, 2], self.lam[:used], mode, self.alive[:used], s,
                         self.cross[:used], self.steps.copy(), ttg, track.lap.copy(),
                         stuck_at, self.relaxed.copy(), self.fallback.copy(), stalls.copy())


def relaxed_radii_3d(ws: Workspace, solids, points: np.ndarray, noise_scale: float = 1.0
                     ) -> tuple[float, ...]:
    """Return the radius each safety barrier keeps on a relaxed 3-D flight along the
    polyline ``points`` (N, 3), as :func:`ltlplan.sim.flight.relaxed_radii` does in the
    plane: the safety radius, less what keeps the loop's tube (the inflation and
    ``TUBE_SLACK``) clear of it where the path comes within that tube (the solids' certified
    segment distances), never below the physical radius."""
    from ltlplan.sim.flight import TUBE_SLACK

    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    legs = list(itertools.pairwise(pts)) or [(pts[0], pts[0])]
    tube = robustness.inflation(ws, noise_scale) + TUBE_SLACK
    out = []
    for solid in solids:
        near = min(solid.segment_distance(a, b) for a, b in legs) - tube
        out.append(max(min(max(solid.safety_radius, solid.physical_radius), near),
                       solid.physical_radius))
    return tuple(out)


def fly_plan_3d(ws: Workspace, law2d, points: np.ndarray, lap: float | None, runs: int,
                seed: int, noise_scale: float = 1.0, extra_time: float = 0.0):
    """Fly the 3-D tracked path ``points`` (N, 3) (its last lap opening at arc length
    ``lap``) under the 3-D law with ``law2d``'s mode, margins and QP backend; return the
    rollouts as :class:`ltlplan.sim.flight.Rollouts` (the plan-view state (x, y, theta) in
    ``states``, the altitude in ``z``, the climb rate in ``v_z``)."""
    from ltlplan.sim.flight import Rollouts3D

    path = path3(points, -1.0 if lap is None else lap)
    solids = _solids(ws)
    law = law3d(ws, solids, law2d.mode, noise_scale, path.length, law2d.backend)
    radii = law.radii
    if law2d.mode == RELAXED:
        radii = (np.asarray(relaxed_radii_3d(ws, solids, path.points, noise_scale)),
                 *radii[1:])
    law = replace(law, rho=law2d.rho_safe, rho_hard=law2d.rho_keep, radii=radii)
    t_max = robustness.horizon(ws, path.length) + extra_time
    r = fly3d(ws, path, runs, seed, noise_scale, law=law, t_max=t_max)
    seg = np.clip(np.searchsorted(path.s, r.s, side="right") - 1, 0, len(path.s) - 2)
    runs_k = len(r.steps)
    return Rollouts3D(
        t=r.t, states=np.ascontiguousarray(r.states[:, :, :3]), v=r.v, omega=r.omega,
        lam=r.lam, mode=r.mode.astype(np.int64), alive=r.alive, target=seg, steps=r.steps,
        time_to_goal=r.time_to_goal, lap_step=r.lap_step, stalls=r.stalls,
        relaxed_steps=r.relaxed_steps, fallback_steps=r.fallback_steps, s=r.s,
        cross_track=r.cross_track, stuck_step=r.stuck_step,
        sensed_step=np.full((runs_k, len(law2d.obstacles)), -1, dtype=np.int64),
        z=np.ascontiguousarray(r.states[:, :, 3]), v_z=r.v_z)


def clearances_3d(solids, points: np.ndarray, t: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Return, per 3-D point, min over solids of the 3-D distance minus the safety radius,
    and minus the physical one (the radius never given up); moving solids where they are
    at the points' times ``t`` (n,), when given."""
    body = [s for s in solids if s.kind != "region"]
    if not body:
        inf = np.full(len(points), np.inf)
        return inf, inf
    d = np.stack([solid_distance_at(s, points, 0.0 if t is None else t) for s in body], 1)
    hard = np.array([s.physical_radius for s in body])
    safe = np.maximum(np.array([s.safety_radius for s in body]), hard)
    return (d - safe).min(axis=1), (d - hard).min(axis=1)


def judge_3d(ws: Workspace, formula, fp, rolls, k: int, relaxed: bool, infeasible: bool):
    """:func:`ltlplan.sim.verdict.judge` of a 3-D rollout: clearances, labels and the
    outcome from the body's 3-D positions and the site's solids (the word from
    :func:`ltlplan.sim.trace.letters_3d`, i.e. region depths with their z bands)."""
    from ltlplan.sim.outcomes import run_outcome
    from ltlplan.sim.trace import goals_in_order, letters_3d, satisfies
    from ltlplan.sim.verdict import RunMetrics

    n = int(rolls.steps[k])
    pts = rolls.points3(k)
    solids = _solids(ws)
    h_safe, h_hard = clearances_3d(solids, pts, rolls.t[:n])
    letters = letters_3d(ws, pts, solids, relaxed=relaxed, t=rolls.t[:n])
    cycle = int(rolls.lap_step[k]) if rolls.lap_step[k] >= 0 else None
    sat = (not infeasible) and satisfies(formula, letters, cycle, ws.aps)
    sat_safe = (satisfies(formula, letters_3d(ws, pts, solids, t=rolls.t[:n]), cycle, ws.aps)
                if relaxed else None)
    ttg = rolls.time_to_goal[k]
    stuck = int(rolls.stuck_step[k]) if rolls.stuck_step[k] >= 0 else None
    outcome = run_outcome(ws, formula, fp.goals, rolls.t[:n], pts[:, :2], rolls.s[:n, k],
                          rolls.mode[:n, k], t_done=float(ttg) if np.isfinite(ttg) else None,
                          relaxed=relaxed, cycle_start=cycle, letters=letters, stuck_at=stuck,
                          points3=pts, solids=solids)
    return RunMetrics(
        reached=(not infeasible) and bool(np.isfinite(ttg)) and goals_in_order(fp.goals, letters),
        spec_satisfied=bool(sat), spec_satisfied_safe=sat_safe,
        min_clearance=float(h_safe.min()) if n else math.nan,
        min_physical_clearance=float(h_hard.min()) if n else math.nan, steps=n,
        duration=n * ws.controller.dt,
        time_to_goal=None if not np.isfinite(ttg) else float(ttg), stalls=int(rolls.stalls[k]),
        relaxed_steps=int(rolls.relaxed_steps[k]), fallback_steps=int(rolls.fallback_steps[k]),
        outcome=outcome.name, outcome_detail=outcome.detail)


def flown_3d(ws: Workspace, points: np.ndarray, t: np.ndarray | None = None, solids=None
             ) -> tuple[np.ndarray, np.ndarray, list[tuple[str, ...]]]:
    """Return the clearances (:func:`clearances_3d`) and the labels (with safety radii) of
    the 3-D body positions ``points`` at times ``t``: the trajectory CSV's columns on a 3-D
    site."""
    from ltlplan.sim.trace import letters_3d

    solids = _solids(ws) if solids is None else solids
    h_safe, h_hard = clearances_3d(solids, points, t)
    return h_safe, h_hard, letters_3d(ws, points, solids, t=t)

"""The closed-loop law in 3-D: the unicycle with a vertical channel, (x, y, theta, z) driven
by (v, omega, v_z), its barriers from 3-D distances to the site's solids, the robust CBF-QP
posed in the velocity of the look-ahead point, and the 3-D path follower.

The look-ahead point is q = (x + l cos theta, y + l sin theta, z); its velocity is

    mu = J [v, omega, v_z],   J = [[cos, -l sin, 0], [sin, l cos, 0], [0, 0, 1]],

invertible for l > 0 (det J = l), so the QP is posed in mu (n = 3, the fast backend's exact
solver) and mapped back by J^-1. A solid's barrier is h = d(q) - (radius + l), d the
solid's 3-D distance (:meth:`ltlplan.geometry.solids.Solid.distance_and_gradient`): the body
is within l of q, so h >= 0 keeps the body outside the radius. The rows are those of the
2-D law (:mod:`ltlplan.control.law`) with 3-D normals: -g . mu <= alpha h - rho, the input
box (|v| <= v_max, |omega| <= omega_max) as four rows through J^-1 and |v_z| <= v_z_max as
two; the relaxed QP adds one slack (n = 4, solved by OSQP), the last resort is the
max-min-rate input of the box (an LP). Modes switch by feasibility, as in 2-D.

This law is numpy over a batch of states, for sites with heights only: a 2-D site flies the
compiled loop (:mod:`ltlplan.sim.rollout`) exactly as before.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ltlplan.control.controller import QP_TOL
from ltlplan.control.law import ALIGN_COS, MIN_CARROT
from ltlplan.control.modes import M_FALLBACK, M_HOLD, NOMINAL, mode_code
from ltlplan.control.qp import solve_qp_batch
from ltlplan.paths.follow import solid_velocity
from ltlplan.workspace import Controller, Vehicle

__all__ = ["Barriers3", "ControlLaw3", "Inputs3", "Path3", "barriers3", "follow3", "locate3",
           "path3", "velocity_of_q"]

#: Rows of the input box of the 3-D QP: the four of the plane, then |v_z| <= v_z_max.
BOX_ROWS3 = 6
#: The follower's profile brakes toward a stop with this share of a_max (as in 2-D).
BRAKE_SHARE = 0.8
#: Its least speed short of a stop (m/s): the flight always arrives.
CREEP = 0.05
#: Gain (1/s) of the vertical hold at the path's end.
K_Z_HOLD = 1.0
#: Default climb and sink rate bound (m/s) when the workspace gives none.
V_Z_MAX = 1.0
#: Default vertical noise intensity (m / sqrt(s)) when the workspace gives none.
SIGMA_Z = 0.02


@dataclass(frozen=True)
class Barriers3:
    """Barriers at the look-ahead points: distances (B, K), unit gradients (B, K, 3), the
    safety and hard barrier values (B, K), both inflated by the look-ahead distance, and
    which may take slack (K,)."""

    dist: np.ndarray
    grad: np.ndarray
    h_safe: np.ndarray
    h_hard: np.ndarray
    soft: np.ndarray


@dataclass(frozen=True)
class Inputs3:
    """The inputs chosen for a batch: v, omega, v_z (B,), lambda and what the chain did."""

    v: np.ndarray
    omega: np.ndarray
    v_z: np.ndarray
    lam: np.ndarray
    relaxed: np.ndarray
    fallback: np.ndarray


def solid_radii(solids: Sequence) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (safety radii, hard radii, soft) of ``solids``: the hard radius is the
    physical one, never given up; the safety radius at least that; ``soft`` the relaxable.

    >>> from types import SimpleNamespace as S
    >>> solid_radii([S(safety_radius=1.0, physical_radius=0.5, relaxable=True)])
    (array([1.]), array([0.5]), array([ True]))
    """
    hard = np.array([float(o.physical_radius) for o in solids], dtype=float)
    safe = np.maximum(np.array([float(o.safety_radius) for o in solids], dtype=float), hard)
    soft = np.array([bool(o.relaxable) for o in solids], dtype=bool)
    return safe, hard, soft


def barriers3(solids: Sequence, q: np.ndarray, lookahead: float,
              radii: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
              cutoff: float | None = None, t: float = 0.0, alpha: float = 1.0) -> Barriers3:
    """Return the barriers of ``solids`` at the points ``q`` (B, 3) at time ``t``: each
    solid's own :meth:`distance_and_gradient`, less its radius and the look-ahead distance.
    With a ``cutoff``, distances beyond a solid's safety radius plus ``cutoff`` may be any
    lower bound at least that large (the solids' box distance: cheap for conductors).

    A moving solid (:func:`solid_velocity` w) is where it is at ``t`` (q moved back by w t)
    and its barrier is shifted by -(g . w) / alpha, as in 2-D: the rows alpha h - rho then
    hold the time-varying barrier's dh/dt = -g . w."""
    q = np.ascontiguousarray(q, dtype=float).reshape(-1, 3)
    safe, hard, soft = solid_radii(solids) if radii is None else radii
    K, B = len(solids), len(q)
    dist, grad = np.empty((B, K)), np.zeros((B, K, 3))
    shift = np.zeros((B, K))
    for j, solid in enumerate(solids):
        w = solid_velocity(solid)
        at = q - w * t if w.any() else q
        if cutoff is None:
            d, g = solid.distance_and_gradient(at)
        else:
            # beyond the cutoff a lower bound (>= cutoff) serves: no row can bind there
            d, g = solid.distance_and_gradient(at, cutoff=cutoff + safe[j])
        dist[:, j], grad[:, j] = d, g
        if w.any():
            shift[:, j] = (g @ w) / alpha
    return Barriers3(dist, grad, dist - (safe + lookahead) - shift,
                     dist - (hard + lookahead) - shift, soft)


def velocity_of_q(theta: np.ndarray, u: np.ndarray, look: float) -> np.ndarray:
    """Return mu = J(theta) u (B, 3), the look-ahead point's velocity under u = (v, omega,
    v_z) (B, 3).

    >>> velocity_of_q(np.array([0.0]), np.array([[1.0, 2.0, -0.5]]), 0.2).round(12).tolist()
    [[1.0, 0.4, -0.5]]
    """
    c, s = np.cos(theta), np.sin(theta)
    v, w, vz = u[:, 0], u[:, 1], u[:, 2]
    return np.stack([c * v - look * s * w, s * v + look * c * w, vz], 1)


def inputs_of_mu(theta: np.ndarray, mu: np.ndarray, look: float) -> np.ndarray:
    """Return u = J(theta)^-1 mu (B, 3): the inverse of :func:`velocity_of_q`.

    >>> th = np.array([0.7]); u = np.array([[0.3, -1.0, 0.2]])
    >>> bool(np.allclose(inputs_of_mu(th, velocity_of_q(th, u, 0.2), 0.2), u))
    True
    """
    c, s = np.cos(theta), np.sin(theta)
    mx, my = mu[:, 0], mu[:, 1]
    return np.stack([c * mx + s * my, (-s * mx + c * my) / look, mu[:, 2]], 1)


@dataclass(frozen=True)
class ControlLaw3:
    """The 3-D controller of one run: solids, limits, gains, mode, margins and QP backend
    (``backend`` the hard QP's, and the relaxed QP's (n = 4) unless it is ``fast``: then
    OSQP's)."""

    solids: tuple
    vehicle: Vehicle
    params: Controller
    v_z_max: float = V_Z_MAX
    rho: float = 0.0
    rho_hard: float = 0.0
    mode: str = NOMINAL
    backend: str = "fast"
    radii: tuple = field(default=(), compare=False)

    def __post_init__(self) -> None:
        mode_code(self.mode)
        if not self.radii:
            object.__setattr__(self, "radii", solid_radii(self.solids))

    @property
    def look(self) -> float:
        """The look-ahead distance l."""
        return float(self.vehicle.lookahead)

    @property
    def mu_max(self) -> float:
        """The look-ahead point's top speed under the input bounds."""
        veh = self.vehicle
        return math.sqrt(veh.v_max**2 + (veh.lookahead * veh.omega_max)**2 + self.v_z_max**2)

    @property
    def activation(self) -> float:
        """The barrier value below which a CBF row can bind: (mu_max + max rho) / alpha."""
        return (self.mu_max + max(self.rho, self.rho_hard)) / self.params.alpha

    @property
    def carrot(self) -> float:
        """The follower's look-ahead along the path (that of the 2-D law)."""
        veh = self.vehicle
        return max(veh.v_cruise / veh.omega_max + veh.lookahead, 2.0 * veh.lookahead)

    @property
    def reach(self) -> float:
        """How far past its safety radius a solid acts on the law: a barrier value above
        the activation distance binds no row, a distance past ``influence`` repels not."""
        return self.look + max(self.activation, self.params.influence) + 1.0

    def barriers(self, q: np.ndarray, t: float = 0.0) -> Barriers3:
        """The barriers of the law's solids at the look-ahead points ``q`` (B, 3) at time
        ``t`` (moving solids where they are then)."""
        return barriers3(self.solids, q, self.look, self.radii, self.reach, t,
                         self.params.alpha)

    def box(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The input box as rows in mu: A (B, 6, 3), b (6,)."""
        c, s = np.cos(theta), np.sin(theta)
        zero, one = np.zeros_like(c), np.ones_like(c)
        A = np.stack([np.stack([c, s, zero], 1), np.stack([-c, -s, zero], 1),
                      np.stack([-s, c, zero], 1), np.stack([s, -c, zero], 1),
                      np.stack([zero, zero, one], 1), np.stack([zero, zero, -one], 1)], 1)
        veh = self.vehicle
        lw = veh.lookahead * veh.omega_max
        return A, np.array([veh.v_max, veh.v_max, lw, lw, self.v_z_max, self.v_z_max])

    def hard_rows(self, theta: np.ndarray, bar: Barriers3) -> tuple[np.ndarray, np.ndarray]:
        """The nominal CBF-QP in mu: the box, then per solid -g . mu <= min(alpha h_safe -
        rho (rho_hard where not relaxable), alpha h_hard - rho_hard). Returns A (B, 6 + K,
        3), b (B, 6 + K)."""
        box_a, box_b = self.box(theta)
        a = self.params.alpha
        rho_safe = np.where(bar.soft, self.rho, self.rho_hard)
        rows_b = np.minimum(a * bar.h_safe - rho_safe, a * bar.h_hard - self.rho_hard)
        A = np.concatenate([box_a, -bar.grad], 1)
        b = np.concatenate([np.broadcast_to(box_b, (len(theta), BOX_ROWS3)), rows_b], 1)
        return A, b

    def relaxed_rows(self, theta: np.ndarray, bar: Barriers3) -> tuple[np.ndarray, np.ndarray]:
        """The relaxed QP in (mu, eps): box, hard radii, safety radii with slack, eps >= 0."""
        box_a, box_b = self.box(theta)
        a = self.params.alpha
        B, K = bar.h_hard.shape
        soft = np.flatnonzero(bar.soft)
        pad = np.zeros((B, BOX_ROWS3 + K, 1))
        hard_a = np.concatenate([np.concatenate([box_a, -bar.grad], 1), pad], 2)
        soft_a = np.concatenate([-bar.grad[:, soft], -np.ones((B, len(soft), 1))], 2)
        eps_a = np.broadcast_to(np.array([0.0, 0.0, 0.0, -1.0]), (B, 1, 4))
        A = np.concatenate([hard_a, soft_a, eps_a], 1)
        b = np.concatenate([np.broadcast_to(box_b, (B, BOX_ROWS3)),
                            a * bar.h_hard - self.rho_hard,
                            a * bar.h_safe[:, soft] - self.rho, np.zeros((B, 1))], 1)
        return A, b

    def blend(self, bar: Barriers3) -> np.ndarray:
        """lambda (B,): 1 where the nearest safety barrier is within the activation
        distance a (a smooth blend ramps it from 1 at a to 0 at 2 a), else 0."""
        if not bar.h_safe.shape[1]:
            return np.zeros(len(bar.h_safe))
        h_min, a = bar.h_safe.min(axis=1), self.activation
        if self.params.blend == "smooth":
            return np.clip((2.0 * a - h_min) / a, 0.0, 1.0)
        return (h_min < a).astype(float)

    def fallback(self, theta: np.ndarray, bar: Barriers3) -> np.ndarray:
        """The input of the box maximising the least hard-barrier rate alpha h_hard + dh/dt
        (an LP per item), the least (box-scaled L1) of those when several do, as mu (B, 3):
        with rates that do not depend on an input, that input stays 0."""
        out = np.zeros((len(theta), 3))
        eye = np.eye(3)
        for i, th in enumerate(theta):
            # the rate of barrier j under input u is g_j . J u
            J = velocity_of_q(np.full(3, th), eye, self.look).T
            out[i] = J @ self._max_min(bar.grad[i] @ J, self.params.alpha * bar.h_hard[i])
        return out

    def _max_min(self, rate: np.ndarray, offset: np.ndarray) -> np.ndarray:
        """argmax over the input box of min_j (rate_j . u + offset_j), least-norm."""
        from scipy.optimize import linprog

        veh = self.vehicle
        box = np.array([veh.v_max, veh.omega_max, self.v_z_max])
        K = len(rate)
        top = linprog([0.0, 0.0, 0.0, -1.0], A_ub=np.c_[-rate, np.ones(K)], b_ub=offset,
                      bounds=[*((-b, b) for b in box), (None, None)], method="highs")
        if top.status != 0:
            return np.zeros(3)
        best = top.x[3] - 1e-9 * (1.0 + abs(top.x[3]))
        # then min sum |u_i| / box_i over the optimal face: u and its bound a, -a <= u <= a
        eye = np.eye(3)
        A = np.vstack([np.c_[-rate, np.zeros((K, 3))], np.c_[eye, -eye], np.c_[-eye, -eye]])
        b = np.r_[offset - best, np.zeros(6)]
        least = linprog(np.r_[np.zeros(3), 1.0 / box], A_ub=A, b_ub=b,
                        bounds=[*((-v, v) for v in box), *((0, v) for v in box)],
                        method="highs")
        return least.x[:3] if least.status == 0 else top.x[:3]

    def filtered(self, states: np.ndarray, mu_nom: np.ndarray, bar: Barriers3) -> Inputs3:
        """Return the inputs the safety filter makes of the nominal look-ahead velocities
        ``mu_nom`` (B, 3) at states (B, 4): the hard QP blended by lambda, else the relaxed
        one, else the max-min-rate input; clipped to the input bounds."""
        theta = states[:, 2]
        B = len(states)
        lam = self.blend(bar)
        relaxed, fallback = np.zeros(B, bool), np.zeros(B, bool)
        mu = mu_nom.copy()
        act = np.flatnonzero(lam > 0.0)
        if act.size:
            sub = _take(bar, act)
            A, b = self.hard_rows(theta[act], sub)
            res = solve_qp_batch(mu_nom[act], A, b, backend=self.backend, tol=QP_TOL)
            z = np.where(res.feasible[:, None], res.x, 0.0)
            bad = np.flatnonzero(~res.feasible)
            if bad.size:
                z[bad], relaxed[act[bad]], fallback[act[bad]] = self._rescue(
                    theta[act[bad]], mu_nom[act[bad]], _take(sub, bad))
            mu[act] = lam[act, None] * z + (1.0 - lam[act, None]) * mu_nom[act]
        return self._inputs(theta, mu, lam, relaxed, fallback)

    def _rescue(self, theta, mu_nom, bar):
        """The relaxed QP's answers, the fallback's where it too is infeasible: (mu,
        relaxed, fallback) of the items whose hard QP was infeasible."""
        A, b = self.relaxed_rows(theta, bar)
        p = self.params
        x0 = np.c_[mu_nom, np.zeros(len(mu_nom))]
        # n = 4: beyond the fast solver (n <= 3), so OSQP unless another backend was chosen
        backend = "osqp" if self.backend == "fast" else self.backend
        res = solve_qp_batch(x0, A, b, weights=[p.k1, p.k1, p.k1, p.k2], backend=backend,
                             tol=QP_TOL)
        mu = np.where(res.feasible[:, None], np.nan_to_num(res.x[:, :3]), 0.0)
        worst = np.flatnonzero(~res.feasible)
        if worst.size:
            mu[worst] = self.fallback(theta[worst], _take(bar, worst))
        return mu, res.feasible.copy(), np.ones(len(theta), bool)

    def _inputs(self, theta, mu, lam, relaxed, fallback) -> Inputs3:
        u = inputs_of_mu(theta, mu, self.look)
        veh = self.vehicle
        return Inputs3(np.clip(u[:, 0], -veh.v_max, veh.v_max),
                       np.clip(u[:, 1], -veh.omega_max, veh.omega_max),
                       np.clip(u[:, 2], -self.v_z_max, self.v_z_max), lam, relaxed, fallback)

    def potential(self, states: np.ndarray, q: np.ndarray, target: np.ndarray,
                  bar: Barriers3) -> np.ndarray:
        """The potential field's look-ahead velocity (B, 3) toward ``target`` (3,) or (B, 3):
        attraction in 3-D, repulsion along each solid's gradient within ``influence`` of its
        safety radius; scaled so that its inputs fit the box."""
        p = self.params
        mu = -p.k_attr * (q - target)
        if bar.dist.shape[1]:
            d = np.maximum(bar.dist, 1e-9)
            infl = self.radii[0] + p.influence
            gain = np.where(d <= infl, p.eta * (1.0 / d - 1.0 / infl) / (d * d), 0.0)
            mu = mu + (gain[:, :, None] * bar.grad).sum(axis=1)
        u = inputs_of_mu(states[:, 2], mu, self.look)
        veh = self.vehicle
        limits = np.array([veh.v_max, veh.omega_max, self.v_z_max])
        scale = np.min(np.minimum(1.0, limits / np.maximum(np.abs(u), 1e-300)), axis=1)
        return mu * scale[:, None]

    def recorded_mode(self, fallback: np.ndarray) -> np.ndarray:
        """The mode codes a step records: ``fallback`` where the chain went past the mode's
        own QP, else the law's mode."""
        return np.where(fallback, M_FALLBACK, mode_code(self.mode)).astype(np.int8)

    @property
    def holds(self) -> bool:
        """True in the hold mode (the potential field to the hold point)."""
        return mode_code(self.mode) == M_HOLD


def _take(bar: Barriers3, rows: np.ndarray) -> Barriers3:
    return Barriers3(bar.dist[rows], bar.grad[rows], bar.h_safe[rows], bar.h_hard[rows], bar.soft)


# ================================================================ the 3-D path follower


@dataclass(frozen=True)
class Path3:
    """The 3-D path the follower tracks: vertices (N, 3) at 3-D arc lengths ``s``; ``stops``
    (ascending, ending with ``length``) the corners too sharp to cut; ``lap`` the arc length
    opening the last lap (-1: none)."""

    points: np.ndarray
    s: np.ndarray
    stops: np.ndarray
    length: float
    lap: float = -1.0


def path3(points, lap: float = -1.0, stop_angle: float = math.radians(90.0) + 1e-6) -> Path3:
    """Return the :class:`Path3` through ``points`` (N, 3), repeated points dropped; corners
    whose 3-D turn exceeds ``stop_angle`` are stops (as in 2-D).

    >>> p = path3([[0, 0, 1], [4, 0, 1], [4, 0, 1], [4, 0, 4], [0, 0, 1]])
    >>> p.length, p.stops.tolist()
    (12.0, [7.0, 12.0])
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    keep = np.r_[True, np.any(np.diff(pts, axis=0) != 0, axis=1)]
    pts = pts[keep]
    if len(pts) == 1:
        pts = np.vstack([pts, pts])
    d = np.diff(pts, axis=0)
    seg = np.linalg.norm(d, axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    stops = []
    for j in range(1, len(pts) - 1):
        a, b = d[j - 1], d[j]
        cosang = float(a @ b) / max(seg[j - 1] * seg[j], 1e-300)
        if math.acos(min(max(cosang, -1.0), 1.0)) > stop_angle:
            stops.append(s[j])
    return Path3(pts, s, np.array([*stops, s[-1]]), float(s[-1]), float(lap))


def path_point3(path: Path3, arc: np.ndarray) -> np.ndarray:
    """The points (B, 3) of the path at arc lengths ``arc`` (B,), clamped to the path."""
    return np.stack([np.interp(arc, path.s, path.points[:, i]) for i in range(3)], 1)


def locate3(path: Path3, pos: np.ndarray, sp: np.ndarray, reach: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """Return (arc length, 3-D distance) of the path point nearest to each body position
    ``pos`` (B, 3) among those with arc length in [sp, sp + reach] (the first on ties): the
    projection moves forward only, at most ``reach`` per call."""
    P, S = path.points, path.s
    A, U = P[:-1], np.diff(P, axis=0)
    L = np.diff(S)
    U = U / np.maximum(L, 1e-300)[:, None]
    t = np.einsum("bmk,mk->bm", pos[:, None, :] - A[None], U)
    lo = np.maximum(sp[:, None] - S[None, :-1], 0.0)
    hi = np.minimum(sp[:, None] + reach - S[None, :-1], L[None])
    t = np.clip(t, lo, np.maximum(hi, lo))
    foot = A[None] + t[:, :, None] * U[None]
    d = np.linalg.norm(pos[:, None, :] - foot, axis=2)
    d[hi < lo] = np.inf
    j = np.argmin(d, axis=1)
    rows = np.arange(len(pos))
    return S[j] + t[rows, j], d[rows, j]


def follow3(law: ControlLaw3, states: np.ndarray, sp: np.ndarray, stop_s: np.ndarray,
            passed_s: np.ndarray, v_prev: np.ndarray, stop: np.ndarray, path: Path3,
            dt: float) -> np.ndarray:
    """The follower's nominal inputs (B, 3) = (v, omega, v_z) for states (B, 4) whose
    projection is at arc length ``sp``.

    Pure pursuit of the carrot (``law.carrot`` ahead along the path, never past the next
    stop ``stop_s``) in the plane, as the 2-D follower does it, and a climb toward it: the
    body heads for the carrot along the straight 3-D line at the profile's speed (braked at
    BRAKE_SHARE a_max to each stop, at least CREEP), the whole velocity scaled down so that
    |v_z| <= v_z_max and the curvature takes at most TURN_SHARE of omega_max. ``passed_s``
    the last stop passed (the follower turns in place toward the carrot within a carrot past
    it), ``stop`` asks to stop and hold the end's altitude. v changes by at most a_max dt.
    """
    from ltlplan.control.controller import TURN_SHARE

    veh = law.vehicle
    X, Y, TH, Z = states.T
    c, s = np.cos(TH), np.sin(TH)
    carrot = path_point3(path, np.minimum(sp + law.carrot, stop_s))
    dx, dy, dz = carrot[:, 0] - X, carrot[:, 1] - Y, carrot[:, 2] - Z
    ld = np.hypot(dx, dy)
    l3 = np.maximum(np.sqrt(ld * ld + dz * dz), 1e-300)
    has = ld > MIN_CARROT
    safe_ld = np.where(has, ld, 1.0)
    sa = np.where(has, (c * dy - s * dx) / safe_ld, 0.0)
    ca = np.where(has, (c * dx + s * dy) / safe_ld, 1.0)
    kappa = 2.0 * sa / safe_ld
    align = (passed_s > 0.0) & (sp < passed_s + law.carrot) & (ca < ALIGN_COS)
    ahead = np.where(align, 0.0, np.maximum(ca, 0.0))
    brake = 2.0 * BRAKE_SHARE * veh.a_max
    speed = np.maximum(np.minimum(veh.v_cruise, np.sqrt(brake * np.maximum(stop_s - sp, 0.0))),
                       CREEP)
    v_des = speed * ld / l3 * ahead
    vz_des = speed * dz / l3
    cap = TURN_SHARE * veh.omega_max
    scale = np.minimum(1.0, law.v_z_max / np.maximum(np.abs(vz_des), 1e-300))
    scale = np.minimum(scale, cap / np.maximum(np.abs(v_des * kappa), 1e-300))
    v_des, vz_des = v_des * scale, vz_des * scale
    turn = (1.0 - ahead) * 2.0 * veh.omega_max * np.arctan2(sa, ca)
    end = path.points[-1]
    v_des = np.where(stop, 0.0, v_des)
    vz_des = np.where(stop, K_Z_HOLD * (end[2] - Z), vz_des)
    kappa, turn = np.where(stop, 0.0, kappa), np.where(stop, 0.0, turn)
    dv = veh.a_max * dt
    v = np.clip(np.clip(v_des, v_prev - dv, v_prev + dv), -veh.v_max, veh.v_max)
    w = np.clip(v * kappa + turn, -veh.omega_max, veh.omega_max)
    return np.stack([v, w, np.clip(vz_des, -law.v_z_max, law.v_z_max)], 1)

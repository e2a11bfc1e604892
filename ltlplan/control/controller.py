"""The closed-loop control law: CPFF for progress, a robust CBF-QP for safety, their blend,
and the fallback chain, evaluated for a batch of unicycles at once.

Everything is posed on the look-ahead point q = p + l [cos theta, sin theta], whose velocity
mu = J(theta) [v, omega] is fully actuated for l > 0 (a barrier on p alone never sees omega).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ltlplan.control.qp import max_min_rate_batch, solve_qp_batch
from ltlplan.geometry import Obstacle
from ltlplan.workspace import Controller, Vehicle

NOMINAL, RELAXED, HOLD, FALLBACK = "nominal", "relaxed", "hold", "fallback"
MODES = (NOMINAL, RELAXED, HOLD, FALLBACK)


@dataclass(frozen=True)
class Barriers:
    """Barrier values at the look-ahead points, (B, K) each, and their gradients (B, K, 2).

    ``h_safe`` keeps the safety radius, ``h_hard`` the radius never given up (the physical
    one, or a conductor's clearance); both are inflated by the look-ahead distance.
    """

    dist: np.ndarray
    normal: np.ndarray
    h_safe: np.ndarray
    h_hard: np.ndarray
    soft: np.ndarray  # (K,) True where the safety barrier may take slack


@dataclass(frozen=True)
class Inputs:
    """The inputs chosen for a batch: v, omega, lambda and what the chain had to do."""

    v: np.ndarray
    omega: np.ndarray
    lam: np.ndarray
    relaxed: np.ndarray  # the relaxed QP gave the input
    fallback: np.ndarray  # a fallback beyond the mode's own QP was used


def lookahead_points(states: np.ndarray, lookahead: float) -> np.ndarray:
    """Return q = p + l [cos theta, sin theta] for states (B, 3).

    >>> lookahead_points(np.array([[0.0, 0.0, 0.0]]), 0.5).tolist()
    [[0.5, 0.0]]
    """
    return states[:, :2] + lookahead * np.stack([np.cos(states[:, 2]), np.sin(states[:, 2])], 1)


def barriers(obstacles: tuple[Obstacle, ...], q: np.ndarray, lookahead: float) -> Barriers:
    """Return the barrier values and gradients of every obstacle at the points ``q``."""
    count = len(obstacles)
    points = [k for k, ob in enumerate(obstacles) if len(ob.core) == 1]
    dist = np.empty((len(q), count))
    normal = np.empty((len(q), count, 2))
    if points:
        # all point obstacles at once: the per-step cost must not grow with Python calls
        centers = np.array([obstacles[k].core[0] for k in points])
        diff = q[:, None, :] - centers[None]
        d = np.sqrt(np.einsum("bkc,bkc->bk", diff, diff))
        dist[:, points] = d
        normal[:, points] = np.where(
            d[..., None] > 0, diff / np.where(d > 0, d, 1.0)[..., None], np.array([1.0, 0.0])
        )
    for k, ob in enumerate(obstacles):
        if len(ob.core) > 1:
            dist[:, k], normal[:, k] = ob.distance_and_normal(q)
    safety = np.array([ob.safety_radius for ob in obstacles])
    hard = np.array([ob.keep_out(relaxed=True) for ob in obstacles])
    return Barriers(
        dist=dist, normal=normal, h_safe=dist - (safety + lookahead),
        h_hard=dist - (hard + lookahead), soft=hard < safety,
    )


@dataclass(frozen=True)
class ControlLaw:
    """The controller of one run: obstacles, limits, gains, mode and QP backend.

    ``mode`` is ``nominal`` (hard CBF-QP), ``relaxed`` (slack on the safety barriers, the
    physical radius hard) or ``hold`` (the nominal law steering to a hold point).
    """

    obstacles: tuple[Obstacle, ...]
    vehicle: Vehicle
    params: Controller
    mode: str = NOMINAL
    backend: str = "fast"

    @property
    def mu_max(self) -> float:
        """The look-ahead point's top speed under the input bounds."""
        return float(np.hypot(self.vehicle.v_max, self.vehicle.lookahead * self.vehicle.omega_max))

    @property
    def activation(self) -> float:
        """The barrier value below which the CBF constraint can bind: (mu_max + rho) / alpha."""
        return (self.mu_max + self.params.rho) / self.params.alpha

    def potential_velocity(self, q, target, bars: Barriers | None) -> np.ndarray:
        """Return -grad U at ``q``: attraction (k/2)||q - target||^2 plus the repulsion of
        obstacles within ``influence`` of their safety radius."""
        p = self.params
        mu = -p.k_attr * (q - target)
        if bars is not None and len(self.obstacles):
            safety = np.array([ob.safety_radius for ob in self.obstacles])
            d_infl = safety + p.influence
            d = np.maximum(bars.dist, 1e-9)
            gain = np.where(d <= d_infl, p.eta * (1.0 / d - 1.0 / d_infl) / d**2, 0.0)
            mu = mu + np.einsum("bk,bkc->bc", gain, bars.normal)
        return mu

    def clip_to_box(self, mu: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Scale each point velocity so that its (v, omega) fits the input bounds."""
        v, omega = self.to_inputs(mu, theta)
        veh = self.vehicle
        scale = np.minimum.reduce([
            np.ones(len(mu)),
            veh.v_max / np.maximum(np.abs(v), 1e-300),
            veh.omega_max / np.maximum(np.abs(omega), 1e-300),
        ])
        return mu * scale[:, None]

    def to_inputs(self, mu: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (v, omega) = J(theta)^-1 mu."""
        c, s = np.cos(theta), np.sin(theta)
        v = c * mu[:, 0] + s * mu[:, 1]
        omega = (-s * mu[:, 0] + c * mu[:, 1]) / self.vehicle.lookahead
        return v, omega

    def _box_rows(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, s = np.cos(theta), np.sin(theta)
        veh = self.vehicle
        rows = np.empty((len(theta), 4, 2))
        rows[:, 0, 0], rows[:, 0, 1] = c, s
        rows[:, 1, 0], rows[:, 1, 1] = -c, -s
        rows[:, 2, 0], rows[:, 2, 1] = -s, c
        rows[:, 3, 0], rows[:, 3, 1] = s, -c
        lw = veh.lookahead * veh.omega_max
        rhs = np.broadcast_to(np.array([veh.v_max, veh.v_max, lw, lw]), (len(theta), 4))
        return rows, rhs

    def _hard_qp(self, mu_nom, theta, bars: Barriers, sel):
        p = self.params
        box_a, box_b = self._box_rows(theta[sel])
        bar_a = -bars.normal[sel]
        bar_b = p.alpha * bars.h_safe[sel] - p.rho
        A = np.concatenate([box_a, bar_a], 1)
        b = np.concatenate([box_b, bar_b], 1)
        return solve_qp_batch(mu_nom[sel], A, b, backend=self.backend)

    def _relaxed_qp(self, mu_nom, theta, bars: Barriers, sel):
        p = self.params
        n_sel = int(sel.sum())
        box_a, box_b = self._box_rows(theta[sel])
        box_a = np.concatenate([box_a, np.zeros((n_sel, 4, 1))], 2)
        hard_a = np.concatenate([-bars.normal[sel], np.zeros((n_sel, len(self.obstacles), 1))], 2)
        hard_b = p.alpha * bars.h_hard[sel] - p.rho
        soft_idx = np.flatnonzero(bars.soft)
        soft_a = np.concatenate(
            [-bars.normal[sel][:, soft_idx], -np.ones((n_sel, len(soft_idx), 1))], 2
        )
        soft_b = p.alpha * bars.h_safe[sel][:, soft_idx] - p.rho
        eps_a = np.broadcast_to(np.array([[[0.0, 0.0, -1.0]]]), (n_sel, 1, 3))
        A = np.concatenate([box_a, hard_a, soft_a, eps_a], 1)
        b = np.concatenate([box_b, hard_b, soft_b, np.zeros((n_sel, 1))], 1)
        x0 = np.concatenate([mu_nom[sel], np.zeros((n_sel, 1))], 1)
        res = solve_qp_batch(x0, A, b, weights=[p.k1, p.k1, p.k2], backend=self.backend)
        return res.x[:, :2], res.feasible

    def _max_min_rate(self, theta, bars: Barriers, sel) -> np.ndarray:
        """The input in the box that maximises the least hard-barrier margin, as mu."""
        c, s = np.cos(theta[sel]), np.sin(theta[sel])
        veh = self.vehicle
        n = bars.normal[sel]
        # n . J u with J = [[c, -l s], [s, l c]]
        a_v = n[..., 0] * c[:, None] + n[..., 1] * s[:, None]
        a_w = veh.lookahead * (-n[..., 0] * s[:, None] + n[..., 1] * c[:, None])
        A_rate = np.stack([a_v, a_w], 2)
        c_rate = self.params.alpha * bars.h_hard[sel]
        u = max_min_rate_batch(A_rate, c_rate, [-veh.v_max, -veh.omega_max],
                               [veh.v_max, veh.omega_max])
        return np.stack([c * u[:, 0] - veh.lookahead * s * u[:, 1],
                         s * u[:, 0] + veh.lookahead * c * u[:, 1]], 1)

    def inputs(self, states: np.ndarray, target: np.ndarray, perturb: np.ndarray | None = None
               ) -> Inputs:
        """Return the inputs for states (B, 3) steering toward targets (B, 2).

        ``perturb`` (B, 2) is added to the potential-field velocity (the stall escape).
        """
        veh, p = self.vehicle, self.params
        theta = states[:, 2]
        q = lookahead_points(states, veh.lookahead)
        count = len(states)
        bars = barriers(self.obstacles, q, veh.lookahead) if self.obstacles else None
        mu_nom = self.potential_velocity(q, target, bars)
        if perturb is not None:
            mu_nom = mu_nom + perturb
        mu_nom = self.clip_to_box(mu_nom, theta)
        lam = np.zeros(count)
        relaxed = np.zeros(count, dtype=bool)
        fallback = np.zeros(count, dtype=bool)
        mu = mu_nom.copy()
        if bars is not None:
            h_min = bars.h_safe.min(axis=1)
            a = self.activation
            if p.blend == "smooth":
                lam = np.clip((2.0 * a - h_min) / a, 0.0, 1.0)
            else:
                lam = (h_min < a).astype(float)
            active = lam > 0
            if active.any():
                mu_qp = np.full((count, 2), np.nan)
                todo = active.copy()
                if self.mode != RELAXED:
                    res = self._hard_qp(mu_nom, theta, bars, todo)
                    mu_qp[todo] = res.x
                    failed = np.zeros(count, dtype=bool)
                    failed[todo] = ~res.feasible
                    fallback |= failed
                    todo = failed
                if todo.any():
                    x, ok = self._relaxed_qp(mu_nom, theta, bars, todo)
                    mu_qp[todo] = x
                    got = np.zeros(count, dtype=bool)
                    got[todo] = ok
                    relaxed |= got
                    failed = np.zeros(count, dtype=bool)
                    failed[todo] = ~ok
                    todo = failed
                if todo.any():
                    fallback |= todo
                    mu_qp[todo] = self._max_min_rate(theta, bars, todo)
                mu[active] = lam[active, None] * mu_qp[active] + (
                    1.0 - lam[active, None]) * mu_nom[active]
        v, omega = self.to_inputs(mu, theta)
        v = np.clip(v, -veh.v_max, veh.v_max)
        omega = np.clip(omega, -veh.omega_max, veh.omega_max)
        return Inputs(v=v, omega=omega, lam=lam, relaxed=relaxed, fallback=fallback)

"""The closed-loop control law: CPFF for progress, a robust CBF-QP for safety, their blend,
and the fallback chain, evaluated for a batch of unicycles at once.

Everything is posed on the look-ahead point q = p + l [cos theta, sin theta], whose velocity
mu = J(theta) [v, omega] is fully actuated for l > 0 (a barrier on p alone never sees omega).

The law itself is compiled (:func:`ltlplan.control.kernels.law`, one rollout at a time) and
shared by both QP backends: with ``backend="fast"`` the compiled exact solver answers its
QPs in place; with ``backend="cvxpy"`` the law stops at each QP, hands its rows out as a
request, and :func:`answer_requests` solves them with cvxpy before the law is run again.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from itertools import pairwise

import numpy as np

from ltlplan.control import kernels as kn
from ltlplan.control.qp import BACKENDS, solve_qp_batch
from ltlplan.geometry import Obstacle
from ltlplan.workspace import Controller, Vehicle

NOMINAL, RELAXED, HOLD, FALLBACK = "nominal", "relaxed", "hold", "fallback"
MODES = (NOMINAL, RELAXED, HOLD, FALLBACK)

#: Feasibility tolerance of every QP of the law (``solve_qp_batch``'s default).
QP_TOL = 1e-9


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


def obstacle_arrays(obstacles: tuple[Obstacle, ...]) -> tuple[np.ndarray, ...]:
    """The obstacles as the kernels take them: (seg, optr, opoint, obs).

    ``seg`` (S, 4) holds segments (ax, ay, bx, by), obstacle j owning
    ``seg[optr[j]:optr[j + 1]]``; a point obstacle (``opoint[j]``) is one degenerate segment.
    ``obs`` (K, 3) is (safety radius, radius never given up, 1.0 if the safety barrier may
    take slack).
    """
    seg, optr, opoint, obs = [], [0], [], []
    for ob in obstacles:
        core = [tuple(map(float, p)) for p in ob.core]
        if len(core) == 1:
            seg.append(core[0] + core[0])
        else:
            seg.extend(a + b for a, b in pairwise(core))
        optr.append(len(seg))
        opoint.append(len(core) == 1)
        hard = ob.keep_out(relaxed=True)
        obs.append((ob.safety_radius, hard, 1.0 if hard < ob.safety_radius else 0.0))
    return (np.array(seg, dtype=float).reshape(-1, 4), np.array(optr, dtype=np.int64),
            np.array(opoint, dtype=np.bool_), np.array(obs, dtype=float).reshape(-1, 3))


def barriers(obstacles: tuple[Obstacle, ...], q: np.ndarray, lookahead: float) -> Barriers:
    """Return the barrier values and gradients of every obstacle at the points ``q``."""
    q = np.ascontiguousarray(q, dtype=float).reshape(-1, 2)
    geo = obstacle_arrays(tuple(obstacles))
    count, K = len(q), len(obstacles)
    dist, hs, hh = np.empty((count, K)), np.empty((count, K)), np.empty((count, K))
    normal = np.empty((count, K, 2))
    kn.barriers_batch(q, *geo, float(lookahead), dist, normal, hs, hh)
    return Barriers(dist=dist, normal=normal, h_safe=hs, h_hard=hh, soft=geo[3][:, 2] > 0)


def request_arrays(count: int, rows: int) -> tuple[np.ndarray, ...]:
    """Empty tapes and request slots of ``count`` items whose QPs have up to ``rows`` rows:
    (tape_ok, tape_x, req_kind, req_m, req_A, req_b, req_x0)."""
    return (np.full((count, 2), -1, dtype=np.int8), np.zeros((count, 2, 3)),
            np.zeros(count, dtype=np.int8), np.zeros(count, dtype=np.int64),
            np.zeros((count, rows, 3)), np.zeros((count, rows)), np.zeros((count, 3)))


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

    @cached_property
    def geometry(self) -> tuple[np.ndarray, ...]:
        """The obstacles as arrays, see :func:`obstacle_arrays`."""
        return obstacle_arrays(tuple(self.obstacles))

    @property
    def max_rows(self) -> int:
        """The most rows a QP of the law has (the relaxed one)."""
        K = len(self.obstacles)
        return 4 + K + int(self.geometry[3][:, 2].sum()) + 1

    def parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """The law's part of the kernels' (fp, ip) parameter vectors; the rest is zero."""
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown QP backend {self.backend!r}; known backends: "
                             f"{', '.join(BACKENDS)}")
        veh, p = self.vehicle, self.params
        fp = np.zeros(kn.N_FP)
        ip = np.zeros(kn.N_IP, dtype=np.int64)
        fp[kn.P_LOOK], fp[kn.P_VMAX], fp[kn.P_WMAX] = veh.lookahead, veh.v_max, veh.omega_max
        fp[kn.P_ALPHA], fp[kn.P_RHO], fp[kn.P_KATTR] = p.alpha, p.rho, p.k_attr
        fp[kn.P_ETA], fp[kn.P_INFL], fp[kn.P_K1], fp[kn.P_K2] = p.eta, p.influence, p.k1, p.k2
        fp[kn.P_ACT], fp[kn.P_QPTOL] = self.activation, QP_TOL
        ip[kn.I_MODE] = MODES.index(self.mode) if self.mode in MODES else kn.M_NOMINAL
        ip[kn.I_SMOOTH] = p.blend == "smooth"
        ip[kn.I_EXT] = self.backend == "cvxpy"
        return fp, ip

    def inputs(self, states: np.ndarray, target: np.ndarray, perturb: np.ndarray | None = None
               ) -> Inputs:
        """Return the inputs for states (B, 3) steering toward targets (B, 2).

        ``perturb`` (B, 2) is added to the potential-field velocity (the stall escape).
        """
        states = np.ascontiguousarray(states, dtype=float).reshape(-1, 3)
        count = len(states)
        target = np.ascontiguousarray(np.broadcast_to(target, (count, 2)), dtype=float)
        perturb = (np.zeros((count, 2)) if perturb is None
                   else np.ascontiguousarray(np.broadcast_to(perturb, (count, 2)), dtype=float))
        fp, ip = self.parameters()
        io = request_arrays(count, self.max_rows)
        out = np.empty((count, 5))
        status = np.full(count, kn.PENDING, dtype=np.int64)
        while True:
            kn.law_batch(states, target, perturb, fp, ip, self.geometry, io, out, status)
            pending = np.flatnonzero(status == kn.PENDING)
            if not pending.size:
                break
            answer_requests(self, pending, io)
        return Inputs(v=out[:, 0].copy(), omega=out[:, 1].copy(), lam=out[:, 2].copy(),
                      relaxed=out[:, 3] != 0, fallback=out[:, 4] != 0)


def answer_requests(law: ControlLaw, ids: np.ndarray, io: tuple[np.ndarray, ...],
                    regions=None, region_io: tuple[np.ndarray, ...] | None = None) -> None:
    """Answer the requests of the items ``ids`` into their tapes.

    ``io`` = (tape_ok, tape_x, req_kind, req_m, req_A, req_b, req_x0): QPs are solved with
    ``law.backend`` through :func:`solve_qp_batch`, as a batch per kind. ``region_io`` =
    (poly_ans, req_reg, req_pt): region questions are answered by ``regions[r].contains``.
    """
    tape_ok, tape_x, req_kind, req_m, req_A, req_b, req_x0 = io
    kinds = req_kind[ids]
    p = law.params
    for kind, n, weights in ((kn.REQ_HARD, 2, None), (kn.REQ_RELAXED, 3, [p.k1, p.k1, p.k2])):
        sel = ids[kinds == kind]
        for m in np.unique(req_m[sel]):
            group = sel[req_m[sel] == m]
            res = solve_qp_batch(req_x0[group, :n], req_A[group, :m, :n], req_b[group, :m],
                                 weights=weights, backend=law.backend, tol=QP_TOL)
            slot = kind - 1
            tape_ok[group, slot] = res.feasible
            tape_x[group, slot, :n] = np.where(res.feasible[:, None], res.x, 0.0)
    for k in ids[kinds == kn.REQ_REGION]:
        poly_ans, req_reg, req_pt = region_io
        r = int(req_reg[k])
        poly_ans[k, r] = bool(regions[r].contains(req_pt[k:k + 1])[0])

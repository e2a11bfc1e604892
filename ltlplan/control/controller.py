"""The closed-loop control law: CPFF for progress, a robust CBF-QP for safety, their blend,
and the fallback chain, evaluated for a batch of unicycles at once.

Everything is posed on the look-ahead point q = p + l [cos theta, sin theta], whose velocity
mu = J(theta) [v, omega] is fully actuated for l > 0 (a barrier on p alone never sees omega).

The law itself is compiled (:func:`ltlplan.control.kernels.law`, one item at a time) and
shared by every QP backend (:mod:`ltlplan.control.qp`): a backend compiled into the loop
answers the law's QPs in place; for any other, the law stops at each QP, hands its rows out
as a request, and :func:`answer_qp_requests` solves them with that backend before the law is
run again.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ltlplan.control import kernels as kn
from ltlplan.control.modes import (
    FALLBACK,
    HOLD,
    LAW_MODES,
    NOMINAL,
    RELAXED,
    mode_code,
)
from ltlplan.control.qp import get_backend, solve_qp_batch
from ltlplan.control.records import (
    BOX_ROWS,
    N_HARD,
    N_RELAXED,
    PENDING,
    REQ_HARD,
    REQ_NONE,
    REQ_RELAXED,
    LawParams,
    QPRequests,
    qp_requests,
)
from ltlplan.geometry import Obstacle
from ltlplan.geometry.compiled import ObstacleArrays, barriers_batch, obstacle_arrays
from ltlplan.workspace import Controller, Vehicle

__all__ = ["FALLBACK", "HOLD", "NOMINAL", "QP_TOL", "RELAXED", "Barriers",
           "ControlLaw", "Inputs", "answer_qp_requests", "barriers"]

#: The mode names by code (see :mod:`ltlplan.control.modes`).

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


def barriers(obstacles: tuple[Obstacle, ...], q: np.ndarray, lookahead: float) -> Barriers:
    """Return the barrier values and gradients of every obstacle at the points ``q`` (N, 2)
    (the loop's compiled :func:`ltlplan.geometry.compiled.barriers_at`)."""
    q = np.ascontiguousarray(q, dtype=float).reshape(-1, 2)
    geo = obstacle_arrays(tuple(obstacles))
    count, K = len(q), len(obstacles)
    dist, hs, hh = np.empty((count, K)), np.empty((count, K)), np.empty((count, K))
    normal = np.empty((count, K, 2))
    barriers_batch(q, geo, float(lookahead), dist, normal, hs, hh)
    return Barriers(dist=dist, normal=normal, h_safe=hs, h_hard=hh, soft=geo.soft.copy())


@dataclass(frozen=True)
class ControlLaw:
    """The controller of one run: obstacles, limits, gains, mode and QP backend.

    ``mode`` is ``nominal`` (hard CBF-QP), ``relaxed`` (slack on the safety barriers, the
    physical radius hard) or ``hold`` (the nominal law steering to a hold point); ``backend``
    a name of :func:`ltlplan.control.qp.backend_names`.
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
    def geometry(self) -> ObstacleArrays:
        """The obstacles as the kernels take them."""
        return obstacle_arrays(tuple(self.obstacles))

    @property
    def max_rows(self) -> int:
        """The most rows a QP of the law has (the relaxed one: box, hard, soft, slack >= 0)."""
        return BOX_ROWS + len(self.obstacles) + int(self.geometry.soft.sum()) + 1

    def kernel_params(self) -> LawParams:
        """Return the law's numbers as the compiled law takes them (built once per law).

        Raises ValueError for an unknown backend or mode.
        """
        if "_kernel_params" not in self.__dict__:
            # a frozen dataclass: cache through __dict__, as cached_property does
            self.__dict__["_kernel_params"] = self._build_kernel_params()
        return self.__dict__["_kernel_params"]

    def _build_kernel_params(self) -> LawParams:
        backend = get_backend(self.backend)
        if self.mode not in LAW_MODES:
            raise ValueError(f"unknown law mode {self.mode!r}; known: {', '.join(LAW_MODES)}")
        veh, p = self.vehicle, self.params
        return LawParams(
            look=float(veh.lookahead), v_max=float(veh.v_max), omega_max=float(veh.omega_max),
            alpha=float(p.alpha), rho=float(p.rho), k_attr=float(p.k_attr), eta=float(p.eta),
            influence=float(p.influence), k1=float(p.k1), k2=float(p.k2),
            activation=float(self.activation), qp_tol=QP_TOL, mode=mode_code(self.mode),
            smooth=p.blend == "smooth", external=not backend.in_loop)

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
        params = self.kernel_params()
        req = qp_requests(count, self.max_rows)
        out = np.empty((count, 5))
        status = np.full(count, PENDING, dtype=np.int64)
        while True:
            kn.law_batch(states, target, perturb, params, self.geometry, req, out, status)
            pending = np.flatnonzero(status == PENDING)
            if not pending.size:
                break
            answer_qp_requests(self, pending, req)
        return Inputs(v=out[:, 0].copy(), omega=out[:, 1].copy(), lam=out[:, 2].copy(),
                      relaxed=out[:, 3] != 0, fallback=out[:, 4] != 0)


def answer_qp_requests(law: ControlLaw, ids: np.ndarray, req: QPRequests) -> None:
    """Answer the QP requests of the items ``ids`` into their tapes, with ``law.backend``
    through :func:`solve_qp_batch` (a batch per kind and row count), and clear them."""
    kinds = req.kind[ids]
    p = law.params
    for kind, n, weights in ((REQ_HARD, N_HARD, None),
                             (REQ_RELAXED, N_RELAXED, [p.k1, p.k1, p.k2])):
        sel = ids[kinds == kind]
        for m in np.unique(req.m[sel]):
            group = sel[req.m[sel] == m]
            res = solve_qp_batch(req.x0[group, :n], req.A[group, :m, :n], req.b[group, :m],
                                 weights=weights, backend=law.backend, tol=QP_TOL)
            slot = kind - 1
            req.tape_ok[group, slot] = res.feasible
            req.tape_x[group, slot, :n] = np.where(res.feasible[:, None], res.x, 0.0)
    req.kind[ids] = REQ_NONE

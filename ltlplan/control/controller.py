"""The closed-loop control law: a path follower (or, holding a point, CPFF) for progress, a
robust CBF-QP for safety, their blend, and the fallback chain, evaluated for a batch of
unicycles at once.

Everything is posed on the look-ahead point q = p + l [cos theta, sin theta], whose velocity
mu = J(theta) [v, omega] is fully actuated for l > 0 (a barrier on p alone never sees omega).

The law itself is compiled (:func:`ltlplan.control.law.law`, one item at a time) and
shared by every QP backend (:mod:`ltlplan.control.qp`): a backend compiled into the loop
answers the law's QPs in place; for any other, the law stops at each QP, hands its rows out
as a request, and :func:`answer_qp_requests` solves them with that backend before the law is
run again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ltlplan.control.law import filter_batch, law_batch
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
    PathArrays,
    QPRequests,
    qp_requests,
)
from ltlplan.geometry import Obstacle
from ltlplan.geometry.compiled import ObstacleArrays, barriers_batch, obstacle_arrays
from ltlplan.workspace import AUTO, Controller, Vehicle

__all__ = ["FALLBACK", "HOLD", "NOMINAL", "QP_TOL", "RELAXED", "Barriers",
           "ControlLaw", "Inputs", "answer_qp_requests", "barriers", "path_arrays"]

#: Feasibility tolerance of every QP of the law (``solve_qp_batch``'s default).
QP_TOL = 1e-9

# --- the path follower ----------------------------------------------------------------------
#: Share of omega_max the path's curvature may take at speed: the rest corrects deviations.
TURN_SHARE = 0.8
#: Share of a_max the speed profile brakes with, so that the rate limit can follow it.
BRAKE_SHARE = 0.8
#: Corners sharper than this (radians) are not cut: the vehicle reaches them, turns, goes on
#: (the tracked path rounds corners up to this angle: ltlplan.paths.follow.MAX_ROUND).
STOP_ANGLE = math.radians(90.0) + 1e-6
#: The profile's least speed short of the path's end (m/s): the flight always arrives.
CREEP = 0.05
#: Spacing of the speed profile's samples (metres of arc length).
PROFILE_STEP = 0.05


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
    #: margins of the safety barriers and of the hard ones (physical radii, line
    #: clearances); None: ``params.rho`` (a number) for both
    rho: float | None = None
    rho_hard: float | None = None
    #: the radii the safety barriers keep, per obstacle (None: each safety radius); a
    #: relaxed flight keeps less where its plan enters a margin
    radii: tuple[float, ...] | None = None

    @property
    def rho_safe(self) -> float:
        """The margin of the safety-radius barriers."""
        if self.rho is not None:
            return float(self.rho)
        if self.params.rho == AUTO:
            raise ValueError("controller.rho is 'auto': pass the law a number "
                             "(ltlplan.robustness.rho)")
        return float(self.params.rho)

    @property
    def rho_keep(self) -> float:
        """The margin of the barriers never given up (physical radii, line clearances)."""
        return self.rho_safe if self.rho_hard is None else float(self.rho_hard)

    @property
    def carrot(self) -> float:
        """The follower's look-ahead distance along the path: a turn radius at cruise speed
        plus the barriers' look-ahead, and at least twice the latter."""
        veh = self.vehicle
        return max(veh.v_cruise / veh.omega_max + veh.lookahead, 2.0 * veh.lookahead)

    @property
    def mu_max(self) -> float:
        """The look-ahead point's top speed under the input bounds."""
        return float(np.hypot(self.vehicle.v_max, self.vehicle.lookahead * self.vehicle.omega_max))

    @property
    def activation(self) -> float:
        """The barrier value below which the CBF constraint can bind:
        (mu_max + max(rho, rho_hard)) / alpha."""
        return (self.mu_max + max(self.rho_safe, self.rho_keep)) / self.params.alpha

    @cached_property
    def geometry(self) -> ObstacleArrays:
        """The obstacles as the kernels take them (safety barriers at ``radii``)."""
        geo = obstacle_arrays(tuple(self.obstacles))
        if self.radii is None:
            return geo
        return geo._replace(safety=np.maximum(np.asarray(self.radii, dtype=float), geo.hard))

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
            alpha=float(p.alpha), rho=self.rho_safe, rho_hard=self.rho_keep,
            k_attr=float(p.k_attr), eta=float(p.eta), influence=float(p.influence),
            k1=float(p.k1), k2=float(p.k2), activation=float(self.activation), qp_tol=QP_TOL,
            mode=mode_code(self.mode), smooth=p.blend == "smooth", external=not backend.in_loop,
            a_max=float(veh.a_max), carrot=float(self.carrot), turn_share=TURN_SHARE,
            k_turn=2.0 * float(veh.omega_max))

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
        return self._answered(law_batch, count, states, target, perturb)

    def filtered(self, states: np.ndarray, v: np.ndarray, omega: np.ndarray) -> Inputs:
        """Return the inputs the safety filter makes of the nominal inputs (v, omega) (B,)
        at states (B, 3): what the closed loop does with the path follower's input."""
        states = np.ascontiguousarray(states, dtype=float).reshape(-1, 3)
        count = len(states)
        nominal = np.ascontiguousarray(np.stack([np.broadcast_to(v, count),
                                                 np.broadcast_to(omega, count)], 1),
                                       dtype=float)
        return self._answered(filter_batch, count, states, nominal)

    def _answered(self, kernel, count: int, *arrays) -> Inputs:
        """Return the :class:`Inputs` of a batch ``kernel`` over ``arrays``, its QP requests
        answered by the backend until none is pending."""
        params = self.kernel_params()
        req = qp_requests(count, self.max_rows)
        out = np.empty((count, 5))
        status = np.full(count, PENDING, dtype=np.int64)
        while True:
            kernel(*arrays, params, self.geometry, req, out, status)
            pending = np.flatnonzero(status == PENDING)
            if not pending.size:
                break
            answer_qp_requests(self, pending, req)
        return Inputs(v=out[:, 0].copy(), omega=out[:, 1].copy(), lam=out[:, 2].copy(),
                      relaxed=out[:, 3] != 0, fallback=out[:, 4] != 0)


def _turn_angles(xy: np.ndarray) -> np.ndarray:
    """Return the heading change (radians, in [0, pi]) at every vertex (0 at the ends)."""
    d = np.diff(xy, axis=0)
    phi = np.zeros(len(xy))
    if len(d) > 1:
        a, b = d[:-1], d[1:]
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        phi[1:-1] = np.abs(np.arctan2(cross, (a * b).sum(axis=1)))
    return phi


def path_arrays(points: np.ndarray, vehicle: Vehicle, carrot: float, lap: float = -1.0,
                stop_at: tuple[int, ...] = ()) -> PathArrays:
    """Return the path ``points`` (N, 2; no two consecutive equal) as the follower takes it,
    with its speed profile for ``vehicle`` and the follower's ``carrot``.

    The profile is v_cruise, lowered at each corner (over the carrot's length before it,
    where pure pursuit turns) to the speed at which the corner's curvature, 2 sin(phi/2)
    over the shortest of its legs and the carrot, takes ``TURN_SHARE`` of omega_max; to
    ``CREEP`` at corners sharper than ``STOP_ANGLE`` and at the end; then braked toward each
    of these at ``BRAKE_SHARE`` a_max. ``lap`` is the arc length that opens the last lap;
    the vertices ``stop_at`` are stops whatever their angle (corners not to be cut).

    >>> from ltlplan.workspace import Vehicle
    >>> p = path_arrays(np.array([[0.0, 0.0], [4.0, 0.0], [4.0, -4.0]]), Vehicle(), 0.8)
    >>> p.length, p.stops.tolist(), round(float(p.prof.max()), 3)
    (8.0, [8.0], 0.8)
    """
    xy = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
    if len(xy) == 1:
        xy = np.vstack([xy, xy])
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(s[-1])
    phi = _turn_angles(xy)
    n = max(2, math.ceil(length / PROFILE_STEP) + 1)
    grid = np.linspace(0.0, length, n)
    step = length / (n - 1) if length > 0 else 1.0
    cap = np.full(n, float(vehicle.v_cruise))
    stop = phi > STOP_ANGLE
    stop[[k for k in stop_at if 0 < k < len(xy) - 1]] = True
    for j in np.flatnonzero(phi > 1e-9):
        if stop[j]:
            speed, reach = 0.0, 0.0
        else:
            legs = min(carrot, seg[j - 1], seg[j])
            kappa = 2.0 * math.sin(phi[j] / 2.0) / legs
            speed, reach = TURN_SHARE * vehicle.omega_max / kappa, carrot
        # from the last sample at or before the window's start to the first after the corner,
        # so that the interpolated profile is capped over the whole window
        lo = max(int(np.searchsorted(grid, s[j] - reach, side="right")) - 1, 0)
        hi = np.searchsorted(grid, s[j], side="right")
        cap[lo:hi + 1] = np.minimum(cap[lo:hi + 1], speed)
    cap[-1] = 0.0
    brake = 2.0 * BRAKE_SHARE * vehicle.a_max
    # v(s)^2 = min over s' >= s of cap(s')^2 + 2 a (s' - s): a reverse running minimum
    v2 = np.minimum.accumulate((cap**2 + brake * grid)[::-1])[::-1] - brake * grid
    prof = np.maximum(np.sqrt(np.maximum(v2, 0.0)), CREEP)
    stops = np.append(s[stop], length)
    return PathArrays(xy, s, prof, float(step), stops, length, float(lap))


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

"""Building a flight: the path the closed loop tracks, the control laws and legs it flies
(:class:`FlightSetup`, for the plan and for every replan), and the lockstep rollouts
(:func:`fly`). The verdicts on them are :mod:`ltlplan.sim.verdict`'s."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
import shapely

from ltlplan import robustness
from ltlplan.control.controller import ControlLaw, answer_qp_requests, barriers, path_arrays
from ltlplan.control.modes import HOLD, NOMINAL, RELAXED
from ltlplan.control.records import PENDING, PathArrays
from ltlplan.exceptions import InputError
from ltlplan.paths.follow import TrackedPath, tracked_path, tracked_path_3d
from ltlplan.planning import FEASIBLE, INFEASIBLE, PARTIAL, POSSIBLY_FEASIBLE, PlanResult
from ltlplan.planning.replan import Replan
from ltlplan.planning.resources import available_bytes
from ltlplan.sim.dynamics import NoiseStream
from ltlplan.sim.records import EV_NONE, Loop, Noise, loop_records
from ltlplan.sim.rollout import EVENT, RolloutPool, fill_finished
from ltlplan.workspace import Workspace

__all__ = [
    "BLOCK", "MODE_BY_CLASS", "RECORD_BYTES", "TUBE_SLACK", "EventHandler", "FlightPlan",
    "FlightSetup", "Leg", "Pinch", "Rollouts", "Rollouts3D", "adopt", "check_flight_memory",
    "check_sensor_range", "check_start", "flight_path", "flight_plan", "flight_setup", "fly",
    "pinch", "relaxed_radii", "stale_key_warnings",
]

#: Steps per block of the loop when the noise stream does not set it.
BLOCK = 512

MODE_BY_CLASS = {FEASIBLE: NOMINAL, PARTIAL: NOMINAL, POSSIBLY_FEASIBLE: RELAXED,
                 INFEASIBLE: HOLD}


@dataclass(frozen=True)
class FlightPlan:
    """What the closed loop flies: the path's vertices (``targets``), the goals along it, the
    vertex that opens the last lap, and the :class:`~ltlplan.paths.follow.TrackedPath`
    itself (None: the polyline from the start through ``targets``)."""

    targets: np.ndarray  # (T, 2)
    goals: tuple[frozenset[str], ...]  # region APs gained along the path, in order
    last_lap_start: int | None  # index of the vertex that opens the last lap
    path: TrackedPath | None = None


def flight_plan(ws: Workspace, result: PlanResult | Replan, laps: int = 1) -> FlightPlan:
    """Return what the closed loop flies for a plan or a replan: the tracked path (the
    prefix, then the suffix ``laps`` times when it is a recurrent loop, closed back to its
    first point; see :func:`ltlplan.paths.follow.tracked_path`) and the goals along it: the
    regions its exact word gains, in order (over the prefix and ``laps`` laps)."""
    if is_3d(ws):
        path = tracked_path_3d(ws, None if result.classification == INFEASIBLE else result,
                               laps)
        lap = None if path.lap_start is None else int(np.searchsorted(path.s, path.lap_start))
        return FlightPlan(path.points, path.goals, lap, path=path)
    if result.classification == INFEASIBLE or not result.waypoints:
        path = tracked_path(ws, None, laps)
        return FlightPlan(path.points, (), None, path=path)
    path = tracked_path(ws, result, laps)
    lap = None
    if path.lap_start is not None:
        lap = int(np.searchsorted(path.s, path.lap_start))
    return FlightPlan(path.points, path.goals, lap, path=path)


@dataclass(frozen=True)
class Rollouts:
    """The raw outcome of lockstep rollouts: per-step arrays (steps, B, ...) and counters.

    Rows past a rollout's own end (``alive`` False) repeat its final state, segment and arc
    length, with zero v, omega, lambda and cross-track and the law's mode.
    """

    t: np.ndarray
    states: np.ndarray  # (S, B, 3): the state at the start of each step
    v: np.ndarray
    omega: np.ndarray
    lam: np.ndarray
    mode: np.ndarray  # (S, B) mode codes: indices into MODE_NAMES
    alive: np.ndarray  # (S, B): the rollout was still running at that step
    target: np.ndarray  # (S, B): index of the path segment the body is projected on
    steps: np.ndarray  # (B,) steps run
    time_to_goal: np.ndarray  # (B,) NaN where the path's end was never reached
    lap_step: np.ndarray  # (B,) step that opened the last lap, -1 if none
    stalls: np.ndarray
    relaxed_steps: np.ndarray
    fallback_steps: np.ndarray
    s: np.ndarray | None = None  # (S, B): arc length of the body's projection on the path
    cross_track: np.ndarray | None = None  # (S, B): signed distance to the path (left > 0)
    stuck_step: np.ndarray | None = None  # (B,) step at which the run stuck, -1 if not
    sensed_step: np.ndarray | None = None  # (B, K) step an obstacle was sensed, -1: never


@dataclass(frozen=True)
class Rollouts3D(Rollouts):
    """:class:`Rollouts` of a site with heights: the plan-view state in ``states``, the
    altitude and the climb rate flown beside it (a 2-D site's rollouts are plain
    :class:`Rollouts`, field for field as before)."""

    z: np.ndarray | None = None  # (S, B)
    v_z: np.ndarray | None = None  # (S, B)

    def points3(self, k: int) -> np.ndarray:
        """The body positions (n, 3) = (x, y, z) of rollout ``k`` over its steps."""
        n = int(self.steps[k])
        return np.c_[self.states[:n, k, :2], self.z[:n, k]]


def flight_path(ws: Workspace, law: ControlLaw, fp: FlightPlan) -> PathArrays:
    """Return the :class:`~ltlplan.control.records.PathArrays` the loop tracks for ``fp``."""
    stops: tuple[int, ...] = ()
    if fp.path is not None:
        points, lap, stops = fp.path.points, fp.path.lap_start, fp.path.stops
    else:
        points = np.vstack([np.asarray(ws.start[:2], dtype=float)[None],
                            np.asarray(fp.targets, dtype=float).reshape(-1, 2)])
        keep = np.r_[True, np.any(np.diff(points, axis=0) != 0, axis=1)]
        points, lap = points[keep], None
    return path_arrays(points, law.vehicle, law.carrot, -1.0 if lap is None else lap, stops)


@dataclass(frozen=True)
class Leg:
    """What a group of rollouts flies: a law, a path and, for a hold, its point."""

    law: ControlLaw
    path: PathArrays
    hold: tuple[float, float] | None = None


class EventHandler(Protocol):
    """What :func:`fly` hands a rollout's event to (a sensing, a stuck run, a moving
    target): it returns the :class:`Leg` rollout ``k`` flies on from there, or None to go
    on as it was."""

    def __call__(self, k: int, loop: Loop) -> Leg | None:
        """Handle rollout ``k``'s event on ``loop``."""
        ...


def adopt(loop: Loop, k: int, path: PathArrays) -> None:
    """Start rollout ``k`` on ``path`` from where it is: the recorded arc length goes on
    from its projection on the old path plus the step from there to the body (the new path
    starts at the body), and progress is judged from now on."""
    from ltlplan.control.law import path_point

    st, old = loop.state, loop.path
    px, py = path_point(old.xy, old.s, int(st.seg[k]), float(st.sp[k]))
    st.base[k] += st.sp[k] + math.hypot(st.x[k, 0] - px, st.x[k, 1] - py)
    st.seg[k] = st.stop[k] = st.since[k] = st.perturb_left[k] = 0
    st.sp[k] = 0.0
    st.reached[k] = st.lap[k] = -1
    st.adopted[k] = st.steps[k]


def _leg_loop(loop: Loop, leg: Leg) -> Loop:
    params = loop.params
    if leg.hold is not None:
        params = params._replace(hold_x=float(leg.hold[0]), hold_y=float(leg.hold[1]))
    return loop._replace(params=params, law=leg.law.kernel_params(),
                         obstacles=leg.law.geometry, path=leg.path)


def _fly_block(pool: RolloutPool, legs: list[Leg], leg_of: np.ndarray, ids: np.ndarray,
               end: int, base: int, loop: Loop, on_event: EventHandler | None) -> None:
    """Fly the rollouts ``ids`` up to step ``end``, each on its leg: QP requests answered,
    events handed to ``on_event(k, loop)`` (a new :class:`Leg` to adopt, or None)."""
    while ids.size:
        again = []
        for g in np.unique(leg_of[ids]):
            sel = ids[leg_of[ids] == g]
            leg_loop = _leg_loop(loop, legs[g])
            status = pool.run(sel, end, base, leg_loop)
            pending = sel[status == PENDING]
            if pending.size:
                answer_qp_requests(legs[g].law, pending, loop.qp)
            for k in sel[status == EVENT].tolist():
                new = on_event(k, leg_loop) if on_event is not None else None
                loop.state.event[k] = EV_NONE
                if new is not None:
                    adopt(leg_loop, k, new.path)
                    legs.append(new)
                    leg_of[k] = len(legs) - 1
            again.append(sel[status != 0])
        ids = np.concatenate(again) if again else ids[:0]


def fly(ws: Workspace, law: ControlLaw, fp: FlightPlan, runs: int = 1, seed: int = 0,
        noise_scale: float = 1.0, progress=None, pool: RolloutPool | None = None,
        known: int | None = None, on_event: EventHandler | None = None, moving: bool = False,
        resume_at: float = math.inf, extra_time: float = 0.0) -> Rollouts:
    """Return ``runs`` rollouts of the closed loop along ``fp``, stepped in lockstep.

    Each rollout follows the path and ends ``hold_time`` after its body reaches the path's
    end, where it made no progress along the path for ``stuck_time``, or at ``t_max``
    (``auto``: three times the path's time at cruise speed, plus 30 s). ``progress`` (if
    given) is called with the number of steps done.

    The steps run in compiled code (:func:`ltlplan.sim.rollout.fly_rollout`), rollout by
    rollout within blocks of the noise stream's block length, on the threads of ``pool``
    (by default one of its own, closed on return); the rollouts are independent, so the
    outcome is that of lockstep stepping whatever the threads. QPs for a backend outside the
    loop are answered here and the step is redone.

    Only the first ``known`` obstacles of ``law`` (default: all) are on the map; the others
    are sensed in flight, and each sensing (or a stuck run that has sensed one) is handed
    to ``on_event(k, loop)``, which returns the :class:`Leg` rollout ``k`` flies on from
    there, or None to go on as it was. ``moving``: the site has a moving target, whose
    arrival window (set by ``on_event``) each rollout stops for from its first step.
    ``resume_at``: ``fp`` leads to a refuge, where each rollout waits until then and stops
    for ``on_event`` (:mod:`ltlplan.sim.course`); ``extra_time`` (s) lengthens the
    flight for what is flown after it.
    """
    if pool is None:
        with RolloutPool() as own:
            return fly(ws, law, fp, runs, seed, noise_scale, progress, own, known, on_event,
                       moving, resume_at, extra_time)
    if is_3d(ws):
        from ltlplan.sim.fly3d import fly_plan_3d

        return fly_plan_3d(ws, law, fp.path.points, fp.path.lap_start, runs, seed, noise_scale,
                           extra_time)
    path = flight_path(ws, law, fp)
    t_max = robustness.horizon(ws, path.length) + extra_time
    sigma = np.asarray(ws.noise.sigma, dtype=float) * noise_scale
    loop = loop_records(ws, law, path, runs, sigma, t_max, known, moving)
    if math.isfinite(resume_at):
        loop.state.resume_at[:] = resume_at
        loop.state.goal_wait[:] = math.inf  # the run does not end at the refuge
    legs = [Leg(law, path)]
    leg_of = np.zeros(runs, dtype=np.int64)
    stream = NoiseStream(seed, runs) if loop.params.noisy else None
    max_steps = loop.rec.x.shape[1]
    # noise-free and unobserved, the flight needs no blocks: one call flies it all
    block = stream.block if stream is not None else BLOCK if progress is not None else max_steps
    st = loop.state
    base = 0
    while base < max_steps:
        ids = np.flatnonzero(~st.done)
        if not ids.size:
            break
        end = min(base + block, max_steps)
        if stream is not None:
            row = loop.noise.row
            row[ids] = np.arange(len(ids))
            loop = loop._replace(noise=Noise(stream.draw_block(ids), row))
        _fly_block(pool, legs, leg_of, ids, end, base, loop, on_event)
        base = end
        if progress is not None:
            progress(int(st.steps.max()))
    modes = np.array([legs[g].law.kernel_params().mode for g in leg_of], dtype=np.int64)
    return _rollouts(loop, ws.controller.dt, modes)


def _rollouts(loop: Loop, dt: float, modes: np.ndarray) -> Rollouts:
    """The :class:`Rollouts` view of a finished loop's recording (``modes`` each rollout's
    final law mode)."""
    st = loop.state
    used = int(st.steps.max()) if len(st.steps) else 0
    fill_finished(st.steps, used, modes, st.x, st.seg, st.sp, loop.rec, st.base)
    rec = loop.rec
    r_x, r_v, r_w, r_lam, r_mode, r_alive, r_target, r_s, r_cross = (
        a[:, :used].swapaxes(0, 1) for a in rec)
    return Rollouts(
        t=np.arange(used) * dt, states=r_x, v=r_v, omega=r_w,
        lam=r_lam, mode=r_mode, alive=r_alive, target=r_target, steps=st.steps,
        time_to_goal=np.where(st.reached >= 0, st.reached * dt, np.nan), lap_step=st.lap,
        stalls=st.stalls, relaxed_steps=st.relaxed, fallback_steps=st.fallbacks,
        s=r_s, cross_track=r_cross, stuck_step=st.stuck, sensed_step=st.sensed_at,
    )


def is_3d(ws: Workspace) -> bool:
    """True on a site with heights (it flies the 3-D loop, :mod:`ltlplan.sim.fly3d`)."""
    return bool(getattr(ws, "is_3d", False))


def check_start(ws: Workspace, mode: str) -> None:
    """Raise InputError when the look-ahead point starts inside a barrier in force."""
    if is_3d(ws):
        return _check_start_3d(ws, mode)
    x, y, theta = ws.start
    l = ws.vehicle.lookahead
    q = np.array([[x + l * math.cos(theta), y + l * math.sin(theta)]])
    bars = barriers(ws.obstacles, q, l)
    h = bars.h_hard if mode == RELAXED else bars.h_safe
    for k, ob in enumerate(ws.obstacles):
        if h[0, k] < 0:
            raise InputError(
                f"{ws.path}: start: at heading {theta:g} rad the look-ahead point is "
                f"{-h[0, k]:.3g} m inside the barrier of '{ob.name}' (safety radius plus "
                f"lookahead {l:g}); move the start or turn it away"
            )


def _check_start_3d(ws: Workspace, mode: str) -> None:
    """:func:`check_start` on a 3-D site, with the solids' 3-D barriers at the 3-D
    look-ahead point; InputError too for what only 2-D flights know (obstacles unknown to
    the plan, moving targets)."""
    from ltlplan.control.law3d import barriers3
    from ltlplan.geometry.solids import solids_of

    if ws.unknown or any(getattr(r, "moving", False) for r in ws.regions):
        key = "obstacles (known: false)" if ws.unknown else "regions (moving)"
        raise InputError(f"{ws.path}: {key}: a site with heights flies without sensing or "
                         "moving targets (these are 2-D only)")
    x, y, theta = ws.start
    z = float(ws.start3[2])
    l = ws.vehicle.lookahead
    solids = [s for s in solids_of(ws) if s.kind != "region"]
    q = np.array([[x + l * math.cos(theta), y + l * math.sin(theta), z]])
    bars = barriers3(solids, q, l)
    h = bars.h_hard if mode == RELAXED else bars.h_safe
    for k, solid in enumerate(solids):
        if h[0, k] < 0:
            raise InputError(
                f"{ws.path}: start: at heading {theta:g} rad and z {z:g} m the look-ahead "
                f"point is {-h[0, k]:.3g} m inside the barrier of '{solid.name}' (its radius "
                f"plus lookahead {l:g}); move the start or turn it away")


#: Bytes recorded per rollout and step (state, inputs, blend, mode, flags, segment, arc
#: length, cross-track) plus the verdicts' share; an upper bound, checked before anything is
#: allocated.
RECORD_BYTES = 80

#: Metres a relaxed flight's shifted barrier keeps beyond the inflation at the plan's deepest
#: entry: with none, the robust barrier there is exactly at its equilibrium rho / alpha, which
#: the loop only approaches (asymptotically), and the flight would stop short of the pinch.
TUBE_SLACK = 0.1

#: Keys of ``controller`` that the path follower made moot, and when they still apply.
_STALE_KEYS = {"waypoint_tolerance": (), "k_attr": (HOLD,), "eta": (HOLD,),
               "influence": (HOLD,)}


def stale_key_warnings(ws: Workspace, mode: str) -> list[str]:
    """Return a warning per ``controller`` key the workspace sets that does not apply to a
    flight in ``mode`` (the potential field's keys steer only the hold of an infeasible
    site)."""
    given = getattr(ws, "given", frozenset())
    return [f"{ws.path}: controller.{key} no longer applies: the flight follows the path"
            for key, modes in _STALE_KEYS.items()
            if f"controller.{key}" in given and mode not in modes]


def relaxed_radii(ws: Workspace, path: TrackedPath, noise_scale: float = 1.0
                  ) -> tuple[float, ...]:
    """Return the radius each safety barrier keeps on a relaxed flight along ``path``: the
    safety radius, less what keeps the tube the loop needs around the path (the planner's
    inflation and ``TUBE_SLACK``) clear of it wherever the path comes within that tube of
    the margin (entering it or not: a full safety barrier a tube from the path pushes the
    flight into the hard barrier across a gap), never below the radius that is never given
    up."""
    pts = np.asarray(path.points, dtype=float).reshape(-1, 2)
    line = shapely.linestrings(pts) if len(pts) > 1 else shapely.points(pts[0])
    tube = robustness.inflation(ws, noise_scale) + TUBE_SLACK
    out = []
    for ob in ws.obstacles:
        near = float(shapely.distance(line, ob.geometry)) - tube
        out.append(max(min(ob.safety_radius, near), ob.keep_out(relaxed=True)))
    return tuple(out)


#: Normals of two barriers this opposed (cosine) face each other across a gap.
FACING = -0.5
#: Metres of room short of the margins' sum that count as a pinch (not rounding).
PINCH_TOL = 1e-3


@dataclass(frozen=True)
class Pinch:
    """Where a flight will stall: at ``point`` on its path, the barriers of ``names`` face
    each other with ``room`` metres between them (the sum of their values there) where their
    robust margins hold them ``need`` metres apart (the sum of rho / alpha)."""

    point: tuple[float, float]
    names: tuple[str, str]
    room: float
    need: float
    relaxed: bool = False

    def describe(self) -> str:
        """The pinch in a sentence."""
        a, b = self.names
        return (f"the {'relaxed' if self.relaxed else 'nominal'} flight will stall at "
                f"({self.point[0]:.3g}, {self.point[1]:.3g}) between {a} and {b}: "
                f"{self.room:.3g} m between their barriers where the robust barriers hold "
                f"{self.need:.3g} m (rho / alpha each); the closed loop cannot pass there")


def pinch(law: ControlLaw, points, known: int | None = None, step: float = 0.05
          ) -> Pinch | None:
    """Return the first place along the polyline ``points`` (sampled every ``step`` metres)
    where two facing barriers of ``law`` leave less room between them than their robust
    margins hold (a gap the loop stalls in: each barrier's equilibrium is rho / alpha above
    zero); None when there is none. The barriers are those the mode holds hard: in the
    relaxed mode physical radii (rho_hard), else safety radii (rho); line clearances with
    rho_hard in both. Only the first ``known`` obstacles (default: all) are on the map.

    >>> from ltlplan.geometry import Obstacle
    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 2}})
    >>> gate = (Obstacle("a", ((2.0, 1.0),), 0.5, 0.5), Obstacle("b", ((2.0, 3.0),), 0.5, 0.5))
    >>> law = ControlLaw(gate, ws.vehicle, ws.controller, rho=0.4, rho_hard=0.4)
    >>> pinch(law, [(0, 2), (4, 2)]).names, pinch(law, [(0, 2), (4, 2)]).need
    (('a', 'b'), 0.8)
    """
    from ltlplan.sim.course import samples

    if np.asarray(points).ndim == 2 and np.asarray(points).shape[1] == 3:
        return None  # a 3-D path: its barriers are the solids' (see pinch_3d)
    pts, _ = samples(points, step)
    relaxed = law.mode == RELAXED
    look, alpha = law.vehicle.lookahead, law.params.alpha
    obs = [ob for ob in law.obstacles[:known] if not getattr(ob, "moving", False)]
    h, normals, margin = [], [], []
    for ob in obs:
        d, n = ob.distance_and_normal(pts)
        h.append(d - (ob.keep_out(relaxed) + look))
        normals.append(n)
        margin.append((law.rho_keep if (relaxed or not ob.relaxable) else law.rho_safe) / alpha)
    for i in range(len(obs)):
        for j in range(i + 1, len(obs)):
            need = margin[i] + margin[j]
            facing = np.einsum("ij,ij->i", normals[i], normals[j]) < FACING
            bad = np.flatnonzero(facing & (h[i] + h[j] < need - PINCH_TOL))
            if bad.size:
                at = int(bad[np.argmin((h[i] + h[j])[bad])])
                return Pinch((float(pts[at, 0]), float(pts[at, 1])), (obs[i].name, obs[j].name),
                             float(h[i][at] + h[j][at]), float(need), relaxed)
    return None


def check_sensor_range(ws: Workspace, noise_scale: float = 1.0) -> None:
    """Raise InputError when ``vehicle.sensor_range`` is too short to stop in time for an
    obstacle unknown to the plan: below its safety margin (safety radius less physical
    radius) plus the planning inflation plus v_max dt."""
    need = robustness.inflation(ws, noise_scale) + ws.vehicle.v_max * ws.controller.dt
    for ob in ws.unknown:
        least = ob.safety_radius - ob.radius + need
        if ws.vehicle.sensor_range < least:
            raise InputError(
                f"{ws.path}: vehicle.sensor_range: {ws.vehicle.sensor_range:g} m is too short "
                f"to stop for '{ob.name}' (known: false): it needs at least {least:.3g} m "
                "(its safety margin, the inflation and one step at v_max); raise it")


def check_flight_memory(ws: Workspace, runs: int, max_memory: int | None = None) -> None:
    """Raise InputError, naming --runs and how many runs fit, when recording ``runs``
    rollouts of up to ``t_max / dt`` steps needs more memory than there is."""
    steps = math.ceil(ws.controller.t_max / ws.controller.dt) + 1
    need = runs * steps * RECORD_BYTES
    budget = available_bytes() if max_memory is None else max_memory
    if need <= budget:
        return
    fit = budget // (steps * RECORD_BYTES)
    raise InputError(
        f"--runs: {runs} rollouts of up to {steps} steps need about {need / 2**30:.3g} GiB to "
        f"record, more than the {budget / 2**30:.3g} GiB available; at most {fit} fit "
        f"(or shorten {ws.path}: controller.t_max, or set --max-memory)")


@dataclass(frozen=True)
class FlightSetup:
    """What a simulation flies with, for its plan and for every replan in flight.

    ``ws`` is the map the plan was made on, resolved for the plan's path (its ``t_max``);
    ``given`` the workspace as given (the barriers' margins are its noise's); ``truth`` the
    world as it is (the map's obstacles first, then those the plan did not know) and
    ``truth_given`` the same as given. The plan's flight plan is ``first``, flown in
    ``mode`` with the ``qp`` backend; every flight plan flies its cycle ``laps`` times.
    """

    ws: Workspace
    given: Workspace
    truth: Workspace
    truth_given: Workspace
    first: FlightPlan
    mode: str
    qp: str
    noise_scale: float
    laps: int

    @property
    def known(self) -> int:
        """The number of obstacles on the map (the first of ``truth``'s)."""
        return len(self.ws.obstacles)

    @property
    def moving(self) -> bool:
        """True when the site has a moving target."""
        return any(r.moving for r in self.ws.regions)

    def law(self, mode: str, flight: FlightPlan | None = None) -> ControlLaw:
        """Return the control law of ``mode`` over every obstacle there is; a relaxed one
        keeps, per safety barrier, the radius :func:`relaxed_radii` gives along ``flight``."""
        held = robustness.margins(self.given, self.noise_scale)  # the planner's, too
        return ControlLaw(self.truth.obstacles, self.ws.vehicle, self.ws.controller, mode=mode,
                          backend=self.qp, rho=held.rho, rho_hard=held.rho_hard,
                          radii=relaxed_radii(self.truth_given, flight.path, self.noise_scale)
                          if mode == RELAXED and flight is not None and not is_3d(self.ws)
                          else None)

    def flight(self, ws: Workspace, result: PlanResult | Replan) -> FlightPlan:
        """Return the flight plan of a (re)plan on ``ws`` (:func:`flight_plan`)."""
        return flight_plan(ws, result, self.laps)

    def leg(self, law: ControlLaw, flight: FlightPlan | None,
            hold: tuple[float, float] | None = None) -> Leg:
        """Return the :class:`Leg` flying ``flight`` (None: the plan's) under ``law``."""
        return Leg(law, flight_path(self.ws, law, flight or self.first), hold)


def flight_setup(given: Workspace, planned: Workspace, result: PlanResult,
                 noise_scale: float = 1.0, qp: str = "fast", laps: int = 1, runs: int = 1,
                 max_memory: int | None = None) -> FlightSetup:
    """Return the :class:`FlightSetup` of a plan ``result`` made on ``planned`` (``given``
    resolved for ``noise_scale``); InputError when the look-ahead point starts inside a
    barrier, the rollouts cannot be recorded in memory, or the sensor range is too short."""
    mode = MODE_BY_CLASS[result.classification]
    check_start(planned, mode)
    fp = flight_plan(planned, result, laps)
    ws = robustness.resolved(given, noise_scale, fp.path.length)
    check_flight_memory(ws, runs, max_memory)
    check_sensor_range(ws, noise_scale)
    truth = replace(ws, obstacles=ws.obstacles + ws.unknown, unknown=())
    truth_given = replace(given, obstacles=truth.obstacles, unknown=())
    return FlightSetup(ws, given, truth, truth_given, fp, mode, qp, noise_scale, laps)

"""Flying a plan: the tracked path from the waypoints, the lockstep closed loop, and its
verdicts."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ltlplan import robustness
from ltlplan.control.controller import ControlLaw, answer_qp_requests, barriers, path_arrays
from ltlplan.control.modes import HOLD, NOMINAL, RELAXED
from ltlplan.control.qp import backend_names
from ltlplan.control.records import PENDING
from ltlplan.exceptions import InputError
from ltlplan.paths.follow import TrackedPath, margin_depths, tracked_path
from ltlplan.planning import FEASIBLE, INFEASIBLE, PARTIAL, POSSIBLY_FEASIBLE, PlanResult, plan
from ltlplan.planning.replan import replan_site
from ltlplan.planning.resources import available_bytes
from ltlplan.sim.dynamics import NoiseStream
from ltlplan.sim.inflight import FlightLog, InFlight, labels_in_time
from ltlplan.sim.outcomes import OUTCOMES, SUCCESS, run_outcome
from ltlplan.sim.records import EV_NONE, Loop, Noise, loop_records
from ltlplan.sim.rollout import EVENT, RolloutPool, fill_finished
from ltlplan.sim.trace import goals_in_order, satisfies
from ltlplan.workspace import AUTO, Workspace, as_workspace

__all__ = [
    "MODE_BY_CLASS",
    "SIM_SCHEMA",
    "FlightPlan",
    "Rollouts",
    "RunMetrics",
    "SimResult",
    "check_start",
    "clearances",
    "flight_plan",
    "fly",
    "judge",
    "simulate",
]

#: Steps per block of the loop when the noise stream does not set it.
BLOCK = 512

#: The version of the ``simulate --json`` layout (see ``PLAN_SCHEMA`` in planning.result).
SIM_SCHEMA = "ltlplan.simulate/1"

MODE_BY_CLASS = {FEASIBLE: NOMINAL, PARTIAL: NOMINAL, POSSIBLY_FEASIBLE: RELAXED,
                 INFEASIBLE: HOLD}


@dataclass(frozen=True)
class FlightPlan:
    """What the closed loop flies: the path's vertices (``targets``), the goals along it, the
    vertex that opens the last lap, and the :class:`~ltlplan.paths.follow.TrackedPath`
    itself (None: the polyline from the start through ``targets``)."""

    targets: np.ndarray  # (T, 2)
    goals: tuple[frozenset[str], ...]  # region APs gained along the plan, in order
    last_lap_start: int | None  # index of the vertex that opens the last lap
    path: TrackedPath | None = None


def _goals(ws: Workspace, waypoints) -> list[frozenset[str]]:
    """The regions gained along the waypoints, in order."""
    names = {r.name for r in ws.regions}
    goals = []
    previous: set[str] | None = None
    for w in waypoints:
        here = set(w.labels) & names
        gained = frozenset(here - previous) if previous is not None else frozenset()
        if gained:
            goals.append(gained)
        previous = here
    return goals


def flight_plan(ws: Workspace, result: PlanResult, laps: int = 1) -> FlightPlan:
    """Return what the closed loop flies for a plan: the tracked path (the prefix, then the
    suffix ``laps`` times when it is a recurrent loop, closed back to its first point; see
    :func:`ltlplan.paths.follow.tracked_path`) and the goals along it: the regions the
    plan's labels gain, in order (over the prefix and ``laps`` laps)."""
    if result.classification == INFEASIBLE or not result.waypoints:
        path = tracked_path(ws, None, laps)
        return FlightPlan(path.points, (), None, path=path)
    path = tracked_path(ws, result, laps)
    prefix = [w for w in result.waypoints if w.phase == "prefix"]
    suffix = [w for w in result.waypoints if w.phase == "suffix"]
    recurrent = len({(w.x, w.y) for w in suffix}) > 1
    sequence = prefix + (suffix * laps + suffix[:1] if recurrent else suffix)
    lap = None
    if path.lap_start is not None:
        lap = int(np.searchsorted(path.s, path.lap_start))
    return FlightPlan(path.points, tuple(_goals(ws, sequence)), lap, path=path)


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


def flight_path(ws: Workspace, law: ControlLaw, fp: FlightPlan):
    """Return the :class:`~ltlplan.control.records.PathArrays` the loop tracks for ``fp``."""
    if fp.path is not None:
        points, lap = fp.path.points, fp.path.lap_start
    else:
        points = np.vstack([np.asarray(ws.start[:2], dtype=float)[None],
                            np.asarray(fp.targets, dtype=float).reshape(-1, 2)])
        keep = np.r_[True, np.any(np.diff(points, axis=0) != 0, axis=1)]
        points, lap = points[keep], None
    return path_arrays(points, law.vehicle, law.carrot, -1.0 if lap is None else lap)


@dataclass(frozen=True)
class Leg:
    """What a group of rollouts flies: a law, a path and, for a hold, its point."""

    law: ControlLaw
    path: object  # PathArrays
    hold: tuple[float, float] | None = None


def adopt(loop: Loop, k: int, path) -> None:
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


def _fly_block(pool: RolloutPool, legs: list, leg_of: np.ndarray, ids: np.ndarray, end: int,
               base: int, loop: Loop, on_event) -> None:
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
        known: int | None = None, on_event=None, moving: bool = False) -> Rollouts:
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
    """
    if pool is None:
        with RolloutPool() as own:
            return fly(ws, law, fp, runs, seed, noise_scale, progress, own, known, on_event,
                       moving)
    path = flight_path(ws, law, fp)
    t_max = robustness.horizon(ws, path.length)
    sigma = np.asarray(ws.noise.sigma, dtype=float) * noise_scale
    loop = loop_records(ws, law, path, runs, sigma, t_max, known, moving)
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


@dataclass(frozen=True)
class RunMetrics:
    """The verdicts of one rollout."""

    reached: bool
    spec_satisfied: bool
    spec_satisfied_safe: bool | None
    min_clearance: float
    min_physical_clearance: float
    steps: int
    duration: float
    time_to_goal: float | None
    stalls: int
    relaxed_steps: int
    fallback_steps: int
    #: why the flight ended as it did: one of :data:`ltlplan.sim.outcomes.OUTCOMES`
    outcome: str = SUCCESS
    outcome_detail: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """The one rule of a successful flight: its outcome is ``success`` (safe, within the
        formula, not stuck, finished in time, every goal entered, the formula satisfied)."""
        return self.outcome == SUCCESS


def clearances(ws: Workspace, xy: np.ndarray, t: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Return, per point, min over obstacles of distance minus safety radius, and minus the
    radius that is never given up (physical, or a conductor's clearance); obstacles that
    move where they are at the points' times ``t`` (n,), when given."""
    if not ws.obstacles:
        inf = np.full(len(xy), np.inf)
        return inf, inf
    d = np.stack([ob.distance_at(xy, t) if t is not None and ob.moving else ob.distance(xy)
                  for ob in ws.obstacles], 1)
    safety = np.array([ob.safety_radius for ob in ws.obstacles])
    hard = np.array([ob.keep_out(relaxed=True) for ob in ws.obstacles])
    return (d - safety).min(axis=1), (d - hard).min(axis=1)


def _stuck_step(rolls: Rollouts, k: int) -> int | None:
    """The step at which the loop ended rollout ``k`` as stuck, if it did (and records it)."""
    stuck = getattr(rolls, "stuck_step", None)
    return int(stuck[k]) if stuck is not None and stuck[k] >= 0 else None


def judge(ws: Workspace, formula, fp: FlightPlan, rolls: Rollouts, k: int, relaxed: bool,
          infeasible: bool) -> RunMetrics:
    """Return the verdicts of rollout ``k``: goals, formula, clearances."""
    n = int(rolls.steps[k])
    xy = rolls.states[:n, k, :2]
    h_safe, h_hard = clearances(ws, xy, rolls.t[:n])
    # a moving target where it is at each step's time (issue 14)
    letters = labels_in_time(ws.obstacles, ws.regions, xy, rolls.t[:n], relaxed=relaxed)
    cycle = int(rolls.lap_step[k]) if rolls.lap_step[k] >= 0 else None
    aps = ws.aps
    sat = (not infeasible) and satisfies(formula, letters, cycle, aps)
    sat_safe = None
    if relaxed:
        safe_letters = labels_in_time(ws.obstacles, ws.regions, xy, rolls.t[:n])
        sat_safe = satisfies(formula, safe_letters, cycle, aps)
    ttg = rolls.time_to_goal[k]
    s = getattr(rolls, "s", None)  # arc length along the tracked path, when the loop records it
    outcome = run_outcome(ws, formula, fp.goals, rolls.t[:n], xy,
                          None if s is None else s[:n, k], rolls.mode[:n, k],
                          t_done=float(ttg) if np.isfinite(ttg) else None, relaxed=relaxed,
                          cycle_start=cycle, letters=letters, stuck_at=_stuck_step(rolls, k))
    return RunMetrics(
        reached=(not infeasible) and bool(np.isfinite(ttg)) and goals_in_order(fp.goals, letters),
        spec_satisfied=bool(sat),
        spec_satisfied_safe=sat_safe,
        min_clearance=float(h_safe.min()) if n else math.nan,
        min_physical_clearance=float(h_hard.min()) if n else math.nan,
        steps=n,
        duration=n * ws.controller.dt,
        time_to_goal=None if not np.isfinite(ttg) else float(ttg),
        stalls=int(rolls.stalls[k]),
        relaxed_steps=int(rolls.relaxed_steps[k]),
        fallback_steps=int(rolls.fallback_steps[k]),
        outcome=outcome.name,
        outcome_detail=outcome.detail,
    )


@dataclass(frozen=True)
class SimResult:
    """The outcome of :func:`simulate`: the plan, the rollouts and their verdicts."""

    classification: str
    workspace: Workspace
    plan: PlanResult
    flight: FlightPlan
    rollouts: Rollouts
    metrics: tuple[RunMetrics, ...]
    seed: int
    warnings: tuple[str, ...] = ()
    files: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    law: ControlLaw | None = None  # the control law the rollouts flew
    #: the paths each rollout adopted (the plan's, then its replans'), and the obstacles
    #: unknown to the plan (``workspace`` has them all)
    log: FlightLog = field(default_factory=FlightLog)

    def final_classification(self, k: int = 0) -> str:
        """The class of rollout ``k`` at its end: the plan's, or its last replan's."""
        return self.log.final_classification(k, self.classification)

    @property
    def success(self) -> bool:
        """The first (or only) run's :attr:`RunMetrics.success`."""
        return self.metrics[0].success

    @property
    def success_rate(self) -> float:
        """The share of runs whose outcome is ``success``."""
        return float(np.mean([m.success for m in self.metrics]))

    @property
    def outcomes(self) -> dict[str, int]:
        """The number of runs per outcome, every outcome named, in precedence order."""
        names = [m.outcome for m in self.metrics]
        return {name: names.count(name) for name in OUTCOMES}

    def summary(self) -> dict:
        """The ``simulate --json`` object."""
        base = {"schema": SIM_SCHEMA, "classification": self.classification, "seed": self.seed,
                "warnings": list(self.warnings), **self.files, "timings": self.timings}
        if len(self.metrics) == 1:
            m = self.metrics[0]
            out = {**base, **m.__dict__, "max_margin_entry": _margin_entry([m]),
                   "final_classification": self.final_classification(0),
                   "replans": self.log.replans(0),
                   "sensed": self.sensed(0)}
            if m.spec_satisfied_safe is None:
                out.pop("spec_satisfied_safe")
            return out
        ms = self.metrics
        finals = [self.final_classification(k) for k in range(len(ms))]
        replans = [len(self.log.replans(k)) for k in range(len(ms))]
        clear = np.array([m.min_clearance for m in ms])
        ttg = np.array([m.time_to_goal for m in ms if m.time_to_goal is not None])
        return {
            **base,
            "runs": len(ms),
            "success_rate": self.success_rate,
            "outcomes": self.outcomes,
            "collision_rate": float(np.mean([m.min_physical_clearance < 0 for m in ms])),
            "safety_violation_rate": float(np.mean(clear < 0)),
            "min_clearance": {"min": float(clear.min()),
                              "p05": float(np.percentile(clear, 5)),
                              "median": float(np.median(clear))},
            "time_to_goal": {"median": float(np.median(ttg)) if len(ttg) else None,
                             "p95": float(np.percentile(ttg, 95)) if len(ttg) else None},
            "stalls": int(sum(m.stalls for m in ms)),
            "relaxed_steps": int(sum(m.relaxed_steps for m in ms)),
            "fallback_steps": int(sum(m.fallback_steps for m in ms)),
            "max_margin_entry": _margin_entry(ms),
            "final_classification": {c: finals.count(c) for c in sorted(set(finals))},
            "replans": {"total": int(sum(replans)), "max": int(max(replans)),
                        "mean": float(np.mean(replans))},
        }

    def sensed(self, k: int) -> dict[str, float]:
        """The obstacles unknown to the plan that rollout ``k`` sensed, with the time."""
        steps = self.rollouts.sensed_step
        if steps is None or not self.log.unknown:
            return {}
        names = [ob.name for ob in self.workspace.obstacles]
        dt = self.workspace.controller.dt
        return {names[j]: float(steps[k, j] * dt) for j in range(len(names))
                if steps[k, j] >= 0}


def _margin_entry(metrics) -> float | None:
    """How deep the flights entered a bare safety radius (metres, 0 when none did; None
    without a step flown): from the clearances the verdicts recomputed along them."""
    clear = [m.min_clearance for m in metrics if not math.isnan(m.min_clearance)]
    return max(0.0, -min(clear)) if clear else None


def check_start(ws: Workspace, mode: str) -> None:
    """Raise InputError when the look-ahead point starts inside a barrier in force."""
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
    safety radius, less (where the path enters that margin) the depth of the entry plus the
    tube the loop needs around the path (the planner's inflation and ``TUBE_SLACK``), never
    below the radius that is never given up."""
    depth = margin_depths(ws, path.points)
    tube = robustness.inflation(ws, noise_scale) + TUBE_SLACK
    out = []
    for ob in ws.obstacles:
        keep = ob.keep_out(relaxed=True)
        d = depth.get(ob.name, 0.0)
        out.append(max(ob.safety_radius - (d + tube), keep) if d > 0 else ob.safety_radius)
    return tuple(out)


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


def _judge_run(truth: Workspace, formula, fp: FlightPlan, rolls: Rollouts, k: int,
               log: FlightLog, classification: str) -> RunMetrics:
    """:func:`judge` of rollout ``k`` on the whole site, against its last flight plan and
    in the mode of its final class."""
    final = log.final_classification(k, classification)
    if log.adopted and log.adopted[k][-1].classification != INFEASIBLE:
        fp = log.flights[log.adopted[k][-1].path]
    mode = MODE_BY_CLASS[final]
    return judge(truth, formula, fp, rolls, k, relaxed=mode == RELAXED,
                 infeasible=mode == HOLD)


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


def simulate(
    workspace: Workspace | str | Path,
    formula: str | None = None,
    spec_file: str | Path | None = None,
    runs: int = 1,
    seed: int = 0,
    noise_scale: float = 1.0,
    qp: str = "fast",
    laps: int = 1,
    alpha: float = 1.0,
    progress=None,
    max_memory: int | None = None,
    soft: tuple[tuple[float, str], ...] = (),
) -> SimResult:
    """Plan, then fly the plan in closed loop ``runs`` times; return a :class:`SimResult`.

    Writes nothing: see :func:`ltlplan.export.simulation.write_outputs` for the files.
    ``max_memory`` bounds planning's memory as in :func:`ltlplan.planning.plan`.

    >>> r = simulate("workspaces/paper_fig1.yaml", noise_scale=0)
    >>> r.metrics[0].reached, r.metrics[0].min_clearance >= 0
    (True, True)
    """
    t0 = time.perf_counter()
    ws = as_workspace(workspace)
    if runs < 1:
        raise InputError(f"--runs: must be at least 1, got {runs}")
    if laps < 1:
        raise InputError(f"--laps: must be at least 1, got {laps}")
    if noise_scale < 0:
        raise InputError(f"--noise-scale: must be >= 0, got {noise_scale}")
    if qp not in backend_names():
        raise InputError(f"--qp: unknown backend {qp!r}; known: {', '.join(backend_names())}")
    given = ws
    ws = robustness.resolved(given, noise_scale)
    if given.controller.t_max != AUTO:
        check_flight_memory(ws, runs, max_memory)
    result = plan(ws, formula, spec_file, alpha=alpha, max_memory=max_memory, soft=soft)
    spec = result.spec
    mode = MODE_BY_CLASS[result.classification]
    check_start(ws, mode)
    warnings = list(result.warnings) + stale_key_warnings(given, mode)
    from ltlplan.interfaces import spot as spot_tool

    if not spot_tool.is_stutter_invariant(spec.formula):
        warnings.append(f"{spec.source}: the formula is not stutter-invariant; the verdict "
                        "is on the trajectory's word with repeated letters collapsed")
    fp = flight_plan(ws, result, laps)
    ws = robustness.resolved(given, noise_scale, fp.path.length)
    check_flight_memory(ws, runs, max_memory)
    check_sensor_range(ws, noise_scale)
    # the world as it is: the map's obstacles first, then those the plan did not know
    truth = replace(ws, obstacles=ws.obstacles + ws.unknown, unknown=())
    truth_given = replace(given, obstacles=truth.obstacles, unknown=())

    def law_for(law_mode: str, flight: FlightPlan | None) -> ControlLaw:
        return ControlLaw(truth.obstacles, ws.vehicle, ws.controller, mode=law_mode,
                          backend=qp, rho=robustness.rho(given, noise_scale),
                          rho_hard=robustness.rho_hard(given, noise_scale),
                          radii=relaxed_radii(truth_given, flight.path, noise_scale)
                          if law_mode == RELAXED and flight is not None else None)

    law = law_for(mode, fp)
    inflight = None
    moving = any(r.moving for r in ws.regions)
    if ws.unknown or moving:
        inflight = InFlight(
            truth, len(ws.obstacles), replan_site(ws, result, noise_scale), fp,
            result.classification, result.cost if result.lasso is not None else None,
            law_for, lambda w, r: flight_plan(w, r, laps),
            lambda lw, flight, hold: Leg(lw, flight_path(ws, lw, flight or fp), hold), runs)
    t1 = time.perf_counter()
    rolls = fly(ws, law, fp, runs=runs, seed=seed, noise_scale=noise_scale, progress=progress,
                known=len(ws.obstacles), on_event=inflight, moving=moving)
    t_fly = time.perf_counter() - t1
    log = inflight.log() if inflight is not None else FlightLog()
    metrics = tuple(_judge_run(truth, spec.formula, fp, rolls, k, log, result.classification)
                    for k in range(runs))
    ws = truth
    return SimResult(
        classification=result.classification, workspace=ws, plan=result, flight=fp, rollouts=rolls,
        metrics=metrics, seed=seed, warnings=tuple(warnings), law=law, log=log,
        timings={"plan": result.timings["total"], "fly": t_fly,
                 "rollout_steps": int(rolls.steps.sum()),
                 "total": time.perf_counter() - t0},
    )

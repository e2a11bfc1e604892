"""Flying a plan: targets from the waypoints, the lockstep closed loop, and its verdicts."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely

from ltlplan.control import kernels as kn
from ltlplan.control.controller import (
    FALLBACK,
    HOLD,
    NOMINAL,
    RELAXED,
    ControlLaw,
    answer_requests,
    request_arrays,
)
from ltlplan.exceptions import InputError
from ltlplan.geometry import deepest_point, labels_at
from ltlplan.planning import FEASIBLE, INFEASIBLE, POSSIBLY_FEASIBLE, PlanResult, plan
from ltlplan.sim.dynamics import NoiseStream
from ltlplan.sim.trace import goals_in_order, satisfies
from ltlplan.workspace import Workspace, as_workspace

MODE_BY_CLASS = {FEASIBLE: NOMINAL, POSSIBLY_FEASIBLE: RELAXED, INFEASIBLE: HOLD}


@dataclass(frozen=True)
class FlightPlan:
    """What the closed loop flies: targets in order, the goals among them, the last lap."""

    targets: np.ndarray  # (T, 2)
    goals: tuple[frozenset[str], ...]  # region APs gained at goal targets, in order
    last_lap_start: int | None  # index of the target that opens the last lap
    enter: tuple[frozenset[str], ...] = ()  # per target: regions the body must be in to pass


def flight_plan(ws: Workspace, result: PlanResult, laps: int = 1) -> FlightPlan:
    """Return the targets of a plan's waypoints: the prefix, then the suffix ``laps`` times
    when it is a recurrent loop (closed back to its first point).

    A waypoint where the plan's labels gain a region is a goal; its target is moved to a
    point deep inside the region so that the body, lagging the look-ahead point, enters it.
    """
    if result.classification == INFEASIBLE or not result.waypoints:
        return FlightPlan(np.array([ws.start[:2]]), (), None)
    prefix = [w for w in result.waypoints if w.phase == "prefix"]
    suffix = [w for w in result.waypoints if w.phase == "suffix"]
    recurrent = len({(w.x, w.y) for w in suffix}) > 1
    sequence = list(prefix)
    last_lap = None
    if recurrent:
        for lap in range(laps):
            if lap == laps - 1:
                last_lap = len(sequence)
            sequence += suffix
        sequence.append(suffix[0])
    else:
        sequence += suffix
    region_names = {r.name for r in ws.regions}
    regions = {r.name: r for r in ws.regions}
    targets, goals, enter = [], [], []
    previous: set[str] | None = None
    last_point = None
    for k, w in enumerate(sequence):
        if last_point == (w.x, w.y):
            if k == last_lap:
                last_lap = len(targets) - 1
            continue
        last_point = (w.x, w.y)
        here = set(w.labels) & region_names
        point = (w.x, w.y)
        gained = frozenset(here - previous) if previous is not None else frozenset()
        if gained:
            goals.append(gained)
            inside = shapely.intersection_all([regions[n].shape.geometry for n in gained])
            if not inside.is_empty and inside.area > 0:
                point = deepest_point(inside)
        previous = here
        if k == last_lap:
            last_lap = len(targets)
        targets.append(point)
        enter.append(gained)
    return FlightPlan(np.asarray(targets, dtype=float), tuple(goals), last_lap, tuple(enter))


@dataclass(frozen=True)
class Rollouts:
    """The raw outcome of lockstep rollouts: per-step arrays (steps, B, ...) and counters.

    Rows past a rollout's own end (``alive`` False) repeat its final state and target, with
    zero v, omega and lambda and the law's mode.
    """

    t: np.ndarray
    states: np.ndarray  # (S, B, 3): the state at the start of each step
    v: np.ndarray
    omega: np.ndarray
    lam: np.ndarray
    mode: np.ndarray  # (S, B) indices into MODES
    alive: np.ndarray  # (S, B): the rollout was still running at that step
    target: np.ndarray  # (S, B): index of the target steered to
    steps: np.ndarray  # (B,) steps run
    time_to_goal: np.ndarray  # (B,) NaN where the last target was never reached
    lap_step: np.ndarray  # (B,) step that opened the last lap, -1 if none
    stalls: np.ndarray
    relaxed_steps: np.ndarray
    fallback_steps: np.ndarray


MODE_NAMES = (NOMINAL, RELAXED, HOLD, FALLBACK)


def fly(ws: Workspace, law: ControlLaw, fp: FlightPlan, runs: int = 1, seed: int = 0,
        noise_scale: float = 1.0, progress=None) -> Rollouts:
    """Return ``runs`` rollouts of the closed loop along ``fp``, stepped in lockstep.

    Each rollout ends ``hold_time`` after its look-ahead point reaches the last target, or
    at ``t_max``. ``progress`` (if given) is called with the number of steps done.

    The steps run in compiled code (:func:`ltlplan.control.kernels.fly_rollout`), rollout by
    rollout within blocks of the noise stream's block length, on several threads
    (:func:`ltlplan.control.kernels.run_rollouts`); the rollouts are independent, so the
    outcome is that of lockstep stepping whatever the threads. Questions the compiled step
    leaves open -- QPs for the cvxpy backend, region tests on a polygon's boundary -- are
    answered here and the step is redone.
    """
    p, veh = ws.controller, ws.vehicle
    dt = p.dt
    max_steps = math.ceil(p.t_max / dt - 1e-9)
    window = max(1, round(p.stall_window / dt))
    hold_steps = round(p.hold_time / dt)
    sigma = np.asarray(ws.noise.sigma, dtype=float) * noise_scale
    noisy = bool(np.any(sigma > 0))
    stream = NoiseStream(seed, runs) if noisy else None
    block = stream.block if stream is not None else 512
    n_targets = len(fp.targets)

    # parameters: the law's, then the bookkeeping's
    fpar, ipar = law.parameters()
    start = np.asarray(ws.start, dtype=float)
    fpar[kn.P_DT], fpar[kn.P_TOL] = dt, p.waypoint_tolerance
    fpar[kn.P_STALL], fpar[kn.P_DELTA] = p.stall_distance, p.delta
    fpar[kn.P_SQDT] = np.sqrt(dt)
    fpar[kn.P_SIG0:kn.P_SIG2 + 1] = sigma
    fpar[kn.P_BAND] = kn.REGION_BAND
    fpar[kn.P_FLOOK] = veh.lookahead
    fpar[kn.P_HOLDX] = start[0] + veh.lookahead * np.cos(start[2])
    fpar[kn.P_HOLDY] = start[1] + veh.lookahead * np.sin(start[2])
    ipar[kn.I_WINDOW], ipar[kn.I_HOLDSTEPS], ipar[kn.I_NTARGETS] = window, hold_steps, n_targets
    ipar[kn.I_LAP] = -1 if fp.last_lap_start is None else fp.last_lap_start
    ipar[kn.I_NENTER] = len(fp.enter)
    ipar[kn.I_NOISY] = noisy

    # the flight plan: targets, and per target the regions the body must be in to pass it
    index = {r.name: i for i, r in enumerate(ws.regions)}
    need = [sorted({index[name] for name in names}) for names in fp.enter]
    eptr = np.cumsum([0] + [len(n) for n in need]).astype(np.int64)
    ereg = np.array([r for n in need for r in n], dtype=np.int64)
    regions = kn.region_arrays(ws.regions)
    plan_arrays = (np.ascontiguousarray(fp.targets, dtype=float).reshape(-1, 2), eptr, ereg,
                   *regions)

    int_zeros = [np.zeros(runs, dtype=np.int64) for _ in range(6)]
    target_idx, since_switch, perturb_left, stalls, relaxed_steps, fallback_steps = int_zeros
    x = np.tile(start, (runs, 1))
    reached_at = np.full(runs, -1, dtype=np.int64)
    lap_step = np.full(runs, -1, dtype=np.int64)
    steps = np.zeros(runs, dtype=np.int64)
    done = np.zeros(runs, dtype=bool)
    # distances to the current target over the last stall window, as a ring buffer
    history = np.full((runs, window + 1), np.nan)
    state = (x, target_idx, reached_at, lap_step, since_switch, perturb_left, np.zeros((runs, 2)),
             stalls, relaxed_steps, fallback_steps, steps, done, history)
    # recorded rollout-major, handed out as (steps, runs, ...) views
    rec = (np.empty((runs, max_steps, 3)), np.empty((runs, max_steps)),
           np.empty((runs, max_steps)), np.empty((runs, max_steps)),
           np.empty((runs, max_steps), dtype=np.int8), np.empty((runs, max_steps), dtype=bool),
           np.empty((runs, max_steps), dtype=np.int32))
    qp_io = request_arrays(runs, law.max_rows)
    region_io = (np.full((runs, len(ws.regions)), -1, dtype=np.int8),
                 np.zeros(runs, dtype=np.int64), np.zeros((runs, 2)))
    noise, noise_row = np.zeros((1, 1, 3)), np.zeros(runs, dtype=np.int64)

    base = 0
    while base < max_steps:
        ids = np.flatnonzero(~done)
        if not ids.size:
            break
        end = min(base + block, max_steps)
        if stream is not None:
            noise = stream.draw_block(ids)
            noise_row[ids] = np.arange(len(ids))
        while ids.size:
            io = (noise, noise_row, qp_io[0], qp_io[1], region_io[0], *qp_io[2:], *region_io[1:])
            status = kn.run_rollouts(ids, end, base, fpar, ipar, law.geometry, plan_arrays, state,
                                     rec, io)
            ids = ids[status == kn.PENDING]
            if ids.size:
                answer_requests(law, ids, qp_io, ws.regions, region_io)
        base = end
        if progress is not None:
            progress(int(steps.max()))
    used = int(steps.max()) if runs else 0
    kn.fill_finished(steps, used, ipar[kn.I_MODE], x, target_idx, rec)
    r_x, r_v, r_w, r_lam, r_mode, r_alive, r_target = (a[:, :used].swapaxes(0, 1) for a in rec)
    time_to_goal = np.where(reached_at >= 0, reached_at * dt, np.nan)
    return Rollouts(
        t=np.arange(used) * dt, states=r_x, v=r_v, omega=r_w,
        lam=r_lam, mode=r_mode, alive=r_alive, target=r_target, steps=steps,
        time_to_goal=time_to_goal, lap_step=lap_step, stalls=stalls,
        relaxed_steps=relaxed_steps, fallback_steps=fallback_steps,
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


def clearances(ws: Workspace, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return, per point, min over obstacles of distance minus safety radius, and minus the
    radius that is never given up (physical, or a conductor's clearance)."""
    if not ws.obstacles:
        inf = np.full(len(xy), np.inf)
        return inf, inf
    d = np.stack([ob.distance(xy) for ob in ws.obstacles], 1)
    safety = np.array([ob.safety_radius for ob in ws.obstacles])
    hard = np.array([ob.keep_out(relaxed=True) for ob in ws.obstacles])
    return (d - safety).min(axis=1), (d - hard).min(axis=1)


def judge(ws: Workspace, formula, fp: FlightPlan, rolls: Rollouts, k: int, relaxed: bool,
          infeasible: bool) -> RunMetrics:
    """Return the verdicts of rollout ``k``: goals, formula, clearances."""
    n = int(rolls.steps[k])
    xy = rolls.states[:n, k, :2]
    h_safe, h_hard = clearances(ws, xy)
    letters = labels_at(ws.obstacles, ws.regions, xy, relaxed=relaxed)
    cycle = int(rolls.lap_step[k]) if rolls.lap_step[k] >= 0 else None
    aps = ws.aps
    sat = (not infeasible) and satisfies(formula, letters, cycle, aps)
    sat_safe = None
    if relaxed:
        safe_letters = labels_at(ws.obstacles, ws.regions, xy)
        sat_safe = satisfies(formula, safe_letters, cycle, aps)
    ttg = rolls.time_to_goal[k]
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

    @property
    def success(self) -> bool:
        """One run: reached, formula satisfied, no safety radius entered."""
        m = self.metrics[0]
        return m.reached and m.spec_satisfied and m.min_clearance >= 0

    def summary(self) -> dict:
        """The ``simulate --json`` object."""
        base = {"classification": self.classification, "seed": self.seed,
                "warnings": list(self.warnings), **self.files, "timings": self.timings}
        if len(self.metrics) == 1:
            m = self.metrics[0]
            out = {**base, **m.__dict__}
            if m.spec_satisfied_safe is None:
                out.pop("spec_satisfied_safe")
            return out
        ms = self.metrics
        clear = np.array([m.min_clearance for m in ms])
        ttg = np.array([m.time_to_goal for m in ms if m.time_to_goal is not None])
        return {
            **base,
            "runs": len(ms),
            "success_rate": float(np.mean([m.reached and m.spec_satisfied for m in ms])),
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
        }


def check_start(ws: Workspace, mode: str) -> None:
    """Raise InputError when the look-ahead point starts inside a barrier in force."""
    from ltlplan.control.controller import barriers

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
) -> SimResult:
    """Plan, then fly the plan in closed loop ``runs`` times; return a :class:`SimResult`.

    Writes nothing: see :func:`ltlplan.sim.outputs.write_outputs` for the files.

    >>> r = simulate("workspaces/paper_fig1.yaml", noise_scale=0)  # doctest: +SKIP
    >>> r.metrics[0].reached, r.metrics[0].min_clearance >= 0  # doctest: +SKIP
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
    if qp not in ("fast", "cvxpy"):
        raise InputError(f"--qp: unknown backend {qp!r}; known: fast, cvxpy")
    result = plan(ws, formula, spec_file, alpha=alpha)
    spec = result.spec
    mode = MODE_BY_CLASS[result.classification]
    check_start(ws, mode)
    warnings = list(result.warnings)
    from ltlplan.interfaces import spot as spot_tool

    if not spot_tool.is_stutter_invariant(spec.formula):
        warnings.append(f"{spec.source}: the formula is not stutter-invariant; the verdict "
                        "is on the trajectory's word with repeated letters collapsed")
    fp = flight_plan(ws, result, laps)
    law = ControlLaw(ws.obstacles, ws.vehicle, ws.controller, mode=mode, backend=qp)
    t1 = time.perf_counter()
    rolls = fly(ws, law, fp, runs=runs, seed=seed, noise_scale=noise_scale, progress=progress)
    t_fly = time.perf_counter() - t1
    metrics = tuple(
        judge(ws, spec.formula, fp, rolls, k, relaxed=mode == RELAXED,
              infeasible=mode == HOLD)
        for k in range(runs)
    )
    return SimResult(
        classification=result.classification, workspace=ws, plan=result, flight=fp, rollouts=rolls,
        metrics=metrics, seed=seed, warnings=tuple(warnings),
        timings={"plan": result.timings["total"], "fly": t_fly,
                 "rollout_steps": int(rolls.steps.sum()),
                 "total": time.perf_counter() - t0},
    )

"""Flying a plan: targets from the waypoints, the lockstep closed loop, and its verdicts."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely

from ltlplan.control.controller import FALLBACK, HOLD, NOMINAL, RELAXED, ControlLaw
from ltlplan.exceptions import InputError
from ltlplan.geometry import deepest_point, labels_at
from ltlplan.main import FEASIBLE, INFEASIBLE, POSSIBLY_FEASIBLE, PlanResult, plan
from ltlplan.sim.dynamics import NoiseStream, unicycle_step
from ltlplan.sim.trace import goals_in_order, satisfies
from ltlplan.spec.formula import resolve_spec
from ltlplan.workspace import Workspace, load_workspace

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
    """The raw outcome of lockstep rollouts: per-step arrays (steps, B, ...) and counters."""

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
    """
    p, veh = ws.controller, ws.vehicle
    dt = p.dt
    max_steps = math.ceil(p.t_max / dt - 1e-9)
    window = max(1, round(p.stall_window / dt))
    hold_steps = round(p.hold_time / dt)
    sigma = np.asarray(ws.noise.sigma, dtype=float) * noise_scale
    noisy = bool(np.any(sigma > 0))
    stream = NoiseStream(seed, runs) if noisy else None
    n_targets = len(fp.targets)
    mode_index = MODE_NAMES.index(law.mode)

    x = np.tile(np.asarray(ws.start, dtype=float), (runs, 1))
    target_idx = np.zeros(runs, dtype=np.int64)
    reached_at = np.full(runs, -1, dtype=np.int64)
    done = np.zeros(runs, dtype=bool)
    lap_step = np.full(runs, -1, dtype=np.int64)
    # distances to the current target over the last stall window, as a ring buffer
    history = np.full((window + 1, runs), np.nan)
    since_switch = np.zeros(runs, dtype=np.int64)
    perturb_left = np.zeros(runs, dtype=np.int64)
    perturb_dir = np.zeros((runs, 2))
    stalls = np.zeros(runs, dtype=np.int64)
    relaxed_steps = np.zeros(runs, dtype=np.int64)
    fallback_steps = np.zeros(runs, dtype=np.int64)
    steps = np.zeros(runs, dtype=np.int64)
    hold_point = x[:, :2] + veh.lookahead * np.stack([np.cos(x[:, 2]), np.sin(x[:, 2])], 1)

    rec_states = np.empty((max_steps, runs, 3))
    rec_v = np.zeros((max_steps, runs))
    rec_w = np.zeros((max_steps, runs))
    rec_lam = np.zeros((max_steps, runs))
    rec_mode = np.zeros((max_steps, runs), dtype=np.int8)
    rec_alive = np.zeros((max_steps, runs), dtype=bool)
    rec_target = np.zeros((max_steps, runs), dtype=np.int32)
    tol = p.waypoint_tolerance
    step = 0
    for step in range(max_steps):
        alive = ~done
        if not alive.any():
            break
        rec_states[step] = x
        rec_alive[step] = alive
        q = x[:, :2] + veh.lookahead * np.stack([np.cos(x[:, 2]), np.sin(x[:, 2])], 1)
        if law.mode == HOLD:
            target = hold_point
        else:
            # advance through every target already within tolerance
            while True:
                target = fp.targets[np.minimum(target_idx, n_targets - 1)]
                close = np.hypot(*(q - target).T) < tol
                close &= _body_inside(ws, fp, target_idx, x[:, :2], close)
                advance = close & (target_idx < n_targets - 1) & alive
                if not advance.any():
                    break
                target_idx[advance] += 1
                since_switch[advance] = 0
                history[:, advance] = np.nan
                perturb_left[advance] = 0
                if fp.last_lap_start is not None:
                    opened = advance & (target_idx == fp.last_lap_start + 1) & (lap_step < 0)
                    lap_step[opened] = step
            final = (target_idx == n_targets - 1) & close & (reached_at < 0) & alive
            reached_at[final] = step
        rec_target[step] = target_idx
        dist = np.hypot(*(q - target).T)
        slot = step % (window + 1)
        oldest = history[(step + 1) % (window + 1)]
        history[slot] = dist
        since_switch += 1
        stalled = (
            (since_switch > window) & (oldest - dist < p.stall_distance) & (dist >= tol)
            & (perturb_left == 0) & (reached_at < 0) & alive & (law.mode != HOLD)
        )
        if stalled.any() and law.obstacles:
            stalls[stalled] += 1
            perturb_left[stalled] = window
            perturb_dir[stalled] = _tangent(law, q[stalled], target[stalled])
            history[:, stalled] = np.nan
            since_switch[stalled] = 0
        perturb = np.where((perturb_left > 0)[:, None], p.delta * perturb_dir, 0.0)
        perturb_left = np.maximum(perturb_left - 1, 0)
        u = law.inputs(x, target, perturb)
        v = np.where(alive, u.v, 0.0)
        w = np.where(alive, u.omega, 0.0)
        rec_v[step], rec_w[step], rec_lam[step] = v, w, u.lam
        mode = np.full(runs, mode_index, dtype=np.int8)
        mode[u.fallback] = MODE_NAMES.index(FALLBACK)
        rec_mode[step] = mode
        relaxed_steps += u.relaxed & alive
        fallback_steps += u.fallback & alive
        steps += alive
        noise = stream.next() if stream is not None else None
        x_next = unicycle_step(x, v, w, dt, noise, sigma if noisy else None)
        x = np.where(alive[:, None], x_next, x)
        if law.mode != HOLD:
            done |= (reached_at >= 0) & (step - reached_at >= hold_steps)
        if progress is not None:
            progress(step + 1)
    used = int(steps.max()) if runs else 0
    time_to_goal = np.where(reached_at >= 0, reached_at * dt, np.nan)
    return Rollouts(
        t=np.arange(used) * dt, states=rec_states[:used], v=rec_v[:used], omega=rec_w[:used],
        lam=rec_lam[:used], mode=rec_mode[:used], alive=rec_alive[:used],
        target=rec_target[:used], steps=steps,
        time_to_goal=time_to_goal, lap_step=lap_step, stalls=stalls,
        relaxed_steps=relaxed_steps, fallback_steps=fallback_steps,
    )


def _body_inside(ws: Workspace, fp: FlightPlan, target_idx, p, candidates) -> np.ndarray:
    """True where the body is inside every region its goal target asks it to enter."""
    ok = np.ones(len(p), dtype=bool)
    if not fp.enter:
        return ok
    regions = {r.name: r for r in ws.regions}
    for k in np.flatnonzero(candidates):
        need = fp.enter[min(int(target_idx[k]), len(fp.enter) - 1)]
        for name in need:
            if not regions[name].contains(p[k:k + 1])[0]:
                ok[k] = False
                break
    return ok


def _tangent(law: ControlLaw, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Unit tangents of the nearest barrier at ``q``, turned toward the target (ties: left)."""
    from ltlplan.control.controller import barriers

    bars = barriers(law.obstacles, q, law.vehicle.lookahead)
    nearest = np.argmin(bars.h_safe, axis=1)
    n = bars.normal[np.arange(len(q)), nearest]
    tangent = np.stack([-n[:, 1], n[:, 0]], 1)
    sign = np.where(np.einsum("bc,bc->b", tangent, target - q) < -1e-9, -1.0, 1.0)
    return tangent * sign[:, None]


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
    ws = workspace if isinstance(workspace, Workspace) else load_workspace(workspace)
    if runs < 1:
        raise InputError(f"--runs: must be at least 1, got {runs}")
    if laps < 1:
        raise InputError(f"--laps: must be at least 1, got {laps}")
    if noise_scale < 0:
        raise InputError(f"--noise-scale: must be >= 0, got {noise_scale}")
    if qp not in ("fast", "cvxpy"):
        raise InputError(f"--qp: unknown backend {qp!r}; known: fast, cvxpy")
    result = plan(ws, formula, spec_file, alpha=alpha)
    spec = resolve_spec(ws, formula, spec_file)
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

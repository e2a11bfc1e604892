"""Judging a flight: per rollout, its outcome, whether it satisfied the formula (the trace
check) and its clearances (:class:`RunMetrics`), and the simulation's result over all of
them (:class:`SimResult`, whose ``summary`` is ``simulate --json``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ltlplan.control.controller import ControlLaw
from ltlplan.control.modes import HOLD, RELAXED
from ltlplan.interfaces import spot as spot_tool
from ltlplan.planning import INFEASIBLE, PlanResult
from ltlplan.sim.flight import MODE_BY_CLASS, FlightPlan, FlightSetup, Pinch, Rollouts
from ltlplan.sim.inflight import FlightLog, labels_in_time
from ltlplan.sim.outcomes import OUTCOMES, SUCCESS, run_outcome
from ltlplan.sim.trace import goals_in_order, satisfies
from ltlplan.spec.formula import Spec
from ltlplan.workspace import Workspace

__all__ = ["SIM_SCHEMA", "RunMetrics", "SimResult", "clearances", "judge", "judge_runs",
           "word_warnings"]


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
    stuck = rolls.stuck_step
    return int(stuck[k]) if stuck is not None and stuck[k] >= 0 else None


def judge(ws: Workspace, formula, fp: FlightPlan, rolls: Rollouts, k: int, relaxed: bool,
          infeasible: bool) -> RunMetrics:
    """Return the verdicts of rollout ``k``: goals, formula, clearances (in 3-D on a site
    with heights: :func:`ltlplan.sim.fly3d.judge_3d`)."""
    if getattr(rolls, "z", None) is not None:
        from ltlplan.sim.fly3d import judge_3d

        return judge_3d(ws, formula, fp, rolls, k, relaxed, infeasible)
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
    s = rolls.s  # arc length along the tracked path, when the loop records it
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


#: The version of the ``simulate --json`` layout (see ``PLAN_SCHEMA`` in planning.result).
SIM_SCHEMA = "ltlplan.simulate/1"


@dataclass(frozen=True)
class SimResult:
    """The outcome of :func:`~ltlplan.sim.simulate.simulate`: the plan, the rollouts and
    their verdicts."""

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
    #: where the plan's path pinches the barriers the flight holds (it will stall there)
    stall: Pinch | None = None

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
                "warnings": list(self.warnings), **self.files, "timings": self.timings,
                "stall": None if self.stall is None else {
                    "point": list(self.stall.point), "between": list(self.stall.names),
                    "room": self.stall.room, "need": self.stall.need}}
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


def judge_runs(setup: FlightSetup, result: PlanResult, rolls: Rollouts, log: FlightLog
               ) -> tuple[RunMetrics, ...]:
    """Return the verdicts of every rollout (:func:`_judge_run`) on the world as it is."""
    return tuple(_judge_run(setup.truth, result.spec.formula, setup.first, rolls, k, log,
                            result.classification) for k in range(len(rolls.steps)))


def word_warnings(spec: Spec) -> list[str]:
    """Return a warning when the formula is not stutter-invariant: the trace check reads
    the trajectory's word with repeated letters collapsed."""
    if spot_tool.is_stutter_invariant(spec.formula):
        return []
    return [(f"{spec.source}: the formula is not stutter-invariant; the verdict is on the "
             "trajectory's word with repeated letters collapsed")]

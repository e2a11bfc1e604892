"""Flying a team (issue 24): every member of a :class:`~ltlplan.planning.team.TeamPlan` in
one closed loop, stepped together.

Each step, every member's controller runs with its own noise (member ``m``'s run ``k`` is
seeded ``seed + m * MEMBER_SEED_STRIDE + k``, so member 0 flies the runs ``simulate --seed``
flies). Each member's barriers hold, besides the site's obstacles and regions, every other
member as a moving obstacle: a point core of radius ``team.separation`` where that member's
body is at the step's start, moving at its velocity then, so that the loop's time-varying
barrier (:func:`ltlplan.sim.rollout.moved_barriers`, the dh/dt term) is the one a site's
moving obstacle gets. The compiled step is the single flight's
(:func:`ltlplan.sim.rollout.fly_rollout`); only the peers' rows of the law's geometry are
rewritten, run by run, before it.

A member waits at its start, on the ground (no noise, no input), until its planned start
delay has passed; its verdicts (:func:`ltlplan.sim.verdict.judge`) are on its flight from
then on, at the team's clock. The team's outcome of a run is ``unsafe`` when some pair of
members came closer than the separation (recomputed from the recorded trajectories), else
the worst member outcome in the order of :data:`ltlplan.sim.outcomes.OUTCOMES`.

Team flights do not replan in the air: an obstacle unknown to the plan is sensed and then
held by the barriers, but no member's path changes (a warning says so).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from ltlplan import robustness
from ltlplan.control.controller import answer_qp_requests
from ltlplan.control.records import PENDING, law_scratch
from ltlplan.exceptions import InputError
from ltlplan.geometry import Obstacle, labels_at
from ltlplan.geometry.compiled import HOT_OPTIONS, JIT_OPTIONS
from ltlplan.sim.dynamics import NoiseStream
from ltlplan.sim.flight import (
    BLOCK,
    FlightPlan,
    FlightSetup,
    Rollouts,
    _rollouts,
    flight_setup,
)
from ltlplan.sim.inflight import FlightLog
from ltlplan.sim.outcomes import OUTCOMES, SUCCESS, UNSAFE
from ltlplan.sim.records import EV_NONE, Loop, Motion, Noise, loop_records, step_count
from ltlplan.sim.rollout import EVENT, fly_rollout
from ltlplan.sim.verdict import RunMetrics, SimResult, judge_runs

__all__ = ["MEMBER_SEED_STRIDE", "TEAM_SIM_SCHEMA", "MemberFlight", "TeamSimulation",
           "pair_distances", "simulate_team", "team_outcome"]

#: Member ``m``'s noise seeds start ``m`` strides above the team's seed.
MEMBER_SEED_STRIDE = 1_000_003
#: The version of the team's ``simulate --json`` layout.
TEAM_SIM_SCHEMA = "ltlplan.simulate_team/1"


# ---------------------------------------------------------------- the team's verdicts


def pair_distances(trajectories: Sequence[np.ndarray]) -> dict[tuple[int, int], np.ndarray]:
    """Return, per pair of members (i < j), the distance between their bodies at every
    step: (S, B) from the members' body positions (S_m, B, 2+), each padded after its last
    recorded step with its last position (a member that finished stays where it is).

    >>> a = np.zeros((2, 1, 2)); b = np.array([[[3.0, 4.0]]])
    >>> pair_distances([a, b])[(0, 1)].tolist()
    [[5.0], [5.0]]
    """
    steps = max(len(x) for x in trajectories)
    padded = [np.concatenate([x[:, :, :2], np.repeat(x[-1:, :, :2], steps - len(x), 0)])
              for x in trajectories]
    return {(i, j): np.hypot(*(padded[i] - padded[j]).transpose(2, 0, 1))
            for i, j in itertools.combinations(range(len(padded)), 2)}


def team_outcome(member_outcomes: Sequence[str], min_distance: float,
                 separation: float | None) -> str:
    """Return the team's outcome of one run: ``unsafe`` when the closest pair came inside
    ``separation``, else the worst of the members' outcomes (first in
    :data:`~ltlplan.sim.outcomes.OUTCOMES`).

    >>> team_outcome(["success", "stuck"], 3.0, 2.0), team_outcome(["success"], 1.0, 2.0)
    ('stuck', 'unsafe')
    """
    if separation is not None and min_distance < separation:
        return UNSAFE
    rank = {name: i for i, name in enumerate(OUTCOMES)}
    return min(member_outcomes, key=lambda o: rank.get(o, -1), default=SUCCESS)


@dataclass(frozen=True)
class MemberFlight:
    """One member's runs: its name, start ``delay`` (s) and its :class:`SimResult` (the
    rollouts at the team's clock, the verdicts on its flight after the delay)."""

    name: str
    delay: float
    result: SimResult


@dataclass(frozen=True)
class TeamSimulation:
    """The outcome of :func:`simulate_team`: per member its flight, per run the team's
    outcome and the closest approach of a pair (distance, time, pair)."""

    members: tuple[MemberFlight, ...]
    separation: float | None
    outcomes: tuple[str, ...]
    min_distance: np.ndarray  # (runs,) inf with one member
    min_time: np.ndarray  # (runs,)
    min_pair: tuple[tuple[str, str] | None, ...]
    seed: int
    warnings: tuple[str, ...] = ()
    timings: dict = field(default_factory=dict)

    @property
    def runs(self) -> int:
        """The number of runs."""
        return len(self.outcomes)

    @property
    def success_rate(self) -> float:
        """The share of runs whose team outcome is ``success``."""
        return sum(o == SUCCESS for o in self.outcomes) / self.runs

    def rows(self) -> list[dict]:
        """One row per run for ``runs.csv``: the team's outcome and closest pair, then each
        member's outcome, time to goal and least clearance (columns ``<vehicle>_...``)."""
        out = []
        for k in range(self.runs):
            row = {"run": k, "seed": self.seed + k, "team_outcome": self.outcomes[k],
                   "min_pair_distance": _num(self.min_distance[k]),
                   "min_pair_t": _num(self.min_time[k]),
                   "min_pair": "-".join(self.min_pair[k]) if self.min_pair[k] else ""}
            for mf in self.members:
                m = mf.result.metrics[k]
                row[f"{mf.name}_outcome"] = m.outcome
                row[f"{mf.name}_time_to_goal"] = m.time_to_goal
                row[f"{mf.name}_min_clearance"] = m.min_clearance
            out.append(row)
        return out

    def summary(self) -> dict:
        """The team's ``simulate --json`` object."""
        finite = np.isfinite(self.min_distance)
        k = int(np.argmin(self.min_distance)) if finite.any() else None
        return {
            "schema": TEAM_SIM_SCHEMA, "seed": self.seed, "runs": self.runs,
            "separation": self.separation, "success_rate": self.success_rate,
            "outcomes": {o: self.outcomes.count(o) for o in OUTCOMES},
            "min_separation": None if k is None else {
                "distance": float(self.min_distance[k]), "t": float(self.min_time[k]),
                "pair": list(self.min_pair[k]), "run": k},
            "separation_violation_rate": float(np.mean(
                self.min_distance < self.separation)) if self.separation is not None else 0.0,
            "vehicles": [{"name": mf.name, "delay": mf.delay,
                          "success_rate": mf.result.success_rate,
                          "outcomes": mf.result.outcomes,
                          "min_clearance": float(min(m.min_clearance
                                                     for m in mf.result.metrics)),
                          "time_to_goal": _median([m.time_to_goal
                                                   for m in mf.result.metrics])}
                         for mf in self.members],
            "warnings": list(self.warnings), "timings": self.timings,
        }


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _median(values) -> float | None:
    got = [v for v in values if v is not None]
    return float(np.median(got)) if got else None


# ---------------------------------------------------------------- the joint loop


@njit(inline="always", **HOT_OPTIONS)
def _snapshot(loops, snap):
    """Write each member's rollouts' body position and velocity (zero once done or before
    departure: ``v_prev`` is 0 then) into ``snap`` (B, M, 4)."""
    for m in range(len(loops)):
        st = loops[m].state
        for k in range(snap.shape[0]):
            v = 0.0 if st.done[k] else st.v_prev[k]
            th = st.x[k, 2]
            snap[k, m, 0], snap[k, m, 1] = st.x[k, 0], st.x[k, 1]
            snap[k, m, 2], snap[k, m, 3] = v * math.cos(th), v * math.sin(th)


@njit(inline="always", **HOT_OPTIONS)
def _place_peers(loop, k, m, t, first, snap):
    """Write the peers of member ``m`` (every other member of rollout ``k``'s team) into
    its law's obstacles ``first``, ``first + 1``, ...: cores that are at the peer at time
    ``t`` and move at its velocity, which the loop's moving barriers read."""
    seg, ptr, vel = loop.obstacles.seg, loop.obstacles.ptr, loop.motion.vel
    j = first
    for p in range(snap.shape[1]):
        if p == m or j >= vel.shape[0]:
            continue
        e = ptr[j]
        vx, vy = snap[k, p, 2], snap[k, p, 3]
        seg[e, 0] = seg[e, 2] = snap[k, p, 0] - vx * t
        seg[e, 1] = seg[e, 3] = snap[k, p, 1] - vy * t
        vel[j, 0], vel[j, 1] = vx, vy
        j += 1


@njit(inline="always", **HOT_OPTIONS)
def _wait_step(loop, k, s):
    """Record step ``s`` of rollout ``k`` standing at its start (no input, no noise)."""
    rec, st = loop.rec, loop.state
    for i in range(3):
        rec.x[k, s, i] = st.x[k, i]
    rec.alive[k, s] = True
    rec.target[k, s] = 0
    rec.v[k, s] = rec.omega[k, s] = rec.lam[k, s] = rec.s[k, s] = rec.cross[k, s] = 0.0
    rec.mode[k, s] = loop.law.mode
    st.steps[k] = s + 1


@njit(**JIT_OPTIONS)
def _team_block(loops, scs, s0, s1, nbase, wait, first, snap, fresh, status):
    """Fly steps ``s0`` to ``s1 - 1`` of every member (``loops[m]``, its law's scratch
    ``scs[m]``), all rollouts: per step the snapshot of every member (:func:`_snapshot`),
    then each member's rollouts still flying, waiting before step ``wait[m]``, else its
    peers placed (:func:`_place_peers`) and one step of :func:`fly_rollout`. A rollout is
    stepped only when its own clock is at the step, so the block can be resumed. Returns
    (step, member) when that member's rollouts flagged PENDING in ``status[m]`` need QP
    answers (resume there with ``fresh`` False: the step's snapshot kept), else (-1, -1).
    """
    B = snap.shape[0]
    for s in range(s0, s1):
        if fresh or s > s0:
            _snapshot(loops, snap)
        for m in range(len(loops)):
            loop, sc = loops[m], scs[m]
            st = loop.state
            if s >= loop.rec.x.shape[1]:
                continue
            t = s * loop.params.dt
            pending = False
            for k in range(B):
                status[m, k] = 0
                if st.done[k] or st.steps[k] != s:
                    continue
                if s < wait[m]:
                    _wait_step(loop, k, s)
                    continue
                _place_peers(loop, k, m, t, first[m], snap)
                code = fly_rollout(k, s + 1, nbase, loop, sc)
                status[m, k] = code
                if code == PENDING:
                    pending = True
                elif code == EVENT:
                    st.event[k] = EV_NONE  # no replans in a team flight
            if pending:
                return s, m
    return -1, -1


@dataclass
class _Member:
    """One member in the joint loop: its setup, the law (its peers last among the
    obstacles, from ``first``), its loop records and noise, and its clock."""

    name: str
    delay: float
    result: object  # PlanResult
    setup: FlightSetup
    law: object
    loop: Loop
    stream: NoiseStream | None
    wait: int  # steps waited at the start
    first: int  # index of the first peer obstacle in the law

    @property
    def max_steps(self) -> int:
        return self.loop.rec.x.shape[1]

    def draw(self) -> None:
        """The noise block of the rollouts still flying, as
        :func:`ltlplan.sim.flight.fly` draws it."""
        if self.stream is None:
            return
        ids = np.flatnonzero(~self.loop.state.done)
        row = self.loop.noise.row
        row[ids] = np.arange(len(ids))
        self.loop = self.loop._replace(noise=Noise(self.stream.draw_block(ids), row))


def _peer_obstacles(names: Sequence[str], starts, separation: float) -> tuple[Obstacle, ...]:
    """The other members as the barriers hold them: point cores of radius ``separation``,
    never relaxed (placed at their starts; the loop moves them)."""
    return tuple(Obstacle(f"vehicle {n}", ((float(p[0]), float(p[1])),), separation,
                          separation, relaxable=False) for n, p in zip(names, starts))


def _homeward(ws, fp: FlightPlan, timed) -> FlightPlan:
    """Return the flight plan ``fp`` followed by the way home of the member's timed path,
    when it has one (the ``rtl`` ending its mission file flies, which the plan's separation
    counted): the way's points appended to the tracked path, the vehicle stopping at the
    joint (the plan's end) before it turns home."""
    done = getattr(timed, "done", None)
    if done is None or fp.path is None or fp.path.lap_start is not None:
        return fp
    home = np.asarray(timed.points, dtype=float)[timed.t > timed.t[0] + done + 1e-9, :2]
    if not len(home):
        return fp
    pts = np.vstack([fp.path.points, home])
    keep = np.r_[True, np.any(np.diff(pts, axis=0) != 0, axis=1)]
    joint = int(keep[: len(fp.path.points)].sum()) - 1
    pts = pts[keep]
    added = pts[joint + 1:]
    path = replace(fp.path, points=pts, s=np.r_[0.0, np.cumsum(np.hypot(*np.diff(pts, axis=0).T))],
                   labels=fp.path.labels + tuple(labels_at(ws.obstacles, ws.regions, added)),
                   stops=(*fp.path.stops, joint))
    return replace(fp, targets=pts, path=path)


def _member(mp, peers: tuple[Obstacle, ...], runs: int, seed: int, noise_scale: float,
            qp: str, laps: int) -> _Member:
    """Set up member ``mp`` (a MemberPlan) for the joint loop, its peers appended to its
    obstacles (as known, moving ones)."""
    result = mp.result
    given = robustness.with_horizon(mp.workspace, result.horizon)
    setup = flight_setup(given, robustness.resolved(given, noise_scale), result, noise_scale,
                         qp, laps, runs)
    setup = replace(setup, first=_homeward(setup.ws, setup.first, getattr(mp, "timed", None)))
    first = len(setup.truth.obstacles)
    flying = replace(setup, truth=replace(setup.truth, obstacles=setup.truth.obstacles + peers),
                     truth_given=replace(setup.truth_given,
                                         obstacles=setup.truth_given.obstacles + peers))
    law = flying.law(setup.mode, setup.first)
    leg = flying.leg(law, None)
    delay = float(mp.delay)
    t_max = robustness.horizon(setup.ws, leg.path.length) + delay
    sigma = np.asarray(setup.ws.noise.sigma, dtype=float) * noise_scale
    loop = loop_records(setup.ws, law, leg.path, runs, sigma, t_max, setup.known)
    sense = loop.sensing
    known = sense.known.copy()
    known[first:] = True
    loop.state.sensed[:, first:] = True
    loop = loop._replace(
        sensing=sense._replace(known=known, any=bool(not known.all()), stuck_replans=False),
        motion=Motion(loop.motion.vel, bool(peers) or loop.motion.any))
    wait = min(step_count(delay, setup.ws.controller.dt), loop.rec.x.shape[1])
    loop.state.adopted[:] = wait  # stall and stuck windows open at the departure
    stream = NoiseStream(seed, runs) if loop.params.noisy else None
    return _Member(mp.name, delay, result, setup, law, loop, stream, wait, first)


def _fly_together(members: list[_Member], progress=None) -> None:
    """Step every member's rollouts together (:func:`_team_block`, a block of the noise
    stream at a time) until all have ended, answering the QPs of a backend outside the
    loop between steps."""
    steps = max(m.max_steps for m in members)
    block = members[0].stream.block if members[0].stream is not None else BLOCK
    runs = len(members[0].loop.state.done)
    scs = tuple(law_scratch(m.loop.obstacles.safety.shape[0], m.loop.qp.A.shape[1])
                for m in members)
    wait = np.array([m.wait for m in members], dtype=np.int64)
    first = np.array([m.first for m in members], dtype=np.int64)
    snap = np.zeros((runs, len(members), 4))
    status = np.zeros((len(members), runs), dtype=np.int64)
    for base in range(0, steps, block):
        if all(m.loop.state.done.all() or base >= m.max_steps for m in members):
            break
        for m in members:
            m.draw()
        loops = tuple(m.loop for m in members)
        s, fresh, end = base, True, min(base + block, steps)
        while s >= 0:
            s, m = _team_block(loops, scs, s, end, base, wait, first, snap, fresh, status)
            if s >= 0:
                answer_qp_requests(members[m].law, np.flatnonzero(status[m] == PENDING),
                                   loops[m].qp)
                fresh = False
        if progress is not None:
            progress(end)


def _departed(rolls: Rollouts, wait: int) -> Rollouts:
    """The rollouts from their departure on (the first ``wait`` steps, at the start,
    dropped; the times stay the team's)."""
    if wait == 0:
        return rolls

    def shifted(a):
        return None if a is None else np.where(a >= 0, a - wait, a)

    cut = {name: getattr(rolls, name)[wait:] for name in
           ("t", "states", "v", "omega", "lam", "mode", "alive", "target", "s", "cross_track")}
    return replace(rolls, **cut, steps=rolls.steps - wait, lap_step=shifted(rolls.lap_step),
                   stuck_step=shifted(rolls.stuck_step), sensed_step=shifted(rolls.sensed_step))


def _judged(m: _Member, seed: int, warnings: tuple[str, ...]) -> MemberFlight:
    """The member's :class:`MemberFlight`: its rollouts and their verdicts."""
    dt = m.setup.ws.controller.dt
    modes = np.full(len(m.loop.state.steps), m.law.kernel_params().mode, dtype=np.int64)
    rolls = _rollouts(m.loop, dt, modes)
    metrics: tuple[RunMetrics, ...] = judge_runs(m.setup, m.result, _departed(rolls, m.wait),
                                                 FlightLog())
    sim = SimResult(classification=m.result.classification, workspace=m.setup.truth,
                    plan=m.result, flight=m.setup.first, rollouts=rolls, metrics=metrics,
                    seed=seed, warnings=warnings, law=m.law)
    return MemberFlight(m.name, m.delay, sim)


def _closest(flights: Sequence[MemberFlight], dt: float):
    """Per run, the closest approach of a pair of members: distances, times, pairs."""
    runs = len(flights[0].result.metrics)
    dist, when = np.full(runs, np.inf), np.full(runs, np.nan)
    pair: list = [None] * runs
    tracks = [f.result.rollouts.states for f in flights]
    for (i, j), d in pair_distances(tracks).items():
        at = np.argmin(d, axis=0)
        low = d[at, np.arange(runs)]
        for k in np.flatnonzero(low < dist):
            dist[k], when[k], pair[k] = low[k], at[k] * dt, (flights[i].name, flights[j].name)
    return dist, when, tuple(pair)


def _warnings(team) -> tuple[str, ...]:
    out = []
    for mp in team.members:
        ws = mp.workspace
        if ws.unknown or any(r.moving for r in ws.regions):
            out.append(f"{ws.path}: vehicle {mp.name}: a team flight does not replan in the "
                       "air: obstacles unknown to the plan are held by the barriers once "
                       "sensed, moving targets are not followed")
    if team.separation is None and len(team.members) > 1:
        out.append("team.separation is not set: the members do not keep each other apart")
    return tuple(out)


def simulate_team(team, *, runs: int = 1, seed: int = 0, noise_scale: float = 1.0,
                  qp: str = "fast", laps: int = 1, barriers: bool = True,
                  progress=None) -> TeamSimulation:
    """Fly every member of ``team`` (a :class:`~ltlplan.planning.team.TeamPlan`) ``runs``
    times in one closed loop (see the module's notes); return the
    :class:`TeamSimulation`. ``barriers`` False flies without the members' barriers on
    each other (the verdicts still judge the separation). Writes nothing.
    """
    import time

    if runs < 1:
        raise InputError(f"--runs: must be at least 1, got {runs}")
    t0 = time.perf_counter()
    sep = team.separation
    names = [mp.name for mp in team.members]
    starts = [mp.workspace.start for mp in team.members]
    members = []
    for i, mp in enumerate(team.members):
        peers = () if sep is None or not barriers else _peer_obstacles(
            names[:i] + names[i + 1:], starts[:i] + starts[i + 1:], float(sep))
        members.append(_member(mp, peers, runs, seed + i * MEMBER_SEED_STRIDE,
                               noise_scale, qp, laps))
    t1 = time.perf_counter()
    _fly_together(members, progress)
    t_fly = time.perf_counter() - t1
    warnings = _warnings(team)
    flights = tuple(_judged(m, seed + i * MEMBER_SEED_STRIDE, warnings)
                    for i, m in enumerate(members))
    dist, when, pair = _closest(flights, members[0].setup.ws.controller.dt)
    outcomes = tuple(team_outcome([f.result.metrics[k].outcome for f in flights], dist[k], sep)
                     for k in range(runs))
    return TeamSimulation(flights, sep, outcomes, dist, when, pair, seed, warnings,
                          {"fly": t_fly, "total": time.perf_counter() - t0})

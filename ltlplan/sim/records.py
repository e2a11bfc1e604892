"""The named records between Python and the compiled rollout loop, each built here only.

The loop (:mod:`ltlplan.sim.rollout`) takes one :class:`Loop`: its numbers
(:class:`LoopParams`), the law's record and the obstacles, the flight plan and regions as
arrays, the rollouts' state and recording, their noise, and the request slots through which
questions the compiled code leaves open reach Python (QPs for a backend outside the loop:
:class:`~ltlplan.control.records.QPRequests`; region tests on a polygon's boundary:
:class:`RegionRequests`). :func:`loop_records` builds all of it from the Python objects.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numpy as np

from ltlplan.control.records import LawParams, QPRequests, qp_requests
from ltlplan.geometry.compiled import ObstacleArrays, RegionArrays, region_arrays

#: Slack on t_max / dt before rounding the step count up (t_max a whole number of steps).
STEP_ROUNDING = 1e-9


class LoopParams(NamedTuple):
    """The numbers of the rollout loop (the law's are in its :class:`LawParams`)."""

    dt: float
    sqdt: float  # sqrt(dt), the noise's step factor
    sigma0: float  # noise intensity per axis (x, y, theta)
    sigma1: float
    sigma2: float
    noisy: bool
    tol: float  # waypoint tolerance
    stall: float  # stall distance
    delta: float  # the stall perturbation's magnitude
    window: int  # the stall window, in steps
    hold_steps: int  # steps flown after reaching the last target
    hold_x: float  # the hold point (the start's look-ahead point) of the hold mode
    hold_y: float
    band: float  # the polygon band of region_contains
    n_targets: int
    lap: int  # index of the target opening the last lap, -1 if none
    n_enter: int  # targets with a containment rule; 0 means none


class FlightArrays(NamedTuple):
    """The flight plan: targets (T, 2), and target i's regions to be in to pass it,
    ``region[ptr[i]:ptr[i + 1]]``."""

    targets: np.ndarray
    ptr: np.ndarray
    region: np.ndarray


class RolloutState(NamedTuple):
    """Each rollout's state between steps (one row per rollout)."""

    x: np.ndarray  # (B, 3)
    target: np.ndarray  # index of the target steered to
    reached: np.ndarray  # step at which the last target was reached, -1 if not yet
    lap: np.ndarray  # step that opened the last lap, -1 if none
    since: np.ndarray  # steps since the target last changed or a stall was handled
    perturb_left: np.ndarray  # steps of stall perturbation left
    perturb_dir: np.ndarray  # (B, 2)
    stalls: np.ndarray
    relaxed: np.ndarray  # steps the relaxed QP gave the input
    fallbacks: np.ndarray  # steps a fallback beyond the mode's own QP was used
    steps: np.ndarray  # steps run
    done: np.ndarray
    history: np.ndarray  # (B, window + 1) ring of distances to the target


class Recording(NamedTuple):
    """Per rollout and step (rollout-major, (B, S, ...)): what the loop recorded."""

    x: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    lam: np.ndarray
    mode: np.ndarray
    alive: np.ndarray
    target: np.ndarray


class Noise(NamedTuple):
    """The current block of draws: rollout k's step s uses ``draws[row[k], s - base]``."""

    draws: np.ndarray
    row: np.ndarray


class RegionRequests(NamedTuple):
    """Per rollout: taped answers per region (-1 unknown), and the pending question
    (``region[k]`` >= 0: is ``point[k]`` in that region?)."""

    answers: np.ndarray
    region: np.ndarray
    point: np.ndarray


class Loop(NamedTuple):
    """Everything the compiled rollout loop reads and writes."""

    params: LoopParams
    law: LawParams
    obstacles: ObstacleArrays
    flight: FlightArrays
    regions: RegionArrays
    state: RolloutState
    rec: Recording
    noise: Noise
    qp: QPRequests
    region_req: RegionRequests


def step_count(t_max: float, dt: float) -> int:
    """Return the number of steps of a flight of ``t_max`` seconds at ``dt``."""
    return math.ceil(t_max / dt - STEP_ROUNDING)


def loop_params(ws, law, fp, sigma: np.ndarray, band: float) -> LoopParams:
    """Return the loop's numbers for the workspace ``ws``, the ControlLaw ``law`` and the
    FlightPlan ``fp``, with noise intensities ``sigma`` (3,)."""
    p = ws.controller
    look = law.vehicle.lookahead
    start = np.asarray(ws.start, dtype=float)
    return LoopParams(
        dt=float(p.dt), sqdt=float(np.sqrt(p.dt)), sigma0=float(sigma[0]),
        sigma1=float(sigma[1]), sigma2=float(sigma[2]), noisy=bool((sigma > 0).any()),
        tol=float(p.waypoint_tolerance), stall=float(p.stall_distance), delta=float(p.delta),
        window=int(max(1, round(p.stall_window / p.dt))), hold_steps=round(p.hold_time / p.dt),
        hold_x=float(start[0] + look * np.cos(start[2])),
        hold_y=float(start[1] + look * np.sin(start[2])), band=float(band),
        n_targets=len(fp.targets), lap=-1 if fp.last_lap_start is None else int(fp.last_lap_start),
        n_enter=len(fp.enter))


def flight_arrays(ws, fp) -> FlightArrays:
    """Return the flight plan ``fp`` over the regions of ``ws`` as arrays."""
    index = {r.name: i for i, r in enumerate(ws.regions)}
    need = [sorted({index[name] for name in names}) for names in fp.enter]
    return FlightArrays(np.ascontiguousarray(fp.targets, dtype=float).reshape(-1, 2),
                        np.array([0, *itertools.accumulate(len(n) for n in need)],
                                 dtype=np.int64),
                        np.array([r for n in need for r in n], dtype=np.int64))


def rollout_state(start, runs: int, window: int) -> RolloutState:
    """Return the state of ``runs`` rollouts at ``start`` before their first step."""
    # the integer rows as one block (each row is a contiguous array): fewer allocations
    ints = np.zeros((9, runs), dtype=np.int64)
    ints[1:3] = -1
    x = np.empty((runs, 3))
    x[:] = np.asarray(start, dtype=float)
    return RolloutState(
        x=x, target=ints[0], reached=ints[1], lap=ints[2], since=ints[3], perturb_left=ints[4],
        perturb_dir=np.zeros((runs, 2)), stalls=ints[5], relaxed=ints[6], fallbacks=ints[7],
        steps=ints[8], done=np.zeros(runs, dtype=bool),
        history=np.full((runs, window + 1), np.nan))


def recording(runs: int, steps: int) -> Recording:
    """Return empty recording arrays of ``runs`` rollouts of up to ``steps`` steps."""
    shape = (runs, steps)
    return Recording(np.empty((*shape, 3)), np.empty(shape), np.empty(shape), np.empty(shape),
                     np.empty(shape, dtype=np.int8), np.empty(shape, dtype=bool),
                     np.empty(shape, dtype=np.int32))


def loop_records(ws, law, fp, runs: int, sigma: np.ndarray, band: float) -> Loop:
    """Return the :class:`Loop` of ``runs`` rollouts of ``law`` along ``fp`` in ``ws``
    (noise intensities ``sigma``, polygon band ``band``), before their first step."""
    params = loop_params(ws, law, fp, sigma, band)
    return Loop(
        params=params, law=law.kernel_params(), obstacles=law.geometry,
        flight=flight_arrays(ws, fp), regions=region_arrays(ws.regions),
        state=rollout_state(ws.start, runs, params.window),
        rec=recording(runs, step_count(ws.controller.t_max, params.dt)),
        noise=Noise(np.zeros((1, 1, 3)), np.zeros(runs, dtype=np.int64)),
        qp=qp_requests(runs, law.max_rows),
        region_req=RegionRequests(np.full((runs, len(ws.regions)), -1, dtype=np.int8),
                                  np.full(runs, -1, dtype=np.int64), np.zeros((runs, 2))))

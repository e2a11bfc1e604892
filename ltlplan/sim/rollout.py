"""The compiled rollout loop: one rollout's steps, rollouts in series, on a thread pool.

Each rollout writes only its own rows of the :class:`~ltlplan.sim.records.Loop`, so the
results do not depend on how rollouts are grouped or on the number of threads. A step that
needs an answer it does not have (a QP for a backend outside the loop) writes a request and
returns ``PENDING`` before changing any state; the caller answers it and runs the rollout
again, which redoes the step up to the same question and takes the answer from the tape. A
step's tape is cleared when the step is committed.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import numba
import numpy as np
from numba import njit

from ltlplan.control.kernels import follow, law, path_locate, path_point, safety_filter
from ltlplan.control.modes import M_FALLBACK, M_HOLD
from ltlplan.control.records import OK, PENDING, REQ_NONE, law_scratch
from ltlplan.geometry.compiled import HOT_OPTIONS, JIT_OPTIONS, barriers_at, nearest_on_segments
from ltlplan.sim.records import EV_NONE, EV_SENSED, EV_STUCK, EV_TARGET
from ltlplan.sim.unicycle import em_step

if TYPE_CHECKING:
    from typing_extensions import Self

#: Rollouts per task when a :class:`RolloutPool` spreads them over threads.
CHUNK = 64
#: A stall perturbation turns left unless the carrot lies this far (m^2) to the right.
TANGENT_TIE = 1e-9
#: Status of a rollout stopped after a committed step for Python to decide (``event``).
EVENT = 2
#: The barrier values (metres) an obstacle not yet sensed takes: finite, so that the max-min
#: fallback's differences of rates stay numbers, and far beyond any activation distance, so
#: that it neither repels nor enters a QP's active set.
UNSEEN = 1e6


@njit(**HOT_OPTIONS)
def sense_and_mask(k, qx, qy, sense, sensed, dist, hs, hh):
    """Mask the barriers of the obstacles rollout ``k`` does not know (``UNSEEN``), except
    those whose surface is now within the sensor range of q; return True when one is."""
    new = False
    known = sense.known
    for j in range(known.shape[0]):
        if known[j] or sensed[k, j]:
            continue
        if dist[j] - sense.surface[j] <= sense.range:
            new = True
        else:
            dist[j] = hs[j] = hh[j] = UNSEEN
    return new


@njit(**HOT_OPTIONS)
def moved_barriers(t, qx, qy, vel, obst, look, alpha, dist, nx, ny, hs, hh):
    """Rewrite the barriers of the obstacles that move (``vel[j]`` nonzero) for their cores
    at time ``t``, each shifted by -(n . v) / alpha: the rows alpha h - rho of the QP then
    hold the time-varying barrier's dh/dt = -n . v (n . mu >= -alpha h + rho - dh/dt), and
    the blend and the fallback see the barrier an approaching obstacle makes. ``dist``
    stays the distance (sensing reads it)."""
    seg, ptr = obst.seg, obst.ptr
    for j in range(vel.shape[0]):
        vx, vy = vel[j, 0], vel[j, 1]
        if vx == 0.0 and vy == 0.0:
            continue
        # the core moved by v t is q moved back by v t from the core at t = 0
        px, py = qx - vx * t, qy - vy * t
        d, cx, cy = nearest_on_segments(px, py, seg, ptr[j], ptr[j + 1])
        dist[j] = d
        if d > 0.0:
            nx[j], ny[j] = (px - cx) / d, (py - cy) / d
        else:
            nx[j], ny[j] = 1.0, 0.0
        shift = (nx[j] * vx + ny[j] * vy) / alpha
        hs[j] = d - (obst.safety[j] + look) - shift
        hh[j] = d - (obst.hard[j] + look) - shift


@njit(**HOT_OPTIONS)
def commit_sensed(k, s, qx, qy, sense, sensed, sensed_at, dist):
    """Record the obstacles rollout ``k`` senses at step ``s`` (``dist`` unmasked there)."""
    known = sense.known
    for j in range(known.shape[0]):
        if not (known[j] or sensed[k, j]) and dist[j] - sense.surface[j] <= sense.range:
            sensed[k, j] = True
            sensed_at[k, j] = s


@njit(**HOT_OPTIONS)
def fly_rollout(k, s_end, nbase, loop, sc):
    """Run rollout ``k`` from its current step up to ``s_end`` (or its end); OK or PENDING.

    One step: locate the body on the path (its projection moves forward only, at most
    ``reach`` per step); note the path's end, the last lap and passed stop corners; detect a
    stall (no progress over the stall window near a barrier) and start a tangential
    perturbation; the follower's nominal input through the safety filter (the hold mode:
    the potential field to the hold point); record; the unicycle step with this step's
    noise (``noise.draws[noise.row[k], step - nbase]``). The run ends ``hold_steps`` after
    the path's end, or where it made no progress for ``stuck_steps``. Nothing is written
    before the step's questions are answered, so a PENDING step is redone from scratch.
    ``sc`` is the law's :class:`~ltlplan.control.records.LawScratch`.

    Obstacles the rollout does not know are masked (:func:`sense_and_mask`); the step that
    senses one, and a stuck run with a sensed obstacle on a path not adopted for being
    stuck, are committed and then stop the rollout with status EVENT (``st.event`` says
    which) for Python to replan; the recorded arc length is ``base`` (the paths flown
    before) plus the current path's, and progress is judged on the current path only.
    """
    P, lp, obst, qreq, path = loop.params, loop.law, loop.obstacles, loop.qp, loop.path
    st, rec = loop.state, loop.rec
    # every array bound once, outside the step loop: each extraction from a record is a
    # reference count taken and dropped
    x, segs, sps, vprev, stop_i = st.x, st.seg, st.sp, st.v_prev, st.stop
    reached, lapk, stuck, since, pleft = st.reached, st.lap, st.stuck, st.since, st.perturb_left
    pdir, steps, done = st.perturb_dir, st.steps, st.done
    sense, sensed, sensed_at, bases, adopted = loop.sensing, st.sensed, st.sensed_at, st.base, \
        st.adopted
    r_x, r_v, r_w, r_lam, r_mode, r_alive, r_tgt, r_s, r_cross = rec
    draws, nrow = loop.noise.draws, loop.noise.row
    tape_ok, req_kind = qreq.tape_ok, qreq.kind
    dist, nx, ny, hs, hh, out = sc.dist, sc.nx, sc.ny, sc.hs, sc.hh, sc.out
    pxy, ps, stops = path.xy, path.s, path.stops
    n_stops = stops.shape[0]
    K = obst.safety.shape[0]
    mode = lp.mode
    hold = mode == M_HOLD
    W = P.window
    look, dt = lp.look, P.dt
    end_s = path.length - P.end_tol
    while steps[k] < s_end and not done[k]:
        s = steps[k]
        X, Y, TH = x[k, 0], x[k, 1], x[k, 2]
        c, sn = math.cos(TH), math.sin(TH)
        qx, qy = X + look * c, Y + look * sn
        seg, sp, ns, ss, pl, lp_, ra = segs[k], sps[k], stop_i[k], since[k], pleft[k], \
            lapk[k], reached[k]
        cross = 0.0
        base = bases[k]
        since_path = s - adopted[k]
        if not hold:
            seg, sp, cross = path_locate(X, Y, pxy, ps, seg, sp, P.reach)
            # a stop (or the end) is passed within end_tol of it along the path, or within
            # stop_tol of it in the plane once the carrot reaches it: noise can keep the
            # body circling just beside a point it creeps up to
            close = False
            if sp >= stops[ns] - lp.carrot:
                sx, sy = path_point(pxy, ps, seg, stops[ns])
                close = math.hypot(X - sx, Y - sy) < P.stop_tol
            while ns < n_stops - 1 and (close or sp >= stops[ns] - P.end_tol):
                # a stop passed is where the projection is: past the fold, the window of the
                # next steps lies on the leg that leaves it
                if sp < stops[ns]:
                    seg, sp, cross = path_locate(X, Y, pxy, ps, seg, stops[ns], 0.0)
                ns += 1
                close = False
                # the turn in place there makes no progress: no stall until it had time
                ss = min(ss, -int(math.pi / (lp.omega_max * dt)))
            if ra < 0 and (sp >= end_s or (close and ns == n_stops - 1)):
                ra = s
            if lp_ < 0 and 0.0 <= path.lap <= sp:
                lp_ = s
        new_sense = False
        if K:
            barriers_at(qx, qy, obst, look, dist, nx, ny, hs, hh)
            if loop.motion.any:
                moved_barriers(s * dt, qx, qy, loop.motion.vel, obst, look, lp.alpha, dist,
                               nx, ny, hs, hh)
            if sense.any:
                new_sense = sense_and_mask(k, qx, qy, sense, sensed, dist, hs, hh)
        ss += 1
        stalled = False
        near = 0
        if not hold and K > 0 and ra < 0 and pl == 0 and ss > W and since_path >= W:
            for j in range(1, K):
                if hs[j] < hs[near]:
                    near = j
            stalled = base + sp - r_s[k, s - W] < P.stall and hs[near] < lp.activation
        pdx, pdy = pdir[k, 0], pdir[k, 1]
        if stalled:
            pl = W
            ss = 0
            # the tangent of the nearest barrier at q, turned toward the carrot (ties: left)
            tx, ty = path_point(pxy, ps, seg, min(sp + lp.carrot, stops[ns]))
            tgx, tgy = -ny[near], nx[near]
            sign = -1.0 if tgx * (tx - qx) + tgy * (ty - qy) < -TANGENT_TIE else 1.0
            pdx, pdy = tgx * sign, tgy * sign
        if pl > 0:
            ppx, ppy = P.delta * pdx, P.delta * pdy
        else:
            ppx = ppy = 0.0
        pl = max(pl - 1, 0)
        if hold:
            status = law(k, c, sn, qx, qy, P.hold_x, P.hold_y, ppx, ppy, lp, obst, sc, qreq)
        else:
            passed = stops[ns - 1] + 2.0 * path.step if ns > 0 else 0.0
            vn, wn = follow(X, Y, c, sn, sp, seg, stops[ns], passed, vprev[k], ra >= 0, path,
                            lp, dt)
            mx = c * vn - look * sn * wn + ppx
            my = sn * vn + look * c * wn + ppy
            status = safety_filter(k, c, sn, mx, my, lp, obst, sc, qreq)
        if status == PENDING:
            return PENDING
        # commit the step
        v, w = out[0], out[1]
        r_x[k, s, 0], r_x[k, s, 1], r_x[k, s, 2] = X, Y, TH
        r_alive[k, s] = True
        r_tgt[k, s] = seg
        r_s[k, s] = base + sp
        r_cross[k, s] = cross
        r_v[k, s], r_w[k, s], r_lam[k, s] = v, w, out[2]
        r_mode[k, s] = M_FALLBACK if out[4] != 0.0 else mode
        if out[3] != 0.0:
            st.relaxed[k] += 1
        if out[4] != 0.0:
            st.fallbacks[k] += 1
        segs[k], sps[k], stop_i[k], vprev[k] = seg, sp, ns, v
        since[k], pleft[k], lapk[k], reached[k] = ss, pl, lp_, ra
        pdir[k, 0], pdir[k, 1] = pdx, pdy
        if stalled:
            st.stalls[k] += 1
        n0 = n1 = n2 = 0.0
        if P.noisy:
            row, col = nrow[k], s - nbase
            n0, n1, n2 = draws[row, col, 0], draws[row, col, 1], draws[row, col, 2]
        x[k, 0], x[k, 1], x[k, 2] = em_step(X, Y, TH, c, sn, v, w, dt, P.sqdt, n0, n1, n2,
                                            P.sigma0, P.sigma1, P.sigma2, P.noisy)
        steps[k] = s + 1
        if not hold and ra >= 0 and s - ra >= P.hold_steps:
            done[k] = True
        S = P.stuck_steps
        event = EV_NONE
        if (not hold and ra < 0 and S > 0 and since_path >= S
                and base + sp - r_s[k, s - S] < P.stuck_progress):
            if sense.stuck_replans and not st.stuck_replanned[k] and _any_sensed(k, sense,
                                                                                  sensed):
                event = EV_STUCK
            else:
                stuck[k] = s
                done[k] = True
        tape_ok[k, 0] = tape_ok[k, 1] = -1
        req_kind[k] = REQ_NONE
        if new_sense:
            commit_sensed(k, s, qx, qy, sense, sensed, sensed_at, dist)
            event = EV_SENSED
        elif event == EV_NONE and not hold and sp < st.goal_s[k]:
            # a moving target: the arrival at its place on the path, estimated at cruise
            arrive = (s + 1) * dt + (st.goal_s[k] - sp) / P.v_est
            if not st.goal_lo[k] <= arrive <= st.goal_hi[k]:
                event = EV_TARGET
        if event != EV_NONE and not done[k]:
            st.event[k] = event
            return EVENT
    return OK


@njit(**HOT_OPTIONS)
def _any_sensed(k, sense, sensed):
    """True when rollout ``k`` has sensed an obstacle that was not on the map."""
    for j in range(sense.known.shape[0]):
        if sensed[k, j] and not sense.known[j]:
            return True
    return False


@njit(nogil=True, **JIT_OPTIONS)
def fly_serial(ids, s_end, nbase, loop, status):
    """:func:`fly_rollout` for the rollouts ``ids``, one after the other (without the GIL)."""
    sc = law_scratch(loop.obstacles.safety.shape[0], loop.qp.A.shape[1])
    for j in range(ids.shape[0]):
        status[j] = fly_rollout(ids[j], s_end, nbase, loop, sc)


@njit(**JIT_OPTIONS)
def fill_finished(steps, used, mode, st_x, seg, sp, rec, base):
    """Give the steps past each rollout's end (up to ``used``) its final state, segment and
    arc length (``base`` + ``sp``), zero inputs, lambda and cross-track, and ``mode[k]``
    (those rows are not part of the rollout)."""
    for k in range(steps.shape[0]):
        for s in range(steps[k], used):
            rec.x[k, s, 0], rec.x[k, s, 1], rec.x[k, s, 2] = st_x[k, 0], st_x[k, 1], st_x[k, 2]
            rec.v[k, s] = rec.omega[k, s] = rec.lam[k, s] = rec.cross[k, s] = 0.0
            rec.mode[k, s] = mode[k]
            rec.alive[k, s] = False
            rec.target[k, s] = seg[k]
            rec.s[k, s] = base[k] + sp[k]


class RolloutPool:
    """Runs :func:`fly_serial` on groups of rollouts, on up to ``threads`` threads (default
    ``numba.get_num_threads()``), ``chunk`` rollouts per task; a context manager that owns
    its thread pool and shuts it down on exit.

    Every rollout writes only its own rows, so the result is that of one thread.
    """

    def __init__(self, threads: int | None = None, chunk: int = CHUNK) -> None:
        self._threads = threads
        self.chunk = int(chunk)
        self._pool: ThreadPoolExecutor | None = None

    @property
    def threads(self) -> int:
        """The most threads the pool uses."""
        # asked only when needed: numba.get_num_threads() costs ~0.1 ms per call
        if self._threads is None:
            self._threads = numba.get_num_threads()
        return int(self._threads)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Shut the thread pool down (waiting for its tasks); the pool can be used again."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def run(self, ids: np.ndarray, s_end: int, nbase: int, loop) -> np.ndarray:
        """Run the rollouts ``ids`` of ``loop`` up to step ``s_end`` (noise block starting
        at ``nbase``); return their statuses (OK or PENDING)."""
        status = np.empty(len(ids), dtype=np.int64)
        tasks = -(-len(ids) // self.chunk)
        threads = min(self.threads, tasks) if tasks > 1 else 1
        if threads < 2:
            fly_serial(ids, s_end, nbase, loop, status)
            return status
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="ltlplan-fly")
        c = self.chunk
        tasks = [self._pool.submit(fly_serial, ids[a:a + c], s_end, nbase, loop, status[a:a + c])
                 for a in range(0, len(ids), c)]
        for task in tasks:
            task.result()
        return status

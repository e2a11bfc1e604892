"""The compiled rollout loop: one rollout's steps, rollouts in series, on a thread pool.

Each rollout writes only its own rows of the :class:`~ltlplan.sim.records.Loop`, so the
results do not depend on how rollouts are grouped or on the number of threads. A step that
needs an answer it does not have (a QP for a backend outside the loop, a region test on a
polygon's boundary) writes a request and returns ``PENDING`` before changing any state; the
caller answers it and runs the rollout again, which redoes the step up to the same question
and takes the answer from the tape. A step's tape is cleared when the step is committed.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import Self

import numba
import numpy as np
from numba import njit

from ltlplan.control.kernels import law
from ltlplan.control.modes import M_FALLBACK, M_HOLD
from ltlplan.control.records import OK, PENDING, REQ_NONE, law_scratch
from ltlplan.geometry.compiled import HOT_OPTIONS, JIT_OPTIONS, barriers_at, region_contains
from ltlplan.sim.unicycle import em_step

#: Rollouts per task when a :class:`RolloutPool` spreads them over threads.
CHUNK = 64
#: A stall perturbation turns left unless the target lies this far (m^2) to the right.
TANGENT_TIE = 1e-9


@njit(**HOT_OPTIONS)
def _body_inside(k, ti, bx, by, loop):
    """1 if the body is in every region target ``ti`` asks it to enter, 0 if not, -1 (after
    writing a request) when a polygon test is undecided and no answer is taped."""
    fl, rq = loop.flight, loop.region_req
    for e in range(fl.ptr[ti], fl.ptr[ti + 1]):
        r = fl.region[e]
        res = region_contains(r, bx, by, loop.regions, loop.params.band)
        if res < 0:
            res = rq.answers[k, r]
            if res < 0:
                rq.region[k] = r
                rq.point[k, 0], rq.point[k, 1] = bx, by
                return -1
        if res == 0:
            return 0
    return 1


@njit(**HOT_OPTIONS)
def fly_rollout(k, s_end, nbase, loop, sc):
    """Run rollout ``k`` from its current step up to ``s_end`` (or its end); OK or PENDING.

    One step: record the state; advance through every target already within tolerance of
    the look-ahead point (a goal target only once the body is inside its regions); detect a
    stall over the last window and start a tangential perturbation; the control law; the
    unicycle step with this step's noise (``noise.draws[noise.row[k], step - nbase]``); end
    the run ``hold_steps`` after the last target. Nothing is written before the step's
    questions are answered, so a PENDING step is redone from scratch. ``sc`` is the law's
    :class:`~ltlplan.control.records.LawScratch`.
    """
    P, lp, obst, qreq = loop.params, loop.law, loop.obstacles, loop.qp
    st, rec = loop.state, loop.rec
    # every array bound once, outside the step loop: each extraction from a record is a
    # reference count taken and dropped
    x, tgt, since, pleft, lapk, reached = st.x, st.target, st.since, st.perturb_left, st.lap, \
        st.reached
    pdir, hist, steps, done = st.perturb_dir, st.history, st.steps, st.done
    r_x, r_v, r_w, r_lam, r_mode, r_alive, r_tgt = rec
    draws, nrow = loop.noise.draws, loop.noise.row
    tape_ok, req_kind = qreq.tape_ok, qreq.kind
    answers, req_region = loop.region_req.answers, loop.region_req.region
    dist, nx, ny, hs, hh, out = sc.dist, sc.nx, sc.ny, sc.hs, sc.hh, sc.out
    targets = loop.flight.targets
    K = obst.safety.shape[0]
    mode = lp.mode
    hold = mode == M_HOLD
    W = P.window
    T = P.n_targets
    n_enter = P.n_enter
    lap_start = P.lap
    tol, look, dt = P.tol, lp.look, P.dt
    slot = steps[k] % (W + 1)
    while steps[k] < s_end and not done[k]:
        s = steps[k]
        X, Y, TH = x[k, 0], x[k, 1], x[k, 2]
        c, sn = math.cos(TH), math.sin(TH)
        qx, qy = X + look * c, Y + look * sn
        idx, ss, pl, lp_, ra = tgt[k], since[k], pleft[k], lapk[k], reached[k]
        advanced = False
        if hold:
            tx, ty = P.hold_x, P.hold_y
            dist_t = math.hypot(qx - tx, qy - ty)
        else:
            while True:
                ti = min(idx, T - 1)
                tx, ty = targets[ti, 0], targets[ti, 1]
                dist_t = math.hypot(qx - tx, qy - ty)
                close = dist_t < tol
                if close and n_enter > 0:
                    res = _body_inside(k, min(idx, n_enter - 1), X, Y, loop)
                    if res < 0:
                        return PENDING
                    close = res == 1
                if not (close and idx < T - 1):
                    break
                idx += 1
                advanced = True
                ss = 0
                pl = 0
                if lap_start >= 0 and idx == lap_start + 1 and lp_ < 0:
                    lp_ = s
            if idx == T - 1 and close and ra < 0:
                ra = s
        # the ring slot of this step is s mod (W + 1), the oldest entry the next one
        oldest_slot = slot + 1 if slot < W else 0
        oldest = math.nan if advanced else hist[k, oldest_slot]
        ss += 1
        stalled = (ss > W and oldest - dist_t < P.stall and dist_t >= tol and pl == 0
                   and ra < 0 and not hold and K > 0)
        pdx, pdy = pdir[k, 0], pdir[k, 1]
        if stalled:
            pl = W
            ss = 0
            # the tangent of the nearest barrier at q, turned toward the target (ties: left)
            barriers_at(qx, qy, obst, look, dist, nx, ny, hs, hh)
            near = 0
            for j in range(1, K):
                if hs[j] < hs[near]:
                    near = j
            tgx, tgy = -ny[near], nx[near]
            sign = -1.0 if tgx * (tx - qx) + tgy * (ty - qy) < -TANGENT_TIE else 1.0
            pdx, pdy = tgx * sign, tgy * sign
        if pl > 0:
            ppx, ppy = P.delta * pdx, P.delta * pdy
        else:
            ppx = ppy = 0.0
        pl = max(pl - 1, 0)
        if K:
            barriers_at(qx, qy, obst, look, dist, nx, ny, hs, hh)
        if law(k, c, sn, qx, qy, tx, ty, ppx, ppy, lp, obst, sc, qreq) == PENDING:
            return PENDING
        # commit the step
        v, w = out[0], out[1]
        r_x[k, s, 0], r_x[k, s, 1], r_x[k, s, 2] = X, Y, TH
        r_alive[k, s] = True
        r_tgt[k, s] = idx
        r_v[k, s], r_w[k, s], r_lam[k, s] = v, w, out[2]
        r_mode[k, s] = M_FALLBACK if out[4] != 0.0 else mode
        if out[3] != 0.0:
            st.relaxed[k] += 1
        if out[4] != 0.0:
            st.fallbacks[k] += 1
        tgt[k], since[k], pleft[k], lapk[k], reached[k] = idx, ss, pl, lp_, ra
        pdir[k, 0], pdir[k, 1] = pdx, pdy
        if stalled:
            st.stalls[k] += 1
        if stalled or advanced:
            hist[k, :] = math.nan
        if not stalled:
            hist[k, slot] = dist_t
        n0 = n1 = n2 = 0.0
        if P.noisy:
            row, col = nrow[k], s - nbase
            n0, n1, n2 = draws[row, col, 0], draws[row, col, 1], draws[row, col, 2]
        x[k, 0], x[k, 1], x[k, 2] = em_step(X, Y, TH, c, sn, v, w, dt, P.sqdt, n0, n1, n2,
                                            P.sigma0, P.sigma1, P.sigma2, P.noisy)
        steps[k] = s + 1
        slot = oldest_slot
        if not hold and ra >= 0 and s - ra >= P.hold_steps:
            done[k] = True
        tape_ok[k, 0] = tape_ok[k, 1] = -1
        for r in range(answers.shape[1]):
            answers[k, r] = -1
        req_kind[k] = REQ_NONE
        req_region[k] = -1
    return OK


@njit(nogil=True, **JIT_OPTIONS)
def fly_serial(ids, s_end, nbase, loop, status):
    """:func:`fly_rollout` for the rollouts ``ids``, one after the other (without the GIL)."""
    sc = law_scratch(loop.obstacles.safety.shape[0], loop.qp.A.shape[1])
    for j in range(ids.shape[0]):
        status[j] = fly_rollout(ids[j], s_end, nbase, loop, sc)


@njit(**JIT_OPTIONS)
def fill_finished(steps, used, mode, st_x, tidx, rec):
    """Give the steps past each rollout's end (up to ``used``) its final state and target,
    zero inputs and lambda, and the law's mode (those rows are not part of the rollout)."""
    for k in range(steps.shape[0]):
        for s in range(steps[k], used):
            rec.x[k, s, 0], rec.x[k, s, 1], rec.x[k, s, 2] = st_x[k, 0], st_x[k, 1], st_x[k, 2]
            rec.v[k, s] = rec.omega[k, s] = rec.lam[k, s] = 0.0
            rec.mode[k, s] = mode
            rec.alive[k, s] = False
            rec.target[k, s] = tidx[k]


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

"""Compiled (numba) kernels of the closed loop: the one implementation of the control law,
the exact small-QP solver, the max-min-rate fallback, the unicycle step and the per-step
bookkeeping of a rollout.

Everything here works on one item (one QP, one rollout) at a time in plain loops; the batch
entry points loop over items, and :func:`run_rollouts` spreads rollouts over threads (the
compiled loop runs without the GIL). Each rollout writes only its own rows, so the results do
not depend on the number of threads.

The control law can hand its QPs to an outside solver (``backend="cvxpy"``) without a second
implementation of the law: a step that needs an answer it does not have writes a *request*
(the QP's rows, or a region-containment question the compiled test cannot decide) and returns
``PENDING`` before changing any state; the caller answers it (into the rollout's *tape*) and
runs the rollout again, which redoes the step, deterministically, up to the same question and
takes the answer from the tape. A step's tape is cleared when the step is committed.

Calling conventions: obstacles are segment arrays (a point obstacle is one degenerate
segment), parameters are packed into a float vector ``fp`` and an integer vector ``ip``
indexed by the ``P_*`` and ``I_*`` constants. See :mod:`ltlplan.control.controller` and
:func:`ltlplan.sim.simulate.fly` for the Python side.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

# error_model="numpy": divisions by zero give inf/NaN instead of raising; no fastmath, so that
# IEEE semantics (NaN comparisons, no reassociation) are those of the numpy formulas.
_OPTS = {"cache": True, "error_model": "numpy"}
# Functions that allocate nothing are compiled without reference counting: with it, every
# call increfs and decrefs each array argument atomically, which cost the control law
# (~30 arrays) ~0.6 us per call -- more than all its arithmetic.
_HOT = {**_OPTS, "_nrt": False}

# The solver's pieces get explicit signatures: numba would otherwise compile one version per
# pattern of literal integers at their call sites (a dozen of _candidate), which cost more
# compile time than all the rest.
_I, _F = types.int64, types.float64
_F1, _F2 = types.float64[::1], types.float64[:, ::1]
_CANDIDATE_SIG = types.Tuple((_F, _I, _F, _F, _F))(_I, _I, _I, _I, _I, _I, _F, _F, _F, _F2, _F1,
                                                  _F1, _F, _F)
_QP_ITEM_SIG = types.boolean(_I, _I, _F1, _F2, _F1, _F1, _F, _F2, _F1, _F1, _F1, _F2, _F1)

# --- constants of the QP solver and the max-min LP (see ltlplan.control.qp) ---------------
DEGENERATE = 1e-10
ROUNDING = 64 * float(np.finfo(float).eps)
BOX_SLACK = 1e-9
TIE = 1e-13

# --- statuses, requests, modes ------------------------------------------------------------
OK, PENDING = 0, 1
REQ_NONE, REQ_HARD, REQ_RELAXED, REQ_REGION = 0, 1, 2, 3
M_NOMINAL, M_RELAXED, M_HOLD, M_FALLBACK = 0, 1, 2, 3

# --- float parameters (fp) ----------------------------------------------------------------
P_LOOK = 0  # the law's look-ahead distance l
P_VMAX = 1
P_WMAX = 2
P_ALPHA = 3
P_RHO = 4
P_KATTR = 5
P_ETA = 6
P_INFL = 7
P_K1 = 8
P_K2 = 9
P_ACT = 10  # activation distance (mu_max + rho) / alpha
P_QPTOL = 11
P_DT = 12
P_TOL = 13  # waypoint tolerance
P_STALL = 14  # stall distance
P_DELTA = 15
P_SQDT = 16
P_SIG0 = 17
P_SIG1 = 18
P_SIG2 = 19
P_BAND = 20  # relative width of the undecided band around polygon boundaries
P_FLOOK = 21  # the look-ahead distance of the bookkeeping (the workspace's vehicle)
P_HOLDX = 22
P_HOLDY = 23
N_FP = 24

# --- integer parameters (ip) --------------------------------------------------------------
I_MODE = 0  # M_NOMINAL, M_RELAXED or M_HOLD
I_SMOOTH = 1
I_EXT = 2  # 1: QPs are answered from outside (the tape)
I_WINDOW = 3
I_HOLDSTEPS = 4
I_NTARGETS = 5
I_LAP = 6  # index of the target opening the last lap, -1 if none
I_NENTER = 7  # len(fp.enter); 0 means no containment rule
I_NOISY = 8
N_IP = 9

# region kinds
R_DISC, R_RECT, R_POLYGON, R_PYTHON = 0, 1, 2, 3


# ============================================================== the exact small-QP solver


@njit(_CANDIDATE_SIG, **_HOT)
def _candidate(n, m, k, i0, i1, i2, y0, y1, y2, A, b, bsc, tol, bound):
    """Project (y0, y1, y2) onto the face {A_i . y = b_i, i in (i0, i1, i2)[:k]} of unit rows.

    Returns (obj, status, Y0, Y1, Y2): obj the squared distance (inf where the face is
    unusable: rows dependent to within DEGENERATE or a right-hand side infinite), status 0 if
    the candidate is rejected (obj >= bound, a negative multiplier, a row violated beyond tol),
    1 if feasible within tol only, 2 if feasible to rounding.
    """
    Y0, Y1, Y2 = y0, y1, y2
    l0 = l1 = l2 = 0.0
    volume = 1.0
    rfin = True
    rmax = 0.0
    if k == 1:
        a0, a1, a2 = A[i0, 0], A[i0, 1], A[i0, 2]
        r0 = b[i0]
        if n == 1:
            l0 = a0 * y0 - r0
            Y0 = y0 - a0 * l0
        elif n == 2:
            l0 = a0 * y0 + a1 * y1 - r0
            Y0 = y0 - a0 * l0
            Y1 = y1 - a1 * l0
        else:
            l0 = a0 * y0 + a1 * y1 + a2 * y2 - r0
            Y0 = y0 - a0 * l0
            Y1 = y1 - a1 * l0
            Y2 = y2 - a2 * l0
        volume = 1.0 if (a0 != 0.0 or a1 != 0.0 or a2 != 0.0) else 0.0
        rfin = math.isfinite(r0)
        rmax = abs(r0)
    elif k == 2 and n == 2:
        a1x, a1y, a2x, a2y = A[i0, 0], A[i0, 1], A[i1, 0], A[i1, 1]
        r0, r1 = b[i0], b[i1]
        det = a1x * a2y - a1y * a2x
        volume = abs(det)
        if not volume > DEGENERATE:
            det = 1.0
        Y0 = (r0 * a2y - r1 * a1y) / det
        Y1 = (a1x * r1 - a2x * r0) / det
        vx, vy = y0 - Y0, y1 - Y1
        l0 = (vx * a2y - vy * a2x) / det
        l1 = (a1x * vy - a1y * vx) / det
        rfin = math.isfinite(r0) and math.isfinite(r1)
        rmax = max(abs(r0), abs(r1))
    elif k == 2:
        # the line a1.y = r1, a2.y = r2 in 3-D: a point on it via cross products, then project
        p0, p1, p2 = A[i0, 0], A[i0, 1], A[i0, 2]
        q0, q1, q2 = A[i1, 0], A[i1, 1], A[i1, 2]
        r0, r1 = b[i0], b[i1]
        d0, d1, d2 = p1 * q2 - p2 * q1, p2 * q0 - p0 * q2, p0 * q1 - p1 * q0
        dd = d0 * d0 + d1 * d1 + d2 * d2
        volume = math.sqrt(dd)
        if not volume > DEGENERATE:
            dd = 1.0
        u0, u1, u2 = q1 * d2 - q2 * d1, q2 * d0 - q0 * d2, q0 * d1 - q1 * d0  # a2 x d
        w0, w1, w2 = d1 * p2 - d2 * p1, d2 * p0 - d0 * p2, d0 * p1 - d1 * p0  # d x a1
        c0 = (r0 * u0 + r1 * w0) / dd
        c1 = (r0 * u1 + r1 * w1) / dd
        c2 = (r0 * u2 + r1 * w2) / dd
        t = (d0 * (y0 - c0) + d1 * (y1 - c1) + d2 * (y2 - c2)) / dd
        Y0, Y1, Y2 = c0 + d0 * t, c1 + d1 * t, c2 + d2 * t
        v0, v1, v2 = y0 - Y0, y1 - Y1, y2 - Y2
        cc = p0 * q0 + p1 * q1 + p2 * q2
        g1 = p0 * v0 + p1 * v1 + p2 * v2
        g2 = q0 * v0 + q1 * v1 + q2 * v2
        l0 = (g1 - cc * g2) / dd
        l1 = (g2 - cc * g1) / dd
        rfin = math.isfinite(r0) and math.isfinite(r1)
        rmax = max(abs(r0), abs(r1))
    elif k == 3:
        p0, p1, p2 = A[i0, 0], A[i0, 1], A[i0, 2]
        q0, q1, q2 = A[i1, 0], A[i1, 1], A[i1, 2]
        s0, s1, s2 = A[i2, 0], A[i2, 1], A[i2, 2]
        r0, r1, r2 = b[i0], b[i1], b[i2]
        na0, na1, na2 = q1 * s2 - q2 * s1, q2 * s0 - q0 * s2, q0 * s1 - q1 * s0  # a2 x a3
        nb0, nb1, nb2 = s1 * p2 - s2 * p1, s2 * p0 - s0 * p2, s0 * p1 - s1 * p0  # a3 x a1
        nc0, nc1, nc2 = p1 * q2 - p2 * q1, p2 * q0 - p0 * q2, p0 * q1 - p1 * q0  # a1 x a2
        det = p0 * na0 + p1 * na1 + p2 * na2
        volume = abs(det)
        if not volume > DEGENERATE:
            det = 1.0
        Y0 = (r0 * na0 + r1 * nb0 + r2 * nc0) / det
        Y1 = (r0 * na1 + r1 * nb1 + r2 * nc1) / det
        Y2 = (r0 * na2 + r1 * nb2 + r2 * nc2) / det
        v0, v1, v2 = y0 - Y0, y1 - Y1, y2 - Y2
        l0 = (v0 * na0 + v1 * na1 + v2 * na2) / det
        l1 = (v0 * nb0 + v1 * nb1 + v2 * nb2) / det
        l2 = (v0 * nc0 + v1 * nc1 + v2 * nc2) / det
        rfin = math.isfinite(r0) and math.isfinite(r1) and math.isfinite(r2)
        rmax = max(abs(r0), abs(r1), abs(r2))
    if not (volume > DEGENERATE and rfin):
        return math.inf, 0, Y0, Y1, Y2
    e0, e1, e2 = Y0 - y0, Y1 - y1, Y2 - y2
    obj = e0 * e0
    if n > 1:
        obj += e1 * e1
    if n > 2:
        obj += e2 * e2
    if not math.isfinite(obj):
        return math.inf, 0, Y0, Y1, Y2
    if not obj < bound:
        return obj, 0, Y0, Y1, Y2
    # the optimum projects onto a face with multipliers >= 0
    big = max(abs(Y0), abs(y0))
    top = abs(Y0)
    if n > 1:
        big = max(big, abs(Y1), abs(y1))
        top = max(top, abs(Y1))
    if n > 2:
        big = max(big, abs(Y2), abs(y2))
        top = max(top, abs(Y2))
    floor = -tol * (1.0 + big)
    if k >= 1 and not l0 >= floor:
        return obj, 0, Y0, Y1, Y2
    if k >= 2 and not l1 >= floor:
        return obj, 0, Y0, Y1, Y2
    if k >= 3 and not l2 >= floor:
        return obj, 0, Y0, Y1, Y2
    size = 1.0 + top
    # what rounding alone can put into a residual: evaluating it, plus the forward error of
    # Y, which grows like 1/volume^2 as rows get parallel
    r_size = max(size, rmax)
    vol = max(volume, DEGENERATE)
    rounding = ROUNDING * (size + r_size) / (vol * vol)
    exact = True
    for i in range(m):
        resid = A[i, 0] * Y0
        if n > 1:
            resid += A[i, 1] * Y1
        if n > 2:
            resid += A[i, 2] * Y2
        resid -= b[i]
        if not resid <= tol * (size + bsc[i]):
            return obj, 0, Y0, Y1, Y2
        if exact and not resid <= rounding + ROUNDING * bsc[i]:
            exact = False
    return obj, 2 if exact else 1, Y0, Y1, Y2


@njit(_QP_ITEM_SIG, **_HOT)
def qp_item(n, m, x0, A, b, w, tol, An, bn, bsc, obj1, obj2, xout):
    """Solve min sum_j w_j (x_j - x0_j)^2 s.t. A[:m, :n] x <= b[:m] exactly; n <= 3.

    ``An`` (>= m, 3), ``bn``, ``bsc``, ``obj1`` (>= m) and ``obj2`` (>= m, >= m) are scratch.
    Writes the minimiser into ``xout[:n]`` (NaN if infeasible) and returns feasibility.

    In y = sqrt(w) x the problem is the Euclidean projection of y0 onto a polytope; the
    optimum is the projection onto the affine hull of some independent set of at most n
    rows, so every such set is tried (lexicographically, level by level), keeping the
    closest projection with non-negative multipliers that satisfies every row -- preferring
    candidates feasible to rounding over those feasible only within ``tol``. A face's
    distance bounds those of the faces inside it, so faces that cannot beat the best
    candidate of the previous levels are skipped.
    """
    s0 = math.sqrt(w[0])
    s1 = math.sqrt(w[1]) if n > 1 else 1.0
    s2 = math.sqrt(w[2]) if n > 2 else 1.0
    y0 = x0[0] * s0
    y1 = x0[1] * s1 if n > 1 else 0.0
    y2 = x0[2] * s2 if n > 2 else 0.0
    for i in range(m):
        a0 = A[i, 0] / s0
        a1 = A[i, 1] / s1 if n > 1 else 0.0
        a2 = A[i, 2] / s2 if n > 2 else 0.0
        amax = max(abs(a0), abs(a1), abs(a2))
        if amax > 0.0:
            # max-abs pre-scaling keeps the norm from underflowing on tiny rows
            a0, a1, a2 = a0 / amax, a1 / amax, a2 / amax
            bs = b[i] / amax
            norm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            An[i, 0], An[i, 1], An[i, 2] = a0 / norm, a1 / norm, a2 / norm
            bn[i] = bs / norm
        else:
            # a zero row keeps its raw b, so that "0 <= b" is judged on the caller's scale
            An[i, 0] = An[i, 1] = An[i, 2] = 0.0
            bn[i] = b[i]
        # an infinite |b| must not loosen the tolerance into accepting everything
        bsc[i] = abs(bn[i]) if math.isfinite(bn[i]) else 0.0

    best = math.inf
    loose = math.inf
    b0 = b1 = b2 = math.nan
    c0 = c1 = c2 = math.nan
    # level 0: y0 itself
    obj, st, Y0, Y1, Y2 = _candidate(n, m, 0, 0, 0, 0, y0, y1, y2, An, bn, bsc, tol, math.inf)
    obj0 = obj
    if st == 2:
        best, b0, b1, b2 = obj, Y0, Y1, Y2
    if st >= 1:
        loose, c0, c1, c2 = obj, Y0, Y1, Y2
    # level 1
    if n >= 1 and m >= 1 and obj0 < best:
        start = best
        for i in range(m):
            if obj0 < start:
                obj, st, Y0, Y1, Y2 = _candidate(n, m, 1, i, 0, 0, y0, y1, y2, An, bn, bsc,
                                                 tol, start)
                obj1[i] = obj
                if st == 2 and obj < best:
                    best, b0, b1, b2 = obj, Y0, Y1, Y2
                if st >= 1 and obj < loose:
                    loose, c0, c1, c2 = obj, Y0, Y1, Y2
            else:
                obj1[i] = obj0
        # level 2
        if n >= 2 and m >= 2:
            start = best
            for i in range(m):
                for j in range(i + 1, m):
                    bound = max(obj1[i], obj1[j])
                    if bound < start:
                        obj, st, Y0, Y1, Y2 = _candidate(n, m, 2, i, j, 0, y0, y1, y2, An, bn,
                                                         bsc, tol, start)
                        obj2[i, j] = obj
                        if st == 2 and obj < best:
                            best, b0, b1, b2 = obj, Y0, Y1, Y2
                        if st >= 1 and obj < loose:
                            loose, c0, c1, c2 = obj, Y0, Y1, Y2
                    else:
                        obj2[i, j] = bound
            # level 3
            if n >= 3 and m >= 3:
                start = best
                for i in range(m):
                    for j in range(i + 1, m):
                        if not obj2[i, j] < start:
                            continue
                        for l in range(j + 1, m):
                            bound = max(obj2[i, j], obj2[i, l], obj2[j, l])
                            if bound < start:
                                obj, st, Y0, Y1, Y2 = _candidate(n, m, 3, i, j, l, y0, y1, y2,
                                                                 An, bn, bsc, tol, start)
                                if st == 2 and obj < best:
                                    best, b0, b1, b2 = obj, Y0, Y1, Y2
                                if st >= 1 and obj < loose:
                                    loose, c0, c1, c2 = obj, Y0, Y1, Y2
    if not math.isfinite(best):
        # a candidate feasible only within tol can undercut the optimum from a nearby face;
        # it is only the answer when no candidate is feasible to rounding
        best, b0, b1, b2 = loose, c0, c1, c2
    feasible = math.isfinite(best)
    if not feasible:
        b0 = b1 = b2 = math.nan
    xout[0] = b0 / s0
    if n > 1:
        xout[1] = b1 / s1
    if n > 2:
        xout[2] = b2 / s2
    return feasible


@njit(**_OPTS)
def qp_batch(x0, A, b, w, tol, x, feasible):
    """Solve a batch: x0 (B, n), A (B, m, n), b (B, m), w (n,); writes x (B, n), feasible."""
    B, n = x0.shape
    m = A.shape[1]
    mm = max(m, 1)
    An = np.empty((mm, 3))
    bn = np.empty(mm)
    bsc = np.empty(mm)
    obj1 = np.empty(mm)
    obj2 = np.empty((mm, mm))
    xout = np.empty(3)
    Ai = np.zeros((mm, 3))
    for it in range(B):
        for i in range(m):
            for j in range(n):
                Ai[i, j] = A[it, i, j]
        feasible[it] = qp_item(n, m, x0[it], Ai, b[it], w, tol, An, bn, bsc, obj1, obj2, xout)
        for j in range(n):
            x[it, j] = xout[j]


# ================================================================ the max-min-rate LP


@njit(**_HOT)
def _mm_value(u0, u1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p):
    """A phase-1 candidate: (smallest rate, or -inf outside the box; clipped u)."""
    inside = (u0 >= lo0 - sl0) and (u0 <= hi0 + sl0) and (u1 >= lo1 - sl1) and (u1 <= hi1 + sl1)
    if not inside:
        u0, u1 = lo0, lo1
    u0 = min(max(u0, lo0), hi0)
    u1 = min(max(u1, lo1), hi1)
    if not inside:
        return -math.inf, u0, u1
    val = A[0, 0] * u0 + A[0, 1] * u1 + c[0]
    for r in range(1, p):
        val = min(val, A[r, 0] * u0 + A[r, 1] * u1 + c[r])
    return val, u0, u1


@njit(**_HOT)
def _mm_norm(u0, u1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p, level):
    """A phase-2 candidate: (squared norm, or inf unless in the box at rates >= level; u)."""
    ok = (u0 >= lo0 - sl0) and (u0 <= hi0 + sl0) and (u1 >= lo1 - sl1) and (u1 <= hi1 + sl1)
    if not ok:
        u0, u1 = lo0, lo1
    u0 = min(max(u0, lo0), hi0)
    u1 = min(max(u1, lo1), hi1)
    if not ok:
        return math.inf, u0, u1
    for r in range(p):
        if not A[r, 0] * u0 + A[r, 1] * u1 + c[r] >= level:
            return math.inf, u0, u1
    return u0 * u0 + u1 * u1, u0, u1


@njit(**_HOT)
def max_min_item(p, A, c, lo0, lo1, hi0, hi1):
    """The input u in the box maximising min_r (A[r] . u + c[r]); least-norm among maximisers.

    Evaluates every vertex of the LP's feasible region (box corners, two rate planes meeting
    on a box edge, three meeting inside), then the least-norm point of the optimal set among
    0, the feet of 0 on its edge lines and its vertices.
    """
    sl0 = BOX_SLACK * (1.0 + abs(lo0) + abs(hi0))
    sl1 = BOX_SLACK * (1.0 + abs(lo1) + abs(hi1))
    top, pu0, pu1 = _mm_value(lo0, lo1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p)
    for cu0, cu1 in ((lo0, hi1), (hi0, lo1), (hi0, hi1)):
        val, u0, u1 = _mm_value(cu0, cu1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p)
        if val > top:
            top, pu0, pu1 = val, u0, u1
    # a_i.u + c_i = a_j.u + c_j, met on each box edge
    for g in range(4):
        for i in range(p):
            for j in range(i + 1, p):
                D0, D1 = A[i, 0] - A[j, 0], A[i, 1] - A[j, 1]
                e = c[j] - c[i]
                if g < 2:
                    v0 = lo0 if g == 0 else hi0
                    u0, u1 = v0, (e - D0 * v0) / D1
                else:
                    v1 = lo1 if g == 2 else hi1
                    u0, u1 = (e - D1 * v1) / D0, v1
                val, u0, u1 = _mm_value(u0, u1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p)
                if val > top:
                    top, pu0, pu1 = val, u0, u1
    for i in range(p):
        for j in range(i + 1, p):
            for k in range(j + 1, p):
                P0, P1 = A[i, 0] - A[j, 0], A[i, 1] - A[j, 1]
                Q0, Q1 = A[i, 0] - A[k, 0], A[i, 1] - A[k, 1]
                e1, e2 = c[j] - c[i], c[k] - c[i]
                det = P0 * Q1 - P1 * Q0
                val, u0, u1 = _mm_value((e1 * Q1 - e2 * P1) / det, (P0 * e2 - Q0 * e1) / det,
                                        lo0, lo1, hi0, hi1, sl0, sl1, A, c, p)
                if val > top:
                    top, pu0, pu1 = val, u0, u1
    # least-norm point of the optimal set {u in box : a_i.u + c_i >= top}
    reach = max(abs(lo0), abs(lo1)) + max(abs(hi0), abs(hi1))
    cmax = 0.0
    amax = 0.0
    for r in range(p):
        cmax = max(cmax, abs(c[r]))
        amax = max(amax, abs(A[r, 0]) + abs(A[r, 1]))
    level = top - TIE * (1.0 + abs(top) + (cmax + amax * reach))
    best, bu0, bu1 = pu0 * pu0 + pu1 * pu1, pu0, pu1
    nrm, u0, u1 = _mm_norm(0.0, 0.0, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p, level)
    if nrm < best:
        best, bu0, bu1 = nrm, u0, u1
    for i in range(p):
        a0, a1 = A[i, 0], A[i, 1]
        foot = (top - c[i]) / (a0 * a0 + a1 * a1)
        nrm, u0, u1 = _mm_norm(a0 * foot, a1 * foot, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p,
                               level)
        if nrm < best:
            best, bu0, bu1 = nrm, u0, u1
    for cu0, cu1 in ((lo0, 0.0), (hi0, 0.0), (0.0, lo1), (0.0, hi1),
                     (lo0, lo1), (lo0, hi1), (hi0, lo1), (hi0, hi1)):
        nrm, u0, u1 = _mm_norm(cu0, cu1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p, level)
        if nrm < best:
            best, bu0, bu1 = nrm, u0, u1
    for g in range(4):
        for i in range(p):
            a0, a1 = A[i, 0], A[i, 1]
            gi = top - c[i]
            if g < 2:
                v0 = lo0 if g == 0 else hi0
                u0, u1 = v0, (gi - a0 * v0) / a1
            else:
                v1 = lo1 if g == 2 else hi1
                u0, u1 = (gi - a1 * v1) / a0, v1
            nrm, u0, u1 = _mm_norm(u0, u1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p, level)
            if nrm < best:
                best, bu0, bu1 = nrm, u0, u1
    for i in range(p):
        for j in range(i + 1, p):
            gi, gj = top - c[i], top - c[j]
            det = A[i, 0] * A[j, 1] - A[i, 1] * A[j, 0]
            nrm, u0, u1 = _mm_norm((gi * A[j, 1] - gj * A[i, 1]) / det,
                                   (A[i, 0] * gj - A[j, 0] * gi) / det,
                                   lo0, lo1, hi0, hi1, sl0, sl1, A, c, p, level)
            if nrm < best:
                best, bu0, bu1 = nrm, u0, u1
    return bu0, bu1


@njit(**_OPTS)
def max_min_batch(A, c, lo, hi, out):
    """Batch of :func:`max_min_item`: A (B, p, 2), c (B, p), lo/hi (B, 2); writes out (B, 2)."""
    B, p = c.shape
    for it in range(B):
        out[it, 0], out[it, 1] = max_min_item(p, A[it], c[it], lo[it, 0], lo[it, 1],
                                              hi[it, 0], hi[it, 1])


# ================================================================ geometry


@njit(**_HOT)
def barriers_at(qx, qy, seg, optr, opoint, obs, look, dist, nx, ny, hs, hh):
    """Distances to every obstacle's core at q, unit gradients, and the two barrier values.

    Obstacle j owns segments ``seg[optr[j]:optr[j + 1]]`` (rows ax, ay, bx, by); a point
    obstacle (``opoint[j]``) has one, degenerate. The gradient at a polyline's joint is that
    of the first nearest segment, as in :meth:`ltlplan.geometry.Obstacle.distance_and_normal`;
    at the core itself it is (1, 0). ``obs[j]`` = (safety radius, hard radius, soft flag).
    """
    for j in range(obs.shape[0]):
        e = optr[j]
        if opoint[j]:
            dx, dy = qx - seg[e, 0], qy - seg[e, 1]
            d = math.sqrt(dx * dx + dy * dy)
        else:
            best = math.inf
            cx0 = cy0 = 0.0
            for e in range(optr[j], optr[j + 1]):
                ax, ay = seg[e, 0], seg[e, 1]
                abx, aby = seg[e, 2] - ax, seg[e, 3] - ay
                t = ((qx - ax) * abx + (qy - ay) * aby) / (abx * abx + aby * aby)
                t = min(max(t, 0.0), 1.0)
                cx, cy = ax + t * abx, ay + t * aby
                dd = math.hypot(qx - cx, qy - cy)
                if dd < best:
                    best, cx0, cy0 = dd, cx, cy
            dx, dy = qx - cx0, qy - cy0
            d = math.hypot(dx, dy)
        dist[j] = d
        if d > 0.0:
            nx[j], ny[j] = dx / d, dy / d
        else:
            nx[j], ny[j] = 1.0, 0.0
        hs[j] = d - (obs[j, 0] + look)
        hh[j] = d - (obs[j, 1] + look)


@njit(**_OPTS)
def barriers_batch(q, seg, optr, opoint, obs, look, dist, normal, hs, hh):
    """Batch of :func:`barriers_at` over points q (N, 2); writes (N, K) arrays, normal (N, K, 2)."""
    K = obs.shape[0]
    nx = np.empty(K)
    ny = np.empty(K)
    for i in range(q.shape[0]):
        barriers_at(q[i, 0], q[i, 1], seg, optr, opoint, obs, look, dist[i], nx, ny, hs[i],
                    hh[i])
        for j in range(K):
            normal[i, j, 0] = nx[j]
            normal[i, j, 1] = ny[j]


@njit(**_HOT)
def region_contains(r, px, py, rkind, rdat, rptr, redges, band):
    """1 if the closed region r holds (px, py), 0 if not, -1 if this test cannot decide.

    Discs and rectangles are decided exactly as :mod:`ltlplan.geometry` does. A polygon
    (rings as edges ``redges[rptr[r]:rptr[r + 1]]``) is decided by even-odd ray crossing
    when the point is farther than ``band * (1 + scale)`` from every edge -- there the
    crossing test is exact, since the ray meets an edge at least that far from the point and
    rounding moves the crossing by ~1e-15 * scale; closer to the boundary it answers -1.
    """
    kind = rkind[r]
    if kind == R_DISC:
        return 1 if math.hypot(px - rdat[r, 0], py - rdat[r, 1]) <= rdat[r, 2] else 0
    if kind == R_RECT:
        inside = rdat[r, 0] <= px <= rdat[r, 2] and rdat[r, 1] <= py <= rdat[r, 3]
        return 1 if inside else 0
    if kind != R_POLYGON:
        return -1
    width = band * (1.0 + rdat[r, 0])
    inside = False
    for e in range(rptr[r], rptr[r + 1]):
        ax, ay, bx, by = redges[e, 0], redges[e, 1], redges[e, 2], redges[e, 3]
        abx, aby = bx - ax, by - ay
        den = abx * abx + aby * aby
        t = ((px - ax) * abx + (py - ay) * aby) / den if den > 0.0 else 0.0
        t = min(max(t, 0.0), 1.0)
        if not math.hypot(px - (ax + t * abx), py - (ay + t * aby)) > width:
            return -1
        if (ay > py) != (by > py) and px < ax + (py - ay) * abx / aby:
            inside = not inside
    return 1 if inside else 0


@njit(**_OPTS)
def regions_batch(r, pts, rkind, rdat, rptr, redges, band, out):
    """:func:`region_contains` for one region and many points (N, 2)."""
    for i in range(pts.shape[0]):
        out[i] = region_contains(r, pts[i, 0], pts[i, 1], rkind, rdat, rptr, redges, band)


# ================================================================ dynamics


@njit(**_HOT)
def wrap(theta):
    """theta wrapped into (-pi, pi], as :func:`ltlplan.sim.dynamics.wrap_angle`:
    mod(theta + pi, 2 pi) - pi, with -pi mapped to pi."""
    u = theta + np.pi
    if not 0.0 < u < 2 * np.pi:
        # (fmod of u in (0, 2 pi) is u itself, exactly: only the others need it)
        u = np.mod(u, 2 * np.pi)
    w = u - np.pi
    return np.pi if w == -np.pi else w


@njit(**_OPTS)
def unicycle_batch(states, v, omega, dt, noise, sigma, noisy, out):
    """Euler-Maruyama step of the unicycle for a batch; ``noise`` (B, 3) standard normals."""
    sq = np.sqrt(dt)
    for i in range(states.shape[0]):
        th = states[i, 2]
        x = states[i, 0] + v[i] * math.cos(th) * dt
        y = states[i, 1] + v[i] * math.sin(th) * dt
        t = th + omega[i] * dt
        if noisy:
            x += sq * noise[i, 0] * sigma[0]
            y += sq * noise[i, 1] * sigma[1]
            t += sq * noise[i, 2] * sigma[2]
        out[i, 0], out[i, 1], out[i, 2] = x, y, wrap(t)


# ================================================================ the control law


@njit(**_HOT)
def _hard_rows(c, s, fp, nx, ny, hs, qa, qb):
    """The nominal CBF-QP in mu: the input box through J^-1, then one row per obstacle."""
    vmax, lw = fp[P_VMAX], fp[P_LOOK] * fp[P_WMAX]
    qa[0, 0], qa[0, 1], qb[0] = c, s, vmax
    qa[1, 0], qa[1, 1], qb[1] = -c, -s, vmax
    qa[2, 0], qa[2, 1], qb[2] = -s, c, lw
    qa[3, 0], qa[3, 1], qb[3] = s, -c, lw
    for i in range(4):
        qa[i, 2] = 0.0
    for j in range(hs.shape[0]):
        qa[4 + j, 0], qa[4 + j, 1], qa[4 + j, 2] = -nx[j], -ny[j], 0.0
        qb[4 + j] = fp[P_ALPHA] * hs[j] - fp[P_RHO]
    return 4 + hs.shape[0]


@njit(**_HOT)
def _relaxed_rows(c, s, fp, obs, nx, ny, hs, hh, qa, qb):
    """The relaxed QP in (mu, eps): box, hard radii, safety radii with slack, eps >= 0."""
    _hard_rows(c, s, fp, nx, ny, hs, qa, qb)
    K = hs.shape[0]
    for j in range(K):
        qb[4 + j] = fp[P_ALPHA] * hh[j] - fp[P_RHO]
    row = 4 + K
    for j in range(K):
        if obs[j, 2] != 0.0:
            qa[row, 0], qa[row, 1], qa[row, 2] = -nx[j], -ny[j], -1.0
            qb[row] = fp[P_ALPHA] * hs[j] - fp[P_RHO]
            row += 1
    qa[row, 0], qa[row, 1], qa[row, 2], qb[row] = 0.0, 0.0, -1.0, 0.0
    return row + 1


@njit(**_HOT)
def _solve_or_ask(k, kind, n, m, mx, my, fp, ip, qa, qb, wk, tape_ok, tape_x, req_kind, req_m,
                  req_A, req_b, req_x0):
    """Solve QP ``kind`` (REQ_HARD, REQ_RELAXED) in place, or take / request its answer.

    Returns (status, feasible, x0, x1): status PENDING when a request was written.
    """
    An, bn, bsc, obj1, obj2, x0v, wv, xout = wk
    x0v[0], x0v[1], x0v[2] = mx, my, 0.0
    if n == 2:
        wv[0], wv[1], wv[2] = 1.0, 1.0, 1.0
    else:
        wv[0], wv[1], wv[2] = fp[P_K1], fp[P_K1], fp[P_K2]
    slot = kind - 1
    if ip[I_EXT]:
        known = tape_ok[k, slot]
        if known < 0:
            req_kind[k] = kind
            req_m[k] = m
            for i in range(m):
                req_A[k, i, 0], req_A[k, i, 1], req_A[k, i, 2] = qa[i, 0], qa[i, 1], qa[i, 2]
                req_b[k, i] = qb[i]
            req_x0[k, 0], req_x0[k, 1], req_x0[k, 2] = mx, my, 0.0
            return PENDING, False, 0.0, 0.0
        return OK, known == 1, tape_x[k, slot, 0], tape_x[k, slot, 1]
    ok = qp_item(n, m, x0v, qa, qb, wv, fp[P_QPTOL], An, bn, bsc, obj1, obj2, xout)
    return OK, ok, xout[0], xout[1]


@njit(inline="always", **_HOT)
def law(k, c, s, qx, qy, tx, ty, px, py, fp, ip, obs, dist, nx, ny, hs, hh, rate, crate, qa, qb,
        wk, tape_ok, tape_x, req_kind, req_m, req_A, req_b, req_x0, out):
    """The inputs of rollout ``k`` at heading (cos, sin) = (c, s), look-ahead point q, target
    t and stall perturbation p, given the barriers (dist, nx, ny, hs, hh) at q.

    CPFF (attraction plus repulsion within ``influence`` of the safety radius, plus p), scaled
    into the input box; below the activation distance the CBF-QP (nominal: hard; relaxed:
    slack on the safety barriers) blended by lambda; a QP infeasible falls back to the relaxed
    one, then to the max-min-rate input. Writes out = (v, omega, lambda, relaxed, fallback)
    and returns OK, or PENDING after writing a request (``ip[I_EXT]`` and no answer taped).
    """
    K = obs.shape[0]
    look, vmax, wmax = fp[P_LOOK], fp[P_VMAX], fp[P_WMAX]
    mx = -fp[P_KATTR] * (qx - tx)
    my = -fp[P_KATTR] * (qy - ty)
    if K:
        gx = gy = 0.0
        for j in range(K):
            d = max(dist[j], 1e-9)
            d_infl = obs[j, 0] + fp[P_INFL]
            gain = fp[P_ETA] * (1.0 / d - 1.0 / d_infl) / (d * d) if d <= d_infl else 0.0
            gx += gain * nx[j]
            gy += gain * ny[j]
        mx, my = mx + gx, my + gy
    mx, my = mx + px, my + py
    # scale the point velocity so that its (v, omega) fits the input bounds
    v = c * mx + s * my
    w = (-s * mx + c * my) / look
    scale = min(min(1.0, vmax / max(abs(v), 1e-300)), wmax / max(abs(w), 1e-300))
    mx, my = mx * scale, my * scale
    lam = 0.0
    relaxed = False
    fallback = False
    ux, uy = mx, my
    if K:
        h_min = hs[0]
        for j in range(1, K):
            h_min = min(h_min, hs[j])
        a = fp[P_ACT]
        if ip[I_SMOOTH]:
            lam = min(max((2.0 * a - h_min) / a, 0.0), 1.0)
        else:
            lam = 1.0 if h_min < a else 0.0
        if lam > 0.0:
            solved = False
            zx = zy = 0.0
            if ip[I_MODE] != M_RELAXED:
                m = _hard_rows(c, s, fp, nx, ny, hs, qa, qb)
                st, ok, zx, zy = _solve_or_ask(k, REQ_HARD, 2, m, mx, my, fp, ip, qa, qb, wk,
                                               tape_ok, tape_x, req_kind, req_m, req_A, req_b,
                                               req_x0)
                if st == PENDING:
                    return PENDING
                solved = ok
                fallback = not ok
            if not solved:
                m = _relaxed_rows(c, s, fp, obs, nx, ny, hs, hh, qa, qb)
                st, ok, zx, zy = _solve_or_ask(k, REQ_RELAXED, 3, m, mx, my, fp, ip, qa, qb, wk,
                                               tape_ok, tape_x, req_kind, req_m, req_A, req_b,
                                               req_x0)
                if st == PENDING:
                    return PENDING
                solved = ok
                relaxed = ok
            if not solved:
                fallback = True
                # the input in the box maximising the least hard-barrier margin, as mu
                for j in range(K):
                    rate[j, 0] = nx[j] * c + ny[j] * s
                    rate[j, 1] = look * (-nx[j] * s + ny[j] * c)
                    crate[j] = fp[P_ALPHA] * hh[j]
                u0, u1 = max_min_item(K, rate, crate, -vmax, -wmax, vmax, wmax)
                zx = c * u0 - look * s * u1
                zy = s * u0 + look * c * u1
            ux = lam * zx + (1.0 - lam) * mx
            uy = lam * zy + (1.0 - lam) * my
    v = c * ux + s * uy
    w = (-s * ux + c * uy) / look
    out[0] = min(max(v, -vmax), vmax)
    out[1] = min(max(w, -wmax), wmax)
    out[2] = lam
    out[3] = 1.0 if relaxed else 0.0
    out[4] = 1.0 if fallback else 0.0
    return OK


@njit(**_OPTS)
def _scratch(K, M):
    """Per-rollout work arrays of the law: barriers, max-min rows, QP rows and solver scratch."""
    bars = (np.empty(K), np.empty(K), np.empty(K), np.empty(K), np.empty(K))
    rate = np.empty((max(K, 1), 2))
    crate = np.empty(max(K, 1))
    qa = np.zeros((M, 3))
    qb = np.zeros(M)
    wk = (np.empty((M, 3)), np.empty(M), np.empty(M), np.empty(M), np.empty((M, M)),
          np.empty(3), np.empty(3), np.empty(3))
    return bars, rate, crate, qa, qb, wk, np.empty(5)


@njit(**_OPTS)
def law_batch(states, targets, perturb, fp, ip, geo, io, out, status):
    """:func:`law` for a batch of states (B, 3), targets (B, 2), perturbations (B, 2).

    ``io`` = (tape_ok, tape_x, req_kind, req_m, req_A, req_b, req_x0); ``out`` (B, 5).
    Items whose status is already OK (from an earlier pass) are skipped.
    """
    seg, optr, opoint, obs = geo
    tape_ok, tape_x, req_kind, req_m, req_A, req_b, req_x0 = io
    K = obs.shape[0]
    bars, rate, crate, qa, qb, wk, _ = _scratch(K, req_A.shape[1])
    dist, nx, ny, hs, hh = bars
    look = fp[P_LOOK]
    for i in range(states.shape[0]):
        if status[i] == OK:
            continue
        th = states[i, 2]
        c, s = math.cos(th), math.sin(th)
        qx, qy = states[i, 0] + look * c, states[i, 1] + look * s
        if K:
            barriers_at(qx, qy, seg, optr, opoint, obs, look, dist, nx, ny, hs, hh)
        status[i] = law(i, c, s, qx, qy, targets[i, 0], targets[i, 1], perturb[i, 0],
                        perturb[i, 1], fp, ip, obs, dist, nx, ny, hs, hh, rate, crate, qa, qb,
                        wk, tape_ok, tape_x, req_kind, req_m, req_A, req_b, req_x0, out[i])


# ================================================================ one rollout's steps


@njit(**_HOT)
def _body_inside(k, ti, bx, by, plan, poly_ans, req_kind, req_reg, req_pt, band):
    """1 if the body is in every region target ``ti`` asks it to enter, 0 if not, -1 (after
    writing a request) when a polygon test is undecided and no answer is taped."""
    _, eptr, ereg, rkind, rdat, rptr, redges = plan
    for e in range(eptr[ti], eptr[ti + 1]):
        r = ereg[e]
        res = region_contains(r, bx, by, rkind, rdat, rptr, redges, band)
        if res < 0:
            res = poly_ans[k, r]
            if res < 0:
                req_kind[k] = REQ_REGION
                req_reg[k] = r
                req_pt[k, 0], req_pt[k, 1] = bx, by
                return -1
        if res == 0:
            return 0
    return 1


@njit(**_HOT)
def fly_rollout(k, s_end, nbase, fp, ip, geo, plan, st, rec, io, scratch):
    """Run rollout ``k`` from its current step up to ``s_end`` (or its end); OK or PENDING.

    One step: record the state; advance through every target already within tolerance of
    the look-ahead point (a goal target only once the body is inside its regions); detect a
    stall over the last window and start a tangential perturbation; the control law; the
    unicycle step with this step's noise (``noise[nrow[k], step - nbase]``); end the run
    ``hold_time`` after the last target. Nothing is written before the step's questions
    are answered, so a PENDING step is redone from scratch. ``scratch`` is
    :func:`_scratch`'s work arrays.
    """
    seg, optr, opoint, obs = geo
    targets = plan[0]
    x, tidx, reached, lap, since, pleft, pdir, nstall, nrel, nfb, steps, done, hist = st
    r_x, r_v, r_w, r_lam, r_mode, r_alive, r_tgt = rec
    (noise, nrow, tape_ok, tape_x, poly_ans, req_kind, req_m, req_A, req_b, req_x0, req_reg,
     req_pt) = io
    K = obs.shape[0]
    bars, rate, crate, qa, qb, wk, out = scratch
    dist, nx, ny, hs, hh = bars
    mode = ip[I_MODE]
    hold = mode == M_HOLD
    W = ip[I_WINDOW]
    T = ip[I_NTARGETS]
    n_enter = ip[I_NENTER]
    lap_start = ip[I_LAP]
    tol, look, flook = fp[P_TOL], fp[P_LOOK], fp[P_FLOOK]
    dt = fp[P_DT]
    slot = steps[k] % (W + 1)
    while steps[k] < s_end and not done[k]:
        s = steps[k]
        X, Y, TH = x[k, 0], x[k, 1], x[k, 2]
        c, sn = math.cos(TH), math.sin(TH)
        qx, qy = X + flook * c, Y + flook * sn
        idx, ss, pl, lp, ra = tidx[k], since[k], pleft[k], lap[k], reached[k]
        advanced = False
        if hold:
            tx, ty = fp[P_HOLDX], fp[P_HOLDY]
            dist_t = math.hypot(qx - tx, qy - ty)
        else:
            while True:
                ti = min(idx, T - 1)
                tx, ty = targets[ti, 0], targets[ti, 1]
                dist_t = math.hypot(qx - tx, qy - ty)
                close = dist_t < tol
                if close and n_enter > 0:
                    res = _body_inside(k, min(idx, n_enter - 1), X, Y, plan, poly_ans, req_kind,
                                       req_reg, req_pt, fp[P_BAND])
                    if res < 0:
                        return PENDING
                    close = res == 1
                if not (close and idx < T - 1):
                    break
                idx += 1
                advanced = True
                ss = 0
                pl = 0
                if lap_start >= 0 and idx == lap_start + 1 and lp < 0:
                    lp = s
            if idx == T - 1 and close and ra < 0:
                ra = s
        # the ring slot of this step is s mod (W + 1), the oldest entry the next one
        oldest_slot = slot + 1 if slot < W else 0
        oldest = math.nan if advanced else hist[k, oldest_slot]
        ss += 1
        stalled = (ss > W and oldest - dist_t < fp[P_STALL] and dist_t >= tol and pl == 0
                   and ra < 0 and not hold and K > 0)
        pdx, pdy = pdir[k, 0], pdir[k, 1]
        if stalled:
            pl = W
            ss = 0
            # the tangent of the nearest barrier at q, turned toward the target (ties: left)
            barriers_at(qx, qy, seg, optr, opoint, obs, look, dist, nx, ny, hs, hh)
            near = 0
            for j in range(1, K):
                if hs[j] < hs[near]:
                    near = j
            tgx, tgy = -ny[near], nx[near]
            sign = -1.0 if tgx * (tx - qx) + tgy * (ty - qy) < -1e-9 else 1.0
            pdx, pdy = tgx * sign, tgy * sign
        if pl > 0:
            ppx, ppy = fp[P_DELTA] * pdx, fp[P_DELTA] * pdy
        else:
            ppx = ppy = 0.0
        pl = max(pl - 1, 0)
        lqx, lqy = X + look * c, Y + look * sn
        if K:
            barriers_at(lqx, lqy, seg, optr, opoint, obs, look, dist, nx, ny, hs, hh)
        if law(k, c, sn, lqx, lqy, tx, ty, ppx, ppy, fp, ip, obs, dist, nx, ny, hs, hh, rate,
               crate, qa, qb, wk, tape_ok, tape_x, req_kind, req_m, req_A, req_b, req_x0,
               out) == PENDING:
            return PENDING
        # commit the step
        v, w = out[0], out[1]
        r_x[k, s, 0], r_x[k, s, 1], r_x[k, s, 2] = X, Y, TH
        r_alive[k, s] = True
        r_tgt[k, s] = idx
        r_v[k, s], r_w[k, s], r_lam[k, s] = v, w, out[2]
        r_mode[k, s] = M_FALLBACK if out[4] != 0.0 else mode
        if out[3] != 0.0:
            nrel[k] += 1
        if out[4] != 0.0:
            nfb[k] += 1
        tidx[k], since[k], pleft[k], lap[k], reached[k] = idx, ss, pl, lp, ra
        pdir[k, 0], pdir[k, 1] = pdx, pdy
        if stalled:
            nstall[k] += 1
        if stalled or advanced:
            hist[k, :] = math.nan
        if not stalled:
            hist[k, slot] = dist_t
        X1 = X + v * c * dt
        Y1 = Y + v * sn * dt
        T1 = TH + w * dt
        if ip[I_NOISY]:
            row, col = nrow[k], s - nbase
            sq = fp[P_SQDT]
            X1 += sq * noise[row, col, 0] * fp[P_SIG0]
            Y1 += sq * noise[row, col, 1] * fp[P_SIG1]
            T1 += sq * noise[row, col, 2] * fp[P_SIG2]
        x[k, 0], x[k, 1], x[k, 2] = X1, Y1, wrap(T1)
        steps[k] = s + 1
        slot = oldest_slot
        if not hold and ra >= 0 and s - ra >= ip[I_HOLDSTEPS]:
            done[k] = True
        tape_ok[k, 0] = tape_ok[k, 1] = -1
        for r in range(poly_ans.shape[1]):
            poly_ans[k, r] = -1
        req_kind[k] = REQ_NONE
    return OK


@njit(nogil=True, **_OPTS)
def fly_serial(ids, s_end, nbase, fp, ip, geo, plan, st, rec, io, status):
    """:func:`fly_rollout` for the rollouts ``ids``, one after the other (without the GIL)."""
    scratch = _scratch(geo[3].shape[0], io[7].shape[1])
    for j in range(ids.shape[0]):
        status[j] = fly_rollout(ids[j], s_end, nbase, fp, ip, geo, plan, st, rec, io, scratch)


#: Rollouts per task when :func:`run_rollouts` spreads them over threads.
CHUNK = 64
_POOLS: dict = {}


def run_rollouts(ids: np.ndarray, *args) -> np.ndarray:
    """Run :func:`fly_serial` on the rollouts ``ids`` (args: s_end, nbase, fp, ip, geo, plan,
    st, rec, io); return their statuses.

    With more than one thread (``numba.get_num_threads()``, i.e. ``NUMBA_NUM_THREADS`` or
    ``numba.set_num_threads``), chunks of ``CHUNK`` rollouts are handed to a thread pool as
    they free up; every rollout writes only its own rows, so the result is the same.
    """
    import numba

    status = np.empty(len(ids), dtype=np.int64)
    threads = min(numba.get_num_threads(), -(-len(ids) // CHUNK))
    if threads < 2:
        fly_serial(ids, *args, status)
        return status
    pool = _POOLS.get(threads)
    if pool is None:
        from concurrent.futures import ThreadPoolExecutor

        pool = _POOLS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="ltlplan-fly")
    tasks = [pool.submit(fly_serial, ids[a:a + CHUNK], *args, status[a:a + CHUNK])
             for a in range(0, len(ids), CHUNK)]
    for task in tasks:
        task.result()
    return status


@njit(**_OPTS)
def fill_finished(steps, used, mode, st_x, tidx, rec):
    """Give the steps past each rollout's end (up to ``used``) its final state and target,
    zero inputs and lambda, and the law's mode (those rows are not part of the rollout)."""
    r_x, r_v, r_w, r_lam, r_mode, r_alive, r_tgt = rec
    for k in range(steps.shape[0]):
        for s in range(steps[k], used):
            r_x[k, s, 0], r_x[k, s, 1], r_x[k, s, 2] = st_x[k, 0], st_x[k, 1], st_x[k, 2]
            r_v[k, s] = r_w[k, s] = r_lam[k, s] = 0.0
            r_mode[k, s] = mode
            r_alive[k, s] = False
            r_tgt[k, s] = tidx[k]


# ================================================================ arrays from Python objects

#: Relative width of the band around a polygon's boundary in which :func:`region_contains`
#: leaves the decision to shapely (read at each call of ``fly``).
REGION_BAND = 1e-9


def region_arrays(regions) -> tuple[np.ndarray, ...]:
    """The regions as :func:`region_contains` takes them: (rkind, rdat, rptr, redges).

    Discs and rectangles by their numbers, valid polygons and multipolygons by their rings'
    edges (``rdat[r, 0]`` their coordinate scale); any other shape is left to Python.
    """
    import shapely

    from ltlplan.geometry import Disc, Polygon, Rect

    kinds, dat, ptr, edges = [], [], [0], []
    for region in regions:
        shape = region.shape
        row = (0.0, 0.0, 0.0, 0.0)
        kind = R_PYTHON
        if type(shape) is Disc:
            kind, row = R_DISC, (float(shape.center[0]), float(shape.center[1]),
                                 float(shape.radius), 0.0)
        elif type(shape) is Rect:
            kind, row = R_RECT, (float(shape.min[0]), float(shape.min[1]),
                                 float(shape.max[0]), float(shape.max[1]))
        elif type(shape) is Polygon:
            geom = shape.geometry
            if (geom.geom_type in ("Polygon", "MultiPolygon") and not geom.is_empty
                    and geom.is_valid):
                kind = R_POLYGON
                scale = 0.0
                for part in shapely.get_parts(geom):
                    for ring in shapely.get_rings(part):
                        xy = shapely.get_coordinates(ring)
                        scale = max(scale, float(np.abs(xy).max()))
                        edges.extend(np.hstack([xy[:-1], xy[1:]]).tolist())
                row = (scale, 0.0, 0.0, 0.0)
        kinds.append(kind)
        dat.append(row)
        ptr.append(len(edges))
    return (np.array(kinds, dtype=np.int64), np.array(dat, dtype=float).reshape(-1, 4),
            np.array(ptr, dtype=np.int64), np.array(edges, dtype=float).reshape(-1, 4))

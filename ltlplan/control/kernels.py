"""Compiled (numba) kernels of the control law: the one implementation of the law, the exact
small-QP solver and the max-min-rate fallback.

Everything here works on one item (one QP, one state) at a time in plain loops; the batch
entry points loop over items. The rollout loop that calls the law step by step lives in
:mod:`ltlplan.sim.rollout`.

The law can hand its QPs to an outside solver (a backend that is not compiled into the loop,
see :mod:`ltlplan.control.qp`) without a second implementation of the law: a law that needs
an answer it does not have writes a *request* (the QP's rows, into
:class:`~ltlplan.control.records.QPRequests`) and returns ``PENDING`` before changing any
state; the caller answers it into the item's *tape* and runs the law again, which redoes
its work, deterministically, up to the same question and takes the answer from the tape.

The law's numbers come as a :class:`~ltlplan.control.records.LawParams` record, the
obstacles as :class:`~ltlplan.geometry.compiled.ObstacleArrays`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from ltlplan.control.records import (
    BOX_ROWS,
    N_HARD,
    N_RELAXED,
    OK,
    PENDING,
    REQ_HARD,
    REQ_RELAXED,
    law_scratch,
)
from ltlplan.geometry.compiled import HOT_OPTIONS, JIT_OPTIONS, barriers_at

_OPTS = JIT_OPTIONS
_HOT = HOT_OPTIONS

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

# --- constants of the law ------------------------------------------------------------------
#: Distances to a core below this count as this in the repulsive potential (no 1/0).
MIN_DISTANCE = 1e-9
#: Input magnitudes below this count as this when scaling into the box (no 0/0).
TINY = 1e-300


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



# ================================================================ the control law


@njit(**_HOT)
def _hard_rows(c, s, p, soft, nx, ny, hs, hh, qa, qb):
    """The nominal CBF-QP in mu: the input box through J^-1, then one row per obstacle.

    An obstacle's safety barrier and its hard one share the normal, so the row is the
    tighter of the two: alpha h_safe - rho (rho_hard for a barrier that is never relaxed)
    and alpha h_hard - rho_hard.
    """
    vmax, lw = p.v_max, p.look * p.omega_max
    qa[0, 0], qa[0, 1], qb[0] = c, s, vmax
    qa[1, 0], qa[1, 1], qb[1] = -c, -s, vmax
    qa[2, 0], qa[2, 1], qb[2] = -s, c, lw
    qa[3, 0], qa[3, 1], qb[3] = s, -c, lw
    for i in range(BOX_ROWS):
        qa[i, 2] = 0.0
    for j in range(hs.shape[0]):
        qa[BOX_ROWS + j, 0], qa[BOX_ROWS + j, 1], qa[BOX_ROWS + j, 2] = -nx[j], -ny[j], 0.0
        safe = p.alpha * hs[j] - (p.rho if soft[j] else p.rho_hard)
        qb[BOX_ROWS + j] = min(safe, p.alpha * hh[j] - p.rho_hard)
    return BOX_ROWS + hs.shape[0]


@njit(**_HOT)
def _relaxed_rows(c, s, p, soft, nx, ny, hs, hh, qa, qb):
    """The relaxed QP in (mu, eps): box, hard radii, safety radii with slack, eps >= 0."""
    _hard_rows(c, s, p, soft, nx, ny, hs, hh, qa, qb)
    K = hs.shape[0]
    for j in range(K):
        qb[BOX_ROWS + j] = p.alpha * hh[j] - p.rho_hard
    row = BOX_ROWS + K
    for j in range(K):
        if soft[j]:
            qa[row, 0], qa[row, 1], qa[row, 2] = -nx[j], -ny[j], -1.0
            qb[row] = p.alpha * hs[j] - p.rho
            row += 1
    qa[row, 0], qa[row, 1], qa[row, 2], qb[row] = 0.0, 0.0, -1.0, 0.0
    return row + 1


@njit(**_HOT)
def _solve_or_ask(k, kind, n, m, mx, my, p, sc, req):
    """Solve QP ``kind`` (REQ_HARD, REQ_RELAXED) of item ``k`` in place, or take / request
    its answer (``p.external``).

    Returns (status, feasible, x0, x1): status PENDING when a request was written.
    """
    x0v, wv, qa, qb = sc.x0, sc.w, sc.qa, sc.qb
    x0v[0], x0v[1], x0v[2] = mx, my, 0.0
    if n == N_HARD:
        wv[0], wv[1], wv[2] = 1.0, 1.0, 1.0
    else:
        wv[0], wv[1], wv[2] = p.k1, p.k1, p.k2
    slot = kind - 1
    if p.external:
        known = req.tape_ok[k, slot]
        if known < 0:
            req.kind[k] = kind
            req.m[k] = m
            for i in range(m):
                req.A[k, i, 0], req.A[k, i, 1], req.A[k, i, 2] = qa[i, 0], qa[i, 1], qa[i, 2]
                req.b[k, i] = qb[i]
            req.x0[k, 0], req.x0[k, 1], req.x0[k, 2] = mx, my, 0.0
            return PENDING, False, 0.0, 0.0
        return OK, known == 1, req.tape_x[k, slot, 0], req.tape_x[k, slot, 1]
    ok = qp_item(n, m, x0v, qa, qb, wv, p.qp_tol, sc.An, sc.bn, sc.bsc, sc.obj1, sc.obj2,
                 sc.xout)
    return OK, ok, sc.xout[0], sc.xout[1]


@njit(inline="always", **_HOT)
def cpff(c, s, qx, qy, tx, ty, px, py, p, obst, sc):
    """The potential-field point velocity (mu_x, mu_y) toward target t, plus the
    perturbation p, scaled into the input box: attraction, and repulsion within
    ``influence`` of each safety radius (barriers ``sc.dist``, ``nx``, ``ny`` at q)."""
    dist, nx, ny = sc.dist, sc.nx, sc.ny
    K = obst.safety.shape[0]
    mx = -p.k_attr * (qx - tx)
    my = -p.k_attr * (qy - ty)
    if K:
        gx = gy = 0.0
        for j in range(K):
            d = max(dist[j], MIN_DISTANCE)
            d_infl = obst.safety[j] + p.influence
            gain = p.eta * (1.0 / d - 1.0 / d_infl) / (d * d) if d <= d_infl else 0.0
            gx += gain * nx[j]
            gy += gain * ny[j]
        mx, my = mx + gx, my + gy
    mx, my = mx + px, my + py
    # scale the point velocity so that its (v, omega) fits the input bounds
    v = c * mx + s * my
    w = (-s * mx + c * my) / p.look
    scale = min(min(1.0, p.v_max / max(abs(v), TINY)), p.omega_max / max(abs(w), TINY))
    return mx * scale, my * scale


@njit(inline="always", **_HOT)
def safety_filter(k, c, s, mx, my, p, obst, sc, req):
    """The inputs of item ``k`` at heading (cos, sin) = (c, s) from the nominal point
    velocity (mx, my), given the barriers (``sc.dist``, ``nx``, ``ny``, ``hs``, ``hh``) at q.

    Below the activation distance the CBF-QP (hard, on the barriers as given) blended by
    lambda; a QP infeasible falls back to the relaxed one (slack on the safety barriers),
    then to the max-min-rate input. Writes ``sc.out`` = (v, omega, lambda, relaxed,
    fallback) and returns OK, or PENDING after writing a request (``p.external`` and no
    answer taped).
    """
    nx, ny, hs, hh = sc.nx, sc.ny, sc.hs, sc.hh
    out = sc.out
    K = obst.safety.shape[0]
    look, vmax, wmax = p.look, p.v_max, p.omega_max
    lam = 0.0
    relaxed = False
    fallback = False
    ux, uy = mx, my
    if K:
        h_min = hs[0]
        for j in range(1, K):
            h_min = min(h_min, hs[j])
        a = p.activation
        if p.smooth:
            lam = min(max((2.0 * a - h_min) / a, 0.0), 1.0)
        else:
            lam = 1.0 if h_min < a else 0.0
        if lam > 0.0:
            m = _hard_rows(c, s, p, obst.soft, nx, ny, hs, hh, sc.qa, sc.qb)
            st, ok, zx, zy = _solve_or_ask(k, REQ_HARD, N_HARD, m, mx, my, p, sc, req)
            if st == PENDING:
                return PENDING
            solved = ok
            fallback = not ok
            if not solved:
                m = _relaxed_rows(c, s, p, obst.soft, nx, ny, hs, hh, sc.qa, sc.qb)
                st, ok, zx, zy = _solve_or_ask(k, REQ_RELAXED, N_RELAXED, m, mx, my, p, sc,
                                               req)
                if st == PENDING:
                    return PENDING
                solved = ok
                relaxed = ok
            if not solved:
                # the input in the box maximising the least hard-barrier margin, as mu
                rate, crate = sc.rate, sc.crate
                for j in range(K):
                    rate[j, 0] = nx[j] * c + ny[j] * s
                    rate[j, 1] = look * (-nx[j] * s + ny[j] * c)
                    crate[j] = p.alpha * hh[j]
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


@njit(inline="always", **_HOT)
def law(k, c, s, qx, qy, tx, ty, px, py, p, obst, sc, req):
    """The potential-field law of item ``k``: :func:`cpff` toward target t (look-ahead point
    q, perturbation p) through :func:`safety_filter`; OK or PENDING, ``sc.out`` written."""
    mx, my = cpff(c, s, qx, qy, tx, ty, px, py, p, obst, sc)
    return safety_filter(k, c, s, mx, my, p, obst, sc, req)


# ================================================================ the path follower

#: A carrot closer than this to the body gives no direction: the follower stops turning.
MIN_CARROT = 1e-6
#: Past a stop, the follower turns in place until its heading is this close to the
#: carrot's bearing (cosine of 10 degrees).
ALIGN_COS = math.cos(math.radians(10.0))


@njit(**_HOT)
def path_locate(px, py, xy, sa, seg, s0, reach):
    """Return (segment, arc length, signed distance) of the point of the path nearest to p
    among those with arc length in [s0, s0 + reach], searched from segment ``seg`` on (the
    first nearest on ties). The distance is positive left of the path's direction."""
    n = sa.shape[0]
    smax = s0 + reach
    best = math.inf
    bseg, bs, be = seg, s0, 0.0
    j = seg
    while j < n - 1 and sa[j] <= smax:
        ax, ay = xy[j, 0], xy[j, 1]
        ln = sa[j + 1] - sa[j]
        if ln > 0.0:
            ux, uy = (xy[j + 1, 0] - ax) / ln, (xy[j + 1, 1] - ay) / ln
            t = (px - ax) * ux + (py - ay) * uy
            t = min(max(t, max(s0 - sa[j], 0.0)), min(smax - sa[j], ln))
            fx, fy = ax + t * ux, ay + t * uy
            d = math.hypot(px - fx, py - fy)
            if d < best:
                side = ux * (py - ay) - uy * (px - ax)
                best, bseg, bs = d, j, sa[j] + t
                be = -d if side < 0.0 else d
        j += 1
    return bseg, bs, be


@njit(**_HOT)
def path_point(xy, sa, seg, s):
    """Return the point of the path at arc length ``s`` (clamped to the path), searched from
    segment ``seg`` on."""
    n = sa.shape[0]
    j = seg
    while j < n - 2 and sa[j + 1] < s:
        j += 1
    ln = sa[j + 1] - sa[j]
    t = min(max((s - sa[j]) / ln, 0.0), 1.0) if ln > 0.0 else 0.0
    return xy[j, 0] + t * (xy[j + 1, 0] - xy[j, 0]), xy[j, 1] + t * (xy[j + 1, 1] - xy[j, 1])


@njit(**_HOT)
def profile_at(prof, step, s):
    """The speed profile at arc length ``s`` (linear between samples, clamped)."""
    u = max(s, 0.0) / step
    i = int(u)
    if i >= prof.shape[0] - 1:
        return prof[prof.shape[0] - 1]
    f = u - i
    return prof[i] * (1.0 - f) + prof[i + 1] * f


@njit(**_HOT)
def follow(X, Y, c, s, sp, seg, stop_s, passed_s, v_prev, stop, path, p, dt):
    """The follower's nominal (v, omega) for the body at (X, Y), heading (c, s), whose
    projection on the path is at arc length ``sp`` (segment ``seg``), with ``v_prev`` the
    speed applied last step; ``passed_s`` is the arc length of the last corner passed that
    was too sharp to cut (its slow-down is over once passed), or 0.

    Pure pursuit of the carrot, the path point ``p.carrot`` ahead (never past the next
    corner too sharp to cut, ``stop_s``): curvature 2 sin(a) / |carrot - body| at the
    profile's speed, slowed by cos(a) (a the heading error) and so that the curvature takes
    at most ``turn_share`` of omega_max; a carrot sideways or behind adds a turn toward it
    (in place when behind, or when more than 10 degrees off within a carrot past a stop).
    ``stop`` asks to stop. The speed never reverses and changes by
    at most a_max dt from ``v_prev``.
    """
    v_des = 0.0
    kappa = 0.0
    turn = 0.0
    if not stop:
        cx, cy = path_point(path.xy, path.s, seg, min(sp + p.carrot, stop_s))
        dx, dy = cx - X, cy - Y
        ld = math.hypot(dx, dy)
        if ld > MIN_CARROT:
            sa = (c * dy - s * dx) / ld
            ca = (c * dx + s * dy) / ld
            kappa = 2.0 * sa / ld
            # within a carrot past a stop, turn in place until facing the carrot: pure
            # pursuit from across the path would swing out by up to half the carrot
            ahead = 0.0 if 0.0 < passed_s and sp < passed_s + p.carrot and ca < ALIGN_COS \
                else max(ca, 0.0)
            v_des = profile_at(path.prof, path.step, max(sp, passed_s)) * ahead
            cap = p.turn_share * p.omega_max
            if v_des * abs(kappa) > cap:
                v_des = cap / abs(kappa)
            turn = (1.0 - ahead) * p.k_turn * math.atan2(sa, ca)
    dv = p.a_max * dt
    v = min(max(v_des, v_prev - dv), v_prev + dv)
    v = min(max(v, -p.v_max), p.v_max)
    w = v * kappa + turn
    return v, min(max(w, -p.omega_max), p.omega_max)


@njit(**_OPTS)
def law_batch(states, targets, perturb, p, obst, req, out, status):
    """:func:`law` for a batch of states (B, 3), targets (B, 2), perturbations (B, 2).

    Writes ``out`` (B, 5); items whose status is already OK (from an earlier pass) are
    skipped.
    """
    K = obst.safety.shape[0]
    sc = law_scratch(K, req.A.shape[1])
    look = p.look
    for i in range(states.shape[0]):
        if status[i] == OK:
            continue
        th = states[i, 2]
        c, s = math.cos(th), math.sin(th)
        qx, qy = states[i, 0] + look * c, states[i, 1] + look * s
        if K:
            barriers_at(qx, qy, obst, look, sc.dist, sc.nx, sc.ny, sc.hs, sc.hh)
        status[i] = law(i, c, s, qx, qy, targets[i, 0], targets[i, 1], perturb[i, 0],
                        perturb[i, 1], p, obst, sc, req)
        for j in range(5):
            out[i, j] = sc.out[j]


@njit(**_OPTS)
def filter_batch(states, nominal, p, obst, req, out, status):
    """:func:`safety_filter` for a batch of states (B, 3) and nominal inputs (B, 2) = (v,
    omega); writes ``out`` (B, 5), skipping items whose status is already OK."""
    K = obst.safety.shape[0]
    sc = law_scratch(K, req.A.shape[1])
    look = p.look
    for i in range(states.shape[0]):
        if status[i] == OK:
            continue
        th = states[i, 2]
        c, s = math.cos(th), math.sin(th)
        qx, qy = states[i, 0] + look * c, states[i, 1] + look * s
        if K:
            barriers_at(qx, qy, obst, look, sc.dist, sc.nx, sc.ny, sc.hs, sc.hh)
        v, w = nominal[i, 0], nominal[i, 1]
        status[i] = safety_filter(i, c, s, c * v - look * s * w, s * v + look * c * w, p,
                                  obst, sc, req)
        for j in range(5):
            out[i, j] = sc.out[j]

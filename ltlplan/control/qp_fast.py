"""The fast QP backend: the exact small-QP solver and the max-min-rate fallback, compiled
(numba).

Both work on one item at a time in plain loops (the control law, :mod:`ltlplan.control.law`,
calls them per state inside the closed loop); the batch kernels loop over items, and
:func:`solve` is the backend's entry in the registry of :mod:`ltlplan.control.qp`, which
imports this module on first use only (importing numba costs ~0.4 s).

The solver is exact: the optimum is the weighted projection of x0 onto the affine hull of
some linearly independent set of at most n rows, so it tries every such set (``C(m, 0) +
... + C(m, n)`` of them, e.g. 299 for m = 12, n = 3), keeps the projections with
non-negative multipliers that satisfy all rows, and returns the closest -- preferring
candidates feasible to rounding error over those feasible only within ``tol``, which could
otherwise undercut the optimum from a nearby face. Sets whose rows are parallel to within a
sine of 1e-10 are skipped (their face would lie ~1e10 away, lost in rounding), so a QP whose
optimum is such a far vertex would be answered wrongly or reported infeasible. Faces whose
distance bound (that of any face they lie in) cannot beat the best candidate of the previous
levels are skipped. Memory is O(m^2) whatever the batch size.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from ltlplan.geometry.compiled import HOT_OPTIONS, JIT_OPTIONS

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

#: Row subsets spanning less than this (rows are unit vectors: |sin| of the angle of two,
#: |det| of three) count as linearly dependent: skipping truly dependent subsets loses
#: nothing, since an independent one spans the same face, and nearly dependent ones have
#: faces ~1e10 away, computed from rounding noise.
DEGENERATE = 1e-10
#: The relative size of the rounding error in a residual.
ROUNDING = 64 * float(np.finfo(float).eps)
#: The max-min LP's candidates may leave the box by this much (relative), by rounding only.
BOX_SLACK = 1e-9
#: The max-min LP's least-norm tie-break may go this far (relative to the size of the rate
#: terms) below the best smallest rate.
TIE = 1e-13


def solve(x0: np.ndarray, A: np.ndarray, b: np.ndarray, w: np.ndarray, tol: float
          ) -> tuple[np.ndarray, np.ndarray]:
    """Solve the validated batch (n <= 3) exactly; return (x, feasible), NaN rows where
    infeasible.

    >>> x, ok = solve(np.array([[2.0, 2.0]]), np.array([[[1.0, 1.0]]]), np.array([[2.0]]),
    ...               np.ones(2), 1e-9)
    >>> x.round(12).tolist(), ok.tolist()
    ([[1.0, 1.0]], [True])
    """
    B, n = x0.shape
    if n > 3:
        raise ValueError(f"the fast backend handles n <= 3, got n = {n}; use backend='cvxpy'")
    x = np.empty((B, n))
    feasible = np.empty(B, dtype=np.bool_)
    qp_batch(np.ascontiguousarray(x0), np.ascontiguousarray(A), np.ascontiguousarray(b),
             np.ascontiguousarray(w), tol, x, feasible)
    return x, feasible


def max_min(A: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Return the max-min-rate inputs (B, 2) of a validated batch (see
    :func:`ltlplan.control.qp.max_min_rate_batch`)."""
    out = np.empty((c.shape[0], 2))
    max_min_batch(np.ascontiguousarray(A), np.ascontiguousarray(c), np.ascontiguousarray(lo),
                  np.ascontiguousarray(hi), out)
    return out


# ============================================================== the exact small-QP solver

# The solver's and the LP's named pieces are inlined (numba IR) into the function that calls
# them: as calls, passing arrays and returning tuples cost a fifth more instructions per QP.


@njit(inline="always", **_HOT)
def _onto_row(n, i0, y0, y1, y2, A, b):
    """The projection of y onto the hyperplane of unit row i0; see :func:`_project`."""
    Y0, Y1, Y2 = y0, y1, y2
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
    return Y0, Y1, Y2, l0, 0.0, 0.0, volume, math.isfinite(r0), abs(r0)


@njit(inline="always", **_HOT)
def _onto_two_rows_2d(i0, i1, y0, y1, A, b):
    """The meeting point of the lines of unit rows i0, i1 in the plane; see :func:`_project`."""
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
    return (Y0, Y1, 0.0, l0, l1, 0.0, volume, math.isfinite(r0) and math.isfinite(r1),
            max(abs(r0), abs(r1)))


@njit(inline="always", **_HOT)
def _onto_two_rows_3d(i0, i1, y0, y1, y2, A, b):
    """The projection of y onto the line where the planes of unit rows i0, i1 meet in 3-D;
    see :func:`_project`."""
    # a point on the line via cross products, then the projection along its direction d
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
    return (Y0, Y1, Y2, l0, l1, 0.0, volume, math.isfinite(r0) and math.isfinite(r1),
            max(abs(r0), abs(r1)))


@njit(inline="always", **_HOT)
def _onto_three_rows(i0, i1, i2, y0, y1, y2, A, b):
    """The meeting point of the planes of unit rows i0, i1, i2 in 3-D; see :func:`_project`."""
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
    return Y0, Y1, Y2, l0, l1, l2, volume, rfin, max(abs(r0), abs(r1), abs(r2))


@njit(inline="always", **_HOT)
def _project(n, k, i0, i1, i2, y0, y1, y2, A, b):
    """Project y onto the face {A_i . y = b_i, i in (i0, i1, i2)[:k]} of unit rows.

    Returns (Y0, Y1, Y2, l0, l1, l2, volume, rfin, rmax): the projection, its multipliers,
    the volume the rows span (0 for a zero row), whether the right-hand sides are finite,
    and the largest of their magnitudes.
    """
    if k == 1:
        return _onto_row(n, i0, y0, y1, y2, A, b)
    if k == 2 and n == 2:
        return _onto_two_rows_2d(i0, i1, y0, y1, A, b)
    if k == 2:
        return _onto_two_rows_3d(i0, i1, y0, y1, y2, A, b)
    if k == 3:
        return _onto_three_rows(i0, i1, i2, y0, y1, y2, A, b)
    return y0, y1, y2, 0.0, 0.0, 0.0, 1.0, True, 0.0


@njit(inline="always", **_HOT)
def _feasibility(n, m, Y0, Y1, Y2, size, volume, rmax, A, b, bsc, tol):
    """Return 0 if the point Y violates a unit row beyond ``tol``, 1 if it satisfies every
    row within tol only, 2 if to rounding (``size`` = 1 + max |Y_j|)."""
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
            return 0
        if exact and not resid <= rounding + ROUNDING * bsc[i]:
            exact = False
    return 2 if exact else 1


@njit(_CANDIDATE_SIG, **_HOT)
def _candidate(n, m, k, i0, i1, i2, y0, y1, y2, A, b, bsc, tol, bound):
    """Project (y0, y1, y2) onto the face {A_i . y = b_i, i in (i0, i1, i2)[:k]} of unit rows.

    Returns (obj, status, Y0, Y1, Y2): obj the squared distance (inf where the face is
    unusable: rows dependent to within DEGENERATE or a right-hand side infinite), status 0 if
    the candidate is rejected (obj >= bound, a negative multiplier, a row violated beyond tol),
    1 if feasible within tol only, 2 if feasible to rounding.
    """
    Y0, Y1, Y2, l0, l1, l2, volume, rfin, rmax = _project(n, k, i0, i1, i2, y0, y1, y2, A, b)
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
    if (k >= 1 and not l0 >= floor) or (k >= 2 and not l1 >= floor) or (
            k >= 3 and not l2 >= floor):
        return obj, 0, Y0, Y1, Y2
    status = _feasibility(n, m, Y0, Y1, Y2, 1.0 + top, volume, rmax, A, b, bsc, tol)
    return obj, status, Y0, Y1, Y2


@njit(inline="always", **_HOT)
def _unit_rows(n, m, A, b, s0, s1, s2, An, bn, bsc):
    """Write the rows of A x <= b in y = sqrt(w) x, scaled to unit length, into ``An``,
    ``bn``, and the scale of each right-hand side into ``bsc``."""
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


@njit(inline="always", **_HOT)
def _try_face(n, m, k, i0, i1, i2, y, An, bn, bsc, tol, bound, found):
    """Try the face of rows (i0, i1, i2)[:k] (:func:`_candidate`, y = (y0, y1, y2)).

    ``found`` = (best, b0, b1, b2, loose, c0, c1, c2) holds the closest candidate feasible
    to rounding and the closest feasible within tol only; returns (the face's squared
    distance, ``found`` updated).
    """
    obj, st, Y0, Y1, Y2 = _candidate(n, m, k, i0, i1, i2, y[0], y[1], y[2], An, bn, bsc, tol,
                                     bound)
    best, b0, b1, b2, loose, c0, c1, c2 = found
    if st == 2 and obj < best:
        best, b0, b1, b2 = obj, Y0, Y1, Y2
    if st >= 1 and obj < loose:
        loose, c0, c1, c2 = obj, Y0, Y1, Y2
    return obj, (best, b0, b1, b2, loose, c0, c1, c2)


@njit(inline="always", **_HOT)
def _faces_of_one(n, m, y, An, bn, bsc, tol, obj0, obj1, found):
    """Level 1 of :func:`qp_item`: each row's face; writes their distances into ``obj1``."""
    start = found[0]
    for i in range(m):
        if obj0 < start:
            obj1[i], found = _try_face(n, m, 1, i, 0, 0, y, An, bn, bsc, tol, start, found)
        else:
            obj1[i] = obj0
    return found


@njit(inline="always", **_HOT)
def _faces_of_two(n, m, y, An, bn, bsc, tol, obj1, obj2, found):
    """Level 2 of :func:`qp_item`: each pair's face, unless a row's own face bounds it out;
    writes their distances (or bounds) into ``obj2``."""
    start = found[0]
    for i in range(m):
        for j in range(i + 1, m):
            bound = max(obj1[i], obj1[j])
            if bound < start:
                obj2[i, j], found = _try_face(n, m, 2, i, j, 0, y, An, bn, bsc, tol, start,
                                              found)
            else:
                obj2[i, j] = bound
    return found


@njit(inline="always", **_HOT)
def _faces_of_three(n, m, y, An, bn, bsc, tol, obj2, found):
    """Level 3 of :func:`qp_item`: each triple's vertex, unless a pair's face bounds it out."""
    start = found[0]
    for i in range(m):
        for j in range(i + 1, m):
            if not obj2[i, j] < start:
                continue
            for l in range(j + 1, m):
                bound = max(obj2[i, j], obj2[i, l], obj2[j, l])
                if bound < start:
                    found = _try_face(n, m, 3, i, j, l, y, An, bn, bsc, tol, start, found)[1]
    return found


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
    y = (x0[0] * s0, x0[1] * s1 if n > 1 else 0.0, x0[2] * s2 if n > 2 else 0.0)
    _unit_rows(n, m, A, b, s0, s1, s2, An, bn, bsc)
    nan = math.nan
    # level 0: y0 itself
    obj0, found = _try_face(n, m, 0, 0, 0, 0, y, An, bn, bsc, tol, math.inf,
                            (math.inf, nan, nan, nan, math.inf, nan, nan, nan))
    if n >= 1 and m >= 1 and obj0 < found[0]:
        found = _faces_of_one(n, m, y, An, bn, bsc, tol, obj0, obj1, found)
        if n >= 2 and m >= 2:
            found = _faces_of_two(n, m, y, An, bn, bsc, tol, obj1, obj2, found)
            if n >= 3 and m >= 3:
                found = _faces_of_three(n, m, y, An, bn, bsc, tol, obj2, found)
    best, b0, b1, b2, loose, c0, c1, c2 = found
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


@njit(inline="always", **_HOT)
def _into_box(u0, u1, lo0, lo1, hi0, hi1, sl0, sl1):
    """Return (inside, u0, u1): whether u is in the box widened by the slack (sl0, sl1), and
    u clipped into the box (the corner lo when outside)."""
    inside = (u0 >= lo0 - sl0) and (u0 <= hi0 + sl0) and (u1 >= lo1 - sl1) and (u1 <= hi1 + sl1)
    if not inside:
        u0, u1 = lo0, lo1
    return inside, min(max(u0, lo0), hi0), min(max(u1, lo1), hi1)


@njit(**_HOT)
def _mm_value(u0, u1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p):
    """A phase-1 candidate: (smallest rate, or -inf outside the box; clipped u)."""
    inside, u0, u1 = _into_box(u0, u1, lo0, lo1, hi0, hi1, sl0, sl1)
    if not inside:
        return -math.inf, u0, u1
    val = A[0, 0] * u0 + A[0, 1] * u1 + c[0]
    for r in range(1, p):
        val = min(val, A[r, 0] * u0 + A[r, 1] * u1 + c[r])
    return val, u0, u1


@njit(**_HOT)
def _mm_norm(u0, u1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p, level):
    """A phase-2 candidate: (squared norm, or inf unless in the box at rates >= level; u)."""
    inside, u0, u1 = _into_box(u0, u1, lo0, lo1, hi0, hi1, sl0, sl1)
    if not inside:
        return math.inf, u0, u1
    for r in range(p):
        if not A[r, 0] * u0 + A[r, 1] * u1 + c[r] >= level:
            return math.inf, u0, u1
    return u0 * u0 + u1 * u1, u0, u1


@njit(inline="always", **_HOT)
def _on_edge(g, a0, a1, e, lo0, lo1, hi0, hi1):
    """Return the point where the line a . u = e meets the line of box edge g (0: u0 = lo0,
    1: u0 = hi0, 2: u1 = lo1, 3: u1 = hi1)."""
    if g < 2:
        v0 = lo0 if g == 0 else hi0
        return v0, (e - a0 * v0) / a1
    v1 = lo1 if g == 2 else hi1
    return (e - a1 * v1) / a0, v1


@njit(inline="always", **_HOT)
def _mm_top(p, A, c, lo0, lo1, hi0, hi1, sl0, sl1):
    """Phase 1 of :func:`max_min_item`: (the largest smallest rate, a u reaching it) over
    the LP's vertices (box corners, two rate planes meeting on a box edge, three meeting
    inside)."""
    top, pu0, pu1 = _mm_value(lo0, lo1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p)
    for cu0, cu1 in ((lo0, hi1), (hi0, lo1), (hi0, hi1)):
        val, u0, u1 = _mm_value(cu0, cu1, lo0, lo1, hi0, hi1, sl0, sl1, A, c, p)
        if val > top:
            top, pu0, pu1 = val, u0, u1
    # a_i.u + c_i = a_j.u + c_j, met on each box edge
    for g in range(4):
        for i in range(p):
            for j in range(i + 1, p):
                u0, u1 = _on_edge(g, A[i, 0] - A[j, 0], A[i, 1] - A[j, 1], c[j] - c[i], lo0,
                                  lo1, hi0, hi1)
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
    return top, pu0, pu1


@njit(inline="always", **_HOT)
def _mm_least_norm(p, A, c, lo0, lo1, hi0, hi1, sl0, sl1, top, pu0, pu1):
    """Phase 2 of :func:`max_min_item`: the least-norm point of the optimal set {u in box :
    a_i.u + c_i >= top} (``pu`` one of its points), among 0, the feet of 0 on its edge lines
    and its vertices."""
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
            u0, u1 = _on_edge(g, A[i, 0], A[i, 1], top - c[i], lo0, lo1, hi0, hi1)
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


@njit(**_HOT)
def max_min_item(p, A, c, lo0, lo1, hi0, hi1):
    """The input u in the box maximising min_r (A[r] . u + c[r]); least-norm among maximisers.

    Evaluates every vertex of the LP's feasible region (box corners, two rate planes meeting
    on a box edge, three meeting inside), then the least-norm point of the optimal set among
    0, the feet of 0 on its edge lines and its vertices.
    """
    sl0 = BOX_SLACK * (1.0 + abs(lo0) + abs(hi0))
    sl1 = BOX_SLACK * (1.0 + abs(lo1) + abs(hi1))
    top, pu0, pu1 = _mm_top(p, A, c, lo0, lo1, hi0, hi1, sl0, sl1)
    return _mm_least_norm(p, A, c, lo0, lo1, hi0, hi1, sl0, sl1, top, pu0, pu1)


@njit(**_OPTS)
def max_min_batch(A, c, lo, hi, out):
    """Batch of :func:`max_min_item`: A (B, p, 2), c (B, p), lo/hi (B, 2); writes out (B, 2)."""
    B, p = c.shape
    for it in range(B):
        out[it, 0], out[it, 1] = max_min_item(p, A[it], c[it], lo[it, 0], lo[it, 1],
                                              hi[it, 0], hi[it, 1])

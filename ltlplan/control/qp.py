"""Batched tiny convex QPs for the CBF closed loop.

Every Monte-Carlo rollout solves, at every time step, a QP of the form::

    minimise   sum_k w_k (x_k - x0_k)^2
    subject to A x <= b

with n = 2 (the CBF-QP in the look-ahead velocity) or n = 3 (the relaxed mode
with a slack variable).  The rollouts advance in lockstep, so the QPs arrive as
a batch and are solved together.

Two backends sit behind :func:`solve_qp_batch`:

``"fast"``
    Exact active-set enumeration, vectorised over the batch with numpy.
``"cvxpy"``
    The reference: one parametrised cvxpy problem per shape, solved by Clarabel.

:func:`max_min_rate_batch` is the last-resort fallback when even the relaxed
QP is infeasible: the input in a box that maximises the smallest barrier rate.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, reduce
from itertools import combinations
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["BACKENDS", "QPBatchResult", "max_min_rate_batch", "solve_qp_batch"]

#: Names accepted by the ``backend`` argument of :func:`solve_qp_batch`.
BACKENDS: tuple[str, ...] = ("fast", "cvxpy")

# Element budget of the largest float64 temporary per chunk (~2 MB), so that
# B = 10_000, m = 12, n = 3 never materialises all candidates at once; small
# chunks also stay in cache, which measured faster than larger ones.
_CHUNK_ELEMS = 1 << 18

# Row subsets spanning less than this volume (rows are unit vectors: |sin| of
# the angle of two, |det| of three) count as linearly dependent.  Skipping
# truly dependent subsets loses nothing, since an independent one spans the
# same face; nearly dependent ones have faces ~1/_DEGENERATE away, computed
# from rounding noise.
_DEGENERATE = 1e-10

# Relative size of the rounding error in a residual (a few hundred ulps).
_ROUNDING = 64 * np.finfo(float).eps

# Clarabel's duality-gap tolerance for the reference backend.  Its default
# (1e-8) and even 1e-9 leave errors up to ~1e-6 in x on random QPs; 1e-11
# brings them to ~1e-8 where complementarity is strict, while 1e-12 sometimes
# makes Clarabel stall.  `_polish` does the rest.
_CLARABEL_GAP = 1e-11

# Rows within this (relative) distance of Clarabel's solution count as active
# when polishing it; Clarabel's x is good to a few 1e-6.
_POLISH_ACTIVE = 1e-5

# Candidates of the max-min LP may fall outside the box by rounding only.
_BOX_SLACK = 1e-9

# How far (relative to the size of the rate terms) below the best smallest rate
# the least-norm tie-break may go; it absorbs the rounding of the LP value.
_TIE = 1e-13


@dataclass(frozen=True)
class QPBatchResult:
    """Solutions of a batch of QPs.

    Attributes
    ----------
    x : numpy.ndarray
        ``(B, n)`` minimisers; rows of infeasible problems hold NaN.
    feasible : numpy.ndarray
        ``(B,)`` booleans, ``True`` where the QP has a solution.
    """

    x: np.ndarray
    feasible: np.ndarray


def solve_qp_batch(
    x0: ArrayLike,
    A: ArrayLike,
    b: ArrayLike,
    weights: ArrayLike | None = None,
    backend: str = "fast",
    tol: float = 1e-9,
) -> QPBatchResult:
    """Solve ``min sum_k w_k (x_k - x0_k)^2 s.t. A x <= b`` for a batch.

    Parameters
    ----------
    x0 : array_like, shape (B, n)
        Unconstrained targets (e.g. the nominal velocity, with slack 0).
    A : array_like, shape (B, m, n) or (m, n)
        Constraint rows; a 2-D array is shared by the whole batch.  Rows of
        zeros are allowed and mean ``0 <= b``.
    b : array_like, shape (B, m) or (m,)
        Right-hand sides.  ``+inf`` disables a row, ``-inf`` makes it
        unsatisfiable.
    weights : array_like, shape (n,), optional
        Positive diagonal weights ``w``; ones when omitted.
    backend : {"fast", "cvxpy"}
        ``"fast"`` (n <= 3) enumerates active sets exactly, vectorised over
        the batch; ``"cvxpy"`` solves each QP with Clarabel through cvxpy.
    tol : float
        Feasibility tolerance.  The fast backend accepts a row when
        ``a.x - b <= tol * (1 + |b| + max|x|)`` after scaling the row to unit
        length (in weight-scaled coordinates); the cvxpy backend hands ``tol``
        to Clarabel as its feasibility tolerance (its duality-gap tolerance
        is fixed at 1e-11) and then polishes Clarabel's answer by projecting
        onto the rows it finds active, keeping the polish only when the KKT
        conditions certify it.

    Returns
    -------
    QPBatchResult
        ``x`` of shape ``(B, n)`` (NaN rows where infeasible) and ``feasible``
        of shape ``(B,)``.

    Raises
    ------
    ValueError
        For an unknown backend, inconsistent shapes, non-positive weights,
        non-finite ``x0`` or ``A``, NaN in ``b``, or n > 3 with ``"fast"``.

    Notes
    -----
    The fast backend is exact: the optimum is the weighted projection of x0
    onto the affine hull of some linearly independent set of at most n rows,
    so it tries every such set (``C(m, 0) + ... + C(m, n)`` of them, e.g. 299
    for m = 12, n = 3), keeps the projections with non-negative multipliers
    that satisfy all rows, and returns the closest -- preferring candidates
    feasible to rounding error over those feasible only within ``tol``, which
    could otherwise undercut the optimum from a nearby face.  Sets whose rows
    are parallel to within a sine of 1e-10 are skipped (their face would lie
    ~1e10 away, lost in rounding), so a QP whose optimum is such a far vertex
    would be answered wrongly or reported infeasible.  Large batches are
    processed in chunks of bounded memory.

    Examples
    --------
    Project the point (2, 2) onto the half-plane x + y <= 2; the second
    problem asks for x <= -1 and x >= 1 at once:

    >>> import numpy as np
    >>> res = solve_qp_batch(
    ...     x0=[[2.0, 2.0], [0.0, 0.0]],
    ...     A=[[[1.0, 1.0], [0.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]]],
    ...     b=[[2.0, 0.0], [-1.0, -1.0]],
    ... )
    >>> res.x[0].round(12).tolist(), bool(res.feasible[1]), bool(np.isnan(res.x[1]).all())
    ([1.0, 1.0], False, True)
    """
    solver = _SOLVERS.get(backend)
    if solver is None:
        raise ValueError(f"unknown QP backend {backend!r}; known backends: {', '.join(BACKENDS)}")
    tol = float(tol)
    if not (np.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"tol must be a finite non-negative number, got {tol!r}")
    x0_, A_, b_, w_ = _validate(x0, A, b, weights)
    return solver(x0_, A_, b_, w_, tol)


def _validate(
    x0: ArrayLike, A: ArrayLike, b: ArrayLike, weights: ArrayLike | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    x0 = np.asarray(x0, dtype=float)
    if x0.ndim != 2 or x0.shape[1] < 1:
        raise ValueError(f"x0 must have shape (B, n) with n >= 1, got {x0.shape}")
    B, n = x0.shape
    A = np.asarray(A, dtype=float)
    if A.ndim == 2:
        A = np.broadcast_to(A, (B, *A.shape))
    if A.ndim != 3 or A.shape[0] != B or A.shape[2] != n:
        raise ValueError(f"A must have shape (B, m, n) = ({B}, m, {n}), got {A.shape}")
    m = A.shape[1]
    b = np.asarray(b, dtype=float)
    if b.ndim == 1:
        b = np.broadcast_to(b, (B, *b.shape))
    if b.shape != (B, m):
        raise ValueError(f"b must have shape (B, m) = ({B}, {m}), got {b.shape}")
    if weights is None:
        w = np.ones(n)
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != (n,):
            raise ValueError(f"weights must have shape ({n},), got {w.shape}")
        if not np.all(np.isfinite(w) & (w > 0)):
            raise ValueError("weights must be finite and strictly positive")
    if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(A))):
        raise ValueError("x0 and A must be finite")
    if np.any(np.isnan(b)):
        raise ValueError("b must not contain NaN")
    return x0, A, b, w


@cache
def _tuples(p: int, k: int) -> np.ndarray:
    """``(C(p, k), k)`` array of the k-subsets of range(p), in lexicographic order."""
    subsets = list(combinations(range(p), k))
    idx = np.array(subsets, dtype=np.intp).reshape(len(subsets), k)
    idx.flags.writeable = False  # shared through the cache
    return idx


@cache
def _active_sets(m: int, n: int) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Row subsets of size k = 0..min(m, n) and, for each, its (k-1)-subfaces.

    Entry k is ``(subsets, parents)``: ``subsets`` is ``(C(m, k), k)`` row
    indices, and ``parents[s, i]`` is the position in entry k-1 of subset s
    with its i-th row removed.
    """
    out = []
    previous: dict[tuple[int, ...], int] = {(): 0}
    for k in range(min(m, n) + 1):
        subsets = _tuples(m, k)
        parents = np.array(
            [
                [previous[s[:i] + s[i + 1 :]] for i in range(k)]
                for s in map(tuple, subsets.tolist())
            ],
            dtype=np.intp,
        ).reshape(len(subsets), k)
        parents.flags.writeable = False  # shared through the cache
        out.append((subsets, parents))
        previous = {tuple(s): pos for pos, s in enumerate(subsets.tolist())}
    return tuple(out)


def _solve_fast(
    x0: np.ndarray, A: np.ndarray, b: np.ndarray, w: np.ndarray, tol: float
) -> QPBatchResult:
    B, n = x0.shape
    m = A.shape[1]
    if n > 3:
        raise ValueError(f"the fast backend handles n <= 3, got n = {n}; use backend='cvxpy'")
    # In y = sqrt(w) x the problem is a Euclidean projection of y0 onto a polytope.
    s = np.sqrt(w)
    y0 = x0 * s
    As = A / s
    # Unit rows make the tolerance a distance and the degeneracy test a sine;
    # the max-abs pre-scaling keeps the norm from underflowing on tiny rows.
    amax = np.abs(As).max(axis=-1, initial=0.0)
    nonzero = amax > 0
    with np.errstate(over="ignore"):
        As = As / np.where(nonzero, amax, 1.0)[..., None]
        bs = b / np.where(nonzero, amax, 1.0)
        norm = np.where(nonzero, np.linalg.norm(As, axis=-1), 1.0)
        An = As / norm[..., None]
        # A zero row keeps its raw b so that "0 <= b" is judged on the caller's scale.
        bn = np.where(nonzero, bs / norm, b)

    groups = _active_sets(m, n)
    widest = max(len(subsets) for subsets, _ in groups)
    chunk = max(1, _CHUNK_ELEMS // (widest * max(m, n)))
    x = np.full((B, n), np.nan)
    feasible = np.zeros(B, dtype=bool)
    for start in range(0, B, chunk):
        sl = slice(start, start + chunk)
        # Item-minor layout, (n, m, C) and (m, C): every gather below is then a
        # 1-D take, and every row test an elementwise op -- numpy is slow at
        # fancy-indexing short rows and at reducing along a short last axis.
        AT = np.ascontiguousarray(An[sl].transpose(2, 1, 0))
        bT = np.ascontiguousarray(bn[sl].T)
        y, ok = _fast_chunk(y0[sl], AT, bT, groups, tol)
        x[sl] = y / s
        feasible[sl] = ok
    return QPBatchResult(x=x, feasible=feasible)


def _fast_chunk(
    y0: np.ndarray,
    AT: np.ndarray,
    bT: np.ndarray,
    groups: tuple[tuple[np.ndarray, np.ndarray], ...],
    tol: float,
) -> tuple[np.ndarray, np.ndarray]:
    C, n = y0.shape
    m = bT.shape[0]
    best, loose = np.full(C, np.inf), np.full(C, np.inf)
    best_y, loose_y = np.full((C, n), np.nan), np.full((C, n), np.nan)
    # An infinite |b| must not loosen the tolerance into accepting everything.
    b_scale = np.where(np.isfinite(bT), np.abs(bT), 0.0)
    A_flat = AT.reshape(n, m * C)
    b_flat = bT.reshape(m * C)
    bound = np.zeros((C, 1))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for k, (subsets, parents) in enumerate(groups):
            # A face lies inside each of its subfaces, so projecting onto it
            # costs at least as much as onto any of them: faces whose bound
            # cannot beat the best feasible point so far are never computed.
            if k:
                bound = reduce(np.maximum, [bound[:, parents[:, i]] for i in range(k)])
            ci, si = np.nonzero(bound < best[:, None])
            if ci.size == 0:
                break
            flat = [subsets[si, i] * C + ci for i in range(k)]
            a = [[A_flat[j].take(f) for j in range(n)] for f in flat]
            r = [b_flat.take(f) for f in flat]
            y0s = [y0[:, j].take(ci) for j in range(n)]
            Y, lam, volume = _face_projections(y0s, a, r)
            obj = sum((Y[j] - y0s[j]) ** 2 for j in range(n))
            obj = np.where((volume > 0) & np.isfinite(obj), obj, np.inf)
            bound[ci, si] = obj
            # The optimum projects onto a face with multipliers >= 0; others can't win.
            size = 1.0 + reduce(np.maximum, [np.abs(v) for v in Y + y0s])
            keep = obj < best.take(ci)
            for li in lam:
                keep &= li >= -tol * size
            ci, obj, volume = ci[keep], obj[keep], volume[keep]
            Y = [Yj[keep] for Yj in Y]
            size = 1.0 + reduce(np.maximum, [np.abs(Yj) for Yj in Y])
            # What rounding alone can put into a residual: evaluating it, plus
            # the forward error of y, which grows like 1/volume^2 as rows get parallel.
            r_size = reduce(np.maximum, [np.abs(ri[keep]) for ri in r], size)
            rounding = _ROUNDING * (size + r_size) / np.maximum(volume, _DEGENERATE) ** 2
            ok = np.ones(ci.shape, dtype=bool)
            exact = np.ones(ci.shape, dtype=bool)
            A_c = AT.take(ci, axis=2)
            b_c = bT.take(ci, axis=1)
            b_scale_c = b_scale.take(ci, axis=1)
            for i in range(m):
                resid = sum(A_c[j, i] * Y[j] for j in range(n)) - b_c[i]
                ok &= resid <= tol * (size + b_scale_c[i])
                exact &= resid <= rounding + _ROUNDING * b_scale_c[i]
            ci, obj, exact = ci[ok], obj[ok], exact[ok]
            Y = [Yj[ok] for Yj in Y]
            # A candidate feasible only within tol can undercut the optimum by
            # about tol * distance and, next to nearly parallel rows, sit far
            # from it; one feasible to rounding cannot undercut it.  So the
            # closest such exact candidate wins, and the others are only a
            # fallback for data that is feasible just within tol.
            _keep_closest(best, best_y, ci[exact], obj[exact], [Yj[exact] for Yj in Y])
            _keep_closest(loose, loose_y, ci, obj, Y)
    fallback = ~np.isfinite(best) & np.isfinite(loose)
    best_y[fallback] = loose_y[fallback]
    return best_y, np.isfinite(best) | fallback


def _keep_closest(
    best: np.ndarray, best_y: np.ndarray, ci: np.ndarray, obj: np.ndarray, Y: list[np.ndarray]
) -> None:
    """Update best/best_y in place with each item's closest candidate, where it is closer."""
    order = np.lexsort((obj, ci))
    first = order[np.r_[True, ci[order][1:] != ci[order][:-1]]] if ci.size else order
    win = first[obj[first] < best[ci[first]]]
    best[ci[win]] = obj[win]
    for j, Yj in enumerate(Y):
        best_y[ci[win], j] = Yj[win]


def _cross(u: list[np.ndarray], v: list[np.ndarray]) -> list[np.ndarray]:
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def _dot(u: list[np.ndarray], v: list[np.ndarray]) -> np.ndarray:
    return sum(ui * vi for ui, vi in zip(u, v))


def _face_projections(
    y0: list[np.ndarray], a: list[list[np.ndarray]], r: list[np.ndarray]
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """Projections of y0 onto the faces {a_i . y = r_i, i = 1..k}, elementwise.

    ``y0[j]`` and ``a[i][j]`` hold coordinate j (of the point, of unit row i)
    for every face.  Returns the projections per coordinate, the KKT
    multipliers per row (``y0 - y = sum_i lam_i a_i``), and the volume the
    rows span (|sin| of their angle, |det| of three; 1 for none or one row),
    which is 0 where the face is unusable: rows linearly dependent to within
    `_DEGENERATE`, or a right-hand side infinite.
    """
    n, k = len(y0), len(a)
    if k == 0:
        return y0, [], np.ones(y0[0].shape)
    if k == 1:
        # Also the vertex formula when n == 1, since a_1^2 == 1.
        lam = [_dot(a[0], y0) - r[0]]
        Y = [y0[j] - a[0][j] * lam[0] for j in range(n)]
        volume = np.any([aj != 0 for aj in a[0]], axis=0).astype(float)
    elif k == 2 and n == 2:
        (a1x, a1y), (a2x, a2y) = a
        det = a1x * a2y - a1y * a2x
        volume = np.abs(det)
        det = np.where(volume > _DEGENERATE, det, 1.0)
        Y = [(r[0] * a2y - r[1] * a1y) / det, (a1x * r[1] - a2x * r[0]) / det]
        vx, vy = y0[0] - Y[0], y0[1] - Y[1]
        lam = [(vx * a2y - vy * a2x) / det, (a1x * vy - a1y * vx) / det]
    elif k == 2:
        # Line a1.y = b1, a2.y = b2 in 3-D: a point on it via cross products
        # (better conditioned than inverting the Gram matrix), then project.
        d = _cross(a[0], a[1])
        dd = _dot(d, d)
        volume = np.sqrt(dd)
        dd = np.where(volume > _DEGENERATE, dd, 1.0)
        p = [(r[0] * u + r[1] * v) / dd for u, v in zip(_cross(a[1], d), _cross(d, a[0]))]
        t = _dot(d, [y0[j] - p[j] for j in range(3)]) / dd
        Y = [p[j] + d[j] * t for j in range(3)]
        v = [y0[j] - Y[j] for j in range(3)]
        c, g1, g2 = _dot(a[0], a[1]), _dot(a[0], v), _dot(a[1], v)
        lam = [(g1 - c * g2) / dd, (g2 - c * g1) / dd]
    else:
        normals = [_cross(a[1], a[2]), _cross(a[2], a[0]), _cross(a[0], a[1])]
        det = _dot(a[0], normals[0])
        volume = np.abs(det)
        det = np.where(volume > _DEGENERATE, det, 1.0)
        Y = [sum(r[i] * normals[i][j] for i in range(3)) / det for j in range(3)]
        v = [y0[j] - Y[j] for j in range(3)]
        lam = [_dot(v, normals[i]) / det for i in range(3)]
    usable = (volume > _DEGENERATE) & np.all(np.isfinite(r), axis=0)
    return Y, lam, np.where(usable, volume, 0.0)


# (m, n) -> (problem, x, scale, target, A, b); built once, re-solved through Parameters.
_CVXPY_PROBLEMS: dict[tuple[int, int], tuple[Any, ...]] = {}


def _cvxpy_problem(m: int, n: int) -> tuple[Any, ...]:
    import cvxpy as cp  # deferred: importing cvxpy costs ~2 s

    key = (m, n)
    if key not in _CVXPY_PROBLEMS:
        x = cp.Variable(n)
        scale = cp.Parameter(n, pos=True)
        target = cp.Parameter(n)
        # sqrt(w) * x0 is precomputed as one Parameter: a product of two
        # Parameters would break DPP and force recompilation on every solve.
        objective = cp.Minimize(cp.sum_squares(cp.multiply(scale, x) - target))
        A = cp.Parameter((m, n)) if m else None
        b = cp.Parameter(m) if m else None
        constraints = [A @ x <= b] if m else []
        _CVXPY_PROBLEMS[key] = (cp.Problem(objective, constraints), x, scale, target, A, b)
    return _CVXPY_PROBLEMS[key]


def _solve_cvxpy(
    x0: np.ndarray, A: np.ndarray, b: np.ndarray, w: np.ndarray, tol: float
) -> QPBatchResult:
    import cvxpy as cp

    B, n = x0.shape
    m = A.shape[1]
    prob, x, scale, target, A_par, b_par = _cvxpy_problem(m, n)
    s = np.sqrt(w)
    scale.value = s
    tight = {
        "tol_feas": max(tol, _CLARABEL_GAP),
        "tol_gap_abs": _CLARABEL_GAP,
        "tol_gap_rel": _CLARABEL_GAP,
    }
    out = np.full((B, n), np.nan)
    feasible = np.zeros(B, dtype=bool)
    for i in range(B):
        bi = b[i]
        if np.any(bi == -np.inf):
            continue
        target.value = s * x0[i]
        # Parameters must be finite; a zero row with b = 0 is the same as no row.
        off = bi == np.inf
        Ai, bi = np.where(off[:, None], 0.0, A[i]), np.where(off, 0.0, bi)
        if m:
            A_par.value, b_par.value = Ai, bi
        try:
            prob.solve(solver=cp.CLARABEL, **tight)
        except cp.error.SolverError:
            # Tight gaps can stall Clarabel on nearly degenerate data; its
            # defaults still give a usable, if less accurate, answer.
            try:
                prob.solve(solver=cp.CLARABEL)
            except cp.error.SolverError as exc:
                raise RuntimeError(f"Clarabel failed on QP {i}") from exc
        if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            out[i] = _polish(x.value, x0[i], Ai, bi, s, tol)
            feasible[i] = True
        elif prob.status not in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            raise RuntimeError(f"Clarabel returned status {prob.status!r} for QP {i}")
    return QPBatchResult(x=out, feasible=feasible)


def _polish(
    x: np.ndarray, x0: np.ndarray, A: np.ndarray, b: np.ndarray, s: np.ndarray, tol: float
) -> np.ndarray:
    """Clarabel's x refined onto its active face, kept only if KKT certifies it.

    An interior-point solution converges like the square root of the gap where
    complementarity is not strict (weakly active, duplicate or opposite rows),
    leaving errors ~1e-6 even at 1e-12 gaps.  The optimum is the projection
    of x0 onto the affine hull of its active rows, so projecting onto the rows
    Clarabel finds (nearly) active recovers it to rounding -- provided the
    result is primal feasible and has non-negative multipliers, which makes
    it optimal whatever the identification got wrong.
    """
    from scipy.optimize import nnls  # scipy comes with cvxpy; keep start-up lean

    y, y0, Ay = x * s, x0 * s, A / s
    scale = 1.0 + np.abs(b).max(initial=0.0) + np.abs(y).max() * np.abs(Ay).sum(1).max(initial=0)
    near = Ay @ y - b >= -_POLISH_ACTIVE * scale
    if near.any():
        As = Ay[near]
        step = np.linalg.lstsq(As, As @ y0 - b[near], rcond=None)[0]
        on_face = np.all(np.abs(As @ (y0 - step) - b[near]) <= 1e-9 * scale)
        dual_ok = nnls(As.T, step)[1] <= 1e-9 * (1.0 + np.abs(step).max())
    else:
        step, on_face, dual_ok = np.zeros_like(y0), True, True
    z = y0 - step
    certified = (
        on_face
        and dual_ok
        and np.all(Ay @ z - b <= max(tol, 1e-12) * scale)
        and np.abs(z - y).max() <= 1e-4 * scale
    )
    return z / s if certified else x


_SOLVERS: dict[str, Callable[..., QPBatchResult]] = {"fast": _solve_fast, "cvxpy": _solve_cvxpy}


def max_min_rate_batch(
    A_rate: ArrayLike, c_rate: ArrayLike, lo: ArrayLike, hi: ArrayLike
) -> np.ndarray:
    """Inputs in a box that maximise the smallest barrier rate, per batch item.

    For every item, returns ``u`` with ``lo <= u <= hi`` maximising
    ``min_i (A_rate[i] . u + c_rate[i])`` -- the "brake and turn away" input
    used when even the relaxed QP is infeasible.  The LP is solved exactly by
    evaluating every vertex of its feasible region: box corners, crossings of
    two rate planes on a box edge, and meeting points of three rate planes.
    When the maximiser is not unique, the least-norm one is returned (the
    optimal set is a polygon, and its point nearest 0 is found the same way,
    among its vertices and the feet of 0 on its edge lines), so with 0 in the
    box and rates that do not depend on u the robot stops instead of picking
    an arbitrary corner.

    Parameters
    ----------
    A_rate : array_like, shape (B, p, 2)
        Rate gradients with respect to the 2-D input, p >= 1.
    c_rate : array_like, shape (B, p)
        Rate offsets.
    lo, hi : array_like, shape (2,) or (B, 2)
        Input bounds, shared or per item, with ``lo <= hi``.

    Returns
    -------
    numpy.ndarray
        ``(B, 2)`` maximising inputs.

    Examples
    --------
    Two barriers pulling the first input component opposite ways balance at
    u_0 = 0.5; the second component is free and the least-norm choice is 0:

    >>> u = max_min_rate_batch([[[1.0, 0.0], [-1.0, 0.0]]], [[0.0, 1.0]], [-1, -1], [1, 1])
    >>> u.round(9).tolist()
    [[0.5, 0.0]]
    """
    A_rate = np.asarray(A_rate, dtype=float)
    c_rate = np.asarray(c_rate, dtype=float)
    if A_rate.ndim != 3 or A_rate.shape[2] != 2:
        raise ValueError(f"A_rate must have shape (B, p, 2), got {A_rate.shape}")
    B, p = A_rate.shape[:2]
    if p < 1:
        raise ValueError("max_min_rate_batch needs at least one rate (p >= 1)")
    if c_rate.shape != (B, p):
        raise ValueError(f"c_rate must have shape ({B}, {p}), got {c_rate.shape}")
    try:
        lo = np.broadcast_to(np.asarray(lo, dtype=float), (B, 2))
        hi = np.broadcast_to(np.asarray(hi, dtype=float), (B, 2))
    except ValueError:
        raise ValueError("lo and hi must have shape (2,) or (B, 2)") from None
    finite = [np.all(np.isfinite(v)) for v in (A_rate, c_rate, lo, hi)]
    if not all(finite):
        raise ValueError("A_rate, c_rate, lo and hi must be finite")
    if np.any(lo > hi):
        raise ValueError("lo must not exceed hi")

    pairs, triples = _tuples(p, 2), _tuples(p, 3)
    n_cand = 4 + 4 * len(pairs) + len(triples)
    chunk = max(1, _CHUNK_ELEMS // n_cand)
    out = np.empty((B, 2))
    for start in range(0, B, chunk):
        sl = slice(start, start + chunk)
        out[sl] = _max_min_chunk(A_rate[sl], c_rate[sl], lo[sl], hi[sl], pairs, triples)
    return out


def _max_min_chunk(
    A: np.ndarray,
    c: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    pairs: np.ndarray,
    triples: np.ndarray,
) -> np.ndarray:
    C = A.shape[0]
    (lo0, lo1), (hi0, hi1) = lo.T[:, :, None], hi.T[:, :, None]
    # Candidates as one (C, K) array per coordinate: corners first.
    u0 = [np.broadcast_to(lo0, (C, 2)), np.broadcast_to(hi0, (C, 2))]
    u1 = [np.hstack([lo1, hi1]), np.hstack([lo1, hi1])]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if len(pairs):
            # a_i.u + c_i = a_j.u + c_j  <=>  D.u = e, met on each box edge.
            i, j = pairs.T
            D0, D1 = A[:, i, 0] - A[:, j, 0], A[:, i, 1] - A[:, j, 1]
            e = c[:, j] - c[:, i]
            for v0 in (lo0, hi0):
                u0.append(np.broadcast_to(v0, e.shape))
                u1.append((e - D0 * v0) / D1)
            for v1 in (lo1, hi1):
                u0.append((e - D1 * v1) / D0)
                u1.append(np.broadcast_to(v1, e.shape))
        if len(triples):
            i, j, k = triples.T
            P0, P1 = A[:, i, 0] - A[:, j, 0], A[:, i, 1] - A[:, j, 1]
            Q0, Q1 = A[:, i, 0] - A[:, k, 0], A[:, i, 1] - A[:, k, 1]
            e1, e2 = c[:, j] - c[:, i], c[:, k] - c[:, i]
            det = P0 * Q1 - P1 * Q0
            u0.append((e1 * Q1 - e2 * P1) / det)
            u1.append((P0 * e2 - Q0 * e1) / det)
        U0, U1 = np.hstack(u0), np.hstack(u1)
        s0 = _BOX_SLACK * (1.0 + np.abs(lo0) + np.abs(hi0))
        s1 = _BOX_SLACK * (1.0 + np.abs(lo1) + np.abs(hi1))
        inside = (U0 >= lo0 - s0) & (U0 <= hi0 + s0) & (U1 >= lo1 - s1) & (U1 <= hi1 + s1)
        # Clipping keeps every candidate admissible, so its value below is exact.
        U0 = np.minimum(np.maximum(np.where(inside, U0, lo0), lo0), hi0)
        U1 = np.minimum(np.maximum(np.where(inside, U1, lo1), lo1), hi1)
        vals = A[:, 0, 0, None] * U0 + A[:, 0, 1, None] * U1 + c[:, 0, None]
        for r in range(1, A.shape[1]):
            np.minimum(
                vals, A[:, r, 0, None] * U0 + A[:, r, 1, None] * U1 + c[:, r, None], out=vals
            )
        vals[~inside] = -np.inf
    rows = np.arange(C)
    pick = vals.argmax(axis=1)
    top = vals[rows, pick]
    reach = np.abs(lo).max(axis=1) + np.abs(hi).max(axis=1)
    size = np.abs(c).max(axis=1) + np.abs(A).sum(axis=2).max(axis=1) * reach
    delta = (_TIE * (1.0 + np.abs(top) + size))[:, None]
    # Least-norm point of the optimal set O = {u in box : a_i.u + c_i >= top}:
    # 0 itself, or the projection of 0 onto a line carrying an edge of O (a
    # box edge or a level line a_i.u + c_i = top), or a vertex of O (two such
    # lines crossing, box corners included); the LP vertex found above is in O
    # whatever rounding does.
    g = top[:, None] - c
    a0, a1 = A[..., 0], A[..., 1]
    zero = np.zeros((C, 1))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        foot = g / (a0 * a0 + a1 * a1)
        u0 = [U0[rows, pick, None], zero, a0 * foot, lo0, hi0, zero, zero, U0[:, :4]]
        u1 = [U1[rows, pick, None], zero, a1 * foot, zero, zero, lo1, hi1, U1[:, :4]]
        for v0 in (lo0, hi0):
            u0.append(np.broadcast_to(v0, g.shape))
            u1.append((g - a0 * v0) / a1)
        for v1 in (lo1, hi1):
            u0.append((g - a1 * v1) / a0)
            u1.append(np.broadcast_to(v1, g.shape))
        if len(pairs):
            i, j = pairs.T
            det = a0[:, i] * a1[:, j] - a1[:, i] * a0[:, j]
            u0.append((g[:, i] * a1[:, j] - g[:, j] * a1[:, i]) / det)
            u1.append((a0[:, i] * g[:, j] - a0[:, j] * g[:, i]) / det)
        V0, V1 = np.hstack(u0), np.hstack(u1)
        ok = (V0 >= lo0 - s0) & (V0 <= hi0 + s0) & (V1 >= lo1 - s1) & (V1 <= hi1 + s1)
        V0 = np.minimum(np.maximum(np.where(ok, V0, lo0), lo0), hi0)
        V1 = np.minimum(np.maximum(np.where(ok, V1, lo1), lo1), hi1)
        for r in range(A.shape[1]):
            ok &= (
                A[:, r, 0, None] * V0 + A[:, r, 1, None] * V1 + c[:, r, None]
                >= top[:, None] - delta
            )
        ok[:, 0] = True
        norm2 = np.where(ok, V0 * V0 + V1 * V1, np.inf)
    best = norm2.argmin(axis=1)
    return np.stack([V0[rows, best], V1[rows, best]], axis=1)

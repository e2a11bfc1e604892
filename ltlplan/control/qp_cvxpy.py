"""The reference QP backend: one parametrised cvxpy problem per shape, solved by Clarabel
(OSQP through cvxpy where Clarabel gives up), then polished onto its active face and certified by KKT (see :func:`polish`).

cvxpy is imported on first use only (importing it costs ~2 s).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

# Clarabel's duality-gap tolerance.  Its default (1e-8) and even 1e-9 leave errors up to
# ~1e-6 in x on random QPs; 1e-11 brings them to ~1e-8 where complementarity is strict,
# while 1e-12 sometimes makes Clarabel stall.  `polish` does the rest.
_CLARABEL_GAP = 1e-11

# Rows within this (relative) distance of a solver's solution count as active when
# polishing it; Clarabel's x is good to a few 1e-6.
POLISH_ACTIVE = 1e-5
#: A polished point must lie on its face, and its multipliers be non-negative, to this
#: relative residual.
POLISH_RESIDUAL = 1e-9
#: A polished point may move this far (relative) from the solver's answer.
POLISH_REACH = 1e-4
#: Floor of the feasibility tolerance of the certificates.
CERTIFY_FLOOR = 1e-12


# (m, n) -> (problem, x, scale, target, A, b); built once, re-solved through Parameters.
_PROBLEMS: dict[tuple[int, int], tuple[Any, ...]] = {}


def problem(m: int, n: int) -> tuple[Any, ...]:
    """Return the parametrised problem of m >= 1 rows and n unknowns, built on first use:
    (problem, x, scale, target, A, b)."""
    import cvxpy as cp  # deferred: importing cvxpy costs ~2 s

    key = (m, n)
    if key not in _PROBLEMS:
        x = cp.Variable(n)
        scale = cp.Parameter(n, pos=True)
        target = cp.Parameter(n)
        # sqrt(w) * x0 is precomputed as one Parameter: a product of two
        # Parameters would break DPP and force recompilation on every solve.
        objective = cp.Minimize(cp.sum_squares(cp.multiply(scale, x) - target))
        A = cp.Parameter((m, n)) if m else None
        b = cp.Parameter(m) if m else None
        constraints = [A @ x <= b] if m else []
        _PROBLEMS[key] = (cp.Problem(objective, constraints), x, scale, target, A, b)
    return _PROBLEMS[key]


def solve(
    x0: np.ndarray, A: np.ndarray, b: np.ndarray, w: np.ndarray, tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Solve the validated batch with Clarabel; return (x, feasible), NaN rows where
    infeasible."""
    B, n = x0.shape
    s = np.sqrt(w)
    tight = {
        "tol_feas": max(tol, _CLARABEL_GAP),
        "tol_gap_abs": _CLARABEL_GAP,
        "tol_gap_rel": _CLARABEL_GAP,
    }
    out = np.full((B, n), np.nan)
    feasible = np.zeros(B, dtype=bool)
    with warnings.catch_warnings():
        # "solution may be inaccurate": the answers are polished and certified below
        warnings.simplefilter("ignore", UserWarning)
        _solve_each(x0, A, b, s, tight, tol, out, feasible)
    return out, feasible


def _attempts(tight: dict, tol: float):
    """The solver calls tried in turn until one settles: Clarabel with tight gaps, Clarabel
    with its defaults (tight gaps stall it on nearly degenerate data), then OSQP through
    cvxpy (Clarabel also gives up on some rank-deficient QPs that OSQP solves); every answer
    is polished and certified alike."""
    import cvxpy as cp

    # no warm start: Clarabel's cached state after one QP answered the next wrongly
    yield {"solver": cp.CLARABEL, "warm_start": False, **tight}
    yield {"solver": cp.CLARABEL, "warm_start": False}
    eps = max(tol, CERTIFY_FLOOR)
    yield {"solver": cp.OSQP, "warm_start": False, "eps_abs": eps, "eps_rel": eps,
           "max_iter": 200_000, "polishing": True}


def _solve_one(prob, tight: dict, tol: float, i: int) -> str:
    """Solve ``prob`` by the first attempt that settles; return its status."""
    import cvxpy as cp

    settled = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
    error = None
    for options in _attempts(tight, tol):
        try:
            prob.solve(**options)
        except cp.error.SolverError as exc:
            error = exc
            continue
        if prob.status in settled:
            return prob.status
    if prob.status is None:
        raise RuntimeError(f"no solver settled QP {i}") from error
    return prob.status


def _solve_each(x0, A, b, s, tight, tol, out, feasible):
    import cvxpy as cp

    for i in range(len(x0)):
        bi = b[i]
        if np.any(bi == -np.inf):
            continue
        Ai, bi = _without_empty_rows(A[i], bi, tol)
        if Ai is None:
            continue  # a row 0 <= b < 0: infeasible, whatever x
        if len(Ai) == 0:
            out[i], feasible[i] = x0[i], True  # no constraint left: x0 is the optimum
            continue
        prob, x, scale, target, A_par, b_par = problem(*Ai.shape)
        scale.value, target.value = s, s * x0[i]
        A_par.value, b_par.value = Ai, bi
        status = _solve_one(prob, tight, tol, i)
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            out[i] = polish(x.value, x0[i], Ai, bi, s, tol)
            feasible[i] = True
        elif status not in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            # the solvers also stall when x0 itself is feasible but on a face (the optimum
            # then has zero multipliers on active rows), with a stalled x far off; x0 is
            # then the answer, certified by its own feasibility.
            if not target_feasible(x0[i], Ai, bi, s, tol):
                raise RuntimeError(f"no solver settled QP {i} (status {status!r})")
            out[i] = x0[i]
            feasible[i] = True


def _without_empty_rows(A: np.ndarray, b: np.ndarray, tol: float):
    """Return (A, b) without the rows that constrain nothing (a zero row, or b = +inf), each
    row scaled to unit norm (the same half-space), or (None, None) when a zero row demands
    0 <= b < 0.

    Clarabel stalls, or answers the next problem wrongly, on zero rows; duplicating a real
    row in their place stalls it too. Parameters must be finite.
    """
    empty = (b == np.inf) | ~np.any(A, axis=1)
    if np.any(empty & (b < -max(tol, CERTIFY_FLOOR))):
        return None, None
    # unit rows: a row scaled by 1e-3 once made Clarabel call a feasible QP infeasible
    norms = np.linalg.norm(A[~empty], axis=1)
    return A[~empty] / norms[:, None], b[~empty] / norms


def target_feasible(x0: np.ndarray, A: np.ndarray, b: np.ndarray, s: np.ndarray,
                     tol: float) -> bool:
    """True when x0 satisfies every row, to tol on the scale `polish` uses."""
    y0, Ay = x0 * s, A / s
    scale = 1.0 + np.abs(b).max(initial=0.0) + np.abs(y0).max() * np.abs(Ay).sum(1).max(initial=0)
    return bool(np.all(Ay @ y0 - b <= max(tol, CERTIFY_FLOOR) * scale))


def polish(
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
    near = Ay @ y - b >= -POLISH_ACTIVE * scale
    if near.any():
        As = Ay[near]
        step = np.linalg.lstsq(As, As @ y0 - b[near], rcond=None)[0]
        on_face = np.all(np.abs(As @ (y0 - step) - b[near]) <= POLISH_RESIDUAL * scale)
        dual_ok = nnls(As.T, step)[1] <= POLISH_RESIDUAL * (1.0 + np.abs(step).max())
    else:
        step, on_face, dual_ok = np.zeros_like(y0), True, True
    z = y0 - step
    certified = (
        on_face
        and dual_ok
        and np.all(Ay @ z - b <= max(tol, CERTIFY_FLOOR) * scale)
        and np.abs(z - y).max() <= POLISH_REACH * scale
    )
    return z / s if certified else x

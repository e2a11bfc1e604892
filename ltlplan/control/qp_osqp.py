"""A QP backend on OSQP (installed with cvxpy), called directly: one small sparse problem
per QP, solved to tight tolerances with OSQP's own polishing, then polished onto its active
face and certified by KKT as the cvxpy backend's answers are (:func:`qp_cvxpy.polish`).

OSQP is imported on first use only.
"""

from __future__ import annotations

import numpy as np

from ltlplan.control.qp_cvxpy import polish, target_feasible

#: OSQP's absolute and relative tolerances: ADMM converges linearly, so tight ones are cheap
#: on these tiny problems, and they let the active set be identified for the polish.
OSQP_EPS = 1e-10
#: OSQP's tolerance for its certificates of primal infeasibility.
OSQP_EPS_INFEASIBLE = 1e-10
#: ADMM iterations before OSQP gives up.
OSQP_MAX_ITER = 200_000


def solve(x0: np.ndarray, A: np.ndarray, b: np.ndarray, w: np.ndarray, tol: float
          ) -> tuple[np.ndarray, np.ndarray]:
    """Solve the validated batch with OSQP; return (x, feasible), NaN rows where
    infeasible."""
    B, n = x0.shape
    out = np.full((B, n), np.nan)
    feasible = np.zeros(B, dtype=bool)
    s = np.sqrt(w)
    for i in range(B):
        x = _solve_one(x0[i], A[i], b[i], w, s, tol)
        if x is not None:
            out[i], feasible[i] = x, True
    return out, feasible


def _solve_one(x0, A, b, w, s, tol) -> np.ndarray | None:
    """The minimiser of one QP, or None when it is infeasible."""
    import osqp
    from scipy import sparse

    zero = ~np.any(A != 0.0, axis=1)
    if np.any(b == -np.inf) or np.any(zero & (b < 0.0)):
        return None
    keep = ~zero & (b < np.inf)
    Ak, bk = A[keep], b[keep]
    if not len(bk):
        return x0.copy()
    solver = osqp.OSQP()
    solver.setup(sparse.diags(2.0 * w, format="csc"), -2.0 * w * x0, sparse.csc_matrix(Ak),
                 np.full(len(bk), -np.inf), bk, verbose=False, eps_abs=OSQP_EPS,
                 eps_rel=OSQP_EPS, eps_prim_inf=OSQP_EPS_INFEASIBLE, polishing=False,
                 max_iter=OSQP_MAX_ITER)
    res = solver.solve(raise_error=False)
    status = osqp.SolverStatus
    if res.info.status_val in (status.OSQP_SOLVED, status.OSQP_SOLVED_INACCURATE):
        return polish(np.asarray(res.x, dtype=float), x0, Ak, bk, s, tol)
    if res.info.status_val in (status.OSQP_PRIMAL_INFEASIBLE,
                               status.OSQP_PRIMAL_INFEASIBLE_INACCURATE):
        return None
    if target_feasible(x0, Ak, bk, s, tol):
        return x0.copy()
    raise RuntimeError(f"OSQP returned status {res.info.status!r}")

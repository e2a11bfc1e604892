"""Batched tiny convex QPs for the CBF closed loop.

Every Monte-Carlo rollout solves, at every time step, a QP of the form::

    minimise   sum_k w_k (x_k - x0_k)^2
    subject to A x <= b

with n = 2 (the CBF-QP in the look-ahead velocity) or n = 3 (the relaxed mode
with a slack variable).  The rollouts advance in lockstep, so the QPs arrive as
a batch and are solved together.

The backends sit behind :func:`solve_qp_batch`, registered by name in one table
(:data:`_REGISTRY`; :func:`backend_names`, :func:`backend_help`), each either compiled into
the closed loop (it answers the law's QPs in place) or answering the loop's QP requests
from outside (see :mod:`ltlplan.control.law`):

``"fast"``
    Exact active-set enumeration, compiled (numba, :mod:`ltlplan.control.qp_fast`),
    item by item; the closed loop calls the same code per rollout.
``"cvxpy"``
    The reference: one parametrised cvxpy problem per shape, solved by Clarabel
    (:mod:`ltlplan.control.qp_cvxpy`).
``"osqp"``
    OSQP called directly (:mod:`ltlplan.control.qp_osqp`).

Adding a backend is one module with a ``solve(x0, A, b, w, tol) -> (x, feasible)`` and one
:class:`QPBackend` line in the table.

:func:`max_min_rate_batch` is the last-resort fallback when even the relaxed
QP is infeasible: the input in a box that maximises the smallest barrier rate.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ltlplan.control import qp_cvxpy, qp_osqp

__all__ = ["QPBackend", "QPBatchResult", "backend_help", "backend_names",
           "get_backend", "max_min_rate_batch", "register_backend", "solve_qp_batch"]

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


#: A backend's solver: (x0 (B, n), A (B, m, n), b (B, m), w (n,), tol) -> (x, feasible), on
#: validated arrays; x holds NaN rows where infeasible.
Solver = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float],
                  tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class QPBackend:
    """A QP backend: its name, a one-line description, its solver, and whether the closed
    loop runs it compiled in place (``in_loop``) or hands it the law's QPs as requests."""

    name: str
    help: str
    solve: Solver
    in_loop: bool = False


_REGISTRY: dict[str, QPBackend] = {}


def register_backend(backend: QPBackend) -> QPBackend:
    """Add ``backend`` to the registry (replacing one of the same name); return it.

    Only the compiled exact solver can run inside the loop: a backend registered with
    ``in_loop`` must be that solver.
    """
    if backend.in_loop and backend.solve is not _solve_fast:
        raise ValueError(f"backend {backend.name!r}: only the compiled solver runs in the loop")
    _REGISTRY[backend.name] = backend
    return backend


def backend_names() -> tuple[str, ...]:
    """Return the names of the registered QP backends, in registration order.

    >>> backend_names()[:3]
    ('fast', 'cvxpy', 'osqp')
    """
    return tuple(_REGISTRY)


def backend_help() -> dict[str, str]:
    """Return a one-line description of each registered QP backend, by name."""
    return {name: b.help for name, b in _REGISTRY.items()}


def get_backend(name: str) -> QPBackend:
    """Return the backend registered as ``name``; ValueError naming the known ones if none."""
    backend = _REGISTRY.get(name)
    if backend is None:
        raise ValueError(f"unknown QP backend {name!r}; known backends: "
                         f"{', '.join(backend_names())}")
    return backend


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
    backend : str
        A name of :func:`backend_names`: ``"fast"`` (n <= 3) enumerates active
        sets exactly, in compiled code; ``"cvxpy"`` solves each QP with
        Clarabel through cvxpy; ``"osqp"`` with OSQP.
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
    The fast backend is exact, with a limit on nearly parallel rows; see
    :mod:`ltlplan.control.qp_fast`.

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
    solver = get_backend(backend).solve
    tol = float(tol)
    if not (np.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"tol must be a finite non-negative number, got {tol!r}")
    x, feasible = solver(*_validate(x0, A, b, weights), tol)
    return QPBatchResult(x=x, feasible=feasible)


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


def _solve_fast(
    x0: np.ndarray, A: np.ndarray, b: np.ndarray, w: np.ndarray, tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ltlplan.control.qp_fast.solve`, imported on first use (importing numba costs
    ~0.4 s)."""
    from ltlplan.control import qp_fast

    return qp_fast.solve(x0, A, b, w, tol)


for _backend in (
    QPBackend("fast", "the exact batched solver, compiled into the closed loop", _solve_fast,
              in_loop=True),
    QPBackend("cvxpy", "cvxpy with Clarabel, polished and certified (the reference)",
              qp_cvxpy.solve),
    QPBackend("osqp", "OSQP, polished and certified", qp_osqp.solve),
):
    register_backend(_backend)

#: Names accepted by the ``backend`` argument of :func:`solve_qp_batch` at import time
#: (:func:`backend_names` also lists backends registered later).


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

    from ltlplan.control import qp_fast  # deferred: importing numba costs ~0.4 s

    return qp_fast.max_min(A_rate, c_rate, lo, hi)

"""Tests of ltlplan.control.qp: the batched CBF QPs and the max-min-rate fallback.

The fast backend is checked three independent ways: against the cvxpy/Clarabel
reference on a few hundred QPs, against KKT certificates (primal feasibility
plus multipliers recovered by non-negative least squares) on thousands, and
against scipy's linprog for every infeasibility it claims.  Test QPs come
from constructions whose answer is known where possible: an optimum planted
through its KKT conditions, infeasibility planted through a Farkas
certificate, or, for plain random data, a Chebyshev-ball LP that decides
feasibility with a margin.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, nnls

from ltlplan.control import qp, qp_cvxpy
from ltlplan.control.qp import QPBatchResult, backend_names, max_min_rate_batch, solve_qp_batch

ROOT = Path(__file__).resolve().parents[1]

# Plain random instances whose Chebyshev radius is this close to 0 are too
# close to the feasibility boundary to have an unambiguous answer.
MARGIN = 1e-3


# ---------------------------------------------------------------- generators


def planted_optimum(rng, m, n, w):
    """A feasible QP whose optimum xf is planted through its KKT conditions.

    Up to n rows pass through xf with positive multipliers, and x0 is placed
    so that stationarity holds there.  Every further row is merely satisfied
    at xf (often with equality, as a duplicate, a scaled or opposite copy of
    an active row, or a zero row), which cannot move the optimum.
    """
    xf = rng.normal(size=n)
    k = int(rng.integers(0, min(m, n) + 1))
    A = rng.normal(size=(m, n))
    slack = np.where(rng.random(m) < 0.3, 0.0, rng.uniform(0.05, 2.0, m))
    slack[:k] = 0.0
    for i in range(k, m):
        if k and rng.random() < 0.35:
            src = int(rng.integers(0, k))
            kind = rng.integers(0, 3)
            A[i] = A[src] * (1.0, rng.uniform(0.1, 5.0), -rng.uniform(0.1, 5.0))[kind]
            if kind == 2:
                slack[i] = 0.0  # opposite copy of an active row: an equality pair
        elif rng.random() < 0.1:
            A[i] = 0.0
    b = A @ xf + slack
    lam = rng.uniform(0.1, 2.0, k) * (rng.random(k) < 0.9)
    x0 = xf + (A[:k].T @ lam) / (2.0 * w)
    perm = rng.permutation(m)
    return x0, A[perm], b[perm], True, xf


def planted_infeasible(rng, m, n):
    """An infeasible QP: q <= n + 1 rows with lam >= 0, lam.A = 0 and lam.b < 0."""
    A = rng.normal(size=(m, n))
    b = rng.normal(size=m)
    q = int(rng.integers(1, min(m, n + 1) + 1))
    if q == 1:
        A[0], b[0] = 0.0, -rng.uniform(0.5, 2.0)  # zero row with 0 <= b < 0
    else:
        lam = rng.uniform(0.2, 2.0, q - 1)
        A[q - 1] = -lam @ A[: q - 1]
        b[q - 1] = -lam @ b[: q - 1] - rng.uniform(0.5, 2.0)
    perm = rng.permutation(m)
    x0 = rng.normal(scale=2.0, size=n)
    return x0, A[perm], b[perm], False, np.full(n, np.nan)


def plain_random(rng, m, n):
    """Random data; feasibility is decided later by `chebyshev_radius`."""
    A = rng.normal(size=(m, n))
    b = rng.normal(loc=0.3, size=m)
    return rng.normal(scale=2.0, size=n), A, b, None, np.full(n, np.nan)


def relaxed_mode(rng, m):
    """The relaxed CBF-QP in (mu, eps): soft rows a.mu - eps <= b, a box, -eps <= 0."""
    A = np.zeros((m, 3))
    b = np.zeros(m)
    A[:4, :2] = [[1, 0], [-1, 0], [0, 1], [0, -1]]
    b[:4] = rng.uniform(0.5, 2.0)
    A[4 : m - 1, :2] = rng.normal(size=(m - 5, 2))
    A[4 : m - 1, 2] = -1.0
    b[4 : m - 1] = rng.normal(loc=-0.5, size=m - 5)
    A[m - 1, 2] = -1.0
    x0 = np.r_[rng.normal(scale=2.0, size=2), 0.0]
    return x0, A, b, True, np.full(3, np.nan)


def make_batch(seed, count, m, n):
    """count QPs of shape (m, n) from a mix of the families, with shared weights.

    Returns x0, A, b, w, status (True/False/None) and the planted optimum
    (NaN where unknown).
    """
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.2, 5.0, n)
    items = []
    for _ in range(count):
        u = rng.random()
        if n == 3 and m >= 6 and u < 0.1:
            items.append(relaxed_mode(rng, m))
        elif u < 0.55:
            items.append(planted_optimum(rng, m, n, w))
        elif u < 0.75:
            items.append(planted_infeasible(rng, m, n))
        else:
            items.append(plain_random(rng, m, n))
    x0, A, b, status, xstar = (np.array(v) for v in zip(*items))
    return x0, A, b, w, status, xstar


def chebyshev_radius(A, b):
    """Largest s with a ball of radius s inside {A x <= b} (capped at 1); < 0 if empty."""
    norms = np.linalg.norm(A, axis=1)
    n = A.shape[1]
    res = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=np.c_[A, norms],
        b_ub=b,
        bounds=[(None, None)] * n + [(None, 1.0)],
    )
    assert res.status == 0, res.message
    return -res.fun


def resolve_status(A, b, status):
    """Fill in unknown statuses by the Chebyshev LP; None stays for borderline cases."""
    out = status.copy()
    for i in np.flatnonzero([s is None for s in status]):
        r = chebyshev_radius(A[i], b[i])
        out[i] = True if r > MARGIN else False if r < -MARGIN else None
    return out


def linprog_says_infeasible(A, b):
    res = linprog(np.zeros(A.shape[1]), A_ub=A, b_ub=b, bounds=[(None, None)] * A.shape[1])
    assert res.status in (0, 2), res.message
    return res.status == 2


def kkt_violation(x, x0, A, b, w):
    """(primal violation, stationarity residual) of x, both scaled to be ~1e-16 at exact."""
    r = A @ x - b
    scale = 1.0 + np.abs(b).max(initial=0.0) + np.abs(x).max() * np.abs(A).sum(1).max(initial=0.0)
    primal = max(r.max(initial=-np.inf), 0.0) / scale
    g = 2.0 * w * (x - x0)
    active = r >= -1e-7 * scale
    if active.any():
        _, stat = nnls(A[active].T, -g)
    else:
        stat = np.linalg.norm(g)
    return primal, stat / (1.0 + np.linalg.norm(g) + np.abs(A).max(initial=0.0))


def assert_certified(res, x0, A, b, w, status, xstar):
    """The fast result agrees with the known status, KKT, planted optima and linprog."""
    known = np.array([s is not None for s in status])
    truth = np.array([bool(s) for s in status])
    assert np.array_equal(res.feasible[known], truth[known])
    assert np.all(np.isnan(res.x[~res.feasible]))
    assert np.all(np.isfinite(res.x[res.feasible]))
    for i in np.flatnonzero(res.feasible):
        primal, stat = kkt_violation(res.x[i], x0[i], A[i], b[i], w)
        assert primal < 1e-9 and stat < 1e-7, (i, primal, stat)
    planted = np.isfinite(xstar).all(1)
    err = np.abs(res.x[planted] - xstar[planted]).max(initial=0.0)
    assert err < 1e-7
    for i in np.flatnonzero(~res.feasible):
        assert linprog_says_infeasible(A[i], b[i]), i


# ------------------------------------------------------ fast against cvxpy


@pytest.mark.parametrize("n, m, seed", [(2, 5, 1), (2, 9, 2), (3, 6, 3), (3, 9, 4)])
def test_backends_agree(n, m, seed):
    x0, A, b, w, status, xstar = make_batch(seed, 75, m, n)
    fast = solve_qp_batch(x0, A, b, w, backend="fast")
    ref = solve_qp_batch(x0, A, b, w, backend="cvxpy")
    status = resolve_status(A, b, status)
    known = np.array([s is not None for s in status])
    assert known.sum() >= 70
    assert np.array_equal(fast.feasible[known], ref.feasible[known])
    assert np.array_equal(fast.feasible[known], status[known].astype(bool))
    assert 0 < fast.feasible.sum() < len(x0)
    both = fast.feasible & ref.feasible
    assert np.abs(fast.x[both] - ref.x[both]).max() < 1e-6
    assert np.all(np.isnan(ref.x[~ref.feasible]))
    planted = np.isfinite(xstar).all(1)
    assert np.abs(fast.x[planted] - xstar[planted]).max() < 1e-9
    assert np.abs(ref.x[planted] - xstar[planted]).max() < 1e-6


# --------------------------------------------- fast against certificates


@pytest.mark.parametrize(
    "n, m, count, seed",
    [(2, 4, 400, 10), (2, 8, 400, 11), (2, 13, 300, 12), (3, 4, 400, 13), (3, 7, 400, 14),
     (3, 12, 300, 15), (3, 20, 100, 16)],
)  # fmt: skip
def test_fast_certified(n, m, count, seed):
    x0, A, b, w, status, xstar = make_batch(seed, count, m, n)
    status = resolve_status(A, b, status)
    res = solve_qp_batch(x0, A, b, w)
    assert_certified(res, x0, A, b, w, status, xstar)


def test_large_batch_is_exact_item_by_item():
    rng = np.random.default_rng(5)
    B, m, n = 10_000, 12, 3
    A = rng.normal(size=(B, m, n))
    b = rng.normal(loc=1.0, size=(B, m))
    x0 = rng.normal(size=(B, n))
    res = solve_qp_batch(x0, A, b)
    assert res.x.shape == (B, n) and res.feasible.shape == (B,)
    assert 0.2 < res.feasible.mean() < 0.95
    sample = rng.choice(B, 300, replace=False)
    w = np.ones(n)
    for i in sample[res.feasible[sample]]:
        primal, stat = kkt_violation(res.x[i], x0[i], A[i], b[i], w)
        assert primal < 1e-9 and stat < 1e-7
    for i in sample[~res.feasible[sample]][:40]:
        assert linprog_says_infeasible(A[i], b[i])
    # An item's answer does not depend on the batch it is solved in: bit-identical alone.
    for i in range(100):
        one = solve_qp_batch(x0[i : i + 1], A[i : i + 1], b[i : i + 1])
        assert one.feasible[0] == res.feasible[i]
        assert np.array_equal(one.x[0], res.x[i], equal_nan=True)


@pytest.mark.parametrize("scale", [1e-3, 1e3, 1e6])
def test_fast_is_scale_invariant(scale):
    """Scaling the problem, its rows or its weights moves the answer only as it should."""
    x0, A, b, w, _, xstar = make_batch(30, 300, 7, 3)
    base = solve_qp_batch(x0, A, b, w)
    planted = np.isfinite(xstar).all(1)
    shrunk = solve_qp_batch(x0 * scale, A, b * scale, w)
    assert np.array_equal(shrunk.feasible, base.feasible)
    assert np.abs(shrunk.x[planted] / scale - xstar[planted]).max() < 1e-9
    rows = np.random.default_rng(31).choice([1.0, scale], size=A.shape[:2])
    rescaled = solve_qp_batch(x0, A * rows[..., None], b * rows, w)
    reweighted = solve_qp_batch(x0, A, b, w * scale)
    for other in (rescaled, reweighted):
        assert np.array_equal(other.feasible, base.feasible)
        assert np.nanmax(np.abs(other.x - base.x)) < 1e-9


# ------------------------------------------------------ hand-made cases

BOX = [[1, 0], [-1, 0], [0, 1], [0, -1]]

CASES = {
    # name: (x0, A, b, weights, expected x or None for infeasible)
    "inside": ([0.2, -0.3], BOX, [1, 1, 1, 1], None, [0.2, -0.3]),
    "vertex": ([3.0, 5.0], BOX, [1, 1, 1, 1], None, [1.0, 1.0]),
    "duplicate rows": ([3.0, 5.0], BOX + [[1, 0], [0, 1]], [1, 1, 1, 1, 1, 1], None, [1, 1]),
    "parallel rows": ([3.0, 0.5], BOX + [[2, 0]], [1, 1, 1, 1, 1.5], None, [0.75, 0.5]),
    "equality pair": ([0.0, 0.0], [[1, 1], [-1, -1]], [1, -1], None, [0.5, 0.5]),
    "zero row ok": ([3.0, 0.0], [[1, 0], [0, 0]], [1, 0], None, [1.0, 0.0]),
    "zero row bad": ([0.0, 0.0], [[1, 0], [0, 0]], [1, -1e-3], None, None),
    "parallel infeasible": ([0.0, 0.0], [[1, 0], [-1, 0]], [-1, -1], None, None),
    "triangle infeasible": ([0, 0], [[1, 0], [0, 1], [-1, -1]], [0, 0, -0.5], None, None),
    # Projecting onto the third row alone lands within tol of x = 0, 1e-5 away
    # and slightly closer to x0 than the true optimum: it must not win.
    "nearly parallel rows": ([1.0, 0.0], [[1, 0], [-1, 0], [1, 1e-5]], [0, 0, 0], None, [0, 0]),
    "feasible within tol": ([1.0, 0.0], [[1, 0], [-1, 0]], [0, -1e-12], None, [0, 0]),
    "weighted": ([1.0, 1.0], [[1, 1]], [0], [1.0, 4.0], [-0.6, 0.6]),
    "relaxed": ([1, 0, 0], [[1, 0, -1], [0, 0, -1]], [0.5, 0], [1, 1, 10], [6 / 11, 0, 1 / 22]),
    "degenerate vertex 3d": (
        [2.0, 2.0, 2.0],
        [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, 1, 1]],
        [1, 1, 1, 2, 3],
        None,
        [1.0, 1.0, 1.0],
    ),
}


@pytest.mark.parametrize("backend", backend_names())
@pytest.mark.parametrize("name", CASES)
def test_hand_made(name, backend):
    x0, A, b, w, expected = CASES[name]
    res = solve_qp_batch([x0], [A], [b], weights=w, backend=backend)
    assert isinstance(res, QPBatchResult)
    if expected is None:
        assert not res.feasible[0] and np.isnan(res.x[0]).all()
    else:
        assert res.feasible[0]
        atol = 1e-12 if backend == "fast" else 1e-7
        np.testing.assert_allclose(res.x[0], expected, rtol=0, atol=atol)


def test_tolerance_decides_borderline_feasibility():
    args = ([[1.0, 0.0]], [[[1, 0], [-1, 0]]], [[0, -1e-12]])
    assert solve_qp_batch(*args).feasible[0]
    assert not solve_qp_batch(*args, tol=0.0).feasible[0]
    assert not solve_qp_batch(*args, tol=1e-13).feasible[0]


@pytest.mark.parametrize("backend", backend_names())
def test_infinite_rhs_and_no_rows(backend):
    x0 = [[3.0, 5.0], [3.0, 5.0], [0.0, 0.0]]
    A = [[[1, 0], [0, 1]]] * 3
    b = [[1, np.inf], [np.inf, np.inf], [1, -np.inf]]
    res = solve_qp_batch(x0, A, b, backend=backend)
    assert res.feasible.tolist() == [True, True, False]
    np.testing.assert_allclose(res.x[:2], [[1, 5], [3, 5]], atol=1e-7)
    empty = solve_qp_batch([[1.0, 2.0]], np.zeros((1, 0, 2)), np.zeros((1, 0)), backend=backend)
    assert empty.feasible.tolist() == [True]
    np.testing.assert_allclose(empty.x, [[1.0, 2.0]], atol=1e-7)


def test_shared_rows_and_empty_batch():
    rng = np.random.default_rng(7)
    A, b = rng.normal(size=(6, 2)), rng.uniform(0.1, 1, 6)
    x0 = rng.normal(scale=3, size=(20, 2))
    shared = solve_qp_batch(x0, A, b)
    explicit = solve_qp_batch(x0, np.broadcast_to(A, (20, 6, 2)), np.broadcast_to(b, (20, 6)))
    assert np.array_equal(shared.x, explicit.x) and shared.feasible.all()
    none = solve_qp_batch(np.zeros((0, 3)), np.zeros((0, 5, 3)), np.zeros((0, 5)))
    assert none.x.shape == (0, 3) and none.feasible.shape == (0,)


def test_bad_arguments():
    x0, A, b = np.zeros((2, 2)), np.zeros((2, 3, 2)), np.ones((2, 3))
    with pytest.raises(ValueError, match="fast, cvxpy, osqp"):
        solve_qp_batch(x0, A, b, backend="gurobi")
    with pytest.raises(ValueError, match="A must"):
        solve_qp_batch(x0, np.zeros((2, 3, 3)), b)
    with pytest.raises(ValueError, match="b must"):
        solve_qp_batch(x0, A, np.ones((2, 4)))
    with pytest.raises(ValueError, match="weights"):
        solve_qp_batch(x0, A, b, weights=[1.0, 0.0])
    with pytest.raises(ValueError, match="weights"):
        solve_qp_batch(x0, A, b, weights=[1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="NaN"):
        solve_qp_batch(x0, A, np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="finite"):
        solve_qp_batch(np.full((2, 2), np.inf), A, b)
    with pytest.raises(ValueError, match="tol"):
        solve_qp_batch(x0, A, b, tol=-1.0)
    with pytest.raises(ValueError, match="n <= 3"):
        solve_qp_batch(np.zeros((1, 4)), np.zeros((1, 2, 4)), np.ones((1, 2)))


def test_cvxpy_backend_retries_a_stalled_clarabel(monkeypatch):
    """Clarabel can stop at its iteration limit at the tight gaps, even on a QP whose x0 is
    feasible; the reference backend then solves again at Clarabel's defaults."""
    import cvxpy as cp

    x0, A, b = [[3.0, 5.0], [0.2, -0.3]], [BOX, BOX], [[1, 1, 1, 1], [1, 1, 1, 1]]
    solve_qp_batch(x0, A, b, backend="cvxpy")  # build the problem of this shape
    prob = qp_cvxpy.problem(4, 2)[0]
    real = prob.solve
    tight_calls = []

    def stalling(*args, **kwargs):
        out = real(*args, **kwargs)
        if kwargs.get("tol_gap_abs") is not None:
            tight_calls.append(1)
            prob._status = cp.USER_LIMIT
        return out

    monkeypatch.setattr(prob, "solve", stalling)
    res = solve_qp_batch(x0, A, b, backend="cvxpy")
    assert len(tight_calls) == 2 and res.feasible.all()
    np.testing.assert_allclose(res.x, [[1.0, 1.0], [0.2, -0.3]], atol=1e-7)


def test_cvxpy_backend_answers_a_feasible_target_on_a_face():
    """A CBF-QP of the substation site whose x0 (the CPFF velocity, scaled onto the box
    face v = v_max) satisfies every row: Clarabel stops at its iteration limit on it, far
    from x0; the answer is x0 itself."""
    x0 = [1.00698595849638, -0.00288734906613053]
    A = [[0.9933916008165654, 0.11477424548696227], [-0.9933916008165654, -0.11477424548696227],
         [-0.11477424548696227, 0.9933916008165654], [0.11477424548696227, -0.9933916008165654],
         [-0.7729678565664359, -0.6344451849569746], [0.9862039121378184, -0.1655350225301644],
         [0.6753111235363891, 0.7375329731124024], [-0.0, -1.0]]
    b = [1.0, 1.0, 0.4, 0.4, 2.142914335936138, 14.58669900038996, 6.529815838196535,
         1.037063348363148]
    for backend in backend_names():
        res = solve_qp_batch([x0], [A], [b], backend=backend)
        assert res.feasible[0]
        np.testing.assert_allclose(res.x[0], x0, rtol=0, atol=1e-9)


def test_cvxpy_backend_never_guesses_when_clarabel_stalls(monkeypatch):
    """With Clarabel stalling on every attempt, a feasible x0 is returned and anything else
    is an error."""
    import cvxpy as cp

    A, b = [[[1.0, 0.0], [0.0, 1.0]]], [[1.0, 1.0]]
    solve_qp_batch([[0.0, 0.0]], A, b, backend="cvxpy")  # build the problem of this shape
    prob = qp_cvxpy.problem(2, 2)[0]
    real = prob.solve

    def stalling(*args, **kwargs):
        out = real(*args, **kwargs)
        prob._status = cp.USER_LIMIT
        return out

    monkeypatch.setattr(prob, "solve", stalling)
    res = solve_qp_batch([[0.5, 1.0]], A, b, backend="cvxpy")  # on the face y = 1
    assert res.feasible[0] and res.x[0].tolist() == [0.5, 1.0]
    with pytest.raises(RuntimeError, match="user_limit"):
        solve_qp_batch([[3.0, 0.0]], A, b, backend="cvxpy")


def test_cvxpy_backend_handles_more_variables():
    res = solve_qp_batch([[2.0, 2, 2, 2]], [[[1.0, 1, 1, 1]]], [[4.0]], backend="cvxpy")
    np.testing.assert_allclose(res.x, [[1.0, 1, 1, 1]], atol=1e-7)


def test_importing_does_not_import_cvxpy():
    code = ("import sys, ltlplan.control.qp; "
            "assert not {'cvxpy', 'osqp', 'numba'} & set(sys.modules)")
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=ROOT)


# -------------------------------------------------------- hypothesis

small_int = st.integers(-3, 3).map(float)


@st.composite
def planted_grid_qp(draw):
    """Integer-grid QPs (exactly parallel or clearly apart rows) with a planted optimum."""
    n = draw(st.sampled_from([2, 3]))
    m = draw(st.integers(1, 7))
    A = np.array(draw(st.lists(small_int, min_size=m * n, max_size=m * n))).reshape(m, n)
    xf = np.array(draw(st.lists(small_int, min_size=n, max_size=n))) / 2
    slack = np.array(draw(st.lists(st.sampled_from([0.0, 0.0, 0.5, 2.0]), min_size=m, max_size=m)))
    lam = np.array(draw(st.lists(st.sampled_from([0.0, 0.5, 1.0, 3.0]), min_size=m, max_size=m)))
    lam[slack > 0] = 0.0  # multipliers only on rows active at xf
    w = np.array(draw(st.lists(st.sampled_from([0.5, 1.0, 4.0]), min_size=n, max_size=n)))
    x0 = xf + (A.T @ lam) / (2 * w)
    return x0, A, A @ xf + slack, w, xf


@settings(max_examples=150, deadline=None)
@given(planted_grid_qp())
def test_hypothesis_planted_optimum(case):
    x0, A, b, w, xf = case
    res = solve_qp_batch(x0[None], A[None], b[None], w)
    assert res.feasible[0]
    np.testing.assert_allclose(res.x[0], xf, rtol=0, atol=1e-9)


@st.composite
def grid_qp(draw):
    n = draw(st.sampled_from([2, 3]))
    m = draw(st.integers(1, 6))
    A = np.array(draw(st.lists(small_int, min_size=m * n, max_size=m * n))).reshape(m, n)
    b = np.array(draw(st.lists(small_int, min_size=m, max_size=m)))
    x0 = np.array(draw(st.lists(small_int, min_size=n, max_size=n))) * 1.5
    return x0, A, b


@settings(max_examples=100, deadline=None)
@given(grid_qp(), st.randoms(use_true_random=False))
def test_hypothesis_invariances(case, rnd):
    """Row order, positive row scaling and duplicated rows never change the answer."""
    x0, A, b = case
    m = len(b)
    perm = np.array(rnd.sample(range(m), m))
    scale = np.array([rnd.choice([0.25, 1.0, 8.0]) for _ in range(m)])
    dup = rnd.randrange(m)
    variants = [
        (A, b),
        (A[perm], b[perm]),
        (A * scale[:, None], b * scale),
        (np.vstack([A, A[dup]]), np.r_[b, b[dup]]),
    ]
    results = [solve_qp_batch(x0[None], Av[None], bv[None]) for Av, bv in variants]
    base = results[0]
    if base.feasible[0]:
        primal, stat = kkt_violation(base.x[0], x0, A, b, np.ones(len(x0)))
        assert primal < 1e-9 and stat < 1e-7
    else:
        assert linprog_says_infeasible(A, b)
    for other in results[1:]:
        assert other.feasible[0] == base.feasible[0]
        if base.feasible[0]:
            np.testing.assert_allclose(other.x[0], base.x[0], rtol=0, atol=1e-9)


# ------------------------------------------------------------ max-min rate


def max_min_by_linprog(A, c, lo, hi):
    """max t s.t. t <= A_i.u + c_i, lo <= u <= hi, as a linprog in (u, t)."""
    res = linprog(
        [0.0, 0.0, -1.0],
        A_ub=np.c_[-A, np.ones(len(c))],
        b_ub=c,
        bounds=[(lo[0], hi[0]), (lo[1], hi[1]), (None, None)],
    )
    assert res.status == 0, res.message
    return -res.fun


def min_rate(u, A, c):
    return (A @ u + c).min()


@pytest.mark.parametrize("shared_box", [True, False])
def test_max_min_rate_matches_linprog(shared_box):
    rng = np.random.default_rng(21 + shared_box)
    for p in (1, 2, 3, 5, 9):
        B = 60
        A = rng.normal(size=(B, p, 2))
        # Some rates share gradients (ties) or do not depend on u at all.
        A[: B // 4, -1] = A[: B // 4, 0]
        A[B // 4 : B // 3] = 0.0
        c = rng.normal(size=(B, p))
        if shared_box:
            lo, hi = np.array([-1.0, -0.5]), np.array([2.0, 0.5])
            los, his = np.broadcast_to(lo, (B, 2)), np.broadcast_to(hi, (B, 2))
        else:
            los = -rng.uniform(0, 2, (B, 2))
            his = los + rng.uniform(0, 3, (B, 2)) * (rng.random((B, 1)) < 0.9)
            lo, hi = los, his
        u = max_min_rate_batch(A, c, lo, hi)
        assert u.shape == (B, 2)
        assert np.all(u >= los) and np.all(u <= his)
        for i in range(B):
            best = max_min_by_linprog(A[i], c[i], los[i], his[i])
            assert abs(min_rate(u[i], A[i], c[i]) - best) <= 1e-7 * (1 + abs(best)), (p, i)


def test_max_min_rate_prefers_least_norm():
    rng = np.random.default_rng(23)
    # Rates independent of u: every input is optimal, so the robot stops.
    u = max_min_rate_batch(np.zeros((3, 2, 2)), rng.normal(size=(3, 2)), [-1, -1], [1, 1])
    np.testing.assert_array_equal(u, 0.0)
    # A box away from the origin: the least-norm point of the box.
    u = max_min_rate_batch(np.zeros((1, 1, 2)), [[0.0]], [0.5, -2.0], [1.0, -1.0])
    np.testing.assert_allclose(u, [[0.5, -1.0]])
    # Only u_0 matters; the optimum is the segment u_0 = 0.5, and u_1 = 0 on it.
    u = max_min_rate_batch([[[1.0, 0.0], [-1.0, 0.0]]], [[0.0, 1.0]], [-1, -1], [1, 1])
    np.testing.assert_allclose(u, [[0.5, 0.0]], atol=1e-9)
    # Flat in u_1, so each maximiser is a whole segment and u_1 = 0 on the least-norm one;
    # check that, and the least-norm point of the optimal set solved directly by cvxpy.
    B, p = 40, 3
    A = rng.normal(size=(B, p, 2))
    A[:, :, 1] = 0.0
    c = rng.normal(size=(B, p))
    u = max_min_rate_batch(A, c, [-1, -1], [1, 1])
    np.testing.assert_allclose(u[:, 1], 0.0, atol=1e-12)
    for i in range(B):
        t = min_rate(u[i], A[i], c[i])
        assert t >= max_min_by_linprog(A[i], c[i], [-1, -1], [1, 1]) - 1e-7
        rows = np.vstack([-A[i], BOX])
        rhs = np.r_[c[i] - t + 1e-9, 1, 1, 1, 1]
        ref = solve_qp_batch(np.zeros((1, 2)), rows[None], rhs[None], backend="cvxpy")
        np.testing.assert_allclose(u[i], ref.x[0], atol=1e-6)


def test_max_min_rate_bad_arguments():
    A, c = np.zeros((2, 3, 2)), np.zeros((2, 3))
    with pytest.raises(ValueError, match="p >= 1"):
        max_min_rate_batch(np.zeros((2, 0, 2)), np.zeros((2, 0)), [-1, -1], [1, 1])
    with pytest.raises(ValueError, match="c_rate"):
        max_min_rate_batch(A, np.zeros((2, 4)), [-1, -1], [1, 1])
    with pytest.raises(ValueError, match="lo must not exceed hi"):
        max_min_rate_batch(A, c, [1, -1], [-1, 1])
    with pytest.raises(ValueError, match="lo and hi"):
        max_min_rate_batch(A, c, [-1, -1, -1], [1, 1, 1])


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1, 6).flatmap(
        lambda p: st.tuples(
            st.lists(small_int, min_size=2 * p, max_size=2 * p),
            st.lists(small_int, min_size=p, max_size=p),
        )
    ),
    st.tuples(small_int, small_int),
    st.tuples(st.sampled_from([0.0, 0.5, 2.0]), st.sampled_from([0.0, 1.0, 3.0])),
)
def test_hypothesis_max_min_rate(rates, lo, width):
    A = np.array(rates[0]).reshape(-1, 2)
    c = np.array(rates[1])
    lo = np.array(lo)
    hi = lo + np.array(width)
    u = max_min_rate_batch(A[None], c[None], lo, hi)[0]
    assert np.all(u >= lo) and np.all(u <= hi)
    best = max_min_by_linprog(A, c, lo, hi)
    assert abs(min_rate(u, A, c) - best) <= 1e-7 * (1 + abs(best))


# -------------------------------------------------------- the registry


def test_registry_names_and_help():
    names = qp.backend_names()
    assert names[:3] == ("fast", "cvxpy", "osqp")
    assert set(qp.backend_help()) == set(names)
    assert all(isinstance(h, str) and h for h in qp.backend_help().values())
    assert [qp.get_backend(n).in_loop for n in names[:3]] == [True, False, False]


def test_a_registered_backend_answers_the_loops_requests(monkeypatch):
    """A backend registered by name is what the closed loop asks: one that records its
    calls and delegates to cvxpy flies the fast backend's trajectory."""
    import dataclasses

    from ltlplan.sim.simulate import simulate
    from ltlplan.workspace import load_workspace

    calls = []

    def recording(x0, A, b, w, tol):
        calls.append(len(x0))
        return qp_cvxpy.solve(x0, A, b, w, tol)

    monkeypatch.setattr(qp, "_REGISTRY", dict(qp._REGISTRY))
    qp.register_backend(qp.QPBackend("recording", "cvxpy, counted", recording))
    assert "recording" in qp.backend_names()
    with pytest.raises(ValueError, match="only the compiled solver"):
        qp.register_backend(qp.QPBackend("bad", "", recording, in_loop=True))
    ws = load_workspace(ROOT / "workspaces" / "paper_fig1.yaml")
    ws = dataclasses.replace(ws, controller=dataclasses.replace(ws.controller, t_max=4.0))
    a = simulate(ws, noise_scale=0, qp="fast").rollouts
    b = simulate(ws, noise_scale=0, qp="recording").rollouts
    assert sum(calls) == (a.lam > 0).sum() > 0  # one QP per step under the barrier
    assert np.abs(a.states - b.states).max() < 1e-9

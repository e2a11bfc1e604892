"""Throughput of the batched CBF-QP solver: the fast backend against cvxpy/Clarabel.

Both backends solve the same seeded batch of 1000 QPs with m = 8 rows and n = 2
variables, in this run: a speed box |mu_i| <= 1 plus four random barrier rows
a . mu <= b whose right-hand sides are drawn so that over a third of the
batch is infeasible (the case the controller falls back on the relaxed QP for).
The fast backend is timed as the best of several repeats (it takes
milliseconds); the cvxpy backend once, after a warm-up solve that pays for
building and compiling its parametrised problem.  The script also checks that
the two backends agree.

``python bench/bench_qp.py [--batch B] [--seed S]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ltlplan.control.qp import solve_qp_batch

M, N = 8, 2


def make_batch(batch: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return x0 (B, 2), A (B, 8, 2), b (B, 8): a speed box and four barrier rows."""
    rng = np.random.default_rng(seed)
    box = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    normals = rng.normal(size=(batch, M - 4, N))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    A = np.concatenate([np.broadcast_to(box, (batch, 4, N)), -normals], axis=1)
    b = np.concatenate([np.ones((batch, 4)), rng.normal(loc=0.4, size=(batch, M - 4))], axis=1)
    x0 = rng.normal(scale=1.5, size=(batch, N))
    return x0, A, b


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    x0, A, b = make_batch(args.batch, args.seed)

    solve_qp_batch(x0[:1], A[:1], b[:1], backend="cvxpy")  # import, build, compile
    t = time.perf_counter()
    ref = solve_qp_batch(x0, A, b, backend="cvxpy")
    t_cvxpy = time.perf_counter() - t

    times = []
    for _ in range(7):
        t = time.perf_counter()
        fast = solve_qp_batch(x0, A, b, backend="fast")
        times.append(time.perf_counter() - t)
    t_fast = min(times)

    same = np.array_equal(fast.feasible, ref.feasible)
    both = fast.feasible & ref.feasible
    err = float(np.abs(fast.x[both] - ref.x[both]).max(initial=0.0))
    rate_fast, rate_cvxpy = args.batch / t_fast, args.batch / t_cvxpy
    print(f"batch {args.batch} QPs, m = {M}, n = {N}, {fast.feasible.mean():.0%} feasible")
    print(f"fast  backend: {rate_fast:12,.0f} QPs/s  ({t_fast * 1e3:8.2f} ms, best of 7)")
    print(f"cvxpy backend: {rate_cvxpy:12,.0f} QPs/s  ({t_cvxpy * 1e3:8.2f} ms)")
    print(f"speed ratio fast/cvxpy: {rate_fast / rate_cvxpy:,.0f}x")
    print(f"agreement: feasibility {'identical' if same else 'DIFFERS'}, max |dx| = {err:.1e}")


if __name__ == "__main__":
    main()

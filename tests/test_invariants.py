"""Invariants under property tests (issue 10, item 6), on random small sites and formulas:

- ``check`` and ``plan`` agree (classification, reason, exit code);
- classes are monotone in the safety radii for formulas whose obstacle APs occur only
  negated: a larger safety radius never turns infeasible or possibly feasible into feasible,
  nor infeasible into possibly feasible;
- seeded simulations reproduce bit for bit, and rollout k of seed s is rollout 0 of s + k;
- the fast and cvxpy QP backends agree on generated QPs, infeasible ones included;
- the trajectory CSV's clearances (its ``h_min`` column, and recomputed from its x, y) equal
  the JSON's ``min_clearance``.

Sites are a few metres wide at 0.5 m and flights a few seconds, so each example is fast.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from ltlplan.exceptions import InputError
from ltlplan.workspace import workspace_from_dict

PROPERTY = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                          HealthCheck.filter_too_much])
RANK = {"infeasible": 0, "possibly_feasible": 1, "feasible": 2}

# formulas whose obstacle APs (obs, o0, o1, ...) occur only under a negation
NEGATED_ONLY = ["G !obs & F a", "G !obs & F a & F b", "G !obs & G F a", "!obs U a",
                "G !obs & G F a & G F b", "G !obs & F (a & F b)", "G !o0 & F a",
                "G (!o0 & !o1) & F b", "G !obs & (F a | F b)", "F a & G !(obs | b)", "F a"]
ANY_FORMULA = [*NEGATED_ONLY, "F obs", "G F o0 & F a", "G !a", "F a & G !a", "a U obs",
               "G !obs & F b & G !b"]


# ------------------------------------------------------------------------------ sites


@st.composite
def sites(draw, obstacles_min: int = 0) -> dict:
    """A workspace dict: a few metres at 0.5 m, start in the first cell, 0-3 disc
    obstacles o0, o1, ... and two regions a, b."""
    width, height = draw(st.sampled_from([3, 4, 5])), draw(st.sampled_from([2, 3, 4]))
    obstacles = []
    for k in range(draw(st.integers(obstacles_min, 3))):
        radius = draw(st.sampled_from([0.1, 0.25, 0.4, 0.6]))
        obstacles.append({
            "name": f"o{k}",
            "center": [draw(st.integers(0, 2 * width)) / 2, draw(st.integers(0, 2 * height)) / 2],
            "radius": radius,
            "safety_radius": radius + draw(st.sampled_from([0.0, 0.1, 0.3, 0.5])),
        })

    def rect() -> dict:
        x0 = draw(st.integers(0, 2 * width - 1)) / 2
        y0 = draw(st.integers(0, 2 * height - 1)) / 2
        return {"min": [x0, y0], "max": [min(width, x0 + draw(st.sampled_from([0.5, 1.0]))),
                                         min(height, y0 + draw(st.sampled_from([0.5, 1.0])))]}

    return {
        "bounds": {"x": [0, width], "y": [0, height]},
        "grid": {"resolution": 0.5, "connectivity": draw(st.sampled_from([4, 8]))},
        "start": {"x": 0.25, "y": 0.25, "theta": 0.0},
        "obstacles": obstacles,
        "regions": [{"name": "a", "rect": rect()}, {"name": "b", "rect": rect()}],
        "controller": {"t_max": 4.0},
    }


def load(data: dict):
    """The workspace of ``data``; a site the reader refuses (start inside an obstacle's
    safety radius, say) is not an example."""
    try:
        return workspace_from_dict(copy.deepcopy(data), "site.yaml")
    except InputError:
        assume(False)


def _uses(formula: str, ws) -> bool:
    aps = {"obs", "a", "b", *(o.name for o in ws.obstacles)}
    words = set(formula.replace("(", " ").replace(")", " ").replace("!", " ").split())
    return {w for w in words if w.islower()} <= aps


def _classify(ws, formula: str) -> str | None:
    """check's classification, or None when planning refuses the grid (a start-cell
    artefact: an InputError, not a class)."""
    from ltlplan.planning import check

    try:
        return check(ws, formula=formula).classification
    except InputError:
        return None


# ------------------------------------------------------------------------------ CLI


def _cli(folder: Path, *args: str):
    from click.testing import CliRunner

    from ltlplan.cli import main

    old = os.getcwd()
    os.chdir(folder)
    try:
        result = CliRunner().invoke(main, list(args), env={"NO_COLOR": "1"})
    finally:
        os.chdir(old)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory() as path:
        yield Path(path)


def _write_site(folder: Path, data: dict) -> Path:
    import yaml

    work = Path(tempfile.mkdtemp(dir=folder))
    (work / "site.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    return work


@settings(PROPERTY, max_examples=100)
@given(data=sites(), formula=st.sampled_from(ANY_FORMULA))
def test_check_and_plan_agree(folder, data, formula):
    ws = load(data)
    assume(_uses(formula, ws))
    work = _write_site(folder, data)
    checked = _cli(work, "check", "site.yaml", "--formula", formula, "--json")
    planned = _cli(work, "plan", "site.yaml", "--formula", formula, "--json")
    assert checked.exit_code == planned.exit_code, (checked.stderr, planned.stderr)
    if checked.exit_code == 2:  # both refused: the same first line
        assert checked.stderr.splitlines()[0] == planned.stderr.splitlines()[0]
        return
    c, p = json.loads(checked.stdout), json.loads(planned.stdout)
    event(c["classification"])
    assert c["classification"] == p["classification"]
    assert c["reason"] == p["reason"]
    assert c["discrete"]["cost"] == p["cost"]
    assert checked.exit_code == {"feasible": 0, "infeasible": 1,
                                 "possibly_feasible": 3}[c["classification"]]


# ------------------------------------------------------------------------------ monotone


@settings(PROPERTY, max_examples=80)
@given(data=sites(obstacles_min=1), formula=st.sampled_from(NEGATED_ONLY),
       grow=st.lists(st.sampled_from([0.0, 0.1, 0.25, 0.5, 1.0]), min_size=3, max_size=3))
def test_larger_safety_radii_never_improve_the_class(data, formula, grow):
    ws = load(data)
    assume(_uses(formula, ws))
    larger = copy.deepcopy(data)
    for o, extra in zip(larger["obstacles"], grow):
        o["safety_radius"] += extra
    assume(any(grow[: len(data["obstacles"])]))
    wider = load(larger)
    before, after = _classify(ws, formula), _classify(wider, formula)
    assume(before is not None and after is not None)
    event(f"{before} -> {after}")
    assert RANK[after] <= RANK[before], (before, after)


# ------------------------------------------------------------------------------ seeds


def _simulate(ws, seed: int, runs: int):
    from ltlplan.sim.simulate import simulate

    try:
        return simulate(ws, formula="G !obs & F a", runs=runs, seed=seed)
    except InputError:  # the look-ahead point starts inside a barrier
        assume(False)


def _arrays(rolls) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in vars(rolls).items() if isinstance(v, np.ndarray)}


@settings(PROPERTY, max_examples=40)
@given(data=sites(), seed=st.integers(0, 2**31))
def test_seeded_runs_reproduce_bit_for_bit(data, seed):
    ws = load(data)
    first, second = _simulate(ws, seed, 2), _simulate(ws, seed, 2)
    a, b = _arrays(first.rollouts), _arrays(second.rollouts)
    assert a.keys() == b.keys() and "states" in a
    for key in a:
        assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, key
        assert np.array_equal(a[key], b[key], equal_nan=True), key
        assert a[key].tobytes() == b[key].tobytes(), key  # -0.0 and NaN payloads too
    assert first.metrics == second.metrics
    event(f"{first.classification}, {int(first.rollouts.steps.max())} steps max")


@settings(PROPERTY, max_examples=20)
@given(data=sites(), seed=st.integers(0, 2**31))
def test_rollout_k_is_seeded_seed_plus_k(data, seed):
    """The --runs help: "rollout k is seeded SEED + k", whatever the other rollouts do."""
    ws = load(data)
    both, alone = _simulate(ws, seed, 2), _simulate(ws, seed + 1, 1)
    n = int(alone.rollouts.steps[0])
    assert int(both.rollouts.steps[1]) == n
    assert np.array_equal(both.rollouts.states[:n, 1], alone.rollouts.states[:n, 0])
    assert both.metrics[1] == alone.metrics[0]


# ------------------------------------------------------------------------------ QP backends


# rounded, so that no row is a denormal's worth from zero
coefficient = st.floats(-3, 3).map(lambda v: round(v, 3))


@st.composite
def qp_batches(draw):
    """B QPs with n in {2, 3} variables, m in 1..7 rows: plain random data, zero rows,
    duplicated and opposite rows, and a pair of contradicting rows (infeasible)."""
    n, m, batch = draw(st.integers(2, 3)), draw(st.integers(1, 7)), draw(st.integers(1, 6))
    x0 = np.array(draw(st.lists(st.lists(coefficient, min_size=n, max_size=n),
                                min_size=batch, max_size=batch)))
    A = np.array(draw(st.lists(st.lists(st.lists(coefficient, min_size=n, max_size=n),
                                        min_size=m, max_size=m),
                               min_size=batch, max_size=batch)))
    b = np.array(draw(st.lists(st.lists(coefficient, min_size=m, max_size=m),
                               min_size=batch, max_size=batch)))
    for k in range(batch):
        kind = draw(st.sampled_from(["plain", "plain", "zero", "copy", "contradict"]))
        if kind == "zero":
            A[k, 0] = 0.0
        elif kind == "copy" and m > 1:
            A[k, 1] = -A[k, 0] * draw(st.sampled_from([1.0, 2.0]))
        elif kind == "contradict" and m > 1:
            A[k, 1] = -A[k, 0]
            b[k, 1] = -b[k, 0] - draw(st.floats(0.5, 2))
    w = np.array(draw(st.lists(st.floats(0.1, 10), min_size=n, max_size=n)))
    return x0, A, b, w


def _feasibility_margin(A: np.ndarray, b: np.ndarray) -> float:
    """The largest s <= 1 with A x + s |a_i| <= b for some x (a row of zeros reads 0 <= b):
    positive for a set with interior, negative for an empty one."""
    norms = np.linalg.norm(A, axis=1)
    zero = norms == 0
    if np.any(b[zero] < 0):
        return float(np.min(b[zero]))
    rows = ~zero
    if not rows.any():
        return 1.0
    n = A.shape[1]
    res = linprog(np.r_[np.zeros(n), -1.0], A_ub=np.c_[A[rows], norms[rows]], b_ub=b[rows],
                  bounds=[(None, None)] * n + [(None, 1.0)], method="highs")
    if res.status == 2:
        return -1.0
    return float(-res.fun)


def _all_zero_then(A1: np.ndarray, b1: np.ndarray, backend: str):
    """Solve a batch of two: a QP whose rows are all zero (0 <= 0), then (x0 = 0, A1, b1)."""
    from ltlplan.control.qp import solve_qp_batch

    m, n = A1.shape
    return solve_qp_batch(np.zeros((2, n)), np.stack([np.zeros((m, n)), A1]),
                          np.stack([np.zeros(m), b1]), backend=backend)


# infeasible: a row of zeros with b = -1 (0 <= -1)
PRIMED = (np.array([[0.0, 1.0], [0.0, 0.008], [0.008, -1.0], [0.0, 0.0]]),
          np.array([0.0, 0.0, 0.0, -1.0]))


def test_cvxpy_backend_after_an_all_zero_qp():
    """Found by the property below: warm-started after an all-zero QP, Clarabel answered
    the next QP of the same shape wrongly (this infeasible one came back feasible)."""
    fast, ref = _all_zero_then(*PRIMED, "fast"), _all_zero_then(*PRIMED, "cvxpy")
    assert fast.feasible.tolist() == [True, False]
    assert ref.feasible.tolist() == fast.feasible.tolist()


# feasible, answer (0, 0): a zero row, then -x2 <= 0 and -2 x2 <= 1, weights (1, 4)
STALLS = (np.array([[0.0, -2.0]]), np.array([[[0.0, 0.0], [0.0, -1.0], [0.0, -2.0]]]),
          np.array([[0.0, 0.0, 1.0]]), np.array([1.0, 4.0]))


def test_cvxpy_backend_stalls():
    """Found by the property below: zero rows and parallel rows stalled Clarabel (the
    backend raised 'Clarabel failed')."""
    from ltlplan.control.qp import solve_qp_batch

    ref = solve_qp_batch(*STALLS, backend="cvxpy")
    assert ref.feasible.tolist() == [True]
    np.testing.assert_allclose(ref.x, [[0.0, 0.0]], atol=1e-9)


# feasible, answer (0.2211..., -2, 3.333...): one zero row among six plain ones, w = (1, .5, 1)
USER_LIMIT = (np.array([[0.0, 0.0, 1.0]]),
              np.array([[[0, 2, 0], [0, 0, 0], [-1, 1, 1], [0, 2.75, 1.875], [0, 0, -0.375],
                         [-1.5, 1.875, 1.562], [2, 0, -1]]], dtype=float),
              np.array([[2, 0, 2, 0.75, -1.25, 1.125, 0]], dtype=float),
              np.array([1.0, 0.5, 1.0]))


def test_cvxpy_backend_user_limit():
    """A zero row among parallel ones with unequal weights once made Clarabel stop at its
    iteration limit ('user_limit') and the backend raise."""
    from ltlplan.control.qp import solve_qp_batch

    fast = solve_qp_batch(*USER_LIMIT, backend="fast")
    ref = solve_qp_batch(*USER_LIMIT, backend="cvxpy")
    assert ref.feasible.tolist() == fast.feasible.tolist() == [True]
    np.testing.assert_allclose(ref.x, fast.x, rtol=1e-6, atol=1e-6)


@settings(PROPERTY, max_examples=200)
@given(case=qp_batches())
def test_fast_and_cvxpy_backends_agree(case):
    from ltlplan.control.qp import solve_qp_batch

    x0, A, b, w = case
    margins = np.array([_feasibility_margin(A[k], b[k]) for k in range(len(x0))])
    keep = np.abs(margins) > 1e-4  # too close to the boundary to have one answer
    assume(keep.any())
    x0, A, b, margins = x0[keep], A[keep], b[keep], margins[keep]
    fast = solve_qp_batch(x0, A, b, w, backend="fast")
    ref = solve_qp_batch(x0, A, b, w, backend="cvxpy")
    np.testing.assert_array_equal(fast.feasible, margins > 0)
    np.testing.assert_array_equal(ref.feasible, margins > 0)
    assert np.isnan(fast.x[~fast.feasible]).all() and np.isnan(ref.x[~ref.feasible]).all()
    ok = fast.feasible
    event(f"{int(ok.sum())} feasible, {int((~ok).sum())} infeasible")
    np.testing.assert_allclose(fast.x[ok], ref.x[ok], rtol=1e-6, atol=1e-6)


# ------------------------------------------------------------------------------ CSV vs JSON


def _number(text: str) -> float:
    return math.inf if text == "inf" else float(text)


@settings(PROPERTY, max_examples=40)
@given(data=sites(obstacles_min=1), seed=st.integers(0, 1000))
def test_csv_clearances_equal_the_json(folder, data, seed):
    ws = load(data)
    work = _write_site(folder, data)
    result = _cli(work, "simulate", "site.yaml", "--formula", "G !obs & F a", "-o", "out",
                  "--json", "--no-plots", "--seed", str(seed))
    assume(result.exit_code != 2)  # e.g. the look-ahead point starts inside a barrier
    assert result.exit_code in (0, 1, 3, 5), result.stderr
    summary = json.loads(result.stdout)
    with open(work / "out" / "trajectory.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == summary["steps"] > 0
    h = [_number(r["h_min"]) for r in rows]
    assert min(h) == summary["min_clearance"]
    assert min(_number(r["h_physical_min"]) for r in rows) == summary["min_physical_clearance"]
    # and from the positions, with the discs' own formula
    xy = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    recomputed = np.min([np.hypot(xy[:, 0] - o.core[0][0], xy[:, 1] - o.core[0][1])
                         - o.safety_radius for o in ws.obstacles], axis=0)
    np.testing.assert_allclose(recomputed, h, rtol=0, atol=1e-9)
    assert recomputed.min() == pytest.approx(summary["min_clearance"], abs=1e-9)

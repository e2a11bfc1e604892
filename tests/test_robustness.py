"""rho from the noise: the Ornstein–Uhlenbeck bound it rests on, checked by simulation, and
how the planner's inflation follows it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.stats import norm

from ltlplan import robustness
from ltlplan.workspace import workspace_from_dict


def _ws(**blocks):
    return workspace_from_dict({"bounds": {"x": [0, 10], "y": [0, 10]},
                                "grid": {"resolution": 0.5, **blocks.pop("grid", {})},
                                "start": {"x": 1, "y": 1}, **blocks})


@pytest.mark.parametrize("alpha, sigma", [(1.0, 0.02), (4.0, 0.05), (0.5, 0.1)])
def test_a_barrier_held_at_rho_is_negative_as_often_as_the_formula_says(alpha, sigma):
    """Euler–Maruyama of dh = (rho - alpha h) dt + sigma_h dW, as the simulator integrates a
    barrier whose robust constraint binds: the share of steps with h < 0 is Phi(-z) for the
    rho that ``robustness`` derives at per-step risk Phi(-z)."""
    dt, per_step = 0.02, 0.01
    # a workspace whose horizon and risk give exactly that chance per step
    ws = _ws(noise={"sigma": [sigma, sigma, 0.0]},
             controller={"alpha": alpha, "dt": dt, "t_max": 0.4, "risk": per_step * 0.4 / dt})
    rho = robustness.rho(ws)
    s = robustness.sigma_h(ws)
    assert s == pytest.approx(sigma)
    assert rho == pytest.approx(norm.isf(per_step) * s * math.sqrt(alpha / 2))
    rng = np.random.default_rng(1)
    runs, steps = 4000, 1500
    h = rng.normal(rho / alpha, s / math.sqrt(2 * alpha), runs)
    below = 0
    for _ in range(steps):
        h += (rho - alpha * h) * dt + s * math.sqrt(dt) * rng.standard_normal(runs)
        below += int((h < 0).sum())
    share = below / (runs * steps)
    # Euler at alpha dt <= 0.08 spreads the process a few per cent more than the exact OU
    assert 0.8 * per_step < share < 1.35 * per_step, share


def test_rho_scales_with_the_noise_and_an_explicit_rho_overrides():
    ws = _ws()
    assert robustness.rho(ws, 3.0) == pytest.approx(3 * robustness.rho(ws))
    assert robustness.rho(ws, 0.0) == 0.0
    assert robustness.rho_hard(ws) > robustness.rho(ws) > 0
    fixed = _ws(controller={"rho": 0.2})
    assert robustness.rho(fixed, 5.0) == robustness.rho_hard(fixed) == 0.2


def test_inflation_is_lookahead_plus_rho_over_alpha_unless_given():
    ws = _ws(vehicle={"lookahead": 0.3}, controller={"alpha": 2.0})
    assert robustness.inflation(ws) == pytest.approx(0.3 + robustness.rho(ws) / 2.0)
    assert robustness.inflation(_ws(grid={"inflate": 0.4}), 9.0) == 0.4


def test_inflated_site_keeps_the_targets_bare():
    ws = _ws(obstacles=[{"name": "a", "center": [5, 5], "radius": 0.5, "safety_radius": 1.0},
                        {"name": "b", "center": [8, 8], "radius": 0.5, "safety_radius": 1.0}])
    grown = robustness.inflated(ws, 0.25, keep=frozenset({"b"}))
    a, b = grown.obstacles
    assert (a.radius, a.safety_radius) == (0.75, 1.25)
    assert (b.radius, b.safety_radius) == (0.5, 1.0)


PROBABILITIES = sorted(np.geomspace(1e-300, 0.999, 400).tolist() + [0.5, 0.025, 1e-9])


def test_upper_quantile_is_scipys_normal_isf():
    """The stdlib quantile gives the numbers scipy.stats gave (the margin must not move)."""
    for p in PROBABILITIES:
        assert robustness.upper_quantile(p) == pytest.approx(norm.isf(p), rel=1e-12, abs=1e-12)


def test_upper_quantile_inverts_the_normal_tail():
    """P(N(0, 1) > z) = erfc(z / sqrt 2) / 2 returns p (relative 1e-12 down to p = 1e-20, where
    the tail's slope z amplifies z's last bit), and z falls as p grows."""
    zs = [robustness.upper_quantile(p) for p in PROBABILITIES]
    assert all(a > b for a, b in itertools.pairwise(zs))
    for p, z in zip(PROBABILITIES, zs):
        if p >= 1e-20:
            assert math.erfc(z / math.sqrt(2)) / 2 == pytest.approx(p, rel=1e-12)


@pytest.mark.parametrize("name", ["paper_fig1", "powerline", "substation", "patrol3"])
def test_shipped_workspaces_keep_their_margins(name):
    """rho and the inflation of the shipped sites, against the formula with scipy's quantile."""
    from ltlplan.workspace import load_workspace

    ws = load_workspace(f"workspaces/{name}.yaml")
    c = ws.controller
    for risk, got in ((c.risk, robustness.rho(ws)), (c.risk_hard, robustness.rho_hard(ws))):
        if c.rho != "auto":
            assert got == float(c.rho)
            continue
        per_step = risk * c.dt / max(robustness.horizon(ws), c.dt)
        s = robustness.sigma_h(ws)
        want = 0.0 if s == 0 else norm.isf(per_step) * s * math.sqrt(c.alpha / 2)
        assert got == pytest.approx(want, rel=1e-12, abs=1e-15)

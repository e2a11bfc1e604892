"""Soft tasks on an inspection compare the objective's value (issue 21): the kept set is the
heaviest feasible one and, among those, the least by seconds or Wh, as a brute force over an
explicit product with energy (every level a state, every swap an edge) finds; on this site
the set the least length keeps is not the one the least time keeps."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest
from test_sorties import QUANTUM, _site, brute_force

from ltlplan.interfaces import spot as spot_tool
from ltlplan.planning.soft import select_soft, subset_spec
from ltlplan.spec.automaton import buchi
from ltlplan.spec.formula import resolve_spec
from ltlplan.synth.sorties import graph_of
from ltlplan.transys.grid import build_grid
from ltlplan.transys.product import build_product
from ltlplan.workspace import workspace_from_dict

HARD = "G !obs"
#: two tasks no plan does together: the near photo (c, a long hover) or the far one (a)
SOFT = [{"name": "near", "formula": "F photo_c & G !photo_a", "weight": 1},
        {"name": "far", "formula": "F photo_a & G !photo_c", "weight": 1},
        {"name": "extra", "formula": "F photo_b", "weight": 0.5}]


def _ws(energy: float, battery: bool = True):
    data = _site(energy)
    data["actions"][2]["hover"] = 12  # photo_c: near the pad, but a long hover
    data["spec"] = {"hard": HARD, "soft": SOFT}
    # flying at 1 m/s draws 120 W, hovering 360 W: time and energy order plans apart
    data["vehicle"]["power"] = [[0, 360], [1, 120], [2, 120]]
    if not battery:
        data["vehicle"].pop("battery")
    return workspace_from_dict(data)


def _brute(ws, objective: str) -> tuple[tuple[int, ...], float]:
    """The heaviest set with a plan, then the least objective (brute force), then the
    least indices."""
    spec = resolve_spec(ws, None, None, ())
    budget = int(np.floor(ws.battery.usable_wh / QUANTUM + 1e-9))
    found = []
    for r in range(len(spec.soft) + 1):
        for kept in combinations(range(len(spec.soft)), r):
            formula = subset_spec(spec, kept).formula
            grid = build_grid(ws, polarity=spot_tool.polarities(formula))
            graph = graph_of(ws, build_product(grid, buchi(formula)), objective,
                             quantum_wh=QUANTUM)
            cost = brute_force(graph, budget)
            if cost is not None:
                found.append((-sum(spec.soft[i].weight for i in kept), cost, kept))
    _, cost, kept = min(found)
    return kept, cost


@pytest.mark.parametrize("objective", ["length", "time", "energy"])
def test_soft_tasks_keep_the_set_the_brute_force_keeps_by_the_objective(objective):
    ws = _ws(5.0)
    spec = resolve_spec(ws, None, None, ())
    chosen = select_soft(ws, spec, objective=objective)
    kept, cost = _brute(ws, objective)
    assert chosen.kept == kept, (objective, chosen.kept, kept)
    # the batteries are not binding here, so the coarse quantum does not change the optimum
    assert chosen.cost == pytest.approx(cost, abs=1e-6)


def test_length_and_time_keep_different_tasks():
    ws = _ws(5.0)
    spec = resolve_spec(ws, None, None, ())
    by = {k: select_soft(ws, spec, objective=k).kept for k in ("length", "time")}
    names = {k: [spec.soft[i].name for i in v] for k, v in by.items()}
    assert "near" in names["length"] and "far" in names["time"], names


def test_soft_tasks_without_a_battery_compare_seconds():
    ws = _ws(5.0, battery=False)
    spec = resolve_spec(ws, None, None, ())
    chosen = select_soft(ws, spec)  # actions, no battery: the objective is time
    assert [spec.soft[i].name for i in chosen.kept] == ["far", "extra"]
    # the cost is seconds: the far photo's flight at 1 m/s and both hovers, at least
    assert chosen.cost >= 5 + 2 + 3

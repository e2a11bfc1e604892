"""Issue 20, items 3, 4 and 10: the class and its reason name the cause that no grid
resolution removes: an enclosure, a formula asking to enter an obstacle, a tree cutting a
held corridor (found without refining), a corridor narrower than the noise tube."""

from __future__ import annotations

import pytest
import shapely

from ltlplan.planning import check
from ltlplan.workspace import workspace_from_dict


def _rect(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def _sheds() -> dict:
    """A goal ringed by four polygon sheds; refinement runs (the coarse optimistic labels
    leak between them); a pole obstacle far away."""
    return {"bounds": {"x": [0, 20], "y": [0, 20]},
            "grid": {"resolution": 1.0, "min_resolution": 0.25},
            "start": {"x": 1, "y": 1},
            "obstacles": [
                {"name": "shed_n", "polygon": _rect(7, 12.3, 13, 13), "safety_buffer": 0.3},
                {"name": "shed_s", "polygon": _rect(7, 7, 13, 7.7), "safety_buffer": 0.3},
                {"name": "shed_w", "polygon": _rect(7, 7.7, 7.7, 12.3), "safety_buffer": 0.3},
                {"name": "trees_e", "polygon": _rect(12.3, 7.7, 13, 12.3),
                 "safety_buffer": 0.3},
                {"name": "pole", "center": [3, 15], "radius": 0.3, "safety_radius": 0.8}],
            "regions": [{"name": "closeup", "disc": {"center": [10, 10], "radius": 1.0}}]}


def test_a_goal_ringed_by_sheds_is_named_enclosed_by_them_even_where_refinement_runs():
    site = _sheds()
    ws = workspace_from_dict(site)
    result = check(ws, formula="G !obs & F closeup")
    assert result.classification == "infeasible"
    assert "order" not in result.reason
    assert "enclosed by shed_n, shed_s, shed_w, trees_e" in result.reason, result.reason
    # the claim holds in continuous space: the closeup is cut off from the start
    sheds = shapely.union_all([o.geometry.buffer(o.radius) for o in ws.obstacles])
    free = shapely.box(0, 0, 20, 20).difference(sheds)
    home = next(p for p in free.geoms if p.contains(shapely.Point(1, 1)))
    assert not home.intersects(shapely.Point(10, 10).buffer(1.0))
    # with a gap in the east trees the same site is feasible: the ring was the cause
    site["obstacles"][3]["polygon"] = _rect(12.3, 7.7, 13, 9.0)
    assert check(workspace_from_dict(site), formula="G !obs & F closeup"
                 ).classification == "feasible"


def test_a_formula_asking_to_enter_an_obstacle_says_so():
    result = check(workspace_from_dict(_sheds()), formula="G !obs & F pole")
    assert result.classification == "infeasible"
    assert "order" not in result.reason
    assert "F pole asks to enter obstacle pole, which G !obs forbids" in result.reason


def _line(length: float, tree: tuple[float, float] | None, width: float = 1.2,
          min_resolution: float = 0.0625) -> dict:
    """A line inspected along one corridor (y = 16, ``width`` wide), a tree ``oak`` of
    physical radius 0.75 at ``tree``."""
    obstacles = [{"name": "tower1", "center": [5, 20], "radius": 0.8, "safety_radius": 2.0},
                 {"name": "tower2", "center": [length - 5, 20], "radius": 0.8,
                  "safety_radius": 2.0}]
    if tree is not None:
        obstacles.append({"name": "oak", "center": list(tree), "radius": 0.75,
                          "safety_radius": 1.25})
    return {"bounds": {"x": [0, length], "y": [0, 30]},
            "grid": {"resolution": 0.5, "connectivity": 8, "min_resolution": min_resolution},
            "start": {"x": 2, "y": 2}, "obstacles": obstacles,
            "lines": [{"name": "line_a", "points": [[5, 20], [length - 5, 20]],
                       "clearance": 1.5}],
            "inspections": [{"name": "span", "line": "line_a", "from": 0.02, "to": 0.98,
                             "standoff": 4.0, "side": "right", "width": width}],
            "spec": "G !obs & F (span_start & (span U span_end))"}


def test_a_tree_across_the_only_corridor_is_named_without_refining():
    result = check(workspace_from_dict(_line(100.0, (50.3, 16.1))))
    assert result.classification == "infeasible"
    # the blocker holds at every resolution: the first one is the only one searched
    assert result.discrete["grid"]["resolution"] == 0.5
    assert "'span'" in result.reason and "without oak it could be done" in result.reason
    # the cause is the tree: moved 3 m off the corridor, the site is feasible
    moved = check(workspace_from_dict(_line(100.0, (50.3, 13.0))))
    assert moved.classification == "feasible"


@pytest.mark.parametrize("noise_scale", [1.0, 10.0])
def test_a_corridor_narrower_than_its_noise_tube_is_not_feasible(noise_scale):
    result = check(workspace_from_dict(_line(50.0, None)), noise_scale=noise_scale)
    tube, half_width = result.discrete["tube"], 1.2 / 2
    if tube <= half_width:
        assert result.classification == "feasible"
        return
    assert result.classification == "infeasible"
    assert "'span'" in result.reason and "0.6 m" in result.reason
    assert f"{tube:.3g} m noise tube" in result.reason

"""The oracle's own geometry on hand-computed points, so that the oracle can be wrong only in
ways these numbers would show (it is compared with ltlplan elsewhere)."""

from __future__ import annotations

import math

import oracle
import pytest
from conftest import BASE_WS

from ltlplan.workspace import workspace_from_dict


def _site(**parts) -> oracle.Site:
    data = {"bounds": {"x": [-10, 20], "y": [-10, 20]}, "grid": {"resolution": 1},
            "start": {"x": -9.5, "y": -9.5}, **parts}
    return oracle.read_site(data)


def _labels(site, *points):
    return [set(lab) for lab in oracle.labels_of_points(site, points)]


def test_straight_corridor_is_a_flat_ended_band_on_one_side():
    # line (0,0)-(10,0); right of it walking east is y < 0; band y in [-3.5, -2.5], x in [0, 10]
    site = _site(lines=[{"name": "l", "points": [[0, 0], [10, 0]], "clearance": 0.5}],
                 inspections=[{"name": "s", "line": "l", "from": 0.2, "to": 0.8,
                               "standoff": 3.0, "side": "right", "width": 1.0}])
    inside, left, near, far, before, after = _labels(
        site, (5, -3), (5, 3), (5, -2.4), (5, -3.6), (1.9, -3), (8.1, -3))
    assert inside == {"s"}
    assert left == near == far == before == after == set()
    # the first and last width (1 m) of the stretch [2, 8]
    assert _labels(site, (2.5, -3), (7.5, -3), (5, -3)) == [{"s", "s_start"}, {"s", "s_end"},
                                                            {"s"}]
    # edges: the outer edge is in (closed band), the inner edge is in (closure of the difference)
    assert _labels(site, (5, -3.5), (5, -2.5), (2.0, -3)) == [{"s"}, {"s"}, {"s", "s_start"}]
    # the conductor: strictly inside its clearance
    assert _labels(site, (5, 0.49), (5, 0.5), (10.25, 0.25)) == [{"l", "obs"}, set(),
                                                              {"l", "obs"}]


def test_bent_corridor_has_a_round_outer_corner_and_a_mitred_inner_one():
    # (0,0) -> (4,0) -> (4,4): a left turn; its right side is the outer side of the bend
    line = [{"name": "l", "points": [[0, 0], [4, 0], [4, 4]], "clearance": 0.5}]
    right = _site(lines=line, inspections=[{"name": "s", "line": "l", "standoff": 2.0,
                                            "side": "right", "width": 1.0}])
    c, r = (4, 0), 2.0
    on_arc = (c[0] + r * math.cos(-math.pi / 4), c[1] + r * math.sin(-math.pi / 4))
    box_corner = (c[0] + r, c[1] - r)  # 2.83 from the joint: outside the round corner
    assert _labels(right, on_arc, box_corner) == [{"s"}, set()]
    left = _site(lines=line, inspections=[{"name": "s", "line": "l", "standoff": 2.0,
                                           "side": "left", "width": 1.0}])
    # inside the bend the two strips meet at the mitre: (2, 2) is 2 from both segments
    assert _labels(left, (2, 2), (1.6, 1.6), (2.4, 2.4)) == [{"s"}, {"s"}, {"s"}]
    # (3, 2.4): 2.4 from the first segment but 1 from the second, inside the inner band
    assert _labels(left, (3, 2.4)) == [set()]


def test_polygon_is_boundary_inclusive_and_concave_parts_are_out():
    # an L-shaped (concave) polygon
    site = _site(regions=[{"name": "p", "polygon": [[0, 0], [4, 0], [4, 1], [1, 1], [1, 4],
                                                     [0, 4]]}])
    got = _labels(site, (0.5, 3), (3, 0.5), (2, 2), (4, 0.5), (1, 2.5), (0, 0), (4.001, 0.5),
                  (0.5, 4.0), (0.5, 4.25))
    assert got == [{"p"}, {"p"}, set(), {"p"}, {"p"}, {"p"}, set(), {"p"}, set()]


def test_tower_is_strict_and_relaxes_to_its_radius_but_a_line_never_does():
    site = _site(obstacles=[{"name": "t", "center": [0, 0], "radius": 0.5,
                             "safety_radius": 1.25}],
                 lines=[{"name": "l", "points": [[5, 0], [5, 10]], "clearance": 1.0}])
    # (0.75, 1.0) is 1.25 from t: on the circle, not inside
    assert oracle.labels_of_points(site, [(0.75, 1.0), (0.75, 0.99)]) == [
        frozenset(), frozenset({"t", "obs"})]
    assert oracle.labels_of_points(site, [(0.75, 0.99), (5.9, 5)], relaxed=True) == [
        frozenset(), frozenset({"l", "obs"})]


def test_doubtful_cells_are_those_on_a_floating_point_boundary():
    site = _site(lines=[{"name": "l", "points": [[0, 0], [10, 0]], "clearance": 0.5}],
                 inspections=[{"name": "s", "line": "l", "standoff": 2.0, "side": "left",
                               "width": 1.0}])
    assert oracle.doubtful_points(site, [(3, 0.5), (3, 2.5), (3, 1.5), (3, 2.0), (3, 0.25)]) \
        == [(3, 0.5), (3, 2.5), (3, 1.5)]


@pytest.mark.parametrize("region", [
    {"name": "e", "ellipse": {"center": [0, 0], "axes": [1, 2]}},
    {"name": "e"},
    {"name": "e", "disc": {"center": [0, 0], "radius": 1}, "rect": {"min": [0, 0],
                                                                     "max": [1, 1]}},
])
def test_oracle_refuses_an_unknown_or_ambiguous_shape(region):
    with pytest.raises(oracle.OracleError):
        _site(regions=[region])


def test_oracle_refuses_unknown_keys_and_ltlplans_own_workspace():
    with pytest.raises(oracle.OracleError, match="fences"):
        _site(fences=[])
    with pytest.raises(TypeError, match="Workspace"):
        oracle.cell_labels(workspace_from_dict(BASE_WS))

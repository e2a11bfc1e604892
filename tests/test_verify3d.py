"""The 3-D verifier (issue 23): hand-built paths over a hedge and across a line, z bands,
the tube, and the word against dense brute-force labels."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlplan.geometry import OBS
from ltlplan.geometry.solids import region_depth, solids_of
from ltlplan.paths.verify import Verification, word_accepted
from ltlplan.paths.verify3d import path_letters3d, verify_lasso3d, verify_path3d
from ltlplan.spec.automaton import buchi
from ltlplan.workspace import workspace_from_dict

SPEC = "G !obs & F goal"


def _hedge_site():
    return workspace_from_dict({
        "bounds": {"x": [0, 20], "y": [0, 6]}, "grid": {"resolution": 1},
        "start": {"x": 1, "y": 3},
        "obstacles": [{"name": "hedge", "center": [10, 3], "radius": 0.5,
                       "safety_radius": 0.5, "height": 2}],
        "regions": [{"name": "goal", "rect": {"min": [18, 2], "max": [20, 4]}}]})


def test_over_the_hedge_at_3m_verifies():
    v = verify_path3d(_hedge_site(), SPEC, [(1, 3, 3), (19, 3, 3)])
    assert isinstance(v, Verification)
    assert v.ok and v.clearance == 0.5, v.message()


def test_through_the_hedge_at_1m_fails_naming_it():
    v = verify_path3d(_hedge_site(), SPEC, [(1, 3, 1), (19, 3, 1)])
    assert not v.ok and not v.word and v.nearest == "hedge"
    assert "hedge" in v.message() and "leg 0" in v.message()


def test_the_automaton_and_spot_agree():
    ws = _hedge_site()
    aut = buchi(SPEC)
    for z in (1.0, 3.0):
        v = verify_path3d(ws, SPEC, [(1, 3, z), (19, 3, z)])
        assert word_accepted(aut, *v.letters, ws.aps) == v.word


def _line_site(crossing="allowed", goal_z=None):
    goal = {"name": "goal", "rect": {"min": [15, 34], "max": [25, 40]}}
    if goal_z:
        goal["z"] = goal_z
    return workspace_from_dict({
        "bounds": {"x": [0, 40], "y": [0, 40]}, "grid": {"resolution": 1},
        "start": {"x": 20, "y": 5, "z": 5},
        "lines": [{"name": "span", "points": [[0, 20], [40, 20]], "clearance": 3,
                   "heights": [15, 15], "sag": [1, 2], "crossing": crossing}],
        "regions": [goal]})


def _crossing(z):
    return [(20, 5, 5), (20, 5, z), (20, 37, z)]


def test_crossing_allowed_above_the_tube_passes():
    v = verify_path3d(_line_site(), SPEC, _crossing(22))
    assert v.ok, v.message()
    # the sweep's top (sag 1) hangs at 14 m at mid-span: 8 m below the path
    assert 8 - 0.01 <= v.clearance + 3 <= 8


def test_crossing_under_the_line_passes_when_allowed():
    assert verify_path3d(_line_site(), SPEC, _crossing(5)).ok


def test_crossing_forbidden_fails():
    v = verify_path3d(_line_site("forbidden"), SPEC, _crossing(22))
    assert not v.ok and v.nearest == "span" and v.nearest_is_line
    assert "line span's clearance" in v.message()


def test_crossing_inside_the_tube_fails_naming_the_line():
    v = verify_path3d(_line_site(), SPEC, _crossing(15))
    assert not v.ok and v.nearest == "span" and v.clearance < 0


def test_region_z_band_is_part_of_the_word():
    ws = _line_site(goal_z=[5, 10])
    assert not verify_path3d(ws, SPEC, _crossing(22)).word
    assert verify_path3d(ws, SPEC, [*_crossing(22), (20, 37, 7)]).ok


def test_tube_asserted_needs_depth_and_negated_keeps_away():
    ws = _line_site(goal_z=[5, 10])
    def path(z):  # down outside the goal, in at z
        return [(20, 5, 5), (20, 5, 22), (20, 30, 22), (20, 30, z), (20, 37, z)]

    assert verify_path3d(ws, SPEC, path(5.5)).ok
    shallow = verify_path3d(ws, SPEC, path(5.5), tube=1.0, polarity={"goal": 1, OBS: -1})
    assert not shallow.ok
    deep = verify_path3d(ws, SPEC, path(7.5), tube=1.0,
                         polarity={"goal": 1, OBS: -1})
    assert deep.ok, deep.message()
    away = "G !obs & G !goal"
    over = [(20, 37, 10.5), (20, 30, 10.5)]  # 0.5 m above the goal's band
    there = path(10.5)[1:4]
    assert verify_lasso3d(ws, away, (20, 5, 5), there, over).ok
    assert not verify_lasso3d(ws, away, (20, 5, 5), there, over, tube=1.0,
                              polarity={"goal": -1, OBS: -1}).word


def _brute_letters(ws, points, step=5e-3):
    """Labels at dense samples along the polyline, repeats collapsed."""
    solids = solids_of(ws)
    pts = np.asarray(points, dtype=float)
    samples = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = int(np.ceil(np.linalg.norm(b - a) / step))
        samples.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    s = np.vstack(samples)
    held = {o.name: o.distance(s) < o.safety_radius for o in solids}
    held[OBS] = np.any(list(held.values()), axis=0)
    for r in ws.regions:
        held[r.name] = region_depth(r, s) >= 0
    names = sorted(held)
    rows = np.column_stack([held[n] for n in names])
    out = []
    for row in rows:
        letter = frozenset(n for n, h in zip(names, row) if h)
        if not out or out[-1] != letter:
            out.append(letter)
    return out


def _mixed_site():
    return workspace_from_dict({
        "bounds": {"x": [0, 40], "y": [0, 40]}, "grid": {"resolution": 1},
        "start": {"x": 2, "y": 2, "z": 2},
        "obstacles": [
            {"name": "hedge", "center": [10, 10], "radius": 1.5, "height": 2},
            {"name": "shed", "polygon": [[20, 5], [30, 5], [28, 14], [22, 12]],
             "safety_buffer": 1, "height": 4}],
        "lines": [{"name": "span", "points": [[0, 25], [40, 28]], "clearance": 3,
                   "heights": [14, 16], "sag": [1, 3], "crossing": "allowed"}],
        "regions": [{"name": "a", "disc": {"center": [10, 30], "radius": 5}, "z": [3, 9]},
                    {"name": "b", "rect": {"min": [25, 25], "max": [38, 38]}}]})


points3 = st.tuples(st.floats(0, 40), st.floats(0, 40), st.floats(0, 20))


@settings(max_examples=12, deadline=None, derandomize=True)
@given(st.lists(points3, min_size=2, max_size=4))
def test_word_matches_dense_labels(points):
    ws = _mixed_site()
    exact = path_letters3d(ws, points)
    assert exact == _brute_letters(ws, points)


def test_profile_figure(tmp_path):
    from matplotlib.image import imread

    from ltlplan.plots_profile import save_profile

    ws = _mixed_site()
    path = np.array([(2, 2, 2), (5, 20, 20), (30, 35, 6)], dtype=float)
    out = save_profile(ws, tmp_path / "profile.png", path)
    image = imread(out)
    assert image.shape[0] > 200 and image.shape[1] > 600
    # the conductor's colour and the path's are on the figure
    rgb = (image[..., :3] * 255).round()
    for hex_ in ("#d95f02", "#253494"):
        want = np.array([int(hex_[i:i + 2], 16) for i in (1, 3, 5)])
        assert (np.abs(rgb - want).max(axis=-1) <= 8).sum() > 50, hex_


def test_a_graze_is_no_entry_and_a_shallow_dip_between_samples_is():
    ws = _hedge_site()  # hedge: radius 0.5 at (10, 3), 2 m tall
    assert path_letters3d(ws, [(1, 3, 2.5), (17, 3, 2.5)]) == [frozenset()]  # at the radius
    # passing 1e-4 m inside the radius beside it: an entry about 2 cm long, shorter than the
    # 5 cm between samples; a start off the grid of samples
    dip = [(1.035, 3.4999, 1), (17, 3.4999, 1)]  # no sample lands in the entry
    assert [sorted(a) for a in path_letters3d(ws, dip)] == [[], ["hedge", "obs"], []]


def test_profile_draws_a_crossing_path_only_near_the_line() -> None:
    """A path crossing the line obliquely 3 m above its straight conductor (from 8 m on one
    side to 8 m on the other): the profile draws its altitude only where the path is within
    the band of the line (by hand: |y - 10| <= band, so s = x within 10 +- band x 10 / 16),
    and marks the crossing with its clearance (3 m less the line's safety radius)."""
    from matplotlib.figure import Figure

    from ltlplan.plots_profile import draw_profile, path_band

    ws = workspace_from_dict({"bounds": {"x": [0, 20], "y": [0, 20]},
                              "grid": {"resolution": 1}, "start": {"x": 5, "y": 2, "z": 15},
                              "altitude": {"min": 1, "max": 20, "resolution": 1},
                              "lines": [{"name": "l", "points": [[0, 10], [20, 10]],
                                         "clearance": 1, "heights": [12, 12],
                                         "crossing": "allowed"}]})
    ax = Figure().subplots()
    draw_profile(ax, ws, [(5, 2, 15), (15, 18, 15)])
    drawn = next(ln for ln in ax.get_lines() if str(ln.get_label()).startswith("path altitude"))
    s, z = (np.asarray(v, dtype=float) for v in drawn.get_data())
    band = path_band(ws, ws.obstacles[0])
    seen = np.isfinite(z)
    assert seen.any() and np.allclose(z[seen], 15)
    assert np.all(np.abs(s[seen] - 10) <= band * 10 / 16 + 1e-9)
    texts = [t.get_text() for t in ax.texts]
    assert f"crossing, clearance {3 - ws.obstacles[0].safety_radius:+.1f} m" in texts


def test_vertex_inside_a_zone_reads_inside() -> None:
    """Polylines whose middle vertex (once doubled, a hover) sits inside a zone: a pole
    without height, a drum and a shed with heights, a sagging conductor's tube, a region's
    z band. The exact word equals the word of dense samples read point by point
    (point_labels3), and holds the zone at the vertex: no leave-and-re-enter there."""
    from ltlplan.spec.automaton import collapse
    from ltlplan.transys.grid3d import point_labels3

    ws = workspace_from_dict({
        "bounds": {"x": [0, 20], "y": [0, 10]}, "grid": {"resolution": 1},
        "start": {"x": 0.5, "y": 0.5, "z": 1}, "altitude": {"min": 1, "max": 8, "resolution": 1},
        "obstacles": [{"name": "pole", "center": [5, 5], "radius": 0.3, "safety_radius": 0.8},
                      {"name": "drum", "center": [12, 5], "radius": 1.0, "safety_radius": 1.5,
                       "height": 3},
                      {"name": "shed", "polygon": [[15, 2], [18, 2], [18, 4], [15, 4]],
                       "height": 2.5, "safety_buffer": 0.5}],
        "lines": [{"name": "w", "points": [[0, 8], [20, 8]], "clearance": 0.7,
                   "heights": [6, 6], "sag": 1, "crossing": "allowed"}],
        "regions": [{"name": "g", "rect": {"min": [8, 1], "max": [11, 4]}, "z": [2, 4]}]})
    rng = np.random.default_rng(3)
    targets = [(5, 5, 3), (12, 5, 2), (12, 5, 3.6), (16.5, 3, 2), (10, 8, 5.7), (9.5, 2.5, 3)]
    for k in range(36):
        c = np.array(targets[k % len(targets)], float) + rng.normal(0, 0.2, 3)
        a = np.r_[rng.uniform(0, 20), rng.uniform(0, 10), rng.uniform(1, 8)]
        b = np.r_[rng.uniform(0, 20), rng.uniform(0, 10), rng.uniform(1, 8)]
        pts = np.vstack([a, c, b]) if k % 3 else np.vstack([a, c, c, b])
        dense = np.vstack([np.linspace(p, q, 2001)[:-1] for p, q in itertools.pairwise(pts)]
                          + [pts[-1:]])
        got = [frozenset(x) for x in path_letters3d(ws, pts)]
        assert got == [frozenset(x) for x in collapse(point_labels3(ws, dense))]
        here = frozenset(point_labels3(ws, [c])[0])
        assert any(here <= letter for letter in got)

"""Static figures at line scale, read back from the figure's own artists: no two labels
overlap (their rendered extents), the legend lies outside every panel, the panels cover the
site, every tower is marked at least 3 pt high on an A4 page and named, and a no-fly region
is drawn in the no-fly colour, hatched, never in a goal's green."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from matplotlib.colors import to_rgba
from matplotlib.text import Text

from ltlplan.gis import import_site
from ltlplan.plots import plan_figure, site_figure
from ltlplan.style import COLORS
from ltlplan.workspace import Workspace

ROOT = Path(__file__).resolve().parents[1]
GIS = ROOT / "tests" / "data" / "gis"
A4 = (8.27, 11.69)


def _imported(name: str, tmp_path) -> Workspace:
    from ltlplan.gis import write_site
    from ltlplan.workspace import load_workspace

    out = tmp_path / f"{name}.yaml"
    write_site(import_site([GIS / name]), out)
    return load_workspace(out)


def _check_figure(fig, ws: Workspace) -> None:
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)
    axes = fig.axes
    for ax in axes:
        # the text's own extent (an annotation's would hold its leader line too)
        boxes = [Text.get_window_extent(t, renderer) for t in ax.texts]
        for a, b in itertools.combinations(boxes, 2):
            assert not a.overlaps(b), "two labels overlap"
        frame = ax.get_window_extent(renderer)
        assert all(frame.contains(b.x0, b.y0) and frame.contains(b.x1, b.y1) for b in boxes)
    legend = fig.legends[0].get_window_extent(renderer)
    for ax in axes:
        assert not legend.overlaps(ax.get_window_extent(renderer)), "legend on the data"
    xmin, _, xmax, _ = ws.bounds
    assert min(ax.get_xlim()[0] for ax in axes) <= xmin
    assert max(ax.get_xlim()[1] for ax in axes) >= xmax
    w, h = fig.get_size_inches()
    scale = min(1.0, A4[0] / w, A4[1] / h)  # printed on A4, shrunk to fit if larger
    names = {t.get_text() for ax in axes for t in ax.texts}
    for ob in ws.obstacles:
        if not ob.is_point:
            continue
        marks = [line for ax in axes for line in ax.lines if line.get_marker() == "o"
                 and len(line.get_xdata()) == 1
                 and (line.get_xdata()[0], line.get_ydata()[0]) == tuple(ob.center)]
        assert marks, ob.name
        assert min(m.get_markersize() for m in marks) * scale >= 3.0, ob.name
        assert ob.name in names, ob.name


def test_the_imported_5km_lines_site_figure_is_readable(tmp_path):
    ws = _imported("line_5km.osm", tmp_path)
    fig = site_figure(ws)
    assert len(fig.axes) > 1, "a 5 km line is split into panels"
    _check_figure(fig, ws)


def test_an_imported_lines_plan_figure_is_readable(tmp_path):
    from ltlplan.planning import plan

    ws = _imported("line_1500m.osm", tmp_path)
    # the far tower's photo and home: a plan the length of the line, out and back, at a
    # third of the product of the photograph-every-tower spec (test_gis_import plans that)
    result = plan(ws, formula="G !obs & F (photo_tower_6 & F base)")
    assert result.waypoints and result.classification == "feasible"
    _check_figure(plan_figure(result), ws)


@pytest.mark.parametrize("negated", [True, False])
def test_a_region_only_negated_is_drawn_as_no_fly(negated):
    from ltlplan.workspace import load_workspace

    ws = load_workspace(ROOT / "workspaces" / "paper_fig1.yaml")
    region = ws.regions[0].name
    formula = f"G !obs & G !{region}" if negated else f"G !obs & F {region}"
    fig = site_figure(ws, formula)
    want = to_rgba(COLORS["nofly" if negated else "goal"])[:3]
    faces = [p for ax in fig.axes for p in ax.patches
             if to_rgba(p.get_facecolor())[:3] == want or to_rgba(p.get_edgecolor())[:3] == want]
    assert faces
    assert any(p.get_hatch() for p in faces) == negated

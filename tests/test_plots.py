"""Plots: no global matplotlib state, and every shape of a site on the figure."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ltlplan.plots import draw_site
from ltlplan.workspace import load_workspace

ROOT = Path(__file__).resolve().parents[1]


def test_plotting_leaves_the_applications_backend_and_pyplot_alone(tmp_path):
    script = f"""
import sys, matplotlib
matplotlib.use("svg")
from ltlplan.planning import plan
import ltlplan.plots as plots
result = plan({str(ROOT / "workspaces" / "powerline.yaml")!r})
plots.save_plan(result, {str(tmp_path / "plan.png")!r})
assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
assert "matplotlib.pyplot" not in sys.modules
"""
    done = subprocess.run([sys.executable, "-c", script], check=False, capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.png"]  # no temporary left behind


def _covered(ax, xy) -> bool:
    """True when some patch or line of the axes covers the data point ``xy``."""
    disp = ax.transData.transform(xy)
    if any(p.contains_point(disp) for p in ax.patches):
        return True
    for line in ax.lines:
        pts = ax.transData.transform(np.c_[line.get_xdata(), line.get_ydata()])
        a, b = pts[:-1], pts[1:]
        ab = b - a
        t = np.clip(((disp - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
        if (np.linalg.norm(a + t[:, None] * ab - disp, axis=1) < 2.0).any():
            return True
    return False


def test_every_shape_of_the_shipped_sites_is_drawn():
    for path in sorted((ROOT / "workspaces").glob("*.yaml")):
        ws = load_workspace(path)
        fig = Figure(figsize=(6, 6))
        ax = fig.subplots()
        draw_site(ax, ws)
        fig.canvas.draw()
        xmin, ymin, xmax, ymax = ws.bounds
        assert ax.get_xlim() == (xmin, xmax) and ax.get_ylim() == (ymin, ymax)
        for region in ws.regions:
            assert _covered(ax, region.interior_point()), (path.name, region.name)
        for ob in ws.obstacles:
            assert all(_covered(ax, p) for p in ob.core), (path.name, ob.name)
            # the safety radius shows: a point just inside it, off the core, is covered
            edge = np.asarray(ob.core[0]) + 0.9 * ob.safety_radius * np.array([0.0, 1.0])
            assert _covered(ax, edge), (path.name, ob.name)
        names = {t.get_text() for t in ax.texts}
        assert {ob.name for ob in ws.obstacles} <= names
        assert {r.name for r in ws.regions if not r.name.endswith(("_start", "_end"))} <= names

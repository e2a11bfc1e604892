"""Start-up: what planning loads.

Each test runs a fresh interpreter (``sys.modules`` of this one holds whatever other tests
imported): planning and checking must not load the closed loop's heavy libraries.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORKSPACE = ROOT / "workspaces" / "paper_fig1.yaml"
#: A shipped site with a geodetic origin, which mission files need.
MISSION_SITE = ROOT / "workspaces" / "powerline.yaml"

#: Modules that checking and planning (with or without a plot) have no use for: the loop's
#: compiler and solvers, the map reader, scipy's statistics, and the closed loop itself.
HEAVY = ("numba", "llvmlite", "cvxpy", "osqp", "osmium", "scipy.stats", "scipy.optimize",
         "scipy.ndimage", "ltlplan.sim", "ltlplan.control", "ltlplan.geometry.compiled",
         "ltlplan.synth.implicit")

_REPORT = """
import json, sys
heavy = sorted(m for m in sys.modules if any(m == h or m.startswith(h + ".") for h in {heavy!r}))
print(json.dumps({{"heavy": heavy, "matplotlib": "matplotlib" in sys.modules}}))
"""


def _python(code: str, cwd: Path, env: dict | None = None, prefix: tuple[str, ...] = ()):
    env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.run([*prefix, sys.executable, "-c", code], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300, check=False)


def _loaded(code: str, cwd: Path) -> dict:
    done = _python(textwrap.dedent(code) + _REPORT.format(heavy=HEAVY), cwd)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_the_library_checks_and_plans_without_the_loops_libraries(tmp_path):
    loaded = _loaded(f"""
        import ltlplan
        assert ltlplan.check({str(WORKSPACE)!r}).classification == "feasible"
        assert ltlplan.plan({str(WORKSPACE)!r}).lasso is not None
    """, tmp_path)
    assert loaded == {"heavy": [], "matplotlib": False}


def test_the_commands_load_matplotlib_for_a_plot_only(tmp_path):
    """``check``, ``plan -o`` (a mission file, with the default ending) and ``plan --plot``
    through the CLI; the plot is the one use of matplotlib, and needs nothing of the loop."""
    ws, site = str(WORKSPACE), str(MISSION_SITE)
    loaded = _loaded(f"""
        from ltlplan.cli import main
        for args in (["check", {ws!r}], ["plan", {site!r}, "-o", "mission.plan"],
                     ["plan", {ws!r}, "--plot", "p.png"]):
            try:
                main(["-q", *args])
            except SystemExit as done:
                assert done.code == 0, (args, done.code)
    """, tmp_path)
    assert loaded == {"heavy": [], "matplotlib": True}
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "mission.plan").stat().st_size > 0

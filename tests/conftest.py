"""Shared fixtures of the independent battery: temp workspaces and a console-script runner."""

from __future__ import annotations

import copy
import json
import os
import shutil
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, settings

# One profile for every property test: derandomized, so a run is the same run on every machine
# (a failure found once is found again), with no deadline (CI machines are shared and slow).
settings.register_profile(
    "ltlplan",
    derandomize=True,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.load_profile("ltlplan")


def pytest_configure(config) -> None:
    """Fill numba's disk cache once, in the controlling process, before any worker starts:
    otherwise every xdist worker and every console-script subprocess that meets a cold cache
    compiles the same kernels again (a minute of CPU each on a fresh clone)."""
    if hasattr(config, "workerinput") or os.environ.get("LTLPLAN_NO_WARM_UP"):
        return
    from ltlplan import simulate
    from ltlplan.synth.implicit import warm_up

    warm_up()
    simulate(TESTS.parent / "workspaces" / "paper_fig1.yaml", noise_scale=0)

TESTS = Path(__file__).resolve().parent
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))

# A small site: 6 x 4 m at 0.5 m, one tower, a goal disc and a base rectangle.
BASE_WS = {
    "bounds": {"x": [0, 6], "y": [0, 4]},
    "grid": {"resolution": 0.5, "connectivity": 8},
    "start": {"x": 0.25, "y": 0.25, "theta": 0.0},
    "obstacles": [{"name": "tower", "center": [3, 2], "radius": 0.5, "safety_radius": 0.75}],
    "regions": [
        {"name": "goal", "disc": {"center": [5.25, 3.25], "radius": 0.5}},
        {"name": "base", "rect": {"min": [0, 0], "max": [1, 1]}},
    ],
    "spec": "G !obs & F goal",
}

# Possibly feasible: the only way right is a gap between two towers that is wider than their
# physical radii (0.75) but narrower than their safety radii (1.25).
GAP_WS = {
    "bounds": {"x": [0, 6], "y": [0, 2]},
    "grid": {"resolution": 0.5, "connectivity": 8},
    "start": {"x": 0.5, "y": 1.0},
    "obstacles": [
        {"name": "south", "center": [3, 0], "radius": 0.75, "safety_radius": 1.25},
        {"name": "north", "center": [3, 2], "radius": 0.75, "safety_radius": 1.25},
    ],
    "regions": [{"name": "goal", "rect": {"min": [5, 0], "max": [6, 2]}}],
    "spec": "G !obs & F goal",
}

# Infeasible: the goal sits in the corner that the disc 'tower' cuts off (at both radii);
# 'tree' is elsewhere and irrelevant.
ENCLOSED_WS = {
    "bounds": {"x": [0, 4], "y": [0, 4]},
    "grid": {"resolution": 0.25, "connectivity": 8},
    "start": {"x": 3.0, "y": 3.0},
    "obstacles": [
        {"name": "tower", "center": [1, 1], "radius": 1.0, "safety_radius": 1.0},
        {"name": "tree", "center": [3, 1], "radius": 0.25, "safety_radius": 0.5},
    ],
    "regions": [{"name": "goal", "disc": {"center": [0.125, 0.125], "radius": 0.1}}],
    "spec": "G !obs & F goal",
}


# What the shared sites looked like at import, for the guard that nothing mutates them.
SNAPSHOTS = tuple(json.dumps(d, sort_keys=True) for d in (BASE_WS, GAP_WS, ENCLOSED_WS))


def ws_dict(base=None, **changes) -> dict:
    """A deep copy of a workspace dict with top-level keys replaced."""
    d = copy.deepcopy(BASE_WS if base is None else base)
    d.update(copy.deepcopy(changes))
    return d


@pytest.fixture
def write_ws(tmp_path):
    """Write a workspace dict (or raw text) as YAML; return its path."""

    def write(data, name: str = "site.yaml") -> Path:
        path = tmp_path / name
        text = data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False)
        path.write_text(text, encoding="utf-8")
        return path

    return write


def _console_script() -> list[str]:
    exe = Path(sys.executable).with_name("ltlplan")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("ltlplan")
    if found:
        return [found]
    return [sys.executable, "-c", "import sys; from ltlplan.cli import main; sys.exit(main())"]


@dataclass
class Run:
    """What one CLI invocation left behind (the shape of subprocess.CompletedProcess)."""

    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def cli_subprocess(tmp_path):
    """Run the installed ``ltlplan`` console script in ``tmp_path`` (slow: a new Python)."""

    def run(*args, cwd=None) -> Run:
        env = dict(os.environ, NO_COLOR="1", COLUMNS="200")
        proc = subprocess.run(
            [*_console_script(), *map(str, args)],
            check=False,
            cwd=cwd or tmp_path,
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
        )
        return Run(proc.returncode, proc.stdout, proc.stderr)

    return run


@pytest.fixture
def cli(tmp_path):
    """Run ``ltlplan.cli:main`` in-process with click's CliRunner, in ``tmp_path``.

    An exception escaping the command (anything but SystemExit) is appended to stderr as a
    traceback, so that "no traceback" checks see it as the console script would print it.
    """
    from click.testing import CliRunner

    from ltlplan.cli import main

    def run(*args, cwd=None) -> Run:
        runner = CliRunner()
        old = os.getcwd()
        os.chdir(cwd or tmp_path)
        try:
            result = runner.invoke(main, [str(a) for a in args], env={"NO_COLOR": "1"})
        finally:
            os.chdir(old)
        stderr = result.stderr
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            stderr += "Traceback (most recent call last):\n" + "".join(
                traceback.format_exception(result.exception)
            )
        return Run(result.exit_code, result.stdout, stderr)

    return run


def _no_nan(token):
    raise ValueError(f"non-standard JSON constant {token!r}")


def strict_json(text: str):
    """Parse JSON, refusing NaN and the infinities."""
    return json.loads(text, parse_constant=_no_nan)


#: The paper's centre-point labels and bare radii (issue 8's compatibility mode): the
#: semantics of the independent oracle, which the planner then reproduces exactly.
COMPAT = {"labels": "center", "inflate": 0}


def compat(data: dict) -> dict:
    """Return a workspace dict in compatibility mode (``grid: {labels: center, inflate: 0}``)."""
    return {**data, "grid": {**data["grid"], **COMPAT}}

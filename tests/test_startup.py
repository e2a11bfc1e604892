"""Start-up: what planning loads, and where numba's cache goes when the package is read-only.

Each test runs a fresh interpreter (``sys.modules`` of this one holds whatever other tests
imported): planning and checking must not load the closed loop's heavy libraries, and numba
must cache the project's compiled functions where :mod:`ltlplan.geometry.jitcache` says.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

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


# -- the numba cache of a read-only install ------------------------------------------------

#: Compiles one small function of the project and reports where its cache index went.
_COMPILE = """
import json, sys
from pathlib import Path
from ltlplan.cli import _kernels_cached
from ltlplan.geometry import compiled, jitcache

source = Path(compiled.__file__)
before = jitcache.is_cached(source)
assert compiled.segment_nearest(1.0, 2.0, 0.0, 0.0, 3.0, 0.0) == (2.0, 1.0, 0.0)
jitcache.announce()  # a second call says nothing more
folder = jitcache.cache_folder(source)
print(json.dumps({"before": before, "after": jitcache.is_cached(source),
                  "folder": None if folder is None else str(folder),
                  "cached": compiled.JIT_OPTIONS["cache"], "loop": _kernels_cached()}))
"""


def _copy_package(tmp_path: Path) -> Path:
    """A copy of the package without numba's or Python's caches, under ``tmp_path/site``."""
    site = tmp_path / "site"
    shutil.copytree(ROOT / "ltlplan", site / "ltlplan",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return site


def _read_only(*folders: Path) -> tuple[str, ...]:
    """Make ``folders`` read-only; return the command prefix under which they are (root
    writes through modes: then a mount namespace binds them read-only), or skip."""
    for folder in folders:
        for path in [folder, *folder.rglob("*")]:
            path.chmod(path.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    if not any(os.access(folder, os.W_OK) for folder in folders):
        return ()
    unshare = shutil.which("unshare")
    binds = " && ".join(f'mount --bind "{f}" "{f}" && mount -o remount,bind,ro "{f}"'
                        for f in map(str, folders))
    prefix = (unshare or "unshare", "-m", "sh", "-c", f'{binds} && exec "$0" "$@"')
    if unshare and subprocess.run([*prefix, "true"], capture_output=True, check=False
                                  ).returncode == 0:
        return prefix
    pytest.skip("cannot make a folder read-only for this user (root without mount namespaces)")


def _writable_again(folder: Path) -> None:
    for path in [folder, *folder.rglob("*")]:
        path.chmod(path.stat().st_mode | stat.S_IWUSR)


def _numba_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.suffix in (".nbi", ".nbc"))


@pytest.mark.parametrize("case", ["read-only", "read-only, NUMBA_CACHE_DIR", "writable",
                                  "nothing writable"])
def test_numba_caches_where_the_project_looks(tmp_path, case):
    """A fresh copy of the package compiles a function: its cache goes to the user cache
    folder when the package is read-only (said once on stderr), to NUMBA_CACHE_DIR when
    given, to ``__pycache__`` when writable; with nothing writable it runs uncached. Each
    time :func:`jitcache.is_cached` finds it (only) after the compile, where numba put it."""
    site = _copy_package(tmp_path)
    user, explicit = tmp_path / "user-cache", tmp_path / "explicit"
    env = {"PYTHONPATH": str(site), "XDG_CACHE_HOME": str(user), "NUMBA_CACHE_DIR": ""}
    if case == "read-only, NUMBA_CACHE_DIR":
        env["NUMBA_CACHE_DIR"] = str(explicit)
    if case == "nothing writable":
        user.mkdir()
        prefix = _read_only(site, user)
    else:
        prefix = () if case == "writable" else _read_only(site)
    try:
        done = _python(_COMPILE, tmp_path, env, prefix)
    finally:
        _writable_again(site)
        if user.exists():
            _writable_again(user)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout.splitlines()[-1])
    notes = [line for line in done.stderr.splitlines() if line.startswith("ltlplan:")]
    package_files = _numba_files(site)
    if case == "nothing writable":
        assert got == {"before": False, "after": False, "folder": None, "cached": False,
                       "loop": False}
        assert len(notes) == 1 and "compiling in every process" in notes[0], done.stderr
        assert package_files == [] and _numba_files(user) == []
        return
    # a fresh copy holds no compiled loop: the CLI's hint must not find one elsewhere
    assert (got["before"], got["after"], got["cached"], got["loop"]) == (False, True, True, False)
    folder = Path(got["folder"])
    assert {p.parent for p in _numba_files(tmp_path)} == {folder}
    if case == "writable":
        assert folder == site / "ltlplan" / "geometry" / "__pycache__"
        assert notes == []
    elif case == "read-only":
        assert package_files == [] and folder.parent == user / "numba"
        assert len(notes) == 1 and str(user / "numba") in notes[0], done.stderr
    else:
        assert package_files == [] and folder.parent == explicit
        assert notes == []

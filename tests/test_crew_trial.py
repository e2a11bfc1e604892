"""What a crew hit in its first week (issue 20): each test fails on the code before the fix."""

from __future__ import annotations

import os
import stat

import pytest
from test_hardening import _site, _write, assert_refused, run_inprocess, snapshot


@pytest.fixture
def site(tmp_path):
    _write(tmp_path, _site())
    return tmp_path


def test_output_onto_a_fifo_is_refused_and_the_fifo_stays(site):
    fifo = site / "pipe.csv"
    os.mkfifo(fifo)
    run = run_inprocess("plan", "site.yaml", "-o", "pipe.csv", cwd=site)
    assert_refused(run, "pipe.csv", "not a regular file")
    assert stat.S_ISFIFO(fifo.lstat().st_mode)


def test_output_through_a_symlink_writes_its_target_and_keeps_the_link(site):
    (site / "real").mkdir()
    target = site / "real" / "plan.csv"
    target.write_text("old\n")
    (site / "link.csv").symlink_to(target)
    run = run_inprocess("plan", "site.yaml", "-o", "link.csv", cwd=site)
    assert run.returncode == 0, run.stderr
    assert (site / "link.csv").is_symlink()
    assert target.read_text().startswith("x,y"), target.read_text()[:80]
    assert not [p for p in site.rglob(".*")], "a temporary file was left"


def test_symlink_to_a_fifo_is_refused(site):
    os.mkfifo(site / "pipe")
    (site / "link.csv").symlink_to(site / "pipe")
    run = run_inprocess("plan", "site.yaml", "-o", "link.csv", cwd=site)
    assert_refused(run, "link.csv", "not a regular file")
    assert stat.S_ISFIFO((site / "pipe").lstat().st_mode)


@pytest.mark.parametrize("args,names", [
    (["-o", "p.png", "--format", "json", "--plot", "p.png"], ["-o", "--plot"]),
    (["-o", "m.csv", "--dot", "m.csv"], ["-o", "--dot"]),
    (["-o", "m.csv", "--dot", "./sub/../m.csv"], ["-o", "--dot"]),
])
def test_two_outputs_on_one_path_are_refused_before_any_work(site, args, names):
    (site / "sub").mkdir()
    before = snapshot(site)
    run = run_inprocess("plan", "site.yaml", *args, cwd=site)
    assert_refused(run, *names)
    assert snapshot(site) == before

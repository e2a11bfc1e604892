"""Benchmark medians of two source trees of ltlplan, measured interleaved, side by side.

Given ``--base DIR`` (a source tree of ltlplan, e.g. ``/tmp/baseline``) and the current tree
(``--current``, by default the one holding this script), this runs the same benchmarks on
both, interleaved (base, current, base, current, ... ``--repeat`` times each), every run a
fresh subprocess with ``PYTHONPATH=<tree>`` and the tree as working directory, so that each
side imports its own ``ltlplan`` and runs its own bench scripts (``<tree>/bench/...``):

* ``plan <formula> N=<n>``: in-process wall time of ``plan()`` on the shared instance
  ``bench/instances/grid_<n>.yaml`` (``bench_plan.py --child-ltlplan``, one core), for the
  formulas of ``bench_plan.FORMULAS`` at N = 320 and 1000; and the CPU time (user + system) of
  that whole process, imports included, less disturbed by other work on a shared machine;
* ``ltlplan check paper_fig1``: whole-process wall time of ``ltlplan check
  workspaces/paper_fig1.yaml`` (interpreter start and imports included), and its CPU time;
* ``sim lockstep`` and ``sim fast single``: the figures ``bench_sim.py`` prints, the
  rollout-steps/s of 1000 lockstep rollouts and the steps/s of one ``--qp fast`` rollout.

Before measuring, each tree is warmed up (its numba kernels loaded, or compiled into its cache
on first use, ~25 s), and the import of each tree's ``ltlplan`` is checked. It prints one table:
benchmark, unit, base median, current median, ratio current/base, whether that ratio is within
``--tolerance`` (10 %, issue 7's quality bar) and which side is faster, the ratio of the best
runs (the least disturbed on a shared machine), the relative spread (max - min over median)
of each side's runs and the count of runs that succeeded. It also
says whether either tree's sources changed during the run (the tree is edited concurrently)
and why runs failed. Exit code 0 when every benchmark is within the tolerance, else 1 (2 when
a tree does not import its own ltlplan).

    python bench/compare_revisions.py --base /tmp/baseline
    python bench/compare_revisions.py --base /tmp/baseline --repeat 3 --only plan check
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from bench_plan import FORMULAS

HERE = Path(__file__).resolve().parent
SIZES = (320, 1000)
WORKSPACE = "workspaces/paper_fig1.yaml"
CLI = "import sys; from ltlplan.cli import main; sys.exit(main())"
WARM_UP = ("import ltlplan; ltlplan.simulate({ws!r}, noise_scale=0); "
           "ltlplan.simulate({ws!r}, runs=2)")
SIM_FIGURES = {  # metric -> the line of bench_sim's output that holds it
    "sim fast single": re.compile(r"--qp fast\s*:\s*([\d,.]+) steps/s"),
    "sim lockstep": re.compile(r"lockstep\s*:\s*([\d,.]+) rollout-steps/s"),
}
ONE_CORE = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@dataclass(frozen=True)
class Metric:
    name: str
    unit: str
    higher_is_better: bool


@dataclass(frozen=True)
class Job:
    """One command run on a tree; ``parse(stdout, wall_s, cpu_s)`` returns metric -> value."""

    group: str
    metrics: tuple[Metric, ...]
    argv: Callable[[Path], list[str]]
    parse: Callable[[str, float, float], dict]
    one_core: bool = False
    timeout: float = 900.0


@dataclass
class Side:
    tree: Path
    values: dict = field(default_factory=dict)  # metric name -> list of values
    errors: list = field(default_factory=list)
    digests: set = field(default_factory=set)


def _plan_job(name: str, formula: str, n: int, instance: Path) -> Job:
    def parse(stdout: str, wall: float, cpu: float) -> dict:
        lines = [ln for ln in stdout.splitlines() if ln.startswith("{")]
        out = json.loads(lines[-1])
        if out.get("status") != "ok":
            raise ValueError(out.get("status"))
        return {metric.name: out["time_s"], cpu_metric.name: cpu}

    metric = Metric(f"plan {name} N={n}", "s", False)
    cpu_metric = Metric(f"plan {name} N={n} (process CPU)", "s", False)
    return Job("plan", (metric, cpu_metric), lambda tree: [
        sys.executable, str(tree / "bench" / "bench_plan.py"), "--child-ltlplan", str(instance),
        formula], parse, one_core=True)


def _check_job() -> Job:
    wall = Metric("ltlplan check paper_fig1", "s", False)
    # CPU time (user + system) too: less disturbed than wall time by other work on the machine
    cpu = Metric("ltlplan check paper_fig1 (CPU)", "s", False)
    return Job("check", (wall, cpu), lambda tree: [sys.executable, "-c", CLI, "check", WORKSPACE],
               lambda stdout, w, c: {wall.name: w, cpu.name: c}, timeout=300.0)


def _sim_job() -> Job:
    def parse(stdout: str, wall: float, cpu: float) -> dict:
        out = {}
        for name, pattern in SIM_FIGURES.items():
            m = pattern.search(stdout)
            if m is None:
                raise ValueError(f"no {name!r} figure in bench_sim's output")
            out[name] = float(m.group(1).replace(",", ""))
        return out

    metrics = (Metric("sim lockstep", "rollout-steps/s", True),
               Metric("sim fast single", "steps/s", True))
    return Job("sim", metrics, lambda tree: [sys.executable, str(tree / "bench" / "bench_sim.py")],
               parse)


def make_jobs(groups: list[str]) -> list[Job]:
    """Return the benchmark commands of the chosen groups (plan, check, sim)."""
    jobs = []
    if "plan" in groups:
        for n in SIZES:
            for name, formula in FORMULAS.items():
                jobs.append(_plan_job(name, formula, n, HERE / "instances" / f"grid_{n}.yaml"))
    if "check" in groups:
        jobs.append(_check_job())
    if "sim" in groups:
        jobs.append(_sim_job())
    return jobs


def _env(tree: Path, one_core: bool) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    if one_core:
        env.update(dict.fromkeys(ONE_CORE, "1"))
    return env


def tree_digest(tree: Path) -> str:
    """Return a short hash of the tree's ``ltlplan`` and ``bench`` Python sources."""
    h = hashlib.sha256()
    for f in sorted([*(tree / "ltlplan").rglob("*.py"), *(tree / "bench").glob("*.py")]):
        h.update(str(f.relative_to(tree)).encode())
        try:
            h.update(f.read_bytes())
        except OSError:  # removed while we read: the digest still differs
            h.update(b"?")
    return h.hexdigest()[:12]


def _tail(text: str) -> str:
    return (text.strip().splitlines() or ["no output"])[-1][:200]


def run_once(job: Job, side: Side) -> None:
    """Run ``job`` on ``side``'s tree once and append its figures (or the error) to ``side``."""
    side.digests.add(tree_digest(side.tree))
    argv = job.argv(side.tree)
    t0, usage0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        proc = subprocess.run(argv, cwd=side.tree, env=_env(side.tree, job.one_core),
                              capture_output=True, text=True, timeout=job.timeout, check=False)
    except subprocess.TimeoutExpired:
        side.errors.append(f"{job.group}: timeout after {job.timeout:g} s")
        return
    wall = time.perf_counter() - t0
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (usage.ru_utime + usage.ru_stime) - (usage0.ru_utime + usage0.ru_stime)
    if proc.returncode != 0:
        side.errors.append(f"{job.group}: rc {proc.returncode}: {_tail(proc.stderr)}")
        return
    try:
        figures = job.parse(proc.stdout, wall, cpu)
    except (ValueError, KeyError, IndexError) as exc:
        side.errors.append(f"{job.group}: {exc}: {_tail(proc.stderr or proc.stdout)}")
        return
    for name, value in figures.items():
        side.values.setdefault(name, []).append(value)


def prepare(tree: Path) -> str | None:
    """Check that ``tree``'s own ltlplan is imported and warm its numba cache up.

    Returns None when ready, else what went wrong.
    """
    probe = subprocess.run([sys.executable, "-c", "import ltlplan; print(ltlplan.__file__)"],
                           cwd=tree, env=_env(tree, False), capture_output=True, text=True,
                           check=False)
    where = Path(probe.stdout.strip() or "?").resolve()
    if probe.returncode != 0 or tree.resolve() not in where.parents:
        return f"imports ltlplan from {where}, not from {tree} ({_tail(probe.stderr)})"
    t0 = time.perf_counter()
    warm = subprocess.run([sys.executable, "-c", WARM_UP.format(ws=WORKSPACE)], cwd=tree,
                          env=_env(tree, False), capture_output=True, text=True, check=False)
    if warm.returncode != 0:
        return f"warm-up failed: {_tail(warm.stderr)}"
    print(f"  {tree}: warm ({time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
    return None


def _verdict(metric: Metric, ratio: float, tolerance: float) -> str:
    better = ratio > 1 if metric.higher_is_better else ratio < 1
    change = abs(ratio - 1.0)
    how = "same" if change < 0.005 else f"{change:.0%} {'faster' if better else 'slower'}"
    return f"{'yes' if abs(ratio - 1.0) <= tolerance else 'NO'} ({how})"


def _fmt(value: float, unit: str) -> str:
    return f"{value:.3f}" if unit == "s" else f"{value:,.0f}"


def _spread(values: list[float]) -> str:
    if len(values) < 2:
        return "-"
    return f"{(max(values) - min(values)) / statistics.median(values):.0%}"


def table(jobs: list[Job], base: Side, current: Side, repeat: int, tolerance: float) -> list:
    """Return the table's rows (header first), one per metric."""
    rows = [["benchmark", "unit", "base median", "current median", "current/base",
             f"within ±{tolerance:.0%}", "best ratio", "spread base/cur", "runs ok base/cur"]]
    for metric in (m for job in jobs for m in job.metrics):
        b, c = base.values.get(metric.name, []), current.values.get(metric.name, [])
        row = [metric.name, metric.unit, "-", "-", "-", "NOT MEASURED", "-",
               f"{_spread(b)} / {_spread(c)}", f"{len(b)}/{repeat} {len(c)}/{repeat}"]
        if b:
            row[2] = _fmt(statistics.median(b), metric.unit)
        if c:
            row[3] = _fmt(statistics.median(c), metric.unit)
        if b and c:
            ratio = statistics.median(c) / statistics.median(b)
            row[4], row[5] = f"{ratio:.3f}", _verdict(metric, ratio, tolerance)
            # on a shared machine the best run is the one least disturbed by other work
            best = max if metric.higher_is_better else min
            row[6] = f"{best(c) / best(b):.3f}"
        rows.append(row)
    return rows


def print_table(rows: list) -> None:
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    for i, r in enumerate(rows):
        print("  ".join(c.ljust(w) if k in (0, 1, 5) else c.rjust(w)
                        for k, (c, w) in enumerate(zip(r, widths))))
        if i == 0:
            print("-" * (sum(widths) + 2 * (len(widths) - 1)))


def measure(jobs: list[Job], base: Side, current: Side, repeat: int) -> None:
    """Run every job ``repeat`` times, base then current each time."""
    t0 = time.perf_counter()
    for k in range(repeat):
        for job in jobs:
            for label, side in (("base", base), ("current", current)):
                n_err = len(side.errors)
                run_once(job, side)
                status = side.errors[-1] if len(side.errors) > n_err else "ok"
                print(f"[{time.perf_counter() - t0:7.1f} s] run {k + 1}/{repeat} "
                      f"{job.metrics[0].name if job.group == 'plan' else job.group} "
                      f"{label}: {status}", file=sys.stderr, flush=True)


def report(jobs: list[Job], base: Side, current: Side, args) -> bool:
    """Print the table and what went wrong; return whether every benchmark is within."""
    rows = table(jobs, base, current, args.repeat, args.tolerance)
    print_table(rows)
    print()
    print("ratio = current median / base median (times: lower is better; rates: higher); "
          "best ratio = the same for each side's best run; spread = (max - min) / median; "
          f"{args.repeat} interleaved fresh-process runs per side")
    for label, side in (("base", base), ("current", current)):
        digests = sorted(side.digests)
        changed = (f"sources changed during the run ({len(digests)} versions measured)"
                   if len(digests) > 1 else f"sources unchanged ({''.join(digests)})")
        print(f"{label:8s}{side.tree}: {changed}")
        for err in dict.fromkeys(side.errors):
            print(f"    failed: {err} (x{side.errors.count(err)})")
    print(f"load average at the end: {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)")
    return all(r[5].startswith("yes") for r in rows[1:])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="source tree of the base ltlplan")
    ap.add_argument("--current", type=Path, default=HERE.parent,
                    help="source tree of the current ltlplan (default: this script's)")
    ap.add_argument("--repeat", type=int, default=5, help="runs per benchmark and side")
    ap.add_argument("--only", nargs="+", choices=("plan", "check", "sim"),
                    default=["plan", "check", "sim"])
    ap.add_argument("--tolerance", type=float, default=0.10,
                    help="largest accepted |current/base - 1|")
    ap.add_argument("--json-out", type=Path, help="also write every run's figures here")
    args = ap.parse_args(argv)

    base, current = Side(args.base.resolve()), Side(args.current.resolve())
    print(f"load average at the start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs); "
          "warming up", file=sys.stderr, flush=True)
    for label, side in (("base", base), ("current", current)):
        problem = prepare(side.tree)
        if problem is not None:
            print(f"WARNING: {label} tree {side.tree}: {problem}", file=sys.stderr, flush=True)
            if "imports ltlplan from" in problem:
                return 2
    jobs = make_jobs(args.only)
    measure(jobs, base, current, args.repeat)
    within = report(jobs, base, current, args)
    if args.json_out:
        args.json_out.write_text(json.dumps(
            {label: {"tree": str(s.tree), "values": s.values, "errors": s.errors,
                     "digests": sorted(s.digests)}
             for label, s in (("base", base), ("current", current))}, indent=1),
            encoding="utf-8")
    return 0 if within else 1


if __name__ == "__main__":
    sys.exit(main())

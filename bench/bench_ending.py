"""What the default ending costs: ``plan --json`` (which plans the rtl ending) against
``plan -o mission.csv`` (which writes no ending), whole process, side by side in one run.

Each command runs in a fresh process on the scale benchmark's instances
(``bench/instances/grid_N.yaml``, see ``make_instances.py``: N = 1000 is 10^6 cells,
N = 3162 is 10^7), the two commands alternating so that a shared machine's load falls on
both alike. Per run: wall time of the whole process (interpreter, imports and numba's cache
load included), its CPU time (user + system, less sensitive to other work on the machine)
and its peak RSS, each from ``os.wait4`` on that child alone. Before the measured runs one
child fills numba's cache (the implicit search and the way home's search), so no run pays
for compiling.

The formulas are the scale benchmark's and one whose invariant names a region (``G !c``),
so that the way home is also judged by its letters. The issue's targets are printed at the
end: at 10^6 cells ``plan --json`` within 1.25x ``plan -o`` (medians); at 10^7 cells
``plan --json`` under 15 s whole-process and under 4 GiB.

    python bench/bench_ending.py                      # 10^6 cells, 3 runs of each
    python bench/bench_ending.py --large              # and 10^7 cells (1 run of each)
    python bench/bench_ending.py --formulas recurrence --repeat 5
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
INSTANCES = HERE / "instances"
FORMULAS = {
    "sequencing": "G !obs & F (a & F (b & F c))",
    "recurrence": "G !obs & G F a & G F b & G F c",
    "invariant": "G !obs & G !c & G F a & G F b",
}
SMALL_N, LARGE_N = 1000, 3162
TARGET_RATIO = 1.25  # at SMALL_N, --json / -o
TARGET_LARGE_S, TARGET_LARGE_MIB = 15.0, 4096.0  # at LARGE_N, --json
COMMANDS = ("-o", "--json")

WARM = """
import ltlplan.planning.ending as ending
from ltlplan.planning import plan
from ltlplan.synth.implicit import warm_up
warm_up()
r = plan({path!r}, formula={formula!r})
ending.plan_ending(r, "rtl", r.workspace.start[:2])
"""


def _env() -> dict:
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = "1"
    return env


def ltlplan_command() -> list[str]:
    """The ``ltlplan`` console script beside this interpreter, else ``python -m ltlplan``."""
    script = Path(sys.executable).with_name("ltlplan")
    return [str(script)] if script.exists() else [sys.executable, "-m", "ltlplan"]


def run_once(cmd: list[str], timeout: float) -> dict:
    """Run ``cmd`` in a fresh process; return its wall and CPU seconds, peak RSS (MiB), exit
    code and stdout (from ``os.wait4``: this child's own figures)."""
    with tempfile.TemporaryFile() as out:
        t = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.DEVNULL, env=_env())
        deadline = t + timeout
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                proc.kill()
                pid, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.01)
        wall = time.perf_counter() - t
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        text = out.read().decode("utf-8", "replace")
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime,
            "mib": usage.ru_maxrss / 1024.0, "rc": proc.returncode, "stdout": text}


def measure(n: int, formula: str, repeat: int, timeout: float) -> dict:
    """Alternate ``plan -o`` and ``plan --json`` ``repeat`` times each on grid_N; return the
    runs per command and the JSON's ending."""
    path = INSTANCES / f"grid_{n}.yaml"
    runs: dict = {c: [] for c in COMMANDS}
    ending = None
    with tempfile.TemporaryDirectory() as tmp:
        base = [*ltlplan_command(), "plan", str(path), "--formula", formula]
        cmds = {"-o": [*base, "-o", str(Path(tmp) / "mission.csv")], "--json": [*base, "--json"]}
        for _ in range(repeat):
            for c in COMMANDS:
                r = run_once(cmds[c], timeout)
                runs[c].append(r)
                if c == "--json" and r["rc"] in (0, 3) and ending is None:
                    ending = json.loads(r["stdout"]).get("ending")
                print(f"  N={n} {c:6s} {r['wall']:6.2f} s wall, {r['cpu']:6.2f} s cpu, "
                      f"{r['mib']:6.0f} MiB, exit {r['rc']}", file=sys.stderr, flush=True)
    return {"runs": runs, "ending": ending}


def _median(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def report(results: dict) -> list[str]:
    """Print the table; return the target lines."""
    head = ["N", "formula", "-o s", "--json s", "ratio", "-o cpu", "--json cpu", "cpu ratio",
            "-o MiB", "--json MiB", "exit", "ending"]
    rows = []
    for (n, name), res in results.items():
        o, j = res["runs"]["-o"], res["runs"]["--json"]
        e = res["ending"] or {}
        legs = e["note"].split(" leg")[0].rsplit(" ", 1)[-1] if e.get("kind") == "rtl" else ""
        rows.append([str(n), name, f"{_median(o, 'wall'):.2f}", f"{_median(j, 'wall'):.2f}",
                     f"{_median(j, 'wall') / _median(o, 'wall'):.2f}",
                     f"{_median(o, 'cpu'):.2f}", f"{_median(j, 'cpu'):.2f}",
                     f"{_median(j, 'cpu') / _median(o, 'cpu'):.2f}",
                     f"{max(r['mib'] for r in o):.0f}", f"{max(r['mib'] for r in j):.0f}",
                     "/".join(sorted({str(r["rc"]) for r in o + j})),
                     f"{e.get('kind', '-')}" + (f" ({legs} legs)" if legs else "")])
    widths = [max(len(head[k]), *(len(r[k]) for r in rows)) for k in range(len(head))]
    for r in [head] + rows:
        print("  ".join(c.ljust(w) if k in (1, 11) else c.rjust(w)
                        for k, (c, w) in enumerate(zip(r, widths))))
    lines = []
    for (n, name), res in results.items():
        o, j = res["runs"]["-o"], res["runs"]["--json"]
        if n == SMALL_N:
            ratio = _median(j, "wall") / _median(o, "wall")
            lines.append(f"N={n} {name}: --json / -o = {ratio:.2f} <= {TARGET_RATIO:g}: "
                         f"{'met' if ratio <= TARGET_RATIO else 'MISSED'} (cpu "
                         f"{_median(j, 'cpu') / _median(o, 'cpu'):.2f})")
        if n == LARGE_N:
            t, m = max(r["wall"] for r in j), max(r["mib"] for r in j)
            lines.append(f"N={n} {name}: --json {t:.2f} s < {TARGET_LARGE_S:g} s: "
                         f"{'met' if t < TARGET_LARGE_S else 'MISSED'}; {m:.0f} MiB < "
                         f"{TARGET_LARGE_MIB:.0f} MiB: "
                         f"{'met' if m < TARGET_LARGE_MIB else 'MISSED'}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="plan --json (the rtl ending) against plan -o")
    ap.add_argument("--large", action="store_true", help=f"also N = {LARGE_N} (10^7 cells)")
    ap.add_argument("--only-large", action="store_true", help=f"N = {LARGE_N} only")
    ap.add_argument("--formulas", nargs="+", choices=list(FORMULAS), default=list(FORMULAS))
    ap.add_argument("--repeat", type=int, default=3, help=f"runs of each command at N = "
                    f"{SMALL_N} (medians are compared)")
    ap.add_argument("--repeat-large", type=int, default=1, help=f"runs at N = {LARGE_N}")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per run")
    args = ap.parse_args(argv)
    sizes = [] if args.only_large else [SMALL_N]
    sizes += [LARGE_N] if args.large or args.only_large else []
    print("filling numba's cache ...", file=sys.stderr, flush=True)
    subprocess.run([sys.executable, "-c", WARM.format(path=str(INSTANCES / "grid_160.yaml"),
                                                      formula=FORMULAS["recurrence"])],
                   check=True, env=_env(), timeout=args.timeout)
    results = {}
    for n in sizes:
        for name in args.formulas:
            repeat = args.repeat if n == SMALL_N else args.repeat_large
            results[(n, name)] = measure(n, FORMULAS[name], repeat, args.timeout)
    print(f"plan -o mission.csv (no ending) against plan --json (the rtl ending), whole "
          f"process, medians of the runs (load average {os.getloadavg()[0]:.1f} at the end; "
          "MiB = the largest peak RSS of a run):")
    lines = report(results)
    for name in args.formulas:
        print(f"{name}: {FORMULAS[name]}")
    print("targets:")
    for line in lines:
        print("  " + line)
    return 0


if __name__ == "__main__":
    sys.exit(main())

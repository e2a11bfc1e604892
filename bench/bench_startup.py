"""Start-up: ``ltlplan check`` as a whole process, beside a process that only imports the
libraries the tool cannot start without, measured in the same run.

The two commands run in turn (A B A B ...), after one warm-up each, so that both see the same
load of a shared machine; each run's wall time is ``time.perf_counter`` around the process and
its CPU time the change of ``getrusage(RUSAGE_CHILDREN)`` (user + system). Medians are
printed, and the ratio check / imports pair by pair (its median is the figure to quote: it
holds while the machine's speed drifts). The issue's target: the ratio at most 2.

Both run with bytecode caching on (``PYTHONDONTWRITEBYTECODE`` removed), as an installed
package's modules are compiled once: without ``.pyc`` files every run recompiles ltlplan's
sources, which alone costs more than the whole check.

    python bench/bench_startup.py                  # paper_fig1, 11 runs each
    python bench/bench_startup.py --runs 21 workspaces/powerline.yaml
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: What a process needs before ltlplan does anything (the issue's baseline).
BARE_IMPORTS = "import numpy, shapely, spot, yaml, click, rich"
TARGET = 2.0
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _ltlplan() -> list[str]:
    exe = Path(sys.executable).with_name("ltlplan")
    found = str(exe) if exe.exists() else shutil.which("ltlplan")
    return [found] if found else [sys.executable, "-m", "ltlplan.cli"]


def _run(command: list[str]) -> tuple[float, float]:
    """Run ``command`` to the end, output discarded; return (wall, cpu) seconds."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False,
                   env=ENV)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("workspace", nargs="?", default=str(ROOT / "workspaces" / "paper_fig1.yaml"))
    parser.add_argument("--runs", type=int, default=11, help="counted runs of each command")
    args = parser.parse_args()
    check = [*_ltlplan(), "check", "-q", args.workspace]
    bare = [sys.executable, "-c", BARE_IMPORTS]
    _run(check), _run(bare)  # warm-up: the file cache, the .pyc files
    pairs = [(_run(check), _run(bare)) for _ in range(args.runs)]

    print(f"{args.runs} runs each, in turn; medians (min - max) in seconds")
    median_ratio = {}
    for k, what in enumerate(("wall", "cpu")):
        a = [p[0][k] for p in pairs]
        b = [p[1][k] for p in pairs]
        ratios = [x / y for x, y in zip(a, b)]
        median_ratio[what] = statistics.median(ratios)
        print(f"  {what:4}  ltlplan check {statistics.median(a):6.3f} ({min(a):.3f} - {max(a):.3f})"
              f"   bare imports {statistics.median(b):6.3f} ({min(b):.3f} - {max(b):.3f})"
              f"   ratio {median_ratio[what]:5.2f} ({min(ratios):.2f} - {max(ratios):.2f})")
    verdict = "met" if median_ratio["wall"] <= TARGET else "NOT met"
    print(f"target: ltlplan check <= {TARGET:g} x the bare imports (wall, median ratio): "
          f"{median_ratio['wall']:.2f} x, {verdict}")


if __name__ == "__main__":
    main()

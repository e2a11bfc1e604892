"""Scale benchmark: ltlplan's ``plan`` against the networkx baseline on N x N grids.

For each instance ``bench/instances/grid_N.yaml`` (see ``make_instances.py``) and each formula
this runs, each in a fresh subprocess,

* ltlplan in-process: ``plan(path, formula=F)``, timed with ``time.perf_counter`` around the
  call (best of ``--repeat`` runs);
* the P_MAS_TG-style baseline (``baseline_networkx.py``) on the same instance, with a
  ``--budget`` (120 s) per instance; once it times out for a formula, larger N are skipped.

Peak memory is the RSS high-water mark (``getrusage(RUSAGE_SELF).ru_maxrss``) of the subprocess
after the call minus the same figure after its imports, so it counts everything the call
allocated (numpy and scipy buffers included) but not the interpreter and its libraries.

The costs must agree to 1e-6 wherever both finish. The issue's targets are printed at the end:
N = 1000 in under 10 s and under 2 GiB for both formulas, and at least 100 times faster than the
baseline at the largest N where both finish.

    python bench/bench_plan.py                       # everything (several minutes)
    python bench/bench_plan.py --max-n 160 --skip-baseline
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
INSTANCES = HERE / "instances"
SIZES = (20, 40, 80, 160, 320, 1000)
FORMULAS = {
    "sequencing": "G !obs & F (a & F (b & F c))",
    "recurrence": "G !obs & G F a & G F b & G F c",
}
TARGET_N = 1000
TARGET_TIME_S = 10.0
TARGET_MEM_MIB = 2048.0
TARGET_SPEEDUP = 100.0
COST_TOL = 1e-6


def find_plan():
    """Return ltlplan's ``plan`` function, wherever the package currently defines it.

    The package is being restructured, so ask its public name first (``ltlplan.plan``),
    then the modules that have held it.
    """
    import importlib

    import ltlplan

    candidates = [lambda: ltlplan.plan]
    for mod in ("ltlplan.planning", "ltlplan.planning.plan", "ltlplan.main"):
        candidates.append(lambda mod=mod: importlib.import_module(mod).plan)
    errors = []
    for get in candidates:
        try:
            fn = get()
        except (ImportError, AttributeError) as exc:
            errors.append(f"{type(exc).__name__}: {exc}")
            continue
        if callable(fn):
            return fn
    # the first error is usually the cause (a module of the package failing to import)
    raise ImportError("no plan() found in ltlplan (tried ltlplan.plan, ltlplan.planning, "
                      f"ltlplan.main): {'; '.join(dict.fromkeys(errors))}")


def source_digest() -> str:
    """Return a short hash of the ltlplan modules ``plan`` imports, to tell whether they
    changed mid-run (the package is edited while benchmarks run)."""
    import hashlib

    find_plan()  # loads the modules plan uses
    h = hashlib.sha256()
    for name in sorted(m for m in sys.modules if m.split(".")[0] == "ltlplan"):
        f = getattr(sys.modules[name], "__file__", None)
        if f:
            h.update(Path(f).read_bytes())
    return h.hexdigest()[:12]


def _child_env() -> dict:
    env = dict(os.environ)
    # one core: the machine is shared, and neither side is multithreaded by design
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = "1"
    return env


PHASES = ("load_workspace", "build_grid", "build_product", "search_lasso", "run_waypoints")


def _ltlplan_modules() -> list:
    return [m for name, m in list(sys.modules.items())
            if name.split(".")[0] == "ltlplan" and m is not None]


def _find_stage(plan_fn, name: str):
    """Return the function ``plan`` runs as stage ``name``, or None if none is found.

    First the name as ``plan``'s own module sees it, then a function of that name defined in
    any loaded ltlplan module (a stage may be called from a helper that plan delegates to).
    """
    fn = plan_fn.__globals__.get(name)
    if callable(fn):
        return fn
    for mod in _ltlplan_modules():
        fn = vars(mod).get(name)
        if callable(fn) and getattr(fn, "__module__", None) == mod.__name__:
            return fn
    return None


def _instrument(plan_fn) -> tuple[dict, list[str]]:
    """Wrap the stages ``plan_fn`` runs (``PHASES``) with timers.

    Nothing in ltlplan's files changes: every binding of a stage function in the loaded
    ltlplan modules (the defining module and each one that imported it by name) is replaced
    in this process only, so the stage is timed whichever module calls it. Returns the map
    stage -> accumulated seconds (None for a stage not found: only the total is then
    meaningful for it) and the names of the stages not found.
    """
    spent: dict = dict.fromkeys(PHASES)
    missing = []

    def timed(name, fn):
        depth = [0]  # a stage calling itself (or re-entering) is counted once

        def wrapper(*args, **kwargs):
            depth[0] += 1
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                depth[0] -= 1
                if depth[0] == 0:
                    spent[name] += time.perf_counter() - t
        wrapper.__wrapped__ = fn
        return wrapper

    for name in PHASES:
        fn = _find_stage(plan_fn, name)
        if fn is None:
            missing.append(name)
            continue
        spent[name] = 0.0
        wrapper = timed(name, fn)
        for mod in _ltlplan_modules():
            for attr, value in list(vars(mod).items()):
                if value is fn:
                    setattr(mod, attr, wrapper)
        if plan_fn.__globals__.get(name) is fn:  # plan's module may not be in sys.modules
            plan_fn.__globals__[name] = wrapper
    return spent, missing


def _child_ltlplan(path: str, formula: str) -> None:
    """Run ``plan`` once in this (fresh) process and print a JSON line."""
    import resource

    import numpy  # noqa: F401 - imported before the baseline reading, as plan needs them
    import scipy.sparse.csgraph  # noqa: F401
    import spot  # noqa: F401 - import Spot and buddy now, not inside the timed call

    plan = find_plan()
    spent, missing = _instrument(plan)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    t0 = time.perf_counter()
    r = plan(path, formula=formula)
    elapsed = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps({
        "status": "ok",
        "classification": r.classification,
        "cost": r.cost,
        "time_s": elapsed,
        "timings": dict(getattr(r, "timings", None) or {}),
        "phases": spent,
        "missing_phases": missing,
        "product": dict(getattr(r, "product", None) or {}),
        "grid": dict(getattr(r, "grid", None) or {}),
        "prefix_len": len(getattr(r, "prefix", ())),
        "suffix_len": len(getattr(r, "suffix", ())),
        "waypoints": len(getattr(r, "waypoints", ())),
        "peak_mib": peak - rss0,
        "base_mib": rss0,
    }))


def _run_json(cmd: list[str], timeout: float) -> dict:
    try:
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=timeout,
                              env=_child_env())
    except subprocess.TimeoutExpired:
        return {"status": "timeout", "cost": None}
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"status": f"error (rc {proc.returncode}): {tail}", "cost": None}
    return json.loads(lines[-1])


def run_ltlplan(path: Path, formula: str, repeat: int, timeout: float) -> dict:
    """Return the best of up to ``repeat`` fresh-process runs (fewer when a run is slow)."""
    runs = []
    for _ in range(max(1, repeat)):
        out = _run_json([sys.executable, __file__, "--child-ltlplan", str(path), formula],
                        timeout)
        if out["status"] != "ok":
            return out
        runs.append(out)
        if out["time_s"] > 20.0:
            break
    best = min(runs, key=lambda r: r["time_s"])
    best["peak_mib"] = max(r["peak_mib"] for r in runs)
    best["runs"] = len(runs)
    return best


def run_baseline(path: Path, formula: str, budget: float, max_gib: float,
                 shortcut: bool = True) -> dict:
    cmd = [sys.executable, str(HERE / "baseline_networkx.py"), str(path), formula, "--json",
           "--budget", str(budget), "--max-rss-gib", str(max_gib)]
    if not shortcut:
        cmd.append("--no-shortcut")
    # the budget is checked inside; one networkx Dijkstra cannot be interrupted, so the hard
    # limit leaves room for imports and one overrun
    return _run_json(cmd, timeout=budget + 60.0)


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _row(n, name, lt, bl) -> list[str]:
    lt_ok = lt.get("status") == "ok"
    bl_ok = bl is not None and bl.get("status") == "ok"
    speed = agree = None
    if lt_ok and bl_ok:
        speed = bl["time_s"] / lt["time_s"]
        if lt["cost"] is None or bl["cost"] is None:
            agree = "yes" if lt["cost"] is None and bl["cost"] is None else "NO"
        else:
            agree = "yes" if abs(lt["cost"] - bl["cost"]) <= COST_TOL else (
                f"NO ({lt['cost']:.6f} vs {bl['cost']:.6f})")
    if bl is None:
        bl_time, bl_mem = "skipped", "-"
    elif bl_ok:
        bl_time, bl_mem = f"{bl['time_s']:.2f}", f"{bl['peak_mib']:.0f}"
    else:
        bl_time, bl_mem = bl["status"], "-"
    return [
        str(n), name,
        f"{lt['time_s']:.3f}" if lt_ok else lt["status"],
        f"{lt['peak_mib']:.0f}" if lt_ok else "-",
        bl_time, bl_mem,
        f"{speed:.0f}x" if speed is not None else "-",
        agree or "-",
        _fmt(lt.get("cost"), ".4f"),
        str(lt.get("product", {}).get("states", "-")),
        str(lt.get("product", {}).get("cycle_searches", "-")),
    ]


HEADER = ["N", "formula", "ltlplan s", "ltlplan MiB", "baseline s", "baseline MiB",
          "speed-up", "costs agree", "cost", "product states", "cycle searches"]


def print_table(rows: list[list[str]]) -> None:
    widths = [max(len(HEADER[k]), *(len(r[k]) for r in rows)) for k in range(len(HEADER))]
    line = "  ".join(h.rjust(w) if k != 1 else h.ljust(w)
                     for k, (h, w) in enumerate(zip(HEADER, widths)))
    print(line)
    print("-" * len(line))
    for r in rows:
        print("  ".join(c.rjust(w) if k != 1 else c.ljust(w)
                        for k, (c, w) in enumerate(zip(r, widths))))


def print_breakdown(results: dict) -> None:
    """Print where each ltlplan run's time went, by stage (seconds; "-" for a stage that
    could not be found in the package, whose time is then in "other")."""
    head = ["N", "formula", "total", "load", "translate", "grid+labels", "product", "lasso",
            "waypoints", "other"]
    stages = ("load_workspace", None, "build_grid", "build_product", "search_lasso",
              "run_waypoints")
    rows, missing = [], set()
    for (n, name), (lt, _) in results.items():
        if lt.get("status") != "ok" or "phases" not in lt:
            continue
        ph = dict(lt["phases"])
        ph[None] = lt.get("timings", {}).get("translate")
        missing.update(k for k in stages if ph.get(k) is None)
        other = lt["time_s"] - sum(ph.get(k) or 0.0 for k in stages)
        vals = [lt["time_s"], *(ph.get(k) for k in stages), other]
        rows.append([str(n), name] + [_fmt(v, ".3f") for v in vals])
    if not rows:
        return
    widths = [max(len(head[k]), *(len(r[k]) for r in rows)) for k in range(len(head))]
    print("ltlplan time by stage (s; grid+labels = build_grid, lasso = search_lasso):")
    for r in [head] + rows:
        print("  ".join(c.ljust(w) if k == 1 else c.rjust(w)
                        for k, (c, w) in enumerate(zip(r, widths))))
    if missing:
        print("stages not found in ltlplan (their time is in 'other'): "
              + ", ".join(sorted("translate" if k is None else k for k in missing)))


def targets(results: dict, names: list[str]) -> list[str]:
    out = []
    for name in names:
        lt = results.get((TARGET_N, name), (None, None))[0]
        if lt is None or lt.get("status") != "ok":
            why = "not run" if lt is None else lt["status"]
            out.append(f"N={TARGET_N} {name}: time < {TARGET_TIME_S:g} s and memory < "
                       f"{TARGET_MEM_MIB / 1024:g} GiB: NOT MEASURED ({why})")
            continue
        t, m = lt["time_s"], lt["peak_mib"]
        out.append(f"N={TARGET_N} {name}: time {t:.2f} s < {TARGET_TIME_S:g} s: "
                   f"{'met' if t < TARGET_TIME_S else 'MISSED'}")
        out.append(f"N={TARGET_N} {name}: peak {m:.0f} MiB < {TARGET_MEM_MIB:.0f} MiB: "
                   f"{'met' if m < TARGET_MEM_MIB else 'MISSED'} (absolute RSS "
                   f"{m + lt['base_mib']:.0f} MiB)")
    for name in names:
        both = [(n, lt, bl) for (n, f), (lt, bl) in sorted(results.items())
                if f == name and lt.get("status") == "ok" and bl is not None
                and bl.get("status") == "ok"]
        if not both:
            out.append(f"speed-up {name}: NOT MEASURED (the baseline was skipped or finished nowhere)")
            continue
        n, lt, bl = both[-1]
        s = bl["time_s"] / lt["time_s"]
        out.append(f"speed-up {name} at N={n} (largest N both finish): {s:.0f}x >= "
                   f"{TARGET_SPEEDUP:g}x: {'met' if s >= TARGET_SPEEDUP else 'MISSED'}")
        wp = lt.get("phases", {}).get("run_waypoints")
        if wp is not None:  # for diagnosis only: the target counts the whole of plan
            core = lt["time_s"] - wp
            out.append(f"    (for diagnosis: {bl['time_s'] / core:.0f}x if plan's waypoint "
                       f"simplification, {wp:.2f} s, is left out)")
    return out


# ------------------------------------------------------------------ the two search paths

LARGE_N = 3162  # 10^7 cells, with --large
PATHS = ("csr", "implicit")
PATH_STAGES = ("load", "translate", "grid", "product", "search")
#: once per process, before the stages: numba loads the implicit search's kernels from its
#: cache (:func:`ltlplan.synth.implicit.warm_up`); counted in the process time, not in-process
ONCE = "jit"
PATH_TARGETS = {  # N: (seconds, MiB, what the seconds count)
    1000: (1.5, 600.0, "in-process"),
    LARGE_N: (15.0, 4096.0, "whole-process"),
}


def _rss_mib() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _child_paths(path: str, formula: str, kind: str) -> None:
    """Plan's stages up to the lasso, by one search path, in this fresh process; print a
    JSON line with the seconds of each stage and the peak RSS once it is done."""
    t_start = time.perf_counter()
    import numpy  # noqa: F401
    import scipy.sparse.csgraph  # noqa: F401

    from ltlplan import robustness
    from ltlplan.interfaces import spot as spot_tool
    from ltlplan.spec.automaton import buchi
    from ltlplan.synth.implicit import optimal_lasso_implicit, warm_up
    from ltlplan.synth.lasso import optimal_lasso
    from ltlplan.transys.grid import build_grid
    from ltlplan.transys.product import build_product
    from ltlplan.workspace import OBS, as_workspace

    imports = time.perf_counter() - t_start
    base = _rss_mib()
    seconds: dict = {}
    cpu: dict = {}
    peak: dict = {}

    def stage(name, fn, *args):
        t, c = time.perf_counter(), time.process_time()
        out = fn(*args)
        seconds[name] = time.perf_counter() - t
        cpu[name] = time.process_time() - c
        peak[name] = _rss_mib() - base
        return out

    if kind == "implicit":
        stage(ONCE, warm_up)
    ws = stage("load", as_workspace, path)
    spec = spot_tool.parse_formula(formula)
    automaton = stage("translate", buchi, spec)
    polarity = spot_tool.polarities(spec)
    keep = frozenset(o.name for o in ws.obstacles
                     if polarity.get(o.name, polarity.get(OBS, -1)) != -1)
    planned = robustness.inflated(ws, robustness.inflation(ws), keep=keep)
    grid = stage("grid", build_grid, planned, False, polarity)
    if kind == "csr":
        product = stage("product", build_product, grid, automaton)
        lasso, stats = stage("search", optimal_lasso, product, 1.0)
    else:
        lasso, stats = stage("search", optimal_lasso_implicit, grid, automaton, 1.0)
    print(json.dumps({
        "status": "ok", "kind": kind, "cost": None if lasso is None else lasso.cost,
        "seconds": seconds, "peak_mib": peak, "imports_s": imports,
        "in_process_s": sum(v for k, v in seconds.items() if k != ONCE), "base_mib": base,
        "in_process_cpu_s": sum(v for k, v in cpu.items() if k != ONCE), "cpu_s": cpu,
        "states": stats.reachable_states, "cycle_searches": stats.cycle_searches,
        "cells": grid.num_cells,
    }))


def run_path(path: Path, formula: str, kind: str, timeout: float) -> dict:
    """Run one search path in a fresh process; add its whole-process wall time."""
    t = time.perf_counter()
    out = _run_json([sys.executable, __file__, "--child-paths", str(path), formula, kind],
                    timeout)
    out["process_s"] = time.perf_counter() - t
    return out


def warm_numba_cache(timeout: float) -> None:
    """Compile the implicit search's kernels once (numba caches them on disk), so that no
    measured run pays for compilation; a measured run still loads them from the cache."""
    code = "from ltlplan.synth.implicit import warm_up; warm_up()"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=timeout, env=_child_env())


PATH_HEADER = ["N", "formula", "path", ONCE, *PATH_STAGES, "in-process s", "(cpu s)",
               "process s", "peak MiB", "cost", "states"]


def _path_row(n: int, name: str, r: dict) -> list[str]:
    if r.get("status") != "ok":
        return [str(n), name, r.get("kind", "?"), r["status"]] + ["-"] * (len(PATH_HEADER) - 4)
    stages = [_fmt(r["seconds"].get(k), ".3f") for k in (ONCE, *PATH_STAGES)]
    return [str(n), name, r["kind"], *stages, f"{r['in_process_s']:.3f}",
            f"{r['in_process_cpu_s']:.3f}", f"{r['process_s']:.2f}", f"{max(r['peak_mib'].values()):.0f}",
            _fmt(r["cost"], ".4f"), str(r["states"])]


def print_rows(header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(header[k]), *(len(r[k]) for r in rows)) for k in range(len(header))]
    for r in [header] + rows:
        print("  ".join(c.ljust(w) if k in (1, 2) else c.rjust(w)
                        for k, (c, w) in enumerate(zip(r, widths))))


def print_path_memory(results: dict) -> None:
    """Print the peak RSS (MiB above the imports) once each stage is done."""
    print("peak RSS after each stage (MiB above the process after its imports; "
          "getrusage high-water mark, so it never falls):")
    rows = []
    for (n, name, kind), r in results.items():
        if r.get("status") == "ok":
            rows.append([str(n), name, kind] + [_fmt(r["peak_mib"].get(k), ".0f")
                                                for k in PATH_STAGES])
    if rows:
        print_rows(["N", "formula", "path", *PATH_STAGES], rows)


def path_targets(results: dict, names: list[str]) -> list[str]:
    out = []
    for n, (secs, mib, what) in PATH_TARGETS.items():
        for name in names:
            r = results.get((n, name, "implicit"))
            if r is None or r.get("status") != "ok":
                out.append(f"N={n} {name} implicit: NOT MEASURED"
                           + ("" if r is None else f" ({r['status']})"))
                continue
            t = r["in_process_s"] if what == "in-process" else r["process_s"]
            m = max(r["peak_mib"].values())
            out.append(f"N={n} {name} implicit: {what} {t:.2f} s < {secs:g} s: "
                       f"{'met' if t < secs else 'MISSED'}; peak {m:.0f} MiB < {mib:.0f} MiB: "
                       f"{'met' if m < mib else 'MISSED'} (absolute RSS "
                       f"{m + r['base_mib']:.0f} MiB)")
    return out


def run_paths(sizes: list[int], names: list[str], csr_max_n: int, timeout: float) -> int:
    """Run both search paths on every size and formula; print the tables and the targets.
    Returns the number of instances where the two paths' costs disagree."""
    warm_numba_cache(timeout)
    results: dict = {}
    t_start = time.perf_counter()
    for n in sizes:
        path = INSTANCES / f"grid_{n}.yaml"
        for name in names:
            for kind in PATHS:
                if kind == "csr" and n > csr_max_n:
                    continue
                r = run_path(path, FORMULAS[name], kind, timeout)
                r.setdefault("kind", kind)
                results[(n, name, kind)] = r
                print(f"[{time.perf_counter() - t_start:7.1f} s] N={n} {name} {kind}: "
                      f"{r.get('status')} {_fmt(r.get('in_process_s'), '.3f')} s",
                      file=sys.stderr, flush=True)
    print(f"search paths (seconds by stage; in-process = the stages' sum but {ONCE}, and its "
          "CPU time, less sensitive to a shared machine; process "
          f"= the whole subprocess, interpreter, imports and {ONCE} included; {ONCE} = numba "
          "loading the implicit search's kernels from its cache, once per process):")
    print_rows(PATH_HEADER, [_path_row(n, name, r) for (n, name, _), r in results.items()])
    print()
    print_path_memory(results)
    print()
    disagree = 0
    for (n, name, kind), r in results.items():
        other = results.get((n, name, "csr"))
        both = kind == "implicit" and other and r.get("status") == other.get("status") == "ok"
        if both and not _agree(r["cost"], other["cost"]):
            disagree += 1
            print(f"COSTS DISAGREE at N={n} {name}: implicit {r['cost']} csr {other['cost']}")
    print(f"implicit and csr costs: {'identical' if not disagree else 'DIFFERENT'} wherever "
          "both ran")
    print("targets (implicit path):")
    for line in path_targets(results, names):
        print("  " + line)
    return disagree



def run_plans(args, sizes: list[int]) -> int:
    """Time ``plan`` (as the planner is wired now) against the baseline; print the tables and
    the targets. Returns the number of instances where their costs disagree."""
    print("memory: peak RSS (getrusage ru_maxrss) of a fresh subprocess minus its RSS after "
          "imports; time: in-process wall time of the call (ltlplan: best of "
          f"{args.repeat}); baseline budget {args.budget:g} s and "
          f"{args.baseline_max_gib:g} GiB"
          + (", baseline without the hover-loop shortcut" if args.baseline_no_shortcut else ""),
          flush=True)
    digest = source_digest()
    print(f"ltlplan sources: {digest}", flush=True)
    results: dict = {}
    baseline_stopped = {name: None for name in args.formulas}
    t_start = time.perf_counter()
    for n in sizes:
        path = INSTANCES / f"grid_{n}.yaml"
        for name in args.formulas:
            formula = FORMULAS[name]
            lt = run_ltlplan(path, formula, args.repeat, args.ltlplan_timeout)
            bl = None
            if not args.skip_baseline and baseline_stopped[name] is None:
                bl = run_baseline(path, formula, args.budget, args.baseline_max_gib,
                                  shortcut=not args.baseline_no_shortcut)
                if bl.get("status") != "ok":
                    baseline_stopped[name] = n
            results[(n, name)] = (lt, bl)
            print(f"[{time.perf_counter() - t_start:7.1f} s] N={n} {name}: ltlplan "
                  f"{lt.get('status')} {_fmt(lt.get('time_s'), '.3f')} s, baseline "
                  f"{'skipped' if bl is None else bl.get('status')} "
                  f"{_fmt(None if bl is None else bl.get('time_s'), '.2f')} s",
                  file=sys.stderr, flush=True)
    print()
    print_table([_row(n, name, lt, bl) for (n, name), (lt, bl) in results.items()])
    print()
    print_breakdown(results)
    print()
    for name in args.formulas:
        print(f"{name}: {FORMULAS[name]}")
    for name, n in baseline_stopped.items():
        if n is not None:
            print(f"baseline {name}: stopped at N={n}; larger N skipped")
    if source_digest() != digest:
        print(f"WARNING: ltlplan's sources changed during the run ({digest} -> "
              f"{source_digest()}): rows measure different code")
    print()
    print("targets:")
    for line in targets(results, args.formulas):
        print("  " + line)
    if args.json_out:
        args.json_out.write_text(json.dumps(
            [{"n": n, "formula": name, "ltlplan": lt, "baseline": bl}
             for (n, name), (lt, bl) in results.items()], indent=1), encoding="utf-8")
    return sum(1 for lt, bl in results.values() if lt.get("status") == "ok" and bl
               and bl.get("status") == "ok" and not _agree(lt["cost"], bl["cost"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="ltlplan scale benchmark")
    ap.add_argument("--max-n", type=int, default=max(SIZES))
    ap.add_argument("--sizes", type=int, nargs="+", help="exactly these N (instead of "
                    "--max-n / --large)")
    ap.add_argument("--large", action="store_true",
                    help=f"also N = {LARGE_N} (10^7 cells; the CSR path needs ~8 GiB there)")
    ap.add_argument("--skip-baseline", action="store_true")
    ap.add_argument("--skip-plan", action="store_true",
                    help="only the two search paths, not plan() against the baseline")
    ap.add_argument("--skip-paths", action="store_true",
                    help="only plan() against the baseline, not the two search paths")
    ap.add_argument("--csr-max-n", type=int, default=LARGE_N,
                    help="largest N on which the CSR path runs (the implicit one runs on all)")
    ap.add_argument("--formulas", nargs="+", choices=list(FORMULAS), default=list(FORMULAS))
    ap.add_argument("--repeat", type=int, default=3,
                    help="ltlplan runs per cell, best time kept (1 once a run exceeds 20 s)")
    ap.add_argument("--budget", type=float, default=120.0, help="baseline seconds per run")
    ap.add_argument("--baseline-max-gib", type=float, default=8.0,
                    help="stop the baseline once its RSS passes this (the machine is shared)")
    ap.add_argument("--baseline-no-shortcut", action="store_true",
                    help="baseline: a Dijkstra from every accepting state, even those with a "
                         "free hover loop (P_MAS_TG, and the default, take the loop at once)")
    ap.add_argument("--ltlplan-timeout", type=float, default=1800.0,
                    help="hard limit on one ltlplan run, seconds")
    ap.add_argument("--json-out", type=Path, help="also write the raw results here")
    ap.add_argument("--child-ltlplan", nargs=2, metavar=("PATH", "FORMULA"),
                    help=argparse.SUPPRESS)
    ap.add_argument("--child-paths", nargs=3, metavar=("PATH", "FORMULA", "KIND"),
                    help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child_ltlplan:
        _child_ltlplan(*args.child_ltlplan)
        return 0
    if args.child_paths:
        _child_paths(*args.child_paths)
        return 0

    sizes = args.sizes or [n for n in SIZES if n <= args.max_n] + ([LARGE_N] if args.large
                                                                   else [])
    missing = [n for n in sizes if not (INSTANCES / f"grid_{n}.yaml").exists()]
    if missing:
        print(f"missing instances {missing}: run python bench/make_instances.py --sizes "
              + " ".join(map(str, missing)), file=sys.stderr)
        return 1
    bad = 0
    if not args.skip_paths:
        bad += run_paths(sizes, args.formulas, args.csr_max_n, args.ltlplan_timeout)
        print()
    if not args.skip_plan:
        # at LARGE_N only when asked by --sizes: the baseline cannot run there
        bad += run_plans(args, sizes if args.sizes else [n for n in sizes if n != LARGE_N])
    return 1 if bad else 0


def _agree(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=0.0, abs_tol=COST_TOL)


if __name__ == "__main__":
    sys.exit(main())

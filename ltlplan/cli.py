"""The command line: thin click commands over the library, exceptions mapped to exit codes."""

from __future__ import annotations

import sys
import traceback
from functools import wraps
from pathlib import Path

import click

from ltlplan.exceptions import InputError, LtlplanError


class _RegistryChoice(click.Choice):
    """A choice whose names come from a library registry, read when first needed, so that
    ``--help`` and start-up do not import the planner."""

    def __init__(self, load) -> None:
        self._load = load
        self._names = None
        super().__init__([])

    @property
    def choices(self):
        if self._names is None:
            self._names = tuple(self._load())
        return self._names

    @choices.setter
    def choices(self, value) -> None:
        pass


def _plan_formats():
    from ltlplan.export.formats import FORMATS

    return FORMATS


def _qp_backends():
    from ltlplan.control import qp

    return qp.backend_names() if hasattr(qp, "backend_names") else qp.BACKENDS


def _exit_code(classification: str) -> int:
    from ltlplan.planning import CLASSES

    return CLASSES[classification]


def _stderr(text: str) -> None:
    click.echo(text, err=True)


def _guarded(command):
    """Run a command, turning ltlplan's exceptions into messages and exit codes."""

    @wraps(command)
    def run(*args, **kwargs):
        debug = click.get_current_context().find_root().params.get("debug", False)
        try:
            return command(*args, **kwargs)
        except InputError as err:
            _stderr(f"error: {err}")
            if err.detail:
                _stderr(err.detail)
            sys.exit(2)
        except LtlplanError as err:
            _stderr(f"error: {err}")
            sys.exit(err.exit_code)
        except (click.exceptions.Exit, click.ClickException, SystemExit, KeyboardInterrupt):
            raise
        except Exception as err:  # noqa: BLE001 - the last resort must catch everything
            if debug:
                traceback.print_exc()
            _stderr(
                f"internal error: {type(err).__name__}: {err}; please report it with the "
                "workspace and command"
                + ("" if debug else " (run with --debug for the traceback)")
            )
            sys.exit(4)

    return run


def _console():
    from rich.console import Console

    return Console()


def _print_json(data) -> None:
    from ltlplan.export.files import dumps

    click.echo(dumps(data))


def _warn(warnings) -> None:
    for w in warnings:
        _stderr(f"warning: {w}")


def _summary(title: str, rows: list[tuple[str, str]]) -> None:
    from rich.table import Table

    table = Table(title=title, show_header=False, title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    for key, value in rows:
        table.add_row(key, value)
    _console().print(table)


def _fmt_value(value) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k} {_fmt_value(v)}" for k, v in value.items())
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _fmt_cost(value) -> str:
    return "-" if value is None else f"{value:.4g}"


spec_options = [
    click.option("--spec", "spec_file", type=click.Path(dir_okay=False),
                 help="A specs/*.ltl file with one formula (# comments)."),
    click.option("--formula", help="The LTL formula, e.g. 'G !obs & F goal'."),
]


def with_spec(command):
    for option in reversed(spec_options):
        command = option(command)
    return command


class _Group(click.Group):
    """A group whose usage errors print one line naming the option first, then the usage."""

    def main(self, *args, **kwargs):
        kwargs["standalone_mode"] = False
        try:
            return super().main(*args, **kwargs)
        except click.UsageError as err:
            _stderr(f"error: {err.format_message()}")
            if err.ctx is not None:
                _stderr(err.ctx.get_usage())
            sys.exit(2)
        except click.ClickException as err:
            _stderr(f"error: {err.format_message()}")
            sys.exit(err.exit_code)
        except click.exceptions.Abort:
            _stderr("aborted")
            sys.exit(1)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show the traceback of an internal error.")
@click.version_option(package_name="ltlplan")
def main(debug: bool) -> None:
    """Plan and fly LTL missions for aerial robots on a YAML workspace."""


@main.command()
@click.argument("workspace", type=click.Path(dir_okay=False))
@with_spec
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_guarded
def check(workspace, spec_file, formula, as_json):
    """Can the mission be done on this site? Exit 0 feasible, 1 infeasible, 3 possibly."""
    from ltlplan.planning import check as run_check

    result = run_check(workspace, formula=formula, spec_file=spec_file)
    _warn(result.warnings)
    if as_json:
        _print_json(result.to_dict())
    else:
        d = result.discrete
        _summary(f"ltlplan check {workspace}", [
            ("classification", result.classification),
            ("reason", result.reason),
            ("formula", d["formula"]),
            ("automaton", f"{d['automaton']['states']} states"),
            ("product", f"{d['product']['states']} states, {d['product']['edges']} edges"),
            ("time", f"{d['timings']['total']:.3f} s"),
        ])
    sys.exit(_exit_code(result.classification))


@main.command()
@click.argument("workspace", type=click.Path(dir_okay=False))
@with_spec
@click.option("--alpha", type=float, default=1.0, show_default=True,
              help="Weight of the suffix cost: cost = prefix + alpha * suffix.")
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Write the waypoints to this file.")
@click.option("--format", "fmt", type=_RegistryChoice(_plan_formats),
              help="Format of -o (default: from the suffix, see the README's table).")
@click.option("--laps", type=click.IntRange(min=1), default=1, show_default=True,
              help="Mission files: times the recurrent suffix is flown (DO_JUMP).")
@click.option("--end", type=click.Choice(["rtl", "land", "loiter"]), default="rtl",
              show_default=True, help="Mission files: how the mission ends.")
@click.option("--dot", "dot_file", type=click.Path(dir_okay=False),
              help="Write the product's reachable accepting part as Graphviz DOT (small grids).")
@click.option("--plot", "plot_file", type=click.Path(dir_okay=False),
              help="Draw the site and the plan to this PNG.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_guarded
def plan(workspace, spec_file, formula, alpha, output, fmt, laps, end, dot_file, plot_file,
         as_json):
    """The optimal plan: prefix and repeated suffix, as waypoints. Exit codes as check."""
    from ltlplan.export.formats import check_plan_file, plan_format, write_plan
    from ltlplan.planning import plan as run_plan
    from ltlplan.workspace import load_workspace

    ws = load_workspace(workspace)
    out_format = plan_format(output, fmt) if output else None
    for path in filter(None, (output, dot_file, plot_file)):
        folder = Path(path).parent
        if not folder.is_dir():
            raise InputError(f"{path}: the folder {folder} does not exist")
    if out_format:
        check_plan_file(ws, out_format)
    result = run_plan(ws, formula=formula, spec_file=spec_file, alpha=alpha)
    _warn(result.warnings)
    if plot_file:
        from ltlplan.plots import save_plan

        save_plan(result, plot_file)
    if dot_file:
        from ltlplan.export.dot import product_dot
        from ltlplan.export.files import write_atomic

        write_atomic(dot_file, product_dot(result.product_graph, result.lasso))
    if output and result.lasso is not None:
        _warn(write_plan(result, output, out_format, laps=laps, end=end))
    elif output:
        _stderr(f"note: no plan, so {output} was not written")
    if as_json:
        _print_json(result.to_dict())
    else:
        _summary(f"ltlplan plan {workspace}", [
            ("classification", result.classification),
            ("reason", result.reason),
            ("formula", result.formula),
            ("cost", (f"{_fmt_cost(result.cost)} (prefix {_fmt_cost(result.prefix_cost)}, "
                     f"suffix {_fmt_cost(result.suffix_cost)}, alpha {result.alpha:g})")),
            ("run", (f"{len(result.prefix)} prefix + {len(result.suffix)} suffix states, "
                    f"{len(result.waypoints)} waypoints")),
            ("automaton", f"{result.automaton['states']} states"),
            ("product", f"{result.product['states']} states, {result.product['edges']} edges"),
            ("time", f"{result.timings['total']:.3f} s"),
        ] + ([("written", output)] if output and result.lasso is not None else []))
    sys.exit(_exit_code(result.classification))


@main.command()
@click.argument("workspace", type=click.Path(dir_okay=False))
@with_spec
@click.option("-o", "--output", "out_dir", default="out", show_default=True,
              type=click.Path(file_okay=False), help="Folder for the CSV and plots.")
@click.option("--runs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Noisy rollouts, flown in lockstep; rollout k is seeded SEED + k.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--noise-scale", type=click.FloatRange(min=0), default=1.0, show_default=True,
              help="Multiplies the workspace's noise; 0 gives the deterministic run.")
@click.option("--qp", type=_RegistryChoice(_qp_backends), default="fast", show_default=True,
              help="QP backend, by name (see the README's table).")
@click.option("--laps", type=click.IntRange(min=1), default=1, show_default=True,
              help="Times a recurrent suffix is flown.")
@click.option("--no-plots", is_flag=True, help="Skip the PNG figures.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_guarded
def simulate(workspace, spec_file, formula, out_dir, runs, seed, noise_scale, qp, laps,
             no_plots, as_json):
    """Fly the plan in closed loop. Exit 0 success, 5 failed flight, 1/3 as check."""
    from ltlplan.export.simulation import write_outputs
    from ltlplan.plots import save_timeseries, save_trajectories
    from ltlplan.sim.simulate import simulate as run_simulate

    progress = None
    bar = None
    if runs > 1:
        from rich.progress import Progress

        bar = Progress(console=__import__("rich.console").console.Console(stderr=True),
                       transient=True)
        task = bar.add_task(f"{runs} rollouts", total=None)
        bar.start()

        def progress(step):
            bar.update(task, completed=step, description=f"{runs} rollouts, step {step}")
    try:
        result = run_simulate(workspace, formula=formula, spec_file=spec_file, runs=runs,
                              seed=seed, noise_scale=noise_scale, qp=qp, laps=laps,
                              progress=progress)
    finally:
        if bar is not None:
            bar.stop()
    _warn(result.warnings)
    figures = [] if no_plots else [("trajectory.png", lambda p: save_trajectories(result, p))]
    if figures and runs == 1:
        figures.append(("timeseries.png", lambda p: save_timeseries(result, p)))
    files = write_outputs(result, out_dir, figures)
    summary = {**result.summary(), **files}
    if as_json:
        _print_json(summary)
    else:
        rows = [("classification", result.classification)]
        keys = (["reached", "spec_satisfied", "spec_satisfied_safe", "min_clearance",
                 "min_physical_clearance", "time_to_goal", "steps", "stalls",
                 "relaxed_steps", "fallback_steps"] if runs == 1 else
                ["runs", "success_rate", "collision_rate", "safety_violation_rate",
                 "min_clearance", "time_to_goal", "stalls", "fallback_steps"])
        for key in keys:
            if key in summary:
                rows.append((key, _fmt_value(summary[key])))
        rows.append(("written", ", ".join([files["csv"], *files["plots"]])))
        _summary(f"ltlplan simulate {workspace}", rows)
    code = _exit_code(result.classification)
    if runs == 1 and code == 0 and not result.success:
        code = 5
    sys.exit(code)


@main.command()
@click.option("--formula", required=True, help="The LTL formula.")
@click.option("--format", "fmt", type=click.Choice(["hoa", "dot", "text"]), default="text",
              show_default=True)
@_guarded
def automaton(formula, fmt):
    """Print Spot's state-based Büchi automaton of a formula."""
    from ltlplan.interfaces import spot as spot_tool

    click.echo(spot_tool.automaton_text(spot_tool.parse_formula(formula, "--formula"), fmt))


if __name__ == "__main__":  # pragma: no cover
    main()

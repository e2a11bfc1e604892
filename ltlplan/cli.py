"""The command line: thin click commands over the library, exceptions mapped to exit codes.

Shell completion comes from click: ``eval "$(_LTLPLAN_COMPLETE=bash_source ltlplan)"`` (or
``zsh_source``, ``fish_source``).
"""

from __future__ import annotations

import re
import signal
import sys
import traceback
from contextlib import contextmanager
from functools import wraps
from typing import ClassVar

import click

from ltlplan.exceptions import InputError, LtlplanError

#: Suffixes matplotlib writes by name, for --plot.
PLOT_SUFFIXES = (".png", ".pdf", ".svg")
#: A grid from which planning shows its stages on a terminal.
PROGRESS_CELLS = 100_000
#: Exit code of a run stopped by Ctrl-C or SIGINT (128 + 2, as shells report it).
INTERRUPTED = 130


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


class _RegistryHelp(click.Option):
    """An option whose help lists a library registry, written only when ``--help`` shows it
    (the registry's module stays unloaded otherwise)."""

    def __init__(self, *args, help_from, **kwargs) -> None:
        self._help_from = help_from
        super().__init__(*args, **kwargs)

    def get_help_record(self, ctx):
        self.help = self._help_from()
        return super().get_help_record(ctx)


def _plan_formats_help() -> str:
    listed = "; ".join(f"{f.name} ({f.suffix}): {f.description}"
                       for f in _plan_formats().values())
    return f"Format of -o (default: the one its suffix names): {listed}."


def _drone_names():
    from ltlplan.vehicle_profiles import profile_names

    return profile_names()


drone_option = click.option(
    "--drone", type=_RegistryChoice(_drone_names),
    help="A drone profile (ltlplan/data/drones): its vehicle keys (speeds, battery, power) "
         "under the workspace's own, and for kmz files its WPML enums.")


def _load(workspace, drone):
    """The workspace, with the profile ``drone``'s vehicle keys under its own."""
    from ltlplan.vehicle_profiles import load_with_drone

    ws, notes = load_with_drone(workspace, drone)
    _warn(notes)
    return ws


def _drone_info(ws, drone):
    """The kmz format's aircraft: the profile's WPML enums (None: the default drone)."""
    if drone is None:
        return None
    from ltlplan.export.wpml import DroneInfo
    from ltlplan.vehicle_profiles import profile_wpml

    return DroneInfo.from_profile(profile_wpml(drone), ws.vehicle.v_max)


def _qp_backends():
    from ltlplan.control.qp import backend_names

    return backend_names()


class _Size(click.ParamType):
    """A memory size: ``8G``, ``512MiB``, ``2.5GB`` or a number of bytes."""

    name = "SIZE"
    _UNITS: ClassVar[dict[str, int]] = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}

    def convert(self, value, param, ctx):
        if isinstance(value, int):
            return value
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([kmgt]?)(i?b)?\s*", str(value), re.IGNORECASE)
        if not m or float(m.group(1)) <= 0:
            self.fail(f"{value!r} is not a size such as 8G or 512M", param, ctx)
        return int(float(m.group(1)) * self._UNITS[m.group(2).lower()])


def _exit_code(classification: str) -> int:
    from ltlplan.planning import CLASSES

    return CLASSES[classification]


def _stderr(text: str) -> None:
    click.echo(text, err=True)


def _flag(name: str) -> bool:
    return bool(click.get_current_context().find_root().meta.get(f"ltlplan.{name}"))


def _set_flag(ctx: click.Context, param: click.Parameter, value: bool) -> None:
    if value:
        ctx.find_root().meta[f"ltlplan.{param.name}"] = True


_global_flags = [
    click.option("--debug", is_flag=True, expose_value=False, callback=_set_flag,
                 is_eager=True, help="Show the traceback of an internal error."),
    click.option("--quiet", "-q", is_flag=True, expose_value=False, callback=_set_flag,
                 is_eager=True, help="No progress display (warnings are still shown)."),
]


def _with(options):
    def apply(command):
        for option in reversed(options):
            command = option(command)
        return command
    return apply


def _guarded(command):
    """Run a command, turning ltlplan's exceptions into messages and exit codes."""

    @wraps(command)
    def run(*args, **kwargs):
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
            debug = _flag("debug")
            if debug:
                traceback.print_exc()
            _stderr(f"internal error: {type(err).__name__}: {err}; please report it with the "
                    "workspace and command"
                    + ("" if debug else " (run with --debug for the traceback)"))
            sys.exit(4)

    return run


def _print_json(data) -> None:
    from ltlplan.export.files import dumps

    click.echo(dumps(data))


def _warn(warnings) -> None:
    for w in warnings:
        _stderr(f"warning: {w}")


def _summary(title: str, rows: list[tuple[str, str]]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, show_header=False, title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    for key, value in rows:
        table.add_row(key, value)
    Console().print(table)


def _soft_table(soft) -> None:
    """The soft tasks (issue 12): kept or given up, and why."""
    if not soft:
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="soft tasks", title_justify="left")
    for column in ("name", "weight", "kept", "reason"):
        table.add_column(column)
    for t in soft:
        table.add_row(t["name"], f"{t['weight']:g}", "yes" if t["kept"] else "no",
                      t["reason"] or "")
    Console().print(table)


def _fmt_value(value) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k} {_fmt_value(v)}" for k, v in value.items())
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _fmt_cost(value) -> str:
    return "-" if value is None else f"{value:.4g}"


def _show_progress() -> bool:
    return sys.stderr.isatty() and not _flag("quiet")


@contextmanager
def _stages(ws, label: str):
    """Yield a ``progress(stage)`` callback that shows planning's stages on a terminal for
    grids above :data:`PROGRESS_CELLS` cells (nothing otherwise)."""
    nx, ny = ws.shape
    if nx * ny < PROGRESS_CELLS or not _show_progress():
        yield None
        return
    from rich.console import Console

    with Console(stderr=True).status(f"{label}: loading") as status:
        yield lambda stage: status.update(f"{label} {nx} x {ny} cells: {stage}")


def _needs_output(ctx: click.Context, output, names: tuple[str, ...]) -> None:
    """A usage error when an option that only shapes ``-o`` is given without it."""
    from click.core import ParameterSource

    if output:
        return
    for name in names:
        if ctx.get_parameter_source(name) is ParameterSource.COMMANDLINE:
            flag = next(p.opts[0] for p in ctx.command.params if p.name == name)
            raise click.UsageError(f"{flag} needs -o/--output (it shapes the file written)",
                                   ctx)


spec_options = [
    click.option("--spec", "spec_file", type=click.Path(dir_okay=False),
                 help="A specs/*.ltl file with one formula (# comments; UTF-8, or UTF-16 "
                      "with a byte-order mark)."),
    click.option("--formula", help="The LTL formula, e.g. 'G !obs & F goal'."),
    click.option("--soft", nargs=2, type=(click.FloatRange(min=0, min_open=True), str),
                 multiple=True, metavar="WEIGHT FORMULA",
                 help="A soft task (repeatable): kept when the site allows, named soft1, "
                      "soft2, ... in order."),
]
#: Suffixes of --map: one HTML page.
MAP_SUFFIXES = (".html", ".htm")
map_option = click.option(
    "--map", "map_file", type=click.Path(dir_okay=False),
    help="Write an interactive map (one self-contained .html page, Leaflet inside; "
         "OpenStreetMap tiles when the site has an origin).")
noise_option = click.option(
    "--noise-scale", type=click.FloatRange(min=0), default=1.0, show_default=True,
    help="Multiplies the workspace's noise (and so rho and the planner's inflation); "
         "0 gives the deterministic run.")
memory_option = click.option(
    "--max-memory", type=_Size(), default=None,
    help="Memory planning may use, e.g. 8G (default: what is available now).")


class _Group(click.Group):
    """A group whose usage errors print one line naming the option first, then the usage."""

    def main(self, *args, **kwargs):
        kwargs["standalone_mode"] = False
        _heed_interrupts()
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
        except click.exceptions.Abort as err:
            if isinstance(err.__cause__, KeyboardInterrupt):
                _stderr("interrupted")
                sys.exit(INTERRUPTED)
            _stderr("aborted")
            sys.exit(1)


def _heed_interrupts() -> None:
    """Make SIGINT raise KeyboardInterrupt even when ltlplan was started with it ignored (a
    shell starts a script's background jobs so): ``kill -INT`` must stop a run, not be
    dropped while the outputs are still written."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]},
             epilog="Example: ltlplan check workspaces/paper_fig1.yaml")
@_with(_global_flags)
@click.version_option(package_name="ltlplan")
def main() -> None:
    """Plan and fly LTL missions for aerial robots on a YAML workspace."""


@main.command(epilog="Example: ltlplan check workspaces/blocked_span.yaml --json")
@click.argument("workspace", type=click.Path(dir_okay=False))
@_with(spec_options)
@noise_option
@memory_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_with(_global_flags)
@_guarded
def check(workspace, spec_file, formula, soft, noise_scale, max_memory, as_json):
    """Can the mission be done on this site? Exit 0 feasible, 1 infeasible, 3 possibly."""
    from ltlplan.planning import check as run_check
    from ltlplan.workspace import load_workspace

    ws = load_workspace(workspace)
    if ws.vehicles:  # issue 24: can the team do every task?
        _check_team(ws, workspace, formula or spec_file or soft, noise_scale, max_memory,
                    as_json)
    with _stages(ws, "checking") as progress:
        result = run_check(ws, formula=formula, spec_file=spec_file, max_memory=max_memory,
                           progress=progress, noise_scale=noise_scale, soft=soft)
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
        _soft_table(result.soft)
    sys.exit(_exit_code(result.classification))


def _check_team(ws, workspace, replaced, noise_scale, max_memory, as_json) -> None:
    """``check`` on a team site (issue 24): which vehicle can do which task; exit 1 naming
    a task no vehicle can do."""
    from ltlplan.planning.team import check_team

    if replaced:
        raise InputError(f"{ws.path}: spec.tasks: a team's missions are its tasks; "
                         "--formula, --spec and --soft do not apply")
    with _stages(ws, "checking the team") as progress:
        found = check_team(ws, progress=progress, noise_scale=noise_scale,
                           max_memory=max_memory)
    if as_json:
        _print_json({"schema": "ltlplan.team-check/1", **found})
    else:
        _summary(f"ltlplan check {workspace}", [
            ("classification", found["classification"]), ("reason", found["reason"]),
            *[(v["name"], f"{v['classification']}: {', '.join(v['tasks']) or 'no task'}")
              for v in found["vehicles"]]])
    sys.exit(_exit_code(found["classification"]))


def _check_plan_outputs(ws, output, fmt, dot_file, plot_file, map_file=None):
    """Check every output location of ``plan`` before planning; return -o's format."""
    from ltlplan.export.files import check_distinct, check_output
    from ltlplan.export.formats import check_plan_file, plan_format

    check_distinct({"-o": output, "--dot": dot_file, "--plot": plot_file, "--map": map_file})
    if map_file:
        check_output(map_file, MAP_SUFFIXES)
    out_format = None
    if output:
        out_format = plan_format(output, fmt)
        check_output(output)
        check_plan_file(ws, out_format)
    if dot_file:
        check_output(dot_file)
    if plot_file:
        check_output(plot_file, PLOT_SUFFIXES)
    return out_format


def _plan_ending(result, out_format, end, laps, as_json):
    """The mission's ending, when a mission file or the JSON shows it (else None)."""
    from ltlplan.export.formats import FORMATS

    mission = out_format is not None and FORMATS[out_format].needs_origin
    if result.lasso is None or not (mission or as_json):
        return None
    from ltlplan.planning.ending import plan_ending

    return plan_ending(result, end, result.workspace.start[:2], laps)


def profile_file(plot_file) -> str:
    """The file a 3-D plan's profile (side view) goes to beside ``--plot FILE``:
    ``FILE``'s stem with ``.profile`` before its suffix.

    >>> profile_file("out/plan.png")
    'out/plan.profile.png'
    """
    from pathlib import Path

    path = Path(plot_file)
    return str(path.with_name(f"{path.stem}.profile{path.suffix}"))


def _save_profile(result, output) -> None:
    """Save alt-core's profile figure of a 3-D plan (its path from the start's height)."""
    from ltlplan.paths.waypoints import has_z
    from ltlplan.plots_profile import save_profile

    points = result.path3d.vertices() if has_z(result.waypoints) else None
    save_profile(result.workspace, output, points)


def _write_plan_outputs(result, output, out_format, laps, end, dot_file, plot_file,
                        allow_margin=False, ending=None, map_file=None, drone=None):
    """Write -o, --dot, --plot and --map together: all are complete before any is renamed."""
    from ltlplan.export.files import Staging

    with Staging() as stage:
        if map_file:
            from ltlplan.maps import map_page

            stage.text(map_file, map_page(result.workspace, plan=result))
        if dot_file:
            from ltlplan.export.dot import product_dot

            stage.text(dot_file, product_dot(result.csr_product(), result.lasso))
        if plot_file:
            from ltlplan.plots import save_plan

            if result.sortie_plan:  # issue 21: sorties coloured, photos, battery panel
                from ltlplan.plots_energy import save_sorties as save_plan
            save_plan(result, stage.path(plot_file))
            if result.workspace.is_3d:  # issue 23: the side view beside the plan view
                _save_profile(result, stage.path(profile_file(plot_file)))
        warnings = []
        if output and result.lasso is not None:
            from ltlplan.export.formats import write_plan

            warnings = write_plan(result, output, out_format, laps=laps, end=end, stage=stage,
                                  allow_margin=allow_margin, ending=ending, drone=drone)
        stage.commit()
    _warn(warnings)
    if output and result.lasso is None:
        _stderr(f"note: no plan, so {output} was not written")


def _write_sortie_outputs(result, output, out_format, autopilot, dot_file, plot_file,
                          map_file=None, drone=None):
    """Write an inspection's files: ``.plan``, ``.waypoints`` and ``.kmz`` one per sortie
    (the stale ones of an older plan removed once the new ones are in place), the others as
    one; return the files written."""
    from ltlplan.export.sortie_missions import write_sortie_missions

    if not output or out_format not in ("qgc", "wpl", "kmz", "csv", "json", "geojson", "kml"):
        _write_plan_outputs(result, output, out_format, 1, "land", dot_file, plot_file,
                            map_file=map_file, drone=drone)
        return [output] if output and result.lasso is not None else []
    _write_plan_outputs(result, None, out_format, 1, "land", dot_file, plot_file,
                        map_file=map_file)
    from ltlplan.export.files import Staging

    if out_format in ("csv", "json", "geojson", "kml"):  # one file, a sortie field on each
        from ltlplan.export.sortie_missions import sortie_map_text, sortie_waypoints_text

        text = (sortie_waypoints_text if out_format in ("csv", "json") else sortie_map_text)(
            result, out_format)
        with Staging() as stage:
            stage.text(output, text)
            stage.commit()
        return [output]
    with Staging() as stage:
        paths, stale = write_sortie_missions(result, output, out_format, stage, autopilot,
                                             drone)
        stage.commit()
    for old in stale:
        old.unlink(missing_ok=True)
    _stderr(f"wrote {len(paths)} sortie file{'s' * (len(paths) != 1)}: "
            + ", ".join(str(p) for p in paths))
    return paths


def _refuse_unverified(result, output, allow: bool) -> None:
    """Exit 1, writing nothing, when -o would carry a path that does not verify."""
    check = result.verification
    if not output or check is None or check.ok:
        return
    if allow:
        _stderr(f"warning: writing {output} although its path does not verify "
                "(--allow-unverified)")
        return
    _stderr(f"error: {output} not written: the path does not verify: {check.message()}; "
            "--allow-unverified writes it anyway")
    sys.exit(1)


@main.command(epilog="Example: ltlplan plan workspaces/powerline.yaml -o mission.plan --laps 2")
@click.argument("workspace", type=click.Path(dir_okay=False))
@_with(spec_options)
@click.option("--alpha", type=float, default=1.0, show_default=True,
              help="Weight of the suffix cost: cost = prefix + alpha * suffix.")
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Write the waypoints or the mission to this file.")
@click.option("--format", "fmt", type=_RegistryChoice(_plan_formats), cls=_RegistryHelp,
              help_from=_plan_formats_help)
@click.option("--laps", type=click.IntRange(min=1), default=1, show_default=True,
              help="Times the recurrent suffix is flown (mission files: DO_JUMP). The risk "
                   "is spread over the whole flight, so more laps raise rho and may change "
                   "the plan; simulate --laps gives the same rho.")
@click.option("--end", type=click.Choice(["auto", "rtl", "land", "loiter"]), default="auto",
              show_default=True,
              help="Mission files: how the mission ends. auto: rtl when the way home keeps "
                   "the formula, else land where it allows; an explicit ending that breaks "
                   "it is refused (exit 2).")
@click.option("--dot", "dot_file", type=click.Path(dir_okay=False),
              help="Write the product's reachable accepting part as Graphviz DOT (small grids).")
@click.option("--plot", "plot_file", type=click.Path(dir_okay=False),
              help="Draw the site and the plan to this file (.png, .pdf or .svg).")
@map_option
@click.option("--allow-unverified", is_flag=True,
              help="Write -o even when the path does not verify (labels: center only).")
@click.option("--allow-margin", is_flag=True,
              help="Write a qgc/wpl/kmz mission for a possibly feasible plan, whose path enters "
                   "safety margins (else exit 3, nothing written).")
@click.option("--objective", type=click.Choice(["length", "time", "energy"]),
              help="What the plan minimises (default: the workspace's objective, else length "
                   "without actions or battery, time with them).")
@click.option("--autopilot", type=click.Choice(["px4", "ardupilot"]), default="px4",
              show_default=True, help="Mission files of an inspection: the gimbal command "
              "(DO_GIMBAL_MANAGER_PITCHYAW or DO_MOUNT_CONTROL) and firmwareType.")
@noise_option
@memory_option
@drone_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_with(_global_flags)
@click.pass_context
@_guarded
def plan(ctx, workspace, spec_file, formula, soft, alpha, output, fmt, laps, end, dot_file,
         plot_file, map_file, allow_unverified, allow_margin, objective, autopilot, noise_scale,
         max_memory, drone, as_json):
    """The optimal plan: prefix and repeated suffix, as waypoints. Exit codes as check."""
    from ltlplan.planning import plan as run_plan

    _needs_output(ctx, output, ("fmt", "end"))
    ws = _load(workspace, drone)
    out_format = _check_plan_outputs(ws, output, fmt, dot_file, plot_file, map_file)
    if ws.vehicles:  # issue 24: a team, one plan per vehicle
        _plan_team(ws, workspace, output, out_format, plot_file, as_json, formula or spec_file
                   or soft, {"alpha": alpha, "noise_scale": noise_scale, "objective": objective,
                             "max_memory": max_memory},
                   {"autopilot": autopilot, "drone": _drone_info(ws, drone), "end": end})
    with _stages(ws, "planning") as progress:
        result = run_plan(ws, formula=formula, spec_file=spec_file, alpha=alpha,
                          max_memory=max_memory, progress=progress, noise_scale=noise_scale,
                          soft=soft, objective=objective, laps=laps)
    _warn(result.warnings)
    _refuse_unverified(result, output, allow_unverified)
    written = [output] if output and result.lasso is not None else []
    if result.sortie_plan:  # issue 21: one mission file per sortie, its own ending
        ending = None
        written = _write_sortie_outputs(result, output, out_format, autopilot, dot_file,
                                        plot_file, map_file, _drone_info(ws, drone))
    else:
        ending = _plan_ending(result, out_format, end, laps, as_json)
        _write_plan_outputs(result, output, out_format, laps, end, dot_file, plot_file,
                            allow_margin, ending, map_file, _drone_info(ws, drone))
    if as_json:
        said = () if ending is None else ending.warnings  # what the ending chose, and why
        data = result.to_dict()
        _print_json({**data, "makespan": data["time_s"], "warnings": [*result.warnings, *said],
                     "ending": None if ending is None else ending.to_dict()})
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
        ] + ([("margin length", f"{result.margin_length:.4g} m")] if result.relaxed else [])
          + ([("written", ", ".join(map(str, written)))] if written else []))
        _soft_table(result.soft)
    sys.exit(_exit_code(result.classification))


def _plan_team(ws, workspace, output, out_format, plot_file, as_json, replaced, options,
               writing) -> None:
    """``plan`` on a team site (issue 24): allocate, plan, separate; write every vehicle's
    files and the figure together, or none; exit as the plans' classes say."""
    from ltlplan.export.files import Staging
    from ltlplan.export.team import team_dict, write_team_missions
    from ltlplan.planning.team import plan_team

    if replaced:
        raise InputError(f"{ws.path}: spec.tasks: a team's missions are its tasks; "
                         "--formula, --spec and --soft do not apply")
    with _stages(ws, "planning the team") as progress:
        team = plan_team(ws, progress=progress, **options)
    for m in team.members:
        _refuse_unverified(m.result, output, False)
    files, stale, warnings = {}, [], [w for m in team.members for w in m.result.warnings]
    with Staging() as stage:
        if output:
            files, stale, said = write_team_missions(team, output, out_format, stage,
                                                     **writing)
            warnings += said
        if plot_file:
            from ltlplan.plots_team import team_figure

            team_figure(team).savefig(stage.path(plot_file), dpi=120, bbox_inches="tight")
        stage.commit()
    for old in stale:
        old.unlink(missing_ok=True)
    _warn(warnings)
    given_up = any(m.result.given_up_weight > 0 for m in team.members)
    if as_json:
        _print_json({**team_dict(team, files), "classification": "partial" if given_up
                     else "feasible", "warnings": warnings})
    else:
        closest = team.min_separation
        _summary(f"ltlplan plan {workspace}", [
            *[(m.name, (f"{', '.join(m.tasks) or 'no task'}: {m.time_s:.1f} s, delay "
               f"{m.delay:.1f} s")) for m in team.members],
            ("makespan", (f"{team.makespan:.1f} s (lower bound {team.lower_bound:.1f} s, "
                         f"{team.method})")),
            ("closest pair", "-" if closest is None else
             f"{closest['distance']:.2f} m at {closest['t']:.1f} s ({', '.join(closest['pair'])})"),
        ] + ([("written", ", ".join(f for fs in files.values() for f in fs))] if files else []))
    sys.exit(_exit_code("partial" if given_up else "feasible"))


def _kernels_cached() -> bool:
    """True when numba's cache, wherever numba keeps it (the package's ``__pycache__``, or
    the user cache folder for a read-only install), holds the closed loop's kernels for
    their current sources (else importing them compiles, ~30 s, once)."""
    from pathlib import Path

    from ltlplan.geometry.jitcache import is_cached

    package = Path(__file__).parent
    return all(is_cached(package / module)
               for module in ("control/law.py", "control/qp_fast.py", "sim/rollout.py"))


@contextmanager
def _rollout_progress(runs: int):
    """Yield a ``progress(step)`` callback drawing a rich bar for Monte Carlo runs."""
    if runs == 1 or not _show_progress():
        yield None
        return
    from rich.console import Console
    from rich.progress import Progress

    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(f"{runs} rollouts", total=None)
        yield lambda step: bar.update(task, completed=step,
                                      description=f"{runs} rollouts, step {step}")


def _fmt_replans(replans: list[dict]) -> str:
    """One run's replans: how many, and when and why each happened."""
    said = "; ".join(f"t {r['t']:.2f} s {r['reason']}" for r in replans)
    return f"{len(replans)}" + (f" ({said})" if said else "")


def _simulate_rows(summary: dict, files: dict, runs: int, classification: str):
    keys = (["reached", "spec_satisfied", "spec_satisfied_safe", "min_clearance",
             "min_physical_clearance", "time_to_goal", "steps", "stalls",
             "relaxed_steps", "fallback_steps", "replans", "final_classification"]
            if runs == 1 else
            ["runs", "success_rate", "collision_rate", "safety_violation_rate",
             "min_clearance", "time_to_goal", "stalls", "fallback_steps", "replans",
             "final_classification"])
    rows = [("classification", classification)]
    if runs == 1:
        from ltlplan.sim.outcomes import describe

        rows.append(("outcome", describe(summary["outcome"], summary["outcome_detail"])))
    else:
        rows.append(("outcomes", _fmt_value({k: n for k, n in summary["outcomes"].items() if n})))
    rows += [(key, _fmt_replans(summary[key]) if key == "replans" and runs == 1
              else _fmt_value(summary[key])) for key in keys if key in summary]
    rows.append(("written", ", ".join(files["written"])))
    if files["removed"]:
        rows.append(("removed", ", ".join(files["removed"]) + " (left by an earlier run)"))
    return rows


def _fraction(ctx: click.Context, param: click.Parameter, value: float) -> float:
    if not 0.0 <= value <= 1.0:  # NaN fails this too
        raise click.BadParameter(f"must be a fraction in [0, 1], got {value:g}", ctx, param)
    return value


def _simulate_exit(result, min_success: float) -> int:
    """The exit code of ``simulate``: 1 for an infeasible plan or when every run was
    abandoned, 5 when the share of successful runs is below ``min_success``, else the
    classification's code."""
    code = _exit_code(result.classification)
    runs = len(result.metrics)
    outcomes = result.outcomes
    if code == 1 or outcomes["abandoned"] == runs:
        return 1
    # counted, not divided: 19 of 20 meets 0.95 whatever the float rounding
    if outcomes["success"] < min_success * runs - 1e-9:
        return 5
    return code


@main.command(epilog="Example: ltlplan simulate workspaces/paper_fig1.yaml --runs 100 -o out")
@click.argument("workspace", type=click.Path(dir_okay=False))
@_with(spec_options)
@click.option("-o", "--output", "out_dir", default="out", show_default=True,
              type=click.Path(file_okay=False), help="Folder for the CSV and plots.")
@click.option("--runs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Noisy rollouts, flown in lockstep; rollout k is seeded SEED + k.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Seed of the noise (rollout k: SEED + k); the same seed flies the same runs.")
@noise_option
@click.option("--qp", type=_RegistryChoice(_qp_backends), default="fast", show_default=True,
              help="QP backend, by name: fast (compiled, exact), cvxpy (Clarabel), osqp; "
                   "the registry in ltlplan.control.qp lists them.")
@click.option("--laps", type=click.IntRange(min=1), default=1, show_default=True,
              help="Times a recurrent suffix is flown. The risk is spread over the whole "
                   "flight, so more laps raise rho and may change the plan, as plan --laps.")
@click.option("--no-plots", is_flag=True, help="Skip the PNG figures.")
@map_option
@click.option("--min-success", type=float, default=0.95, show_default=True,
              callback=_fraction, help="Share of successful runs below which simulate "
              "exits 5 (one run: that run); a fraction in [0, 1].")
@memory_option
@drone_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_with(_global_flags)
@_guarded
def simulate(workspace, spec_file, formula, soft, out_dir, runs, seed, noise_scale, qp, laps,
             no_plots, map_file, min_success, max_memory, drone, as_json):
    """Fly the plan in closed loop. Exit 5 when fewer runs than --min-success succeed,
    1 infeasible or every run abandoned, else as check (0 feasible, 3 possibly)."""
    from ltlplan.export.simulation import check_outputs, figure_names, output_names
    ws = _load(workspace, drone)
    if getattr(ws, "vehicles", ()):  # issue 24: the team flown in one closed loop
        if formula or spec_file or soft:
            raise InputError(f"{workspace}: vehicles: a team's missions come from spec: "
                             "{hard, tasks}; drop --formula, --spec and --soft")
        if map_file:
            raise InputError(f"--map: a team's flight has no map yet; drop --map "
                             f"({workspace} has vehicles)")
        sys.exit(_simulate_team(ws, workspace, out_dir, runs, seed, noise_scale, qp, laps,
                                no_plots, min_success, max_memory, as_json))
    if ws.battery is not None:  # issue 21: the sorties flown, the battery drained
        sys.exit(_simulate_sorties(ws, formula, spec_file, soft, out_dir, runs, seed,
                                   noise_scale, qp, min_success, max_memory, as_json,
                                   no_plots))
    figures = figure_names(runs, plots=not no_plots, three=getattr(ws, "is_3d", False))
    check_outputs(out_dir, output_names(runs, figures,
                                        ws.origin is not None and ws.altitude is not None))
    if map_file:
        from ltlplan.export.files import check_output

        check_output(map_file, MAP_SUFFIXES)
    if _show_progress() and not _kernels_cached():
        _stderr("compiling the controller, once, about 30 s")
    from ltlplan.export.simulation import write_outputs
    from ltlplan.plots import save_flight_profile, save_timeseries, save_trajectories
    from ltlplan.sim.simulate import simulate as run_simulate

    with _rollout_progress(runs) as progress:
        result = run_simulate(ws, formula=formula, spec_file=spec_file, runs=runs,
                              seed=seed, noise_scale=noise_scale, qp=qp, laps=laps,
                              progress=progress, max_memory=max_memory, soft=soft)
    _warn(result.warnings)
    draw = {"trajectory.png": lambda p: save_trajectories(result, p),
            "timeseries.png": lambda p: save_timeseries(result, p),
            "profile.png": lambda p: save_flight_profile(result, p)}
    files = write_outputs(result, out_dir, [(name, draw[name]) for name in figures])
    if map_file:
        from ltlplan.maps import save_map

        files["map"] = str(save_map(map_file, result.workspace, sim=result))
    summary = {**result.summary(), **files}
    if as_json:
        _print_json(summary)
    else:
        _summary(f"ltlplan simulate {workspace}",
                 _simulate_rows(summary, files, runs, result.classification))
    sys.exit(_simulate_exit(result, min_success))


def _simulate_team(ws, workspace, out_dir, runs, seed, noise_scale, qp, laps, no_plots,
                   min_success, max_memory, as_json) -> int:
    """Plan the team (:func:`ltlplan.planning.team.plan_team`), fly it in one closed loop
    (:func:`ltlplan.sim.team.simulate_team`), write runs.csv, a trajectory CSV per vehicle
    and the figure; return the exit code (5 when fewer runs than --min-success succeed)."""
    from ltlplan.export.team_simulation import check_team_outputs, write_team_outputs
    from ltlplan.planning.team import plan_team
    from ltlplan.plots import save_team_trajectories
    from ltlplan.sim.team import simulate_team

    check_team_outputs(out_dir, [v.name for v in ws.vehicles], plots=not no_plots)
    team = plan_team(ws, noise_scale=noise_scale, max_memory=max_memory, laps=laps)
    if _show_progress() and not _kernels_cached():
        _stderr("compiling the controller, once, about 30 s")
    with _rollout_progress(runs) as progress:
        sim = simulate_team(team, runs=runs, seed=seed, noise_scale=noise_scale, qp=qp,
                            laps=laps, progress=progress)
    _warn(sim.warnings)
    figures = [] if no_plots else [
        ("trajectory.png", lambda p: save_team_trajectories(sim, ws, p))]
    files = write_team_outputs(sim, out_dir, figures)
    summary = {**sim.summary(), "makespan": team.makespan, **files}
    if as_json:
        _print_json(summary)
    else:
        close = summary["min_separation"]
        rows = [("runs", str(runs)), ("team outcomes", _fmt_value(
            {k: n for k, n in summary["outcomes"].items() if n})),
            ("success rate", _fmt_value(summary["success_rate"])),
            ("separation", _fmt_value(summary["separation"])),
            ("closest pair", "-" if close is None else
             f"{close['distance']:.3g} m at t {close['t']:.3g} s "
             f"({' and '.join(close['pair'])}, run {close['run']})"),
            ("makespan", f"{team.makespan:.4g} s")]
        rows += [(f"vehicle {v['name']}", f"delay {v['delay']:.3g} s; " + _fmt_value(
            {k: n for k, n in v["outcomes"].items() if n})
            + f"; min clearance {v['min_clearance']:.3g} m") for v in summary["vehicles"]]
        rows.append(("written", ", ".join(files["written"])))
        _summary(f"ltlplan simulate {workspace}", rows)
    return 5 if summary["outcomes"]["success"] < min_success * runs - 1e-9 else 0


def _simulate_sorties(ws, formula, spec_file, soft, out_dir, runs, seed, noise_scale, qp,
                      min_success, max_memory, as_json, no_plots) -> int:
    """Plan an inspection with a battery, fly its sorties (:mod:`ltlplan.sim.sorties`),
    write ``runs.csv`` (a row per run and sortie: energy used and left) and the figure;
    return the exit code (1 infeasible, 5 below --min-success)."""
    import csv
    import io

    from ltlplan.export.files import Staging, check_output_folder, dumps
    from ltlplan.planning import plan as run_plan
    from ltlplan.sim.sorties import simulate_sorties

    folder = check_output_folder(out_dir)
    result = run_plan(ws, formula=formula, spec_file=spec_file, max_memory=max_memory,
                      noise_scale=noise_scale, soft=soft)
    _warn(result.warnings)
    summary = {"schema": "ltlplan.simulate_sorties/1", "classification": result.classification,
               "reason": result.reason, "plan": {k: result.to_dict()[k] for k in
                                                 ("objective", "time_s", "energy_wh")}}
    if result.lasso is None:
        _print_json(summary) if as_json else _stderr(f"infeasible: {result.reason}")
        return 1
    flown = simulate_sorties(ws, result, runs, seed, noise_scale, qp)
    folder.mkdir(parents=True, exist_ok=True)
    rows = flown.rows()
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    with Staging() as stage:
        stage.text(folder / "runs.csv", text.getvalue())
        if not no_plots:
            from ltlplan.plots_energy import save_sorties

            save_sorties(result, stage.path(folder / "sorties.png"), flown)
        stage.commit()
    summary.update(flown.to_dict())
    if as_json:
        _print_json(summary)
    else:
        _stderr(dumps(summary))
    return 5 if flown.success_rate < min_success else 0


class _Origin(click.ParamType):
    """``LAT,LON`` or ``LAT,LON,ALT`` (degrees, metres above sea level)."""

    name = "LAT,LON[,ALT]"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        try:
            parts = tuple(float(v) for v in str(value).split(","))
        except ValueError:
            parts = ()
        if len(parts) not in (2, 3):
            self.fail(f"{value!r} is not LAT,LON or LAT,LON,ALT", param, ctx)
        return parts


@main.command("import", epilog="Example: ltlplan import site.osm -o site.yaml "
              "--origin 47.3977,8.5456,488")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="The workspace YAML to write.")
@click.option("--origin", type=_Origin(), help="Origin of the local frame (default: the "
              "features' centre; ALT defaults to 0 with a warning).")
@click.option("--altitude", type=click.FloatRange(min=0, min_open=True),
              help="Flight altitude above home for mission files (default 30 m).")
@click.option("--resolution", type=click.FloatRange(min=0, min_open=True),
              help="Grid resolution (default: a third of the corridor width).")
@click.option("--clearances", type=click.Path(dir_okay=False),
              help="A minimum approach distance table replacing the shipped one (same YAML "
                   "form as ltlplan/gis/clearances.yaml).")
@click.option("--standoff", type=click.FloatRange(min=0, min_open=True),
              help="Inspection stand-off from the line (default: the drone stand-off of "
                   "the line's voltage beyond the towers, clear of their safety radii).")
@click.option("--width", type=click.FloatRange(min=0, min_open=True),
              help="Inspection corridor width (default 3 m).")
@map_option
@drone_option
@click.option("--station", "stations", type=_Origin(), multiple=True,
              help="A landing site for battery swaps, LAT,LON (repeatable; the start is "
                   "always one).")
@click.option("--3d", "three_d", is_flag=True, help="A 3-D site: tower tops (OSM height, "
              "else by voltage), attachment heights, sags and a flight band (README: "
              "Altitude).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_with(_global_flags)
@_guarded
def import_(files, output, origin, altitude, resolution, clearances, standoff, width,
            map_file, drone, stations, as_json, three_d=False):
    """Make a workspace from OpenStreetMap (.osm, Overpass JSON), GeoJSON or KML files."""
    from ltlplan.export.files import check_output
    from ltlplan.gis import import_site, write_site

    check_output(output)
    if map_file:
        from ltlplan.export.files import check_distinct

        check_distinct({"-o": output, "--map": map_file})
        check_output(map_file, MAP_SUFFIXES)
    heights = None
    if three_d:
        from ltlplan.gis.heights import Heights

        heights = Heights()
    result = import_site(files, origin=origin, altitude=altitude, resolution=resolution,
                         clearances=clearances, standoff=standoff, width=width, drone=drone,
                         stations=stations, heights=heights)
    write_site(result, output)
    if map_file:
        from ltlplan.maps import save_map
        from ltlplan.workspace import load_workspace

        save_map(map_file, load_workspace(output))
    _warn(result.warnings)
    if as_json:
        _print_json({**result.to_dict(), "written": output})
    else:
        _stderr(f"{result.summary()}; wrote {output}")


def _needs_simulate(ctx: click.Context, names: tuple[str, ...]) -> None:
    """A usage error when an option of the Monte Carlo is given without --simulate."""
    from click.core import ParameterSource

    for name in names:
        if ctx.get_parameter_source(name) is ParameterSource.COMMANDLINE:
            flag = next(p.opts[0] for p in ctx.command.params if p.name == name)
            raise click.UsageError(f"{flag} needs --simulate (it shapes the flights)", ctx)


@contextmanager
def _campaign_progress():
    """Yield an ``on_task`` callback drawing a rich bar of a campaign's tasks."""
    if not _show_progress():
        yield None
        return
    from rich.console import Console
    from rich.progress import Progress

    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("campaign", total=None)
        yield lambda client, done, total, site: bar.update(
            task, completed=done, total=total, description=f"campaign: {site}")


@main.command(epilog="Example: ltlplan campaign workspaces/*.yaml -o out --simulate --runs 1000")
@click.argument("sources", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Folder of the sites' results and the report.")
@_with(spec_options)
@click.option("--alpha", type=float, default=1.0, show_default=True,
              help="Weight of the suffix cost, as on plan.")
@click.option("--format", "formats", multiple=True, type=_RegistryChoice(_plan_formats),
              help="A mission file to write per site, DIR/<site>/mission.<suffix> "
                   "(repeatable; the formats of plan --format).")
@click.option("--laps", type=click.IntRange(min=1), default=1, show_default=True,
              help="Times the recurrent suffix is flown, as on plan and simulate.")
@click.option("--end", type=click.Choice(["auto", "rtl", "land", "loiter"]), default="auto",
              show_default=True, help="Mission files: how the mission ends, as on plan.")
@click.option("--objective", type=click.Choice(["length", "time", "energy"]),
              help="What each plan minimises, as on plan.")
@click.option("--autopilot", type=click.Choice(["px4", "ardupilot"]), default="px4",
              show_default=True, help="An inspection's mission files, as on plan.")
@drone_option
@click.option("--allow-margin", is_flag=True, help="As on plan.")
@click.option("--allow-unverified", is_flag=True, help="As on plan.")
@click.option("--simulate", "fly", is_flag=True, help="Fly each site's plan --runs times.")
@click.option("--runs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Monte Carlo runs per site; run k is seeded SEED + k, as on simulate.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Seed of each site's noise, as on simulate.")
@click.option("--qp", type=_RegistryChoice(_qp_backends), default="fast", show_default=True,
              help="QP backend, as on simulate.")
@click.option("--min-success", type=float, default=0.95, show_default=True,
              callback=_fraction, help="A site's exit code is 5 below this share of "
              "successful runs, as on simulate.")
@click.option("--scheduler", default="local", show_default=True,
              help="local: a dask LocalCluster on this machine; or a dask scheduler's "
                   "address (tcp://host:8786).")
@click.option("--workers", type=click.IntRange(min=1),
              help="Worker processes of the local cluster (default: one per core).")
@click.option("--threads", type=click.IntRange(min=1),
              help="Rollout threads per task (default: the cores shared by the local "
                   "workers).")
@click.option("--block-runs", type=click.IntRange(min=1), default=500, show_default=True,
              help="Runs per task: a site's Monte Carlo is cut into blocks this long.")
@click.option("--clearances", type=click.Path(dir_okay=False),
              help="Map files: the clearance table, as on import.")
@click.option("--resolution", type=click.FloatRange(min=0, min_open=True),
              help="Map files: the grid resolution, as on import.")
@click.option("--altitude", type=click.FloatRange(min=0, min_open=True),
              help="Map files: the flight altitude, as on import.")
@click.option("--standoff", type=click.FloatRange(min=0, min_open=True),
              help="Map files: the inspection stand-off, as on import.")
@click.option("--width", type=click.FloatRange(min=0, min_open=True),
              help="Map files: the corridor width, as on import.")
@noise_option
@memory_option
@click.option("--json", "as_json", is_flag=True, help="Print campaign.json.")
@_with(_global_flags)
@_guarded
def campaign(sources, out_dir, spec_file, formula, soft, alpha, formats, laps, end,
             objective, autopilot, drone, allow_margin, allow_unverified, fly, runs, seed, qp, min_success, scheduler,
             workers, threads, block_runs, clearances, resolution, altitude, standoff, width,
             noise_scale, max_memory, as_json):
    """Check, plan, export and fly many sites on dask.distributed. Exit the worst site's
    code: 4, 2, 1, 5, 3, 6, 0 (worst first)."""
    from ltlplan.campaign.report import campaign_json, summary_table
    from ltlplan.campaign.run import run_campaign
    from ltlplan.campaign.sources import ImportOptions
    from ltlplan.campaign.tasks import Flags

    if not fly:
        _needs_simulate(click.get_current_context(), ("runs", "seed", "qp", "min_success",
                                                      "block_runs"))
    flags = Flags(formula=formula, spec_file=spec_file, soft=soft, alpha=alpha,
                  noise_scale=noise_scale, max_memory=max_memory, formats=formats, end=end,
                  objective=objective, autopilot=autopilot, drone=drone,
                  laps=laps, allow_margin=allow_margin, allow_unverified=allow_unverified,
                  simulate=fly, runs=runs, seed=seed, qp=qp, min_success=min_success)
    options = ImportOptions(altitude, resolution, clearances, standoff, width)
    with _campaign_progress() as on_task:
        result = run_campaign(sources, out_dir, flags, scheduler=scheduler, workers=workers,
                              threads=threads, block_runs=block_runs, import_options=options,
                              on_task=on_task)
    _warn(result.warnings)
    for error in result.errors:
        _stderr(f"error: {error}")
    if as_json:
        _print_json(campaign_json(result.rows, result.exit_code))
    else:
        from rich.console import Console

        Console().print(summary_table(result.rows, result.codes, result.skipped,
                                      f"ltlplan campaign -o {out_dir}"))
        _stderr(f"{len(result.computed)} computed, {len(result.skipped)} unchanged; wrote "
                + ", ".join(map(str, result.files)))
    sys.exit(result.exit_code)


@main.command(epilog="Example: ltlplan automaton --formula 'G !obs & F goal' --format hoa")
@click.option("--formula", required=True, help="The LTL formula.")
@click.option("--format", "fmt", type=click.Choice(["hoa", "dot", "text"]), default="text",
              show_default=True, help="HOA (Spot's format), Graphviz DOT, or a listing of "
              "the states and edges.")
@_with(_global_flags)
@_guarded
def automaton(formula, fmt):
    """Print Spot's state-based Büchi automaton of a formula."""
    from ltlplan.interfaces import spot as spot_tool

    click.echo(spot_tool.automaton_text(spot_tool.parse_formula(formula, "--formula"), fmt))


if __name__ == "__main__":  # pragma: no cover
    main()

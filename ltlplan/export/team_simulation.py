"""Files of a team's flight (issue 24): ``runs.csv`` (a row per run: the team's outcome,
the closest pair and each vehicle's verdicts), one trajectory CSV per vehicle
(``trajectory-<vehicle>.csv``, the first run, at the team's clock, in the columns of a single
flight's ``trajectory.csv``) and the figures the caller draws; all written together,
atomically."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence
from pathlib import Path

from ltlplan.export.files import Staging, check_output_folder
from ltlplan.export.simulation import check_outputs, trajectory_csv
from ltlplan.sim.team import TeamSimulation

__all__ = ["TEAM_FIGURES", "team_output_names", "team_runs_csv", "write_team_outputs"]

#: The figure of a team's flight: every vehicle's flown paths, a colour per vehicle.
TEAM_FIGURES = ("trajectory.png",)


def team_output_names(vehicles: Sequence[str], plots: bool = True) -> list[str]:
    """Return the names of the files a team's flight writes.

    >>> team_output_names(["a", "b"])
    ['runs.csv', 'trajectory-a.csv', 'trajectory-b.csv', 'trajectory.png']
    """
    return (["runs.csv"] + [f"trajectory-{v}.csv" for v in vehicles]
            + (list(TEAM_FIGURES) if plots else []))


def check_team_outputs(out_dir: str | Path, vehicles: Sequence[str], plots: bool = True
                       ) -> Path:
    """Check, before flying, that ``out_dir`` can take the team's files; return it."""
    return check_outputs(out_dir, team_output_names(vehicles, plots))


def team_runs_csv(sim: TeamSimulation) -> str:
    """Return ``runs.csv``: :meth:`TeamSimulation.rows`, empty cells for None."""
    rows = sim.rows()
    buf = io.StringIO()
    out = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    out.writeheader()
    out.writerows([{k: "" if v is None else v for k, v in row.items()} for row in rows])
    return buf.getvalue()


def write_team_outputs(sim: TeamSimulation, out_dir: str | Path,
                       figures: Sequence[tuple[str, Callable[[Path], object]]] = ()) -> dict:
    """Write the team's files into ``out_dir`` (``figures``: ``(name, draw(path))`` pairs);
    return their paths: ``csv`` (runs.csv), ``trajectories`` by vehicle, ``plots`` and
    ``written``. Every file is complete before the first is renamed into place."""
    out = check_output_folder(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict = {"csv": str(out / "runs.csv"), "trajectories": {}, "plots": []}
    with Staging() as stage:
        stage.text(out / "runs.csv", team_runs_csv(sim))
        for mf in sim.members:
            path = out / f"trajectory-{mf.name}.csv"
            stage.text(path, trajectory_csv(mf.result, 0))
            files["trajectories"][mf.name] = str(path)
        for name, draw in figures:
            draw(stage.path(out / name))
            files["plots"].append(str(out / name))
        stage.commit()
    files["written"] = ([files["csv"]] + list(files["trajectories"].values())
                        + files["plots"])
    return files

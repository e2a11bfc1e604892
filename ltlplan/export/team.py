"""A team plan's outputs (issue 24): the JSON of ``plan`` on a team site, and one mission
file per vehicle (and sortie), ``-o out/m.plan`` writing ``out/m-<vehicle>.plan`` (or
``out/m-<vehicle>-<sortie>.plan``), each written and read back by the single-drone writers.
"""

from __future__ import annotations

from pathlib import Path

from ltlplan.export.files import Staging
from ltlplan.planning.team import MemberPlan, TeamPlan

__all__ = ["TEAM_SCHEMA", "member_path", "team_dict", "write_team_missions"]

#: The layout version of ``plan --json`` on a team site.
TEAM_SCHEMA = "ltlplan.team/1"


def member_path(path: str | Path, name: str) -> Path:
    """Return the file of vehicle ``name`` for ``-o path``.

    >>> str(member_path("out/m.plan", "v1"))
    'out/m-v1.plan'
    """
    path = Path(path)
    return path.with_name(f"{path.stem}-{name}{path.suffix}")


def member_dict(m: MemberPlan, files: list[str] = ()) -> dict:
    """The JSON of one vehicle: its tasks, cost, times, plan and timed waypoints."""
    r = m.result
    times = m.timed.waypoint_times()
    waypoints = [{**w.to_dict(), "t": t} for w, t in zip(r.waypoints, times, strict=False)]
    return {"name": m.name, "tasks": list(m.tasks), "classification": r.classification,
            "formula": r.formula, "cost": r.cost, "time_s": m.time_s, "delay": m.delay,
            "finish": m.timed.finish, "home_s": float(m.timed.t[-1] - m.timed.finish),
            "verified": r.verified, "soft": list(r.soft),
            "given_up_weight": r.given_up_weight, "waypoints": waypoints,
            "sorties": [s.to_dict() for s in r.sortie_plan], "files": list(files),
            "timed_path": {"t": m.timed.t.tolist(), "points": m.timed.points.tolist(),
                           "cycle": m.timed.cycle}}


def team_dict(team: TeamPlan, files: dict[str, list[str]] | None = None) -> dict:
    """The ``plan --json`` object of a team: its vehicles, makespan, closest pair."""
    files = files or {}
    return {"schema": TEAM_SCHEMA, "classification": "feasible", "method": team.method,
            "vehicles": [member_dict(m, files.get(m.name, [])) for m in team.members],
            "makespan": team.makespan, "total_time": team.total_time,
            "lower_bound": team.lower_bound, "gap": team.gap,
            "separation": team.separation, "min_separation": team.min_separation}


def write_team_missions(team: TeamPlan, output: str | Path, fmt: str, stage: Staging,
                        autopilot: str = "px4", drone=None, end: str = "auto"
                        ) -> tuple[dict[str, list[str]], list[Path], list[str]]:
    """Stage every vehicle's files for ``-o output`` in ``fmt``; return the files per
    vehicle, the stale sortie files to remove after the commit, and the warnings."""
    from ltlplan.export.formats import write_plan
    from ltlplan.export.sortie_missions import write_sortie_missions

    files: dict[str, list[str]] = {}
    stale: list[Path] = []
    warnings: list[str] = []
    for m in team.members:
        path = member_path(output, m.name)
        if m.result.sortie_plan and fmt in ("qgc", "wpl", "kmz"):
            paths, old = write_sortie_missions(m.result, path, fmt, stage, autopilot, drone)
            files[m.name], stale = [str(p) for p in paths], stale + old
        else:
            end_of = "land" if m.result.sortie_plan else end
            warnings += write_plan(m.result, path, fmt, end=end_of, stage=stage, drone=drone)
            files[m.name] = [str(path)]
    return files, stale, warnings

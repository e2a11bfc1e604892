"""Files of a simulation: trajectory CSV, per-run CSV, the tracked path's CSV, the flown
GeoJSON and the figures the caller draws; all written together, atomically, replacing an
earlier simulation's files in the same folder."""

from __future__ import annotations

import csv
import io
import stat
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ltlplan.control.modes import MODE_NAMES
from ltlplan.exceptions import InputError
from ltlplan.export.files import Staging, check_output, check_output_folder
from ltlplan.export.mission import MissionSpec, trajectory_geojson_text
from ltlplan.sim.dynamics import wrap_angle
from ltlplan.sim.fly3d import flown_3d
from ltlplan.sim.inflight import labels_in_time
from ltlplan.sim.verdict import SimResult, clearances

TRAJECTORY_COLUMNS = ["t", "x", "y", "theta", "v", "omega", "lambda", "mode", "h_min",
                      "h_physical_min", "target", "s", "cross_track", "labels", "sensed",
                      "replans"]
PATH_COLUMNS = ["x", "y", "s", "labels", "path", "t_adopted"]
#: On a site with heights: the altitude after y, the climb rate after omega.
TRAJECTORY_COLUMNS_3D = [*TRAJECTORY_COLUMNS[:3], "z", *TRAJECTORY_COLUMNS[3:6], "v_z",
                         *TRAJECTORY_COLUMNS[6:]]


def trajectory_csv(result: SimResult, k: int = 0) -> str:
    """Return rollout ``k`` as CSV, one row per step (labels with safety radii); ``target``
    is the path segment the body is projected on, ``s`` that projection's arc length (on the
    paths as :func:`path_csv` joins them) and ``cross_track`` the signed distance to the
    path (left of it positive); ``sensed`` the obstacles unknown to the plan that the
    vehicle knows by then (joined by ``;``), ``replans`` the replans so far."""
    ws = result.workspace
    rolls = result.rollouts
    n = int(rolls.steps[k])
    xy = rolls.states[:n, k, :2]
    three = getattr(rolls, "z", None) is not None
    if not three:
        h_safe, h_hard = clearances(ws, xy, rolls.t[:n])
        letters = labels_in_time(ws.obstacles, ws.regions, xy, rolls.t[:n])  # targets move
    else:
        h_safe, h_hard, letters = flown_3d(ws, rolls.points3(k), rolls.t[:n])
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(TRAJECTORY_COLUMNS_3D if three else TRAJECTORY_COLUMNS)
    theta = wrap_angle(rolls.states[:n, k, 2])
    names = [ob.name for ob in ws.obstacles]
    unknown = [names.index(u) for u in result.log.unknown]
    sensed_step = rolls.sensed_step
    replan_t = np.array([a.t for a in result.log.adopted[k][1:]] if result.log.adopted else [])
    replans = np.searchsorted(replan_t, rolls.t[:n] + 1e-9 * ws.controller.dt)
    for i in range(n):
        sensed = ";".join(names[j] for j in unknown if 0 <= sensed_step[k, j] <= i)
        row = [
            f"{rolls.t[i]:.6f}", repr(float(xy[i, 0])), repr(float(xy[i, 1])),
            repr(float(theta[i])), repr(float(rolls.v[i, k])), repr(float(rolls.omega[i, k])),
            repr(float(rolls.lam[i, k])), MODE_NAMES[rolls.mode[i, k]],
            repr(float(h_safe[i])), repr(float(h_hard[i])), int(rolls.target[i, k]),
            repr(float(rolls.s[i, k])), repr(float(rolls.cross_track[i, k])),
            ";".join(letters[i]), sensed, int(replans[i]),
        ]
        if three:  # a 3-D site: z after y, v_z after omega
            row[6:6] = [repr(float(rolls.v_z[i, k]))]
            row[3:3] = [repr(float(rolls.z[i, k]))]
        out.writerow(row)
    return buf.getvalue()


def tracked_pieces(result: SimResult, k: int = 0) -> list[tuple[int, float, np.ndarray,
                                                                  np.ndarray, list]]:
    """Return the paths rollout ``k`` tracked, in order, as (path index, time adopted,
    points, arc lengths, labels): each from the arc length (as the trajectory records it) at
    which it was adopted, a path left for a replan only up to where it was left, then the
    step from there to the body, where the next one starts."""
    log = result.log
    adopted = log.adopted[k] if log.adopted else ()
    if not adopted:
        path = result.flight.path
        return [(0, 0.0, path.points, path.s, list(path.labels))]
    pieces = []
    for i, a in enumerate(adopted):
        if i and adopted[i - 1].path == a.path and a.classification == "infeasible":
            continue  # a hold adopts no new path
        path = log.paths[a.path]
        s, pts, labels = path.s + a.s0, path.points, list(path.labels)
        nxt = next((b for b in adopted[i + 1:] if b.classification != "infeasible"), None)
        if nxt is not None:
            left = _left_at(result, k, nxt.t)
            keep = s < left
            foot = np.array([np.interp(left, s, pts[:, j]) for j in (0, 1)])
            pts = np.vstack([pts[keep], foot])
            labels = [lb for lb, kp in zip(labels, keep) if kp] + [labels[-1]]
            s = np.append(s[keep], left)
        pieces.append((a.path, a.t, pts, s, labels))
    return pieces


def _left_at(result: SimResult, k: int, t: float) -> float:
    """The recorded arc length of rollout ``k`` at the last step before ``t``."""
    rolls = result.rollouts
    i = max(int(np.searchsorted(rolls.t, t - 1e-9)) - 1, 0)
    return float(rolls.s[i, k])


def path_csv(result: SimResult, k: int = 0) -> str:
    """Return the paths rollout ``k`` tracked as CSV (see :func:`tracked_pieces`), one row
    per vertex: x, y, arc length s, the labels there (joined by ``;``), the path's index
    and the time it was adopted."""
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    three = getattr(result.rollouts, "z", None) is not None  # a 3-D path: z after y
    out.writerow([*PATH_COLUMNS[:2], "z", *PATH_COLUMNS[2:]] if three else PATH_COLUMNS)
    for index, t, pts, s, labels in tracked_pieces(result, k):
        for p, sv, lb in zip(pts.tolist(), s.tolist(), labels):
            out.writerow([*(repr(c) for c in p[:3 if three else 2]), repr(sv), ";".join(lb),
                          index, f"{t:.6f}"])
    return buf.getvalue()


def runs_csv(result: SimResult) -> str:
    """Return one row per rollout: its seed and verdicts."""
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    cols = ["run", "seed", "reached", "spec_satisfied", "min_clearance",
            "min_physical_clearance", "time_to_goal", "steps", "stalls", "relaxed_steps",
            "fallback_steps", "outcome", "replans", "final_classification"]
    out.writerow(cols)
    for k, m in enumerate(result.metrics):
        out.writerow([k, result.seed + k, m.reached, m.spec_satisfied, m.min_clearance,
                      m.min_physical_clearance, "" if m.time_to_goal is None else m.time_to_goal,
                      m.steps, m.stalls, m.relaxed_steps, m.fallback_steps, m.outcome,
                      len(result.log.replans(k)), result.final_classification(k)])
    return buf.getvalue()


FIGURES = ("trajectory.png", "timeseries.png")


#: The side view of a 3-D site's flights, written beside the plan view.
PROFILE = "profile.png"


def figure_names(runs: int, plots: bool = True, three: bool = False) -> list[str]:
    """Return the figures a simulation of ``runs`` rollouts draws (none without plots), with
    the side view :data:`PROFILE` on a site with heights (``three``).

    >>> figure_names(1), figure_names(5), figure_names(1, plots=False)
    (['trajectory.png', 'timeseries.png'], ['trajectory.png'], [])
    >>> figure_names(5, three=True)
    ['trajectory.png', 'profile.png']
    """
    if not plots:
        return []
    return list(FIGURES[:1 if runs > 1 else 2]) + ([PROFILE] if three else [])


def output_names(runs: int, figures: Sequence[str], geographic: bool) -> list[str]:
    """Return the names of the files a simulation writes into its folder.

    >>> output_names(5, ["trajectory.png"], False)
    ['runs.csv', 'path.csv', 'trajectory.png']
    """
    names = ["trajectory.csv" if runs == 1 else "runs.csv", "path.csv"]
    return names + (["trajectory.geojson"] if geographic else []) + list(figures)


# Every name a simulation can write: what a reused folder may hold from an earlier run.
OUTPUT_SET = frozenset(output_names(1, FIGURES, True) + output_names(2, FIGURES, True)
                       + [PROFILE])


def stale_outputs(out_dir: str | Path, names: Sequence[str]) -> list[Path]:
    """Return the files of an earlier simulation in ``out_dir`` that writing ``names``
    leaves behind: entries named in :data:`OUTPUT_SET` but not in ``names`` that are
    regular files or symlinks (a symlink is removed as a link, its target untouched; a
    folder, device or FIFO so named is not an output and stays), sorted by name."""
    out = Path(out_dir)
    found = []
    for name in sorted(OUTPUT_SET.difference(names)):
        entry = out / name
        try:
            mode = entry.lstat().st_mode
        except FileNotFoundError:
            continue
        if stat.S_ISREG(mode) or stat.S_ISLNK(mode):
            found.append(entry)
    return found


class _Replacing(Staging):
    """Staging that also removes an earlier run's leftovers, only once every new file is in
    place: a failure before :meth:`commit` leaves the folder as it was."""

    def __init__(self, stale: Sequence[Path]) -> None:
        super().__init__()
        self._stale = list(stale)

    def commit(self) -> None:
        super().commit()
        for entry in self._stale:
            entry.unlink(missing_ok=True)


def check_outputs(out_dir: str | Path, names: Sequence[str]) -> Path:
    """Check, before flying, that ``out_dir`` is or can be made a writable folder and that
    none of ``names`` in it is taken by a folder; return the folder."""
    out = check_output_folder(out_dir)
    if out.is_dir():
        for name in names:
            check_output(out / name)
    return out


def write_outputs(result: SimResult, out_dir: str | Path,
                  figures: Sequence[tuple[str, Callable[[Path], object]]] = ()) -> dict:
    """Write the simulation's files into ``out_dir``; return their paths by kind, with
    ``written`` every file written (in :func:`output_names`' order) and ``removed`` the
    files of an earlier run it left behind (see :func:`stale_outputs`), now removed.

    ``figures`` are ``(file name, draw)`` pairs, ``draw(path)`` writing one figure (see
    :mod:`ltlplan.plots`). Every file is complete before the first is renamed into place,
    and the leftovers are removed after the last: a failure leaves the folder as it was.
    Nothing else in the folder is touched.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: -o: exists and is not a folder; name a folder")
    out.mkdir(parents=True, exist_ok=True)
    ws = result.workspace
    geographic = ws.origin is not None and ws.altitude is not None
    names = output_names(len(result.metrics), [name for name, _ in figures], geographic)
    texts = {"trajectory.csv": trajectory_csv, "runs.csv": runs_csv, "path.csv": path_csv,
             "trajectory.geojson": _geojson}
    draws = dict(figures)
    files: dict = {"csv": str(out / names[0]), "path_csv": str(out / "path.csv"), "plots": []}
    if geographic:
        files["geojson"] = str(out / "trajectory.geojson")
    stale = stale_outputs(out, names)
    with _Replacing(stale) as stage:
        for name in names:
            if name in draws:
                draws[name](stage.path(out / name))
                files["plots"].append(str(out / name))
            else:
                stage.text(out / name, texts[name](result))
        stage.commit()
    files["removed"] = [str(entry) for entry in stale]
    files["written"] = [str(out / name) for name in names]
    return files


def _geojson(result: SimResult) -> str:
    """The first rollout's flight as GeoJSON, on the workspace's origin."""
    ws = result.workspace
    spec = MissionSpec(ws.origin, ws.altitude, ws.start[:2])
    n = int(result.rollouts.steps[0])
    return trajectory_geojson_text(result.rollouts.states[:n, 0, :2], spec)

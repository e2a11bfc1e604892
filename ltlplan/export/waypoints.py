"""Waypoint files: CSV (``x,y,labels,phase``) and JSON."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path

from ltlplan.exceptions import InputError
from ltlplan.export.files import dumps, write_atomic
from ltlplan.paths.waypoints import Waypoint

FORMATS_BY_SUFFIX = {".csv": "csv", ".json": "json"}


def format_for(path: str | Path, fmt: str | None, known=FORMATS_BY_SUFFIX) -> str:
    """Return the output format: ``fmt`` when given, else the one the file's suffix names."""
    if fmt is not None:
        return fmt
    suffix = Path(path).suffix.lower()
    if suffix not in known:
        raise InputError(
            f"{path}: cannot tell the format from the suffix '{suffix}'; pass --format "
            f"({', '.join(sorted(set(known.values())))})"
        )
    return known[suffix]


def waypoints_csv(waypoints: Sequence[Waypoint]) -> str:
    """Return the waypoints as CSV with header ``x,y,labels,phase`` (labels joined by ``;``).

    >>> print(waypoints_csv([Waypoint(0.5, 1.0, ("a", "b"), "prefix")]).strip())
    x,y,labels,phase
    0.5,1.0,a;b,prefix
    """
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(["x", "y", "labels", "phase"])
    for w in waypoints:
        out.writerow([repr(float(w.x)), repr(float(w.y)), ";".join(w.labels), w.phase])
    return buf.getvalue()


def waypoints_json(waypoints: Sequence[Waypoint]) -> str:
    """Return the waypoints as a JSON list of ``{x, y, labels, phase}`` objects."""
    return dumps([w.to_dict() for w in waypoints]) + "\n"


def write_waypoints(path: str | Path, waypoints: Sequence[Waypoint], fmt: str) -> Path:
    """Write the waypoints to ``path`` atomically in ``fmt`` (csv or json)."""
    writers = {"csv": waypoints_csv, "json": waypoints_json}
    if fmt not in writers:
        raise InputError(f"--format: unknown format {fmt!r}; known: {', '.join(writers)}")
    return write_atomic(path, writers[fmt](waypoints))

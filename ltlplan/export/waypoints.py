"""Waypoint files: CSV (``x,y,labels,phase``, with ``z`` after y on a 3-D plan) and JSON."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence

from ltlplan.export.files import dumps
from ltlplan.paths.waypoints import Waypoint, has_z


def waypoints_csv(waypoints: Sequence[Waypoint]) -> str:
    """Return the waypoints as CSV with header ``x,y,labels,phase`` (labels joined by ``;``;
    a 3-D plan's ``x,y,z,labels,phase``, z metres above the ground).

    >>> print(waypoints_csv([Waypoint(0.5, 1.0, ("a", "b"), "prefix")]).strip())
    x,y,labels,phase
    0.5,1.0,a;b,prefix
    """
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    if has_z(waypoints):  # a 3-D plan: x,y,z,labels,phase
        out.writerow(["x", "y", "z", "labels", "phase"])
        for w in waypoints:
            out.writerow([repr(float(w.x)), repr(float(w.y)), repr(float(w.z)),
                          ";".join(w.labels), w.phase])
        return buf.getvalue()
    out.writerow(["x", "y", "labels", "phase"])
    for w in waypoints:
        out.writerow([repr(float(w.x)), repr(float(w.y)), ";".join(w.labels), w.phase])
    return buf.getvalue()


def waypoints_json(waypoints: Sequence[Waypoint]) -> str:
    """Return the waypoints as a JSON list of ``{x, y, labels, phase}`` objects."""
    return dumps([w.to_dict() for w in waypoints]) + "\n"

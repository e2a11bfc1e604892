"""Turning a grid run into flight waypoints: fewer points, same labels, same clearance."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ltlplan.geometry import labels_at
from ltlplan.workspace import Workspace


@dataclass(frozen=True)
class Waypoint:
    """A point to fly to, the APs true there, and the lasso part it belongs to."""

    x: float
    y: float
    labels: tuple[str, ...]
    phase: str  # "prefix" or "suffix"

    def to_dict(self) -> dict:
        return {"x": self.x, "y": self.y, "labels": list(self.labels), "phase": self.phase}


def _segment_ok(ws: Workspace, p, q, labels, relaxed: bool) -> bool:
    for ob in ws.obstacles:
        if ob.segment_distance(p, q) < ob.keep_out(relaxed):
            return False
    length = float(np.hypot(q[0] - p[0], q[1] - p[1]))
    samples = max(2, int(np.ceil(length / (ws.resolution / 4))) + 1)
    t = np.linspace(0.0, 1.0, samples)[:, None]
    pts = np.asarray(p) + t * (np.asarray(q) - np.asarray(p))
    return all(lbl == labels for lbl in labels_at(ws.obstacles, ws.regions, pts, relaxed))


def simplify(
    ws: Workspace,
    points: Sequence[tuple[float, float]],
    labels: Sequence[tuple[str, ...]],
    relaxed: bool = False,
) -> list[int]:
    """Return the indices of ``points`` to keep as waypoints.

    Greedily from the last kept point, skip ahead while the straight segment stays outside
    every radius in force (exact segment distance) and keeps the same labels (sampled every
    resolution / 4); the last point before and the first after a label change are always kept.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 1]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5}})
    >>> simplify(ws, [(0.5, 0.5), (1.5, 0.5), (2.5, 0.5), (3.5, 0.5)], [()] * 4)
    [0, 3]
    """
    n = len(points)
    if n == 0:
        return []
    run_end = list(range(n))
    for k in range(n - 2, -1, -1):
        if labels[k] == labels[k + 1]:
            run_end[k] = run_end[k + 1]
    keep = [0]
    i = 0
    while i < n - 1:
        j = i + 1
        while j + 1 <= run_end[i] and _segment_ok(
            ws, points[i], points[j + 1], labels[i], relaxed
        ):
            j += 1
        keep.append(j)
        i = j
    return keep


def run_waypoints(
    ws: Workspace,
    prefix: Sequence[tuple[float, float, tuple[str, ...]]],
    suffix: Sequence[tuple[float, float, tuple[str, ...]]],
    relaxed: bool = False,
) -> list[Waypoint]:
    """Return the waypoints of a lasso run given as (x, y, labels) triples per phase.

    Consecutive repeats of a point (hovering) collapse; each phase is simplified on its own,
    so the first suffix point is always a waypoint.
    """
    out: list[Waypoint] = []
    for phase, run in (("prefix", prefix), ("suffix", suffix)):
        pts: list[tuple[float, float]] = []
        lbls: list[tuple[str, ...]] = []
        for x, y, lbl in run:
            if pts and pts[-1] == (x, y):
                continue
            pts.append((x, y))
            lbls.append(tuple(lbl))
        for k in simplify(ws, pts, lbls, relaxed):
            out.append(Waypoint(pts[k][0], pts[k][1], lbls[k], phase))
    return out

"""Turning a grid run into flight waypoints: fewer points, same labels, same clearance."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ltlplan.geometry import label_matrix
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


class _SegmentCheck:
    """Whether a straight segment keeps every radius in force and one label set.

    Shapes are prefiltered by bounding box, and point obstacles are measured all at once,
    so a check costs little on sites with hundreds of obstacles.
    """

    def __init__(self, ws: Workspace, relaxed: bool) -> None:
        self.ws, self.relaxed = ws, relaxed
        self.obstacles = ws.obstacles
        self.regions = ws.regions
        self.ob_boxes = np.array([o.bounds(relaxed) for o in ws.obstacles]).reshape(-1, 4)
        self.rg_boxes = np.array([r.bounds for r in ws.regions]).reshape(-1, 4)
        self.step = ws.resolution / 4

    @staticmethod
    def _near(boxes: np.ndarray, lo, hi) -> np.ndarray:
        return np.flatnonzero((boxes[:, 0] <= hi[0]) & (boxes[:, 2] >= lo[0])
                              & (boxes[:, 1] <= hi[1]) & (boxes[:, 3] >= lo[1]))

    def __call__(self, p, q, labels) -> bool:
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        near_ob = [self.obstacles[k] for k in self._near(self.ob_boxes, lo, hi)]
        for ob in near_ob:
            if ob.segment_distance(p, q) < ob.keep_out(self.relaxed):
                return False
        near_rg = [self.regions[k] for k in self._near(self.rg_boxes, lo, hi)]
        length = float(np.hypot(q[0] - p[0], q[1] - p[1]))
        samples = max(2, int(np.ceil(length / self.step)) + 1)
        t = np.linspace(0.0, 1.0, samples)[:, None]
        pts = np.asarray(p) + t * (np.asarray(q) - np.asarray(p))
        aps, found = label_matrix(near_ob, near_rg, pts, self.relaxed)
        # shapes away from the segment hold nowhere on it, nor at its ends
        want = np.array([ap in labels for ap in aps], dtype=bool)
        return bool((found == want).all())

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
    segment_ok = _SegmentCheck(ws, relaxed)
    keep = [0]
    i = 0
    while i < n - 1:
        j = i + 1
        while j + 1 <= run_end[i] and segment_ok(points[i], points[j + 1], labels[i]):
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

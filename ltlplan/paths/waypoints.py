"""Turning a grid run into flight waypoints: fewer points, same labels, same clearance."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely

from ltlplan.geometry import OBS, label_matrix, labels_at, segment_samples
from ltlplan.workspace import Workspace


@dataclass(frozen=True)
class Waypoint:
    """A point to fly to, the APs true there, and the lasso part it belongs to."""

    x: float
    y: float
    labels: tuple[str, ...]
    phase: str  # "prefix" or "suffix"
    #: metres above the ground on a 3-D site (None on a 2-D one: no ``z`` key in JSON)
    z: float | None = None

    def to_dict(self) -> dict:
        out = {"x": self.x, "y": self.y, "labels": list(self.labels), "phase": self.phase}
        if self.z is not None:
            out["z"] = self.z
        return out


def has_z(waypoints) -> bool:
    """True for a 3-D plan's waypoints (the first one carries a ``z``).

    >>> has_z([Waypoint(0, 0, (), "prefix", z=2.0)]), has_z([Waypoint(0, 0, (), "prefix")])
    (True, False)
    """
    return bool(waypoints) and getattr(waypoints[0], "z", None) is not None


_CHUNK = 8  # candidates judged per call: amortises the call, wastes little past a failure


class _SegmentCheck:
    """Which straight segments from one point keep every radius in force and one label set.

    Many segments are judged at once; shapes are prefiltered by their ``bounds`` (an
    obstacle by its zone under the radius in force), clearances are shapely's exact
    distances from the segments to the obstacles' ``geometry``, labels are sampled every
    resolution / 4.
    """

    def __init__(self, ws: Workspace, relaxed: bool) -> None:
        self.relaxed = relaxed
        self.obstacles = ws.obstacles
        self.regions = ws.regions
        self.keep_out = [o.keep_out(relaxed) for o in ws.obstacles]
        self.ob_boxes = np.array([o.zone(relaxed).bounds for o in ws.obstacles]).reshape(-1, 4)
        self.rg_boxes = np.array([r.shape.bounds for r in ws.regions]).reshape(-1, 4)
        self.safe_boxes = np.array([o.zone(False).bounds for o in ws.obstacles]).reshape(-1, 4)
        self.step = ws.resolution / 4

    @staticmethod
    def _near(boxes: np.ndarray, lo, hi) -> np.ndarray:
        return np.flatnonzero((boxes[:, 0] <= hi[0]) & (boxes[:, 2] >= lo[0])
                              & (boxes[:, 1] <= hi[1]) & (boxes[:, 3] >= lo[1]))

    def __call__(self, p, qs: np.ndarray, labels) -> np.ndarray:
        """Return, per end point in ``qs`` (k, 2), whether the segment from ``p`` is fine."""
        p = np.asarray(p, dtype=float)
        lo = np.minimum(p, qs.min(axis=0))
        hi = np.maximum(p, qs.max(axis=0))
        near_ob = self._near(self.ob_boxes, lo, hi)
        near_rg = [self.regions[k] for k in self._near(self.rg_boxes, lo, hi)]
        ok = np.ones(len(qs), dtype=bool)
        if len(near_ob):
            segments = shapely.linestrings(
                np.stack([np.broadcast_to(p, qs.shape), qs], axis=1))
            for k in near_ob:
                ok &= shapely.distance(segments, self.obstacles[k].geometry) >= self.keep_out[k]
        if not (len(near_ob) or near_rg
                or (self.relaxed and len(self._near(self.safe_boxes, lo, hi)))):
            # no shape's box meets the segments: no label can change along them (the point
            # itself would be in a box it is inside), so there is nothing to sample
            return ok
        pts, starts = segment_samples(p, qs, self.step)
        aps, found = label_matrix([self.obstacles[k] for k in near_ob], near_rg, pts,
                                  self.relaxed)
        # shapes away from the segments hold nowhere on them, nor at their ends
        want = np.array([ap in labels for ap in aps], dtype=bool)
        same = (found == want).all(axis=1) if aps else np.ones(len(pts), dtype=bool)
        if self.relaxed:
            same &= self._same_margins(pts, starts, lo, hi)
        return ok & np.logical_and.reduceat(same, starts)

    def _same_margins(self, pts: np.ndarray, starts: np.ndarray, lo, hi) -> np.ndarray:
        """Per sample: inside the same safety radii as its segment's start, so that a relaxed
        plan's shortcut never enters a margin its grid run keeps out of (issue 12)."""
        near = [self.obstacles[k] for k in self._near(self.safe_boxes, lo, hi)]
        if not near:
            return np.ones(len(pts), dtype=bool)
        _, inside = label_matrix(near, [], pts, False)
        owner = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, len(pts))))
        return (inside == inside[starts][owner]).all(axis=1)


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
    return _shortcut(points, labels, lambda: _SegmentCheck(ws, relaxed))


def _shortcut(points, labels, make_check) -> list[int]:
    """The indices :func:`greedy_shortcut` keeps of ``points``, a run of equal ``labels``
    never cut short, legs judged by the segment check ``make_check()`` builds."""
    n = len(points)
    if n == 0:
        return []
    run_end = list(range(n))
    for k in range(n - 2, -1, -1):
        if labels[k] == labels[k + 1]:
            run_end[k] = run_end[k + 1]
    segment_ok = make_check()
    pts = np.asarray(points, dtype=float)
    return greedy_shortcut(n, lambda i, js: segment_ok(pts[i], pts[js], labels[i]), run_end)


def greedy_shortcut(n: int, fine: Callable[[int, np.ndarray], np.ndarray],
                    ends: Sequence[int] | None = None, chunk: int = _CHUNK) -> list[int]:
    """Return the indices kept by a greedy shortcut of points ``0 .. n - 1``: from each kept
    point ``i``, the farthest point before the first that ``fine(i, candidates)`` refuses
    (an array of bools per candidate index), looking no farther than ``ends[i]`` (default
    the last point), ``chunk`` candidates a call.

    >>> greedy_shortcut(5, lambda i, js: js - i <= 2)
    [0, 2, 4]
    """
    keep, i = [0], 0
    while i < n - 1:
        j, end = i + 1, n - 1 if ends is None else ends[i]
        # the first end point that fails, looked for a chunk of candidates at a time
        while j < end:
            top = min(end, j + chunk)
            bad = np.flatnonzero(~np.asarray(fine(i, np.arange(j + 1, top + 1))))
            if len(bad):
                j += int(bad[0])
                break
            j = top
        keep.append(j)
        i = j
    return keep


def run_waypoints(
    ws: Workspace,
    prefix: Sequence[tuple[float, float, tuple[str, ...]]],
    suffix: Sequence[tuple[float, float, tuple[str, ...]]],
    relaxed: bool = False,
    tubed: Workspace | None = None,
) -> list[Waypoint]:
    """Return the waypoints of a lasso run given as (x, y, labels) triples per phase.

    Consecutive repeats of a point (hovering) collapse; each phase is simplified on its own,
    so the first suffix point is always a waypoint. With ``tubed`` (the site with its
    regions read through the tube, :func:`~ltlplan.geometry.labels.tube_regions`) the
    shortcuts keep that site's labels, so that no shortcut cuts the visit of a region
    short of the depth the run reached; the waypoints still carry the labels given.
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
        site, read = ws, lbls
        if tubed is not None and pts:
            site, read = tubed, labels_at(tubed.obstacles, tubed.regions, pts, relaxed)
        for k in simplify(site, pts, read, relaxed):
            out.append(Waypoint(pts[k][0], pts[k][1], lbls[k], phase))
    return out


# ================================================================ 3-D sites


class _SegmentCheck3:
    """Which straight 3-D segments from one point keep every radius in force (the solids'
    certified segment distances, :meth:`~ltlplan.geometry.solids.Solid.segment_distance`)
    and one label set (sampled every min(resolution, layer spacing) / 4, 3-D labels)."""

    def __init__(self, ws: Workspace, relaxed: bool) -> None:
        from ltlplan.geometry.solids import region_solid, solid_of

        self.ws, self.relaxed = ws, relaxed
        self.solids = [solid_of(o) for o in ws.obstacles]
        self.keep_out = [o.keep_out(relaxed) for o in ws.obstacles]
        self.ob_boxes = np.array([_grown3(s.bbox, r) for s, r in
                                  zip(self.solids, self.keep_out)]).reshape(-1, 6)
        self.rg_boxes = np.array([_grown3(_region_box(r, region_solid), 0.0)
                                  for r in ws.regions]).reshape(-1, 6)
        band = ws.band
        self.step = min(ws.resolution, band.resolution if band else ws.resolution) / 4

    @staticmethod
    def _near(boxes: np.ndarray, lo, hi) -> np.ndarray:
        return np.flatnonzero(((boxes[:, :3] <= hi) & (boxes[:, 3:] >= lo)).all(axis=1))

    def __call__(self, p, qs: np.ndarray, labels) -> np.ndarray:
        """Return, per end point in ``qs`` (k, 3), whether the segment from ``p`` is fine."""
        from ltlplan.transys.grid3d import labels3

        p = np.asarray(p, dtype=float)
        lo, hi = np.minimum(p, qs.min(axis=0)), np.maximum(p, qs.max(axis=0))
        near_ob = self._near(self.ob_boxes, lo, hi)
        near_rg = self._near(self.rg_boxes, lo, hi)
        ok = np.array([all(self.solids[k].segment_distance(p, q) >= self.keep_out[k]
                           for k in near_ob) for q in qs], dtype=bool)
        if not (len(near_ob) or len(near_rg)):
            return ok
        pts, starts = _samples3(p, qs, self.step)
        obstacles = [self.ws.obstacles[k] for k in near_ob]
        regions = [self.ws.regions[k] for k in near_rg]
        # shapes away from the segments hold nowhere on them, nor at their ends
        aps = {o.name for o in obstacles} | {r.name for r in regions} | (
            {OBS} if obstacles else set())
        want = tuple(sorted(ap for ap in labels if ap in aps))
        found = labels3(obstacles, regions, pts, self.relaxed)
        same = np.array([f == want for f in found], dtype=bool)
        return ok & np.logical_and.reduceat(same, starts)


def _samples3(p: np.ndarray, qs: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along each 3-D segment from ``p`` to a row of ``qs``, ends included, at most
    ``step`` apart, stacked, and the index where each segment's points start."""
    lengths = np.linalg.norm(qs - p, axis=1)
    counts = np.maximum(2, np.ceil(lengths / step).astype(int) + 1)
    owner = np.repeat(np.arange(len(qs)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    t = (np.arange(len(owner)) - starts[owner]) / (counts[owner] - 1)
    return p + t[:, None] * (qs[owner] - p), starts


def _grown3(box, by: float) -> tuple[float, ...]:
    return (box[0] - by, box[1] - by, box[2] - by, box[3] + by, box[4] + by, box[5] + by)


def _region_box(region, region_solid) -> tuple[float, ...]:
    """The 3-D box of a region (a corridor's band along a conductor: every altitude)."""
    if region.z_profile:
        x0, y0, x1, y1 = region.shape.bounds
        return (x0, y0, -np.inf, x1, y1, np.inf)
    return region_solid(region).bbox


def run_waypoints3(
    ws: Workspace,
    prefix: Sequence[tuple[float, float, float, tuple[str, ...]]],
    suffix: Sequence[tuple[float, float, float, tuple[str, ...]]],
    relaxed: bool = False,
    tubed: Workspace | None = None,
) -> list[Waypoint]:
    """Return the waypoints of a 3-D lasso run given as (x, y, z, labels) per phase: as
    :func:`run_waypoints`, with 3-D line-of-sight shortcuts (:class:`_SegmentCheck3`)."""
    from ltlplan.transys.grid3d import point_labels3

    out: list[Waypoint] = []
    for phase, run in (("prefix", prefix), ("suffix", suffix)):
        pts: list[tuple[float, float, float]] = []
        lbls: list[tuple[str, ...]] = []
        for x, y, z, lbl in run:
            if pts and pts[-1] == (x, y, z):
                continue
            pts.append((x, y, z))
            lbls.append(tuple(lbl))
        site, read = ws, lbls
        if tubed is not None and pts:
            site, read = tubed, point_labels3(tubed, pts, relaxed)
        for k in simplify3(site, pts, read, relaxed):
            out.append(Waypoint(pts[k][0], pts[k][1], lbls[k], phase, z=pts[k][2]))
    return out


def simplify3(ws: Workspace, points, labels, relaxed: bool = False) -> list[int]:
    """Return the indices of 3-D ``points`` to keep as waypoints: :func:`simplify` with the
    3-D segment check."""
    return _shortcut(points, labels, lambda: _SegmentCheck3(ws, relaxed))

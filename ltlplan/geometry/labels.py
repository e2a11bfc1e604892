"""Labels: which APs hold at which points, through the shape protocol only.

An obstacle's AP holds in its zone under the radius in force (:meth:`Obstacle.zone`), ``obs``
in the union of those zones, a region's AP in its shape. Each shape is evaluated only on the
points inside its ``bounds``, so a million cells cost about the area the shapes cover.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ltlplan.geometry.shapes import Box, Shape, _as_points

__all__ = ["OBS", "label_matrix", "label_sets_sparse", "labels_at"]

#: The AP true wherever any obstacle's AP is.
OBS = "obs"


def _in_box(pts: np.ndarray, box: Box) -> np.ndarray:
    return np.flatnonzero((pts[:, 0] >= box[0]) & (pts[:, 1] >= box[1])
                          & (pts[:, 0] <= box[2]) & (pts[:, 1] <= box[3]))


def _holds(shape: Shape, pts: np.ndarray, candidates: Callable[[Box], np.ndarray]) -> np.ndarray:
    idx = candidates(shape.bounds)
    return idx[shape.contains(pts[idx])] if len(idx) else idx


def label_sets_sparse(obstacles, regions, points, relaxed: bool = False,
                      candidates: Callable[[Box], np.ndarray] | None = None
                      ) -> dict[str, np.ndarray]:
    """Return, per AP, the sorted indices of the points where it holds.

    Each shape is evaluated only on the points inside its bounding box: ``candidates(box)``
    returns their indices, sorted (by default a scan of all points; a grid passes its index
    window). The APs are every obstacle, ``obs`` (their union) and every region.

    >>> from ltlplan.geometry import Disc, Obstacle, Region
    >>> out = label_sets_sparse([Obstacle("t", ((0.0, 0.0),), 0.5, 1.0)],
    ...                         [Region("g", Disc((2.0, 0.0), 1.0))], [[0.7, 0], [1.5, 0]])
    >>> {ap: idx.tolist() for ap, idx in out.items()}
    {'t': [0], 'obs': [0], 'g': [1]}
    >>> label_sets_sparse([Obstacle("t", ((0.0, 0.0),), 0.5, 1.0)], [], [[0.7, 0]], True)["t"]
    array([], dtype=int64)
    """
    pts = _as_points(points)
    if candidates is None:
        def candidates(box):
            return _in_box(pts, box)

    out: dict[str, np.ndarray] = {}
    for ob in obstacles:
        out[ob.name] = _holds(ob.zone(relaxed), pts, candidates)
    union = [out[ob.name] for ob in obstacles]
    out[OBS] = np.unique(np.concatenate(union)) if union else np.zeros(0, dtype=np.int64)
    for region in regions:
        out[region.name] = _holds(region.shape, pts, candidates)
    return out


def label_matrix(
    obstacles, regions, points, relaxed: bool = False
) -> tuple[list[str], np.ndarray]:
    """Return the APs and a boolean matrix (points x APs): which APs hold at each point.

    The APs are every obstacle, ``obs`` (their union) and every region, sorted by name.

    >>> from ltlplan.geometry import Obstacle
    >>> aps, m = label_matrix([Obstacle("t", ((0.0, 0.0),), 0.5, 1.0)], [], [[0.5, 0], [3, 0]])
    >>> aps, m.tolist()
    (['obs', 't'], [[True, True], [False, False]])
    """
    pts = _as_points(points)
    sparse = label_sets_sparse(obstacles, regions, pts, relaxed)
    aps = sorted(sparse)
    matrix = np.zeros((len(pts), len(aps)), dtype=bool)
    for k, ap in enumerate(aps):
        matrix[sparse[ap], k] = True
    return aps, matrix


def labels_at(obstacles, regions, points, relaxed: bool = False) -> list[tuple[str, ...]]:
    """Return, for each point, the sorted tuple of APs that hold there."""
    aps, mat = label_matrix(obstacles, regions, points, relaxed)
    return [tuple(ap for ap, on in zip(aps, row) if on) for row in mat]

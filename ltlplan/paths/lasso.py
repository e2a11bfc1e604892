"""The one path value: a lasso of waypoints as every consumer reads it.

A plan's waypoints form a lasso: from the ``start``, the ``prefix``, then the ``cycle`` (the
suffix) flown ``laps`` times, then the ending's way ``home``. :class:`LassoPath` holds those
parts and answers what the verification, the path follower, the ending, the mission files and
the simulator ask of them: whether the cycle recurs (a cycle of one distinct point is
hovering there: no lap to fly), the vertices in flying order, the polyline with the vertex
that opens its last lap, one lap as the verification numbers its legs, its length and its
labels.

Plans, replans and endings expose their path through :class:`HasPath`.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from ltlplan.spec.automaton import Automaton
    from ltlplan.workspace import Workspace

__all__ = ["HasPath", "LassoPath", "Planned", "dedupe"]

Point2 = tuple[float, float]
Letter = frozenset[str]


def _point(p) -> Point2:
    """The point as floats: (x, y), or (x, y, z) for a point of three (a 3-D path's)."""
    if len(p) == 3:
        return (float(p[0]), float(p[1]), float(p[2]))
    return (float(p[0]), float(p[1]))


def dedupe(points: Iterable, marks: Sequence[int] = ()) -> tuple[list[Point2], list[int]]:
    """Return the points (as float pairs) without consecutive repeats, and where each index
    of ``marks`` went.

    >>> dedupe([(0, 0), (0, 0), (1, 0), (1, 0)], [1, 3])
    ([(0.0, 0.0), (1.0, 0.0)], [0, 1])
    """
    pts = [_point(p) for p in points]
    kept = [k == 0 or pts[k] != pts[k - 1] for k in range(len(pts))]
    count = list(itertools.accumulate(kept))  # points kept up to each index, itself included
    return [p for p, keep in zip(pts, kept, strict=True) if keep], [count[m] - 1 for m in marks]


@dataclass(frozen=True)
class LassoPath:
    """A lasso path: ``start`` (None: wherever the flight is, as for an ending), ``prefix``,
    the ``cycle`` flown ``laps`` times when it recurs, then the way ``home`` (an ``rtl``
    ending's points after the last waypoint, ending at home). Points are (x, y) floats in
    local metres, kept as given (repeats too: the verification numbers legs over them); on a
    3-D site's path (:meth:`of` with ``z``) all of them are (x, y, z), z above the ground.

    >>> p = LassoPath((0, 0), ((1, 0),), ((2, 0), (2, 1)), laps=2, home=((0, 1),))
    >>> p.recurs, p.vertices()
    (True, [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (2.0, 0.0), (2.0, 1.0), (2.0, 0.0), \
(0.0, 1.0)])
    >>> p.lap()
    [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (2.0, 0.0)]
    >>> round(p.length(), 3)
    8.236
    """

    start: Point2 | None = None
    prefix: tuple[Point2, ...] = ()
    cycle: tuple[Point2, ...] = ()
    laps: int = 1
    home: tuple[Point2, ...] = ()

    def __post_init__(self) -> None:
        if self.start is not None:
            object.__setattr__(self, "start", _point(self.start))
        for key in ("prefix", "cycle", "home"):
            object.__setattr__(self, key, tuple(_point(p) for p in getattr(self, key)))

    @classmethod
    def of(cls, waypoints: Sequence, start=None, laps: int = 1, z: bool = False) -> LassoPath:
        """Return the path of waypoints (anything with ``x``, ``y`` and ``phase``, ``prefix``
        ones first, then ``suffix`` ones) from ``start``; ValueError for another phase or
        order. With ``z`` the points are (x, y, z) from each waypoint's ``z`` (a 3-D plan's:
        ``start`` then is (x, y, z) too); without, the plan view as every 2-D reader takes it.

        >>> from ltlplan.paths.waypoints import Waypoint
        >>> LassoPath.of([Waypoint(1, 0, (), "prefix"), Waypoint(2, 0, (), "suffix")]).cycle
        ((2.0, 0.0),)
        >>> LassoPath.of([Waypoint(2, 0, (), "suffix", z=5.0)], (2, 0, 1), z=True).length()
        4.0
        """
        phases = [w.phase for w in waypoints]
        bad = sorted(set(phases) - {"prefix", "suffix"})
        if bad:
            raise ValueError(f"waypoint phase must be 'prefix' or 'suffix', got {bad}")
        n = phases.count("prefix")
        if "suffix" in phases[:n]:
            raise ValueError("the prefix waypoints must all come before the suffix waypoints")
        xy = [(w.x, w.y, w.z) if z else (w.x, w.y) for w in waypoints]
        return cls(start, tuple(xy[:n]), tuple(xy[n:]), laps)

    @property
    def recurs(self) -> bool:
        """True when the cycle holds two distinct points or more: a loop to fly round (one
        distinct point is hovering there)."""
        return len(set(self.cycle)) > 1

    def deduped(self) -> LassoPath:
        """The same path with consecutive repeats dropped within each part."""
        return LassoPath(self.start, tuple(dedupe(self.prefix)[0]), tuple(dedupe(self.cycle)[0]),
                         self.laps, tuple(dedupe(self.home)[0]))

    def _laps(self, laps: int | None) -> int:
        return self.laps if laps is None else laps

    def order(self, laps: int | None = None, close: bool = True) -> list[int]:
        """Return the indices into ``prefix + cycle`` of the vertices flown after the start,
        in order: the prefix, the cycle ``laps`` times (default: the path's) when it recurs,
        else once, and back to its first point when ``close`` and it recurs.

        >>> LassoPath((0, 0), ((1, 0),), ((2, 0), (2, 1))).order(laps=2)
        [0, 1, 2, 1, 2, 1]
        """
        n, m = len(self.prefix), len(self.cycle)
        loop = list(range(n, n + m))
        if not self.recurs:
            return list(range(n)) + loop
        return list(range(n)) + loop * self._laps(laps) + ([n] if close else [])

    def _head(self) -> list[Point2]:
        return [] if self.start is None else [self.start]

    def vertices(self, laps: int | None = None, close: bool = True) -> list[Point2]:
        """Return the vertices flown, repeats kept: the start, the points of :meth:`order`,
        then the way home."""
        points = self.prefix + self.cycle
        return self._head() + [points[i] for i in self.order(laps, close)] + list(self.home)

    def polyline(self, laps: int | None = None) -> tuple[np.ndarray, int | None]:
        """Return the polyline flown ((N, 2), consecutive repeats dropped) and the vertex
        opening its last lap (None when the cycle does not recur): :meth:`vertices`, with
        a hovering cycle as its one point.

        >>> pts, lap = LassoPath((0, 0), ((1, 0),), ((2, 0), (2, 1)), laps=2).polyline()
        >>> pts.tolist(), lap
        ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 0.0], [2.0, 1.0], [2.0, 0.0]], 4)
        """
        laps = self._laps(laps)
        lap = (len(self._head()) + len(self.prefix) + (laps - 1) * len(self.cycle)
               if self.recurs else None)
        pts, marks = dedupe(self.vertices(laps), [] if lap is None else [lap])
        dim = len(pts[0]) if pts else 2
        return np.asarray(pts, dtype=float).reshape(-1, dim), (marks[0] if marks else None)

    def lap(self) -> list[Point2]:
        """Return one lap as the verification reads it: the start, the prefix, the cycle and
        back to its first point (a hovering cycle's point twice), repeats kept; leg ``k``
        runs from point ``k`` to point ``k + 1``. ValueError without a cycle."""
        if not self.cycle:
            raise ValueError("a lasso needs at least one suffix point")
        return self._head() + list(self.prefix) + list(self.cycle) + [self.cycle[0]]

    def length(self, laps: int | None = None) -> float:
        """Return the length (metres) of the polyline flown."""
        pts, _ = self.polyline(laps)
        if len(pts) < 2:
            return 0.0
        if pts.shape[1] == 2:  # the plane's sum, to the last bit as before
            return float(np.hypot(*np.diff(pts, axis=0).T).sum())
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())

    def labels(self, ws: Workspace, relaxed: bool = False, laps: int | None = None
               ) -> list[tuple[str, ...]]:
        """Return the sorted APs at each vertex of :meth:`polyline` on the site ``ws`` (the
        obstacles with their physical radii when ``relaxed``)."""
        from ltlplan.geometry import labels_at

        return labels_at(ws.obstacles, ws.regions, self.polyline(laps)[0], relaxed=relaxed)

    def letters(self, ws: Workspace, relaxed: bool = False, inflate: float = 0.0
                ) -> tuple[list[Letter], list[Letter]]:
        """Return the exact lasso word of the path on ``ws``: (prefix letters, cycle letters),
        as :func:`ltlplan.paths.verify.lasso_letters` reads them."""
        # verify reads this module's lap; importing it here keeps the value free of it
        from ltlplan.paths.verify import lasso_letters

        if self.start is None:
            raise ValueError("the letters of a path need its start")
        return lasso_letters(ws, self.start, self.prefix, self.cycle, relaxed, inflate)


class HasPath(Protocol):
    """Anything that holds a path value: a plan, a replan, an ending (whose path is its way
    home alone)."""

    @property
    def path(self) -> LassoPath:
        """The path value."""
        ...


class Planned(HasPath, Protocol):
    """A plan or a replan: its path, whether its labels are read with physical radii, and
    what its word is verified against (a formula's text or an automaton; None: nothing)."""

    @property
    def relaxed(self) -> bool:
        """True when the labels are read with the obstacles' physical radii."""
        ...

    @property
    def formula(self) -> Automaton | str | None:
        """The formula (text) or the automaton the path's word is judged by."""
        ...

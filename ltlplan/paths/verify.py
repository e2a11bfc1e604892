"""Verifying a continuous path against the site itself: its exact label word, its clearance.

The path is a polyline; its label word and its distances to every obstacle are computed in
closed form, never by sampling (:mod:`ltlplan.geometry.intervals`), with the site's shapes,
its APs and the radii in force. :func:`verify_lasso` puts the word (judged by the automaton
or by Spot, :func:`word_accepted`) and the clearance together.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TypeVar

import numpy as np
import shapely

from ltlplan.geometry.intervals import Legs, closest_approach, label_runs, zone_entries
from ltlplan.geometry.labels import shrunk_shape, tube_regions
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.lasso import LassoPath
from ltlplan.spec.automaton import Automaton
from ltlplan.workspace import Workspace

V = TypeVar("V", bound="Verification")  # a verification class: 2-D, or 3-D's subclass

__all__ = [
    "Clearance", "MarginEntry", "Verification", "lasso_letters", "letter_runs",
    "margin_entries", "path_clearance", "path_letters", "region_depths", "verify_lasso",
    "word_accepted",
]

Letter = frozenset[str]
Point2 = tuple[float, float]


# ================================================================ the label word


def _runs(ws: Workspace, points, closed: bool, relaxed: bool, inflate: float,
          read_end: bool) -> list[tuple[Letter, float]]:
    return label_runs(Legs(points, closed), ws.obstacles, ws.regions, ws.aps, relaxed, inflate,
                      read_end)


def letter_runs(ws: Workspace, points, closed: bool = False, relaxed: bool = False,
                inflate: float = 0.0) -> list[tuple[Letter, float]]:
    """Return the label word along the polyline as runs ``(letter, metres)``, repeated
    letters collapsed: each run's letter and the length of path it holds on (0 for a touch).

    ``closed`` adds the leg from the last point back to the first; the first point is then
    read once, at the start (repeats are not collapsed across that seam).

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "regions": [{"name": "g", "rect": {"min": [1, 0], "max": [2, 2]}}]})
    >>> [(sorted(a), m) for a, m in letter_runs(ws, [(0, 1), (4, 1)])]
    [([], 1.0), (['g'], 1.0), ([], 2.0)]
    """
    return _runs(ws, points, closed, relaxed, inflate, read_end=True)


def path_letters(ws: Workspace, points, closed: bool = False, relaxed: bool = False,
                 inflate: float = 0.0) -> list[Letter]:
    """Return the exact label word along the polyline, repeated letters collapsed.

    A letter is the set of APs that hold at a point, as
    :func:`~ltlplan.geometry.labels.labels_at` gives them (obstacle APs strictly within the
    radius in force, ``obs`` their union, regions inside their closed shape), with every
    obstacle's radius plus ``inflate``. A path grazing a closed region gets its letter even
    for a single point; ``closed`` as in :func:`letter_runs`.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "t", "center": [2, 1], "radius": 0.5}]})
    >>> [sorted(a) for a in path_letters(ws, [(0, 1), (4, 1)])]
    [[], ['obs', 't'], []]
    >>> [sorted(a) for a in path_letters(ws, [(0, 1.5), (4, 1.5)])]  # tangent: open zone
    [[]]
    """
    return [letter for letter, _ in letter_runs(ws, points, closed, relaxed, inflate)]


def lasso_letters(ws: Workspace, start, prefix, suffix, relaxed: bool = False,
                  inflate: float = 0.0) -> tuple[list[Letter], list[Letter]]:
    """Return the lasso word ``(prefix letters, cycle letters)`` of the path that flies from
    ``start`` through the ``prefix`` points to the ``suffix`` points and then round the
    suffix forever (from its last point back to its first; one suffix point is hovering).

    The convention, so that Spot reads ``prefix; cycle{suffix}`` as the path's collapsed
    infinite word: the prefix letters are read from ``start`` up to, not including, the first
    suffix point; the cycle from that point round the loop, not including the return to it.
    Then a last prefix letter equal to the first cycle letter is dropped (the junction), and
    a last cycle letter equal to the first is dropped (the seam: the loop's end runs on into
    its start), so no letter repeats anywhere in ``prefix (cycle)^omega`` except a cycle of
    one letter, which is the path staying in that letter forever. The prefix may come out
    empty.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "regions": [{"name": "g", "disc": {"center": [3, 1], "radius": 0.5}}]})
    >>> pre, cyc = lasso_letters(ws, (0, 1), [], [(3, 1)])
    >>> [sorted(a) for a in pre], [sorted(a) for a in cyc]
    ([[]], [['g']])
    >>> pre, cyc = lasso_letters(ws, (0, 1), [], [(3, 1), (1, 1)])
    >>> [sorted(a) for a in pre], [sorted(a) for a in cyc]
    ([[]], [['g'], []])
    """
    suffix = [tuple(p[:2]) for p in suffix]
    if not suffix:
        raise ValueError("a lasso needs at least one suffix point")
    head = [tuple(start[:2]), *(tuple(p[:2]) for p in prefix), suffix[0]]
    pre = [a for a, _ in _runs(ws, head, False, relaxed, inflate, read_end=False)]
    cycle = [a for a, _ in _runs(ws, suffix, True, relaxed, inflate, read_end=False)]
    if pre and pre[-1] == cycle[0]:
        pre.pop()
    if len(cycle) > 1 and cycle[-1] == cycle[0]:
        cycle.pop()
    return pre, cycle


# ================================================================ clearance


@dataclass(frozen=True)
class Clearance:
    """The smallest clearance of a path: distance to a core minus the bare safety radius
    (``value``), with the obstacle's name and the leg (segment index in polyline order)
    where it is smallest; and the same against physical radii. ``inf`` and None without
    obstacles."""

    value: float
    obstacle: str | None
    leg: int | None
    physical: float = math.inf
    physical_obstacle: str | None = None
    physical_leg: int | None = None


def path_clearance(ws: Workspace, points, closed: bool = False) -> Clearance:
    """Return the path's :class:`Clearance`: exact segment-to-core distances minus the bare
    safety radius (and minus the physical radius), minimised over legs and obstacles.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "t", "center": [2, 2], "radius": 0.5, "safety_radius": 1}]})
    >>> path_clearance(ws, [(4, 0), (4, 4), (2, 3.5)])
    Clearance(value=0.5, obstacle='t', leg=1, physical=1.0, physical_obstacle='t', physical_leg=1)
    """
    legs = Legs(points, closed)
    names = [o.name for o in ws.obstacles]
    safe = closest_approach(legs, ws.obstacles, [o.safety_radius for o in ws.obstacles],
                            ws.resolution)
    phys = closest_approach(legs, ws.obstacles, [o.radius for o in ws.obstacles],
                            ws.resolution)
    if safe[1] < 0:
        return Clearance(math.inf, None, None)
    return Clearance(safe[0], names[safe[1]], safe[2], phys[0], names[phys[1]], phys[2])


# ================================================================ margins


@dataclass(frozen=True)
class MarginEntry:
    """An obstacle whose bare safety radius a path enters: how deep (safety radius minus the
    smallest distance, metres) and for how long (path length inside it, metres)."""

    obstacle: str
    depth: float
    length: float

    def to_dict(self) -> dict:
        return {"obstacle": self.obstacle, "depth": self.depth, "length": self.length}


def margin_entries(ws: Workspace, points, closed: bool = False) -> list[MarginEntry]:
    """Return, deepest first, every obstacle whose bare safety radius the path enters, with
    its depth and the path length inside (exact: from the capsule intervals).

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "t", "center": [2, 2], "radius": 0.5, "safety_radius": 1}]})
    >>> margin_entries(ws, [(0, 2), (4, 2)])
    [MarginEntry(obstacle='t', depth=1.0, length=2.0)]
    """
    legs = Legs(points, closed)
    obstacles = ws.obstacles
    nearest, length = zone_entries(legs, obstacles, [o.safety_radius for o in obstacles])
    entries = [MarginEntry(o.name, float(o.safety_radius - nearest[j]), float(length[j]))
               for j, o in enumerate(obstacles) if nearest[j] < o.safety_radius]
    return sorted(entries, key=lambda e: (-e.depth, e.obstacle))


# ================================================================ the tube


#: The step (metres) at which :func:`region_depths` samples the path for the depths it
#: reports (a depth read between samples is off by at most half of it); decisions are
#: exact intersections with the shrunk shapes (:func:`shallow_regions`).
DEPTH_STEP = 0.01


def _line(points):
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return shapely.LineString(pts) if len(pts) > 1 else shapely.Point(pts[0])


def _samples(points) -> np.ndarray:
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return pts
    seg = np.hypot(*np.diff(pts, axis=0).T)
    step = max(DEPTH_STEP, float(seg.sum()) / 200_000)
    parts = [pts[:1]]
    for a, b, n in zip(pts[:-1], pts[1:], np.ceil(seg / step).astype(int)):
        t = np.linspace(0.0, 1.0, max(n, 1) + 1)[1:, None]
        parts.append(a + t * (b - a))
    return np.vstack(parts)


def region_depths(ws: Workspace, points, polarity: Mapping[str, int]
                  ) -> dict[str, dict[str, float | None]]:
    """Return, per region AP the formula reads (``polarity``), how deep the polyline enters
    it (``depth``: the largest distance from a path point inside to the region's outside,
    0 when it never enters; null for a region the formula only negates) and how near it
    comes (``clearance``: the least distance, 0 when it enters; null for a region the
    formula only asserts), in metres.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "regions": [{"name": "a", "rect": {"min": [1, 0], "max": [2, 2]}},
    ...                 {"name": "b", "rect": {"min": [3, 1.5], "max": [4, 2]}}]})
    >>> region_depths(ws, [(0, 1), (2.5, 1)], {"a": 1, "b": -1})
    {'a': {'depth': 0.5, 'clearance': None}, 'b': {'depth': None, 'clearance': 0.7071067811865476}}
    """
    line = _line(points)
    pts = None
    out: dict[str, dict[str, float | None]] = {}
    for region in ws.regions:
        sign = polarity.get(region.name)
        if sign is None:
            continue
        geom = region.shape.geometry
        depth = clearance = None
        if sign >= 0:
            pts = _samples(points) if pts is None else pts
            inside = region.shape.contains(pts)
            depth = (float(shapely.distance(shapely.points(pts[inside]), geom.boundary).max())
                     if inside.any() else 0.0)
        if sign <= 0:
            clearance = float(shapely.distance(line, geom))
        out[region.name] = {"depth": depth, "clearance": clearance}
    return out


def shallow_regions(ws: Workspace, start, prefix, suffix, letters, polarity: Mapping[str, int],
                    tube: float) -> tuple[str, ...]:
    """Return the regions the formula only asserts that the robust word ``letters``
    (prefix letters, cycle letters) holds but that the path never enters ``tube`` deep:
    over the cycle for a region of the cycle's letters, else over the whole lap. (The robust
    labels let a region hold by the depth into it and the asserted regions it touches:
    passing from one to the next must stay possible; a visit still needs its own depth.)"""
    if tube <= 0:
        return ()
    cycle = [tuple(p[:2]) for p in suffix]
    lap = _line([tuple(start[:2]), *(tuple(p[:2]) for p in prefix), *cycle, cycle[0]])
    loop = _line([*cycle, cycle[0]])
    in_cycle = set().union(*letters[1])
    held = set().union(*letters[0]) | in_cycle
    out = []
    for region in ws.regions:
        if region.name not in held or polarity.get(region.name) != 1:
            continue
        deep = shrunk_shape(region, tube)
        if not shapely.intersects(loop if region.name in in_cycle else lap, deep.geometry):
            out.append(region.name)
    return tuple(sorted(out))


# ================================================================ the verdict


def word_accepted(automaton_or_formula, prefix: Sequence[Letter], cycle: Sequence[Letter],
                  aps: Sequence[str]) -> bool:
    """Return True when the lasso word ``prefix (cycle)^omega`` satisfies the mission.

    ``automaton_or_formula`` is what a planner holds: an :class:`~ltlplan.spec.automaton.
    Automaton` (judged by its :meth:`~ltlplan.spec.automaton.Automaton.accepts`), or a
    formula, given as text, as a Spot formula, or as anything with a ``formula`` attribute
    (a ``Spec``, a plan result), judged by a fresh Spot automaton with every AP the formula
    reads spelled in every letter (negated where absent: a letter never means "anything"). ``aps`` are the site's APs.

    >>> word_accepted("G !obs & F goal", [frozenset()], [frozenset({"goal"})], ["goal", "obs"])
    True
    """
    if not cycle:
        raise ValueError("a lasso word needs a non-empty cycle")
    target = automaton_or_formula
    while not isinstance(target, (str, Automaton)) and hasattr(target, "formula"):
        target = target.formula
    if isinstance(target, Automaton):
        return target.accepts(prefix, cycle)
    if isinstance(target, str):
        target = spot_tool.parse_formula(target)
    # every AP the formula reads is spelled in every letter; the others cannot change the
    # answer, and spelling hundreds of them makes Spot's word parser the slowest step
    return spot_tool.lasso_word_accepted(target, prefix, cycle, spot_tool.formula_aps(target))


@dataclass(frozen=True)
class Verification:
    """The verdict on a lasso path (see :func:`verify_lasso`).

    ``clearance`` is against bare safety radii, ``physical_clearance`` against physical
    radii (both ``inf`` without obstacles); ``nearest`` and ``leg`` name the obstacle and the
    leg (index in :meth:`LassoPath.lap` order) of the clearance that decides ``ok``: the safety
    one, or for a ``relaxed`` path the physical one. ``letters`` is the lasso word
    (prefix letters, cycle letters) and ``margins`` every safety radius entered, deepest
    first.
    """

    word: bool
    clearance: float
    physical_clearance: float
    nearest: str | None
    leg: int | None
    required: float
    letters: tuple[tuple[Letter, ...], tuple[Letter, ...]]
    margins: tuple[MarginEntry, ...] = ()
    relaxed: bool = False
    path: tuple[Point2, ...] = ()
    nearest_is_line: bool = False
    #: the tube (metres) the word was read with: regions the formula only asserts hold
    #: that deep inside, those it only negates that far around (0: the exact word)
    tube: float = 0.0
    #: per region AP of the formula, how deep the lap enters it and how near it comes
    #: (:func:`region_depths`)
    aps: Mapping[str, Mapping[str, float | None]] = field(default_factory=dict)
    #: the asserted regions the robust word holds but the path never enters ``tube`` deep
    shallow: tuple[str, ...] = ()

    @property
    def deciding_clearance(self) -> float:
        """The clearance that ``ok`` compares with ``required``."""
        return self.physical_clearance if self.relaxed else self.clearance

    @property
    def ok(self) -> bool:
        """True when the word is accepted, every region it needs is entered the tube deep,
        and the deciding clearance is at least ``required``."""
        return (self.word and not self.shallow
                and self.deciding_clearance >= self.required)

    def to_dict(self) -> dict:
        """Return the JSON object: ``word``, ``clearance`` (null without obstacles) and the
        rest, every depth and clearance against bare radii."""
        def num(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {"word": self.word, "clearance": num(self.clearance),
                "physical_clearance": num(self.physical_clearance), "required": self.required,
                "ok": self.ok, "nearest": self.nearest, "leg": self.leg,
                "relaxed": self.relaxed, "margins": [m.to_dict() for m in self.margins],
                "tube": self.tube, "aps": {k: dict(v) for k, v in self.aps.items()},
                "shallow": list(self.shallow)}

    def message(self) -> str:
        """Return one line saying why the path fails (or that it is verified), naming the
        leg and the obstacle."""
        problems = []
        if self.deciding_clearance < self.required and self.leg is not None:
            (x1, y1), (x2, y2) = self.path[self.leg], self.path[self.leg + 1]
            kind = "line" if self.nearest_is_line else "obstacle"
            radius = ("clearance" if self.nearest_is_line else
                      "physical radius" if self.relaxed else "safety radius")
            extra = f" + inflation ({self.required:.2f} m)" if self.required > 0 else ""
            problems.append(
                f"leg {self.leg} ({x1:.6g}, {y1:.6g})->({x2:.6g}, {y2:.6g}) passes "
                f"{self.required - self.deciding_clearance:.2f} m inside {kind} "
                f"{self.nearest}'s {radius}{extra}")
        if not self.word:
            within = f" (regions read {self.tube:.2f} m within)" if self.tube > 0 else ""
            problems.append(f"the path's label word{within} is not accepted by the formula")
        for name in self.shallow:
            deep = self.aps.get(name, {}).get("depth") or 0.0
            problems.append(f"the path enters {name} only {deep:.2f} m deep, less than the "
                            f"{self.tube:.2f} m tube")
        if problems:
            return "; ".join(problems)
        clear = self.deciding_clearance
        shown = f"{clear:.2f} m" if math.isfinite(clear) else "no obstacles"
        return f"verified: the label word is accepted, clearance {shown}"


def verify_lasso(ws: Workspace, automaton_or_formula, start, prefix, suffix,
                 required: float = 0.0, relaxed: bool = False, inflate: float = 0.0,
                 exempt: frozenset[str] = frozenset(), tube: float = 0.0,
                 polarity: Mapping[str, int] | None = None) -> Verification:
    """Return the :class:`Verification` of the lasso path ``start -> prefix -> suffix``,
    the suffix flown round forever (see :func:`lasso_letters`).

    The word is read with the radii in force (physical ones for relaxable obstacles when
    ``relaxed``) plus ``inflate``, and judged by :func:`word_accepted`; clearances are
    measured over one lap (:meth:`LassoPath.lap`) against bare radii and compared with
    ``required`` (the planning inflation). Obstacles named in ``exempt`` (those the formula
    asks to reach) count for the word only. With a ``tube`` and the formula's ``polarity``
    the word is the robust one (:func:`~ltlplan.geometry.labels.tube_regions`: a region the
    formula only asserts holds ``tube`` deep inside, one it only negates ``tube`` around
    it), and each asserted region it holds must be entered ``tube`` deep
    (:func:`shallow_regions`), so that every flight within the tube reads an accepted word.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "t", "center": [2, 1.2], "radius": 0.3, "safety_radius": 0.9}],
    ...     "regions": [{"name": "g", "rect": {"min": [3, 0], "max": [4, 1]}}]})
    >>> v = verify_lasso(ws, "G !obs & F g", (0.5, 0.5), [], [(3.5, 0.5)])
    >>> v.ok, v.message()
    (False, "leg 0 (0.5, 0.5)->(3.5, 0.5) passes 0.20 m inside obstacle t's safety radius; \
the path's label word is not accepted by the formula")
    """
    polarity = {} if polarity is None else dict(polarity)
    read = ws if tube <= 0 else replace(ws, regions=tube_regions(ws.regions, polarity, tube))
    pre, cycle = lasso_letters(read, start, prefix, suffix, relaxed, inflate)
    word = word_accepted(automaton_or_formula, pre, cycle, ws.aps)
    shallow = shallow_regions(ws, start, prefix, suffix, (pre, cycle), polarity, tube)
    if word and shallow:
        # a region reached into across a shared edge needs its own depth only where the
        # word needs it: read it by its own depth alone, and keep it if that fails
        def needed(name: str) -> bool:
            own = replace(ws, regions=tube_regions(ws.regions, polarity, tube,
                                                   frozenset({name})))
            return not word_accepted(automaton_or_formula,
                                     *lasso_letters(own, start, prefix, suffix, relaxed,
                                                    inflate), ws.aps)
        shallow = tuple(name for name in shallow if needed(name))
    path = LassoPath(start, tuple(prefix), tuple(suffix)).lap()
    kept = tuple(o for o in ws.obstacles if o.name not in exempt)
    clear = path_clearance(replace(ws, obstacles=kept) if exempt else ws, path)
    return verification_of(Verification, ws, clear, relaxed, word=word,
                           required=float(required), letters=(tuple(pre), tuple(cycle)),
                           margins=tuple(margin_entries(ws, path)), path=tuple(path),
                           tube=float(tube), aps=region_depths(ws, path, polarity),
                           shallow=shallow)


def verification_of(cls: type[V], ws: Workspace, clear: Clearance, relaxed: bool,
                    **fields) -> V:
    """Return the verification ``cls`` (2-D or 3-D) of a path whose clearance is ``clear``:
    the obstacle and leg that decide it (the physical radii's when ``relaxed``), whether
    that obstacle is a line, and the other ``fields`` as given."""
    name, leg = ((clear.physical_obstacle, clear.physical_leg) if relaxed
                 else (clear.obstacle, clear.leg))
    lines = {o.name for o in ws.obstacles if o.is_line}
    return cls(clearance=clear.value, physical_clearance=clear.physical, nearest=name,
               leg=leg, relaxed=relaxed, nearest_is_line=name in lines, **fields)

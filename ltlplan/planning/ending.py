"""How a mission ends: the way home planned through the grid, or landing or loitering at the
last waypoint, each kept only where it keeps the plan's clearance and what the formula needs.

A mission flies the plan's prefix, then its suffix ``laps`` times, then its ending. The judged
word is the whole finite mission (its waypoints' letters, the way home's letters) followed by
hovering at the end point forever, and it is judged by (:meth:`_Judge.judge_whole`):

- the whole formula, when it is one a finite flight can satisfy (syntactically a
  persistence: ``F a``, ``F G a``, ``!b U a``) and the mission ending by hovering at its last
  waypoint does satisfy it;
- else (a recurrence, ``G F span1``, which the laps carry) its invariants: the top-level
  ``G`` conjuncts in Spot's safety class (``G !obs``, ``G (a -> X !b)``).

- ``rtl``: the way home is searched as the plan is, through the product of the grid (at the
  plan's resolution, starting at the last waypoint of the final lap, the radii grown by the
  clearance kept) and the automaton of what is judged and ``F G`` home's cell, started in the
  states the mission's word leaves it in, by the plan's own lasso search; its prefix is
  shortened to few waypoints without giving up the clearance or the invariants, and the whole
  mission's word is judged again. It is flown before the RTL item, so that the autopilot's
  own straight return starts at home.
- ``land`` and ``loiter`` happen at the last waypoint, when hovering there keeps what is
  judged.

The clearance kept is the inflation beyond every radius in force (safety radii, physical ones
for a possibly feasible plan) of the obstacles the plan's verification keeps clear of, but
never more than the plan's own path keeps: an ending never makes the mission less safe than
its plan. ``auto`` takes ``rtl`` when it keeps them, else landing at the last waypoint (with a
warning saying why); an explicit ending that does not keep them is refused, naming the cause.
With no ending to write, the ending is ``none`` and no mission file is written
(:meth:`Ending.check_writable`): never an unlimited loiter as a substitute.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cache
from typing import TYPE_CHECKING

import numpy as np
import shapely

from ltlplan import robustness
from ltlplan.exceptions import InputError
from ltlplan.geometry import OBS, Rect, Region
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.lasso import LassoPath, dedupe
from ltlplan.paths.verify import path_clearance, path_letters
from ltlplan.paths.waypoints import greedy_shortcut, has_z
from ltlplan.planning.attempt import backend_for, targets_of
from ltlplan.spec.automaton import buchi
from ltlplan.synth.search import find_lasso
from ltlplan.transys.grid import build_grid, cell_of, label_polarity

if TYPE_CHECKING:
    from ltlplan.planning.result import PlanResult

ENDINGS = ("auto", "rtl", "land", "loiter")
_SHORTCUT_CHUNK = 16  # shortcut candidates judged per call
#: The AP the way home's formula names the home cell by (see :func:`_home_ap`).
HOME_AP = "home_cell"


@dataclass(frozen=True)
class Ending:
    """The ending a mission file writes.

    ``kind`` is ``rtl``, ``land`` or ``loiter`` (what is written: the one ``requested``, or
    the one ``auto`` chose), or ``none`` when no ending keeps the conditions or the requested
    one does not (no mission file may then be written: :meth:`check_writable`);
    ``waypoints`` the way home after the last waypoint, ending at home (local metres, ``rtl``
    only); ``clearance`` the least distance from the ending (the way home, or the end point)
    to an obstacle minus its radius in force (None without obstacles); ``note`` one sentence
    saying what the ending keeps; ``warnings`` say why ``auto`` did not take rtl, or why the
    requested ending was refused.
    """

    kind: str
    waypoints: tuple[tuple[float, float], ...] = ()
    clearance: float | None = None
    note: str = ""
    requested: str = ""
    warnings: tuple[str, ...] = ()
    #: a 3-D plan's way home: each of ``waypoints``' altitude (m above ground), else ()
    heights: tuple[float, ...] = ()

    def to_dict(self) -> dict:
        """Return ``{kind, clearance, note}`` (and ``heights`` on a 3-D way home), the
        ``ending`` of ``plan --json``.

        >>> Ending("rtl", clearance=0.5, note="n").to_dict()
        {'kind': 'rtl', 'clearance': 0.5, 'note': 'n'}
        """
        out = {"kind": self.kind, "clearance": self.clearance, "note": self.note}
        if self.heights:  # a 3-D way home: each point's altitude
            out["heights"] = list(self.heights)
        return out

    def check_writable(self, path) -> None:
        """Raise :class:`~ltlplan.exceptions.InputError` (exit 2) naming what breaks when
        no ending can be written (``kind`` ``none``).

        >>> Ending("land").check_writable("m.plan")
        """
        if self.kind == "none":
            raise InputError(f"{path}: not written: {self.warnings[0]}")

    @property
    def path(self) -> LassoPath:
        """What the ending flies after the mission's last waypoint, as a path value: no start
        (it goes on from there) and no lasso, only the way ``home`` (``rtl``; none else).

        >>> Ending("rtl", ((0.0, 0.0),)).path.home, Ending("land").path.home
        (((0.0, 0.0),), ())
        """
        return LassoPath(home=self.waypoints if self.kind == "rtl" else ())


def inflation_of(result: PlanResult) -> float:
    """Return the inflation the plan was made with: the result's own ``inflate`` when it
    reports one, else :func:`ltlplan.robustness.inflation` of its workspace."""
    value = getattr(result, "inflate", None)
    return float(value) if value is not None else robustness.inflation(result.workspace)


class _Judge:
    """What an ending is judged against: clearance, letters and the formula's invariants."""

    def __init__(self, result: PlanResult, inflate: float) -> None:
        ws = result.workspace
        self.ws = ws
        #: a 3-D plan (waypoints with z): letters and clearances in 3-D, no way home yet
        self.three = has_z(getattr(result, "waypoints", ()))
        self.relaxed = bool(result.relaxed)
        self.inflate = float(inflate)
        self.aps = tuple(result.aps)
        self.formula = spot_tool.parse_formula(result.formula)
        self.aps_named = frozenset(spot_tool.formula_aps(self.formula))
        found = spot_tool.invariants(self.formula)
        self.invariant_text = " & ".join(str(g) for g, _ in found)
        self.invariant = spot_tool.conjunction(*(g for g, _ in found)) if found else None
        #: what an ending is judged by: the invariants, or (:meth:`judge_whole`) the formula
        self.judged, self.judged_text = self.invariant, self.invariant_text
        state = [g for g, prop in found if prop]
        self.state = spot_tool.conjunction(*state) if state else None
        # where the clearance holds no obstacle AP does: only these regions can break it
        named = set(spot_tool.formula_aps(self.state)) if state else set()
        self.state_regions = [r for r in ws.regions if r.name in named]
        self.targets = targets_of(ws.obstacles, spot_tool.polarities(self.formula))
        # the clearance is kept from what the plan's verification keeps it from: not from
        # the obstacles the formula lets the flight reach
        self.kept = tuple(o for o in ws.obstacles if o.name not in self.targets)
        self.kept_ws = replace(ws, obstacles=self.kept)
        self.keep_out = np.array([o.keep_out(self.relaxed) for o in self.kept])
        self.geoms = [o.geometry for o in self.kept]
        self.step = ws.resolution / 4
        self.radius_name = "physical radius" if self.relaxed else "safety radius"
        # the way home is searched where the plan was: at its (refined) resolution
        self.resolution = float((getattr(result, "grid", None) or {}).get("resolution",
                                                                          ws.resolution))

    def clearances(self, points: Sequence[tuple[float, float]]) -> np.ndarray:
        """Per obstacle, the least distance from the polyline (or point) minus the radius."""
        if self.three:
            from ltlplan.geometry.solids import solid_of

            pts = np.asarray(points, dtype=float).reshape(-1, 3)
            legs = list(itertools.pairwise(pts)) or [(pts[0], pts[0])]
            return np.array([min(solid_of(o).segment_distance(a, b) for a, b in legs)
                             for o in self.kept]) - self.keep_out
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        geom = shapely.points(pts[0]) if len(pts) == 1 else shapely.linestrings(pts)
        return np.array([shapely.distance(geom, g) for g in self.geoms]) - self.keep_out

    @cache  # noqa: B019 - one judge per ending, a handful of margins
    def zones(self, required: float) -> shapely.STRtree:
        """A tree of the obstacles' boxes grown by their radius and ``required``."""
        boxes = [shapely.box(*(np.add(o.core_box, (-r - required, -r - required,
                                                   r + required, r + required))))
                 for o, r in zip(self.kept, self.keep_out, strict=True)]
        return shapely.STRtree(boxes)

    def clearance(self, points) -> float | None:
        """The least exact distance from the polyline to an obstacle minus its radius in
        force (:func:`~ltlplan.paths.verify.path_clearance`); None without obstacles."""
        if self.three:
            from ltlplan.paths.verify3d import path_clearance3d

            c = path_clearance3d(self.kept_ws, points)
        else:
            c = path_clearance(self.kept_ws, points)
        value = c.physical if self.relaxed else c.value
        return None if math.isinf(value) else float(value)

    def letters(self, points: Sequence[tuple[float, float]]) -> list[tuple[str, ...]]:
        """The exact letters along a polyline (:func:`~ltlplan.paths.verify.path_letters`),
        repeats collapsed."""
        if self.three:
            from ltlplan.paths.verify3d import path_letters3d

            return [tuple(sorted(a)) for a in path_letters3d(self.ws, points,
                                                             relaxed=self.relaxed)]
        return [tuple(sorted(a)) for a in path_letters(self.ws, points, relaxed=self.relaxed)]

    def letter_ok(self, letter) -> bool:
        """True when one letter satisfies the propositional invariants."""
        return self.state is None or _accepts(str(self.state), (), (tuple(letter),), self.aps)

    def judge_whole(self, word) -> bool:
        """Judge endings by the whole formula when it is one a finite flight then hovering
        satisfies (syntactically a persistence: ``F G a``, ``F a``, ``!b U a``, no ``G F``)
        and ``word`` (the mission's, up to its last waypoint) then hovering there does;
        else by the invariants (a recurrence, carried by the laps). Return whether the
        whole formula is judged."""
        if self.formula.is_syntactic_persistence() and self.satisfies(word, word[-1]):
            self.judged, self.judged_text = self.formula, str(self.formula)
            return True
        return False

    def keeps(self, word, end_letter) -> bool:
        """True when ``word`` then ``end_letter`` forever satisfies what endings are judged
        by (the invariants, or the whole formula: :meth:`judge_whole`)."""
        if self.judged is None:
            return True
        return _accepts(str(self.judged), tuple(map(tuple, word)), (tuple(end_letter),),
                        self.aps)

    def satisfies(self, word, end_letter) -> bool:
        """True when ``word`` then ``end_letter`` forever satisfies the whole formula."""
        return _accepts(str(self.formula), tuple(map(tuple, word)), (tuple(end_letter),),
                        self.aps)

    def nearest(self, points) -> tuple[str, float]:
        """The obstacle nearest the polyline, and its clearance."""
        c = self.clearances(points)
        k = int(np.argmin(c))
        return self.kept[k].name, float(c[k])


@cache
def _accepts(formula: str, prefix: tuple, cycle: tuple, aps: tuple) -> bool:
    return spot_tool.lasso_word_accepted(spot_tool.parse_formula(formula), prefix, cycle, aps)


def _mission_points(result: PlanResult, laps: int, home) -> list[tuple[float, float]]:
    """The mission's polyline up to the last waypoint of its final lap: home, the prefix,
    the suffix ``laps`` times (once when it is a single point); a 3-D plan's in (x, y, z),
    from the start's height."""
    if has_z(result.waypoints):
        start = (*home[:2], result.workspace.start3[2])
        return dedupe(LassoPath.of(result.waypoints, start, laps, z=True
                                   ).vertices(close=False))[0]
    return dedupe(LassoPath.of(result.waypoints, home, laps).vertices(close=False))[0]


def _keep(judge: _Judge, segs, required: float) -> np.ndarray:
    """Per segment, whether it keeps ``required`` beyond every obstacle's radius (exact
    distances, for the pairs whose boxes meet only)."""
    ok = np.ones(len(segs), dtype=bool)
    if not judge.geoms:
        return ok
    seg_idx, ob_idx = judge.zones(required).query(segs)
    near = shapely.distance(segs[seg_idx], np.asarray(judge.geoms, dtype=object)[ob_idx])
    bad = near < judge.keep_out[ob_idx] + required
    ok[seg_idx[bad]] = False
    return ok




def _home_ap(aps) -> str:
    """Return an AP name for the home cell that the site does not use.

    >>> _home_ap(["home_cell", "obs"])
    'home_cell_'
    """
    name = HOME_AP
    while name in aps:
        name += "_"
    return name


def _way_formula(judge: _Judge, home_ap: str, invariants: bool = True) -> str:
    """Return the formula the way home is searched for: what endings are judged by (the
    invariants or the whole formula; without ``invariants``: only ``G !obs``), and reaching
    the home cell to stay there."""
    reach = f"F G {home_ap}"
    if not invariants:
        return f"G !{OBS} & {reach}"
    return reach if judge.judged is None else f"({judge.judged}) & {reach}"


def _way_site(judge: _Judge, start_xy, home_xy, required: float, home_ap: str):
    """Return the site the way home is searched on: the judged one at the plan's
    resolution with conservative labels, starting at ``start_xy``, its obstacles' radii grown by ``required`` (but
    those the formula asks to reach) and the cell of ``home_xy`` as the region ``home_ap``."""
    ws, res = judge.ws, judge.resolution
    # whole squares label the cells even where the site asks for centre labels: a move
    # between two cells then keeps what both keep, and the way home is safe as searched
    site = replace(ws, resolution=res, labels="conservative",
                   start=(float(start_xy[0]), float(start_xy[1]), ws.start[2]))
    home = cell_of(site, *home_xy)
    nx = site.shape[0]
    x0, y0 = ws.bounds[0] + (home % nx) * res, ws.bounds[1] + (home // nx) * res
    cell = Region(home_ap, Rect((x0, y0), (x0 + res, y0 + res)))
    return robustness.inflated(replace(site, regions=(*ws.regions, cell)), required,
                               keep=judge.targets)


def _grid_way(judge: _Judge, start_xy, home_xy, required: float, invariants: bool = True,
              optimistic: bool = False, word=None):
    """Return the cell centres of the cheapest way from ``start_xy`` to the cell of
    ``home_xy`` that keeps ``required`` and the invariants, or None: the prefix of the
    optimal lasso of the product of the grid (:func:`_way_site`, labelled as the plan's,
    or with ``optimistic`` as favourably as any point of a cell allows: a way then to be
    verified) and the automaton of :func:`_way_formula` (of ``invariants``), by the plan's
    own search (:func:`~ltlplan.synth.search.find_lasso`). With ``word`` (the mission's
    letters up to its last point) the automaton starts where the mission leaves it
    (:meth:`~ltlplan.spec.automaton.Automaton.resumed`): the way keeps what the flight
    already owes (``G (photo -> G !yard)`` once the photo is taken). From a 3-D start
    (x, y, z) to a 3-D home the way is searched on voxels (:func:`_way_site3`), its points
    the voxels' centres (x, y, z)."""
    home_ap = _home_ap(judge.ws.aps)
    formula = spot_tool.parse_formula(_way_formula(judge, home_ap, invariants))
    automaton = buchi(formula)
    if word is not None:
        states = automaton.flown_states(word)
        if not states:
            return None
        automaton = automaton.resumed(states)
    three = len(start_xy) == 3  # a 3-D plan's way: on voxels, from (x, y, z) to (x, y, z)
    site = (_way_site3 if three else _way_site)(judge, start_xy, home_xy, required, home_ap)
    polarity = spot_tool.polarities(formula)
    if optimistic:
        polarity = {ap: -sign for ap, sign in label_polarity(site, polarity).items()}
    if three:
        from ltlplan.transys.grid3d import build_grid3d

        grid = build_grid3d(site, judge.relaxed, polarity)
    else:
        grid = build_grid(site, judge.relaxed, polarity)
    lasso, _, _ = find_lasso(backend_for(grid.num_cells, automaton.num_states), grid,
                             automaton)
    if lasso is None:
        return None
    cells = np.asarray([*lasso.prefix, lasso.suffix[0]], dtype=np.int64) // automaton.num_states
    return [tuple(c) for c in (grid.points(cells) if three else grid.centers(cells)).tolist()]


def _box_samples(p: np.ndarray, qs: np.ndarray, counts: np.ndarray, box):
    """Return (segment, index, point) of the samples in ``box`` (closed) of the segments
    from ``p`` to the rows of ``qs``, sampled as :func:`~ltlplan.geometry.segment_samples`
    does (``counts`` points each, the same arithmetic, so the same points), computing only
    the samples of the span the box clips from each segment, two more either side for the
    rounding of the clip: the box test itself decides, as ``segment_samples`` then
    :func:`~ltlplan.geometry.label_sets_sparse` would."""
    d = qs - p
    lo, hi = np.zeros(len(qs)), np.ones(len(qs))
    with np.errstate(divide="ignore", invalid="ignore"):
        for a in (0, 1):
            t0, t1 = (box[a] - p[a]) / d[:, a], (box[a + 2] - p[a]) / d[:, a]
            flat = d[:, a] == 0
            within = box[a] <= p[a] <= box[a + 2]
            lo = np.maximum(lo, np.where(flat, -np.inf if within else np.inf,
                                         np.minimum(t0, t1)))
            hi = np.minimum(hi, np.where(flat, np.inf if within else -np.inf,
                                         np.maximum(t0, t1)))
    last = counts - 1
    k0 = np.maximum(0, np.floor(np.clip(lo, -1, 2) * last).astype(np.int64) - 2)
    k1 = np.minimum(last, np.ceil(np.clip(hi, -1, 2) * last).astype(np.int64) + 2)
    span = np.maximum(0, k1 - k0 + 1)
    seg = np.repeat(np.arange(len(qs)), span)
    k = k0[seg] + np.arange(len(seg)) - np.repeat(np.cumsum(span) - span, span)
    pts = p + (k / last[seg])[:, None] * (qs[seg] - p)
    held = ((pts[:, 0] >= box[0]) & (pts[:, 1] >= box[1]) & (pts[:, 0] <= box[2])
            & (pts[:, 1] <= box[3]))
    return seg[held], k[held], pts[held]


def _letters_ok(judge: _Judge, p, qs: np.ndarray) -> np.ndarray:
    """Per segment from ``p`` to a row of ``qs``: do the letters of its samples (at most
    ``judge.step`` apart, ends included) satisfy the propositional invariants?

    Each region is tested on the samples in its own box only; a sample in none has the
    empty letter."""
    p = np.asarray(p, dtype=float)
    # as segment_samples: the ends and at most step apart
    counts = np.maximum(2, np.ceil(np.hypot(*(qs - p).T) / judge.step).astype(int) + 1)
    starts = np.cumsum(counts) - counts
    regions = sorted(judge.state_regions, key=lambda r: r.name)
    hits = []
    for r in regions:
        seg, k, pts = _box_samples(p, qs, counts, r.shape.bounds)
        hits.append((starts[seg] + k)[r.shape.contains(pts)] if len(pts) else seg)
    ok = np.ones(len(qs), dtype=bool)
    held = np.unique(np.concatenate(hits))
    owner = np.searchsorted(starts, held, side="right") - 1
    if len(held):
        found = np.zeros((len(held), len(regions)), dtype=bool)
        for b, h in enumerate(hits):
            found[np.searchsorted(held, h), b] = True
        rows, inverse = np.unique(found, axis=0, return_inverse=True)
        good = np.array([judge.letter_ok([r.name for r, on in zip(regions, row, strict=True)
                                          if on]) for row in rows], dtype=bool)
        ok[owner[~good[inverse.ravel()]]] = False
    if not judge.letter_ok(()):  # a sample in no region breaks the invariants
        ok &= np.bincount(owner, minlength=len(qs)) == counts
    return ok


def _segments_ok(judge: _Judge, p, qs: np.ndarray, required: float,
                 avoid: shapely.STRtree | None = None) -> np.ndarray:
    """Per end point in ``qs``: does the segment from ``p`` keep ``required`` and letters
    that satisfy the propositional invariants, and meet none of the shapes in ``avoid``?"""
    segs = shapely.linestrings(np.stack([np.broadcast_to(p, qs.shape), qs], axis=1))
    ok = _keep(judge, segs, required)
    if avoid is not None:
        ok[avoid.query(segs, predicate="intersects")[0]] = False
    if judge.state is not None and judge.state_regions:
        ok &= _letters_ok(judge, p, qs)
    return ok


def _shorten(judge: _Judge, points: list, required: float, avoid=None) -> list:
    """Return ``points`` with the ones a straight segment can skip removed (greedy, from
    each kept point to the farthest point before the first one it cannot reach), no
    shortcut meeting a shape of ``avoid`` (an STRtree)."""
    pts = np.asarray(points, dtype=float)
    keep = greedy_shortcut(len(pts), lambda i, js: _segments_ok(judge, pts[i], pts[js], required,
                                                                avoid),
                           chunk=_SHORTCUT_CHUNK)
    return [points[k] for k in keep]


def _blocked(judge: _Judge, last, home_xy, required: float) -> str:
    """Why no way home was found: the invariants, when a way keeping only the clearance
    exists (naming the regions they forbid on the straight line), else the obstacle the
    straight line comes too near."""
    if judge.judged is not None and _grid_way(judge, last, home_xy, required,
                                              invariants=False) is not None:
        regions = {r.name for r in judge.state_regions}  # those the letters are judged by
        bad = sorted({ap for lbl in judge.letters([last, home_xy]) if not judge.letter_ok(lbl)
                      for ap in lbl if ap in regions})
        line = f" (the straight line enters {', '.join(bad)})" if bad else ""
        return (f"no way home through the grid keeps {judge.judged_text} from the last "
                f"waypoint on{line}")
    c = judge.clearances([last, home_xy])
    near = [k for k in np.argsort(c) if c[k] < required]
    if near:
        o = judge.kept[near[0]]
        what = "its centre" if o.is_point else "it"
        also = [judge.kept[k].name for k in near[1:]]
        more = f" (and of {', '.join(also)})" if also else ""
        return (f"no way home through the grid keeps {required:.2f} m beyond the "
                f"{judge.radius_name} of {o.name} ({judge.keep_out[near[0]]:g} m){more}: the "
                f"straight line passes {c[near[0]] + judge.keep_out[near[0]]:.2f} m from {what}")
    return (f"no way home through the grid keeps {required:.2f} m beyond every "
            f"{judge.radius_name}")


def _rtl(judge: _Judge, mission, home_xy, required: float):
    """Return (way home after the mission's last point, its clearance, None) or (None, None,
    the cause): the straight line when it keeps the conditions, else the way through the
    product with the plan's labels, else (as the plan tries them when its own find no
    lasso) with the labels most in its favour, each kept only when it verifies."""
    last = mission[-1]
    word = judge.letters(mission)
    at_home = judge.letters([home_xy])[-1]
    if judge.keeps(word, word[-1]) and not judge.keeps(word, at_home):
        # no way home can help: hovering at home itself breaks it
        return None, None, (f"landing at home (labels: {', '.join(at_home) or 'none'}) "
                            f"breaks {judge.judged_text}")
    if _segments_ok(judge, last, np.array([home_xy], dtype=float), required)[0]:
        found = _judged_way(judge, mission, [last, home_xy], home_xy, required)
        if found[2] is None:
            return found
    cause = None
    for optimistic in (False, True):
        way = _grid_way(judge, last, home_xy, required, optimistic=optimistic, word=word)
        if way is not None:
            found = _judged_way(judge, mission, way, home_xy, required)
            if found[2] is None:
                return found
            # what the plan's labels found, and why it failed, is the cause to name
            cause = cause or (None if optimistic else found[2])
    return None, None, cause or _blocked(judge, last, home_xy, required)


def _judged_way(judge: _Judge, mission, way, home_xy, required: float):
    """Return (``way`` after the mission's last point, shortened, ending at home; its
    clearance; None) when it keeps the clearance and the invariants over the whole
    mission's word, else (None, None, the cause)."""
    points = [mission[-1], *way[1:]]
    if points[-1] != home_xy:
        points.append(home_xy)
    points = [p for k, p in enumerate(points) if k == 0 or p != points[k - 1]]
    cause = None
    # the shortcuts keep the letters' invariants; the whole formula is judged on the word,
    # and where it breaks, shortcuts are kept out of the formula's regions the way avoids
    touched = {ap for letter in judge.letters(points) for ap in letter}
    avoided = [r.shape.geometry for r in judge.ws.regions
               if r.name in judge.aps_named and r.name not in touched]

    def candidates():
        yield _shorten(judge, points, required)
        if avoided:
            yield _shorten(judge, points, required, shapely.STRtree(avoided))
        yield points

    for candidate in candidates():
        clearance = judge.clearance(candidate)
        if clearance is not None and clearance < required - 1e-9:
            name, c = judge.nearest(candidate)
            cause = cause or (f"the way home comes within {c:.2f} m of the "
                              f"{judge.radius_name} of {name}, less than {required:.2f} m")
            continue
        word = judge.letters(mission + candidate[1:])
        if judge.keeps(word, word[-1]):
            return tuple(candidate[1:]), clearance, None
        cause = cause or f"the way home and landing at home break {judge.judged_text}"
    return None, None, cause


def _at_last(judge: _Judge, end: str, mission, required: float):
    """Return ((), clearance, None) when hovering at the mission's last point keeps the
    conditions, else (None, None, the cause)."""
    last = mission[-1]
    clearance = judge.clearance([last])
    if clearance is not None and clearance < required - 1e-9:
        name, c = judge.nearest([last])
        return None, None, (f"the last waypoint is {c:.2f} m from the {judge.radius_name} "
                            f"of {name}, less than {required:.2f} m")
    word = judge.letters(mission)
    if not judge.keeps(word, word[-1]):
        bad = next((lbl for lbl in word if not judge.letter_ok(lbl)), None)
        if bad is not None:
            return None, None, (f"the mission itself breaks {judge.judged_text} (it passes "
                                f"through {', '.join(bad)})")
        what = "landing" if end == "land" else "hovering"
        return None, None, (f"{what} at the last waypoint (labels: "
                            f"{', '.join(word[-1]) or 'none'}) breaks {judge.judged_text}")
    return (), clearance, None


def _note(judge: _Judge, kind: str, laps: int, way, clearance, required: float, word) -> str:
    laps_text = f"{laps} lap{'s' if laps != 1 else ''}"
    legs = len(way)
    where = {"rtl": f"rtl by a way home of {legs} leg{'s' if legs != 1 else ''}",
             "land": "land at the last waypoint",
             "loiter": "loiter at the last waypoint"}[kind]
    own = ("" if required >= judge.inflate - 1e-9 else
           f", the plan's own clearance, less than the inflation {judge.inflate:.2f} m")
    kept = [] if clearance is None else [
        f"{clearance:.2f} m beyond every {judge.radius_name} ({required:.2f} m required{own})"]
    kept += [judge.judged_text] if judge.judged is not None else []
    keeps = " and ".join(kept) or "no obstacle or invariant to keep"
    rest = ("the mission then satisfies the whole formula" if judge.satisfies(word, word[-1])
            else f"the rest of the formula holds only over the {laps_text} flown: no finite "
                 "flight satisfies it")
    return f"{where} after {laps_text}, keeping {keeps}; {rest}"


def _try(judge: _Judge, kind: str, mission, home, required: float):
    """Return (way, clearance, None) for the ending ``kind`` when it keeps the conditions,
    else (None, None, the cause)."""
    if kind == "rtl" and judge.three:
        return _rtl3(judge, mission, (*home[:2], judge.ws.start3[2]), required)
    return (_rtl(judge, mission, home, required) if kind == "rtl"
            else _at_last(judge, kind, mission, required))


def _way_site3(judge: _Judge, last, home, required: float, home_ap: str):
    """The 3-D site the way home is searched on (:func:`_way_site` on voxels): starting at
    the last waypoint's voxel, the home voxel (its cell, its layer's z interval) the region
    ``home_ap``."""
    ws, res = judge.ws, judge.resolution
    site = replace(ws, resolution=res, labels="conservative", start_z=float(last[2]),
                   start=(float(last[0]), float(last[1]), ws.start[2]))
    band = site.band
    layers = np.asarray(band.layers)
    k = int(np.argmin(np.abs(layers - home[2])))
    cell, nx = cell_of(site, *home[:2]), site.shape[0]
    x0, y0 = ws.bounds[0] + (cell % nx) * res, ws.bounds[1] + (cell // nx) * res
    hz = band.resolution / 2
    voxel = Region(home_ap, Rect((x0, y0), (x0 + res, y0 + res)),
                   z=(max(0.0, layers[k] - hz), layers[k] + hz))
    return robustness.inflated(replace(site, regions=(*ws.regions, voxel)), required,
                               keep=judge.targets)


def _shorten3(judge: _Judge, points: list, required: float) -> list:
    """``points`` (x, y, z) with those a straight 3-D leg can skip removed (greedy, as
    :func:`_shorten`), each shortcut kept only when its exact 3-D clearance keeps
    ``required`` and its letters the propositional invariants."""
    def fine(i: int, j: int) -> bool:
        leg = [points[i], points[j]]
        c = judge.clearance(leg)
        return ((c is None or c >= required - 1e-9)
                and all(judge.letter_ok(a) for a in judge.letters(leg)))

    keep = greedy_shortcut(len(points), lambda i, js: np.array([fine(i, int(j)) for j in js]),
                           chunk=_SHORTCUT_CHUNK)
    return [points[k] for k in keep]


def _rtl3(judge: _Judge, mission, home, required: float):
    """The 3-D :func:`_rtl`: the straight 3-D leg home when it keeps the conditions, else
    the way through the voxel grid (the plan's labels, then the most favourable ones),
    shortened in 3-D; each judged on the whole mission's 3-D word and exact clearances.
    Returns (way (x, y, z) after the last point, its clearance, None) or (None, None, the
    cause)."""
    last = tuple(map(float, mission[-1]))
    word = judge.letters(mission)
    at_home = judge.letters([home])[-1]
    if judge.keeps(word, word[-1]) and not judge.keeps(word, at_home):
        return None, None, (f"landing at home (labels: {', '.join(at_home) or 'none'}) "
                            f"breaks {judge.judged_text}")
    cause = None
    ways = [[last, home]]
    for optimistic in (False, True):
        for way in ways:
            points = [last, *way[1:]]
            if points[-1] != home:
                points.append(home)
            points = [p for k, p in enumerate(points) if k == 0 or p != points[k - 1]]
            for candidate in (_shorten3(judge, points, required), points):
                clearance = judge.clearance(candidate)
                if clearance is not None and clearance < required - 1e-9:
                    name, c = judge.nearest(candidate)
                    cause = cause or (f"the way home comes within {c:.2f} m of the "
                                      f"{judge.radius_name} of {name}, less than "
                                      f"{required:.2f} m")
                    continue
                flown = judge.letters(list(mission) + candidate[1:])
                if judge.keeps(flown, flown[-1]):
                    return tuple(candidate[1:]), clearance, None
                cause = cause or f"the way home and landing at home break {judge.judged_text}"
        way = _grid_way(judge, last, home, required, optimistic=optimistic, word=word)
        ways = [] if way is None else [way]
    return None, None, cause or (f"no way home through the voxel grid keeps {required:.2f} m "
                                 f"beyond every {judge.radius_name} and {judge.judged_text}")


def _done(kind: str, way, last) -> str:
    """What an ending writes, in words."""
    if kind == "rtl":
        return f"rtl by a way home of {len(way)} leg{'s' if len(way) != 1 else ''}"
    return f"{kind} at the last waypoint ({last[0]:.2f}, {last[1]:.2f})"


def _choose(judge: _Judge, end: str, mission, home, required: float):
    """Return (kind, way, clearance, warnings) of the ending ``end`` asks for, or (``none``,
    (), None, (refusal,)): ``auto`` takes rtl, else landing at the last waypoint, each when
    it keeps the conditions, a warning saying why rtl was not taken; an explicit ending that
    breaks them is refused, saying what ``auto`` would write instead."""
    if end != "auto":
        way, clearance, cause = _try(judge, end, mission, home, required)
        if cause is None:
            return end, way, clearance, ()
        other = "land" if end == "rtl" else "rtl"
        instead = ("" if _try(judge, other, mission, home, required)[2] is not None else
                   f"; --end auto writes {other} instead")
        return "none", (), None, (f"end: --end {end} refused: {cause}{instead}",)
    way, clearance, cause = _try(judge, "rtl", mission, home, required)
    if cause is None:
        return "rtl", way, clearance, ()
    way, clearance, cause2 = _try(judge, "land", mission, home, required)
    if cause2 is None:
        said = (f"end: auto: rtl cannot keep the mission: {cause}; wrote "
                f"{_done('land', way, mission[-1])} instead")
        return "land", way, clearance, (said,)
    said = (f"end: auto: rtl cannot keep the mission: {cause}; nor can landing at the last "
            f"waypoint: {cause2}; no mission file can end safely, none is written")
    return "none", (), None, (said,)


def plan_ending(result: PlanResult, end: str, home_xy: Sequence[float], laps: int = 1,
                inflate: float | None = None) -> Ending:
    """Return the ending of a plan's mission (see the module's docstring).

    ``end`` is ``auto``, ``rtl``, ``land`` or ``loiter``; ``home_xy`` is home (the start,
    local metres), ``laps`` the times the suffix is flown, ``inflate`` the clearance to keep
    beyond every radius in force (default: the plan's, :func:`inflation_of`). Raises
    ValueError for a result without a plan. One call per flight: a sortie's plan gets its
    own ending.

    >>> from ltlplan.planning import plan
    >>> r = plan("workspaces/towers.yaml", formula="G !obs & G F span1 & G F span2")
    >>> e = plan_ending(r, "auto", (2.0, 2.0), laps=2)
    >>> e.kind, e.waypoints[-1], e.clearance >= inflation_of(r)
    ('rtl', (2.0, 2.0), True)
    """
    if end not in ENDINGS:
        raise ValueError(f"end must be one of {', '.join(ENDINGS)}, got {end!r}")
    if result.lasso is None or not result.waypoints:
        raise ValueError(f"there is no plan to end ({result.classification})")
    judge = _Judge(result, inflation_of(result) if inflate is None else inflate)
    home = (float(home_xy[0]), float(home_xy[1]))
    mission = _mission_points(result, max(laps, 2), home)  # one lap and the loop's closure
    plan_clearance = judge.clearance(mission)
    required = (judge.inflate if plan_clearance is None
                else max(0.0, min(judge.inflate, plan_clearance)))
    mission = _mission_points(result, laps, home)
    judge.judge_whole(judge.letters(mission))
    kind, way, clearance, warnings = _choose(judge, end, mission, home, required)
    if kind == "none":
        cause = warnings[0].split(": ", 1)[1]
        note = (f"{cause}. Another --end, a different home, or a formula that allows ending "
                "there may do")
        return Ending("none", (), None, note, end, warnings)
    word = judge.letters(mission + list(way))
    note = _note(judge, kind, laps, way, clearance, required, word)
    if warnings:
        note = f"rtl not taken: {warnings[0].split(': ', 3)[3]}. {note}"
    # a 3-D way home: the plane's points as a 2-D one's, each altitude beside them
    heights = tuple(float(p[2]) for p in way) if judge.three else ()
    way = tuple((float(p[0]), float(p[1])) for p in way)
    return Ending(kind, way, clearance, note, end, tuple(warnings), heights)


def ending_holds(result: PlanResult, ending: Ending, waypoints, way, laps: int = 1,
                 inflate: float | None = None) -> str | None:
    """Return why ``ending`` (its kind) flown after ``waypoints`` (the plan's, maybe moved
    or rounded as a file writes them) along ``way`` (the way home) breaks what
    :func:`plan_ending` keeps, or None when it holds: the clearance required and what
    endings are judged by, on the whole mission's word."""
    judge = _Judge(result, inflation_of(result) if inflate is None else inflate)
    home = (float(result.workspace.start[0]), float(result.workspace.start[1]))
    if judge.three:
        home = result.workspace.start3
    mission = dedupe(LassoPath.of(waypoints, home, max(laps, 2), z=judge.three
                                  ).vertices(close=False))[0]
    plan_clearance = judge.clearance(mission)
    required = (judge.inflate if plan_clearance is None
                else max(0.0, min(judge.inflate, plan_clearance)))
    mission = dedupe(LassoPath.of(waypoints, home, laps, z=judge.three).vertices(close=False))[0]
    judge.judge_whole(judge.letters(mission))
    way = [tuple(map(float, p)) for p in way]
    if judge.three and ending.kind == "rtl":
        z = ending.heights if len(ending.heights) == len(way) else [mission[-1][2]] * len(way)
        way = [(*p[:2], float(h)) for p, h in zip(way, z, strict=True)]
    points = [mission[-1], *way] if ending.kind == "rtl" else [mission[-1]]
    clearance = judge.clearance(points)
    if clearance is not None and clearance < required - 1e-9:
        name, c = judge.nearest(points)
        return f"the ending comes within {c:.3f} m of the {judge.radius_name} of {name}"
    word = judge.letters(mission + points[1:])
    if not judge.keeps(word, word[-1]):
        return f"the mission and its ending break {judge.judged_text}"
    return None

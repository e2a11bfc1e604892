"""Verifying a 3-D path against a 3-D site (issue 23): its label word, its clearance.

The 3-D analogue of :mod:`ltlplan.paths.verify`, with the site's solids
(:mod:`ltlplan.geometry.solids`). Per leg (a 3-D segment) and per AP the parameter intervals
where the AP holds are found:

- a region: exactly, as the leg's plan crossing of its 2-D shape (shapely; a disc in closed
  form) intersected with the leg's stay in its z band (linear in the parameter); a
  corridor whose band follows the conductor is read where the plan part holds by the
  changes of its vertical gap, sampled every :data:`BAND_STEP` metres and refined by
  Brent's method;
- an obstacle or a line: none on a leg whose certified segment distance
  (:meth:`Solid.segment_distance`) is at least the radius in force; otherwise the roots of
  distance - radius, sampled every :data:`STEP` and refined, and every gap between two
  samples outside that the distance's Lipschitz bound cannot clear asked for its exact
  least distance (the segment distance of that piece), so no entry deeper than
  :data:`DIP` is missed. (An exit from a zone between two samples inside it, shorter than
  :data:`STEP`, may be: the word then holds the obstacle's AP throughout, the cautious
  reading of ``G !obs``.)

With a ``tube`` and the formula's ``polarity`` the word is the robust one, as in 2-D: a region
the formula only asserts holds ``tube`` deep (its plan shape shrunk as
:func:`~ltlplan.geometry.labels.tube_regions` does, its z band shrunk by ``tube`` at both
ends), one it only negates within ``tube`` of it (shape grown, band grown). Clearances are
certified lower bounds per leg and solid, against the bare radii.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
import shapely

from ltlplan.geometry import OBS, Disc
from ltlplan.geometry.labels import shrunk_shape, tube_regions
from ltlplan.geometry.solids import band_depth, region_depth, region_solid, solids_of
from ltlplan.paths.verify import (
    Clearance,
    MarginEntry,
    Verification,
    verification_of,
    word_accepted,
)
from ltlplan.workspace import Workspace

__all__ = ["Verification3D", "lasso_letters3d", "path_clearance3d", "path_letters3d",
           "verify_lasso3d", "verify_path3d"]

Letter = frozenset[str]
#: Metres between the samples where an obstacle's interval is found by roots (see the
#: module), and a corridor band's.
STEP = 0.05
BAND_STEP = 0.01
#: Parameter width below which a gap is not split further.
_TOUCH = 1e-12
#: Metres: a zone entered less deep than this between two samples outside is a touch.
DIP = 1e-9
Interval = tuple[float, float]


@dataclass(frozen=True)
class _Ap:
    """One AP as the word reads it: a region (``region``, its z band ``band`` or its
    corridor band ``half``), or an obstacle's solid within ``radius``."""

    name: str
    region: object = None
    band: tuple[float, float] | None = None
    half: float | None = None
    #: the corridor whose band follows its conductor (with ``half``)
    profile: object = None
    solid: object = None
    radius: float = 0.0


# ================================================================ intervals


def _roots(fun, length: float, strict: bool, lowest=None, step: float = STEP
           ) -> list[Interval]:
    """Return the intervals of [0, 1] where ``fun`` < 0 (``strict``) or <= 0, from samples
    ``step`` metres apart along a leg ``length`` metres long, each change refined by Brent's
    method. ``lowest(t0, t1)``, the least value of ``fun`` on [t0, t1] (exact), settles a
    gap whose two ends hold not: one whose value may dip below 0 by the function's
    Lipschitz bound (1 per metre) is asked, and split while its least value is below
    -:data:`DIP`, until a sample lands in the dip."""
    from scipy.optimize import brentq  # seconds to import: only a 3-D verification pays

    n = max(2, math.ceil(length / step) + 1)
    t = list(np.linspace(0.0, 1.0, n))
    v = list(fun(np.asarray(t)))
    i = 0
    while lowest is not None and i < len(t) - 1:
        lo, hi, width = v[i], v[i + 1], t[i + 1] - t[i]
        if (lo > 0 and hi > 0 and (lo + hi) / 2 - length * width / 2 < 0 and width > _TOUCH
                and lowest(t[i], t[i + 1]) < -DIP):
            mid = (t[i] + t[i + 1]) / 2
            t.insert(i + 1, mid)
            v.insert(i + 1, float(fun(np.array([mid]))[0]))
            continue
        i += 1
    holds = [(x < 0) if strict else (x <= 0) for x in v]
    out: list[Interval] = []
    begin = 0.0 if holds[0] else None
    for k in range(len(t) - 1):
        if holds[k] == holds[k + 1]:
            continue
        root = brentq(lambda s: float(fun(np.array([s]))[0]), t[k], t[k + 1], xtol=1e-13)
        if holds[k + 1]:
            begin = root
        else:
            out.append((begin, root))
            begin = None
    if begin is not None:
        out.append((begin, 1.0))
    return out


def _plan_intervals(shape, a: np.ndarray, b: np.ndarray) -> list[Interval]:
    """The parameter intervals where the leg's plan point lies in the closed 2-D shape."""
    d = b[:2] - a[:2]
    den = float(d @ d)
    if den <= 1e-24:
        return [(0.0, 1.0)] if bool(shape.contains(a[None, :2])[0]) else []
    if isinstance(shape, Disc):
        rel = a[:2] - np.asarray(shape.center, dtype=float)
        bq, cq = 2 * float(rel @ d), float(rel @ rel) - shape.radius ** 2
        disc = bq * bq - 4 * den * cq
        if disc < 0:
            return []
        lo, hi = (-bq - math.sqrt(disc)) / (2 * den), (-bq + math.sqrt(disc)) / (2 * den)
        return [(max(lo, 0.0), min(hi, 1.0))] if lo <= 1 and hi >= 0 else []
    hit = shapely.intersection(shapely.LineString([a[:2], b[:2]]), shape.geometry)
    out = []
    for part in shapely.get_parts(hit):
        xy = shapely.get_coordinates(part)
        if len(xy):
            s = np.clip((xy - a[:2]) @ d / den, 0.0, 1.0)
            out.append((float(s.min()), float(s.max())))
    return _merge(out)


def _merge(intervals: list[Interval]) -> list[Interval]:
    out: list[Interval] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1] + 1e-12:
            out[-1] = (out[-1][0], max(out[-1][1], hi))
        else:
            out.append((lo, hi))
    return out


def _band_interval(za: float, zb: float, lo: float, hi: float) -> Interval | None:
    """The parameter interval where z (linear from za to zb) lies in [lo, hi]."""
    if lo > hi:
        return None
    if abs(zb - za) <= 1e-12 * max(1.0, abs(za)):
        return (0.0, 1.0) if lo <= (za + zb) / 2 <= hi else None
    t0, t1 = sorted(((lo - za) / (zb - za), (hi - za) / (zb - za)))
    t0, t1 = max(t0, 0.0), min(t1, 1.0)
    return (t0, t1) if t0 <= t1 else None


def _intervals(ap: _Ap, a: np.ndarray, b: np.ndarray) -> list[Interval]:
    """The parameter intervals of the leg ab where the AP holds (ends within rounding of
    the leg's ends snapped to them)."""
    def snap(x: float) -> float:
        return 0.0 if x < 1e-10 else 1.0 if x > 1 - 1e-10 else x

    return [(snap(lo), snap(hi)) for lo, hi in _raw_intervals(ap, a, b)]


def _raw_intervals(ap: _Ap, a: np.ndarray, b: np.ndarray) -> list[Interval]:
    length = float(np.linalg.norm(b - a))
    if ap.solid is not None:
        box = (np.minimum(a, b), np.maximum(a, b))
        if _box_gap(box, ap.solid.bbox) >= ap.radius or ap.solid.segment_distance(a, b) >= ap.radius:
            return []

        def lowest(t0: float, t1: float) -> float:
            return ap.solid.segment_distance(a + t0 * (b - a), a + t1 * (b - a)) - ap.radius

        return _roots(lambda t: ap.solid.distance(a + t[:, None] * (b - a)) - ap.radius,
                      length, strict=True, lowest=lowest)
    plan = _plan_intervals(ap.region.shape, a, b)
    if ap.band is not None:
        z = _band_interval(a[2], b[2], *ap.band)
        if z is None:
            return []
        plan = [(max(lo, z[0]), min(hi, z[1])) for lo, hi in plan]
        return [(lo, hi) for lo, hi in plan if lo <= hi]
    if ap.half is None:
        return plan
    out = []
    for lo, hi in plan:
        p, q = a + lo * (b - a), a + hi * (b - a)

        def gap(t, p=p, q=q):
            return -band_depth(ap.profile, p + t[:, None] * (q - p), ap.half)

        out += [(lo + s0 * (hi - lo), lo + s1 * (hi - lo))
                for s0, s1 in _roots(gap, float(np.linalg.norm(q - p)), strict=False,
                                     step=BAND_STEP)]
    return out


# ================================================================ the word


def _aps(ws: Workspace, relaxed: bool, inflate: float, polarity: Mapping[str, int],
         tube: float, deep: frozenset[str] = frozenset()) -> list[_Ap]:
    """The site's APs as the 3-D word reads them (see the module)."""
    out = [_Ap(s.name, solid=s, radius=(s.physical_radius if relaxed and s.relaxable
                                       else s.safety_radius) + inflate)
           for s in solids_of(ws)]
    regions = tube_regions(ws.regions, dict(polarity), tube, deep) if tube > 0 else ws.regions
    for original, region in zip(ws.regions, regions):
        grow = {1: -tube, -1: tube}.get(polarity.get(region.name), 0.0) if tube > 0 else 0.0
        band = half = None
        if original.z is not None:
            band = (original.z[0] - grow, original.z[1] + grow)
        elif original.z_profile:
            half = original.z_half + grow
        out.append(_Ap(region.name, region=region, band=band, half=half,
                       profile=original if half is not None else None))
    return out


def _leg_letters(aps: list[_Ap], names: Sequence[str], a, b, read_end: bool
                 ) -> list[Letter]:
    """The letters along the leg ab: at its start, on every piece between breakpoints and at
    every breakpoint (a closed region touched at one point holds there only), repeats
    collapsed; the end point too when ``read_end``."""
    spans = [(ap, _intervals(ap, a, b)) for ap in aps]
    cuts = sorted({0.0, 1.0, *(x for _, iv in spans for pair in iv for x in pair)})
    probes = [cuts[0]]
    for lo, hi in itertools.pairwise(cuts):
        probes += [(lo + hi) / 2, hi]
    if not read_end:
        probes.pop()
    letters: list[Letter] = []
    for t in probes:
        held = set()
        for ap, iv in spans:
            open_ = ap.solid is not None
            # an open zone's interval ends at a leg's end only where it holds there
            if any((lo < t < hi or t == lo == 0.0 or t == hi == 1.0) if open_
                   else (lo <= t <= hi) for lo, hi in iv):
                held.add(ap.name)
        if any(ap.solid is not None and ap.name in held for ap in aps):
            held.add(OBS)
        letter = frozenset(held & set(names))
        if not letters or letters[-1] != letter:
            letters.append(letter)
    return letters


def _letters(aps: list[_Ap], names, points, closed: bool, read_end: bool) -> list[Letter]:
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    legs = list(itertools.pairwise(pts))
    if closed and len(pts) > 1:
        legs.append((pts[-1], pts[0]))
    if not legs:
        return _leg_letters(aps, names, pts[0], pts[0], True)[:1]
    out: list[Letter] = []
    for k, (a, b) in enumerate(legs):
        last = k == len(legs) - 1
        for letter in _leg_letters(aps, names, a, b, read_end and last and not closed):
            if not out or out[-1] != letter:
                out.append(letter)
    return out


def path_letters3d(ws: Workspace, points, closed: bool = False, relaxed: bool = False,
                   inflate: float = 0.0) -> list[Letter]:
    """Return the exact label word along the 3-D polyline (n, 3), repeats collapsed.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 10], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "hedge", "center": [5, 2], "radius": 0.5, "height": 2}]})
    >>> [sorted(a) for a in path_letters3d(ws, [(0, 2, 3), (10, 2, 3)])]
    [[]]
    >>> [sorted(a) for a in path_letters3d(ws, [(0, 2, 1), (10, 2, 1)])]
    [[], ['hedge', 'obs'], []]
    """
    return _letters(_aps(ws, relaxed, inflate, {}, 0.0), ws.aps, points, closed, True)


def lasso_letters3d(ws: Workspace, start, prefix, suffix, relaxed: bool = False,
                    inflate: float = 0.0, polarity: Mapping[str, int] | None = None,
                    tube: float = 0.0, deep: frozenset[str] = frozenset()
                    ) -> tuple[list[Letter], list[Letter]]:
    """Return the lasso word (prefix letters, cycle letters) of the 3-D path ``start ->
    prefix -> suffix`` flown round the suffix forever, by the convention of
    :func:`ltlplan.paths.verify.lasso_letters`."""
    aps = _aps(ws, relaxed, inflate, polarity or {}, tube, deep)
    suffix = [tuple(map(float, p)) for p in suffix]
    if not suffix:
        raise ValueError("a lasso needs at least one suffix point")
    head = [tuple(map(float, start)), *(tuple(map(float, p)) for p in prefix), suffix[0]]
    pre = _letters(aps, ws.aps, head, False, False)
    cycle = _letters(aps, ws.aps, suffix, True, False)
    if pre and pre[-1] == cycle[0]:
        pre.pop()
    if len(cycle) > 1 and cycle[-1] == cycle[0]:
        cycle.pop()
    return pre, cycle


# ================================================================ clearance


def _lap(start, prefix, suffix) -> np.ndarray:
    """One lap of the lasso: start, prefix, suffix and back to the suffix's first point."""
    pts = [start, *prefix, *suffix]
    if len(suffix) > 1:
        pts.append(suffix[0])
    return np.asarray(pts, dtype=float).reshape(-1, 3)


def path_clearance3d(ws: Workspace, points, exempt: frozenset[str] = frozenset()
                     ) -> Clearance:
    """Return the path's :class:`~ltlplan.paths.verify.Clearance`: certified segment
    distances (:meth:`Solid.segment_distance`) minus the bare safety radius (and minus the
    physical radius), least over legs and solids.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 10], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 0},
    ...     "obstacles": [{"name": "hedge", "center": [5, 2], "radius": 0.5, "height": 2}]})
    >>> path_clearance3d(ws, [(0, 2, 3), (10, 2, 3)]).value
    0.5
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    legs = list(itertools.pairwise(pts)) or [(pts[0], pts[0])]
    boxes = [(np.minimum(a, b), np.maximum(a, b)) for a, b in legs]
    best = (math.inf, None, None)
    phys = (math.inf, None, None)
    for solid in solids_of(ws):
        if solid.name in exempt:
            continue
        # the gap between a leg's box and the solid's bounds the leg's distance from below:
        # legs are asked nearest first, and the rest once the bound clears both minima
        lower = [_box_gap(box, solid.bbox) for box in boxes]
        for k in np.argsort(lower, kind="stable"):
            if (lower[k] - solid.safety_radius >= best[0]
                    and lower[k] - solid.physical_radius >= phys[0]):
                break
            d = solid.segment_distance(*legs[k])
            best = min(best, (d - solid.safety_radius, solid.name, int(k)), key=_first)
            phys = min(phys, (d - solid.physical_radius, solid.name, int(k)), key=_first)
    return Clearance(*best, *phys)


def _first(item):
    return (item[0], item[2] if item[2] is not None else -1)


def _box_gap(box, bbox) -> float:
    lo, hi = box
    gap = np.maximum(np.maximum(np.asarray(bbox[:3]) - hi, lo - np.asarray(bbox[3:])), 0.0)
    return float(np.sqrt(gap @ gap))


def _margins(ws: Workspace, path: np.ndarray) -> list[MarginEntry]:
    """Every safety radius the path enters: depth and path length inside (deepest first)."""
    out = []
    legs = list(itertools.pairwise(path))
    for solid in solids_of(ws):
        ap = _Ap(solid.name, solid=solid, radius=solid.safety_radius)
        nearest, inside = math.inf, 0.0
        for a, b in legs:
            if _box_gap((np.minimum(a, b), np.maximum(a, b)), solid.bbox) >= ap.radius:
                continue  # this leg cannot come inside the radius
            nearest = min(nearest, solid.segment_distance(a, b))
            inside += sum(hi - lo for lo, hi in _intervals(ap, a, b)) * float(
                np.linalg.norm(b - a))
        if nearest < solid.safety_radius:
            out.append(MarginEntry(solid.name, float(solid.safety_radius - nearest), inside))
    return sorted(out, key=lambda e: (-e.depth, e.obstacle))


def _samples(path: np.ndarray) -> np.ndarray:
    parts = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / 0.01))
        parts.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.vstack(parts)


def region_depths3d(ws: Workspace, path, polarity: Mapping[str, int]
                    ) -> dict[str, dict[str, float | None]]:
    """Per region AP of the formula: how deep the path enters its 3-D prism (asserted;
    sampled every centimetre) and how near it comes (negated; exact for a constant band,
    sampled for a corridor's), as :func:`ltlplan.paths.verify.region_depths`."""
    pts = np.asarray(path, dtype=float).reshape(-1, 3)
    samples = None
    out: dict[str, dict[str, float | None]] = {}
    for region in ws.regions:
        sign = polarity.get(region.name)
        if sign is None:
            continue
        samples = _samples(pts) if samples is None else samples
        depth = region_depth(region, samples)
        out[region.name] = {
            "depth": float(max(depth.max(), 0.0)) if sign >= 0 else None,
            "clearance": (None if sign > 0 else _region_clearance(region, pts, depth))}
    return out


def _region_clearance(region, pts: np.ndarray, depth: np.ndarray) -> float:
    if region.z_profile:
        return float(max(-depth.max(), 0.0))
    solid = region_solid(region)
    legs = list(itertools.pairwise(pts)) or [(pts[0], pts[0])]
    return min(solid.segment_distance(a, b) for a, b in legs)


# ================================================================ the verdict


@dataclass(frozen=True)
class Verification3D(Verification):
    """A :class:`~ltlplan.paths.verify.Verification` of a 3-D path (``path`` holds (x, y, z)
    points); its message names the legs in 3-D."""

    def message(self) -> str:
        text = super(Verification3D, replace(self, leg=None)).message()
        if self.deciding_clearance >= self.required or self.leg is None:
            return text
        (x1, y1, z1), (x2, y2, z2) = self.path[self.leg], self.path[self.leg + 1]
        kind = "line" if self.nearest_is_line else "obstacle"
        radius = ("clearance" if self.nearest_is_line else
                  "physical radius" if self.relaxed else "safety radius")
        extra = f" + inflation ({self.required:.2f} m)" if self.required > 0 else ""
        mine = (f"leg {self.leg} ({x1:.6g}, {y1:.6g}, {z1:.6g})->({x2:.6g}, {y2:.6g}, "
                f"{z2:.6g}) passes {self.required - self.deciding_clearance:.2f} m inside "
                f"{kind} {self.nearest}'s {radius}{extra}")
        return mine if text.startswith("verified") else f"{mine}; {text}"


def verify_lasso3d(ws: Workspace, automaton_or_formula, start, prefix, suffix,
                   required: float = 0.0, relaxed: bool = False, inflate: float = 0.0,
                   exempt: frozenset[str] = frozenset(), tube: float = 0.0,
                   polarity: Mapping[str, int] | None = None) -> Verification3D:
    """Return the :class:`Verification3D` of the 3-D lasso ``start -> prefix -> suffix``
    (points (x, y, z)), with the arguments of :func:`ltlplan.paths.verify.verify_lasso`."""
    polarity = {} if polarity is None else dict(polarity)
    pre, cycle = lasso_letters3d(ws, start, prefix, suffix, relaxed, inflate, polarity, tube)
    word = word_accepted(automaton_or_formula, pre, cycle, ws.aps)
    shallow = _shallow(ws, start, prefix, suffix, (pre, cycle), polarity, tube)
    if word and shallow:
        def needed(name: str) -> bool:
            own = lasso_letters3d(ws, start, prefix, suffix, relaxed, inflate, polarity, tube,
                                  frozenset({name}))
            return not word_accepted(automaton_or_formula, *own, ws.aps)
        shallow = tuple(name for name in shallow if needed(name))
    path = _lap(start, prefix, suffix)
    clear = path_clearance3d(ws, path, exempt)
    return verification_of(Verification3D, ws, clear, relaxed, word=word,
                           required=float(required), letters=(tuple(pre), tuple(cycle)),
                           margins=tuple(_margins(ws, path)),
                           path=tuple(tuple(map(float, p)) for p in path), tube=float(tube),
                           aps=region_depths3d(ws, path, polarity), shallow=shallow)


def _shallow(ws: Workspace, start, prefix, suffix, letters, polarity, tube: float
             ) -> tuple[str, ...]:
    """The asserted regions the robust word holds but the path never enters ``tube`` deep
    (in plan and in its band): over the cycle for a region of the cycle's letters, else
    over the lap (see :func:`ltlplan.paths.verify.shallow_regions`)."""
    if tube <= 0:
        return ()
    lap = _lap(start, prefix, suffix)
    cycle = np.asarray([*suffix, suffix[0]], dtype=float).reshape(-1, 3)
    in_cycle = set().union(*letters[1])
    held = set().union(*letters[0]) | in_cycle
    out = []
    for region in ws.regions:
        if region.name not in held or polarity.get(region.name) != 1:
            continue
        deep = replace(region, shape=shrunk_shape(region, tube))
        band = (region.z[0] + tube, region.z[1] - tube) if region.z is not None else None
        half = region.z_half - tube if region.z_profile else None
        ap = _Ap(region.name, region=deep, band=band, half=half,
                 profile=region if half is not None else None)
        pts = cycle if region.name in in_cycle else lap
        legs = list(itertools.pairwise(pts)) or [(pts[0], pts[0])]
        if not any(_intervals(ap, a, b) for a, b in legs):
            out.append(region.name)
    return tuple(sorted(out))


def verify_path3d(ws: Workspace, automaton_or_formula, points, cycle: int | None = None,
                  **options) -> Verification3D:
    """Return the :class:`Verification3D` of the 3-D path ``points`` (n, 3): the start,
    then the prefix up to index ``cycle``, then the suffix from there flown round forever
    (``cycle`` None: the last point, hovered at). ``options`` are those of
    :func:`verify_lasso3d`.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 10], "y": [0, 4]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0, "y": 2},
    ...     "obstacles": [{"name": "hedge", "center": [5, 2], "radius": 0.5, "height": 2}],
    ...     "regions": [{"name": "goal", "rect": {"min": [9, 1], "max": [10, 3]}}]})
    >>> verify_path3d(ws, "G !obs & F goal", [(0, 2, 3), (10, 2, 3)]).ok
    True
    >>> verify_path3d(ws, "G !obs & F goal", [(0, 2, 1), (10, 2, 1)]).message()
    "leg 0 (0, 2, 1)->(10, 2, 1) passes 0.50 m inside obstacle hedge's safety radius; \
the path's label word is not accepted by the formula"
    """
    pts = [tuple(map(float, p)) for p in np.asarray(points, dtype=float).reshape(-1, 3)]
    k = len(pts) - 1 if cycle is None else int(cycle)
    if not 1 <= k <= len(pts) - 1 and len(pts) > 1:
        raise ValueError(f"cycle index {k} outside 1..{len(pts) - 1}")
    return verify_lasso3d(ws, automaton_or_formula, pts[0], pts[1:k], pts[k:], **options)

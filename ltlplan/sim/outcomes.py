"""Why a flight ended as it did: one outcome per run, from its arrays alone.

A run's outcome is the first of :data:`OUTCOMES` that applies:

- ``unsafe``: a physical radius or a line clearance entered (on any site), or a safety radius
  on a feasible site; the detail names the obstacle, the zone, how deep and when;
- ``violated``: the flight entered an AP after which no continuation can satisfy the formula
  (the formula forbids it there: ``G !x``, ``!x U y`` before ``y``); which, when;
- ``left_region``: the flight left a region after which no continuation can satisfy the
  formula (``a U b`` left before ``b``, ``G corridor``); which, when;
- ``abandoned``: the flight says no plan remains (the loop ends in ``hold``);
- ``stuck``: no progress along the path (arc length ``s``) for ``stuck_time`` seconds before
  the flight finished; the run ends there, and every verdict is on the trajectory up to then;
- ``timeout``: the flight never finished its path;
- ``missed_goal``: the flight finished, but the body never entered one of the plan's goals
  (in order; the regions its tracked path enters a tube deep), or its word is rejected and
  a region of the formula it never entered would have mended it; which, and the closest
  approach;
- ``success``: none of these, and the flown word satisfies the formula. A flown word the
  formula rejects with none of the above to blame is ``violated`` with no AP named.

``violated`` and ``left_region`` come from the formula's automaton (Spot's, as plain data):
the first letter of the collapsed flown word after which no automaton state that can still
accept is left is the flight's bad prefix; what changed at that letter is blamed. No formula
text is read.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import shapely

from ltlplan.control.modes import M_HOLD
from ltlplan.geometry import labels_at
from ltlplan.interfaces.spot import formula_aps as spot_aps
from ltlplan.interfaces.spot import parse_formula
from ltlplan.sim.trace import satisfies
from ltlplan.spec.automaton import Automaton, buchi
from ltlplan.workspace import Workspace

__all__ = ["OUTCOMES", "SUCCESS", "Outcome", "bad_prefix", "describe", "run_outcome",
           "stuck_index", "unentered_goal"]

#: The outcomes, in the order in which the first that applies is a run's outcome.
OUTCOMES: tuple[str, ...] = ("unsafe", "violated", "left_region", "abandoned", "stuck",
                             "timeout", "missed_goal", "success")
UNSAFE, VIOLATED, LEFT_REGION, ABANDONED, STUCK, TIMEOUT, MISSED_GOAL, SUCCESS = OUTCOMES

#: Metres the arc length must gain within ``stuck_time`` to count as progress (noise makes
#: a stalled vehicle's running maximum creep by millimetres).
MIN_PROGRESS = 0.05


@dataclass(frozen=True)
class Outcome:
    """A run's outcome: its name (one of :data:`OUTCOMES`), what and when (JSON-ready), and
    the time at which the verdict's trajectory ends (a stuck run's end is when it stuck)."""

    name: str
    detail: dict = field(default_factory=dict)
    t_end: float = 0.0

    @property
    def success(self) -> bool:
        """True for ``success``."""
        return self.name == SUCCESS

    def describe(self) -> str:
        """Return the outcome in a few words, as the console prints it."""
        return describe(self.name, self.detail)


def _num(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _point(xy: np.ndarray, i: int) -> list[float]:
    return [float(xy[i, 0]), float(xy[i, 1])]


# ---------------------------------------------------------------- unsafe


def unsafe_detail(ws: Workspace, t: np.ndarray, xy: np.ndarray, relaxed: bool) -> dict | None:
    """Return what makes a trajectory unsafe, or None when it is safe.

    A hard zone (physical radius of a relaxable obstacle, a conductor's line clearance) is
    never to be entered; a safety radius only on a feasible site (``relaxed`` False). Of the
    zones entered, the hard ones come first, then the earliest entered; ``depth`` is how far
    inside that zone the trajectory went, ``t`` when it first entered it.
    """
    found = []
    for ob in ws.obstacles:
        d = ob.distance_at(xy, t) if getattr(ob, "moving", False) else ob.distance(xy)
        hard = "physical_radius" if ob.relaxable else "line_clearance"
        zones = [(ob.keep_out(relaxed=True), hard, 0)]
        if not relaxed and ob.relaxable:
            zones.append((ob.safety_radius, "safety_radius", 1))
        _entered(found, ob.name, d, zones, t, lambda i: _point(xy, i))
    if not found:
        return None
    return min(found, key=lambda f: (f[0], f[1]))[2]


def _entered(found: list, name: str, d: np.ndarray, zones, t: np.ndarray, point) -> None:
    """Append to ``found`` each of the ``zones`` (radius, zone, rank) that the distances
    ``d`` enter: (rank, time first entered, detail), ``point(i)`` the position of sample i."""
    for radius, zone, rank in zones:
        inside = np.flatnonzero(d < radius)
        if inside.size:
            deep = int(np.argmin(d))
            found.append((rank, float(t[inside[0]]), {
                "obstacle": name, "zone": zone, "depth": float(radius - d[deep]),
                "t": float(t[inside[0]]), "position": point(inside[0]),
                "t_deepest": float(t[deep])}))


def unsafe_detail_3d(t: np.ndarray, points: np.ndarray, solids, relaxed: bool) -> dict | None:
    """Return what makes a 3-D trajectory ``points`` (n, 3) unsafe, as :func:`unsafe_detail`
    does in the plane, from each solid's 3-D distance (moving ones where they are at ``t``;
    ``position`` is then (x, y, z)); None when it is safe."""
    from ltlplan.paths.follow import solid_distance_at

    found = []
    for solid in solids:
        if solid.kind == "region":
            continue
        d = solid_distance_at(solid, points, t)
        hard = "physical_radius" if solid.relaxable else "line_clearance"
        zones = [(solid.physical_radius, hard, 0)]
        if not relaxed and solid.relaxable:
            zones.append((max(solid.safety_radius, solid.physical_radius), "safety_radius", 1))
        _entered(found, solid.name, d, zones, t, lambda i: [float(v) for v in points[i]])
    if not found:
        return None
    return min(found, key=lambda f: (f[0], f[1]))[2]


# ---------------------------------------------------------------- the formula's bad prefix


@lru_cache(maxsize=32)
def _automaton(text: str) -> Automaton:
    """The formula's automaton, once per formula however many runs are judged (its live
    states are computed once with it)."""
    return buchi(text)


def bad_prefix(formula, letters: Sequence[Sequence[str]]) -> tuple[str, list[str], int] | None:
    """Return how the flown ``letters`` first made the formula unsatisfiable:
    ``(outcome, aps, index)`` with outcome ``violated`` (the APs entered there are to blame)
    or ``left_region`` (the regions left there), ``index`` the first sample of that letter;
    None when every prefix can still be continued into a satisfying word.

    >>> bad_prefix("G !x", [(), ("x",), ()])
    ('violated', ['x'], 1)
    >>> bad_prefix("a U b", [("a",), (), ("b",)])
    ('left_region', ['a'], 1)
    >>> bad_prefix("F b", [(), ("x",)]) is None
    True
    """
    aut = _automaton(str(formula))
    relevant = frozenset(aut.aps)
    states = frozenset({aut.initial}) & aut.live
    if not states:  # an unsatisfiable formula: nothing the flight did is to blame
        return None
    prev: frozenset[str] | None = None
    for i, raw in enumerate(letters):
        cur = frozenset(raw) & relevant
        if cur == prev:
            continue  # the word is judged collapsed, as the verdict reads it
        after = aut.step(states, cur) & aut.live  # only states that can still accept
        if not after:
            name, aps = _blame(aut, states, prev or frozenset(), cur)
            return name, aps, i
        states, prev = after, cur
    return None


def _blame(aut: Automaton, states: frozenset[int], prev: frozenset[str],
           cur: frozenset[str]) -> tuple[str, list[str]]:
    """Which change from ``prev`` to ``cur`` made the word unsatisfiable: an entry when
    undoing the entries alone (or one of them) rescues it, else a departure."""
    entered, left = cur - prev, prev - cur

    def ok(letter: frozenset[str]) -> bool:
        return bool(aut.step(states, letter) & aut.live)

    entries = [ap for ap in sorted(entered) if ok(cur - {ap})]
    departures = [ap for ap in sorted(left) if ok(cur | {ap})]
    if entered and (entries or ok(cur - entered) or not left):
        return VIOLATED, entries or sorted(entered)
    if left:
        return LEFT_REGION, departures or sorted(left)
    return VIOLATED, []


# ---------------------------------------------------------------- progress and goals


def stuck_index(t: np.ndarray, s: np.ndarray, stuck_time: float, until: float = math.inf,
                min_progress: float = MIN_PROGRESS) -> int | None:
    """Return the first sample at which the arc length ``s`` has gained less than
    ``min_progress`` over the last ``stuck_time`` seconds (its running maximum: going back
    is no progress), at or before time ``until``; None when there is none.

    >>> t = np.arange(0, 30, 1.0)
    >>> stuck_index(t, np.minimum(t, 5.0), 10.0)
    15
    >>> stuck_index(t, t, 10.0) is None
    True
    """
    t = np.asarray(t, dtype=float)
    if not len(t):
        return None
    best = np.maximum.accumulate(np.asarray(s, dtype=float))
    # the tolerance keeps a window of exactly stuck_time seconds despite t = k dt rounding
    eps = 1e-9 * max(1.0, stuck_time)
    start = np.searchsorted(t, t - stuck_time + eps, side="left")
    full = (t - t[0] >= stuck_time - eps) & (t <= until + eps)
    hit = np.flatnonzero(full & (best - best[np.maximum(start - 1, 0)] < min_progress))
    return int(hit[0]) if hit.size else None


def nearest_barrier(ws: Workspace, point: np.ndarray) -> dict | None:
    """Return the obstacle nearest to ``point`` by clearance (distance minus safety radius)."""
    if not ws.obstacles:
        return None
    clear = [float(ob.distance(point[None, :])[0] - ob.safety_radius) for ob in ws.obstacles]
    k = int(np.argmin(clear))
    return {"obstacle": ws.obstacles[k].name, "clearance": clear[k]}


def missed_goal_detail(ws: Workspace, goals: Sequence[frozenset[str]], t: np.ndarray,
                       xy: np.ndarray, letters: Sequence[Sequence[str]]) -> dict | None:
    """Return the first of the plan's ``goals`` not entered in order (as
    :func:`ltlplan.sim.trace.goals_in_order` reads them) and the closest approach to it after
    the previous goal; None when all were entered."""
    regions = {r.name: r for r in ws.regions}
    k, since = 0, 0
    for i, goal in enumerate(goals):
        while k < len(letters) and not goal <= set(letters[k]):
            k += 1
        if k < len(letters):
            since = k
            continue
        shapes = [regions[n].shape.geometry for n in sorted(goal) if n in regions]
        target = shapely.intersection_all(shapes) if shapes else None
        closest, when = None, None
        if target is not None and not target.is_empty and since < len(xy):
            d = shapely.distance(target, shapely.points(xy[since:]))
            j = int(np.argmin(d))
            closest, when = float(d[j]), float(t[since + j])
        return {"goal": sorted(goal), "index": i, "closest": closest, "t": when}
    return None


def unentered_goal(ws: Workspace, formula, t: np.ndarray, xy: np.ndarray,
                   letters: Sequence[Sequence[str]], cycle_start: int | None) -> dict | None:
    """Return the first region of the formula (by name) the flight never entered whose entry
    at the closest approach (in the last lap, with ``cycle_start``) makes the formula accept
    the word, as :func:`missed_goal_detail` reports it (``index`` None: no goal of the
    plan's); None when there is none. A goal too small for the plan's goals (entered less
    deep than the tube) is still named when the flight missed it.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 0.5}, "start": {"x": 0.5, "y": 1},
    ...     "regions": [{"name": "g", "disc": {"center": [3, 1], "radius": 0.1}}]})
    >>> xy = np.c_[np.linspace(0.5, 2.5, 5), np.ones(5)]
    >>> unentered_goal(ws, "F g", np.arange(5.0), xy, [()] * 5, None)["goal"]
    ['g']
    """
    if isinstance(formula, str):
        formula = parse_formula(formula)
    seen = {ap for lt in letters for ap in lt}
    shapes = {r.name: r.shape.geometry for r in ws.regions}
    start = cycle_start if cycle_start is not None else 0
    for name in sorted(set(spot_aps(formula)) & shapes.keys() - seen):
        d = shapely.distance(shapes[name], shapely.points(xy[start:]))
        k = start + int(np.argmin(d))
        patched = [tuple(sorted({*lt, name})) if i == k else tuple(lt)
                   for i, lt in enumerate(letters)]
        if satisfies(formula, patched, cycle_start, ws.aps):
            return {"goal": [name], "index": None, "closest": float(d[k - start]),
                    "t": float(t[k])}
    return None


# ---------------------------------------------------------------- the outcome


def run_outcome(ws: Workspace, formula, plan_goals: Sequence[frozenset[str]],
                t: np.ndarray, xy: np.ndarray, s: np.ndarray | None = None,
                mode: np.ndarray | None = None, *, t_done: float | None,
                relaxed: bool = False, cycle_start: int | None = None,
                letters: Sequence[Sequence[str]] | None = None,
                stuck_time: float | None = None, stuck_at: int | None = None,
                points3: np.ndarray | None = None, solids=None) -> Outcome:
    """Return the :class:`Outcome` of one run from its samples: times ``t`` (n,), body
    positions ``xy`` (n, 2), arc length along the tracked path ``s`` (n,) if known (without
    it no run is ``stuck``), recorded ``mode`` codes (n,) if known (a run ending in ``hold``
    is ``abandoned``), and ``t_done``, the time the flight finished its path (None: it never
    did). ``relaxed`` is a possibly feasible site's flight (safety radii may be entered,
    labels with physical radii); ``cycle_start`` the sample opening the last lap (the lasso's
    cycle); ``letters`` the labels at ``xy`` if already computed; ``stuck_time`` defaults to
    ``ws.controller.stuck_time``. ``stuck_at`` is the sample at which the flight itself ended
    the run as stuck (the loop's own test, the same rule); without it, ``s`` decides.
    ``points3`` (n, 3): the body's 3-D positions on a 3-D site; safety and the labels then
    come from the 3-D ``solids`` (default :func:`ltlplan.geometry.solids.solids_of`).

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 4], "y": [0, 2]},
    ...     "grid": {"resolution": 0.5}, "start": {"x": 0.5, "y": 1},
    ...     "regions": [{"name": "goal", "disc": {"center": [3, 1], "radius": 0.5}}]})
    >>> t = np.linspace(0, 5, 51); xy = np.c_[0.5 + 0.5 * t, np.ones_like(t)]
    >>> run_outcome(ws, "F goal", [frozenset({"goal"})], t, xy, t_done=5.0).name
    'success'
    >>> run_outcome(ws, "F goal", [frozenset({"goal"})], t[:20], xy[:20], t_done=None).name
    'timeout'
    """
    t = np.asarray(t, dtype=float)
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    n = len(t)
    hold_from = _hold_start(mode, n)
    stuck = stuck_at if stuck_at is not None and 0 <= stuck_at < n else None
    if stuck is None and s is not None and n:
        until = min(t_done if t_done is not None else math.inf,
                    t[hold_from] if hold_from is not None else math.inf)
        stuck = stuck_index(t, s, stuck_time or ws.controller.stuck_time, until)
    end = n if stuck is None else stuck + 1
    t, xy = t[:end], xy[:end]
    if points3 is not None:
        unsafe, letters = _three_d(ws, t, np.asarray(points3, float)[:end], solids, relaxed,
                                   letters)
    elif letters is None:
        letters = labels_at(ws.obstacles, ws.regions, xy, relaxed=relaxed)
    letters = list(letters)[:end]
    t_end = float(t[-1]) if end else 0.0

    def out(name: str, detail: dict) -> Outcome:
        return Outcome(name, detail, t_end)

    if points3 is None:
        unsafe = unsafe_detail(ws, t, xy, relaxed)
    if unsafe is not None:
        return out(UNSAFE, unsafe)
    bad = bad_prefix(formula, letters)
    if bad is not None:
        name, aps, i = bad
        key = "aps" if name == VIOLATED else "regions"
        return out(name, {key: aps, "t": float(t[i]), "position": _point(xy, i)})
    if hold_from is not None:
        return out(ABANDONED, {"t": float(t[hold_from]), "position": _point(xy, hold_from)})
    if stuck is not None:
        return out(STUCK, {"t": t_end, "position": _point(xy, stuck),
                           "s": None if s is None else _num(np.max(np.asarray(s)[:end])),
                           "nearest": nearest_barrier(ws, xy[stuck])})
    return _finish(ws, formula, plan_goals, t, xy, letters, t_done, cycle_start, out)


def _three_d(ws, t, points, solids, relaxed, letters):
    """The unsafe detail and the letters of a 3-D trajectory (the given letters kept)."""
    from ltlplan.geometry.solids import solids_of
    from ltlplan.sim.trace import letters_3d

    solids = solids_of(ws) if solids is None else solids
    if letters is None:
        letters = letters_3d(ws, points, solids, relaxed=relaxed, t=t)
    return unsafe_detail_3d(t, points, solids, relaxed), letters


def _hold_start(mode: np.ndarray | None, n: int) -> int | None:
    """The first sample of the run's final stretch in ``hold``, if it ends in hold."""
    if mode is None or not n:
        return None
    m = np.asarray(mode)[:n]
    if m[-1] != M_HOLD:
        return None
    other = np.flatnonzero(m != M_HOLD)
    return int(other[-1]) + 1 if other.size else 0


def _finish(ws, formula, plan_goals, t, xy, letters, t_done, cycle_start, out) -> Outcome:
    """The outcomes of a run that stayed safe, within the formula and on its way."""
    if t_done is None:
        return out(TIMEOUT, {"t": _num(t[-1]) if len(t) else 0.0,
                             "position": _point(xy, len(xy) - 1) if len(xy) else None})
    missed = missed_goal_detail(ws, plan_goals, t, xy, letters)
    if missed is not None:
        return out(MISSED_GOAL, missed)
    if len(letters) and satisfies(formula, letters, cycle_start, ws.aps):
        return out(SUCCESS, {"t": float(t_done)})
    unentered = unentered_goal(ws, formula, t, xy, letters, cycle_start)
    if unentered is not None:
        return out(MISSED_GOAL, unentered)
    regions = {r.name for r in ws.regions}
    blamed = rescuing_change(formula, letters, cycle_start, ws.aps, regions)
    if blamed is None:
        return out(VIOLATED, {"aps": [], "t": None, "reason": "the flown word does not "
                              "satisfy the formula"})
    name, ap, i = blamed
    key = "aps" if name == VIOLATED else "regions"
    return out(name, {key: [ap], "t": float(t[i]), "position": _point(xy, i)})


#: Entries and departures tried to explain a rejected word (each is one Spot check; a noisy
#: flight along a region's edge can slip in and out many times).
MAX_TRIED = 64


def rescuing_change(formula, letters: Sequence[Sequence[str]], cycle_start: int | None,
                    aps: Sequence[str], regions: set[str]) -> tuple[str, str, int] | None:
    """Return the least change of the flown word whose undoing makes the formula accept it:
    ``("left_region", region, sample)`` for departures from a region, ``("violated", ap,
    sample)`` for entries, ``sample`` the first of them undone; None when none does.

    The changes tried are the excursions (out of a region and back in, or to the end; into
    an AP and back out), one at a time, and per AP all those the flight came back from at
    once (a noisy flight slipping over a region's edge, several times), the fewest samples
    undone first (ties: the earliest); the excursions of an AP whose all-at-once undoing
    failed are not tried again one by one. So the blame falls where the labels show the
    flight breaking the formula, not on a long absence that, undone, would mask it: a
    corridor left on the way back to its start, not its end cap left long before.

    This explains a word rejected without a bad prefix, e.g. ``F (a & (b U c))`` flown once,
    leaving ``b`` before ``c``: another attempt could still have satisfied it.

    >>> rescuing_change("F (a & (b U c))", [(), ("a", "b"), ("a",), ("b",), ("c",)], None,
    ...                 ["a", "b", "c"], {"a", "b", "c"})
    ('left_region', 'b', 2)
    """
    if isinstance(formula, str):
        formula = parse_formula(formula)
    sets = [set(lt) for lt in letters]
    excursions = _excursions(sets, set(spot_aps(formula)), regions)

    def rescued(name: str, ap: str, spans) -> bool:
        patched = [set(lt) for lt in sets]
        for i, j in spans:
            for k in range(i, j):
                (patched[k].discard if name == VIOLATED else patched[k].add)(ap)
        return satisfies(formula, [tuple(sorted(lt)) for lt in patched], cycle_start, aps)

    tries = [(j - i, i, False, name, ap, ((i, j),))
             for (name, ap), spans in excursions.items() for i, j in spans]
    for (name, ap), spans in excursions.items():
        back = tuple((i, j) for i, j in spans if j < len(sets))
        if len(back) > 1:
            tries.append((sum(j - i for i, j in back), back[0][0], True, name, ap, back))
    failed: set[tuple[str, str]] = set()
    count = 0
    for _, i, whole, name, ap, spans in sorted(tries):
        if (name, ap) in failed:
            continue
        if count == MAX_TRIED:
            break
        count += 1
        if rescued(name, ap, spans):
            return name, ap, i
        if whole:
            failed.add((name, ap))
    return None


def _excursions(sets: list[set[str]], relevant: set[str], regions: set[str]
                ) -> dict[tuple[str, str], list[tuple[int, int]]]:
    """Per (``left_region``, region) the spans [i, j) the flight spent out of a region it had
    been in; per (``violated``, AP) the spans it spent in an AP; j = len(sets): to the end."""
    out: dict[tuple[str, str], list[tuple[int, int]]] = {}
    for i in range(len(sets)):
        before = sets[i - 1] if i else set()
        changes = [(LEFT_REGION, a) for a in (before - sets[i]) & relevant & regions]
        changes += [(VIOLATED, a) for a in (sets[i] - before) & relevant]
        for name, ap in changes:
            j = i
            while j < len(sets) and (ap in sets[j]) == (name == VIOLATED):
                j += 1
            out.setdefault((name, ap), []).append((i, j))
    return out


def describe(name: str, detail: dict) -> str:
    """Return an outcome and its detail in a few words.

    >>> describe("unsafe", {"obstacle": "tower", "zone": "safety_radius", "depth": 0.1,
    ...                     "t": 3.25})
    'unsafe: safety_radius of tower entered 0.1 m deep, first at t = 3.25 s'
    """
    d = detail
    if name == UNSAFE:
        return (f"unsafe: {d['zone']} of {d['obstacle']} entered {d['depth']:.3g} m deep, "
                f"first at t = {d['t']:.3g} s")
    if name in (VIOLATED, LEFT_REGION) and d.get("t") is not None:
        what = ", ".join(d.get("aps") or d.get("regions") or [])
        verb = "entered" if name == VIOLATED else "left"
        return f"{name}: {verb} {what} at t = {d['t']:.3g} s"
    if name == VIOLATED:
        return f"violated: {d.get('reason', '')}"
    if name == STUCK:
        near = d.get("nearest")
        by = f", nearest barrier {near['obstacle']}" if near else ""
        x, y = d["position"]
        return f"stuck: no progress at ({x:.3g}, {y:.3g}) from t = {d['t']:.3g} s{by}"
    if name == MISSED_GOAL:
        close = "" if d.get("closest") is None else f", closest {d['closest']:.3g} m"
        return f"missed_goal: {', '.join(d['goal'])} never entered{close}"
    if name in (TIMEOUT, ABANDONED) and d.get("t") is not None:
        return f"{name} at t = {d['t']:.3g} s"
    return name

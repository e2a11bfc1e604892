"""Planning a team (issue 24): the site's tasks allocated to its vehicles, each vehicle's
mission (``hard`` and its tasks) planned by :func:`~ltlplan.planning.plan.plan`, the timed
paths kept ``team.separation`` apart by start delays.

The objective is lexicographic: the weight of the soft tasks given up, then the makespan
(the latest vehicle's finish: its delay, prefix and one cycle, at ``v_cruise`` with the
actions' hovers), then the total time. ``exact`` enumerates every assignment, planning each
(vehicle, task set) once; ``scalable`` plans each task once alone, builds the cost model of
:mod:`ltlplan.synth.team` from those plans and searches it, then plans each vehicle's own
tasks. ``lower_bound`` is :func:`team_lower_bound`, true on the real problem.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np

from ltlplan.exceptions import InputError, LtlplanError
from ltlplan.paths.lasso import LassoPath
from ltlplan.planning.result import INFEASIBLE, PlanResult
from ltlplan.synth.team import Model, local_search, rank_allocations
from ltlplan.workspace import TeamMember, Workspace

__all__ = ["MemberPlan", "TeamInfeasible", "TeamPlan", "TimedPath", "check_team",
           "min_separation", "mission_word_accepted", "plan_team", "team_lower_bound",
           "timed_path"]

#: ``method="auto"`` enumerates when there are at most this many assignments.
EXACT_LIMIT = 729


class TeamInfeasible(LtlplanError):
    """No allocation, or no plan keeping the separation (exit code 1)."""

    exit_code = 1


@dataclass(frozen=True)
class TimedPath:
    """A vehicle's planned positions: ``points`` (n, d) at times ``t`` (n,) in seconds, the
    start delay included. Before ``t[0]`` and after ``t[-1]`` the vehicle stays put, unless
    ``cycle`` (the index opening the recurring cycle, whose last point closes it) is given:
    then it flies the cycle again and again.

    >>> p = TimedPath("a", np.array([[0., 0], [2, 0]]), np.array([1., 3]))
    >>> p.position(np.array([0., 2, 9])).tolist()
    [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]
    """

    name: str
    points: np.ndarray
    t: np.ndarray
    cycle: int | None = None
    #: the index into ``points`` where each of the plan's waypoints is reached (one lap)
    marks: tuple[int, ...] = ()
    #: seconds after ``t[0]`` the plan proper ends when a way home follows it (None: at
    #: ``t[-1]``)
    done: float | None = None

    def waypoint_times(self) -> list[float]:
        """Return the planned time (s) each waypoint is reached, in the plan's order."""
        return [float(self.t[i]) for i in self.marks]

    @property
    def period(self) -> float:
        """The seconds of one cycle (0 when the vehicle stays at its end)."""
        return 0.0 if self.cycle is None else float(self.t[-1] - self.t[self.cycle])

    @property
    def finish(self) -> float:
        """The time the plan proper ends (the way home after it not counted)."""
        return float(self.t[-1] if self.done is None else self.t[0] + self.done)

    def position(self, t: np.ndarray) -> np.ndarray:
        """Return the positions (len(t), d) at the times ``t``."""
        t = np.asarray(t, dtype=float)
        if self.period > 0:
            c0 = float(self.t[self.cycle])
            t = np.where(t > self.t[-1], c0 + np.mod(t - c0, self.period), t)
        return np.stack([np.interp(t, self.t, self.points[:, d])
                         for d in range(self.points.shape[1])], axis=1)

    def delayed(self, seconds: float) -> TimedPath:
        return replace(self, t=self.t + seconds)

    def breakpoints(self, horizon: float) -> np.ndarray:
        """The times up to ``horizon`` where the velocity may change, cycles unrolled."""
        times = [self.t]
        if self.period > 0:
            lap = self.t[self.cycle:]
            n = math.ceil(max(0.0, horizon - self.t[-1]) / self.period)
            times += [lap + self.period * (i + 1) for i in range(n)]
        out = np.concatenate(times)
        return out[out <= horizon]


@dataclass(frozen=True)
class MemberPlan:
    """One vehicle's part: its tasks, its single-drone workspace (spec: ``hard`` and its
    tasks), the plan, its start delay (s) and its timed path."""

    name: str
    tasks: tuple[str, ...]
    workspace: Workspace
    result: PlanResult
    delay: float
    timed: TimedPath

    @property
    def time_s(self) -> float:
        """Seconds from the delayed start to the end of the first cycle."""
        return self.timed.finish - self.delay


@dataclass(frozen=True)
class TeamPlan:
    """The team's plan: the members, the separation kept, the makespan and total time (s),
    the closest pair over time, the lower bound of the makespan and the method."""

    members: tuple[MemberPlan, ...]
    separation: float | None
    makespan: float
    total_time: float
    min_separation: dict | None
    lower_bound: float
    method: str

    @property
    def gap(self) -> float:
        """The makespan over its lower bound (:func:`team_lower_bound`), less one."""
        if self.lower_bound <= 0:
            return 0.0
        return max(0.0, self.makespan / self.lower_bound - 1.0)


def _plan_time(result: PlanResult) -> float:
    """Seconds of a plan's prefix and one cycle (inf for no plan)."""
    if result.classification == INFEASIBLE or result.lasso is None:
        return math.inf
    if result.time_s is not None:
        return float(result.time_s)
    length = result.prefix_cost + result.suffix_cost
    return float(length / result.workspace.vehicle.v_cruise)


def member_workspace(ws: Workspace, member: TeamMember, tasks) -> Workspace:
    """Return ``member``'s single-drone workspace whose spec is ``hard`` and the ``tasks``
    ((name, formula, weight) triples), the weighted ones soft."""
    base = ws.for_member(member.name)
    hard = [f"({ws.spec})"] + [f"({f})" for _, f, w in tasks if w is None]
    soft = tuple((n, f, w) for n, f, w in tasks if w is not None)
    return replace(base, spec=" & ".join(hard), soft=base.soft + soft, tasks=())


#: A vehicle with more hard ``F`` tasks than this flies them in the model's order: a
#: conjunction of n ``F`` tasks is an automaton of 2^n states.
SEQUENCE_FROM = 3


def sequenced(tasks) -> str | None:
    """Return ``F (p1 & F (p2 & ... F pn))`` for hard tasks ``F p1``, ..., ``F pn`` in that
    order (it implies their conjunction, with an automaton linear in n), None when a task
    is not of that form.

    >>> sequenced([("a", "F a", None), ("b", "F (b & X c)", None)])
    'F ((a) & F (b & Xc))'
    """
    from ltlplan.interfaces import spot as spot_tool

    spot, _ = spot_tool._spot()
    inner = []
    for _, formula, _ in tasks:
        f = spot_tool.parse_formula(formula)
        if f.kind() != spot.op_F:
            return None
        inner.append(str(f[0]))
    text = f"F ({inner[-1]})"
    for p in reversed(inner[:-1]):
        text = f"F (({p}) & {text})"
    return text


class _Planner:
    """Plans (vehicle, task set) once each; ``orders`` (the model's) sequence big sets."""

    def __init__(self, ws: Workspace, plan_kwargs: dict) -> None:
        from ltlplan.planning.plan import plan

        self.ws, self.kwargs, self._plan = ws, plan_kwargs, plan
        self.cache: dict[tuple[int, frozenset[int]], tuple[Workspace, PlanResult]] = {}
        self.orders: dict[tuple[int, frozenset[int]], tuple[int, ...]] = {}

    def workspace(self, k: int, tasks: frozenset[int]) -> Workspace:
        order = self.orders.get((k, tasks), tuple(sorted(tasks)))
        chosen = [self.ws.tasks[j] for j in order]
        mws = member_workspace(self.ws, self.ws.vehicles[k], chosen)
        hard = [t for t in chosen if t[2] is None]
        chain = sequenced(hard) if len(hard) > SEQUENCE_FROM else None
        if chain is None:
            return mws
        return replace(mws, spec=f"({self.ws.spec}) & {chain}")

    def planned(self, k: int, tasks: frozenset[int]) -> tuple[Workspace, PlanResult]:
        key = (k, tasks)
        if key not in self.cache:
            mws = self.workspace(k, tasks)
            self.cache[key] = (mws, self._plan(mws, **self.kwargs))
        return self.cache[key]

    def alone(self, k: int, j: int) -> PlanResult:
        """The plan of task ``j`` alone for vehicle ``k``: on the task's own cropped site
        when one plans (:func:`_cropped`), else on the whole site."""
        for small in _cropped(self.ws, self.workspace(k, frozenset({j})), j):
            try:
                r = self._plan(small, **self.kwargs)
            except LtlplanError:
                continue
            if r.lasso is not None and r.feasible:
                return r
        return self.result(k, frozenset({j}))

    def result(self, k: int, tasks: frozenset[int]) -> PlanResult:
        return self.planned(k, tasks)[1]

    def cost(self, k: int, tasks: frozenset[int]) -> tuple[float, float]:
        """(weight given up, seconds flown): the waypoints' flight, as the timed path."""
        mws, r = self.planned(k, tasks)
        if math.isinf(_plan_time(r)):
            return (r.given_up_weight, math.inf)
        return (r.given_up_weight, timed_path("", mws, r).finish)


def _hover_at(ws: Workspace, result: PlanResult) -> dict[int, float]:
    """Seconds held at each waypoint index (the actions' hovers, sorties' swaps)."""
    if not result.sortie_plan:
        # each action the formula asks for is held at the first waypoint in its region
        # (its hover point: the run is simplified round it)
        from ltlplan.interfaces import spot as spot_tool

        asked = set(spot_tool.formula_aps(spot_tool.parse_formula(result.formula)))
        out: dict[int, float] = {}
        for a in ws.actions:
            k = next((k for k, w in enumerate(result.waypoints) if a.at in w.labels), None)
            if a.name in asked and k is not None and a.hover > 0:
                out[k] = out.get(k, 0.0) + a.hover
        return out
    out, base = {}, 0
    swaps = {s.region: s.swap_time for s in ws.stations}
    for s in result.sortie_plan:
        for k, action in s.actions:
            out[base + k] = out.get(base + k, 0.0) + action.hover
        end = base + len(s.waypoints) - 1
        out[end] = out.get(end, 0.0) + swaps.get(s.end, 0.0) * (s is not result.sortie_plan[-1])
        base += len(s.waypoints)
    return out


def _way_home(ws: Workspace, result: PlanResult) -> tuple[tuple[float, float], ...]:
    """The ``rtl`` way home of a plan that does not recur (none otherwise, or when ``auto``
    lands instead)."""
    from ltlplan.planning.ending import plan_ending

    if result.sortie_plan or LassoPath.of(result.waypoints, ws.start[:2]).recurs:
        return ()
    ending = plan_ending(result, "auto", ws.start[:2])
    return tuple(ending.waypoints) if ending.kind == "rtl" else ()


def timed_path(name: str, ws: Workspace, result: PlanResult, delay: float = 0.0,
               home: bool = False) -> TimedPath:
    """Return the timed path of a plan on ``ws``: from the start, its waypoints at
    ``v_cruise`` with each hover held, its cycle once (then repeated), ``delay`` s late;
    with ``home``, a plan that does not recur then flies its ``rtl`` way home."""
    holds = _hover_at(ws, result)
    path = LassoPath.of(result.waypoints, ws.start[:2])
    way = _way_home(ws, result) if home else ()
    pts: list[tuple[float, float]] = [path.start]
    wait: list[float] = [0.0]
    for k, p in enumerate(path.prefix + path.cycle):
        pts.append(p)
        wait.append(holds.get(k, 0.0))
    cycle = None
    if path.recurs:
        cycle = 1 + len(path.prefix)
        pts.append(path.cycle[0])
        wait.append(wait[cycle])
    points, times, marks, now = [], [], [], float(delay)
    for k, p in enumerate(pts):
        if k:
            now += math.dist(pts[k - 1], p) / ws.vehicle.v_cruise
        points.append(p)
        times.append(now)
        if 0 < k <= len(result.waypoints):
            marks.append(len(points) - 1)
        if wait[k] > 0:
            if cycle is not None and k == cycle:
                cycle = len(points) - 1  # the cycle opens where its hover does
            now += wait[k]
            points.append(p)
            times.append(now)
    finish = now
    for p in way:
        now += math.dist(points[-1], p) / ws.vehicle.v_cruise
        points.append(p)
        times.append(now)
    return TimedPath(name, np.asarray(points, dtype=float), np.asarray(times), cycle,
                     tuple(marks), finish - delay if way else None)


def _pair_min(a: TimedPath, b: TimedPath, horizon: float) -> tuple[float, float]:
    """The least distance of two timed paths up to ``horizon`` and when: the relative
    motion is linear between the merged breakpoints, minimised in closed form on each."""
    t = np.unique(np.concatenate([[0.0, horizon], a.breakpoints(horizon),
                                  b.breakpoints(horizon)]))
    t = t[(t >= 0) & (t <= horizon)]
    rel = a.position(t) - b.position(t)
    if len(t) == 1:
        return float(np.linalg.norm(rel[0])), float(t[0])
    r0, dr, dt = rel[:-1], np.diff(rel, axis=0), np.diff(t)
    den = (dr * dr).sum(axis=1)
    s = np.where(den > 0, -(r0 * dr).sum(axis=1) / np.where(den > 0, den, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    d = np.linalg.norm(r0 + s[:, None] * dr, axis=1)
    i = int(np.argmin(d))
    return float(d[i]), float(t[i] + s[i] * dt[i])


def horizon_of(paths) -> float:
    """Seconds the separation is checked over: every finish, and one more lap of the
    longest cycle."""
    return max((float(p.t[-1]) for p in paths), default=0.0) + max((p.period for p in paths),
                                                             default=0.0)


def min_separation(paths) -> dict | None:
    """Return ``{distance, t, pair}`` of the closest pair of timed paths over time (None
    for fewer than two)."""
    paths = list(paths)
    horizon = horizon_of(paths)
    best = None
    for a, b in itertools.combinations(paths, 2):
        d, t = _pair_min(a, b, horizon)
        if best is None or d < best["distance"]:
            best = {"distance": d, "t": t, "pair": [a.name, b.name]}
    return best


def _conflicts(paths: list[TimedPath], separation: float, who: int | None = None):
    """The pairs (i, j, distance, t) closer than ``separation`` (only those with ``who``)."""
    horizon = horizon_of(paths)
    out = []
    for i, j in itertools.combinations(range(len(paths)), 2):
        if who is not None and who not in (i, j):
            continue
        d, t = _pair_min(paths[i], paths[j], horizon)
        if d < separation:
            out.append((i, j, d, t))
    return sorted(out, key=lambda c: c[3])


#: Start delays are found to this many seconds (then rounded up to a clear one).
DELAY_TOL = 0.01


def _least_delay(current: list[TimedPath], who: int, separation: float, step: float,
                 limit: float) -> float | None:
    """The least extra start delay (s) of vehicle ``who`` clearing it of every other: the
    first clear one in steps of ``step``, then bisected against the conflicting one before
    it down to :data:`DELAY_TOL` (the delay returned is always a clear one); None up to
    ``limit``."""
    def clear(extra: float) -> bool:
        trial = list(current)
        trial[who] = current[who].delayed(extra)
        return not _conflicts(trial, separation, who)

    lo, hi = 0.0, step
    while not clear(hi):
        lo, hi = hi, hi + step
        if hi > limit:
            return None
    while hi - lo > DELAY_TOL:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if clear(mid) else (mid, hi)
    return hi


def _delays(paths: list[TimedPath], separation: float, speed: float) -> list[float]:
    """The start delays that keep every pair ``separation`` apart: for the earliest
    conflict's pair, the least delay of either (:func:`_least_delay`) that clears it of
    every other vehicle, the one finishing the team sooner, until none is left. Raises
    :class:`TeamInfeasible`."""
    delays = [0.0] * len(paths)
    step = separation / (2 * speed)
    limit = 2 * horizon_of(paths) + step
    for _ in range(4 * len(paths) ** 2):
        current = [p.delayed(d) for p, d in zip(paths, delays, strict=True)]
        found = _conflicts(current, separation)
        if not found:
            return delays
        i, j, d, t = found[0]
        best = None
        for who in (i, j):
            extra = _least_delay(current, who, separation, step, limit)
            if extra is None:
                continue
            finish = max(p.finish + (extra if k == who else 0.0)
                         for k, p in enumerate(current))
            if best is None or (finish, extra) < best[:2]:
                best = (finish, extra, who)
        if best is None:
            raise TeamInfeasible(
                f"'{paths[i].name}' and '{paths[j].name}' come {d:.3g} m apart at "
                f"t = {t:.1f} s, closer than team.separation {separation:g} m, and no start "
                "delay parts them")
        delays[best[2]] += best[1]
    raise TeamInfeasible("no start delays found that keep every pair team.separation apart")


#: Allocations tried after the best when start delays lengthen it (exact, scalable).
CANDIDATES = {"exact": 24, "scalable": 3}


def _exact(ws: Workspace, planner: _Planner) -> tuple[list, float]:
    """Every assignment's sets, best key first (see :func:`plan_team`), and the bound."""
    ranked = rank_allocations(len(ws.vehicles), len(ws.tasks), planner.cost)
    out = [(key, [frozenset(j for j, a in enumerate(assign) if a == k)
                  for k in range(len(ws.vehicles))]) for key, assign in ranked]
    return out, team_lower_bound(ws)


def _window(ws: Workspace, formula: str, pts: list) -> tuple[int, int]:
    """The shortest stretch ``pts[a..b]`` of a path whose flight, staying at ``pts[b]``
    after it, satisfies ``formula`` (latest ``a``, then earliest ``b``; the whole path when
    no stretch does, as for a recurrent task): where the task is done, not where the path
    first crosses its regions (a path may cross a corridor backwards on its way)."""
    from ltlplan.interfaces import spot as spot_tool
    from ltlplan.paths.verify import lasso_letters

    f = spot_tool.parse_formula(formula)
    legs = [lasso_letters(ws, p, [], [q]) for p, q in itertools.pairwise(pts)]
    at = [lasso_letters(ws, pts[0], [], [pts[0]])[1][0]] + [c[0] for _, c in legs]

    def holds(a: int, b: int) -> bool:
        word: list = []
        for letter in (x for pre, _ in legs[a:b] for x in pre):
            if not word or word[-1] != letter:
                word.append(letter)
        if word and word[-1] == at[b]:
            word.pop()
        return spot_tool.lasso_word_accepted(f, word, [at[b]], ws.aps)

    last = len(pts) - 1
    a = next((a for a in range(last, -1, -1) if holds(a, last)), None)
    if a is None:
        return 0, last
    return a, next(b for b in range(a, last + 1) if holds(a, b))


def _task_points(ws: Workspace, j: int, result: PlanResult) -> tuple:
    """Where the plan of task ``j`` alone starts and ends doing it (:func:`_window`), the
    metres between, and its hovers."""
    path = LassoPath.of(result.waypoints, result.workspace.start[:2])
    pts = path.vertices()
    a, b = _window(result.workspace, ws.tasks[j][1], pts)
    inner = sum(math.dist(p, q) for p, q in itertools.pairwise(pts[a:b + 1]))
    hold = sum(_hover_at(result.workspace, result).values())
    return pts[a], pts[b], inner, hold


def _cropped(ws: Workspace, mws: Workspace, j: int) -> list[Workspace]:
    """``mws`` (task ``j`` alone) cropped to its regions' box and a margin, from each
    free start to try (the nearest vehicle's start brought into the box, then each region's
    centre): a small grid, so each task's own plan is cheap (none when the task names no
    region)."""
    import shapely
    from shapely.ops import nearest_points

    from ltlplan.interfaces import spot as spot_tool

    names = set(spot_tool.formula_aps(spot_tool.parse_formula(ws.tasks[j][1])))
    shapes = [r.shape.geometry for r in ws.regions if r.name in names]
    if not shapes:
        return []
    margin = max(10.0, 8 * ws.resolution,
                 *(2 * o.safety_radius for o in ws.obstacles if not o.is_line))
    x0, y0, x1, y1 = shapely.union_all(shapes).bounds
    bx0, by0, bx1, by1 = ws.bounds
    box = (max(bx0, x0 - margin), max(by0, y0 - margin), min(bx1, x1 + margin),
           min(by1, y1 + margin))
    inner = shapely.box(*box).buffer(-margin / 2)
    tries = [shapely.Point(mws.start[:2])] + [s.centroid for s in shapes]
    zones = shapely.union_all([o.geometry.buffer(o.safety_radius + 2 * ws.resolution)
                               for o in ws.obstacles]) if ws.obstacles else None
    out = []
    for p in tries:
        if not inner.is_empty and not inner.contains(p):
            p = nearest_points(inner, p)[0]
        if zones is not None and zones.contains(p):
            continue
        out.append(replace(mws, bounds=box, start=(p.x, p.y, mws.start[2])))
    return out


def _nearest_member(ws: Workspace, j: int) -> int:
    """The vehicle whose start is nearest the task's regions (or the first)."""
    names = set(ws.tasks[j][1].replace("(", " ").replace(")", " ").split())
    shapes = [r.shape.geometry.centroid for r in ws.regions if r.name in names]
    if not shapes:
        return 0
    c = np.mean([(s.x, s.y) for s in shapes], axis=0)
    return int(np.argmin([math.dist(c, m.start[:2]) for m in ws.vehicles]))


def _grid_graph(ws: Workspace):
    """The 8-connected grid (twice the site's resolution) of the model's legs: a cell is
    blocked within ``0.75 res`` of an obstacle's safety zone and a diagonal step needs both
    corner cells free, so that no step slips through a thin zone (a conductor's). Returns
    the CSR graph, the cell centres (N, 2), the free mask and the cell of points."""
    import shapely
    from scipy.sparse import coo_matrix

    xmin, ymin, xmax, ymax = ws.bounds
    res = 2 * ws.resolution
    nx, ny = max(1, round((xmax - xmin) / res)), max(1, round((ymax - ymin) / res))
    xs, ys = xmin + (np.arange(nx) + 0.5) * res, ymin + (np.arange(ny) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    zones = [o.geometry.buffer(o.safety_radius + 0.75 * res) for o in ws.obstacles]
    blocked = (shapely.contains_xy(shapely.union_all(zones), gx, gy) if zones
               else np.zeros(gx.shape, dtype=bool))
    free = ~blocked
    idx = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, w = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        sx = slice(0, nx - dx)
        sy = slice(max(0, -dy), ny - max(0, dy))
        tx, ty = slice(dx, nx), slice(max(0, dy), ny - max(0, -dy) or None)
        ok = free[sx, sy] & free[tx, ty]
        if dx and dy:  # both corner cells free
            ok &= free[tx, sy] & free[sx, ty]
        a, b = idx[sx, sy][ok], idx[tx, ty][ok]
        rows += [a, b]
        cols += [b, a]
        w += [np.full(2 * a.size, res * math.hypot(dx, dy))]
    graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(nx * ny, nx * ny)).tocsr()
    centres = np.stack([gx.ravel(), gy.ravel()], axis=1)

    def cell(p: np.ndarray) -> np.ndarray:
        i = np.clip(((p[:, 0] - xmin) / res).astype(int), 0, nx - 1)
        j = np.clip(((p[:, 1] - ymin) / res).astype(int), 0, ny - 1)
        return idx[i, j]

    return graph, centres, free.ravel(), cell


def _grid_metres(ws: Workspace, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Metres (sources x targets) of the shortest ways between the points on the grid of
    :func:`_grid_graph` round every obstacle's safety zone (one multi-source Dijkstra): the
    model's legs (a straight leg would cross a conductor). A point in a blocked cell (a
    start beside a tower) joins the grid at its nearest free cell, the straight way there
    added."""
    from scipy.sparse.csgraph import dijkstra
    from scipy.spatial import cKDTree

    graph, centres, free, cell = _grid_graph(ws)
    tree = cKDTree(centres[free])
    free_ids = np.flatnonzero(free)

    def snap(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = cell(p)
        off = np.zeros(len(p))
        bad = ~free[c]
        if bad.any():
            d, i = tree.query(p[bad])
            c[bad], off[bad] = free_ids[i], d
        return c, off

    src, s_off = snap(sources)
    dst, d_off = snap(targets)
    uniq = np.unique(src)
    dist = dijkstra(graph, indices=uniq)
    row = {c: k for k, c in enumerate(uniq)}
    out = dist[[row[c] for c in src]][:, dst] + s_off[:, None] + d_off[None, :]
    straight = np.hypot(*(sources[:, None, :] - targets[None, :, :]).transpose(2, 0, 1))
    return np.where(np.isfinite(out), np.maximum(out, straight), np.inf)


def _scalable(ws: Workspace, planner: _Planner) -> tuple[list, float]:
    """The model's allocations (each task planned alone once), best key first: the local
    search's and the others it visited; and the model's lower bound."""
    rows = []
    for j in range(len(ws.tasks)):
        k = _nearest_member(ws, j)
        r = planner.alone(k, j)
        if r.lasso is None:
            name, _, weight = ws.tasks[j]
            if weight is None:
                raise TeamInfeasible(f"{ws.path}: spec.tasks[{j}]: task '{name}' is "
                                     f"infeasible for '{ws.vehicles[k].name}': {r.reason}")
            rows.append((ws.vehicles[k].start[:2], ws.vehicles[k].start[:2], 0.0, 0.0))
            continue
        rows.append(_task_points(ws, j, r))
    starts = np.array([m.start[:2] for m in ws.vehicles], dtype=float)
    entry = np.array([r[0] for r in rows], dtype=float).reshape(-1, 2)
    leave = np.array([r[1] for r in rows], dtype=float).reshape(-1, 2)
    metres = _grid_metres(ws, np.concatenate([starts, leave]), entry)
    model = Model(metres[:len(starts)],
                  np.array([m.vehicle.v_cruise for m in ws.vehicles], dtype=float),
                  metres[len(starts):], np.array([r[2] for r in rows], dtype=float),
                  np.array([r[3] for r in rows], dtype=float))
    seen: dict = {}
    local_search(model, seen=seen)
    ranked = sorted(((0.0, *key), list(sets)) for sets, key in seen.items())
    for _, sets in ranked[:CANDIDATES["scalable"]]:
        for k, tasks in enumerate(sets):
            planner.orders[(k, tasks)] = model.route(k, tasks)[1]
    return ranked, team_lower_bound(ws)


def _visits(ws: Workspace, formula: str) -> tuple[list, float]:
    """The region shapes every word satisfying ``formula`` must visit (an AP ``a`` with
    ``formula -> F a``: a region, or an action's region), and the hovers of the actions
    it must take."""
    from ltlplan.interfaces import spot as spot_tool

    f = spot_tool.parse_formula(formula)
    shapes = {r.name: r.shape.geometry for r in ws.regions}
    actions = {a.name: a for a in ws.actions}
    must, hover = [], 0.0
    for ap in spot_tool.formula_aps(f):
        if ap not in shapes and ap not in actions:
            continue
        if not spot_tool.implies(f, spot_tool.parse_formula(f"F {ap}")):
            continue
        if ap in actions:
            hover += actions[ap].hover
            ap = actions[ap].at
        if ap in shapes:
            must.append(shapes[ap])
    return must, hover


def _reach_bound(start, must: list) -> float:
    """The metres no path from ``start`` visiting every shape of ``must`` flies less than:
    the least, over the orders of visit, of the straight distances from one shape to the
    next (each visit is a point of its shape); for more than 5 shapes, the farthest one."""
    import shapely

    p = shapely.Point(start)
    if not must:
        return 0.0
    if len(must) > 5:
        return max(float(g.distance(p)) for g in must)
    best = math.inf
    for order in itertools.permutations(range(len(must))):
        d = float(must[order[0]].distance(p))
        d += sum(float(must[a].distance(must[b])) for a, b in itertools.pairwise(order))
        best = min(best, d)
    return best


def team_lower_bound(ws: Workspace) -> float:
    """Return seconds no team plan's makespan (timed as :func:`timed_path` times it, at
    each vehicle's ``v_cruise``, delays and way home aside) can beat: some vehicle does each
    hard task, and whoever does task ``j`` must fly from its start to every region the task
    must visit (:func:`_visits`) and hold the actions it must take, so the bound is the
    largest, over hard tasks, of the least, over vehicles, of that flight's straight-line
    time (:func:`_reach_bound`) plus the hovers. True on the real problem (obstacles only
    lengthen a flight), and weak when one task is short next to the whole mission."""
    out = 0.0
    for _, formula, weight in ws.tasks:
        if weight is not None:
            continue
        must, hover = _visits(ws, formula)
        out = max(out, min(_reach_bound(m.start[:2], must) / m.vehicle.v_cruise + hover
                           for m in ws.vehicles))
    return out


def _method(ws: Workspace, method: str) -> str:
    if method not in ("auto", "exact", "scalable"):
        raise InputError(f"--method: must be auto, exact or scalable, got {method!r}")
    if method != "auto":
        return method
    return "exact" if len(ws.vehicles) ** len(ws.tasks) <= EXACT_LIMIT else "scalable"


def plan_team(ws: Workspace, *, method: str = "auto", home: bool = True,
              **plan_kwargs) -> TeamPlan:
    """Return the team's plan (see the module's docstring); with ``home``, a vehicle whose
    plan does not recur flies home after it as its mission file's ``rtl`` ending does (the
    timed path, hence the separation, includes it). ``plan_kwargs`` go to every
    :func:`~ltlplan.planning.plan.plan` call. Raises :class:`TeamInfeasible` (exit 1) when a
    vehicle's mission has no plan or no delays keep the separation, :class:`InputError` for
    a site without vehicles."""
    if not ws.vehicles:
        raise InputError(f"{ws.path}: vehicles: a team plan needs vehicles [{{name, start}}]")
    if ws.spec is None:
        raise InputError(f"{ws.path}: spec: a team needs spec: {{hard, tasks}}")
    chosen = _method(ws, method)
    planner = _Planner(ws, plan_kwargs)
    ranked, bound = (_exact if chosen == "exact" else _scalable)(ws, planner)
    best, failure = None, None
    for key, sets in ranked[:CANDIDATES[chosen]]:
        # delays only lengthen a plan: an allocation no faster before them cannot win
        if best is not None and key[:2] >= (best[0][0], best[0][1]):
            break
        try:
            team = _separated(ws, _members(ws, planner, sets, home), bound, chosen)
        except TeamInfeasible as err:
            failure = failure or err
            continue
        weight = sum(m.result.given_up_weight for m in team.members)
        mine = (weight, team.makespan, team.total_time)
        if best is None or mine < best[0]:
            best = (mine, team)
    if best is None:
        raise failure
    return best[1]


def mission_word_accepted(ws: Workspace, tasks, prefix, cycle) -> dict[str, bool]:
    """Return, for the lasso word ``prefix (cycle)^omega``, whether it satisfies the hard
    formula ``ws.spec`` (key ``hard``) and each task (by name), by Spot, each formula on its
    own: exact for their conjunction, the vehicle's mission, whose automaton would grow
    as 2^n with n ``F`` tasks. ``ws`` is the team's site, ``tasks`` the names."""
    from ltlplan.interfaces import spot as spot_tool

    formulas = {"hard": ws.spec} | {n: f for n, f, _ in ws.tasks if n in tasks}
    return {name: spot_tool.lasso_word_accepted(spot_tool.parse_formula(f), prefix, cycle,
                                                ws.aps)
            for name, f in formulas.items()}


def _mission_checked(ws: Workspace, name: str, mws: Workspace, r: PlanResult,
                     tasks: tuple[str, ...]) -> PlanResult:
    """``r`` with ``verified["mission"]``: its path's word (the one its verification read)
    against the vehicle's mission itself (:func:`mission_word_accepted`), not the sequenced
    formula it was planned for.
    A soft task given up is not asked for. Raises :class:`TeamInfeasible` when it fails."""
    if r.verification is None or not r.verification.letters[1]:
        return r
    prefix, cycle = r.verification.letters  # the word the planner verified, actions in it
    soft_kept = {n for n, _, w in ws.tasks if w is not None} & set(tasks)
    kept = [n for n in tasks if n not in soft_kept
            or any(s.get("name") == n and s.get("kept") for s in r.soft)]
    ok = mission_word_accepted(ws, kept, prefix, cycle)
    if not all(ok.values()):
        bad = ", ".join(n for n, v in ok.items() if not v)
        raise TeamInfeasible(f"{ws.path}: '{name}': the plan's word fails {bad}")
    return replace(r, verified={**(r.verified or {}), "mission": ok})


def _members(ws: Workspace, planner: _Planner, sets, home: bool) -> list[MemberPlan]:
    """Each vehicle's plan of its task set, undelayed. Raises :class:`TeamInfeasible`."""
    members = []
    for k, (member, tasks) in enumerate(zip(ws.vehicles, sets, strict=True)):
        r = planner.result(k, tasks)
        names = tuple(ws.tasks[j][0] for j in sorted(tasks))
        if r.lasso is None or not r.feasible:
            raise TeamInfeasible(f"{ws.path}: vehicles[{k}]: '{member.name}' has no plan for "
                                 f"its tasks {', '.join(names) or '(none)'}: {r.reason}")
        mws = planner.planned(k, tasks)[0]
        r = _mission_checked(ws, member.name, mws, r, names)
        members.append(MemberPlan(member.name, names, mws, r, 0.0,
                                  timed_path(member.name, mws, r, home=home)))
    return members


def _separated(ws: Workspace, members: list[MemberPlan], bound: float, method: str) -> TeamPlan:
    """The team plan with start delays keeping the separation, its closest pair checked."""
    paths = [m.timed for m in members]
    sep = ws.team_separation
    if sep is not None and len(paths) > 1:
        speed = max(m.workspace.vehicle.v_cruise for m in members)
        delays = _delays(paths, sep, speed)
        members = [replace(m, delay=d, timed=m.timed.delayed(d))
                   for m, d in zip(members, delays, strict=True)]
    closest = min_separation([m.timed for m in members])
    if sep is not None and closest is not None and closest["distance"] < sep:
        raise TeamInfeasible(f"'{closest['pair'][0]}' and '{closest['pair'][1]}' come "
                             f"{closest['distance']:.3g} m apart at t = {closest['t']:.1f} s, "
                             f"closer than team.separation {sep:g} m")
    finishes = [m.timed.finish for m in members]
    makespan = max(finishes, default=0.0)
    total = float(sum(m.time_s for m in members))
    return TeamPlan(tuple(members), sep, makespan, total, closest,
                    bound, method)


def check_team(ws: Workspace, **plan_kwargs) -> dict:
    """Return whether a team site's tasks can be done, and by whom: ``{classification,
    reason, vehicles: [{name, classification, reason, tasks}], tasks: [{name, vehicles}]}``.

    Each vehicle's ``hard`` is planned from its own start; each task once alone (on its
    cropped site, :func:`_cropped`), and a vehicle counts as able to do it when the legs'
    grid (:func:`_grid_graph`) leads from its start to where the task is done; a task no
    vehicle reaches so is planned exactly for each vehicle in turn before it is declared
    impossible. ``infeasible`` names a hard task no vehicle can do (or a site where no
    vehicle can fly ``hard``); a soft one is only reported."""
    if not ws.vehicles or ws.spec is None:
        raise InputError(f"{ws.path}: vehicles: a team check needs vehicles and spec.tasks")
    planner = _Planner(ws, plan_kwargs)
    vehicles = []
    for k, m in enumerate(ws.vehicles):
        r = planner.result(k, frozenset())
        vehicles.append({"name": m.name, "classification": r.classification,
                         "reason": r.reason, "tasks": []})
    flying = [k for k, v in enumerate(vehicles) if v["classification"] != INFEASIBLE]
    entries = []
    for j in range(len(ws.tasks)):
        r = planner.alone(_nearest_member(ws, j), j)
        entries.append(_task_points(ws, j, r)[0] if r.lasso is not None and r.feasible
                       else None)
    known = [j for j, e in enumerate(entries) if e is not None]
    starts = np.array([m.start[:2] for m in ws.vehicles], dtype=float)
    metres = np.full((len(starts), len(ws.tasks)), np.inf)
    if known:
        metres[:, known] = _grid_metres(ws, starts, np.array([entries[j] for j in known]))
    tasks = []
    for j, (name, _, _) in enumerate(ws.tasks):
        able = [k for k in flying if np.isfinite(metres[k, j])]
        if not able:
            able = next(([k] for k in flying if planner.result(k, frozenset({j})).feasible
                         and planner.result(k, frozenset({j})).lasso is not None), [])
        for k in able:
            vehicles[k]["tasks"].append(name)
        tasks.append({"name": name, "vehicles": [ws.vehicles[k].name for k in able]})
    missing = [t["name"] for t, (_, _, w) in zip(tasks, ws.tasks, strict=True)
               if not t["vehicles"] and w is None]
    if not flying:
        reason = "no vehicle can fly hard from its start"
    elif missing:
        reason = f"no vehicle can do task {', '.join(missing)}"
    else:
        reason = "every task can be done by some vehicle"
    return {"classification": INFEASIBLE if missing or not flying else "feasible",
            "reason": reason, "vehicles": vehicles, "tasks": tasks}

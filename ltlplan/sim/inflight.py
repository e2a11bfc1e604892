"""What a flight does when it learns something its plan did not know: an obstacle sensed
(``known: false``), or a run stuck against one. The loop stops the rollout at the event
(:data:`ltlplan.sim.rollout.EVENT`); :class:`InFlight` decides, per rollout, whether the
rest of its path still keeps the new obstacle's safety radius plus the inflation, and if
not replans from where it is (:func:`ltlplan.planning.replan.replan`) and hands back the
:class:`~ltlplan.sim.flight.Leg` it flies on: the new path, or, with no plan left, the
hold of where it is. Every adoption is logged."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import shapely

from ltlplan.control.law import path_point
from ltlplan.control.modes import HOLD, NOMINAL, RELAXED
from ltlplan.geometry import OBS, labels_at
from ltlplan.planning import FEASIBLE, INFEASIBLE, POSSIBLY_FEASIBLE
from ltlplan.planning.replan import Replan, ReplanSite, replan
from ltlplan.sim.flight import FlightPlan, FlightSetup, Leg
from ltlplan.sim.records import EV_STUCK, EV_TARGET, Loop
from ltlplan.workspace import Workspace

__all__ = ["NO_TARGET", "Adoption", "FlightLog", "InFlight", "TargetWindow", "intercept_time",
           "labels_in_time", "path_unverified", "set_window", "target_window"]

MODE_OF = {FEASIBLE: NOMINAL, POSSIBLY_FEASIBLE: RELAXED, INFEASIBLE: HOLD}


@dataclass(frozen=True)
class Adoption:
    """A path (index into :attr:`FlightLog.paths`) a rollout adopted at ``t``: the plan's
    (``reason`` ``plan``) or a replan's, with its cost and class."""

    t: float
    reason: str
    cost: float | None
    classification: str
    path: int
    #: arc length (as recorded) at which the rollout started on it
    s0: float = 0.0

    def to_dict(self) -> dict:
        """The JSON object of a replan: ``{t, reason, cost, classification}``."""
        return {"t": self.t, "reason": self.reason, "cost": self.cost,
                "classification": self.classification}


@dataclass(frozen=True)
class FlightLog:
    """Per rollout, the paths it adopted in order (the first is the plan's) and its final
    class; the paths themselves (:class:`~ltlplan.paths.follow.TrackedPath`) and their
    flight plans; the names of the obstacles unknown to the plan."""

    paths: tuple = ()
    flights: tuple = ()
    adopted: tuple[tuple[Adoption, ...], ...] = ()
    unknown: tuple[str, ...] = ()

    def replans(self, k: int) -> list[dict]:
        """The replans of rollout ``k``: every adoption after the plan's."""
        return [a.to_dict() for a in self.adopted[k][1:]] if self.adopted else []

    def final_classification(self, k: int, default: str) -> str:
        """The class of rollout ``k``'s last adoption."""
        return self.adopted[k][-1].classification if self.adopted else default


#: Replans per event that re-aim at a moving target from the arrival the last one estimated.
INTERCEPT_ROUNDS = 3
#: Bisection steps for the ends of a moving target's arrival window.
WINDOW_BISECTIONS = 30
#: The farthest (seconds) a moving target's window is searched for on either side.
WINDOW_SPAN = 600.0


def labels_in_time(obstacles, regions, points, times, relaxed: bool = False
                   ) -> list[tuple[str, ...]]:
    """Return, per point, the sorted APs that hold there at its time: moving regions and
    obstacles (``velocity``) where they are at ``times`` (n,), the rest as
    :func:`labels_at` (whose output it is when nothing moves).

    >>> from ltlplan.geometry import Disc, Region
    >>> g = Region("g", Disc((0.0, 0.0), 1.0), velocity=(1.0, 0.0))
    >>> labels_in_time((), (g,), [[2.0, 0.0], [2.0, 0.0]], [0.0, 2.0])
    [(), ('g',)]
    """
    moving = [r for r in regions if r.moving]
    movers = [o for o in obstacles if getattr(o, "moving", False)]
    if not (moving or movers):
        return labels_at(obstacles, regions, points, relaxed)
    still = tuple(r for r in regions if not r.moving)
    fixed = tuple(o for o in obstacles if not getattr(o, "moving", False))
    out = labels_at(fixed, still, points, relaxed) if (fixed or still) else \
        [()] * len(np.asarray(points).reshape(-1, 2))
    names = [r.name for r in moving] + [o.name for o in movers]
    inside = [r.contains_at(points, times) for r in moving] + [
        o.distance_at(points, times) < o.keep_out(relaxed) for o in movers]
    hit = [{n for n, m in zip(names, inside) if m[i]} for i in range(len(out))]
    in_obstacle = [{OBS} if any(m[i] for m in inside[len(moving):]) else set()
                   for i in range(len(out))]
    return [tuple(sorted({*lb, *h, *o})) for lb, h, o in zip(out, hit, in_obstacle)]


@dataclass(frozen=True)
class TargetWindow:
    """A moving target's place on a path: arc length ``s`` (-1: none ahead), the arrival
    estimated there (``arrival``, s) and the arrival times for which the region still covers
    it, ``[lo, hi]`` (empty when it does not at ``arrival``)."""

    s: float
    arrival: float = math.nan
    lo: float = math.inf
    hi: float = -math.inf
    name: str = ""

    @property
    def holds(self) -> bool:
        """True without a target ahead, or when the estimated arrival is in the window."""
        return self.s < 0 or self.lo <= self.arrival <= self.hi


NO_TARGET = TargetWindow(-1.0, lo=-math.inf, hi=math.inf)


def set_window(st, k: int, window: TargetWindow) -> None:
    """Give rollout ``k``'s loop state the window (see :class:`TargetWindow`)."""
    st.goal_s[k], st.goal_lo[k], st.goal_hi[k] = window.s, window.lo, window.hi


def _edge(region, point, inside: float, outside: float) -> float:
    """The time between ``inside`` and ``outside`` where ``region`` stops covering ``point``."""
    for _ in range(WINDOW_BISECTIONS):
        mid = 0.5 * (inside + outside)
        if region.contains_at([point], mid)[0]:
            inside = mid
        else:
            outside = mid
    return inside


def target_window(path, regions, t: float, sp: float, v_est: float) -> TargetWindow:
    """Return the :class:`TargetWindow` of the first moving region ``path`` enters beyond arc
    length ``sp``, at time ``t`` flying at ``v_est``: its place is the last vertex of that
    stretch inside the region (as planned), the arrival ``t`` plus the arc length to there
    at ``v_est``."""
    moving = {r.name: r for r in regions if r.moving}
    if path is None or not moving:
        return NO_TARGET
    ahead = [i for i in range(len(path.s)) if path.s[i] > sp - 1e-9
             and moving.keys() & set(path.labels[i])]
    if not ahead:
        return NO_TARGET
    j = ahead[0]
    name = min(moving.keys() & set(path.labels[j]))
    while j + 1 < len(path.s) and name in path.labels[j + 1]:
        j += 1
    region, point = moving[name], path.points[j]
    arrival = t + max(float(path.s[j]) - sp, 0.0) / v_est
    if not region.contains_at([point], arrival)[0]:
        return TargetWindow(float(path.s[j]), arrival, name=name)
    # the region covers the point over an interval (convex shapes; else its part around
    # the arrival): stepped out to beyond each end, then bisected
    size = max(region.bounds[2] - region.bounds[0], region.bounds[3] - region.bounds[1])
    step = max(size / math.hypot(*region.velocity) / 8, 1e-3)
    ends = []
    for sign in (-1.0, 1.0):
        inside = arrival
        while abs(inside - arrival) < WINDOW_SPAN and region.contains_at(
                [point], inside + sign * step)[0]:
            inside += sign * step
        ends.append(_edge(region, point, inside, inside + sign * step))
    return TargetWindow(float(path.s[j]), arrival, ends[0], ends[1], name)


def intercept_time(regions, pose, t: float, v_est: float) -> float:
    """Return the time (from ``t``) a vehicle at ``pose`` flying straight at ``v_est`` needs
    to meet the first moving region's interior point (0 without one; the distance at
    ``v_est`` when it cannot catch up).

    >>> from ltlplan.geometry import Disc, Region
    >>> g = Region("g", Disc((4.0, 0.0), 0.5), velocity=(0.0, 3.0))
    >>> round(intercept_time((g,), (0.0, 0.0, 0.0), 0.0, 5.0), 6)
    1.0
    """
    moving = [r for r in regions if r.moving]
    if not moving:
        return 0.0
    r = moving[0]
    v = np.asarray(r.velocity, dtype=float)
    d = np.asarray(r.interior_point(), dtype=float) + v * t - np.asarray(pose[:2], float)
    a, b, c = v @ v - v_est**2, 2.0 * d @ v, d @ d
    if a >= 0.0:
        return float(math.sqrt(c) / v_est)
    return float((-b - math.sqrt(b * b - 4 * a * c)) / (2 * a))


def path_unverified(obstacles, points: np.ndarray, required: float, relaxed: bool
                    ) -> list[str]:
    """Return the names of ``obstacles`` whose safety radius (physical radius, ``relaxed``)
    plus ``required`` the polyline ``points`` passes inside."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    line = shapely.linestrings(pts) if len(pts) > 1 else shapely.points(pts[0])
    out = []
    for ob in obstacles:
        keep = ob.keep_out(relaxed=True) if relaxed else ob.safety_radius
        if float(shapely.distance(line, ob.geometry)) - keep < required - 1e-9:
            out.append(ob.name)
    return out


@dataclass
class InFlight:
    """The event handler of one simulation (see the module's notes): an
    :class:`~ltlplan.sim.flight.EventHandler` for :func:`~ltlplan.sim.flight.fly`.

    ``setup`` makes the laws, flight plans and legs (its ``truth`` has every obstacle, the
    ``known`` ones first), ``site`` is the plan's :class:`ReplanSite`, ``classification``
    and ``cost`` the plan's.
    """

    setup: FlightSetup
    site: ReplanSite
    classification: str
    cost: float | None
    runs: int
    flights: list[FlightPlan] = field(default_factory=list)
    adopted: list[list[Adoption]] = field(default_factory=list)

    @property
    def ws(self) -> Workspace:
        """The world as it is: every obstacle, the map's first."""
        return self.setup.truth

    @property
    def known(self) -> int:
        """The number of obstacles on the map."""
        return self.setup.known

    def __post_init__(self) -> None:
        self.flights = [self.setup.first]
        first = Adoption(0.0, "plan", self.cost, self.classification, 0)
        self.adopted = [[first] for _ in range(self.runs)]

    def log(self) -> FlightLog:
        """The :class:`FlightLog` so far."""
        return FlightLog(tuple(f.path for f in self.flights), tuple(self.flights),
                         tuple(tuple(a) for a in self.adopted),
                         tuple(o.name for o in self.ws.obstacles[self.known:]))

    def __call__(self, k: int, loop: Loop) -> Leg | None:
        """Handle rollout ``k``'s event; return the new leg or None."""
        st = loop.state
        last = self.adopted[k][-1]
        if last.classification == INFEASIBLE:
            set_window(st, k, NO_TARGET)
            return None  # holding: nothing left to replan
        relaxed = last.classification == POSSIBLY_FEASIBLE
        sensed = st.sensed[k]
        known = tuple(ob for j, ob in enumerate(self.ws.obstacles) if sensed[j])
        new = tuple(ob for j, ob in enumerate(self.ws.obstacles) if sensed[j] and j >= self.known)
        path = loop.path
        sp = float(st.sp[k])
        px, py = path_point(path.xy, path.s, int(st.seg[k]), sp)
        # where the recorded arc length goes on from on a new path (see flight.adopt)
        s0 = float(st.base[k] + sp + math.hypot(st.x[k, 0] - px, st.x[k, 1] - py))
        n = int(st.steps[k])
        t = n * loop.params.dt
        event = int(st.event[k])
        if event == EV_TARGET:
            window = target_window(self.flights[last.path].path, self.ws.regions, t, sp,
                                   loop.params.v_est)
            if window.holds:
                set_window(st, k, window)
                return None
            reason = f"target moved ({window.name})"
        elif event == EV_STUCK:
            st.stuck_replanned[k] = True
            reason = "stuck"
        else:
            rest = np.vstack([[st.x[k, 0], st.x[k, 1]], [px, py], path.xy[path.s > sp]])
            fresh = [ob for j, ob in enumerate(self.ws.obstacles)
                     if j >= self.known and st.sensed_at[k, j] == st.steps[k] - 1]
            blocked = path_unverified(fresh, rest, self.site.inflate, relaxed)
            if not blocked:
                return None
            reason = f"sensed {', '.join(blocked)}"
            st.stuck_replanned[k] = False
        xy = np.vstack([loop.rec.x[k, :n, :2], st.x[k:k + 1, :2]])
        times = np.arange(n + 1) * loop.params.dt
        letters = labels_in_time(known, self.ws.regions, xy, times, relaxed)
        result, flight, window = self._replan(known, st.x[k], letters, [o.name for o in new],
                                              relaxed, t, loop.params.v_est)
        if result.classification == INFEASIBLE:
            set_window(st, k, NO_TARGET)
            law = self.setup.law(HOLD)
            c, s = math.cos(st.x[k, 2]), math.sin(st.x[k, 2])
            look = law.vehicle.lookahead
            hold = (st.x[k, 0] + look * c, st.x[k, 1] + look * s)
            self.adopted[k].append(Adoption(t, reason, None, INFEASIBLE,
                                            self.adopted[k][-1].path, s0))
            return self.setup.leg(law, None, hold)
        set_window(st, k, window)
        self.flights.append(flight)
        self.adopted[k].append(Adoption(t, reason, result.cost, result.classification,
                                        len(self.flights) - 1, s0))
        return self.setup.leg(self.setup.law(MODE_OF[result.classification], flight), flight)

    def _replan(self, known, pose, letters, new, relaxed: bool, t: float, v_est: float
                ) -> tuple[Replan, FlightPlan | None, TargetWindow]:
        """The replan from ``pose`` at time ``t``, its flight plan and its moving target's
        window: with moving regions, planned where they will be when the vehicle gets
        there (at ``v_est``), the arrival re-estimated on the new path, up to
        ``INTERCEPT_ROUNDS`` times."""
        when = t + intercept_time(self.ws.regions, pose, t, v_est)
        flight, window = None, NO_TARGET
        for _ in range(INTERCEPT_ROUNDS):
            regions = tuple(r.at(when) for r in self.ws.regions)
            result = replan(self.site, known, pose, letters, new, relaxed_only=relaxed,
                            regions=regions)
            if result.classification == INFEASIBLE:
                return result, None, NO_TARGET
            ws_now = replace(self.ws, obstacles=known, regions=regions,
                             start=tuple(float(v) for v in pose))
            flight = self.setup.flight(ws_now, result)
            window = target_window(flight.path, self.ws.regions, t, 0.0, v_est)
            if window.holds:
                break
            when = window.arrival
        return result, flight, window

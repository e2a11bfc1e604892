"""What :func:`~ltlplan.planning.plan` and :func:`~ltlplan.planning.check` return: plain,
frozen values whose ``to_dict`` is the JSON the CLI prints."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ltlplan.paths.lasso import LassoPath
from ltlplan.paths.waypoints import Waypoint
from ltlplan.spec.automaton import Automaton
from ltlplan.spec.formula import Spec
from ltlplan.synth.lasso import Lasso
from ltlplan.transys.grid import GridTS
from ltlplan.transys.product import Product, build_product
from ltlplan.workspace import Workspace

if TYPE_CHECKING:
    from ltlplan.paths.verify import Verification

FEASIBLE = "feasible"
POSSIBLY_FEASIBLE = "possibly_feasible"
INFEASIBLE = "infeasible"
#: the hard formula is feasible, and some soft task is given up (issue 12)
PARTIAL = "partial"

#: Every classification, in order, with its exit code (the README's table reads the same).
CLASSES = {FEASIBLE: 0, INFEASIBLE: 1, POSSIBLY_FEASIBLE: 3, PARTIAL: 6}

#: The version of each JSON object's layout, carried in its ``schema`` field: a consumer
#: checks it before reading. A field added keeps the version; one renamed or removed bumps it.
PLAN_SCHEMA = "ltlplan.plan/1"
CHECK_SCHEMA = "ltlplan.check/1"


@dataclass(frozen=True)
class RunPoint:
    """One state of a planned run: a cell centre and every AP true there."""

    x: float
    y: float
    labels: tuple[str, ...]
    #: the voxel's altitude on a 3-D site (None on a plane grid: no ``z`` key)
    z: float | None = None

    def to_dict(self) -> dict:
        out = {"x": self.x, "y": self.y, "labels": list(self.labels)}
        if self.z is not None:
            out["z"] = self.z
        return out


@dataclass(frozen=True)
class PlanResult:
    """The outcome of :func:`~ltlplan.planning.plan`; ``to_dict`` is the ``plan --json`` object.

    ``relaxed`` is True for a possibly feasible plan: it was found, and its labels computed,
    with the obstacles' physical radii.
    """

    classification: str
    reason: str
    warnings: tuple[str, ...]
    formula: str
    alpha: float
    relaxed: bool
    prefix_cost: float | None
    suffix_cost: float | None
    prefix: tuple[RunPoint, ...]
    suffix: tuple[RunPoint, ...]
    waypoints: tuple[Waypoint, ...]
    automaton: dict
    product: dict
    grid: dict
    timings: dict
    aps: tuple[str, ...] = ()
    #: ``{word, clearance}`` of the plan's path (see :mod:`ltlplan.paths.verify`), None
    #: without a plan
    verified: dict | None = None
    #: metres added to every radius when planning; rho of the barriers; rho / alpha
    inflate: float = 0.0
    rho: float = 0.0
    tube: float = 0.0
    #: metres added to the physical radii and the clearances never given up (rho_hard's);
    #: rho of those barriers; the flight time (s) both were derived for, laps included
    inflate_hard: float = 0.0
    rho_hard: float = 0.0
    horizon: float = 0.0
    verification: Verification | None = field(default=None, repr=False, compare=False)
    lasso: Lasso | None = field(default=None, repr=False, compare=False)
    #: the CSR product the plan was found on (None when the compiled search ran without it:
    #: :meth:`product` builds it)
    product_graph: Product | None = field(default=None, repr=False, compare=False)
    #: the grid the plan was found on (its resolution may be finer than the workspace's)
    grid_ts: GridTS | None = field(default=None, repr=False, compare=False)
    buchi: Automaton | None = field(default=None, repr=False, compare=False)
    workspace: Workspace | None = field(default=None, repr=False, compare=False)
    spec: Spec | None = field(default=None, repr=False, compare=False)
    #: the soft tasks, kept or given up (``{name, formula, weight, kept, reason}``)
    soft: tuple[dict, ...] = ()
    #: issue 21: what the plan minimised (``{kind, value, unit}``; None: length, the cost),
    #: the mission's metres, seconds (flight, hovers, swaps) and Wh (None without a power
    #: model), and its sorties (:class:`~ltlplan.planning.inspection.Sortie`, with a battery)
    objective: dict | None = None
    length_m: float | None = None
    time_s: float | None = None
    energy_wh: float | None = None
    sortie_plan: tuple = field(default=(), repr=False, compare=False)

    def csr_product(self) -> Product:
        """Return the product graph of the plan's grid and automaton (built if the search
        did not build it)."""
        if self.product_graph is not None:
            return self.product_graph
        return build_product(self.grid_ts, self.buchi)

    @property
    def path(self) -> LassoPath:
        """The plan's path value: its waypoints from the workspace's start (no start without
        a workspace), flown once."""
        start = None if self.workspace is None else self.workspace.start[:2]
        return LassoPath.of(self.waypoints, start)

    @property
    def path3d(self) -> LassoPath:
        """The path of a 3-D plan in (x, y, z) from the start's (x, y, z) (:attr:`path` is
        its plan view, as every 2-D reader takes it); a 2-D plan's :attr:`path`."""
        from ltlplan.paths.waypoints import has_z

        if self.workspace is None or not has_z(self.waypoints):
            return self.path
        return LassoPath.of(self.waypoints, self.workspace.start3, z=True)

    @property
    def feasible(self) -> bool:
        """True when the plan keeps every safety radius (``feasible``, or ``partial``)."""
        return self.classification in (FEASIBLE, PARTIAL)

    @property
    def given_up_weight(self) -> float:
        """The total weight of the soft tasks given up."""
        return float(sum(t["weight"] for t in self.soft if not t["kept"]))

    @property
    def margin_length(self) -> float | None:
        """Metres of ``prefix + alpha * suffix`` moves leaving a cell inside a safety margin
        (0 for a plan with safety radii), None without a plan."""
        if self.lasso is None:
            return None
        return float(getattr(self.lasso, "margin_length", 0.0)) if self.relaxed else 0.0

    @property
    def margin_entries(self) -> list[dict]:
        """Every bare safety radius the verified path enters: obstacle, depth, length."""
        if self.verification is None:
            return []
        return [m.to_dict() for m in self.verification.margins]

    @property
    def cost(self) -> float | None:
        if self.prefix_cost is None or self.suffix_cost is None:
            return None
        return self.prefix_cost + self.alpha * self.suffix_cost

    def to_dict(self) -> dict:
        return {
            "schema": PLAN_SCHEMA,
            "classification": self.classification,
            "feasible": self.feasible,
            "reason": self.reason,
            "warnings": list(self.warnings),
            "cost": self.cost,
            "prefix_cost": self.prefix_cost,
            "suffix_cost": self.suffix_cost,
            "alpha": self.alpha,
            "formula": self.formula,
            "relaxed": self.relaxed,
            "verified": self.verified,
            "inflate": self.inflate,
            "rho": self.rho,
            "tube": self.tube,
            "inflate_hard": self.inflate_hard,
            "rho_hard": self.rho_hard,
            "horizon": self.horizon,
            "prefix": [p.to_dict() for p in self.prefix],
            "suffix": [p.to_dict() for p in self.suffix],
            "waypoints": [w.to_dict() for w in self.waypoints],
            "automaton": self.automaton,
            "product": self.product,
            "grid": self.grid,
            "timings": self.timings,
            "soft": list(self.soft),
            "given_up_weight": self.given_up_weight,
            "margin_length": self.margin_length,
            "margin_entries": self.margin_entries,
            **self._inspection_dict(),
        }

    def _inspection_dict(self) -> dict:
        """The issue-21 fields: a plan without actions or battery reads its length as the
        objective, and one lap at ``v_cruise`` as its time."""
        objective, length, time_s = self.objective, self.length_m, self.time_s
        if objective is None:
            objective = {"kind": "length", "value": self.cost, "unit": "m"}
            if self.lasso is not None:
                length = self.prefix_cost + self.suffix_cost
                if self.workspace is not None:
                    time_s = length / self.workspace.vehicle.v_cruise
        return {"objective": objective, "length_m": length, "time_s": time_s,
                "energy_wh": self.energy_wh,
                "sorties": [s.to_dict() for s in self.sortie_plan]}


@dataclass(frozen=True)
class CheckResult:
    """The outcome of :func:`~ltlplan.planning.check`; ``to_dict`` is the ``check --json``
    object."""

    classification: str
    reason: str
    warnings: tuple[str, ...]
    discrete: dict
    soft: tuple[dict, ...] = ()

    @property
    def given_up_weight(self) -> float:
        return float(sum(t["weight"] for t in self.soft if not t["kept"]))

    def to_dict(self) -> dict:
        return {
            "schema": CHECK_SCHEMA,
            "classification": self.classification,
            "reason": self.reason,
            "warnings": list(self.warnings),
            "discrete": self.discrete,
            "soft": list(self.soft),
            "given_up_weight": self.given_up_weight,
        }

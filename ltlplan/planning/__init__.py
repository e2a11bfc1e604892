"""The library's planning entry points, :func:`check` and :func:`plan`, and their results."""

from ltlplan.planning.plan import check, plan
from ltlplan.planning.result import (
    CLASSES,
    FEASIBLE,
    INFEASIBLE,
    POSSIBLY_FEASIBLE,
    CheckResult,
    PlanResult,
    RunPoint,
)

__all__ = ["CLASSES", "FEASIBLE", "INFEASIBLE", "POSSIBLY_FEASIBLE", "CheckResult", "PlanResult",
           "RunPoint", "check", "plan"]

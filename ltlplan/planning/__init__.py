"""The library's planning entry points, :func:`check` and :func:`plan`, and their results."""

from ltlplan.planning.plan import (
    FEASIBLE,
    INFEASIBLE,
    POSSIBLY_FEASIBLE,
    CheckResult,
    PlanResult,
    RunPoint,
    check,
    plan,
)

__all__ = ["FEASIBLE", "INFEASIBLE", "POSSIBLY_FEASIBLE", "CheckResult", "PlanResult", "RunPoint",
           "check", "plan"]

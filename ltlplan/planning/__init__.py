"""The library's planning entry points, :func:`check` and :func:`plan`, and their results."""

from ltlplan.planning.plan import check, plan
from ltlplan.planning.result import *
from ltlplan.planning.result import __all__ as _results

__all__ = ["check", "plan", *_results]

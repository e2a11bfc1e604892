"""ltlplan: LTL mission planning for aerial robots.

>>> from ltlplan import plan
>>> plan("workspaces/paper_fig1.yaml").classification
'feasible'
"""

from __future__ import annotations

__all__ = ["check", "load_workspace", "plan", "simulate"]


def __getattr__(name: str):
    # lazy, so that `import ltlplan` stays cheap and never pulls in cvxpy or matplotlib
    if name in ("check", "plan"):
        from ltlplan import planning

        return getattr(planning, name)
    if name == "load_workspace":
        from ltlplan.workspace import load_workspace

        return load_workspace
    if name == "simulate":
        from ltlplan.sim.simulate import simulate

        return simulate
    raise AttributeError(name)

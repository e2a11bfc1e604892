"""Choosing, reading and checking the mission formula."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ltlplan.exceptions import InputError
from ltlplan.interfaces import spot as spot_tool
from ltlplan.textfile import read_text
from ltlplan.workspace import Workspace


@dataclass(frozen=True)
class SoftTask:
    """A soft task (issue 12): kept when the site allows, ``weight`` says how much it counts."""

    name: str
    text: str
    formula: object
    weight: float
    source: str


@dataclass(frozen=True)
class Spec:
    """A parsed formula and where it came from (for messages); with soft tasks, ``formula``
    is the hard part."""

    text: str
    formula: object
    source: str
    soft: tuple[SoftTask, ...] = ()

    @property
    def aps(self) -> list[str]:
        return spot_tool.formula_aps(self.formula)


def read_spec_file(path: str | Path) -> str:
    """Return the formula in a spec file: one formula, ``#`` starts a comment.

    The formula may span several lines; they are joined with spaces.
    """
    text = read_text(path, "spec")
    body = " ".join(line.split("#", 1)[0].strip() for line in text.splitlines()).strip()
    if not body:
        raise InputError(f"{path}: the spec file holds no formula (only comments or blanks)")
    return body


def check_names(ws: Workspace) -> None:
    """Raise InputError, naming the key, for a workspace name that Spot reads as an operator
    inside a formula (``xor``, ``first_match``): such a name could never be used as an AP."""
    for name in ws.aps:
        if not spot_tool.name_is_plain_ap(name):
            where = ws.name_keys.get(name, "name")
            raise InputError(f"{ws.path}: {where}: Spot does not read {name!r} as a "
                             "proposition; rename it")


def resolve_spec(
    ws: Workspace, formula: str | None = None, spec_file: str | Path | None = None,
    soft: tuple[tuple[float, str], ...] = (),
) -> Spec:
    """Return the mission formula: ``formula``, else ``spec_file``, else the workspace's
    (with the workspace's soft tasks); ``soft`` (weight, formula) pairs are added as soft
    tasks ``soft1``, ``soft2``, ... (``--soft``).

    Every AP must be defined by the workspace, and every workspace name readable as an AP.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 2], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5}})
    >>> resolve_spec(ws, formula="G !obs").aps
    ['obs']
    """
    if formula is not None and spec_file is not None:
        raise InputError("--formula and --spec: give one of them, not both")
    check_names(ws)
    if formula is not None:
        text, source = formula, "--formula"
    elif spec_file is not None:
        text, source = read_spec_file(spec_file), str(spec_file)
    elif ws.spec is not None:
        text, source = ws.spec, f"{ws.path}: spec"
    else:
        raise InputError(
            f"{ws.path}: spec: no formula; add a 'spec' key, or pass --formula or --spec"
        )
    from_ws = formula is None and spec_file is None  # --formula/--spec replace soft tasks too
    tasks = [(name, f, w, f"{ws.path}: spec.soft[{k}].formula")
             for k, (name, f, w) in enumerate(ws.soft if from_ws else ())]
    for k, (weight, f) in enumerate(soft):
        if not (weight > 0 and weight < float("inf")):
            raise InputError(f"--soft: the weight must be a positive number, got {weight}")
        tasks.append((f"soft{k + 1}", f, float(weight), f"--soft {f!r}"))
    names = [t[0] for t in tasks]
    if len(set(names)) < len(names):
        raise InputError(f"{ws.path}: spec.soft: a --soft task's name ({', '.join(names)}) "
                         "repeats a workspace soft task's; rename the workspace's")
    return Spec(text=text, formula=_parse(ws, text, source), source=source,
                soft=tuple(SoftTask(n, f, _parse(ws, f, where), w, where)
                           for n, f, w, where in tasks))


def _parse(ws: Workspace, text: str, source: str):
    """Return Spot's formula of ``text``, every AP of which the workspace must define."""
    parsed = spot_tool.parse_formula(text, source)
    unknown = sorted(set(spot_tool.formula_aps(parsed)) - set(ws.aps))
    if unknown:
        raise InputError(
            f"{source}: {', '.join(unknown)} {'is' if len(unknown) == 1 else 'are'} not "
            f"defined by {ws.path}; defined: {', '.join(ws.aps)}{_capital_hint(text, unknown)}"
        )
    return parsed


def _capital_hint(text: str, unknown: list[str]) -> str:
    """Say so when an unknown AP is the tail of a capitalised word Spot split into an operator.

    >>> _capital_hint("G !obs & F Goal", ["oal"])
    " (Spot reads a capital letter as an operator: 'Goal' is 'G oal'; write 'goal')"
    """
    for word in re.findall(r"\b[A-Z][A-Za-z0-9_]+\b", text):
        if word[1:] in unknown or word[1:].lower() in unknown:
            return (f" (Spot reads a capital letter as an operator: '{word}' is "
                    f"'{word[0]} {word[1:]}'; write '{word.lower()}')")
    return ""


def obstacle_warnings(spec: Spec, ws: Workspace) -> list[str]:
    """Return a warning when the formula does not forbid every obstacle."""
    if not ws.obstacles:
        return []
    union = " | ".join(o.name for o in ws.obstacles)
    tied = spot_tool.conjunction(spec.formula, spot_tool.parse_formula(f"G(obs <-> ({union}))"))
    if spot_tool.implies(tied, spot_tool.parse_formula(f"G !({union})")):
        return []
    return [
        (f"{spec.source}: the formula does not forbid the obstacles; add 'G !obs' to keep "
        "the vehicle outside every safety radius")
    ]


def needed_regions(spec: Spec, ws: Workspace) -> list[str]:
    """Return the regions every satisfying run must visit (``f`` implies ``F region``)."""
    needed = []
    for region in ws.regions:
        if region.name in spec.aps and spot_tool.implies(
            spec.formula, spot_tool.parse_formula(f"F {region.name}")
        ):
            needed.append(region.name)
    return needed

"""The one colour scheme of every figure and map, and what each region is to the formula.

A crew reads colour before text: green is "go there", red is "keep out". So a region the
formula only ever negates (``G !school``) is a no-fly area, drawn red and hatched (dashed on
the map), never in a goal's green; a region the formula asks for is a goal (green), an
inspection corridor teal, and one the formula reads both ways a neutral purple. The static
figures (:mod:`ltlplan.plots`) and the interactive map (:mod:`ltlplan.maps`) both read
:data:`COLORS` and :func:`region_roles`, so the two never disagree.
"""

from __future__ import annotations

from ltlplan.exceptions import InputError
from ltlplan.geometry.shapes import Corridor
from ltlplan.workspace import Workspace

#: The colour of each kind of thing drawn (hex, so that matplotlib and Leaflet read the same).
COLORS: dict[str, str] = {
    "obstacle": "#4d4d4d",   # towers, poles, trees: dark grey, their names in black beside
    "area": "#8c6d31",       # woods, buildings, substations: brown
    "line": "#d95f02",       # conductors and their clearance: dark orange
    "nofly": "#d62728",      # regions the formula only negates: red, hatched / dashed
    "goal": "#1a9850",       # regions the formula asks for: green
    "corridor": "#0f8b8d",   # inspection corridors (goals flown along): teal
    "region": "#7570b3",     # regions the formula reads both ways, or not at all: purple
    "plan": "#253494",       # the planned path and its waypoints: navy
    "tube": "#41b6c4",       # the room the loop was planned to need around the path
    "start": "#000000",      # the start (home)
    "moving": "#e7298a",     # tracks of moving obstacles and targets, with time marks
    "sensed": "#000000",     # where an obstacle unknown to the plan was sensed
    "replan": "#17becf",     # where a replan was adopted, and the replanned paths
    "margin": "#fd8d3c",     # stretches of a possibly feasible plan inside a safety margin
}

#: The colour of each flight outcome (a success blue, the failures in warm or dull colours).
OUTCOME_COLORS: dict[str, str] = {
    "success": "#1f77b4", "unsafe": "#d62728", "violated": "#9467bd",
    "left_region": "#e377c2", "abandoned": "#7f7f7f", "stuck": "#8c564b",
    "timeout": "#ff7f0e", "missed_goal": "#bcbd22"}

#: One colour per vehicle of a team (issue 24), in the vehicles' order, repeated past ten;
#: none near a scene colour (an orange track was read as a conductor).
TEAM_COLORS: tuple[str, ...] = ("#253494", "#c51b7d", "#e6ab02", "#1f78b4", "#6a3d9a",
                                "#000000", "#a6761d", "#66a61e", "#e31a1c", "#17becf")

#: The suffixes of an inspection corridor's end parts (``span1_start`` of ``span1``).
PART_SUFFIXES = ("_start", "_end")


def is_part(name: str, names: set[str]) -> bool:
    """True for the end part of another region (drawn, but not named: its corridor is).

    >>> is_part("s1_start", {"s1", "s1_start"}), is_part("s1", {"s1", "s1_start"})
    (True, False)
    """
    return any(name.endswith(s) and name[: -len(s)] in names for s in PART_SUFFIXES)


def formula_of(ws: Workspace, formula: str | None = None) -> str | None:
    """Return the formula the roles are read from: the one given, else the workspace's."""
    return formula if formula else ws.spec


def region_roles(ws: Workspace, formula: str | None = None) -> dict[str, str]:
    """Return, per region name, its role: ``nofly`` (the formula only negates it), ``goal``
    (only asks for it), ``corridor`` (an inspection corridor or its end part, not negated),
    or ``region`` (both ways, or absent, or no formula).

    A formula that does not parse leaves every region a ``region``: a figure is still drawn.
    """
    text = formula_of(ws, formula)
    polarity: dict[str, int] = {}
    if text:
        from ltlplan.interfaces import spot as spot_tool

        try:
            polarity = spot_tool.polarities(spot_tool.parse_formula(text))
        except InputError:
            polarity = {}
    roles = {}
    for region in ws.regions:
        sign = polarity.get(region.name, 0)
        if sign < 0:
            roles[region.name] = "nofly"
        elif isinstance(region.shape, Corridor):
            roles[region.name] = "corridor"
        elif sign > 0:
            roles[region.name] = "goal"
        else:
            roles[region.name] = "region"
    return roles


def obstacle_kind(ob) -> str:
    """Return ``line`` (a conductor), ``area`` (a polygon) or ``obstacle`` (a point)."""
    if ob.is_point:
        return "obstacle"
    return "line" if ob.is_line else "area"

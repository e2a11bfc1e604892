"""Heights for an imported 3-D site (issue 23, ``ltlplan import --3d``).

Every rule is a field of :class:`Heights` (overridable from Python, the CLI's ``--3d`` takes
the defaults):

- a tower's or pole's top: its OSM ``height`` tag (``23``, ``23 m``); else a default by the
  highest voltage of the lines it carries. Transmission towers are typically 15 to 55 m
  tall (Wikipedia, "Transmission tower"); 220 kV towers 40 to 60 m, 500 kV 60 to 80 m
  (AusNet/Darley Power FAQ, "What are the dimensions of the towers"). The defaults take the
  lower end of each class: 15 m below 45 kV, 30 m to 150 kV, 40 m to 300 kV, 60 m above;
  a pole 10 m.
- the conductors' attachment: ``attachment`` (3/4) of a tower's top (its lowest cross-arm,
  where the lowest phase hangs), a pole's top less ``pole_drop`` (0.5 m).
- the sag of a span of horizontal length L: the parabola's L^2 / (8 C) (the catenary's
  leading term, Lineman's and Cableman's Handbook ch. 22), C = H / w the catenary constant,
  the horizontal tension over the weight per metre; C from ``c_hot`` (1000 m: hot, heavily
  loaded, the largest sag) to ``c_cold`` (2000 m), so the keep-out is swept between the
  two. A sag that would bring the conductor within ``ground_gap`` of the ground is capped.
- trees and areas get a height only from a ``height`` tag (unbounded without one: the 2-D
  keep-out, the cautious reading).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ltlplan.geometry.solids import catenary_points
from ltlplan.gis.clearances import parse_voltages

__all__ = ["Heights", "lift", "line_heights", "span_sags", "tag_height", "tower_top"]


@dataclass(frozen=True)
class Heights:
    """The rules of an imported site's heights (see the module)."""

    #: (upper voltage bound in volts, tower top in metres), ascending; above the last: ``top``
    classes: tuple[tuple[float, float], ...] = ((45e3, 15.0), (150e3, 30.0), (300e3, 40.0))
    top: float = 60.0
    pole: float = 10.0
    attachment: float = 0.75
    pole_drop: float = 0.5
    c_hot: float = 1000.0
    c_cold: float = 2000.0
    ground_gap: float = 2.0
    crossing: str = "forbidden"


def tag_height(tags: dict) -> float | None:
    """Return the metres of a ``height`` tag (``12``, ``12.5 m``), None without one.

    >>> tag_height({"height": "32 m"}), tag_height({"height": "tall"}), tag_height({})
    (32.0, None, None)
    """
    m = re.match(r"\s*([0-9]+(?:\.[0-9]+)?)\s*(m)?\s*$", str(tags.get("height", "")))
    value = float(m.group(1)) if m else None
    return value if value else None


def tower_top(tags: dict, volts: float | None, rules: Heights) -> float:
    """Return a support's top: its ``height`` tag, else the default of its voltage class.

    >>> tower_top({"power": "tower"}, 110e3, Heights()), tower_top({"power": "pole"}, None, Heights())
    (30.0, 10.0)
    """
    given = tag_height(tags)
    if given is not None:
        return given
    if tags.get("power") == "pole":
        return rules.pole
    for bound, top in rules.classes:
        if volts is not None and volts <= bound:
            return top
    return rules.top if volts is not None else rules.classes[-1][1]


def attachment(top: float, pole: bool, rules: Heights) -> float:
    """The height the conductors hang from on a support ``top`` metres tall."""
    return max(top - rules.pole_drop, 0.5) if pole else rules.attachment * top


def line_heights(along: np.ndarray, at_supports: list[tuple[float, float]],
                 fallback: float) -> list[float]:
    """Return the attachment height at each vertex (metres along the line ``along``):
    linear between the supports' (metres along, height) pairs, ``fallback`` without any.

    >>> line_heights(np.array([0.0, 50.0, 100.0]), [(0.0, 20.0), (100.0, 30.0)], 9.0)
    [20.0, 25.0, 30.0]
    """
    if not at_supports:
        return [float(fallback)] * len(along)
    s, h = np.asarray(sorted(at_supports), dtype=float).T
    return [round(float(v), 3) for v in np.interp(along, s, h)]


def span_sags(points, heights: list[float], rules: Heights) -> list[list[float]]:
    """Return ``[min, max]`` sag per span: L^2 / (8 C) for C from ``c_cold`` to ``c_hot``,
    each capped ``ground_gap`` above the ground at the lower end.

    >>> span_sags([(0, 0), (300, 0)], [30.0, 30.0], Heights())
    [[5.625, 11.25]]
    """
    out = []
    pts = np.asarray(points, dtype=float)
    for k in range(len(pts) - 1):
        length = float(np.hypot(*(pts[k + 1] - pts[k])))
        cap = max(min(heights[k], heights[k + 1]) - rules.ground_gap, 0.0)
        lo, hi = (min(length ** 2 / (8 * c), cap) for c in (rules.c_cold, rules.c_hot))
        p0, p1 = (*pts[k], heights[k]), (*pts[k + 1], heights[k + 1])
        # on a steep span the low point lies below the lower end less the sag: shrink
        while hi > 0 and catenary_points(p0, p1, hi, 257)[:, 2].min() < rules.ground_gap:
            hi *= 0.9
            lo = min(lo, hi)
        out.append([round(lo, 3), round(hi, 3)])
    return out


def line_volts(tags: dict) -> float | None:
    """The highest voltage of a feature's ``voltage`` tag (volts), None without one."""
    volts = parse_voltages(tags.get("voltage"))
    return max(volts) if volts else None


def lift(lists: dict, lines, supports, rules: Heights) -> float:
    """Add the heights to an import's workspace lists (``lines`` and ``obstacles``, as
    (item, comment) pairs): tops to supports and tagged trees and areas, attachment
    heights, sags and ``crossing`` to lines. Return the tallest top written."""
    by_line = {li.name: li for li in lines}
    tops, hang = {}, {}
    for s in supports:
        volts = [line_volts(by_line[n].feature.tags) for n in s.along]
        volts = [v for v in volts if v is not None]
        pole = s.feature.tags.get("power") == "pole"
        tops[s.name] = tower_top(s.feature.tags, max(volts) if volts else None, rules)
        hang[s.name] = attachment(tops[s.name], pole, rules)
    tallest = max(tops.values(), default=0.0)
    for item, _ in lists["lines"]:
        li = by_line[item["name"]]
        pts = np.asarray(li.points, dtype=float)
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        fallback = attachment(tower_top({}, line_volts(li.feature.tags), rules), False, rules)
        heights = line_heights(along, [(s.along[li.name], hang[s.name]) for s in li.supports],
                               fallback)
        item.update(heights=heights, sag=span_sags(li.points, heights, rules),
                    crossing=rules.crossing)
        tallest = max(tallest, max(heights))
    for item, _ in lists["obstacles"]:
        if item["name"] in tops:
            item["height"] = tops[item["name"]]
    return tallest


def trees_and_areas(lists: dict, features: dict) -> None:
    """Give the trees and areas (``features``: name -> feature) their ``height`` tags."""
    for item, _ in lists["obstacles"]:
        f = features.get(item["name"])
        height = tag_height(f.tags) if f is not None else None
        if height is not None:
            item["height"] = height

"""An independent brute-force oracle for ltlplan, written from the contract alone.

Nothing here imports ltlplan: the site is read from its raw YAML mapping (README "Workspace
format" and "Power-line sites"), and cells, labels, moves, the product with Spot's Buchi
automaton and the optimal lasso are all rebuilt with plain Python, numpy, Spot and networkx.
The geometry is the oracle's own too (no shapely, no project function):

* cells (i, j), centre (xmin + (i + 0.5) res, ymin + (j + 0.5) res);
* labels: regions closed (boundary included); an obstacle's AP and ``obs`` where the distance
  to the obstacle's core (a tower's centre, a line's polyline) is strictly below the radius in
  force: a tower's safety radius, or its physical radius when ``relaxed``; a line's clearance,
  relaxed or not. Towers, discs, rectangles, polygons and lines are decided in exact rational
  arithmetic (``fractions.Fraction`` of the binary floats), so a boundary through a cell
  centre is decided as the contract says, not by rounding;
* inspections: the corridor is the one-sided band at distance standoff +- width/2 from the
  stretch [from, to] of its line (flat ends, a round corner on the outer side of a bend),
  built here from that definition in floating point; ``_start``/``_end`` are the first and
  last ``width`` metres of it;
* moves: 4- or 8-neighbours inside the bounds, weight = Euclidean distance, plus a hover
  self-loop of weight 0;
* product: (c, q) -> (c', q') when c -> c' is a move and q -> q' an edge whose guard holds for
  L(c); initial state (start cell, initial automaton state);
* optimum: min over reachable accepting a of dist(init, a) + alpha * cycle(a).

An unknown shape or key raises :class:`OracleError`: the oracle never guesses.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import networkx as nx
import spot
import yaml
from spot import buddy

OBS = "obs"
#: How far (metres) a cell centre must keep from a floating-point boundary (a corridor's band)
#: for the oracle's answer there to be a fact rather than a rounding.
TOL = 1e-6
#: A round corner drawn as a polygon lies inside the true arc by up to this fraction of its
#: radius (1 - cos(pi/32) = 0.0048 for 8 segments a quarter circle, Shapely's default); the
#: contract does not fix the polygonisation, so the generator keeps cell centres out of it.
ARC_TOL = 0.01


class OracleError(ValueError):
    """A site the oracle does not understand (it refuses rather than guesses)."""


# --------------------------------------------------------------------------- exact geometry


def _q(v) -> Fraction:
    return Fraction(float(v))


def _seg_dist2(px, py, ax, ay, bx, by) -> Fraction:
    """Exact squared distance from p to the segment a-b (all Fractions)."""
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    t = Fraction(0) if den == 0 else min(Fraction(1), max(Fraction(0),
                                                          ((px - ax) * dx + (py - ay) * dy) / den))
    ex, ey = ax + t * dx - px, ay + t * dy - py
    return ex * ex + ey * ey


def seg_dist(p, a, b) -> float:
    """Distance from point ``p`` to the segment ``a``-``b`` (floats).

    >>> seg_dist((0, 1), (-1, 0), (1, 0)), seg_dist((3, 4), (0, 0), (0, 0))
    (1.0, 5.0)
    """
    (px, py), (ax, ay), (bx, by) = p, a, b
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    t = 0.0 if den == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / den))
    return math.hypot(ax + t * dx - px, ay + t * dy - py)


def _orient(a, b, c) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def seg_seg_dist(a, b, c, d) -> float:
    """Least distance between the segments a-b and c-d (0 when they cross or touch).

    >>> seg_seg_dist((0, 0), (2, 2), (0, 2), (2, 0)), seg_seg_dist((0, 0), (1, 0), (0, 2), (1, 2))
    (0.0, 2.0)
    """
    o1, o2, o3, o4 = _orient(a, b, c), _orient(a, b, d), _orient(c, d, a), _orient(c, d, b)
    if ((o1 > 0) != (o2 > 0) and o1 != 0 and o2 != 0
            and (o3 > 0) != (o4 > 0) and o3 != 0 and o4 != 0):
        return 0.0
    return min(seg_dist(a, c, d), seg_dist(b, c, d), seg_dist(c, a, b), seg_dist(d, a, b))


# --------------------------------------------------------------------------- shapes


@dataclass(frozen=True)
class Tower:
    """A point obstacle: inside strictly closer than the radius in force."""

    name: str
    center: tuple[float, float]
    radius: float
    safety_radius: float

    def keep_out(self, relaxed: bool) -> float:
        return self.radius if relaxed else self.safety_radius

    def contains(self, x, y, relaxed: bool = False) -> bool:
        dx, dy = _q(x) - _q(self.center[0]), _q(y) - _q(self.center[1])
        return dx * dx + dy * dy < _q(self.keep_out(relaxed)) ** 2

    def distance(self, x, y) -> float:
        return math.hypot(x - self.center[0], y - self.center[1])

    def segment_distance(self, p, q) -> float:
        return seg_dist(self.center, p, q)

    def near_boundary(self, x, y, tol: float) -> bool:
        return False  # decided exactly, and ltlplan compares the same squares of dyadics


@dataclass(frozen=True)
class Line:
    """A conductor: inside strictly closer than ``clearance`` to the polyline, never relaxed."""

    name: str
    points: tuple[tuple[float, float], ...]
    clearance: float

    def keep_out(self, relaxed: bool) -> float:
        return self.clearance

    def _dist2(self, x, y) -> Fraction:
        px, py = _q(x), _q(y)
        pts = [(_q(a), _q(b)) for a, b in self.points]
        return min(_seg_dist2(px, py, *a, *b) for a, b in itertools.pairwise(pts))

    def contains(self, x, y, relaxed: bool = False) -> bool:
        return self._dist2(x, y) < _q(self.clearance) ** 2

    def distance(self, x, y) -> float:
        return min(seg_dist((x, y), a, b) for a, b in itertools.pairwise(self.points))

    def segment_distance(self, p, q) -> float:
        return min(seg_seg_dist(p, q, a, b) for a, b in itertools.pairwise(self.points))

    def near_boundary(self, x, y, tol: float) -> bool:
        # the distance to a segment is not exact in floats: keep away from d == clearance
        return abs(math.sqrt(self._dist2(x, y)) - self.clearance) <= tol


@dataclass(frozen=True)
class DiscRegion:
    center: tuple[float, float]
    radius: float

    def contains(self, x, y) -> bool:
        dx, dy = _q(x) - _q(self.center[0]), _q(y) - _q(self.center[1])
        return dx * dx + dy * dy <= _q(self.radius) ** 2

    def near_boundary(self, x, y, tol: float) -> bool:
        return False


@dataclass(frozen=True)
class RectRegion:
    min: tuple[float, float]
    max: tuple[float, float]

    def contains(self, x, y) -> bool:
        return self.min[0] <= x <= self.max[0] and self.min[1] <= y <= self.max[1]

    def near_boundary(self, x, y, tol: float) -> bool:
        return False


@dataclass(frozen=True)
class PolygonRegion:
    """A simple polygon, boundary inclusive: exact on-edge test, then crossing number."""

    points: tuple[tuple[float, float], ...]

    def contains(self, x, y) -> bool:
        px, py = _q(x), _q(y)
        pts = [(_q(a), _q(b)) for a, b in self.points]
        inside = False
        for (ax, ay), (bx, by) in zip(pts, pts[1:] + pts[:1]):
            cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
            if (cross == 0 and min(ax, bx) <= px <= max(ax, bx)
                    and min(ay, by) <= py <= max(ay, by)):
                return True
            if (ay > py) != (by > py) and px < ax + (py - ay) * (bx - ax) / (by - ay):
                inside = not inside
        return inside

    def near_boundary(self, x, y, tol: float) -> bool:
        return False


def _unit(a, b) -> tuple[float, float, float]:
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = math.hypot(dx, dy)
    return dx / n, dy / n, n


def _cut(points, s0: float, s1: float) -> list[tuple[float, float]]:
    """The stretch of a polyline between the arc lengths s0 < s1, extended straight beyond
    either end when s0 < 0 or s1 > length (a grown band for the boundary test)."""
    cum = [0.0]
    for a, b in itertools.pairwise(points):
        cum.append(cum[-1] + math.dist(a, b))

    def at(s):
        k = 0
        while k < len(points) - 2 and s > cum[k + 1]:
            k += 1
        ux, uy, _ = _unit(points[k], points[k + 1])
        return (points[k][0] + (s - cum[k]) * ux, points[k][1] + (s - cum[k]) * uy)

    inner = [p for p, s in zip(points, cum) if s0 < s < s1]
    out = [at(s0), *inner, at(s1)]
    return [p for k, p in enumerate(out) if k == 0 or math.dist(p, out[k - 1]) > 1e-12]


def _in_one_sided(x, y, stretch, sign: float, d: float, d_arc: float, side: float,
                  strict: bool) -> bool:
    """Is (x, y) in the one-sided band of depth ``d`` of ``stretch``: a flat-ended strip
    beside each segment, and at each bend whose outer side is ours the disc sector of radius
    ``d_arc`` between the two segments' normals. ``side`` moves the line's own edge
    (a tolerance); ``strict`` excludes the far edge (an open band)."""
    if d <= 0:
        return False
    far = (lambda v, lim: v < lim) if strict else (lambda v, lim: v <= lim)
    units = [_unit(a, b) for a, b in itertools.pairwise(stretch)]
    for (ax, ay), (ux, uy, n) in zip(stretch, units):
        vx, vy = x - ax, y - ay
        t = vx * ux + vy * uy
        off = sign * (ux * vy - uy * vx)
        if 0.0 <= t <= n and off >= side and far(off, d):
            return True
    for j in range(1, len(stretch) - 1):
        (u1x, u1y, _), (u2x, u2y, _) = units[j - 1], units[j]
        if sign * (u1x * u2y - u1y * u2x) >= 0:
            continue  # our side is the inner side of this bend: the strips already meet
        vx, vy = x - stretch[j][0], y - stretch[j][1]
        if vx * u1x + vy * u1y >= 0 and vx * u2x + vy * u2y <= 0 and far(math.hypot(vx, vy), d_arc):
            return True
    return False


@dataclass(frozen=True)
class CorridorRegion:
    """The band at distance standoff +- width/2 beside the arc lengths [s0, s1] of a line."""

    line: tuple[tuple[float, float], ...]
    s0: float
    s1: float
    standoff: float
    width: float
    side: str

    @property
    def sign(self) -> float:
        return 1.0 if self.side == "left" else -1.0

    def _in(self, x, y, grow: float) -> bool:
        """Membership with every edge moved outwards by ``grow`` (inwards when negative);
        ``grow`` = 0 is the closed outer band minus the open inner band."""
        d_out, d_in = self.standoff + self.width / 2, self.standoff - self.width / 2
        out_arc = d_out + grow - (ARC_TOL * d_out if grow < 0 else 0.0)
        in_arc = d_in - grow - (ARC_TOL * d_in if grow > 0 else 0.0)
        # the line's own edge bounds the band only when there is no inner band to remove
        side = -grow if d_in <= 0 else 0.0
        outer = _in_one_sided(x, y, _cut(self.line, self.s0 - grow, self.s1 + grow), self.sign,
                              d_out + grow, out_arc, side, strict=False)
        if not outer or d_in <= 0:
            return outer
        inner = _in_one_sided(x, y, _cut(self.line, self.s0 + grow, self.s1 - grow), self.sign,
                              d_in - grow, in_arc, side, strict=True)
        return not inner

    def contains(self, x, y) -> bool:
        return self._in(x, y, 0.0)

    def near_boundary(self, x, y, tol: float) -> bool:
        return self._in(x, y, tol) != self._in(x, y, -tol)


# --------------------------------------------------------------------------- the site


@dataclass(frozen=True)
class Site:
    """The parts of a workspace that the discrete semantics reads."""

    bounds: tuple[float, float, float, float]  # xmin, xmax, ymin, ymax
    resolution: float
    connectivity: int
    start: tuple[float, float]
    obstacles: tuple  # Tower | Line
    regions: tuple  # (name, shape)

    @property
    def shape(self) -> tuple[int, int]:
        xmin, xmax, ymin, ymax = self.bounds
        return (round((xmax - xmin) / self.resolution), round((ymax - ymin) / self.resolution))


_IGNORED = {"version", "name", "spec", "vehicle", "noise", "controller", "origin", "altitude"}
_KNOWN = {"bounds", "grid", "start", "obstacles", "regions", "lines", "inspections", *_IGNORED}


def _region_shape(item: dict):
    shapes = [k for k in item if k != "name"]
    if len(shapes) != 1:
        raise OracleError(f"region {item.get('name')!r}: expected one shape, got {shapes}")
    kind, d = shapes[0], item[shapes[0]]
    if kind == "disc":
        return DiscRegion(tuple(d["center"]), float(d["radius"]))
    if kind == "rect":
        return RectRegion(tuple(d["min"]), tuple(d["max"]))
    if kind == "polygon":
        pts = [tuple(map(float, p)) for p in d]
        if pts[0] == pts[-1]:
            pts.pop()
        return PolygonRegion(tuple(pts))
    raise OracleError(f"region {item.get('name')!r}: unknown shape {kind!r}")


def _inspection_regions(item: dict, lines: dict) -> list:
    line = lines[item["line"]].points
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(line))
    s0, s1 = float(item.get("from", 0.0)) * length, float(item.get("to", 1.0)) * length
    w = float(item["width"])
    args = (float(item["standoff"]), w, item.get("side", "right"))
    if args[2] not in ("left", "right"):
        raise OracleError(f"inspection {item['name']!r}: unknown side {args[2]!r}")
    name = item["name"]
    return [(name, CorridorRegion(line, s0, s1, *args)),
            (f"{name}_start", CorridorRegion(line, s0, s0 + w, *args)),
            (f"{name}_end", CorridorRegion(line, s1 - w, s1, *args))]


def read_site(data: dict) -> Site:
    """Return the oracle's reading of a workspace mapping (assumed valid for ltlplan)."""
    unknown = set(data) - _KNOWN
    if unknown:
        raise OracleError(f"unknown workspace keys {sorted(unknown)}")
    b, g, s = data["bounds"], data["grid"], data["start"]
    obstacles = [Tower(o["name"], tuple(map(float, o["center"])), float(o["radius"]),
                       float(o.get("safety_radius", o["radius"])))
                 for o in data.get("obstacles") or []]
    lines = {ln["name"]: Line(ln["name"], tuple(tuple(map(float, p)) for p in ln["points"]),
                              float(ln["clearance"]))
             for ln in data.get("lines") or []}
    regions = [(r["name"], _region_shape(r)) for r in data.get("regions") or []]
    for item in data.get("inspections") or []:
        regions += _inspection_regions(item, lines)
    return Site(
        bounds=(float(b["x"][0]), float(b["x"][1]), float(b["y"][0]), float(b["y"][1])),
        resolution=float(g["resolution"]),
        connectivity=int(g.get("connectivity", 8)),
        start=(float(s["x"]), float(s["y"])),
        obstacles=tuple(obstacles) + tuple(lines.values()),
        regions=tuple(regions),
    )


def as_site(site) -> Site:
    """A :class:`Site` from a Site, a workspace mapping, or a YAML file's path.

    ltlplan's own ``Workspace`` is refused: the oracle must not see the project's shapes.
    """
    if isinstance(site, Site):
        return site
    if isinstance(site, dict):
        return read_site(site)
    if isinstance(site, (str, Path)):
        return read_site(yaml.safe_load(Path(site).read_text(encoding="utf-8")))
    raise TypeError(f"the oracle reads a workspace mapping or file, not {type(site).__name__}")


# --------------------------------------------------------------------------- grid and labels


def grid_shape(site) -> tuple[int, int]:
    return as_site(site).shape


def centre(site, cell) -> tuple[float, float]:
    s = as_site(site)
    xmin, _, ymin, _ = s.bounds
    i, j = cell
    return (xmin + (i + 0.5) * s.resolution, ymin + (j + 0.5) * s.resolution)


def start_cell(site) -> tuple[int, int]:
    s = as_site(site)
    xmin, _, ymin, _ = s.bounds
    nx_, ny_ = s.shape
    i = math.floor((s.start[0] - xmin) / s.resolution)
    j = math.floor((s.start[1] - ymin) / s.resolution)
    return (min(max(i, 0), nx_ - 1), min(max(j, 0), ny_ - 1))


def all_aps(site) -> list[str]:
    s = as_site(site)
    return sorted({OBS, *(o.name for o in s.obstacles), *(name for name, _ in s.regions)})


def labels_of_points(site, points, relaxed: bool = False) -> list[frozenset[str]]:
    """The APs true at each point (x, y)."""
    s = as_site(site)
    out = []
    for x, y in points:
        x, y = float(x), float(y)
        lab = {o.name for o in s.obstacles if o.contains(x, y, relaxed)}
        if lab:
            lab.add(OBS)
        lab.update(name for name, shape in s.regions if shape.contains(x, y))
        out.append(frozenset(lab))
    return out


def cells(site) -> list[tuple[int, int]]:
    nx_, ny_ = grid_shape(site)
    return [(i, j) for i in range(nx_) for j in range(ny_)]


def cell_labels(site, relaxed: bool = False) -> dict[tuple[int, int], frozenset[str]]:
    s = as_site(site)
    cs = cells(s)
    return dict(zip(cs, labels_of_points(s, [centre(s, c) for c in cs], relaxed)))


def doubtful_points(site, points, tol: float = TOL) -> list[tuple[float, float]]:
    """The points within ``tol`` of a boundary that the oracle decides in floating point
    (a line's clearance, a corridor's band; rounding there is no fact of the contract)."""
    s = as_site(site)
    shapes = [*s.obstacles, *(shape for _, shape in s.regions)]
    return [(x, y) for x, y in points if any(sh.near_boundary(x, y, tol) for sh in shapes)]


def doubtful_cells(site, tol: float = TOL) -> list[tuple[int, int]]:
    s = as_site(site)
    return [c for c in cells(s) if doubtful_points(s, [centre(s, c)], tol)]


def moves(site, cell):
    """(neighbour, weight) for every move out of ``cell``, the hover self-loop included."""
    s = as_site(site)
    nx_, ny_ = s.shape
    i, j = cell
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    if s.connectivity == 8:
        steps += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    yield cell, 0.0
    cx, cy = centre(s, cell)
    for di, dj in steps:
        n = (i + di, j + dj)
        if 0 <= n[0] < nx_ and 0 <= n[1] < ny_:
            px, py = centre(s, n)
            yield n, math.hypot(px - cx, py - cy)


# --------------------------------------------------------------------------- automaton


def translate(formula: str):
    return spot.translate(formula, "BA", "sbacc")


def letter_bdd(aut, labels) -> object:
    """The BDD of one full letter over the automaton's APs."""
    d = aut.get_dict()
    b = buddy.bddtrue
    for ap in aut.ap():
        v = buddy.bdd_ithvar(d.varnum(ap))
        b = b & (v if ap.ap_name() in labels else buddy.bdd_not(v))
    return b


def guard_holds(cond, letter) -> bool:
    return (cond & letter) != buddy.bddfalse


# --------------------------------------------------------------------------- product


@dataclass
class Product:
    graph: nx.DiGraph
    init: tuple
    accepting: set


def build_product(site, formula: str, relaxed: bool = False) -> Product:
    s = as_site(site)
    aut = translate(formula)
    labs = cell_labels(s, relaxed)
    letters = {lab: letter_bdd(aut, lab) for lab in set(labs.values())}
    acc = {q for q in range(aut.num_states()) if aut.state_is_accepting(q)}
    edges_of = {q: [(e.dst, e.cond) for e in aut.out(q)] for q in range(aut.num_states())}
    init = (start_cell(s), aut.get_init_state_number())
    g = nx.DiGraph()
    g.add_node(init)
    stack = [init]
    seen = {init}
    while stack:
        c, q = stack.pop()
        letter = letters[labs[c]]
        succ_q = [dst for dst, cond in edges_of[q] if guard_holds(cond, letter)]
        if not succ_q:
            continue
        for n, w in moves(s, c):
            for q2 in succ_q:
                t = (n, q2)
                g.add_edge((c, q), t, weight=w)
                if t not in seen:
                    seen.add(t)
                    stack.append(t)
    accepting = {st for st in g.nodes if st[1] in acc}
    return Product(g, init, accepting)


def lasso_table(site, formula: str, relaxed: bool = False) -> dict:
    """For every reachable accepting product state a: (dist(init, a), cycle(a))."""
    p = build_product(site, formula, relaxed)
    dist = nx.single_source_dijkstra_path_length(p.graph, p.init, weight="weight")
    table = {}
    for a in p.accepting:
        if a not in dist:
            continue
        if p.graph.has_edge(a, a):  # hovering costs 0: no cycle is shorter
            table[a] = (dist[a], 0.0)
            continue
        back = nx.single_source_dijkstra_path_length(p.graph, a, weight="weight")
        best = math.inf
        for pred in p.graph.predecessors(a):
            if pred in back:
                best = min(best, back[pred] + p.graph[pred][a]["weight"])
        if best < math.inf:
            table[a] = (dist[a], best)
    return table


def optimal_cost(site, formula: str, alpha: float = 1.0, relaxed: bool = False) -> float | None:
    """The optimal lasso cost, or None when no accepting lasso exists."""
    table = lasso_table(site, formula, relaxed)
    if not table:
        return None
    return min(d + alpha * c for d, c in table.values())


def classify(site, formula: str) -> str:
    if lasso_table(site, formula, relaxed=False):
        return "feasible"
    if lasso_table(site, formula, relaxed=True):
        return "possibly_feasible"
    return "infeasible"


# --------------------------------------------------------------------------- words


def letter_text(labels, aps) -> str:
    return " & ".join(ap if ap in labels else f"!{ap}" for ap in aps)


def lasso_word(prefix_labels, suffix_labels, aps) -> str:
    """Spot's word syntax for prefix; cycle{suffix}, every AP spelled in every letter."""
    cyc = "cycle{" + "; ".join(letter_text(lab, aps) for lab in suffix_labels) + "}"
    if not prefix_labels:
        return cyc
    return "; ".join(letter_text(lab, aps) for lab in prefix_labels) + "; " + cyc


def accepts(formula: str, word_text: str) -> bool:
    aut = spot.translate(formula)
    word = spot.parse_word(word_text, aut.get_dict())
    return bool(aut.intersects(word.as_automaton()))

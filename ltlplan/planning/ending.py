"""How a mission ends: the way home planned through the grid, or landing or loitering at the
last waypoint, each kept only where it keeps the plan's clearance and the formula's invariants.

A mission flies the plan's prefix, then its suffix ``laps`` times, then its ending. A finite
flight can keep an invariant (a top-level ``G`` conjunct in Spot's safety class, ``G !obs``)
but never finish a recurrence (``G F span1``): the laps carry that, and the ending is judged by
the invariants and the clearance only. The judged word is the whole finite mission (its
waypoints' letters, the way home's letters) followed by hovering at the end point forever.

- ``rtl``: the way home is a shortest path over the grid's cells from the last waypoint of the
  final lap to home, through cells (and moves between them) that keep the clearance and whose
  letters satisfy the propositional invariants, shortened to few waypoints without giving up
  either; it is flown before the RTL item, so that the autopilot's own straight return starts
  at home.
- ``land`` and ``loiter`` happen at the last waypoint, when hovering there keeps the
  invariants.

The clearance kept is the inflation beyond every radius in force (safety radii, physical ones
for a possibly feasible plan), but never more than the plan's own path keeps: an ending never
makes the mission less safe than its plan. An ending that cannot be made safe is replaced by an
unlimited loiter at the last waypoint, with a warning naming the cause.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cache
from typing import TYPE_CHECKING

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ltlplan import robustness
from ltlplan.geometry import GridCentres
from ltlplan.interfaces import spot as spot_tool
from ltlplan.paths.lasso import LassoPath, dedupe
from ltlplan.paths.verify import path_clearance, path_letters
from ltlplan.transys.grid import build_grid, cell_of, mask_cells

if TYPE_CHECKING:
    from ltlplan.planning.result import PlanResult

ENDINGS = ("rtl", "land", "loiter")
#: The smallest acceptance radius written into a mission: autopilots' own defaults are larger.
MIN_ACCEPTANCE = 0.5
#: The least acceptance radius written when corner cuts force it down (metres).
MIN_CUT = 0.01
_SHORTCUT_CHUNK = 16  # shortcut candidates judged per call
#: Grids of this many cells and more search the way home compiled (numba, loaded then), the
#: smaller ones with scipy over a matrix of their moves: the same search, the same way home.
COMPILED_FROM = 200_000


@dataclass(frozen=True)
class Ending:
    """The ending a mission file writes.

    ``kind`` is ``rtl``, ``land`` or ``loiter`` (what is written, which may differ from what
    was ``requested``); ``waypoints`` the way home after the last waypoint, ending at home
    (local metres, ``rtl`` only); ``clearance`` the least distance from the ending (the way
    home, or the end point) to an obstacle minus its radius in force (None without
    obstacles); ``note`` one sentence saying what the ending keeps; ``warnings`` say why a
    requested ending was replaced.
    """

    kind: str
    waypoints: tuple[tuple[float, float], ...] = ()
    clearance: float | None = None
    note: str = ""
    requested: str = ""
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """Return ``{kind, clearance, note}``, the ``ending`` of ``plan --json``.

        >>> Ending("rtl", clearance=0.5, note="n").to_dict()
        {'kind': 'rtl', 'clearance': 0.5, 'note': 'n'}
        """
        return {"kind": self.kind, "clearance": self.clearance, "note": self.note}

    @property
    def path(self) -> LassoPath:
        """What the ending flies after the mission's last waypoint, as a path value: no start
        (it goes on from there) and no lasso, only the way ``home`` (``rtl``; none else).

        >>> Ending("rtl", ((0.0, 0.0),)).path.home, Ending("land").path.home
        (((0.0, 0.0),), ())
        """
        return LassoPath(home=self.waypoints if self.kind == "rtl" else ())


def inflation_of(result: PlanResult) -> float:
    """Return the inflation the plan was made with: the result's own ``inflate`` when it
    reports one, else :func:`ltlplan.robustness.inflation` of its workspace."""
    value = getattr(result, "inflate", None)
    return float(value) if value is not None else robustness.inflation(result.workspace)


def acceptance_radius(inflate: float) -> float:
    """Return the acceptance radius a mission's waypoints assume: the inflation (the tube the
    plan keeps), at least :data:`MIN_ACCEPTANCE`.

    >>> acceptance_radius(0.27), acceptance_radius(0.8)
    (0.5, 0.8)
    """
    return max(MIN_ACCEPTANCE, float(inflate))


def _cut_clearance(judge: _Judge, points, radius: float) -> float:
    """Return the least distance, minus the radius in force, from any path an autopilot may
    fly along ``points`` with acceptance radius ``radius`` (inf without obstacles): it
    leaves for waypoint k + 1 from within ``radius`` of waypoint k, so each leg's flight
    stays in the hull of that disc and the next waypoint."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    # only what the mission's own path keeps clear of: an obstacle the formula asks to
    # reach is entered on purpose
    kept = judge.clearances(pts) >= 0
    if not kept.any() or len(pts) < 2:
        return math.inf
    cones = shapely.convex_hull(shapely.union(shapely.buffer(shapely.points(pts[:-1]), radius),
                                              shapely.points(pts[1:])))
    return float(min(shapely.distance(cones, g).min() - r
                     for g, r, k in zip(judge.geoms, judge.keep_out, kept, strict=True) if k))


def mission_acceptance(result: PlanResult, ending: Ending, laps: int = 1
                       ) -> tuple[float, list[str]]:
    """Return the acceptance radius to write on a mission's waypoints, and warnings.

    The default is :func:`acceptance_radius` of the plan's inflation; where an autopilot
    cutting corners that widely could enter a radius in force the plan keeps (see
    :func:`_cut_clearance`), it is reduced to the largest radius (to 1 cm) that cannot, and
    a warning says so.
    """
    judge = _Judge(result, inflation_of(result))
    home = (float(result.workspace.start[0]), float(result.workspace.start[1]))
    points = _mission_points(result, max(laps, 2), home) + list(ending.waypoints)
    radius = acceptance_radius(judge.inflate)
    if _cut_clearance(judge, points, radius) >= 0:
        return radius, []
    lo, hi = 0.0, radius
    while hi - lo > 0.01:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _cut_clearance(judge, points, mid) >= 0 else (lo, mid)
    # 0 means "the autopilot's default" to many autopilots, which is larger
    lo = max(lo, MIN_CUT)
    warning = (f"acceptance radius {lo:.2f} m instead of {radius:.2f} m: an autopilot "
               f"cutting corners within {radius:.2f} m could enter a radius the plan keeps")
    return lo, [warning]


class _Judge:
    """What an ending is judged against: clearance, letters and the formula's invariants."""

    def __init__(self, result: PlanResult, inflate: float) -> None:
        ws = result.workspace
        self.ws = ws
        self.relaxed = bool(result.relaxed)
        self.inflate = float(inflate)
        self.aps = tuple(result.aps)
        self.formula = spot_tool.parse_formula(result.formula)
        found = spot_tool.invariants(self.formula)
        self.invariant_text = " & ".join(str(g) for g, _ in found)
        self.invariant = spot_tool.conjunction(*(g for g, _ in found)) if found else None
        state = [g for g, prop in found if prop]
        self.state = spot_tool.conjunction(*state) if state else None
        # where the clearance holds no obstacle AP does: only these regions can break it
        named = set(spot_tool.formula_aps(self.state)) if state else set()
        self.state_regions = [r for r in ws.regions if r.name in named]
        self.keep_out = np.array([o.keep_out(self.relaxed) for o in ws.obstacles])
        self.geoms = [o.geometry for o in ws.obstacles]
        self.step = ws.resolution / 4
        self.radius_name = "physical radius" if self.relaxed else "safety radius"

    def clearances(self, points: Sequence[tuple[float, float]]) -> np.ndarray:
        """Per obstacle, the least distance from the polyline (or point) minus the radius."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        geom = shapely.points(pts[0]) if len(pts) == 1 else shapely.linestrings(pts)
        return np.array([shapely.distance(geom, g) for g in self.geoms]) - self.keep_out

    @cache  # noqa: B019 - one judge per ending, a handful of margins
    def zones(self, required: float) -> shapely.STRtree:
        """A tree of the obstacles' boxes grown by their radius and ``required``."""
        boxes = [shapely.box(*(np.add(o.core_box, (-r - required, -r - required,
                                                   r + required, r + required))))
                 for o, r in zip(self.ws.obstacles, self.keep_out, strict=True)]
        return shapely.STRtree(boxes)

    def clearance(self, points) -> float | None:
        """The least exact distance from the polyline to an obstacle minus its radius in
        force (:func:`~ltlplan.paths.verify.path_clearance`); None without obstacles."""
        c = path_clearance(self.ws, points)
        value = c.physical if self.relaxed else c.value
        return None if math.isinf(value) else float(value)

    def letters(self, points: Sequence[tuple[float, float]]) -> list[tuple[str, ...]]:
        """The exact letters along a polyline (:func:`~ltlplan.paths.verify.path_letters`),
        repeats collapsed."""
        return [tuple(sorted(a)) for a in path_letters(self.ws, points, relaxed=self.relaxed)]

    def letter_ok(self, letter) -> bool:
        """True when one letter satisfies the propositional invariants."""
        return self.state is None or _accepts(str(self.state), (), (tuple(letter),), self.aps)

    def keeps(self, word, end_letter) -> bool:
        """True when ``word`` then ``end_letter`` forever satisfies the invariants."""
        if self.invariant is None:
            return True
        return _accepts(str(self.invariant), tuple(map(tuple, word)), (tuple(end_letter),),
                        self.aps)

    def satisfies(self, word, end_letter) -> bool:
        """True when ``word`` then ``end_letter`` forever satisfies the whole formula."""
        return _accepts(str(self.formula), tuple(map(tuple, word)), (tuple(end_letter),),
                        self.aps)

    def nearest(self, points) -> tuple[str, float]:
        """The obstacle nearest the polyline, and its clearance."""
        c = self.clearances(points)
        k = int(np.argmin(c))
        return self.ws.obstacles[k].name, float(c[k])


@cache
def _accepts(formula: str, prefix: tuple, cycle: tuple, aps: tuple) -> bool:
    return spot_tool.lasso_word_accepted(spot_tool.parse_formula(formula), prefix, cycle, aps)


def _mission_points(result: PlanResult, laps: int, home) -> list[tuple[float, float]]:
    """The mission's polyline up to the last waypoint of its final lap: home, the prefix,
    the suffix ``laps`` times (once when it is a single point)."""
    return dedupe(LassoPath.of(result.waypoints, home, laps).vertices(close=False))[0]


def _cell_slack(judge: _Judge, grid, required: float) -> np.ndarray:
    """Per cell, the least distance of its centre to an obstacle minus radius and
    ``required`` (inf far from every obstacle); each obstacle is measured on its window."""
    ws, res = judge.ws, grid.resolution
    slack = np.full(grid.num_cells, np.inf)
    for o, r in zip(ws.obstacles, judge.keep_out, strict=True):
        x0, y0, x1, y1 = o.core_box
        pad = r + required + 2 * res
        i0 = max(0, math.floor((x0 - pad - grid.xmin) / res))
        i1 = min(grid.nx - 1, math.ceil((x1 + pad - grid.xmin) / res))
        j0 = max(0, math.floor((y0 - pad - grid.ymin) / res))
        j1 = min(grid.ny - 1, math.ceil((y1 + pad - grid.ymin) / res))
        if i0 > i1 or j0 > j1:
            continue
        jj, ii = np.mgrid[j0:j1 + 1, i0:i1 + 1]
        cells = (jj * grid.nx + ii).ravel()
        d = o.distance(grid.centers(cells)) - r - required
        slack[cells] = np.minimum(slack[cells], d)
    return slack


def _shifted(values: np.ndarray, di: int, dj: int, fill) -> np.ndarray:
    """Return ``out[j, i] = values[j + dj, i + di]`` of a (ny, nx) array, ``fill`` outside."""
    out = np.full_like(values, fill)
    ny, nx = values.shape
    out[max(0, -dj):ny - max(0, dj), max(0, -di):nx - max(0, di)] = \
        values[max(0, dj):ny + min(0, dj), max(0, di):nx + min(0, di)]
    return out


def _keep(judge: _Judge, segs, required: float) -> np.ndarray:
    """Per segment, whether it keeps ``required`` beyond every obstacle's radius (exact
    distances, for the pairs whose boxes meet only)."""
    ok = np.ones(len(segs), dtype=bool)
    if not judge.geoms:
        return ok
    seg_idx, ob_idx = judge.zones(required).query(segs)
    near = shapely.distance(segs[seg_idx], np.asarray(judge.geoms, dtype=object)[ob_idx])
    bad = near < judge.keep_out[ob_idx] + required
    ok[seg_idx[bad]] = False
    return ok


def _steps(grid) -> list[tuple[int, int, float]]:
    """The grid's moves but the hover, in its order: bit m of :func:`_cut_moves` is move m."""
    return [(di, dj, w) for di, dj, w in grid.moves if (di, dj) != (0, 0)]


def _way_grid(judge: _Judge):
    """Return the grid the way home is searched on and its cells' verdicts on the
    propositional invariants (bool per cell).

    Only the invariants' regions are labelled: a cell's letter restricted to them is the
    one the workspace's whole grid gives it (labels are per AP; a mask's left-out cells
    carry no region, as there), and the obstacles only decide the clearance, which
    :func:`_cell_slack` and :func:`_cut_moves` measure on their own windows.
    """
    ws = judge.ws
    grid = build_grid(replace(ws, obstacles=(), regions=tuple(judge.state_regions),
                              mask_buffer=None), judge.relaxed)
    if judge.state is None or not judge.state_regions:
        return grid, np.ones(grid.num_cells, dtype=bool)
    verdict = np.array([judge.letter_ok(sorted(s)) for s in grid.label_sets], dtype=bool)
    ok = verdict[grid.label_ids]
    if ws.mask_buffer is not None:
        centres = GridCentres(grid.nx, grid.ny, grid.xmin, grid.ymin, grid.resolution)
        ok[~mask_cells(ws, centres, ws.mask_buffer)] = judge.letter_ok(())
    return grid, ok


def _cut_moves(judge: _Judge, grid, ok: np.ndarray, slack: np.ndarray,
               required: float) -> np.ndarray:
    """Per cell, bit m set where move m (:func:`_steps`, at most 8) joins two allowed cells
    but comes nearer an obstacle than its radius and ``required``.

    Only moves with an end whose centre's slack is below half the move's length can (a
    point of the move is at most that far from one of its ends): those are judged by
    exact distances (:func:`_keep`), each from its own cell, the others are kept.
    """
    cut = np.zeros(grid.num_cells, dtype=np.uint8)
    steps = _steps(grid)
    if not judge.geoms or not steps:
        return cut
    nx, ny = grid.nx, grid.ny
    # an allowed move's ends are allowed cells
    close = np.flatnonzero((slack < max(w for _, _, w in steps) / 2) & ok)
    for m, (di, dj, w) in enumerate(steps):
        ends = close[slack[close] < w / 2]
        i, j = ends % nx, ends // nx
        # the moves out of such a cell and into it, kept inside the grid
        src_i, src_j = np.concatenate([i, i - di]), np.concatenate([j, j - dj])
        inside = ((0 <= src_i) & (src_i < nx) & (0 <= src_j) & (src_j < ny)
                  & (0 <= src_i + di) & (src_i + di < nx) & (0 <= src_j + dj)
                  & (src_j + dj < ny))
        src = np.unique(src_j[inside] * nx + src_i[inside])
        src = src[ok[src] & ok[src + dj * nx + di]]
        dst = src + dj * nx + di
        if len(src):
            segs = shapely.linestrings(np.stack([grid.centers(src), grid.centers(dst)],
                                                axis=1))
            cut[src[~_keep(judge, segs, required)]] |= np.uint8(1 << m)
    return cut


def _edges(grid, ok: np.ndarray, cut: np.ndarray):
    """The grid's moves between allowed cells that :func:`_cut_moves` keeps, as a CSR
    matrix built row by row (each cell's moves in a fixed order)."""
    shape = (grid.ny, grid.nx)
    ok2 = ok.reshape(shape)
    moves = _steps(grid)
    allowed = np.zeros((grid.num_cells, len(moves)), dtype=bool)
    for m, (di, dj, _) in enumerate(moves):
        allowed[:, m] = (ok2 & _shifted(ok2, di, dj, False)).ravel() & ((cut >> m) & 1 == 0)
    src, m = np.nonzero(allowed)  # row-major: sorted by source cell
    offsets = np.array([dj * grid.nx + di for di, dj, _ in moves])
    weights = np.array([w for _, _, w in moves])
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=grid.num_cells))])
    return csr_matrix((weights[m], (src + offsets[m]).astype(np.int32), indptr),
                      shape=(grid.num_cells, grid.num_cells))


_FOUND, _GROW, _UNREACHED = 0, 1, 2


def _way_search(nx, ny, ok, cut, mdi, mdj, mw, target, hk, hv, hn, dist, pred):
    """Dijkstra over the grid's allowed moves from the cells on the heap (``hk`` keys,
    ``hv`` cells, ``hn[0]`` entries) into ``dist`` / ``pred``, until ``target`` is settled
    (returns _FOUND), the heap could overflow (_GROW: grow it and call again, the search
    resumes) or nothing is left (_UNREACHED).

    A binary heap on (least distance, then greatest cell), entries superseded by a shorter
    distance skipped when popped, a move taken when it is strictly shorter: the order of
    scipy's ``dijkstra``, so each settled cell has the predecessor scipy gives it. Compiled
    by :func:`_compiled_search`.
    """
    def first(ka, va, kb, vb):  # does entry a leave the heap before entry b?
        return ka < kb or (ka == kb and va > vb)

    n, nm = hn[0], mdi.shape[0]
    while 0 < n <= hk.shape[0] - nm:  # room for the moves of the cell popped
        d, u = hk[0], hv[0]
        n -= 1
        kk, vv = hk[n], hv[n]  # the last entry sifts down from the root
        pos = 0
        while 2 * pos + 1 < n:
            c = 2 * pos + 1
            if c + 1 < n and first(hk[c + 1], hv[c + 1], hk[c], hv[c]):
                c += 1
            if not first(hk[c], hv[c], kk, vv):
                break
            hk[pos], hv[pos] = hk[c], hv[c]
            pos = c
        hk[pos], hv[pos] = kk, vv
        if d > dist[u]:
            continue
        if u == target:
            hn[0] = n
            return _FOUND
        j = u // nx
        i = u - j * nx
        for m in range(nm):
            ii, jj = i + mdi[m], j + mdj[m]
            if ii < 0 or ii >= nx or jj < 0 or jj >= ny:
                continue
            v = jj * nx + ii
            nd = d + mw[m]
            if not ok[v] or (cut[u] >> m) & 1 or dist[v] <= nd:
                continue
            dist[v], pred[v] = nd, u
            pos = n  # a new entry sifts up from the end
            n += 1
            while pos > 0 and first(nd, v, hk[(pos - 1) // 2], hv[(pos - 1) // 2]):
                hk[pos], hv[pos] = hk[(pos - 1) // 2], hv[(pos - 1) // 2]
                pos = (pos - 1) // 2
            hk[pos], hv[pos] = nd, v
    hn[0] = n
    return _GROW if n else _UNREACHED


@cache
def _compiled_search():
    """:func:`_way_search` compiled (numba is imported here: only large grids use it)."""
    from numba import njit

    from ltlplan.geometry.compiled import JIT_OPTIONS

    return njit(**JIT_OPTIONS)(_way_search)


def _predecessors(grid, ok: np.ndarray, cut: np.ndarray, s: int, t: int):
    """Return per cell its predecessor on a shortest way from ``s`` (valid on that way to
    ``t``), or None when ``t`` cannot be reached: scipy's Dijkstra over the CSR moves below
    :data:`COMPILED_FROM` cells, :func:`_way_search` from there (the same predecessors,
    without a matrix of every move, and stopping at ``t``)."""
    if grid.num_cells < COMPILED_FROM:
        _, pred = dijkstra(_edges(grid, ok, cut), directed=True, indices=s,
                           return_predecessors=True)
        return None if t != s and pred[t] < 0 else pred
    steps = _steps(grid)
    mdi, mdj = (np.array([mv[k] for mv in steps], dtype=np.int64) for k in (0, 1))
    mw = np.array([w for _, _, w in steps], dtype=float)
    dist = np.full(grid.num_cells, np.inf)
    dist[s] = 0.0
    cells = np.int32 if grid.num_cells < 2**31 else np.int64  # less to write: 8% faster
    pred = np.empty(grid.num_cells, dtype=cells)  # read only along the way found
    hk, hv, hn = np.zeros(4096), np.full(4096, s, dtype=cells), np.ones(1, dtype=np.int64)
    search = _compiled_search()
    while (status := search(grid.nx, grid.ny, ok, cut, mdi, mdj, mw, t, hk, hv, hn, dist,
                            pred)) == _GROW:
        hk, hv = np.concatenate([hk, hk]), np.concatenate([hv, hv])
    return pred if status == _FOUND else None


def _grid_way(judge: _Judge, start_xy, home_xy, required: float):
    """Return the cell centres of a shortest way from ``start_xy`` to ``home_xy`` that keeps
    ``required`` and the propositional invariants, or None."""
    grid, ok = _way_grid(judge)
    slack = _cell_slack(judge, grid, required)
    ok &= slack >= 0
    s, t = cell_of(judge.ws, *start_xy), cell_of(judge.ws, *home_xy)
    if not (ok[s] and ok[t]):
        return None
    pred = _predecessors(grid, ok, _cut_moves(judge, grid, ok, slack, required), s, t)
    if pred is None:
        return None
    path = [t]
    while path[-1] != s:
        path.append(int(pred[path[-1]]))
    return [tuple(c) for c in grid.centers(path[::-1]).tolist()]


def _box_samples(p: np.ndarray, qs: np.ndarray, counts: np.ndarray, box):
    """Return (segment, index, point) of the samples in ``box`` (closed) of the segments
    from ``p`` to the rows of ``qs``, sampled as :func:`~ltlplan.geometry.segment_samples`
    does (``counts`` points each, the same arithmetic, so the same points), computing only
    the samples of the span the box clips from each segment, two more either side for the
    rounding of the clip: the box test itself decides, as ``segment_samples`` then
    :func:`~ltlplan.geometry.label_sets_sparse` would."""
    d = qs - p
    lo, hi = np.zeros(len(qs)), np.ones(len(qs))
    with np.errstate(divide="ignore", invalid="ignore"):
        for a in (0, 1):
            t0, t1 = (box[a] - p[a]) / d[:, a], (box[a + 2] - p[a]) / d[:, a]
            flat = d[:, a] == 0
            within = box[a] <= p[a] <= box[a + 2]
            lo = np.maximum(lo, np.where(flat, -np.inf if within else np.inf,
                                         np.minimum(t0, t1)))
            hi = np.minimum(hi, np.where(flat, np.inf if within else -np.inf,
                                         np.maximum(t0, t1)))
    last = counts - 1
    k0 = np.maximum(0, np.floor(np.clip(lo, -1, 2) * last).astype(np.int64) - 2)
    k1 = np.minimum(last, np.ceil(np.clip(hi, -1, 2) * last).astype(np.int64) + 2)
    span = np.maximum(0, k1 - k0 + 1)
    seg = np.repeat(np.arange(len(qs)), span)
    k = k0[seg] + np.arange(len(seg)) - np.repeat(np.cumsum(span) - span, span)
    pts = p + (k / last[seg])[:, None] * (qs[seg] - p)
    held = ((pts[:, 0] >= box[0]) & (pts[:, 1] >= box[1]) & (pts[:, 0] <= box[2])
            & (pts[:, 1] <= box[3]))
    return seg[held], k[held], pts[held]


def _letters_ok(judge: _Judge, p, qs: np.ndarray) -> np.ndarray:
    """Per segment from ``p`` to a row of ``qs``: do the letters of its samples (at most
    ``judge.step`` apart, ends included) satisfy the propositional invariants?

    Each region is tested on the samples in its own box only; a sample in none has the
    empty letter."""
    p = np.asarray(p, dtype=float)
    # as segment_samples: the ends and at most step apart
    counts = np.maximum(2, np.ceil(np.hypot(*(qs - p).T) / judge.step).astype(int) + 1)
    starts = np.cumsum(counts) - counts
    regions = sorted(judge.state_regions, key=lambda r: r.name)
    hits = []
    for r in regions:
        seg, k, pts = _box_samples(p, qs, counts, r.shape.bounds)
        hits.append((starts[seg] + k)[r.shape.contains(pts)] if len(pts) else seg)
    ok = np.ones(len(qs), dtype=bool)
    held = np.unique(np.concatenate(hits))
    owner = np.searchsorted(starts, held, side="right") - 1
    if len(held):
        found = np.zeros((len(held), len(regions)), dtype=bool)
        for b, h in enumerate(hits):
            found[np.searchsorted(held, h), b] = True
        rows, inverse = np.unique(found, axis=0, return_inverse=True)
        good = np.array([judge.letter_ok([r.name for r, on in zip(regions, row, strict=True)
                                          if on]) for row in rows], dtype=bool)
        ok[owner[~good[inverse.ravel()]]] = False
    if not judge.letter_ok(()):  # a sample in no region breaks the invariants
        ok &= np.bincount(owner, minlength=len(qs)) == counts
    return ok


def _segments_ok(judge: _Judge, p, qs: np.ndarray, required: float) -> np.ndarray:
    """Per end point in ``qs``: does the segment from ``p`` keep ``required`` and letters
    that satisfy the propositional invariants?"""
    segs = shapely.linestrings(np.stack([np.broadcast_to(p, qs.shape), qs], axis=1))
    ok = _keep(judge, segs, required)
    if judge.state is not None and judge.state_regions:
        ok &= _letters_ok(judge, p, qs)
    return ok


def _shorten(judge: _Judge, points: list, required: float) -> list:
    """Return ``points`` with the ones a straight segment can skip removed (greedy, from
    each kept point to the farthest point before the first one it cannot reach)."""
    pts = np.asarray(points, dtype=float)
    keep, i, n = [0], 0, len(pts)
    while i < n - 1:
        j = i + 1
        while j < n - 1:
            top = min(n - 1, j + _SHORTCUT_CHUNK)
            bad = np.flatnonzero(~_segments_ok(judge, pts[i], pts[j + 1: top + 1], required))
            if len(bad):
                j += int(bad[0])
                break
            j = top
        keep.append(j)
        i = j
    return [points[k] for k in keep]


def _blocked(judge: _Judge, last, home_xy, required: float) -> str:
    """Why no way home was found: the obstacle the straight line comes too near, else the
    regions on it that the invariants forbid."""
    c = judge.clearances([last, home_xy])
    near = [k for k in np.argsort(c) if c[k] < required]
    if near:
        o = judge.ws.obstacles[near[0]]
        what = "its centre" if o.is_point else "it"
        also = [judge.ws.obstacles[k].name for k in near[1:]]
        more = f" (and of {', '.join(also)})" if also else ""
        return (f"no way home through the grid keeps {required:.2f} m beyond the "
                f"{judge.radius_name} of {o.name} ({judge.keep_out[near[0]]:g} m){more}: the "
                f"straight line passes {c[near[0]] + judge.keep_out[near[0]]:.2f} m from {what}")
    regions = {r.name for r in judge.ws.regions}
    bad = sorted({ap for lbl in judge.letters([last, home_xy]) if not judge.letter_ok(lbl)
                  for ap in lbl if ap in regions})
    if bad:
        return (f"no way home through the grid avoids {', '.join(bad)}, which "
                f"{judge.invariant_text} forbids")
    return (f"no way home through the grid keeps {judge.invariant_text} and "
            f"{required:.2f} m beyond every {judge.radius_name}")


def _rtl(judge: _Judge, mission, home_xy, required: float):
    """Return (way home after the mission's last point, its clearance, None) or (None, None,
    the cause)."""
    last = mission[-1]
    straight = _segments_ok(judge, last, np.array([home_xy], dtype=float), required)[0]
    way = [last, home_xy] if straight else _grid_way(judge, last, home_xy, required)
    if way is None:
        return None, None, _blocked(judge, last, home_xy, required)
    points = [last, *way[1:]]
    if points[-1] != home_xy:
        points.append(home_xy)
    points = _shorten(judge, [p for k, p in enumerate(points) if k == 0 or p != points[k - 1]],
                      required)
    clearance = judge.clearance(points)
    if clearance is not None and clearance < required - 1e-9:
        name, c = judge.nearest(points)
        return None, None, (f"the way home comes within {c:.2f} m of the "
                            f"{judge.radius_name} of {name}, less than {required:.2f} m")
    word = judge.letters(mission + points[1:])
    if not judge.keeps(word, word[-1]):
        return None, None, f"the way home and landing at home break {judge.invariant_text}"
    return tuple(points[1:]), clearance, None


def _at_last(judge: _Judge, end: str, mission, required: float):
    """Return ((), clearance, None) when hovering at the mission's last point keeps the
    conditions, else (None, None, the cause)."""
    last = mission[-1]
    clearance = judge.clearance([last])
    if clearance is not None and clearance < required - 1e-9:
        name, c = judge.nearest([last])
        return None, None, (f"the last waypoint is {c:.2f} m from the {judge.radius_name} "
                            f"of {name}, less than {required:.2f} m")
    word = judge.letters(mission)
    if not judge.keeps(word, word[-1]):
        bad = next((lbl for lbl in word if not judge.letter_ok(lbl)), None)
        if bad is not None:
            return None, None, (f"the mission itself breaks {judge.invariant_text} (it passes "
                                f"through {', '.join(bad)})")
        what = "landing" if end == "land" else "hovering"
        return None, None, (f"{what} at the last waypoint (labels: "
                            f"{', '.join(word[-1]) or 'none'}) breaks {judge.invariant_text}")
    return (), clearance, None


def _note(judge: _Judge, kind: str, laps: int, way, clearance, required: float, word) -> str:
    laps_text = f"{laps} lap{'s' if laps != 1 else ''}"
    legs = len(way)
    where = {"rtl": f"rtl by a way home of {legs} leg{'s' if legs != 1 else ''}",
             "land": "land at the last waypoint",
             "loiter": "loiter at the last waypoint"}[kind]
    own = ("" if required >= judge.inflate - 1e-9 else
           f", the plan's own clearance, less than the inflation {judge.inflate:.2f} m")
    kept = [] if clearance is None else [
        f"{clearance:.2f} m beyond every {judge.radius_name} ({required:.2f} m required{own})"]
    kept += [judge.invariant_text] if judge.invariant is not None else []
    keeps = " and ".join(kept) or "no obstacle or invariant to keep"
    rest = ("the mission then satisfies the whole formula" if judge.satisfies(word, word[-1])
            else f"the rest of the formula holds only over the {laps_text} flown: no finite "
                 "flight satisfies it")
    return f"{where} after {laps_text}, keeping {keeps}; {rest}"


def plan_ending(result: PlanResult, end: str, home_xy: Sequence[float], laps: int = 1,
                inflate: float | None = None) -> Ending:
    """Return the ending of a plan's mission (see the module's docstring).

    ``home_xy`` is home (the start, local metres), ``laps`` the times the suffix is flown,
    ``inflate`` the clearance to keep beyond every radius in force (default: the plan's,
    :func:`inflation_of`). Raises ValueError for a result without a plan.

    >>> from ltlplan.planning import plan
    >>> r = plan("workspaces/towers.yaml", formula="G !obs & G F span1 & G F span2")
    >>> e = plan_ending(r, "rtl", (2.0, 2.0), laps=2)
    >>> e.kind, e.waypoints[-1], e.clearance >= inflation_of(r)
    ('rtl', (2.0, 2.0), True)
    """
    if end not in ENDINGS:
        raise ValueError(f"end must be one of {', '.join(ENDINGS)}, got {end!r}")
    if result.lasso is None or not result.waypoints:
        raise ValueError(f"there is no plan to end ({result.classification})")
    judge = _Judge(result, inflation_of(result) if inflate is None else inflate)
    home = (float(home_xy[0]), float(home_xy[1]))
    mission = _mission_points(result, max(laps, 2), home)  # one lap and the loop's closure
    plan_clearance = judge.clearance(mission)
    required = (judge.inflate if plan_clearance is None
                else max(0.0, min(judge.inflate, plan_clearance)))
    mission = _mission_points(result, laps, home)
    attempt = (_rtl(judge, mission, home, required) if end == "rtl"
               else _at_last(judge, end, mission, required))
    kind, warnings = end, []
    way, clearance, cause = attempt
    if cause is not None:
        kind = "loiter"
        message = f"end: {end} cannot be made safe: {cause}"
        way, clearance, cause2 = _at_last(judge, "loiter", mission, required)
        if cause2 is not None:
            message += f"; nor can an unlimited loiter be: {cause2}"
            way, clearance = (), judge.clearance(mission[-1:])
        last = mission[-1]
        warnings.append(f"{message}; wrote an unlimited loiter at the last waypoint "
                        f"({last[0]:.2f}, {last[1]:.2f})")
    word = judge.letters(mission + list(way))
    note = _note(judge, kind, laps, way, clearance, required, word)
    if warnings:
        note = f"{end} replaced: {warnings[0].split(': ', 2)[2]}. {note}"
    return Ending(kind, tuple(way), clearance, note, end, tuple(warnings))

"""The 3-D grid (transys/grid3d.py) and the searches over it.

Costs: on small random 3-D sites (towers and hedges with heights, regions with z bands) every
backend's optimal lasso cost equals a brute-force product built here with networkx over an
explicit voxel graph (the 26-neighbourhood enumerated here, weights the 3-D lengths) and
Spot's automaton, for a sequencing and a patrol formula. Labels: the voxel labels are
conservative against an exact voxel-to-prism distance written here (a disc's prism: plan gap
to the centre, height gap over the top): every voxel with a point within an obstacle's radius
carries it, every voxel carrying an asserted region lies wholly in its box.
"""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import oracle
import pytest

from ltlplan.interfaces import spot as spot_tool
from ltlplan.spec.automaton import buchi
from ltlplan.synth.search import find_lasso
from ltlplan.transys.grid3d import build_grid3d, moves3d
from ltlplan.workspace import workspace_from_dict

FORMULAS = {
    "sequencing": "F (a & F b) & G !obs",
    "patrol": "G F a & G F b & G !obs",
}


def _site(seed: int, connectivity: int = 8) -> dict:
    rng = np.random.default_rng(seed)
    nx_, ny_ = int(rng.integers(4, 7)), int(rng.integers(3, 6))
    obstacles, want = [], int(rng.integers(1, 3))
    while len(obstacles) < want:
        c = [float(rng.uniform(1, nx_ - 1)), float(rng.uniform(1, ny_ - 1))]
        safety = float(rng.uniform(0.4, 1.2))
        if math.hypot(c[0] - 0.5, c[1] - 0.5) > safety + 0.1:  # the start stays clear
            obstacles.append({"name": f"t{len(obstacles)}", "center": c, "radius": 0.3,
                              "safety_radius": safety,
                              "height": float(rng.uniform(0.5, 4.0))})
    regions = []
    for name in ("a", "b"):
        x0, y0 = float(rng.integers(0, nx_ - 1)), float(rng.integers(0, ny_ - 1))
        z0 = float(rng.choice([0.0, 1.0, 2.0]))
        regions.append({"name": name, "rect": {"min": [x0, y0], "max": [x0 + 1.0, y0 + 1.0]},
                        "z": [z0, z0 + float(rng.choice([2.0, 3.0]))]})
    return {"bounds": {"x": [0, nx_], "y": [0, ny_]},
            "grid": {"resolution": 1, "connectivity": connectivity},
            "start": {"x": 0.5, "y": 0.5, "z": 1.0},
            "altitude": {"min": 1, "max": float(rng.choice([3, 4])), "resolution": 1},
            "obstacles": obstacles, "regions": regions}


def _grid(data: dict, formula: str, diagonal: bool = False):
    ws = workspace_from_dict(data, "<grid3d>")
    polarity = spot_tool.polarities(spot_tool.parse_formula(formula))
    return ws, build_grid3d(ws, False, polarity, diagonal=diagonal)


def _steps(connectivity: int, diagonal: bool) -> list[tuple[int, int, int]]:
    """The voxel moves: the plane's and straight up and down, or the 26-neighbourhood."""
    every = [(di, dj, dk) for di, dj, dk in itertools.product((-1, 0, 1), repeat=3)
             if connectivity == 8 or abs(di) + abs(dj) <= 1]
    return [(di, dj, dk) for di, dj, dk in every if diagonal or dk == 0 or (di, dj) == (0, 0)]


def _brute_cost(grid, formula: str, alpha: float, steps) -> float | None:
    """The optimal lasso cost over the voxel graph x Spot's automaton, by networkx."""
    aut = oracle.translate(formula)
    nx_, ny_, nz = grid.nx, grid.ny, grid.nz
    dz = grid.layers[1] - grid.layers[0]
    res = grid.resolution
    acc = {q for q in range(aut.num_states()) if aut.state_is_accepting(q)}
    g = nx.DiGraph()
    for k, j, i in itertools.product(range(nz), range(ny_), range(nx_)):
        v = (k * ny_ + j) * nx_ + i
        label = grid.label_sets[int(grid.label_ids[v])]
        letter = oracle.letter_bdd(aut, label)
        for q in range(aut.num_states()):
            for e in aut.out(q):
                if not oracle.guard_holds(e.cond, letter):
                    continue
                for di, dj, dk in steps:
                    ii, jj, kk = i + di, j + dj, k + dk
                    if 0 <= ii < nx_ and 0 <= jj < ny_ and 0 <= kk < nz:
                        w = math.sqrt((di * res) ** 2 + (dj * res) ** 2 + (dk * dz) ** 2)
                        g.add_edge((v, q), ((kk * ny_ + jj) * nx_ + ii, e.dst), weight=w)
    init = (grid.start, aut.get_init_state_number())
    if init not in g:
        return None
    dist = nx.single_source_dijkstra_path_length(g, init)
    best = None
    for (v, q), d in dist.items():
        if q not in acc:
            continue
        back = nx.single_source_dijkstra_path_length(g, (v, q))
        cyc = min((back[p] + g[p][(v, q)]["weight"] for p in g.predecessors((v, q))
                   if p in back), default=math.inf)
        if cyc < math.inf and (best is None or d + alpha * cyc < best):
            best = d + alpha * cyc
    return best


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("name", sorted(FORMULAS))
def test_costs_equal_brute_force(seed: int, name: str) -> None:
    formula = FORMULAS[name]
    diagonal, connectivity = seed % 2 == 1, 8 if seed < 2 else 4
    _, grid = _grid(_site(seed, connectivity), formula, diagonal)
    steps = _steps(connectivity, diagonal)
    assert grid.nz >= 3 and len(grid.moves) == len(steps)
    automaton = buchi(formula)
    want = _brute_cost(grid, formula, 1.0, steps)
    for backend in ("implicit", "csr", "heap"):
        lasso, _, _ = find_lasso(backend, grid, automaton, 1.0)
        got = None if lasso is None else lasso.cost
        assert (got is None) == (want is None), (backend, got, want)
        if want is not None:
            assert math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-9), (backend, got, want)


def _exact_gap(cx: float, cy: float, top: float, lo, hi) -> float:
    """The distance from the box [lo, hi] (3-D) to the vertical segment over (cx, cy)
    from the ground to ``top``."""
    gx = max(lo[0] - cx, 0.0, cx - hi[0])
    gy = max(lo[1] - cy, 0.0, cy - hi[1])
    gz = max(lo[2] - top, 0.0)
    return math.sqrt(gx * gx + gy * gy + gz * gz)


@pytest.mark.parametrize("seed", range(6))
def test_labels_conservative(seed: int) -> None:
    data = _site(seed)
    _, grid = _grid(data, FORMULAS["sequencing"])
    half, hz = grid.resolution / 2, (grid.layers[1] - grid.layers[0]) / 2
    boxes = {r["name"]: (r["rect"]["min"], r["rect"]["max"], r["z"]) for r in data["regions"]}
    for v in range(grid.num_cells):
        if v == grid.start:
            continue  # labelled by the start and its centre, as on the plane
        x, y, z = grid.points([v])[0]
        lo, hi = (x - half, y - half, z - hz), (x + half, y + half, z + hz)
        label = grid.label_sets[int(grid.label_ids[v])]
        for ob in data["obstacles"]:
            gap = _exact_gap(*ob["center"], ob["height"], lo, hi)
            if gap < ob["safety_radius"] - 1e-9:
                assert ob["name"] in label and "obs" in label, (v, ob, gap)
            if gap > ob["safety_radius"] + grid.resolution + 1e-9 and ob["name"] in label:
                pytest.fail(f"voxel {v} is {gap} m from {ob['name']} but labelled by it")
        for name, (bmin, bmax, (z0, z1)) in boxes.items():
            if name in label:
                assert bmin[0] <= lo[0] and hi[0] <= bmax[0] and bmin[1] <= lo[1]
                assert hi[1] <= bmax[1] and z0 <= lo[2] and hi[2] <= z1, (v, name)


@pytest.mark.parametrize("connectivity", [4, 8])
@pytest.mark.parametrize("diagonal", [False, True])
def test_moves(connectivity: int, diagonal: bool) -> None:
    moves, dk = moves3d(connectivity, 2.0, 3.0, diagonal)
    steps = [(di, dj, k) for (di, dj, _), k in zip(moves, dk)]
    assert sorted(steps) == sorted(_steps(connectivity, diagonal)) and len(set(steps)) == len(steps)
    for (di, dj, w), k in zip(moves, dk):
        assert math.isclose(w, math.sqrt((2 * di) ** 2 + (2 * dj) ** 2 + (3 * k) ** 2))
    assert moves[0] == (0, 0, 0.0) and dk[0] == 0


def test_corridor_band_voxels_lie_inside() -> None:
    """A corridor along a sagging conductor (its band follows the catenary): every voxel
    labelled with it has its corners and centre inside the region (region_depth >= 0), and
    some voxels are."""
    from ltlplan.geometry.solids import region_depth

    data = {"bounds": {"x": [0, 20], "y": [0, 8]}, "grid": {"resolution": 0.5},
            "start": {"x": 1, "y": 1, "z": 10},
            "altitude": {"min": 8, "max": 16, "resolution": 0.25},
            "lines": [{"name": "l", "points": [[0, 4], [20, 4]], "clearance": 1,
                       "heights": [12, 12], "sag": 2, "crossing": "allowed"}],
            "inspections": [{"name": "span", "line": "l", "from": 0.1, "to": 0.9,
                             "standoff": 2.5, "side": "right", "width": 2, "offset": 1}]}
    ws = workspace_from_dict(data, "<corridor>")
    grid = build_grid3d(ws, False, {"span": 1, "obs": -1})
    region = next(r for r in ws.regions if r.name == "span")
    ids = [k for k, s in enumerate(grid.label_sets) if "span" in s]
    held = np.flatnonzero(np.isin(grid.label_ids, ids))
    assert len(held) > 0
    half, hz = grid.resolution / 2, (grid.layers[1] - grid.layers[0]) / 2
    centres = grid.points(held)
    corners = np.array(list(itertools.product((-half, half), (-half, half), (-hz, hz))))
    pts = (centres[:, None, :] + corners[None, :, :]).reshape(-1, 3)
    assert region_depth(region, pts).min() >= -1e-9
    assert region_depth(region, centres).min() >= 0


@pytest.mark.parametrize("width", [0.8, 1.2])
def test_held_band_holds_the_corridor_at_every_column(width: float) -> None:
    """A corridor band thinner than the site's layers (1 m apart): at the layers as given
    some columns of the corridor's plan hold no voxel of it tube deep; at the layers
    held_band picks (the plane unchanged) every such column holds one, and the voxels held
    at neighbouring columns are joined by moves (the staircase connects), checked here by
    a breadth-first walk over the held voxels with the grid's own moves."""
    from dataclasses import replace

    from ltlplan.transys.grid3d import held_band

    data = {"bounds": {"x": [0, 20], "y": [0, 8]}, "grid": {"resolution": 0.25},
            "start": {"x": 1, "y": 1, "z": 10},
            "altitude": {"min": 8, "max": 16, "resolution": 1.0},
            "lines": [{"name": "l", "points": [[0, 4], [20, 4]], "clearance": 1,
                       "heights": [12, 12], "sag": 2, "crossing": "allowed"}],
            "inspections": [{"name": "span", "line": "l", "from": 0.1, "to": 0.9,
                             "standoff": 2.5, "side": "right", "width": width,
                             "offset": 1}]}
    ws = workspace_from_dict(data, "<corridor>")
    tube, polarity = 0.1, {"span": 1, "obs": -1}

    def held_voxels(w):
        grid = build_grid3d(w, False, polarity, tube=tube)
        ids = [k for k, s in enumerate(grid.label_sets) if "span" in s]
        return grid, np.flatnonzero(np.isin(grid.label_ids, ids))

    band = held_band(ws, tube, polarity)
    assert band.resolution < ws.band.resolution and band.min == ws.band.min
    coarse_grid, coarse = held_voxels(ws)
    grid, held = held_voxels(replace(ws, altitude_band=band))
    assert (grid.nx, grid.ny) == (coarse_grid.nx, coarse_grid.ny)
    n = grid.nx * grid.ny
    # the corridor's plan columns: those that hold it at some altitude at the finest layers
    finest = replace(ws, altitude_band=type(band)(band.min, band.max, band.resolution / 8))
    _, fine = held_voxels(finest)
    columns = set((fine % n).tolist())
    assert columns - set((coarse % n).tolist())  # the coarse layers miss some
    assert columns <= set((held % n).tolist())
    # one piece: from any held voxel every other by the grid's moves among held voxels
    nx_ = grid.nx
    keep = set(held.tolist())
    seen, todo = {held[0]}, [int(held[0])]
    while todo:
        v = todo.pop()
        k, c = divmod(v, n)
        i, j = c % nx_, c // nx_
        for (di, dj, _), dk in zip(grid.moves, grid.move_dk):
            w = (k + dk) * n + (j + dj) * nx_ + (i + di)
            if 0 <= i + di < nx_ and w in keep and w not in seen:
                seen.add(w)
                todo.append(w)
    assert seen == keep

"""What a plan will cost in memory, answered before anything is allocated.

Two search backends (:mod:`ltlplan.synth.search`), and the planner picks by size
(:data:`IMPLICIT_FROM`, :func:`ltlplan.planning.attempt.backend_for`). The CSR product of a
grid of ``cells`` cells and an automaton of ``Q`` states has up to ``cells * Q`` states and,
per state, one edge per grid move (and the hover) for each enabled automaton edge; the lasso
search holds the matrix, its transpose and a few arrays per state (an upper bound fitted to
``bench/bench_plan.py``'s measurements: 10^6 cells, Q = 4, about 0.9 GiB). The compiled
search over the implicit product stores nothing per edge: the grid's label ids and a few
arrays per state (:func:`ltlplan.synth.implicit.state_bytes`). The relaxed search of the
"possibly feasible" test (the lexicographic backend, margin length first) always builds the
CSR product.
"""

from __future__ import annotations

import math
import os
from fractions import Fraction

from ltlplan.exceptions import InputError
from ltlplan.workspace import Workspace

_BYTES_PER_CELL = 64  # labels, centres and masks of the grid
_BYTES_PER_EDGE = 24  # CSR index and weight, twice (the reversed graph of the cycle bounds)
_BYTES_PER_STATE = 32  # distances and predecessors of the searches
#: label ids (int32), the search's copy of them, the marks of label unions and of the mask
_IMPLICIT_BYTES_PER_CELL = 16
#: an inspection's edge arrays (:class:`~ltlplan.synth.sorties.InspectionGraph`: target,
#: metres, seconds, Wh, quanta, weight, action, margin, 8 bytes each)
_INSPECTION_BYTES_PER_EDGE = 64
#: the sortie search's labels per product state: seven 8-byte fields and a 32-byte heap
#: entry per label, two labels a state (measured on ``bench/bench_inspection.py``'s line:
#: 3.9 million labels for 3.5 million states; a state holds one label per Pareto-optimal
#: (objective, energy) pair, and dominated labels are pushed but few)
_LABEL_BYTES_PER_STATE = 2 * 88

#: Product states (cells x automaton states) from which the planner runs the compiled
#: implicit search: below, building the CSR product is cheaper than loading the kernels.
IMPLICIT_FROM = 1_000_000


def uses_implicit(cells: int, num_q: int, relaxed: bool = False) -> bool:
    """Return whether the planner searches ``cells`` x ``num_q`` without building the CSR
    product (never for the relaxed search, which builds it).

    >>> uses_implicit(10**6, 4), uses_implicit(10**6, 4, relaxed=True), uses_implicit(100, 4)
    (True, False, False)
    """
    return not relaxed and cells * num_q >= IMPLICIT_FROM


def _state_bytes(num_q: int, cells: int) -> int:
    # as ltlplan.synth.implicit.state_bytes (not imported: planning must not pay for numba)
    return 3 * (8 + (4 if num_q * cells < 2**31 - 1 else 8))


def estimate_bytes(cells: int, num_q: int, connectivity: int, relaxed: bool = False,
                   inspection: bool = False) -> int:
    """Return the estimated peak memory of planning on ``cells`` cells (bytes), by the
    search the planner will use there (:func:`uses_implicit`); an ``inspection`` (issue 21)
    always builds the CSR product and adds its per-edge costs and the labels of the sortie
    search (:data:`_INSPECTION_BYTES_PER_EDGE`, :data:`_LABEL_BYTES_PER_STATE`).

    >>> round(estimate_bytes(10**6, 4, 8, relaxed=True) / 2**30, 2)  # CSR
    0.98
    >>> round(estimate_bytes(10**6, 4, 8) / 2**30, 2)  # implicit
    0.15
    >>> round(estimate_bytes(10**6, 4, 8, inspection=True) / 2**30, 2)  # and the sorties'
    3.78
    """
    states = cells * num_q
    if inspection:
        return (estimate_bytes(cells, num_q, connectivity, True)
                + states * (connectivity + 1) * _INSPECTION_BYTES_PER_EDGE
                + states * _LABEL_BYTES_PER_STATE)
    if uses_implicit(cells, num_q, relaxed):
        return cells * _IMPLICIT_BYTES_PER_CELL + states * _state_bytes(num_q, cells)
    return (cells * _BYTES_PER_CELL + states * (connectivity + 1) * _BYTES_PER_EDGE
            + states * _BYTES_PER_STATE)


def available_bytes() -> int:
    """Return the memory this machine can give now (MemAvailable), else its physical size."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 2**63 - 1


def _layers(ws: Workspace) -> int:
    """The altitude layers of a 3-D site's grid (1 on a 2-D site)."""
    return len(ws.band.layers) if ws.is_3d else 1


def _layer_words(ws: Workspace) -> str:
    layers = _layers(ws)
    return f" x {layers} layers" if layers > 1 else ""


def _common_divisor(a: float, b: float) -> Fraction:
    fa, fb = Fraction(a).limit_denominator(10**6), Fraction(b).limit_denominator(10**6)
    return Fraction(math.gcd(fa.numerator * fb.denominator, fb.numerator * fa.denominator),
                    fa.denominator * fb.denominator)


def finest_fitting_resolution(ws: Workspace, num_q: int, budget: int,
                              relaxed: bool = False, inspection: bool = False
                              ) -> float | None:
    """Return the finest resolution that divides both extents of the bounds and whose plan
    fits in ``budget`` bytes, or None when not even the coarsest such grid fits.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 100], "y": [0, 40]},
    ...     "grid": {"resolution": 0.001}, "start": {"x": 0.5, "y": 0.5}})
    >>> finest_fitting_resolution(ws, 2, 10**9)  # 10^7 cells, the implicit search
    0.02
    >>> finest_fitting_resolution(ws, 2, 10**9, relaxed=True)  # the CSR product
    0.05
    """
    xmin, ymin, xmax, ymax = ws.bounds
    ex, ey = xmax - xmin, ymax - ymin

    def fits(res: float) -> bool:
        cells = round(ex / res) * round(ey / res) * _layers(ws)
        return estimate_bytes(cells, num_q, ws.connectivity, relaxed, inspection) <= budget

    def divides(res: float) -> bool:
        return all(abs(e / res - round(e / res)) < 1e-9 * max(1.0, e / res) for e in (ex, ey))

    # no finer than the cheaper search's bytes per cell allow
    per_cell = (estimate_bytes(1, num_q, ws.connectivity, inspection=True) if inspection
                else min(estimate_bytes(1, num_q, ws.connectivity, True),
                         _IMPLICIT_BYTES_PER_CELL + num_q * _state_bytes(num_q, 1)))
    finest = math.sqrt(ex * ey * _layers(ws) * per_cell / budget)
    # a round number (1, 2, 2.5 or 5 times a power of ten) when one divides the bounds
    for exponent in range(math.floor(math.log10(finest)), math.ceil(math.log10(max(ex, ey))) + 1):
        for mantissa in (1.0, 2.0, 2.5, 5.0):
            res = float(f"{mantissa}e{exponent}")
            if res >= finest and divides(res) and fits(res):
                return res
    g = _common_divisor(ex, ey)
    for k in range(max(1, math.floor(float(g) / finest)), 0, -1):
        if fits(float(g / k)):
            return float(g / k)
    return None


#: Product states (cells x automaton states) a plan answers in seconds (measured: 10^6
#: cells x 2 states, 4 to 8 s for ``plan`` on a shared 2-core machine): the size the memory
#: guard offers, since the finest grid memory allows can take many minutes.
QUICK_STATES = 4_000_000


def csr_moves(ws: Workspace, num_q: int, relaxed: bool = False) -> int:
    """Return the ``connectivity`` :func:`estimate_bytes` prices the CSR product of ``ws``
    by: the plane's own, but on a 3-D site's relaxed search (the CSR product of millions
    of voxels) the voxel moves (the plane's, up, down and the hover) times one edge per
    automaton state each, a bound (a voxel product's edges per state exceed the plane fit's
    several times: 236 M edges for 7.4 M states on bench_fly3d's thin corridor).

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 2], "y": [0, 2]},
    ...     "grid": {"resolution": 1}, "start": {"x": 0.5, "y": 0.5, "z": 1},
    ...     "altitude": {"min": 1, "max": 3, "resolution": 1}})
    >>> csr_moves(ws, 4), csr_moves(ws, 4, relaxed=True)
    (8, 43)
    """
    if relaxed and _layers(ws) > 1:
        return (ws.connectivity + 3) * num_q - 1
    return ws.connectivity


def check_resources(ws: Workspace, num_q: int, max_memory: int | None = None,
                    relaxed: bool = False, inspection: bool = False) -> None:
    """Raise InputError, naming the grid and a resolution that fits and plans in seconds
    (:data:`QUICK_STATES`), when planning ``ws`` with an automaton of ``num_q`` states needs
    more memory than there is (by the search the planner uses there; ``relaxed``: the
    relaxed search's CSR product; ``inspection``: the product with actions, its costs and
    the sortie search's labels)."""
    nx, ny = ws.shape
    cells = nx * ny * _layers(ws)  # a 3-D site's voxels
    need = estimate_bytes(cells, num_q, csr_moves(ws, num_q, relaxed), relaxed, inspection)
    budget = available_bytes() if max_memory is None else max_memory
    if need <= budget:
        return
    quick_bytes = estimate_bytes(max(1, QUICK_STATES // num_q), num_q, ws.connectivity, relaxed,
                                 inspection)
    fit = finest_fitting_resolution(ws, num_q, budget, relaxed, inspection)
    quick = finest_fitting_resolution(ws, num_q, min(budget, quick_bytes), relaxed,
                                      inspection) or fit
    if fit is None:
        advice = "no resolution that divides the bounds fits"
    else:
        qx, qy = (round(e / quick) for e in (ws.bounds[2] - ws.bounds[0],
                                             ws.bounds[3] - ws.bounds[1]))
        finest = f"; the finest that fits is {fit:g}" if fit < quick else ""
        advice = (f"grid.resolution {quick:g} fits and plans in seconds ({qx} x {qy} cells"
                  f"{finest})")
    raise InputError(
        f"{ws.path}: grid.resolution: {nx} x {ny}{_layer_words(ws)} = {cells:.3g} cells need about "
        f"{need / 2**30:.3g} GiB to plan with an automaton of {num_q} states, more than the "
        f"{budget / 2**30:.3g} GiB available; {advice} (or set --max-memory)")

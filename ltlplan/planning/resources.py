"""What a plan will cost in memory, answered before anything is allocated.

The product of a grid of ``cells`` cells and an automaton of ``Q`` states has up to
``cells * Q`` states and, per state, one edge per grid move (and the hover) for each enabled
automaton edge; the lasso search holds the matrix, its transpose and a few arrays per state.
The estimate is an upper bound fitted to ``bench/bench_plan.py``'s measurements (10^6 cells,
Q = 4: about 0.9 GiB).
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


def estimate_bytes(cells: int, num_q: int, connectivity: int) -> int:
    """Return the estimated peak memory of planning on ``cells`` cells (bytes).

    >>> round(estimate_bytes(10**6, 4, 8) / 2**30, 2)
    0.98
    """
    states = cells * num_q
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


def _common_divisor(a: float, b: float) -> Fraction:
    fa, fb = Fraction(a).limit_denominator(10**6), Fraction(b).limit_denominator(10**6)
    return Fraction(math.gcd(fa.numerator * fb.denominator, fb.numerator * fa.denominator),
                    fa.denominator * fb.denominator)


def finest_fitting_resolution(ws: Workspace, num_q: int, budget: int) -> float | None:
    """Return the finest resolution that divides both extents of the bounds and whose plan
    fits in ``budget`` bytes, or None when not even the coarsest such grid fits.

    >>> from ltlplan.workspace import workspace_from_dict
    >>> ws = workspace_from_dict({"bounds": {"x": [0, 10], "y": [0, 4]},
    ...     "grid": {"resolution": 0.001}, "start": {"x": 0.5, "y": 0.5}})
    >>> finest_fitting_resolution(ws, 2, 10**8)
    0.02
    """
    xmin, ymin, xmax, ymax = ws.bounds
    ex, ey = xmax - xmin, ymax - ymin

    def fits(res: float) -> bool:
        cells = round(ex / res) * round(ey / res)
        return estimate_bytes(cells, num_q, ws.connectivity) <= budget

    def divides(res: float) -> bool:
        return all(abs(e / res - round(e / res)) < 1e-9 * max(1.0, e / res) for e in (ex, ey))

    finest = math.sqrt(ex * ey * estimate_bytes(1, num_q, ws.connectivity) / budget)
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


def check_resources(ws: Workspace, num_q: int, max_memory: int | None = None) -> None:
    """Raise InputError, naming the grid and the resolution that would fit, when planning
    ``ws`` with an automaton of ``num_q`` states needs more memory than there is."""
    nx, ny = ws.shape
    cells = nx * ny
    need = estimate_bytes(cells, num_q, ws.connectivity)
    budget = available_bytes() if max_memory is None else max_memory
    if need <= budget:
        return
    fit = finest_fitting_resolution(ws, num_q, budget)
    advice = (f"grid.resolution {fit:g} fits" if fit is not None
              else "no resolution that divides the bounds fits")
    raise InputError(
        f"{ws.path}: grid.resolution: {nx} x {ny} = {cells:.3g} cells need about "
        f"{need / 2**30:.3g} GiB to plan with an automaton of {num_q} states, more than the "
        f"{budget / 2**30:.3g} GiB available; {advice} (or set --max-memory)")

"""Semi-global matching (Hirschmüller): path-wise aggregation of the cost volume."""

from __future__ import annotations

import numba as nb
import numpy as np

from energy_stereo.energy import Problem
from energy_stereo.errors import OptionError

from ._base import Outcome, Run, register
from ._chain import kernel_args, min_convolve_from, min_convolve_window, window_reach

#: Path directions ``(dy, dx)``: 4 paths, then the diagonals (8), then the knight moves (16).
PATHS = (
    (0, 1),
    (0, -1),
    (1, 0),
    (-1, 0),
    (1, 1),
    (-1, -1),
    (1, -1),
    (-1, 1),
    (1, 2),
    (-1, -2),
    (2, 1),
    (-2, -1),
    (1, -2),
    (-1, 2),
    (2, -1),
    (-2, 1),
)


def _step_costs(problem: Problem, dy: int, dx: int) -> np.ndarray:
    """``lambda * w`` of the step into each pixel along ``(dy, dx)`` (H, W), float32.

    Steps along a grid direction use that edge's weight; steps the grid has no edge for (the
    diagonals of a 4-connected grid, the knight moves) weigh 1.
    """
    height, width = problem.shape
    out = np.full((height, width), float(problem.lam), dtype=np.float32)
    for (ey, ex), weight in zip(problem.directions, problem.weights):
        sign = 1 if (dy, dx) == (ey, ex) else -1 if (dy, dx) == (-ey, -ex) else 0
        if not sign:
            continue
        w = weight.astype(np.float32) * np.float32(problem.lam)
        # edge (y, x) -> (y + ey, x + ex) with weight[y, x - max(0, -ex)]
        ys, xs = np.mgrid[0 : height - ey, max(0, -ex) : width - max(0, ex)]
        if sign > 0:  # the step arrives at the edge's second end
            out[ys + ey, xs + ex] = w
        else:
            out[ys, xs] = w
    return out


def aggregate(problem: Problem, paths: int = 8) -> np.ndarray:
    """The SGM volume ``S(p, d) = sum_r L_r(p, d)`` (float32, shape ``(H, W, L)``).

    ``L_r(p, d) = C(p, d) + min_d' (L_r(p - r, d') + c_p V(d', d)) - min_k L_r(p - r, k)`` along
    each path ``r``, with ``C`` the problem's data costs, ``V`` its pairwise term and ``c_p =
    lambda w`` the step's weight: with ``V(1) = P1`` and ``V(d) = P2`` beyond, Hirschmüller's
    recursion; any V family works (O(L) per step for the distance-based ones).
    """
    if paths not in (4, 8, 16):
        raise OptionError(f"paths must be 4, 8 or 16, got {paths!r}")
    if not problem.is_grid:
        raise OptionError("semi-global matching needs a grid problem")
    kind, trunc, table = kernel_args(problem)
    table = np.ascontiguousarray(table, dtype=np.float32)
    reach = window_reach(problem)
    cap = np.float32(1.0 if problem.smoothness.kind == "potts" else table.max())
    cost = np.ascontiguousarray(problem.unary, dtype=np.float32)
    total = np.zeros_like(cost)
    scratch = np.empty_like(cost)
    for dy, dx in PATHS[:paths]:
        _path(
            cost,
            dy,
            dx,
            _step_costs(problem, dy, dx),
            kind,
            np.float32(trunc),
            table,
            reach,
            cap,
            scratch,
            total,
        )
    return total


@nb.njit(cache=True, parallel=True)
def _path(cost, dy, dx, step, kind, trunc, table, reach, cap, lr, total):  # pragma: no cover - compiled
    """Aggregate along ``(dy, dx)`` into ``lr`` and add it to ``total``."""
    height, width, n = cost.shape
    n_chunks = 16
    if dy == 0:
        for y in nb.prange(height):
            _run_line(cost, lr, total, step, y, dx, width, kind, trunc, table, reach, cap)
        return
    y_order = range(height) if dy > 0 else range(height - 1, -1, -1)
    for y in y_order:
        for chunk in nb.prange(n_chunks):
            out = np.empty(n, dtype=cost.dtype)
            v = np.empty(n, dtype=np.int64)
            z = np.empty(n + 1)
            x0 = chunk * width // n_chunks
            x1 = (chunk + 1) * width // n_chunks
            py = y - dy
            for x in range(x0, x1):
                px = x - dx
                if py < 0 or py >= height or px < 0 or px >= width:
                    for d in range(n):
                        lr[y, x, d] = cost[y, x, d]
                        total[y, x, d] += cost[y, x, d]
                    continue
                _step(cost, lr, total, step[y, x], y, x, py, px, kind, trunc, table, reach, cap, out, v, z)


@nb.njit(cache=True)
def _run_line(cost, lr, total, step, y, dx, width, kind, trunc, table, reach, cap):  # pragma: no cover
    n = cost.shape[2]
    out = np.empty(n, dtype=cost.dtype)
    v = np.empty(n, dtype=np.int64)
    z = np.empty(n + 1)
    start = 0 if dx > 0 else width - 1
    for d in range(n):
        lr[y, start, d] = cost[y, start, d]
        total[y, start, d] += cost[y, start, d]
    for s in range(1, width):
        x = start + s * dx
        _step(cost, lr, total, step[y, x], y, x, y, x - dx, kind, trunc, table, reach, cap, out, v, z)


@nb.njit(cache=True)
def _step(cost, lr, total, c, y, x, py, px, kind, trunc, table, reach, cap, out, v, z):  # pragma: no cover
    n = cost.shape[2]
    prev = lr[py, px]
    lowest = prev[0]
    for d in range(1, n):
        if prev[d] < lowest:
            lowest = prev[d]
    if reach >= 0:
        min_convolve_window(prev, lowest, c, cap, table[0], reach, out)
    else:
        min_convolve_from(prev, lowest, c, kind, trunc, table, out, v, z)
    for d in range(n):
        val = cost[y, x, d] + out[d] - lowest
        lr[y, x, d] = val
        total[y, x, d] += val


@register("sgm", init=None, grid_only=True)
def semi_global_matching(problem: Problem, labels: None, run: Run, *, paths: int = 8) -> Outcome:
    """Semi-global matching: the minimum of the sum of ``paths`` one-dimensional path costs.

    Each pixel takes ``argmin_d S(p, d)`` of :func:`aggregate` (ties to the lowest label). The
    path recursion uses the problem's own pairwise term and weights, so on an SGM-style energy
    (``V(1) = P1``, ``V(d > 1) = P2``, weights lowering the penalty across image edges) it is
    Hirschmüller's method, and on any other energy the same approximation. SGM minimises the
    aggregated path costs, not the MRF energy; the result's energy is the problem's energy of
    its labels, as for every solver. Rows (or the pixels of a row, for the vertical and
    diagonal paths) run in parallel.

    Parameters
    ----------
    paths : {4, 8, 16}
        Horizontal and vertical paths; plus the diagonals; plus the knight moves.

    References
    ----------
    H. Hirschmüller, "Stereo Processing by Semiglobal Matching and Mutual Information", IEEE
    TPAMI 30(2), 2008.
    """
    total = aggregate(problem, paths)
    out = np.argmin(total, axis=-1).astype(np.int64)
    run.record(1, out)
    return Outcome(out, status="done", iterations=1, message=f"semi-global matching over {paths} paths")

"""Compiled inner loops of the matching costs (numba); validated wrappers live in ``costs``."""

from __future__ import annotations

import numba as nb


@nb.njit(cache=True, parallel=True)
def shifted_cost(
    left, right, lo1, hi1, lo2, hi2, disparities, metric, fill, truncation, has_truncation, clamp, out
):  # pragma: no cover - compiled
    """``out[y, x, k]`` = cost of left ``(x, y)`` against right ``(x - d_k, y)``.

    metric: 0 absolute, 1 squared, 2 Birchfield-Tomasi, 3 Birchfield-Tomasi squared.
    Channels are summed. Where ``x - d`` leaves the image: ``fill``, or the nearest column
    with ``clamp``. Then ``min(cost, truncation)``.
    """
    height, width, channels = left.shape
    n_disp = disparities.shape[0]
    for y in nb.prange(height):
        for x in range(width):
            for k in range(n_disp):
                xr = x - disparities[k]
                if xr < 0 or xr >= width:
                    if not clamp:
                        cost = fill
                        if has_truncation and cost > truncation:
                            cost = truncation
                        out[y, x, k] = cost
                        continue
                    xr = 0 if xr < 0 else width - 1
                cost = fill - fill
                for c in range(channels):
                    a = left[y, x, c]
                    b = right[y, xr, c]
                    if metric == 0:
                        v = a - b if a >= b else b - a
                    elif metric == 1:
                        v = (a - b) * (a - b)
                    else:
                        d12 = a - hi2[y, xr, c]
                        t = lo2[y, xr, c] - a
                        if t > d12:
                            d12 = t
                        d21 = b - hi1[y, x, c]
                        t = lo1[y, x, c] - b
                        if t > d21:
                            d21 = t
                        v = d12 if d12 < d21 else d21
                        if v < 0:
                            v = v - v
                        if metric == 3:
                            v = v * v
                    cost += v
                if has_truncation and cost > truncation:
                    cost = truncation
                out[y, x, k] = cost

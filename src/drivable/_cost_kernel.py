"""The cost layers in one compiled pass over the grid (numba, cached on disk): each cell's
largest height step to a drivable 8-neighbour, and its graded cost (:mod:`drivable.cost`).
``tests/test_cost.py`` holds it to the numpy definition there."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def cost_kernel(
    labels, ground, slope, drivable_code, obstacle_code, max_slope, max_step, free, exponent
):  # pragma: no cover - compiled
    """``step [H, W]`` (NaN: no ground or no drivable neighbour) and ``cost [H, W]``
    (float32: -1, 0-99, 100) for ``labels`` and the PCA's ``ground`` and ``slope`` (deg)."""
    h, w = labels.shape
    step = np.full((h, w), np.nan, np.float32)
    cost = np.full((h, w), -1.0, np.float32)
    for r in range(h):
        for c in range(w):
            g = ground[r, c]
            if np.isfinite(g):
                best = -1.0
                for dr in range(-1, 2):
                    rr = r + dr
                    if rr < 0 or rr >= h:
                        continue
                    for dc in range(-1, 2):
                        cc = c + dc
                        if (dr == 0 and dc == 0) or cc < 0 or cc >= w:
                            continue
                        o = ground[rr, cc]
                        if labels[rr, cc] == drivable_code and np.isfinite(o):
                            best = max(best, abs(g - o))
                if best >= 0.0:
                    step[r, c] = best
            lab = labels[r, c]
            if lab == obstacle_code:
                cost[r, c] = 100.0
            elif lab == drivable_code:
                share = 0.0
                s = slope[r, c]
                if np.isfinite(s):
                    share = max(share, s / max_slope)
                if np.isfinite(step[r, c]):
                    share = max(share, step[r, c] / max_step)
                if share <= free:
                    cost[r, c] = 0.0
                else:
                    x = min(max((share - free) / (1.0 - free), 0.0), 1.0) ** exponent
                    cost[r, c] = min(1.0 + np.rint(98.0 * x), 99.0)
    return step, cost

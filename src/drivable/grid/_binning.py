"""Compiled kernels of the grid-statistics stage (numba, cached on disk): range masks,
one-pass binning with per-cell moments, and summed-area tables."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def range_masks_kernel(points, sx, sy, sz, max_range, min_range):  # pragma: no cover - compiled
    n = points.shape[0]
    in_range = np.empty(n, np.bool_)
    use = np.empty(n, np.bool_)
    lo_x, lo_y, hi_x, hi_y = np.inf, np.inf, -np.inf, -np.inf
    r2max, r2min = max_range * max_range, min_range * min_range
    for i in range(n):
        dx, dy, dz = points[i, 0] - sx, points[i, 1] - sy, points[i, 2] - sz
        d2 = dx * dx + dy * dy
        inside = d2 <= r2max
        in_range[i] = inside
        u = inside and (d2 + dz * dz >= r2min)
        use[i] = u
        if u:
            lo_x = min(lo_x, points[i, 0])
            hi_x = max(hi_x, points[i, 0])
            lo_y = min(lo_y, points[i, 1])
            hi_y = max(hi_y, points[i, 1])
    return in_range, use, lo_x, lo_y, hi_x, hi_y


@njit(cache=True, nogil=True)
def bin_and_accumulate_kernel(points, use, x0, y0, res, h, w, origin):  # pragma: no cover
    n = points.shape[0]
    cell = np.empty(n, np.int32)  # 4 B a point; grids stay far below 2^31 cells
    moments = np.zeros((h * w, 10))
    z_min = np.full(h * w, np.inf)
    z_max = np.full(h * w, -np.inf)
    for i in range(n):
        col = int(np.floor((points[i, 0] - x0) / res))
        row = int(np.floor((points[i, 1] - y0) / res))
        if not use[i] or row < 0 or row >= h or col < 0 or col >= w:
            cell[i] = -1
            continue
        c = row * w + col
        cell[i] = c
        xi = points[i, 0] - origin[0]
        yi = points[i, 1] - origin[1]
        zi = points[i, 2] - origin[2]
        moments[c, 0] += 1.0
        moments[c, 1] += xi
        moments[c, 2] += yi
        moments[c, 3] += zi
        moments[c, 4] += xi * xi
        moments[c, 5] += xi * yi
        moments[c, 6] += xi * zi
        moments[c, 7] += yi * yi
        moments[c, 8] += yi * zi
        moments[c, 9] += zi * zi
        if zi < z_min[c]:
            z_min[c] = zi
        if zi > z_max[c]:
            z_max[c] = zi
    return cell, moments, z_min, z_max


@njit(cache=True, nogil=True)
def summed_area_kernel(layers):  # pragma: no cover - compiled
    h, w, k = layers.shape  # layer index innermost: contiguous
    sat = np.zeros((h + 1, w + 1, k))
    run = np.zeros(k)
    for r in range(h):
        run[:] = 0.0
        for c in range(w):
            for m in range(k):
                run[m] += layers[r, c, m]
                sat[r + 1, c + 1, m] = sat[r, c + 1, m] + run[m]
    return sat

"""Compiled kernels of the grid-statistics stage (numba, cached on disk): range masks, cell
indices, per-cell moments and summed-area tables, each over a range of points, cells, rows
or columns so that :mod:`drivable._threads` can run pieces at once with the serial sums."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def range_masks_kernel(points, sx, sy, sz, max_range, min_range, in_range, use):  # pragma: no cover
    n = points.shape[0]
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
    return lo_x, lo_y, hi_x, hi_y


@njit(cache=True, nogil=True)
def cell_index_kernel(points, use, cell, x0, y0, res, h, w):  # pragma: no cover - compiled
    """Each point's flat cell index into ``cell`` (-1: not used, or outside the grid)."""
    for i in range(points.shape[0]):
        col = int(np.floor((points[i, 0] - x0) / res))
        row = int(np.floor((points[i, 1] - y0) / res))
        if not use[i] or row < 0 or row >= h or col < 0 or col >= w:
            cell[i] = -1
        else:
            cell[i] = row * w + col


@njit(cache=True, nogil=True)
def accumulate_kernel(points, cell, origin, moments, z_min, z_max, c_start, c_stop):
    """Add the moments about ``origin`` (count, sums of x, y, z and of their products) and
    the height range of the points whose cell lies in ``[c_start, c_stop)``, in the points'
    order: each band of cells is summed exactly as one pass over all would sum it."""
    for i in range(cell.shape[0]):
        c = cell[i]
        if c < c_start or c >= c_stop:
            continue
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


@njit(cache=True, nogil=True)
def row_prefix_kernel(layers, sat, r_start, r_stop):  # pragma: no cover - compiled
    """Running sums along each row of ``layers [H, W, K]`` for rows ``[r_start, r_stop)``,
    into ``sat[r + 1, c + 1]``."""
    w, k = layers.shape[1], layers.shape[2]
    run = np.zeros(k)
    for r in range(r_start, r_stop):
        run[:] = 0.0
        for c in range(w):
            for m in range(k):
                run[m] += layers[r, c, m]
                sat[r + 1, c + 1, m] = run[m]


@njit(cache=True, nogil=True)
def column_prefix_kernel(sat, c_start, c_stop):  # pragma: no cover - compiled
    """Then down each column ``[c_start, c_stop)`` of ``sat``: the summed-area table, each
    entry the sum one pass row by row would make."""
    h1, k = sat.shape[0], sat.shape[2]
    for r in range(1, h1):
        for c in range(c_start + 1, c_stop + 1):
            for m in range(k):
                sat[r, c, m] = sat[r - 1, c, m] + sat[r, c, m]


@njit(cache=True, nogil=True)
def finish_cells_kernel(moments, z_min, z_max, z_origin):  # pragma: no cover - compiled
    """The height range into the data frame (NaN where a cell is empty), and the count
    layer ``[cells]`` as an array of its own."""
    count = np.empty(moments.shape[0])
    for c in range(moments.shape[0]):
        n = moments[c, 0]
        count[c] = n
        if n == 0:
            z_min[c], z_max[c] = np.nan, np.nan
        else:
            z_min[c] += z_origin
            z_max[c] += z_origin
    return count


@njit(cache=True, nogil=True)
def summed_area_kernel(layers):  # pragma: no cover - compiled
    """Summed-area tables ``[H + 1, W + 1, K]`` in one pass: each entry is the one above
    plus the running sum along its row, the sums :func:`row_prefix_kernel` and
    :func:`column_prefix_kernel` make, in their order."""
    h, w, k = layers.shape
    sat = np.empty((h + 1, w + 1, k))
    sat[0] = 0.0
    run = np.zeros(k)
    for r in range(h):
        sat[r + 1, 0] = 0.0
        run[:] = 0.0
        for c in range(w):
            for m in range(k):
                run[m] += layers[r, c, m]
                sat[r + 1, c + 1, m] = sat[r, c + 1, m] + run[m]
    return sat


@njit(cache=True, nogil=True)
def out_of_range_kernel(gap_x, gap_y, max_range):  # pragma: no cover - compiled
    """Cells ``[H, W]`` whose gaps to the sensor (per column ``gap_x``, per row ``gap_y``)
    make a distance beyond ``max_range``."""
    out = np.empty((gap_y.shape[0], gap_x.shape[0]), np.bool_)
    for r in range(gap_y.shape[0]):
        for c in range(gap_x.shape[0]):
            out[r, c] = np.hypot(gap_x[c], gap_y[r]) > max_range
    return out


@njit(cache=True, nogil=True)
def count_table_kernel(mask):  # pragma: no cover - compiled
    """The summed-area table ``[H + 1, W + 1]`` (int32) of a mask ``[H, W]``: how many cells
    of any rectangle are set, in four look-ups."""
    h, w = mask.shape
    table = np.empty((h + 1, w + 1), np.int32)
    table[0] = 0
    for r in range(h):
        table[r + 1, 0] = 0
        run = 0
        for c in range(w):
            run += mask[r, c]
            table[r + 1, c + 1] = table[r, c + 1] + run
    return table

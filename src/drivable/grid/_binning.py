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
def label_outside_kernel(labels, in_range, code):  # pragma: no cover - compiled
    """``labels[i] = code`` for each reading ``i`` not ``in_range``: one pass, no inverted
    mask of the readings."""
    for i in range(labels.shape[0]):
        if not in_range[i]:
            labels[i] = code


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


@njit(cache=True, nogil=True, inline="always")
def _add_point(m, xi, yi, zi, z_min, z_max, c):  # pragma: no cover - compiled
    # one point's moments (count, sums of x, y, z and of their products) into its cell's
    # row ``m`` of the table, its height into the cell's range
    m[0] += 1.0
    m[1] += xi
    m[2] += yi
    m[3] += zi
    m[4] += xi * xi
    m[5] += xi * yi
    m[6] += xi * zi
    m[7] += yi * yi
    m[8] += yi * zi
    m[9] += zi * zi
    z_min[c] = min(z_min[c], zi)
    z_max[c] = max(z_max[c], zi)


@njit(cache=True, nogil=True, inline="always")
def _height_variance(m):  # pragma: no cover - compiled
    # V_H (eq. 3.11) from a cell's moments by the shifting theorem, at least 0; NaN under two
    n = m[0]
    return max((m[9] - m[3] * m[3] / n) / (n - 1), 0.0) if n >= 2 else np.nan


@njit(cache=True, nogil=True)
def table_cells_kernel(
    points, use, cell, tcell, seen, table, z_min, z_max, x0, y0, res, h, w
):  # pragma: no cover - compiled
    """Each point's flat cell index into ``cell``, as :func:`cell_index_kernel` finds it,
    and its row in the flattened moment table ``[(H + 1) (W + 1), 10]`` into ``tcell`` (-1
    for both: not used, or outside the grid). A cell met for the first time is marked in
    ``seen`` and its moments and height range are set to their start there, so the table
    needs no filling (:func:`finish_and_sum_kernel` reads only the cells seen). Apart from
    the sums: two short passes run faster than one that finds the cell and adds into it."""
    for i in range(points.shape[0]):
        col = int(np.floor((points[i, 0] - x0) / res))
        row = int(np.floor((points[i, 1] - y0) / res))
        if not use[i] or row < 0 or row >= h or col < 0 or col >= w:
            cell[i] = -1
            tcell[i] = -1
            continue
        c = row * w + col
        t = (row + 1) * (w + 1) + col + 1
        cell[i] = c
        tcell[i] = t
        if not seen[c]:
            seen[c] = True
            for j in range(table.shape[1]):
                table[t, j] = 0.0
            z_min[c] = np.inf
            z_max[c] = -np.inf


@njit(cache=True, nogil=True)
def sum_points_kernel(points, cell, tcell, origin, table, z_min, z_max):  # pragma: no cover
    """Add the moments about ``origin`` (count, sums of x, y, z and of their products) of each
    point with a cell into its row ``tcell`` of ``table`` (``[(H + 1) (W + 1), 10]``, the
    summed-area table to be, flattened), and its height into the range ``z_min`` /
    ``z_max`` of its cell (flat), in the points' order."""
    for i in range(points.shape[0]):
        t = tcell[i]
        if t < 0:
            continue
        c = cell[i]
        xi, yi, zi = points[i, 0] - origin[0], points[i, 1] - origin[1], points[i, 2] - origin[2]
        _add_point(table[t], xi, yi, zi, z_min, z_max, c)


@njit(cache=True, nogil=True)
def bin_points_kernel(
    points, cell, origin, table, z_min, z_max, x0, y0, res, c_start, c_stop
):  # pragma: no cover - compiled
    """A band of cells' sums, for one thread of several: the moments of the points whose
    cell (given in ``cell``, :func:`cell_index_kernel`) lies in ``[c_start, c_stop)`` added
    into ``table[row + 1, col + 1]`` (``[H + 1, W + 1, 10]``) and their heights into
    ``z_min`` / ``z_max``, in the points' order: the band summed exactly as one pass over
    all would sum it. Row and column are found again from the point (two divisions cost
    less than one integer division of the flat index)."""
    for i in range(points.shape[0]):
        c = cell[i]
        if c < c_start or c >= c_stop:
            continue
        col = int(np.floor((points[i, 0] - x0) / res))
        row = int(np.floor((points[i, 1] - y0) / res))
        row, col = row + 1, col + 1
        xi, yi, zi = points[i, 0] - origin[0], points[i, 1] - origin[1], points[i, 2] - origin[2]
        _add_point(table[row, col], xi, yi, zi, z_min, z_max, c)


@njit(cache=True, nogil=True)
def row_prefix_kernel(sat, r_start, r_stop):  # pragma: no cover - compiled
    """Running sums in place along each row ``[r_start, r_stop)`` of the layers in
    ``sat[1:, 1:]``."""
    w, k = sat.shape[1] - 1, sat.shape[2]
    run = np.zeros(k)
    for r in range(r_start, r_stop):
        run[:] = 0.0
        for c in range(w):
            for m in range(k):
                run[m] += sat[r + 1, c + 1, m]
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
def finish_cells_kernel(table, z_min, z_max, z_origin, test):  # pragma: no cover - compiled
    """From the cell moments in ``table[1:, 1:]`` (before they are summed): the count layer
    ``[H, W]`` as an array of its own, the untrimmed ``V_H`` (eq. 3.11) by the shifting
    theorem, ``(S_zz - S_z^2 / n) / (n - 1)``, at least 0 (NaN under two points); the
    height range ``[H * W]`` into the data frame (NaN where a cell is empty), ``D_H`` (eq.
    3.13) from it, and the thesis' variance test of each cell (:func:`_variance_test`)."""
    h, w = table.shape[0] - 1, table.shape[1] - 1
    count, v_h, d_h, verdict = _finished_layers(h, w)
    t0, t1, t2 = test[0], test[1], test[2]  # in registers, not read again for every cell
    for r in range(h):
        for cc in range(w):
            m = table[r + 1, cc + 1]
            n = m[0]
            count[r, cc] = n
            v_h[r, cc] = _height_variance(m)
            c = r * w + cc
            if n == 0:
                z_min[c], z_max[c] = np.nan, np.nan
            else:
                z_min[c] += z_origin
                z_max[c] += z_origin
            d_h[r, cc] = z_max[c] - z_min[c]
            verdict[r, cc] = _variance_test(n, v_h[r, cc], d_h[r, cc], t0, t1, t2)
    return count, v_h, d_h, verdict


@njit(cache=True, nogil=True)
def _finished_layers(h, w):  # pragma: no cover - compiled
    # what finishing a cell writes: its count, V_H, D_H and variance test, [H, W] each
    return np.empty((h, w)), np.empty((h, w)), np.empty((h, w)), np.empty((h, w), np.uint8)


@njit(cache=True, nogil=True, inline="always")
def _variance_test(n, v_h, d_h, min_points, v_max, d_max):  # pragma: no cover - compiled
    # steps 5 and 6 of thesis 3.4.1 for one cell: bit 0 known (n >= min_points), bit 1 also
    # an obstacle (V_H over v_max and D_H over d_max; NaN never is); made while the cell's
    # numbers are at hand
    known = n >= min_points
    obstacle = known and v_h > v_max and d_h > d_max
    return np.uint8(known) | (np.uint8(obstacle) << 1)


@njit(cache=True, nogil=True)
def finish_and_sum_kernel(table, seen, z_min, z_max, z_origin, test):  # pragma: no cover
    """:func:`finish_cells_kernel` and :func:`summed_area_kernel` in one pass over the table
    (one thread): each cell finished from its own moments, with its ``D_H`` and variance
    test (zero where not ``seen``: those entries are never read, the table was not
    filled), then summed in; the first row and column set to zero. The same values as
    filling, finishing and summing one after the other. The running sums of a row are kept
    in ten registers."""
    h, w = table.shape[0] - 1, table.shape[1] - 1
    count, v_h, d_h, verdict = _finished_layers(h, w)
    t0, t1, t2 = test[0], test[1], test[2]  # in registers, not read again for every cell
    empty = _variance_test(0.0, np.nan, np.nan, t0, t1, t2)
    _zero_border(table)
    for r in range(1, h + 1):
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = s8 = s9 = 0.0
        for cc in range(1, w + 1):
            c = (r - 1) * w + (cc - 1)
            m = table[r, cc]
            if seen[c]:
                n = m[0]
                count[r - 1, cc - 1] = n
                v = _height_variance(m)
                v_h[r - 1, cc - 1] = v
                z_min[c] += z_origin
                z_max[c] += z_origin
                d = z_max[c] - z_min[c]
                d_h[r - 1, cc - 1] = d
                verdict[r - 1, cc - 1] = _variance_test(n, v, d, t0, t1, t2)
                m0, m1, m2, m3, m4 = m[0], m[1], m[2], m[3], m[4]
                m5, m6, m7, m8, m9 = m[5], m[6], m[7], m[8], m[9]
            else:
                count[r - 1, cc - 1] = 0.0
                v_h[r - 1, cc - 1] = np.nan
                z_min[c], z_max[c] = np.nan, np.nan
                d_h[r - 1, cc - 1] = np.nan
                verdict[r - 1, cc - 1] = empty
                m0 = m1 = m2 = m3 = m4 = m5 = m6 = m7 = m8 = m9 = 0.0
            # the same additions as summing a filled table: an empty cell adds its zeros
            s0 += m0
            s1 += m1
            s2 += m2
            s3 += m3
            s4 += m4
            s5 += m5
            s6 += m6
            s7 += m7
            s8 += m8
            s9 += m9
            a = table[r - 1, cc]
            m[0], m[1], m[2], m[3], m[4] = a[0] + s0, a[1] + s1, a[2] + s2, a[3] + s3, a[4] + s4
            m[5], m[6], m[7], m[8], m[9] = a[5] + s5, a[6] + s6, a[7] + s7, a[8] + s8, a[9] + s9
    return count, v_h, d_h, verdict


@njit(cache=True, nogil=True)
def _zero_border(table):  # pragma: no cover - compiled
    # the summed-area table's first row and column: the zeros its look-ups start from
    h, w = table.shape[0] - 1, table.shape[1] - 1
    for cc in range(w + 1):
        for j in range(table.shape[2]):
            table[0, cc, j] = 0.0
    for r in range(1, h + 1):
        for j in range(table.shape[2]):
            table[r, 0, j] = 0.0


@njit(cache=True, nogil=True)
def zero_unseen_kernel(table, seen, z_min, z_max):  # pragma: no cover - compiled
    """The table as filling would have left it where a cell was not ``seen`` (its moments
    zero, its height range empty), and its first row and column zero: for the passes that
    read every entry (:func:`finish_cells_kernel`, the banded sums)."""
    h, w = table.shape[0] - 1, table.shape[1] - 1
    _zero_border(table)
    for r in range(1, h + 1):
        for cc in range(1, w + 1):
            c = (r - 1) * w + (cc - 1)
            if not seen[c]:
                for j in range(10):
                    table[r, cc, j] = 0.0
                z_min[c] = np.inf
                z_max[c] = -np.inf


@njit(cache=True, nogil=True)
def summed_area_kernel(table):  # pragma: no cover - compiled
    """The layers in ``table[1:, 1:]`` (``[H + 1, W + 1, K]``, zero first row and column)
    summed in place in one pass: each entry the one above plus the running sum along its
    row, the sums :func:`row_prefix_kernel` and :func:`column_prefix_kernel` make, in their
    order."""
    h, w, k = table.shape[0] - 1, table.shape[1] - 1, table.shape[2]
    run = np.zeros(k)
    for r in range(1, h + 1):
        run[:] = 0.0
        for c in range(1, w + 1):
            for m in range(k):
                run[m] += table[r, c, m]
                table[r, c, m] = table[r - 1, c, m] + run[m]


@njit(cache=True, nogil=True)
def out_of_range_kernel(x0, y0, res, h, w, sx, sy, max_range):  # pragma: no cover - compiled
    """Cells ``[H, W]`` of the grid at ``(x0, y0)`` (cell edge ``res``) whose gap to the
    sensor ``(sx, sy)`` (from its centre, :meth:`~drivable.grid.GridSpec.axis_centers`'
    arithmetic, less half a cell, at least 0; per column and per row) makes a distance
    beyond ``max_range`` (by :func:`within_radius`)."""
    out = np.empty((h, w), np.bool_)
    half = res / 2
    gap_x = np.empty(w)
    for c in range(w):
        gap_x[c] = max(abs((x0 + (c + 0.5) * res) - sx) - half, 0.0)
    inside2, outside2 = radius_margins(max_range)
    for r in range(h):
        gy = max(abs((y0 + (r + 0.5) * res) - sy) - half, 0.0)
        for c in range(w):
            out[r, c] = not within_radius(gap_x[c], gy, max_range, inside2, outside2)
    return out


@njit(cache=True, nogil=True, inline="always")
def radius_margins(radius):  # pragma: no cover - compiled
    # the squared distances this far from radius^2 (relative margin 1e-9) decide alone
    return (radius * (1 - 1e-9)) ** 2, (radius * (1 + 1e-9)) ** 2


@njit(cache=True, nogil=True, inline="always")
def within_radius(dx, dy, radius, inside2, outside2):  # pragma: no cover - compiled
    # hypot(dx, dy) <= radius, with hypot computed only near the rim (radius_margins):
    # elsewhere the squared distance could not round past the radius
    d2 = dx * dx + dy * dy
    return d2 < inside2 or (d2 <= outside2 and np.hypot(dx, dy) <= radius)


@njit(cache=True, nogil=True)
def disc_kernel(out, r0, r1, c0, c1, x0, y0, res, x, y, radius):  # pragma: no cover
    """``out[r, c]`` set, in rows ``[r0, r1)`` and columns ``[c0, c1)``, where the cell's
    centre (``x0 + (c + 0.5) res``, as :meth:`GridSpec.axis_centers` computes it) lies
    within ``radius`` of ``(x, y)`` (:func:`within_radius`)."""
    inside2, outside2 = radius_margins(radius)
    for r in range(r0, r1):
        dy = (y0 + (r + 0.5) * res) - y
        for c in range(c0, c1):
            if within_radius((x0 + (c + 0.5) * res) - x, dy, radius, inside2, outside2):
                out[r, c] = True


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


@njit(cache=True, nogil=True)
def occupied_kernel(cell, out):  # pragma: no cover - compiled
    """``out[k]`` set for every cell index ``k`` in ``cell`` (-1: none)."""
    for i in range(cell.shape[0]):
        if cell[i] >= 0:
            out[cell[i]] = True


@njit(cache=True, nogil=True)
def cell_values_kernel(cell, out, values, fill):  # pragma: no cover - compiled
    """Each point's value of its cell, ``values[cell[i]]`` (``fill`` where ``cell`` is -1)."""
    for i in range(cell.shape[0]):
        out[i] = values[cell[i]] if cell[i] >= 0 else fill

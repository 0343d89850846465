"""Compiled kernels of the sensor-height estimate (numba, cached on disk): the flat cells
around the sensor (visited only in the square that holds the search circle), the cell
triples RANSAC draws, and RANSAC itself."""

from __future__ import annotations

import numpy as np
from numba import njit

from .grid._binning import radius_margins, within_radius


@njit(cache=True, nogil=True)
def flat_cells_kernel(
    labels, ground, slope, x0, y0, res, sx, sy, radius, max_slope, drivable
):  # pragma: no cover - compiled
    """The cells ``labels == drivable`` with a finite ``ground``, ``slope`` under
    ``max_slope`` and their centre within ``radius`` of (``sx``, ``sy``), in row-major
    order: ``[n, 3]`` of (centre x - sx, centre y - sy, ground). The centres are computed as
    :meth:`~drivable.grid.GridSpec.axis_centers` computes them, so the values are the same
    to the bit as a pass over the whole grid; only the square around the circle is read."""
    h, w = labels.shape
    r0 = max(int(np.floor((sy - radius - y0) / res)) - 1, 0)
    r1 = min(int(np.ceil((sy + radius - y0) / res)) + 1, h)
    c0 = max(int(np.floor((sx - radius - x0) / res)) - 1, 0)
    c1 = min(int(np.ceil((sx + radius - x0) / res)) + 1, w)
    out = np.empty((max(r1 - r0, 0) * max(c1 - c0, 0), 3))
    n = 0
    inside2, outside2 = radius_margins(radius)  # hypot only near the rim
    for r in range(r0, r1):
        dy = (y0 + (r + 0.5) * res) - sy
        for k in range(c0, c1):
            if labels[r, k] != drivable:
                continue
            g = ground[r, k]
            if not np.isfinite(g) or not slope[r, k] < max_slope:
                continue
            dx = (x0 + (k + 0.5) * res) - sx
            if within_radius(dx, dy, radius, inside2, outside2):
                out[n, 0], out[n, 1], out[n, 2] = dx, dy, g
                n += 1
    return out[:n]


@njit(cache=True, nogil=True)
def _solve3(m, v, out):  # pragma: no cover - compiled
    """``m x = v`` for one 3x3 system by Gaussian elimination with partial pivoting (as
    LAPACK's getrf/getrs order it), in place of ``m`` and ``v``; ``x`` into ``out``. Returns
    the determinant (the pivots' product, signed by the row swaps)."""
    det = 1.0
    for col in range(3):
        p = col
        for r in range(col + 1, 3):
            if abs(m[r, col]) > abs(m[p, col]):
                p = r
        if p != col:
            det = -det
            for k in range(3):
                m[col, k], m[p, k] = m[p, k], m[col, k]
            v[col], v[p] = v[p], v[col]
        det *= m[col, col]
        if m[col, col] == 0.0:
            return 0.0
        for r in range(col + 1, 3):
            f = m[r, col] / m[col, col]
            for k in range(col, 3):
                m[r, k] -= f * m[col, k]
            v[r] -= f * v[col]
    for r in range(2, -1, -1):
        s = v[r]
        for k in range(r + 1, 3):
            s -= m[r, k] * out[k]
        out[r] = s / m[r, r]
    return det


@njit(cache=True, nogil=True)
def cell_triples(n, count, seed):  # pragma: no cover - compiled
    """``count`` rows of three cell indices in ``[0, n)`` (``n < 2**32``), drawn by
    SplitMix64 (Steele, Lea and Flood 2014; Vigna's constants) from ``seed``: the same
    draws on every machine and every call, made in a microsecond (a numpy generator's set-up
    and draw took 35 us a scan). Each index is the top 32 bits of a draw scaled to ``n``
    (multiply and shift: a bias under ``n / 2**32``)."""
    out = np.empty((count, 3), np.int64)
    state = np.uint64(seed)
    for t in range(count):
        for k in range(3):
            state += np.uint64(0x9E3779B97F4A7C15)
            z = state
            z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
            z = z ^ (z >> np.uint64(31))
            out[t, k] = np.int64(((z >> np.uint64(32)) * np.uint64(n)) >> np.uint64(32))
    return out


@njit(cache=True, nogil=True)
def ground_plane_kernel(xyz, picks, voters, max_tan, tolerance, miss, refits):  # pragma: no cover
    """RANSAC for the ground plane ``z = c0 x + c1 y + c2`` of the cells ``xyz [n, 3]``,
    with the adaptive number of samples (Hartley and Zisserman, 2nd ed., 4.7.1) and an
    iterated refit (as LO-RANSAC's, Chum, Matas and Kittler 2003, in its simplest form).

    The rows of ``picks`` are drawn in order: the plane through each row's three distinct
    cells (not degenerate: ``|det| > 1e-9``; no steeper than ``max_tan``) gets the votes of
    the cells ``voters`` within ``tolerance``. The most voted so far wins (of as many, the
    lowest); its share ``w`` of the voters sets how many rows are enough, ``log(miss) /
    log(1 - w^3)``: after them, a triple of ground cells was drawn but with a chance
    ``miss``. Then least squares (normal equations) over all cells within ``tolerance`` of
    the winner, and up to ``refits`` times again over those of the fit while that holds
    more cells. Returns ``(status, c0, c1, c2, inliers, rows)``: status 0, or 1 with no
    plane through three cells, 2 with none flat enough; ``rows`` the rows drawn."""
    m = np.empty((3, 3))
    v = np.empty(3)
    coef = np.empty(3)
    x = np.ascontiguousarray(xyz[voters, 0])
    y = np.ascontiguousarray(xyz[voters, 1])
    z = np.ascontiguousarray(xyz[voters, 2])
    log_miss = np.log(miss)
    n_ok, n_planes, best = 0, 0, -1
    a = b = c = 0.0
    needed, t = picks.shape[0], 0
    while t < needed:
        i, j, k = picks[t, 0], picks[t, 1], picks[t, 2]
        t += 1
        if i in (j, k) or j == k:
            continue
        for r, q in enumerate((i, j, k)):
            m[r, 0], m[r, 1], m[r, 2], v[r] = xyz[q, 0], xyz[q, 1], 1.0, xyz[q, 2]
        det = _solve3(m, v, coef)
        if not abs(det) > 1e-9:
            continue
        n_ok += 1
        if not np.hypot(coef[0], coef[1]) <= max_tan:
            continue
        n_planes += 1
        votes = _votes(x, y, z, coef[0], coef[1], coef[2], tolerance)
        if votes > best or (votes == best and coef[2] < c):
            best, a, b, c = votes, coef[0], coef[1], coef[2]
            w3 = (votes / x.shape[0]) ** 3
            if w3 >= 1.0:  # every voter on it: no better plane to find
                needed = t
            elif w3 > 0.0:
                needed = min(needed, int(np.ceil(log_miss / np.log(1.0 - w3))))
    if n_ok == 0:
        return 1, 0.0, 0.0, 0.0, 0, t
    if n_planes == 0:
        return 2, 0.0, 0.0, 0.0, 0, t
    inliers = -1
    ata = np.empty((3, 3))
    atz = np.empty(3)
    for _ in range(refits + 1):
        count = _normal_equations(xyz, a, b, c, tolerance, ata, atz)
        if count <= inliers:  # the fit holds no more cells than the plane it came from
            break
        inliers = count
        _solve3(ata, atz, coef)
        a, b, c = coef[0], coef[1], coef[2]
    return 0, a, b, c, inliers, t


@njit(cache=True, nogil=True, inline="always")
def _votes(x, y, z, a, b, c, tolerance):  # pragma: no cover - compiled
    # how many of the voters (x, y, z) lie within tolerance of z = a x + b y + c
    n = 0
    for q in range(x.shape[0]):
        n += abs(x[q] * a + y[q] * b + c - z[q]) < tolerance
    return n


@njit(cache=True, nogil=True)
def _normal_equations(xyz, a, b, c, tolerance, ata, atz):  # pragma: no cover - compiled
    # the least-squares system (A^T A, A^T z) of the cells within tolerance of the plane
    # z = a x + b y + c, rows (x, y, 1), into ata and atz; returns how many cells
    ata[:] = 0.0
    atz[:] = 0.0
    count = 0
    for q in range(xyz.shape[0]):
        px, py, pz = xyz[q, 0], xyz[q, 1], xyz[q, 2]
        if abs(px * a + py * b + c - pz) < tolerance:
            count += 1
            row = (px, py, 1.0)
            for r in range(3):
                atz[r] += row[r] * pz
                for s in range(3):
                    ata[r, s] += row[r] * row[s]
    return count

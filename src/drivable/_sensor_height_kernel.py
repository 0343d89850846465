"""Compiled kernel of the sensor-height estimate (numba, cached on disk): the flat cells
around the sensor, visited only in the square that holds the search circle."""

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
def plane_votes_kernel(x, y, z, coefs, tolerance):  # pragma: no cover - compiled
    """For each plane ``z = c0 x + c1 y + c2`` of ``coefs [T, 3]``, how many of the cells
    (``x``, ``y``, ``z``: the voters' coordinates) lie within ``tolerance`` of it (RANSAC's
    votes): one pass per plane over contiguous arrays, without the ``[V, T]`` table of
    residuals."""
    counts = np.zeros(coefs.shape[0], np.int64)
    for t in range(coefs.shape[0]):
        a, b, c = coefs[t, 0], coefs[t, 1], coefs[t, 2]
        n = 0
        for v in range(x.shape[0]):
            n += abs(x[v] * a + y[v] * b + c - z[v]) < tolerance
        counts[t] = n
    return counts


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
def ground_plane_kernel(xyz, picks, voters, max_tan, tolerance):  # pragma: no cover
    """RANSAC for the ground plane ``z = c0 x + c1 y + c2`` of the cells ``xyz [n, 3]``:
    the planes through the three distinct cells of each row of ``picks`` (not degenerate:
    ``|det| > 1e-9``; no steeper than ``max_tan``), voted for by the cells ``voters``
    within ``tolerance``; of the best supported, the lowest; then least squares (normal
    equations) over all cells within ``tolerance`` of it. Returns ``(status, c0, c1, c2,
    inliers)``: status 0, or 1 with no plane through three cells, 2 with none flat enough."""
    m = np.empty((3, 3))
    v = np.empty(3)
    coefs = np.empty((picks.shape[0], 3))
    n_ok, n_planes = 0, 0
    for t in range(picks.shape[0]):
        i, j, k = picks[t, 0], picks[t, 1], picks[t, 2]
        if i in (j, k) or j == k:
            continue
        for r, q in enumerate((i, j, k)):
            m[r, 0], m[r, 1], m[r, 2], v[r] = xyz[q, 0], xyz[q, 1], 1.0, xyz[q, 2]
        det = _solve3(m, v, coefs[n_planes])
        if not abs(det) > 1e-9:
            continue
        n_ok += 1
        if np.hypot(coefs[n_planes, 0], coefs[n_planes, 1]) <= max_tan:
            n_planes += 1
    if n_ok == 0:
        return 1, 0.0, 0.0, 0.0, 0
    if n_planes == 0:
        return 2, 0.0, 0.0, 0.0, 0
    x = np.ascontiguousarray(xyz[voters, 0])
    y = np.ascontiguousarray(xyz[voters, 1])
    z = np.ascontiguousarray(xyz[voters, 2])
    counts = plane_votes_kernel(x, y, z, coefs[:n_planes], tolerance)
    best = -1
    for t in range(n_planes):  # the most votes; of as many, the lowest plane
        if (
            best < 0
            or counts[t] > counts[best]
            or (counts[t] == counts[best] and coefs[t, 2] < coefs[best, 2])
        ):
            best = t
    a, b, c = coefs[best, 0], coefs[best, 1], coefs[best, 2]
    ata = np.zeros((3, 3))
    atz = np.zeros(3)
    inliers = 0
    for q in range(xyz.shape[0]):
        px, py, pz = xyz[q, 0], xyz[q, 1], xyz[q, 2]
        if abs(px * a + py * b + c - pz) < tolerance:
            inliers += 1
            row = (px, py, 1.0)
            for r in range(3):
                atz[r] += row[r] * pz
                for s in range(3):
                    ata[r, s] += row[r] * row[s]
    out = np.empty(3)
    _solve3(ata, atz, out)
    return 0, out[0], out[1], out[2], inliers

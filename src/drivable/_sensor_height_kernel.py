"""Compiled kernel of the sensor-height estimate (numba, cached on disk): the flat cells
around the sensor, visited only in the square that holds the search circle."""

from __future__ import annotations

import numpy as np
from numba import njit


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
    for r in range(r0, r1):
        dy = (y0 + (r + 0.5) * res) - sy
        for k in range(c0, c1):
            if labels[r, k] != drivable:
                continue
            g = ground[r, k]
            if not np.isfinite(g) or not slope[r, k] < max_slope:
                continue
            dx = (x0 + (k + 0.5) * res) - sx
            if np.hypot(dx, dy) <= radius:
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

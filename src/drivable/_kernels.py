"""Compiled inner loops (numba, cached on disk so a user compiles once), each with a numpy
equivalent used where numba is not installed."""

from __future__ import annotations

import numpy as np

try:  # numba is a dependency, but keep working on a platform without its wheels
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False


def _cell_moments_numpy(x, y, z, cell, n_cells):
    use = cell >= 0
    idx, x, y, z = cell[use], x[use], y[use], z[use]
    weights = (None, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z)
    moments = np.empty((n_cells, 10))
    for k, wgt in enumerate(weights):
        moments[:, k] = np.bincount(idx, weights=wgt, minlength=n_cells)
    z_min = np.full(n_cells, np.inf)
    z_max = np.full(n_cells, -np.inf)
    np.minimum.at(z_min, idx, z)
    np.maximum.at(z_max, idx, z)
    return moments, z_min, z_max


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _cell_moments_numba(x, y, z, cell, n_cells):  # pragma: no cover - compiled
        moments = np.zeros((n_cells, 10))  # a cell's ten sums side by side: one cache line
        z_min = np.full(n_cells, np.inf)
        z_max = np.full(n_cells, -np.inf)
        for i in range(cell.shape[0]):
            c = cell[i]
            if c < 0:
                continue
            xi, yi, zi = x[i], y[i], z[i]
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
        return moments, z_min, z_max


def cell_moments(x, y, z, cell, n_cells):
    """One pass over the points: per cell the count, the sums of x, y, z and of their
    products (``[n_cells, 10]``), and the lowest and highest z. ``cell = -1`` skips a point."""
    if HAVE_NUMBA:
        m, z_min, z_max = _cell_moments_numba(np.ascontiguousarray(x, np.float64),
                                              np.ascontiguousarray(y, np.float64),
                                              np.ascontiguousarray(z, np.float64),
                                              np.ascontiguousarray(cell, np.int64), int(n_cells))
        return m, z_min, z_max
    return _cell_moments_numpy(x, y, z, cell, n_cells)


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _summed_area_numba(layers):  # pragma: no cover - compiled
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


def summed_area(layers: np.ndarray) -> np.ndarray:
    """Summed-area tables ``[H + 1, W + 1, K]`` of layers ``[H, W, K]``, with a zero first
    row and column."""
    if HAVE_NUMBA:
        return _summed_area_numba(np.ascontiguousarray(layers, np.float64))
    h, w, k = layers.shape
    sat = np.zeros((h + 1, w + 1, k))
    sat[1:, 1:] = np.cumsum(np.cumsum(layers, axis=0), axis=1)
    return sat

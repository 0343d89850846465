"""Compiled kernels of the input checks (numba, cached on disk): whether a cloud's
coordinates are all finite and within bounds, and which are not, each in one pass with no
N x 3 mask."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def coordinate_faults_kernel(points, limit):  # pragma: no cover - compiled
    """Of ``points [N, 3]``: how many rows hold a NaN or infinite coordinate, the first such
    row, and the first row (of the finite ones) with a coordinate beyond +-``limit``
    (-1: none)."""
    n_bad, first_bad, first_beyond = 0, -1, -1
    for i in range(points.shape[0]):
        bad, beyond = False, False
        for k in range(points.shape[1]):
            v = points[i, k]
            if not np.isfinite(v):
                bad = True
            elif abs(v) > limit:
                beyond = True
        if bad:
            n_bad += 1
            if first_bad < 0:
                first_bad = i
        elif beyond and first_beyond < 0:
            first_beyond = i
    return n_bad, first_bad, first_beyond


@njit(cache=True, nogil=True)
def all_within_kernel(values, limit):  # pragma: no cover - compiled
    """Whether every value of ``values [M]`` is within +-``limit`` (NaN is not): one
    comparison a value and no early exit, so that the loop runs in vector registers."""
    ok = True
    for i in range(values.shape[0]):
        ok &= abs(values[i]) <= limit
    return ok

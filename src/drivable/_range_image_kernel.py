"""Compiled kernel of the sweep range image (numba, cached on disk): each valid reading's
point and cloud index placed at its pixel."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def scatter_points_kernel(index, points, n_pixels, sx, sy, sz):  # pragma: no cover - compiled
    """``points [n_pixels, 3]`` (NaN where no reading) relative to the sensor, and the cloud
    index of each pixel's point (-1 where none)."""
    img = np.full((n_pixels, 3), np.nan)
    point_index = np.full(n_pixels, -1, np.int64)
    for k in range(index.shape[0]):
        p = index[k]
        point_index[p] = k
        img[p, 0] = points[k, 0] - sx
        img[p, 1] = points[k, 1] - sy
        img[p, 2] = points[k, 2] - sz
    return img, point_index

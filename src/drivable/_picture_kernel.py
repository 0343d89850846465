"""Compiled kernel of the pictures (numba, cached on disk): readings painted onto the top
view's canvas one by one, with no per-reading temporaries (a 10 M-point cloud's pixel
coordinates would take hundreds of MB)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def paint_points_kernel(
    points, labels, shades, canvas, x0, y0, res, px, left, top, base, width, height
):  # pragma: no cover - compiled
    """Each reading's pixel ``(u, v) = (left + (x - x0) / res * px, base - (y - y0) / res *
    px)`` floored, painted ``shades[label]`` in order (a later reading over an earlier one),
    where it falls in the map panel ``[left, left + width) x [top, top + height)``."""
    for i in range(points.shape[0]):
        u = left + (points[i, 0] - x0) / res * px
        v = base - (points[i, 1] - y0) / res * px
        # the panel's bounds are whole pixels: floor(u) >= left exactly when u >= left
        if not (u >= left and u < left + width and v >= top and v < top + height):
            continue
        ui, vi = int(np.floor(u)), int(np.floor(v))
        for k in range(3):
            canvas[vi, ui, k] = shades[labels[i], k]

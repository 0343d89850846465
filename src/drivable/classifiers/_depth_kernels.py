"""Compiled kernel of the depth stage (numba, cached on disk): the drops found across the
rows of the depth image (:func:`drivable.classifiers.depth_edges.drops_across_rows`)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 is inf or NaN, as in numpy
def drops_kernel(
    points, valid, dirs, origins, look, max_step, range_max, max_range, max_gap, echo_share
):  # pragma: no cover - compiled
    s, b = valid.shape
    marks = np.zeros((s, b), np.bool_)
    segments = np.empty((s * b, 2, 2))
    k = 0
    for c in range(b):
        order = np.argsort(-dirs[:, c, 2], kind="mergesort")  # steepest (most negative) last
        for i in range(1, s):
            near, far = order[i], order[i - 1]
            if not (valid[near, c] and look[near, c]):
                continue
            nx, ny, nz = points[near, c, 0], points[near, c, 1], points[near, c, 2]
            r_near = np.hypot(nx, ny)
            if not r_near <= max_range:
                continue
            fdz = dirs[far, c, 2]
            t_expected = (nz - origins[far, c, 2]) / fdz
            if valid[far, c]:
                fx, fy, fz = points[far, c, 0], points[far, c, 1], points[far, c, 2]
                edge = fz < nz - max_step and np.hypot(fx, fy) > r_near
            else:
                edge = fdz < 0 and t_expected > 0 and t_expected < echo_share * range_max
            if not edge:
                continue
            marks[near, c] = True
            ex = origins[far, c, 0] + dirs[far, c, 0] * t_expected
            ey = origins[far, c, 1] + dirs[far, c, 1] * t_expected
            dx, dy = ex - nx, ey - ny
            length = np.sqrt(dx * dx + dy * dy)
            if length > max_gap:
                scale = max_gap / max(length, 1e-12)
                dx, dy = dx * scale, dy * scale
            if not np.isfinite(dx):
                dx = 0.0
            if not np.isfinite(dy):
                dy = 0.0
            segments[k, 0, 0], segments[k, 0, 1] = nx, ny
            segments[k, 1, 0], segments[k, 1, 1] = nx + dx, ny + dy
            k += 1
    return marks, segments[:k].copy()

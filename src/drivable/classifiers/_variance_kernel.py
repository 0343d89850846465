"""Compiled kernel of the height-variance stage (numba, cached on disk): the erosion of
isolated cells (the untrimmed ``V_H`` comes with the grid stage's moments)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def erode_isolated_kernel(obstacle):  # pragma: no cover - compiled
    """An obstacle cell with no obstacle among its 8 neighbours (the grid's edge counts as
    free) becomes free."""
    h, w = obstacle.shape
    out = np.zeros((h, w), np.bool_)
    for r in range(h):
        for c in range(w):
            if not obstacle[r, c]:
                continue
            for rr in range(max(r - 1, 0), min(r + 2, h)):
                for cc in range(max(c - 1, 0), min(c + 2, w)):
                    if (rr != r or cc != c) and obstacle[rr, cc]:
                        out[r, c] = True
                        break
                if out[r, c]:
                    break
    return out


@njit(cache=True, nogil=True)
def variance_labels_kernel(
    v_h, d_h, count, variance_threshold, height_diff_threshold, min_points, erode, codes
):  # pragma: no cover - compiled
    """Cell labels (``codes``: unknown, drivable, obstacle) of the thesis' test in two
    passes over the cells: known where ``count >= min_points``; an obstacle where also
    ``V_H`` and ``D_H`` exceed their thresholds (NaN never does), and with ``erode`` only
    where an 8-neighbour is one too (:func:`erode_isolated_kernel`)."""
    h, w = count.shape
    obstacle = np.zeros((h, w), np.bool_)
    for r in range(h):
        for c in range(w):
            obstacle[r, c] = (
                count[r, c] >= min_points
                and v_h[r, c] > variance_threshold
                and d_h[r, c] > height_diff_threshold
            )
    labels = np.empty((h, w), np.uint8)
    for r in range(h):
        for c in range(w):
            if count[r, c] < min_points:
                labels[r, c] = codes[0]
                continue
            hit = obstacle[r, c]
            if hit and erode:
                hit = False
                for rr in range(max(r - 1, 0), min(r + 2, h)):
                    for cc in range(max(c - 1, 0), min(c + 2, w)):
                        if (rr != r or cc != c) and obstacle[rr, cc]:
                            hit = True
            labels[r, c] = codes[2] if hit else codes[1]
    return labels

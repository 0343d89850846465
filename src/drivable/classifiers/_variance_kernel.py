"""Compiled kernels of the height-variance stage (numba, cached on disk): the cells' test,
their labels and the erosion of isolated cells (the untrimmed ``V_H`` and its test come
with the grid stage's moments)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..grid._binning import _variance_test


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
def variance_test_kernel(v_h, d_h, count, test):  # pragma: no cover - compiled
    """Each cell's variance test ``[H, W]`` (``test``: min_points, V_H and D_H thresholds;
    bit 0 known, bit 1 an obstacle), as the grid stage makes it per cell
    (:func:`drivable.grid._binning._variance_test`)."""
    h, w = count.shape
    out = np.empty((h, w), np.uint8)
    t0, t1, t2 = test[0], test[1], test[2]
    for r in range(h):
        for c in range(w):
            out[r, c] = _variance_test(count[r, c], v_h[r, c], d_h[r, c], t0, t1, t2)
    return out


@njit(cache=True, nogil=True)
def verdict_labels_kernel(verdict, erode, codes):  # pragma: no cover - compiled
    """Cell labels (``codes``: unknown, drivable, obstacle) from each cell's variance test
    (``verdict``: bit 0 known, bit 1 an obstacle): unknown where not known; an obstacle
    where the test says so and, with ``erode``, an 8-neighbour is one too
    (:func:`erode_isolated_kernel`); else drivable. Known or not by arithmetic, not a
    branch: sparse cells mix the two at random, and a mispredicted branch a cell cost more
    than the rest of the pass; then the (few) obstacles, an inner one's 8 neighbours in one
    expression."""
    h, w = verdict.shape
    labels = np.empty((h, w), np.uint8)
    unknown, drivable, obstacle = codes[0], codes[1], codes[2]
    step = np.uint8(drivable - unknown)
    v = verdict.reshape(-1)
    out = labels.reshape(-1)
    for i in range(v.shape[0]):
        out[i] = np.uint8(unknown + step * (v[i] & np.uint8(1)))
    for i in range(v.shape[0]):
        if not v[i] & 2:
            continue
        r = i // w
        c = i - r * w
        if not erode:
            hit = True
        elif 0 < r < h - 1 and 0 < c < w - 1:
            around = v[i - w - 1] | v[i - w] | v[i - w + 1] | v[i - 1] | v[i + 1]
            around |= v[i + w - 1] | v[i + w] | v[i + w + 1]
            hit = (around & 2) != 0
        else:  # on the grid's edge: the neighbours there are
            hit = False
            for rr in range(max(r - 1, 0), min(r + 2, h)):
                for cc in range(max(c - 1, 0), min(c + 2, w)):
                    if (rr != r or cc != c) and verdict[rr, cc] & 2:
                        hit = True
        out[i] = obstacle if hit else drivable
    return labels

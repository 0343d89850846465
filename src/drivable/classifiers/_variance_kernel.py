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

"""Compiled kernels of the height-variance stage (numba, cached on disk): ``V_H`` per cell
from the cell moments in one pass over the cells, and the erosion of isolated cells."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def moment_variance_kernel(per_cell):  # pragma: no cover - compiled
    """``V_H`` (eq. 3.11) of each cell of ``per_cell [H, W, 10]`` (count at 0, sum of z at
    3, sum of z^2 at 9) by the shifting theorem, ``(S_zz - S_z^2 / n) / (n - 1)``, at least
    0; NaN under two points."""
    h, w = per_cell.shape[0], per_cell.shape[1]
    out = np.empty((h, w))
    for r in range(h):
        for c in range(w):
            n = per_cell[r, c, 0]
            if n >= 2:
                sz = per_cell[r, c, 3]
                v = (per_cell[r, c, 9] - sz * sz / n) / (n - 1)
                out[r, c] = max(v, 0.0)
            else:
                out[r, c] = np.nan
    return out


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

"""Compiled kernel of the height-variance stage (numba, cached on disk): ``V_H`` per cell
from the cell moments in one pass over the cells."""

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

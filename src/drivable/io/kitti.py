"""KITTI / SemanticKITTI ``.bin``: float32 records of x, y, z, remission."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError

RECORD = 4 * 4  # bytes


def read(path: Path) -> dict:
    size = path.stat().st_size
    if size == 0:
        raise InputError(path, "empty file")
    if size % RECORD:
        raise InputError(
            path,
            f"size {size} B is not a multiple of {RECORD} B "
            "(KITTI .bin holds float32 x, y, z, intensity)",
        )
    data = np.fromfile(path, dtype="<f4").reshape(-1, 4)
    return {"points": data[:, :3], "intensity": data[:, 3]}

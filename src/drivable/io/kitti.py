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
    check_not_labels(path, data[:, :3])
    return {"points": data[:, :3], "intensity": data[:, 3]}


def check_not_labels(path: Path, xyz: np.ndarray) -> None:
    """A SemanticKITTI ``.label`` (uint32: the class in the low 16 bits, the instance in the
    high ones) read as floats is mostly subnormal numbers (under 1.2e-38): no scanner
    measures there. Where most of the coordinates are, say what the file is instead of
    classifying a cloud of zeros."""
    sample = np.abs(xyz[:: max(1, len(xyz) // 20000)])
    tiny = (sample > 0) & (sample < np.finfo(np.float32).tiny)
    if sample.size and np.mean(tiny) > 0.5:
        raise InputError(
            path,
            f"{100 * np.mean(tiny):.0f} % of its coordinates are subnormal floats: a "
            "SemanticKITTI .label (uint32 labels), not a .bin of float32 x, y, z, intensity?",
        )

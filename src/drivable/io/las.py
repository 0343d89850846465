"""LAS / LAZ through laspy (optional extra ``drivable[las]``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError


def read(path: Path) -> dict:
    try:
        import laspy
    except ImportError:
        raise InputError(path, "reading LAS/LAZ needs laspy: pip install 'drivable[las]'") from None
    try:
        las = laspy.read(path)
    except Exception as exc:  # laspy raises its own error types and OSError
        raise InputError(path, f"not a readable LAS/LAZ file ({type(exc).__name__}: {exc})") from None
    out = {"points": np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1)}
    if "intensity" in las.point_format.dimension_names:
        out["intensity"] = np.asarray(las.intensity)
    return out

"""PCD (Point Cloud Library) files through pypcd4."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError


def read(path: Path) -> dict:
    import pypcd4

    try:
        pc = pypcd4.PointCloud.from_path(path)
    except Exception as exc:  # pypcd4 raises many types for a bad header or body
        raise InputError(path, f"not a readable PCD file ({type(exc).__name__}: {exc})") from None
    fields = tuple(pc.fields)
    if not {"x", "y", "z"} <= set(fields):
        raise InputError(path, f"PCD has no x, y, z fields (fields: {', '.join(fields)})")
    out = {"points": pc.numpy(("x", "y", "z")).astype(np.float64)}
    for key in ("intensity", "ring"):
        if key in fields:
            out[key] = pc.numpy((key,))[:, 0]
    return out


def write(path: Path, points: np.ndarray, *, labels=None, intensity=None) -> None:
    import pypcd4

    cols = [points[:, 0], points[:, 1], points[:, 2]]
    names, types = ["x", "y", "z"], [np.float32] * 3
    if intensity is not None:
        cols.append(np.asarray(intensity)); names.append("intensity"); types.append(np.float32)
    if labels is not None:
        cols.append(np.asarray(labels)); names.append("label"); types.append(np.uint8)
    pc = pypcd4.PointCloud.from_points(cols, names, types)
    pc.save(path)

"""NumPy ``.npy`` clouds: N x 3 (x, y, z), N x 4 (x, y, z, intensity), or structured with
``x``, ``y``, ``z`` (and optional ``intensity``, ``ring``) fields."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from .npz import read_npy


def read(path: Path) -> dict:
    data = read_npy(path)
    if data.dtype.names:
        names = data.dtype.names
        if not {"x", "y", "z"} <= set(names):
            raise InputError(path, f"structured .npy without x, y, z fields (has {names})")
        if data.ndim != 1:
            raise InputError(path, f"structured .npy must be 1-D, got shape {data.shape}")
        for key in ("x", "y", "z", "intensity", "ring"):
            if key in names and (data.dtype[key].kind not in "biuf" or data.dtype[key].shape):
                raise InputError(
                    path, f"field '{key}' must be scalar numbers, got {data.dtype[key]}"
                )
        out = {"points": np.stack([data[k] for k in "xyz"], axis=1).astype(np.float64)}
        for key in ("intensity", "ring"):
            if key in names:
                out[key] = data[key]
        return out
    if data.ndim != 2 or data.shape[1] not in (3, 4) or data.dtype.kind not in "biuf":
        raise InputError(
            path, f"expected a numeric N x 3 or N x 4 array, got {data.dtype} {data.shape}"
        )
    out = {"points": data[:, :3].astype(np.float64, copy=False)}  # float64 N x 3: as it is
    if data.shape[1] == 4:
        out["intensity"] = data[:, 3]
    return out


def write(path: Path, points: np.ndarray, *, labels=None, intensity=None) -> None:
    cols = [points]
    if intensity is not None:
        cols.append(np.asarray(intensity, dtype=np.float64)[:, None])
    with open(path, "wb") as fh:
        np.save(fh, np.hstack(cols) if len(cols) > 1 else points)

"""NumPy ``.npy`` clouds: N x 3 (x, y, z) or N x 4 (x, y, z, intensity)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError


def read(path: Path) -> dict:
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(path, f"not a readable .npy file ({exc})") from None
    if data.dtype.names:
        names = data.dtype.names
        if not {"x", "y", "z"} <= set(names):
            raise InputError(path, f"structured .npy without x, y, z fields (has {names})")
        out = {"points": np.stack([data[k] for k in "xyz"], axis=1).astype(np.float64)}
        for key in ("intensity", "ring"):
            if key in names:
                out[key] = data[key]
        return out
    if data.ndim != 2 or data.shape[1] not in (3, 4) or not np.issubdtype(data.dtype, np.number):
        raise InputError(path, f"expected a numeric N x 3 or N x 4 array, got {data.dtype} "
                               f"{data.shape}")
    out = {"points": data[:, :3].astype(np.float64)}
    if data.shape[1] == 4:
        out["intensity"] = data[:, 3]
    return out


def write(path: Path, points: np.ndarray, *, labels=None, intensity=None) -> None:
    cols = [points]
    if intensity is not None:
        cols.append(np.asarray(intensity, dtype=np.float64)[:, None])
    with open(path, "wb") as fh:
        np.save(fh, np.hstack(cols) if len(cols) > 1 else points)

"""LAS / LAZ through laspy (optional extra ``drivable[las]``), after a check of the header's
point count against the file's size."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError

LAZ_MAX_RATIO = 64  # LAZ compresses point records about 7-20 times; more is a lie


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())[:100]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def read(path: Path) -> dict:
    try:
        import laspy
    except ImportError:
        raise InputError(path, "reading LAS/LAZ needs laspy: pip install 'drivable[las]'") from None
    size = path.stat().st_size
    try:
        with laspy.open(path) as reader:
            header = reader.header
            n = int(header.point_count)
            record = int(header.point_format.size)
            offset = int(header.offset_to_point_data)
            compressed = bool(header.are_points_compressed)
    except Exception as exc:  # laspy raises its own error types and OSError
        raise InputError(path, f"not a readable LAS/LAZ file ({_reason(exc)})") from None
    need, body = n * record, size - offset
    if (not compressed and need > body) or (compressed and need > LAZ_MAX_RATIO * body + 4096):
        raise InputError(
            path,
            f"LAS header declares {n} points ({need} B) but the file holds "
            f"{max(body, 0)} B of point data",
        )
    try:
        las = laspy.read(path)
        out = {
            "points": np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1)
        }
        if "intensity" in las.point_format.dimension_names:
            out["intensity"] = np.asarray(las.intensity)
    except Exception as exc:
        raise InputError(path, f"not a readable LAS/LAZ file ({_reason(exc)})") from None
    return out

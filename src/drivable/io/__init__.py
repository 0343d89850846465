"""Point-cloud files: one reader (and writer) per format, picked by the file extension.

Read: KITTI ``.bin`` (float32 x, y, z, intensity), ``.npy`` (N x 3 or N x 4), ``.pcd``
(pypcd4), ``.ply`` (own reader; plyfile is GPL), ``.las``/``.laz`` (laspy, extra ``las``).
Write: ``.npy``, ``.ply``, ``.pcd``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..types import MAX_COORDINATE, Cloud, coordinate_faults
from . import kitti, las, npy, pcd, ply
from ._atomic import atomic_file
from .npz import check_is_file

READERS = {
    ".bin": kitti.read,
    ".npy": npy.read,
    ".pcd": pcd.read,
    ".ply": ply.read,
    ".las": las.read,
    ".laz": las.read,
}
WRITERS = {".npy": npy.write, ".ply": ply.write, ".pcd": pcd.write}
CLOUD_SUFFIXES = tuple(READERS)


def read_cloud(path: str | os.PathLike) -> Cloud:
    """Read a point-cloud file (KITTI ``.bin``, ``.npy``, ``.pcd``, ``.ply``, ``.las`` /
    ``.laz``: the reader of :data:`READERS` its extension picks) into a
    :class:`~drivable.types.Cloud`.

    Returns ``points [N, 3]`` float64 metres, ``index`` None (a plain cloud's points are its
    readings in order), and ``ring`` / ``intensity`` ``[N]`` where the file has them. Raises
    :class:`InputError` (one line, naming the file) for an unknown extension, a size that
    does not fit the format, missing x/y/z fields, NaN / infinite coordinates, or a
    coordinate beyond :data:`~drivable.types.MAX_COORDINATE`.
    """
    path = Path(path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise InputError(
            path, f"unknown point-cloud extension '{path.suffix}' (known: {', '.join(READERS)})"
        )
    check_is_file(path)
    fields = reader(path)
    return _cloud_from_fields(path, fields)


def _numeric(path: Path, name: str, values) -> np.ndarray:
    arr = np.asarray(values)
    if arr.dtype.kind not in "biuf":
        raise InputError(path, f"field '{name}' must be numbers, got dtype {arr.dtype}")
    return arr


def _cloud_from_fields(path: Path, fields: dict) -> Cloud:
    with np.errstate(invalid="ignore", over="ignore"):  # NaN are reported below, not warned
        # row by row (C order), as every stage reads them: a reader's columns stacked side by
        # side (PCD, NPY fields) would be copied again by each of them
        points = np.ascontiguousarray(_numeric(path, "x, y, z", fields["points"]), np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(path, f"points must be N x 3, got shape {points.shape}")
    bad, first, beyond = coordinate_faults(points)  # one pass, no N x 3 mask
    if bad:
        have = "points have" if bad > 1 else "point has"
        raise InputError(path, f"{bad} {have} NaN or infinite coordinates (first at index {first})")
    if beyond is not None:
        raise InputError(
            path,
            f"a coordinate of {beyond[1]:.3g} m at point {beyond[0]} (at most "
            f"{MAX_COORDINATE:g} m: shift the cloud, or give it in a local frame)",
        )
    n = points.shape[0]
    ring = fields.get("ring")
    intensity = fields.get("intensity")
    if ring is not None:
        ring = _numeric(path, "ring", ring)
        with np.errstate(invalid="ignore"):
            in_range = np.isfinite(ring) & (ring >= 0) & (ring < 65536)
        if ring.shape != (n,) or not in_range.all():
            raise InputError(path, "field 'ring' must be one number 0-65535 per point")
        ring = ring.astype(np.int64)
    if intensity is not None:
        intensity = _numeric(path, "intensity", intensity)
        if intensity.shape != (n,):
            raise InputError(path, "field 'intensity' must be one number per point")
        intensity = intensity.astype(np.float32)
    return Cloud(points, None, n, ring=ring, intensity=intensity, source=str(path))


def write_cloud(
    path: str | os.PathLike,
    points: np.ndarray,
    *,
    labels: np.ndarray | None = None,
    intensity: np.ndarray | None = None,
) -> Path:
    """Write ``points [N, 3]`` (and optional per-point ``labels``, ``intensity``) in the format
    the extension names, atomically (temporary file, then rename)."""
    path = Path(path)
    writer = WRITERS.get(path.suffix.lower())
    if writer is None:
        raise InputError(path, f"cannot write '{path.suffix}' (writable: {', '.join(WRITERS)})")
    points = np.asarray(points, dtype=np.float64)
    with atomic_file(path) as tmp:
        writer(tmp, points, labels=labels, intensity=intensity)
    return path

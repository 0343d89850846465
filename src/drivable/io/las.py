"""LAS / LAZ through laspy (optional extra ``drivable[las]``), after our own check of the
public header (ASPRS LAS 1.0-1.4): every size it declares must fit in the file before laspy
allocates anything for it."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import InputError

LAZ_MAX_RATIO = 64  # LAZ compresses point records about 7-20 times; more is a lie
# smallest point record of each point data format 0-10, bytes (LAS 1.4 R15, table 7 ff.)
RECORD_MIN = (20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67)
VLR_HEADER, EVLR_HEADER = 54, 60


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())[:100]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def check_header(path: Path) -> dict:
    """The public header's sizes, checked against the file: points, record length, offset,
    compression. Raises :class:`InputError` naming the field that lies."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(375)
    if len(head) < 227 or head[:4] != b"LASF":
        raise InputError(path, "not a LAS/LAZ file (no 'LASF' header)")
    major, minor = head[24], head[25]
    if major != 1 or minor > 4:
        raise InputError(path, f"LAS version {major}.{minor} is not 1.0-1.4")
    header_size, offset, n_vlrs = struct.unpack_from("<HII", head, 94)
    fmt_id, record = struct.unpack_from("<BH", head, 104)
    (count,) = struct.unpack_from("<I", head, 107)
    if minor >= 4 and len(head) >= 375:
        evlr_start, n_evlrs, count64 = struct.unpack_from("<QIQ", head, 243)
        count = count or count64
        if n_evlrs and (evlr_start > size or n_evlrs * EVLR_HEADER > size - min(evlr_start, size)):
            raise InputError(
                path,
                f"LAS header declares {n_evlrs} extended VLRs at byte "
                f"{evlr_start} of a {size} B file",
            )
    if not 227 <= header_size <= offset <= size:
        raise InputError(
            path,
            f"LAS header size {header_size} B and point data offset {offset} "
            f"B do not fit a {size} B file",
        )
    if n_vlrs * VLR_HEADER > offset - header_size:
        raise InputError(path, f"LAS header declares {n_vlrs} VLRs in {offset - header_size} B")
    compressed = bool(fmt_id & 0xC0)
    fmt = fmt_id & 0x3F
    if fmt >= len(RECORD_MIN) or record < RECORD_MIN[fmt]:
        raise InputError(path, f"LAS point format {fmt} with {record} B records is not valid")
    need, body = count * record, size - offset
    if (not compressed and need > body) or (compressed and need > LAZ_MAX_RATIO * body + 4096):
        raise InputError(
            path,
            f"LAS header declares {count} points ({need} B) but the file holds "
            f"{body} B of point data",
        )
    return {"points": count, "record": record, "offset": offset, "compressed": compressed}


def read(path: Path) -> dict:
    try:
        import laspy
    except ImportError:
        raise InputError(path, "reading LAS/LAZ needs laspy: pip install 'drivable[las]'") from None
    head = check_header(path)
    try:
        las = laspy.read(path)
        out = {
            "points": np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1)
        }
        if "intensity" in las.point_format.dimension_names:
            out["intensity"] = np.asarray(las.intensity)
    except Exception as exc:  # laspy raises its own error types and OSError
        raise InputError(path, f"not a readable LAS/LAZ file ({_reason(exc)})") from None
    if out["points"].shape[0] != head["points"]:
        raise InputError(
            path,
            f"LAS header declares {head['points']} points but {out['points'].shape[0]} were read",
        )
    return out

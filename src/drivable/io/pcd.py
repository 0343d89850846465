"""PCD (Point Cloud Library) files through pypcd4, after our own check of the header
against the bytes the file holds: a header that disagrees with the data is an error naming
both numbers, and nothing is allocated for sizes the file cannot hold."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import InputError

_SIZES = {"I": (1, 2, 4, 8), "U": (1, 2, 4, 8), "F": (4, 8)}
_HEADER_KEYS = (
    "VERSION",
    "FIELDS",
    "SIZE",
    "TYPE",
    "COUNT",
    "WIDTH",
    "HEIGHT",
    "VIEWPOINT",
    "POINTS",
    "DATA",
)
LZF_MAX_RATIO = 100  # an LZF back-reference copies at most 264 bytes for 3: about 88:1


def _int(path, key, word) -> int:
    try:
        v = int(word)
    except ValueError:
        raise InputError(path, f"PCD {key} {word!r} is not a whole number") from None
    if v < 0:
        raise InputError(path, f"PCD {key} is negative ({v})")
    return v


def check_header(path: Path, raw: bytes) -> dict:
    """Parse and check a PCD header; returns fields, sizes, types, counts, points, data kind
    and the body's offset."""
    head, pos = {}, 0
    while "DATA" not in head:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise InputError(path, "not a PCD file (no DATA line in the header)")
        line = raw[pos:end].decode("ascii", "replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        words = line.split()
        if words[0].upper() not in _HEADER_KEYS:
            raise InputError(path, f"not a PCD file (header line {line[:40]!r})")
        head[words[0].upper()] = words[1:]
        if pos > 65536:
            raise InputError(path, "not a PCD file (header longer than 64 KiB)")
    for key in ("FIELDS", "SIZE", "TYPE", "DATA"):
        if not head.get(key):
            raise InputError(path, f"PCD header has no {key}")
    fields = head["FIELDS"]
    n = len(fields)
    counts = head.get("COUNT", ["1"] * n)
    if not (len(head["SIZE"]) == len(head["TYPE"]) == len(counts) == n):
        raise InputError(
            path,
            f"PCD header lists {n} fields but {len(head['SIZE'])} sizes, "
            f"{len(head['TYPE'])} types and {len(counts)} counts",
        )
    sizes = [_int(path, "SIZE", w) for w in head["SIZE"]]
    counts = [_int(path, "COUNT", w) for w in counts]
    types = [t.upper() for t in head["TYPE"]]
    for f, t, sz, c in zip(fields, types, sizes, counts):
        if t not in _SIZES or sz not in _SIZES[t]:
            raise InputError(
                path, f"PCD field {f!r} has TYPE {t} SIZE {sz}, which is not a number type"
            )
        if c < 1:
            raise InputError(path, f"PCD field {f!r} has COUNT {c}")
    width = _int(path, "WIDTH", (head.get("WIDTH") or ["0"])[0])
    height = _int(path, "HEIGHT", (head.get("HEIGHT") or ["1"])[0])
    points = _int(path, "POINTS", (head.get("POINTS") or [str(width * height)])[0])
    if width * height != points:
        raise InputError(path, f"PCD WIDTH x HEIGHT is {width * height} but POINTS is {points}")
    kind = head["DATA"][0].lower()
    record = sum(s * c for s, c in zip(sizes, counts))
    body = len(raw) - pos
    if kind == "binary":
        if points * record != body:
            raise InputError(
                path,
                f"PCD declares {points} points ({points * record} B) but its body holds {body} B",
            )
    elif kind == "binary_compressed":
        if body < 8:
            raise InputError(path, "PCD compressed body is truncated")
        packed, unpacked = struct.unpack("<II", raw[pos : pos + 8])
        if unpacked != points * record:
            raise InputError(
                path,
                f"PCD declares {points} points ({points * record} B) but its "
                f"compressed body unpacks to {unpacked} B",
            )
        if packed > body - 8 or unpacked > LZF_MAX_RATIO * packed + 4096:
            raise InputError(
                path,
                f"PCD compressed body claims {packed} B packed, {unpacked} B "
                f"unpacked, in {body - 8} B: damaged",
            )
    elif kind == "ascii":
        lines = sum(1 for ln in raw[pos:].split(b"\n") if ln.strip())
        if lines != points:
            raise InputError(path, f"PCD declares {points} points but has {lines} data lines")
        if points * sum(counts) > body:
            raise InputError(path, f"PCD declares {points * sum(counts)} values in {body} B")
    else:
        raise InputError(path, f"PCD DATA {kind!r} is not ascii, binary or binary_compressed")
    return {"fields": fields, "points": points, "kind": kind, "offset": pos}


def read(path: Path) -> dict:
    import pypcd4

    raw = path.read_bytes()
    if not raw:
        raise InputError(path, "empty file")
    head = check_header(path, raw)
    fields = tuple(head["fields"])
    if not {"x", "y", "z"} <= set(fields):
        raise InputError(path, f"PCD has no x, y, z fields (fields: {', '.join(fields)})")
    try:
        pc = pypcd4.PointCloud.from_path(path)
        out = {"points": pc.numpy(("x", "y", "z")).astype(np.float64)}
        for key in ("intensity", "ring"):
            if key in fields:
                out[key] = pc.numpy((key,))[:, 0]
    except Exception as exc:  # pypcd4 raises many types for a bad body
        text = " ".join(str(exc).split())[:100]
        raise InputError(path, f"not a readable PCD file ({type(exc).__name__}: {text})") from None
    if out["points"].shape[0] != head["points"]:
        raise InputError(
            path, f"PCD declares {head['points']} points but {out['points'].shape[0]} were read"
        )
    return out


def write(path: Path, points: np.ndarray, *, labels=None, intensity=None) -> None:
    import pypcd4

    from .ply import needs_double

    cols = [points[:, 0], points[:, 1], points[:, 2]]
    names, types = ["x", "y", "z"], [np.float64 if needs_double(points) else np.float32] * 3
    if intensity is not None:
        cols.append(np.asarray(intensity))
        names.append("intensity")
        types.append(np.float32)
    if labels is not None:
        cols.append(np.asarray(labels))
        names.append("label")
        types.append(np.uint8)
    pc = pypcd4.PointCloud.from_points(cols, names, types)
    pc.save(path)

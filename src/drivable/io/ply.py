"""PLY point clouds, read and written with numpy (plyfile is GPL, so not used).

Reads the ``vertex`` element of ascii, binary_little_endian and binary_big_endian files with
scalar properties; writes binary little-endian x, y, z (float32) and an optional uint8
label. The header is checked against the body: a count that disagrees with the data is an
error naming both numbers.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..errors import InputError

_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}


def _parse_header(path: Path, raw: bytes):
    if not raw.startswith(b"ply"):
        raise InputError(path, "not a PLY file (no 'ply' magic)")
    end = raw.find(b"end_header")
    if end < 0:
        raise InputError(path, "not a PLY file (no 'end_header')")
    newline = raw.find(b"\n", end)
    if newline < 0 or raw[end + len(b"end_header") : newline].strip():
        raise InputError(path, "PLY 'end_header' is not followed by a line end")
    body_start = newline + 1
    fmt, elements = None, []
    for line in raw[:end].decode("ascii", "replace").splitlines()[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1] if len(words) > 1 else None
        elif words[0] == "element":
            if len(words) != 3:
                raise InputError(path, f"PLY line '{line.strip()}' is not 'element NAME COUNT'")
            try:
                count = int(words[2])
            except ValueError:
                raise InputError(
                    path, f"PLY element {words[1]!r} count {words[2]!r} is not a whole number"
                ) from None
            if count < 0:
                raise InputError(path, f"PLY element {words[1]!r} has a negative count ({count})")
            elements.append((words[1], count, []))
        elif words[0] == "property":
            if not elements:
                raise InputError(path, f"PLY '{line.strip()}' comes before any element")
            if len(words) >= 2 and words[1] == "list" and len(words) == 5:
                elements[-1][2].append((words[-1], None))
            elif len(words) == 3 and words[1] in _TYPES:
                elements[-1][2].append((words[2], _TYPES[words[1]]))
            else:
                raise InputError(
                    path, f"PLY property line '{line.strip()}' is not 'property TYPE NAME'"
                )
        else:
            raise InputError(path, f"PLY header line '{line.strip()[:40]}' is not understood")
    if fmt not in _FORMATS:
        raise InputError(path, f"unknown PLY format {fmt!r}")
    return fmt, elements, body_start


def read(path: Path) -> dict:
    raw = path.read_bytes()
    fmt, elements, body = _parse_header(path, raw)
    if not elements or elements[0][0] != "vertex":
        raise InputError(path, "PLY 'vertex' must be the first element")
    _, count, props = elements[0]
    only = len(elements) == 1
    names = [p[0] for p in props]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(path, f"PLY vertex property {twice[0]!r} appears twice")
    if any(t is None for _, t in props):
        raise InputError(path, "PLY vertex element has list properties")
    if not {"x", "y", "z"} <= set(names):
        raise InputError(path, f"PLY vertex has no x, y, z properties (has {', '.join(names)})")
    if fmt == "ascii":
        text = raw[body:]
        lines = [ln for ln in text.split(b"\n") if ln.strip()]
        if len(lines) < count or (only and len(lines) != count):
            raise InputError(path, f"PLY declares {count} vertices but has {len(lines)} lines")
        try:
            table = (
                np.loadtxt(
                    io.BytesIO(b"\n".join(lines[:count])),
                    dtype=np.float64,
                    ndmin=2,
                    usecols=range(len(names)),
                )
                if count
                else np.zeros((0, len(names)))
            )
        except ValueError:
            raise InputError(
                path, "PLY ascii vertex lines are not all numbers, or have too few values"
            ) from None
        if table.shape != (count, len(names)):
            raise InputError(path, "PLY ascii vertex lines have the wrong number of values")
        cols = {n: table[:, i] for i, n in enumerate(names)}
    else:
        dtype = np.dtype([(n, _FORMATS[fmt] + t) for n, t in props])
        need = dtype.itemsize * count
        have = len(raw) - body
        if have < need or (only and have != need):
            raise InputError(
                path, f"PLY declares {count} vertices ({need} B) but its body holds {have} B"
            )
        rec = np.frombuffer(raw, dtype=dtype, count=count, offset=body)
        cols = {n: rec[n] for n in names}
    with np.errstate(invalid="ignore", over="ignore"):  # NaN are reported by the caller
        out = {"points": np.stack([cols["x"], cols["y"], cols["z"]], axis=1).astype(np.float64)}
    for key in ("intensity", "ring", "label"):
        if key in cols:
            out[key] = cols[key]
    return out


# beyond this, float32 no longer holds centimetres: coordinates are written as doubles
DOUBLE_BEYOND = 1e4


def needs_double(points: np.ndarray) -> bool:
    # the largest magnitude without an |points| temporary of the cloud's size
    return bool(len(points)) and max(float(np.max(points)), -float(np.min(points))) > DOUBLE_BEYOND


CHUNK_POINTS = 1 << 20


OWN_COMMENT = "comment written by drivable"


def written_by_drivable(path: Path) -> bool:
    """Whether a file is a PLY whose header says drivable wrote it."""
    from ._atomic import file_head

    head = file_head(path, 512)
    return head.startswith(b"ply") and OWN_COMMENT.encode() in head.split(b"end_header")[0]


def write(path: Path, points: np.ndarray, *, labels=None, intensity=None) -> None:
    """Binary little-endian x, y, z (float, or double for georeferenced coordinates), and
    optional intensity and uint8 label."""
    kind, typ = ("<f8", "double") if needs_double(points) else ("<f4", "float")
    fields = [("x", kind), ("y", kind), ("z", kind)]
    header = [
        "ply",
        "format binary_little_endian 1.0",
        OWN_COMMENT,  # so that a rerun knows the file for its own (io._atomic.ply_by_drivable)
        f"element vertex {len(points)}",
        f"property {typ} x",
        f"property {typ} y",
        f"property {typ} z",
    ]
    if intensity is not None:
        fields.append(("intensity", "<f4"))
        header.append("property float intensity")
    if labels is not None:
        fields.append(("label", "u1"))
        header.append("property uchar label")
    header.append("end_header")
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        # a million points at a time: a 10 M-point cloud needs no second copy of itself
        for lo in range(0, len(points), CHUNK_POINTS):
            hi = min(lo + CHUNK_POINTS, len(points))
            rec = np.empty(hi - lo, dtype=fields)
            part = points[lo:hi]
            rec["x"], rec["y"], rec["z"] = part[:, 0], part[:, 1], part[:, 2]
            if intensity is not None:
                rec["intensity"] = intensity[lo:hi]
            if labels is not None:
                rec["label"] = labels[lo:hi]
            fh.write(memoryview(rec).cast("B"))

"""PLY point clouds, read and written with numpy (plyfile is GPL, so not used).

Reads the ``vertex`` element of ascii, binary_little_endian and binary_big_endian files with
scalar properties; writes binary little-endian x, y, z (float32) and an optional uint8 label.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}


def _parse_header(path: Path, raw: bytes):
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise InputError(path, "not a PLY file (no 'ply' magic or no 'end_header')")
    body_start = raw.index(b"\n", end) + 1
    fmt, elements = None, []
    for line in raw[:end].decode("ascii", "replace").splitlines()[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1] if len(words) > 1 else None
        elif words[0] == "element" and len(words) == 3:
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            if words[1] == "list":
                elements[-1][2].append((words[-1], None))
            elif words[1] in _TYPES and len(words) == 3:
                elements[-1][2].append((words[2], _TYPES[words[1]]))
            else:
                raise InputError(path, f"unknown PLY property type in '{line.strip()}'")
    if fmt not in _FORMATS:
        raise InputError(path, f"unknown PLY format {fmt!r}")
    return fmt, elements, body_start


def read(path: Path) -> dict:
    raw = path.read_bytes()
    fmt, elements, body = _parse_header(path, raw)
    if not elements or elements[0][0] != "vertex":
        raise InputError(path, "PLY 'vertex' must be the first element")
    _, count, props = elements[0]
    names = [p[0] for p in props]
    if any(t is None for _, t in props):
        raise InputError(path, "PLY vertex element has list properties")
    if not {"x", "y", "z"} <= set(names):
        raise InputError(path, f"PLY vertex has no x, y, z properties (has {', '.join(names)})")
    if fmt == "ascii":
        lines = raw[body:].decode("ascii", "replace").split("\n")
        rows = [ln for ln in lines[: count + 1] if ln.strip()][:count]
        if len(rows) < count:
            raise InputError(path, f"PLY declares {count} vertices but has {len(rows)} lines")
        try:
            table = np.array([r.split()[: len(names)] for r in rows], dtype=np.float64)
        except ValueError:
            raise InputError(path, "PLY ascii vertex lines are not all numbers") from None
        if table.ndim != 2 or table.shape[1] != len(names):
            raise InputError(path, "PLY ascii vertex lines have the wrong number of values")
        cols = {n: table[:, i] for i, n in enumerate(names)}
    else:
        dtype = np.dtype([(n, _FORMATS[fmt] + t) for n, t in props])
        need = dtype.itemsize * count
        if len(raw) - body < need:
            raise InputError(path, f"PLY body has {len(raw) - body} B, {count} vertices need {need} B")
        rec = np.frombuffer(raw, dtype=dtype, count=count, offset=body)
        cols = {n: rec[n] for n in names}
    out = {"points": np.stack([cols["x"], cols["y"], cols["z"]], axis=1).astype(np.float64)}
    for key in ("intensity", "ring"):
        if key in cols:
            out[key] = cols[key]
    if "label" in cols:
        out["label"] = cols["label"]
    return out


def write(path: Path, points: np.ndarray, *, labels=None, intensity=None) -> None:
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(points)}",
              "property float x", "property float y", "property float z"]
    if intensity is not None:
        fields.append(("intensity", "<f4"))
        header.append("property float intensity")
    if labels is not None:
        fields.append(("label", "u1"))
        header.append("property uchar label")
    header.append("end_header")
    rec = np.empty(len(points), dtype=fields)
    rec["x"], rec["y"], rec["z"] = points[:, 0], points[:, 1], points[:, 2]
    if intensity is not None:
        rec["intensity"] = intensity
    if labels is not None:
        rec["label"] = labels
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(rec.tobytes())

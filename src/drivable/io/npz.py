"""NumPy ``.npz`` and ``.npy`` files read safely: every array is read inside the error
boundary, no pickles, and no header is believed before it is checked against the bytes the
file actually holds (so a 143-byte file cannot ask for gigabytes)."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError

# deflate cannot expand data by more than about 1032:1; a member claiming more lies
DEFLATE_MAX_RATIO = 1100


def _read_header(fh, source, name: str):
    """Shape, fortran order and dtype from an ``.npy`` stream, or :class:`InputError`."""
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise ValueError(f"npy format version {version} is not read")
    except Exception as exc:  # numpy raises ValueError, TokenError, SyntaxError, EOFError...
        raise InputError(source, f"{name}: not a valid .npy header ({_reason(exc)})") from None
    if any(int(n) < 0 for n in shape):
        raise InputError(source, f"{name}: header declares a negative shape {tuple(shape)}")
    if dtype.hasobject:
        raise InputError(source, f"{name}: holds Python objects (pickles), which are not loaded")
    return shape, fortran, dtype


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:120]}" if text else type(exc).__name__


def read_npy_stream(fh, available: int, source, name: str) -> np.ndarray:
    """One array from an ``.npy`` stream that holds at most ``available`` bytes."""
    start = fh.tell() if hasattr(fh, "tell") else 0
    shape, fortran, dtype = _read_header(fh, source, name)
    header = (fh.tell() - start) if hasattr(fh, "tell") else 0
    count = int(np.prod(shape, dtype=object))
    need = count * dtype.itemsize
    if need > available - header:
        raise InputError(
            source,
            f"{name}: header declares shape {tuple(shape)} ({need} B) "
            f"but the file holds {max(available - header, 0)} B",
        )
    buf = bytearray(need)
    try:
        got = 0
        view = memoryview(buf)
        while got < need:
            n = fh.readinto(view[got:])
            if not n:
                break
            got += n
    except Exception as exc:  # zlib.error, EOFError, OSError, BadZipFile...
        raise InputError(source, f"{name}: damaged data ({_reason(exc)})") from None
    if got != need:
        raise InputError(source, f"{name}: truncated ({got} of {need} B)")
    data = np.frombuffer(buf, dtype=dtype, count=count)
    return data.reshape(shape, order="F" if fortran else "C")


def check_is_file(path: Path) -> None:
    if path.is_dir():
        raise InputError(path, "is a folder, not a file")
    if not path.is_file():
        if path.exists():  # a link to /dev/zero, a FIFO: there, but not a file to read
            raise InputError(path, "is not a regular file (a device or a pipe)")
        raise InputError(path, "no such file")


def read_npy(path: str | os.PathLike) -> np.ndarray:
    """The array of an ``.npy`` file, or :class:`InputError` naming the file."""
    path = Path(path)
    check_is_file(path)
    size = path.stat().st_size
    with open(path, "rb") as fh:
        return read_npy_stream(fh, size, path, "array")


def read_npz(path: str | os.PathLike, keys=None) -> dict:
    """All arrays of an ``.npz`` (no pickles), or only ``keys`` where given (the others are
    not decompressed: an extra member of 4 GiB costs nothing), or :class:`InputError`
    naming the file when it is missing, not a zip, truncated, damaged, or declares more
    data than it holds."""
    path = Path(path)
    check_is_file(path)
    try:
        zf = zipfile.ZipFile(path)
    except Exception as exc:  # BadZipFile, OSError, NotImplementedError (zip version), ...
        raise InputError(path, f"not an .npz (zip) file or truncated ({_reason(exc)})") from None
    out = {}
    with zf:
        try:
            infos = zf.infolist()
        except Exception as exc:
            raise InputError(path, f"damaged zip directory ({_reason(exc)})") from None
        for info in infos:
            name = info.filename
            key = name[:-4] if name.endswith(".npy") else name
            if keys is not None and key not in keys:
                continue
            limit = (
                info.compress_size
                * (1 if info.compress_type == zipfile.ZIP_STORED else DEFLATE_MAX_RATIO)
                + 4096
            )
            if info.file_size > limit:
                raise InputError(
                    path,
                    f"member {name!r} claims {info.file_size} B from "
                    f"{info.compress_size} B: damaged",
                )
            try:
                fh = zf.open(info)
            except Exception as exc:
                raise InputError(
                    path, f"member {name!r} cannot be opened ({_reason(exc)})"
                ) from None
            with fh:
                out[key] = read_npy_stream(fh, info.file_size, path, f"array '{key}'")
    if not out:
        raise InputError(path, "empty .npz (no arrays)")
    return out

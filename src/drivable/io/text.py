"""Small text files a user writes by hand (config, rig, calibration, poses), read with one
set of refusals: a folder, a missing file, bytes that are not UTF-8, a read that fails."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import InputError


def read_text_file(path: str | os.PathLike, kind: str) -> str:
    """The file's UTF-8 text, or :class:`InputError` naming it as a ``kind`` file."""
    path = Path(path)
    if path.is_dir():
        raise InputError(path, f"is a folder, not a {kind} file")
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(path, f"no such {kind} file") from None
    except UnicodeDecodeError:
        raise InputError(path, f"{kind} file is not UTF-8 text") from None
    except OSError as exc:
        raise InputError(path, f"cannot read the {kind} file ({exc.strerror})") from None

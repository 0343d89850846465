"""Small text files a user writes by hand (config, rig, calibration, poses), read with one
set of refusals: a folder, a missing file, bytes that are not UTF-8, a read that fails."""

from __future__ import annotations

import os
import re
from pathlib import Path

from ..errors import InputError


def read_text_file(path: str | os.PathLike, kind: str) -> str:
    """The file's UTF-8 text, or :class:`InputError` naming it as a ``kind`` file."""
    import stat

    path = Path(path)
    if path.is_dir():
        raise InputError(path, f"is a folder, not a {kind} file")
    try:
        info = path.stat()
    except FileNotFoundError:
        raise InputError(path, f"no such {kind} file") from None
    except OSError as exc:
        raise InputError(path, f"cannot read the {kind} file ({exc.strerror})") from None
    if not stat.S_ISREG(info.st_mode):  # a FIFO would hang, /dev/zero fill the memory
        raise InputError(path, f"is not a regular file (a device or a pipe), not a {kind} file")
    if info.st_size > MAX_TEXT_BYTES:
        raise InputError(
            path,
            f"is {info.st_size / 1e6:.0f} MB: a {kind} file is at most "
            f"{MAX_TEXT_BYTES // 10**6} MB",
        )
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(path, f"no such {kind} file") from None
    except UnicodeDecodeError:
        raise InputError(path, f"{kind} file is not UTF-8 text") from None
    except OSError as exc:
        raise InputError(path, f"cannot read the {kind} file ({exc.strerror})") from None
    text = text.removeprefix("\ufeff")  # a byte-order mark, as some editors write: not text
    long = _LONG_NUMBER.search(text)
    if long:
        line = text.count("\n", 0, long.start()) + 1
        raise InputError(path, f"line {line}: a number of {len(long[0])} digits")
    return text


# a hand-written file (config, robot file, rig, poses, calibration) is far smaller (ours)
MAX_TEXT_BYTES = 10_000_000

# a number written with more characters than this is no measurement: refused before Python
# turns it into an int (which takes quadratic time, and refuses 4300 digits with a traceback)
MAX_NUMBER_CHARS = 100
_LONG_NUMBER = re.compile(rf"\d{{{MAX_NUMBER_CHARS + 1},}}")


def _bounded(convert):
    def parse(text: str):
        if len(text) > MAX_NUMBER_CHARS:
            raise ValueError(f"a number of {len(text)} characters")
        return convert(text)

    return parse


def loads_json(text: str):
    """``json.loads`` with every number bounded in length (:data:`MAX_NUMBER_CHARS`); a
    longer one is a :class:`ValueError`, as malformed JSON is."""
    import json

    return json.loads(text, parse_int=_bounded(int), parse_float=_bounded(float))

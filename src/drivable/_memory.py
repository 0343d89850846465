"""The memory budget: what a large allocation may take, checked before it is made.

Default: the memory available now (``MemAvailable`` in ``/proc/meminfo``) less a margin of
10 % of the machine's memory (at least 256 MiB), so that the tool refuses with one line
instead of meeting the kernel's OOM killer. ``--max-memory SIZE`` (every command) or
``DRIVABLE_MAX_MEMORY`` sets it: ``4G``, ``512M``, ``800000000``.
"""

from __future__ import annotations

import os
import re

from .errors import InputError

_limit: int | None = None
MIN_BUDGET = 64 * 2**20  # the budget is never less than this (a machine nearly full)
_UNITS = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def parse_size(text: str, source: object = "--max-memory") -> int:
    """Bytes of ``4G``, ``512M``, ``100k`` or a plain number (binary units)."""
    match = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([kKmMgGtT]?)i?[bB]?\s*", str(text))
    if not match:
        raise InputError(source, f"{text!r} is not a size (say 4G, 512M or bytes)")
    value = float(match[1]) * _UNITS[match[2].lower()]
    if not 2**20 <= value <= 2**50:
        raise InputError(source, f"{text!r} is outside 1M .. 1024T")
    return int(value)


def set_max_memory(text: str | None) -> None:
    global _limit
    _limit = None if text is None else parse_size(text)


def _meminfo() -> dict[str, int]:
    try:
        with open("/proc/meminfo") as fh:
            rows = (line.split() for line in fh)
            return {r[0].rstrip(":"): int(r[1]) * 1024 for r in rows if len(r) >= 2}
    except (OSError, ValueError):
        return {}


def budget() -> int:
    """Bytes a single allocation plan may use now."""
    if _limit is not None:
        return _limit
    env = os.environ.get("DRIVABLE_MAX_MEMORY", "").strip()
    if env:
        return parse_size(env, "DRIVABLE_MAX_MEMORY")
    info = _meminfo()
    total = info.get("MemTotal") or os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    available = info.get("MemAvailable", total)
    return max(available - max(total // 10, 256 * 2**20), MIN_BUDGET)


def gib(n: float) -> str:
    return f"{n / 2**30:.2f} GiB" if n < 10 * 2**30 else f"{n / 2**30:.0f} GiB"


def check_memory(estimate: float, source: object, what: str, hint: str) -> None:
    """Refuse ``what`` (``estimate`` bytes) where it exceeds the budget, in one line."""
    if estimate <= MIN_BUDGET and _limit is None and not os.environ.get("DRIVABLE_MAX_MEMORY"):
        return  # within the least budget there is: no need to read /proc/meminfo (0.3 ms)
    allowed = budget()
    if estimate > allowed:
        raise InputError(
            source,
            f"{what} needs about {gib(estimate)}, more than the {gib(allowed)} allowed "
            f"(available memory less a margin; --max-memory to change): {hint}",
        )

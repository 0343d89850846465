"""The memory budget: what a large allocation may take, checked before it is made.

Default: the memory available now (``MemAvailable`` in ``/proc/meminfo``) less a margin of
10 % of the machine's memory (at least 256 MiB), so that the tool refuses with one line
instead of meeting the kernel's OOM killer; under ``ulimit -v`` (``RLIMIT_AS``) or a
cgroup's ``memory.max`` the room left below that limit, where it is less.
``--max-memory SIZE`` (every command) or ``DRIVABLE_MAX_MEMORY`` sets it: ``4G``, ``512M``,
``800000000``.
"""

from __future__ import annotations

import os
import re

from .errors import InputError

_limit: int | None = None
MIN_BUDGET = 64 * 2**20  # the budget is never less than this (a machine nearly full)
PROC_CGROUP = "/proc/self/cgroup"  # where this process's cgroups are listed
CGROUP_ROOT = "/sys/fs/cgroup"  # where cgroup v2 (and v1's memory/) is mounted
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


def _read_int(path: str) -> int | None:
    try:
        with open(path) as fh:
            text = fh.read(64).strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None  # "max": no limit


def _address_space_left() -> int | None:
    """Bytes of address space left under ``ulimit -v`` (``RLIMIT_AS``), or None."""
    import resource

    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY or soft <= 0:
        return None
    used = 0
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    used = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    return soft - used


def _cgroup_left() -> int | None:
    """Bytes left below this process's cgroup memory limit (v2, or v1), or None."""
    try:
        with open(PROC_CGROUP) as fh:
            entries = [line.strip().split(":", 2) for line in fh]
    except OSError:
        return None
    for entry in entries:
        if len(entry) != 3:
            continue
        hierarchy, controllers, path = entry
        if hierarchy == "0" and controllers == "":  # v2: one unified hierarchy
            base = CGROUP_ROOT + path.rstrip("/")
            limit, current = f"{base}/memory.max", f"{base}/memory.current"
        elif "memory" in controllers.split(","):
            base = CGROUP_ROOT + "/memory" + path.rstrip("/")
            limit, current = f"{base}/memory.limit_in_bytes", f"{base}/memory.usage_in_bytes"
        else:
            continue
        cap = _read_int(limit)
        if cap is None or cap >= 2**60:  # v1 writes 'no limit' as a huge number
            continue
        return cap - (_read_int(current) or 0)
    return None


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
    allowed = available - max(total // 10, 256 * 2**20)
    for left in (_address_space_left(), _cgroup_left()):
        if left is not None:  # a limit below the machine's: its room, less a tenth
            allowed = min(allowed, left - left // 10)
    return max(allowed, MIN_BUDGET)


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
            f"(the memory available, or left under ulimit -v or a cgroup's limit, less a margin; "
            f"--max-memory to change): {hint}",
        )

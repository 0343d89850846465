"""How many threads the compiled kernels use, and the pool that runs their pieces.

The kernels release the GIL (numba ``nogil``), so one call can be split into pieces that run
on a thread pool at once: per-point passes by ranges of points, grid passes by bands of rows,
the hierarchical PCA by runs of its first macro-regions. Every piece writes its own part of
the output and keeps the serial order of any sum, so the results are bit for bit those of one
thread. Default: all the cores this process may run on; ``DRIVABLE_THREADS`` or
:func:`set_threads` change it (1: everything in the calling thread).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_threads: int | None = None


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _from_environment() -> int | None:
    text = os.environ.get("DRIVABLE_THREADS", "").strip()
    if not text:
        return None
    from .errors import InputError

    try:
        n = int(text)
    except ValueError:
        raise InputError("DRIVABLE_THREADS", f"{text!r} is not a whole number") from None
    if n < 1:
        raise InputError("DRIVABLE_THREADS", f"{text!r} is under 1")
    return n


def set_threads(n: int | None) -> None:
    """Use ``n`` threads (None: ``DRIVABLE_THREADS``, else all cores)."""
    global _threads
    if n is not None and (int(n) != n or n < 1):
        raise ValueError(f"threads must be a whole number of at least 1, got {n!r}")
    _threads = None if n is None else int(n)


def threads() -> int:
    """The number of threads a kernel call may use now."""
    if _threads is not None:
        return _threads
    return _from_environment() or available_cores()


def ranges(n: int, min_piece: int) -> list[tuple[int, int]]:
    """``[0, n)`` cut into at most :func:`threads` contiguous pieces of at least
    ``min_piece`` (fewer where ``n`` is small: a piece must pay for its hand-over)."""
    pieces = max(1, min(threads(), n // max(min_piece, 1)))
    if pieces == 1:  # most calls on a small scan: no bounds to work out
        return [(0, n)]
    bounds = [n * k // pieces for k in range(pieces + 1)]
    return [(bounds[k], bounds[k + 1]) for k in range(pieces)]


def run_pieces(fn: Callable[[int, int], object], pieces: list[tuple[int, int]]) -> list:
    """``fn(start, stop)`` for every piece, the first in the calling thread and the others on
    the pool at once; the results in the pieces' order."""
    if len(pieces) == 1:
        return [fn(*pieces[0])]
    if not pieces:
        return []
    pool = _get_pool(len(pieces) - 1)
    futures = [pool.submit(fn, *p) for p in pieces[1:]]
    first = fn(*pieces[0])
    return [first] + [f.result() for f in futures]


def _get_pool(size: int) -> ThreadPoolExecutor:
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size < size:
            # a smaller pool another call may still hold is left to finish its pieces
            _pool = ThreadPoolExecutor(max_workers=size, thread_name_prefix="drivable-kernel")
            _pool_size = size
        return _pool


def per_point(kernel, n: int, pointwise: tuple, shared: tuple, min_piece=250_000) -> None:
    """``kernel(*pointwise[start:stop], *shared)`` over ranges of ``n`` points at once, each
    ``pointwise`` array (the outputs among them, which the kernel fills in place) sliced to
    the piece, the ``shared`` ones whole."""
    run_pieces(lambda s, e: kernel(*(a[s:e] for a in pointwise), *shared), ranges(n, min_piece))

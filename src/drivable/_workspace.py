"""Scratch arrays that one thread's classifications reuse from scan to scan.

A scan's largest arrays live only while it is classified: the summed-area table of the cell
moments, the height ranges, the PCA planes. Fresh memory costs a page fault per 4 KiB the
first time it is written (about 0.25 ms a MiB here), and the C allocator hands such large
blocks back to the system when they are freed, so every scan paid for them again. Inside
:func:`reusing` (what :func:`drivable.pipeline.classify` runs in), :func:`scratch` returns a
view into a buffer this thread keeps for that name, grown as needed; outside it, a fresh
array. A scratch array must not outlive the call: nothing in a ``Result`` is one.
"""

from __future__ import annotations

import math
import threading
from contextlib import contextmanager

import numpy as np

# a buffer larger than this is not kept (a huge grid's memory goes back after its scan)
MAX_KEPT_BYTES = 64 * 2**20

_local = threading.local()


@contextmanager
def reusing():
    """Within this block, :func:`scratch` in this thread reuses its buffers."""
    before = getattr(_local, "active", False)
    _local.active = True
    try:
        yield
    finally:
        _local.active = before


def scratch(name: str, shape, dtype=np.float64) -> np.ndarray:
    """An uninitialised C-contiguous array for the current call: in :func:`reusing`, a view
    into this thread's buffer ``name`` (each name for one array at a time); else new."""
    if not getattr(_local, "active", False):
        return np.empty(shape, dtype)
    size = int(shape) if isinstance(shape, (int, np.integer)) else math.prod(shape)
    buffers = _local.__dict__.setdefault("buffers", {})
    key = (name, dtype)  # float64 is both np.float64 and np.dtype("f8"): two keys at most
    buf = buffers.get(key)
    if buf is None or buf.size < size:
        dtype = np.dtype(dtype)
        buf = np.empty(size, dtype)
        if buf.nbytes <= MAX_KEPT_BYTES:
            buffers[key] = buf
        else:
            buffers.pop(key, None)
    return buf[:size].reshape(shape)


def release() -> None:
    """Drop this thread's buffers (their memory goes back once nothing views it): a
    measurement of a call's memory then sees its scratch arrays too."""
    _local.__dict__.pop("buffers", None)

"""The Dask client every many-input job uses (batches, many-frame evaluation): an existing
scheduler's, or a local cluster of worker processes on 127.0.0.1, its memory checked first."""

from __future__ import annotations

import os

from .errors import InputError

# a worker process with drivable's kernels loaded and one scan at work: 235 MiB measured
# (numba, scipy and a 4M-cell grid's base), rounded up
WORKER_BYTES = 256 * 2**20


def dask_client(workers: int | None, scheduler: str | None):
    """``(client, cluster)``: ``scheduler``'s (cluster None), or a new local cluster of
    ``workers`` processes (all cores where None), one thread each."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--workers", "batches need dask: pip install 'drivable[batch]'") from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout=10), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(scheduler, f"cannot reach the Dask scheduler ({exc})") from None
    n = workers or os.cpu_count() or 1
    from ._memory import check_memory

    check_memory(
        n * WORKER_BYTES, "--workers", f"a local cluster of {n} workers", "fewer --workers"
    )
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
    )
    return Client(cluster), cluster

"""Compiling every kernel ahead of the first real run (``drivable compile``).

The kernels are numba functions cached on disk beside their modules, so the first run of a
fresh install compiles them once (about ten seconds on a small machine). This runs the
pipeline's paths on small inputs, one path per process and the paths at once, so that the
compile is paid at install, on all cores, and the first ``drivable demo`` loads it.
"""

from __future__ import annotations

import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path


def _sweep_path() -> None:
    """The demo's path: a simulated sweep, classified, every output and picture written."""
    from .outputs import write_result
    from .pipeline import classify
    from .sim import build_scene, simulate_sweep

    sweep, _ = simulate_sweep(build_scene("arena", 0), seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        write_result(classify(sweep), Path(tmp), source="warm-up", pictures="all")


def _cloud_path() -> None:
    """A LiDAR cloud's path: with the sensor's height and found from the data, with rings."""
    import numpy as np

    from .config import make_config
    from .outputs import write_result
    from .pipeline import classify
    from .sim.lidar import simulate_lidar, street
    from .types import Cloud

    pts, ring, _ = simulate_lidar(street(np.random.default_rng(0), 1.73), 1.73, seed=0)
    cloud = Cloud(pts, np.arange(len(pts)), len(pts), ring=ring)
    classify(cloud, config=make_config("lidar", {"robot": {"sensor_height": 1.73}}))
    for data, pictures in ((cloud, "fast"), (pts.astype(np.float32), "all")):
        with tempfile.TemporaryDirectory() as tmp:
            write_result(classify(data), Path(tmp), source="warm-up", pictures=pictures)


PATHS = (_sweep_path, _cloud_path)


def _run(index: int) -> float:
    t0 = time.perf_counter()
    PATHS[index]()
    return time.perf_counter() - t0


def compile_kernels(processes: int | None = None) -> float:
    """Run every path once, each in a process of its own (at most ``processes`` at once,
    default one per path): the kernels they call are compiled into the on-disk cache.
    Returns the wall time in seconds."""
    t0 = time.perf_counter()
    n = len(PATHS) if processes is None else max(1, min(processes, len(PATHS)))
    # spawn: a fresh interpreter each, no forked copy of this one's threads
    with ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn")) as pool:
        list(pool.map(_run, range(len(PATHS))))
    return time.perf_counter() - t0

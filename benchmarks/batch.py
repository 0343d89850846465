"""Batch throughput on Dask: the SemanticKITTI scans (each copied 30 times as separate
inputs) read, classified and written one at a time in this process, then as a batch on a
warm local cluster of 1 and of 2 workers (`drivable classify DIR --workers N`, pictures
off). Scans per second,
the speed-up, and what a SemanticKITTI-sized run (23,201 labelled scans) costs on N workers.

    python benchmarks/batch.py DATA_DIR
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from drivable.batch import run_batch
from drivable.bench import machine, markdown_table, today

COPIES = 30
SEMANTICKITTI_SCANS = 23_201
DASK_TASK_OVERHEAD_S = 1e-3  # distributed's documentation: about 1 ms of scheduler time a task


def main() -> None:
    from distributed import LocalCluster

    from drivable.batch import classify_one

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    args = ap.parse_args()
    scans = sorted((args.data / "semantickitti_squeezesegv3").glob("*.bin"))
    tmp = Path(tempfile.mkdtemp())
    inputs = []
    for k in range(COPIES):
        for scan in scans:
            dst = tmp / "in" / f"{scan.stem}_{k:02d}.bin"
            dst.parent.mkdir(exist_ok=True)
            shutil.copy(scan, dst)
            inputs.append(dst)
    classify_one(str(inputs[0]), str(tmp / "warm"), "fused", {}, "none", None)
    t0 = time.perf_counter()
    for i, p in enumerate(inputs):  # the same work as a task: read, classify, write
        classify_one(str(p), str(tmp / "serial" / f"{i}"), "fused", {}, "none", None)
    serial = len(inputs) / (time.perf_counter() - t0)
    rows = [["one at a time, in this process", 1, f"{serial:.1f}", "1.00"]]
    rates = {}
    for workers in (1, 2):
        with LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            host="127.0.0.1",
        ) as cluster:
            # warm: each worker loads the compiled kernels once, as in any long run
            run_batch(
                inputs[: 2 * workers],
                tmp / f"warm{workers}",
                pictures="none",
                scheduler=cluster.scheduler_address,
            )
            t0 = time.perf_counter()
            run_batch(
                inputs, tmp / f"out{workers}", pictures="none", scheduler=cluster.scheduler_address
            )
            rate = len(inputs) / (time.perf_counter() - t0)
        rates[workers] = rate
        rows.append(
            ["batch on a warm local cluster", workers, f"{rate:.1f}", f"{rate / serial:.2f}"]
        )
    per_scan = 2 / rates[2]  # seconds a scan takes one worker, with two of them running
    print(f"Batch throughput, {len(inputs)} SemanticKITTI scans, {today()}, {machine()}")
    print(f"command: python benchmarks/batch.py {args.data}\n")
    print(markdown_table(["run", "workers", "scans/s", "vs one at a time"], rows))
    print(
        f"\n2 workers against 1: {rates[2] / rates[1]:.2f} times (target 1.7); against one "
        f"at a time in one process: {rates[2] / serial:.2f} times\n"
    )
    paper = [
        [
            n,
            f"{SEMANTICKITTI_SCANS * per_scan / n / 60:.1f}",
            f"{n / per_scan:.0f}",
            f"{1 / DASK_TASK_OVERHEAD_S:.0f}",
        ]
        for n in (1, 2, 8, 32, 128, 512)
    ]
    print(
        markdown_table(
            [
                "workers",
                f"minutes for {SEMANTICKITTI_SCANS:,} scans",
                "tasks/s the workers finish",
                "tasks/s the scheduler handles",
            ],
            paper,
        )
    )
    print(
        f"\n(on paper, from the measured {1000 * per_scan:.0f} ms a scan and a worker: the "
        f"scheduler becomes the limit near {per_scan / DASK_TASK_OVERHEAD_S:.0f} workers)"
    )
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()

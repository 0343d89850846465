"""Time per pipeline stage on a simulated 75k-reading sweep (the default arena), and time and
peak memory of the fused method on a 10-million-point cloud.

    python benchmarks/stages.py [--runs 10] [--big 10000000]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from drivable import set_threads
from drivable.bench import (
    machine,
    markdown_table,
    synthetic_ground_cloud,
    thread_speedup,
    today,
)
from drivable.pipeline import classify
from drivable.sim import build_scene, simulate_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--big", type=int, default=10_000_000)
    args = ap.parse_args()
    sweep, _ = simulate_sweep(build_scene("arena", 0), seed=0)
    set_threads(1)  # the per-stage split on one thread; all cores below
    classify(sweep)  # warm-up (loads compiled kernels)
    per_stage: dict[str, list] = {}
    totals = []
    for _ in range(args.runs):
        t0 = time.perf_counter()
        r = classify(sweep)
        totals.append(time.perf_counter() - t0)
        for k, v in r.seconds.items():
            per_stage.setdefault(k, []).append(v)
    rows = [[k, f"{1000 * np.median(v):.1f}"] for k, v in per_stage.items()]
    rows.append(["total", f"{1000 * np.median(totals):.1f}"])
    print(
        f"Fused pipeline on a {sweep.shape[0]} x {sweep.shape[1]} sweep ({sweep.n_readings:,} "
        f"readings), median of {args.runs} runs, {today()}, {machine()}"
    )
    print(f"command: python benchmarks/stages.py --runs {args.runs}\n")
    print(markdown_table(["stage", "ms"], rows))
    set_threads(None)
    print("\nThe pictures of that sweep, each written alone (ms, median):\n")
    print(pictures_table(r, args.runs))

    # the simulator: a thesis-style nod of 111 scans through an arena of 201 boxes
    from drivable.sim import scenes as S
    from drivable.sim.scene import Scene

    rng = np.random.default_rng(0)
    big = Scene("201 boxes", "", [S._floor(), *S._walls(), *S.stepfield(rng, 1.0, -0.7, 14, 14)])
    plan = np.stack([np.zeros(111), np.linspace(0, 44, 111)], axis=1)
    simulate_sweep(big, plan=plan, seed=0)
    times = []
    for _ in range(max(args.runs // 2, 1)):
        t0 = time.perf_counter()
        sim_sweep, _ = simulate_sweep(big, plan=plan, seed=0)
        times.append(time.perf_counter() - t0)
    print(
        f"\nsimulator: {sim_sweep.n_readings:,} readings (111 x 682) through {len(big.boxes)} "
        f"boxes, truth per reading and per cell included: {1000 * np.median(times):.0f} ms"
    )

    if args.big:
        n = args.big
        pts = synthetic_ground_cloud(n)
        tracemalloc.start()
        t0 = time.perf_counter()
        res = classify(pts)
        dt = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        print(
            f"\n{n:,}-point synthetic cloud (lidar profile): {dt:.1f} s, peak Python-traced "
            f"memory {peak:.0f} MiB ({peak * 2**20 / n:.0f} B per point; the input itself is "
            f"{pts.nbytes / 2**20:.0f} MiB), labels {res.counts()}"
        )
        del res
        print("\n" + cli_rss(pts.astype(np.float32)))
        print("\n" + threads_table(sweep, pts, args.runs))


def pictures_table(result, runs: int) -> str:
    """Each picture of ``result`` written ``runs`` times after a warm-up: classes.png and
    depth.png straight from the arrays (Pillow), features.png and side.png with matplotlib
    (axes and legends)."""
    import tempfile
    from pathlib import Path

    from drivable.outputs import picture_writers

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, draw in picture_writers(result, Path(tmp)).items():
            draw()
            times = []
            for _ in range(runs):
                t0 = time.perf_counter()
                draw()
                times.append(time.perf_counter() - t0)
            rows.append([name, f"{1000 * np.median(times):.1f}"])
    return markdown_table(["picture", "ms"], rows)


def threads_table(sweep, big_cloud, runs: int) -> str:
    """One thread against all cores (``--threads``), alternating, on the demo's sweep, a
    KITTI-sized cloud (the big cloud's first 124,668 points) and the big cloud."""
    rows = []
    for name, data, n_runs in (
        (f"sweep {sweep.shape[0]} x {sweep.shape[1]}", sweep, runs),
        ("cloud of 124,668 points", big_cloud[:124_668], runs),
        (f"cloud of {len(big_cloud):,} points", big_cloud, max(runs // 3, 2)),
    ):
        s = thread_speedup(data, n_runs)
        rows.append(
            [name, f"{s['ms_one_thread']:.1f}", f"{s['ms_all_cores']:.1f}", f"{s['speedup']:.2f}"]
        )
    return markdown_table(
        ["input", "ms, 1 thread", f"ms, all {s['cores']} cores", "speed-up"], rows
    )


def cli_rss(points: np.ndarray) -> str:
    """The process' peak RSS of `drivable classify CLOUD.npy` (the whole process, as
    `/usr/bin/time -v` reports it), for each --pictures setting, and for one tenth of the
    cloud: what a user's machine needs, and how it grows with N."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    def peak_mib(path: Path, pictures: str) -> float:
        out = path.parent / f"out-{pictures}-{path.stem}"
        cmd = [sys.executable, "-c", "from drivable.cli import main; main()"]
        cmd += ["classify", str(path), "--out", str(out), "--pictures", pictures]
        # a child of its own, so that its peak is its own (ru_maxrss of the children waited
        # for is the largest of them: measure the smaller runs first)
        run = subprocess.run(
            [sys.executable, "-c", _MEASURE, *cmd], capture_output=True, text=True, check=True
        )
        return float(run.stdout.split()[-1]) / 1024

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        small = Path(tmp) / "tenth.npy"
        big = Path(tmp) / "cloud.npy"
        np.save(small, points[: len(points) // 10])
        np.save(big, points)
        base = peak_mib(small, "none")
        for pictures in ("none", "fast", "all"):
            rows.append((pictures, peak_mib(big, pictures)))
    n = len(points)
    per_point = (rows[0][1] - base) * 2**20 / (n - n // 10)
    text = ", ".join(f"--pictures {p}: {m:.0f} MiB ({m * 2**20 / 1e9:.2f} GB)" for p, m in rows)
    return (
        f"`drivable classify` of the {n:,}-point cloud as float32 .npy, the process' peak RSS: "
        f"{text}; {base:.0f} MiB for a tenth of it, so {per_point:.0f} B a point more"
    )


_MEASURE = """
import resource, subprocess, sys
subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL)
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
"""


if __name__ == "__main__":
    main()

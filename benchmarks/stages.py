"""Time per pipeline stage on a simulated 75k-reading sweep (the default arena), and time and
peak memory of the fused method on a 10-million-point cloud.

    python benchmarks/stages.py [--runs 10] [--big 10000000]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from drivable.bench import machine, markdown_table, today
from drivable.pipeline import classify
from drivable.sim import build_scene, simulate_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--big", type=int, default=10_000_000)
    args = ap.parse_args()
    sweep, _ = simulate_sweep(build_scene("arena", 0), seed=0)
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
        rng = np.random.default_rng(0)
        n = args.big
        pts = np.column_stack(
            [rng.uniform(-70, 70, n), rng.uniform(-70, 70, n), rng.normal(-1.73, 0.03, n)]
        )
        # 5 % of the points on 60 boxes of 2 x 2 m standing on the ground
        box = rng.random(n) < 0.05
        centres = rng.uniform(-60, 60, size=(60, 2))
        which = rng.integers(0, 60, box.sum())
        pts[box, :2] = centres[which] + rng.uniform(-1, 1, (box.sum(), 2))
        pts[box, 2] = rng.uniform(-1.7, 0.3, box.sum())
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


if __name__ == "__main__":
    main()

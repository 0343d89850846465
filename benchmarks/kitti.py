"""Ground segmentation on SemanticKITTI scans: drivable's fused method against Patchwork++,
side by side in one process, on the same scans.

    python benchmarks/kitti.py DATA_DIR [--runs 10] [--json out.json]

DATA_DIR holds NNNNNN.bin and NNNNNN.label (e.g. shared/data/real/semantickitti_squeezesegv3).
Ground = our "drivable" label; scores by the Patchwork++ protocol (and Patchwork's).
Patchwork++ comes from the optional extra: pip install 'drivable[bench]'. Both get the
sensor's height: Patchwork++ its default 1.723 m, ours the same (--sensor-height).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from drivable import classify, set_threads
from drivable.bench import bench_clouds, clouds_markdown, machine, thread_speedup, today
from drivable.config import make_config
from drivable.io import read_cloud


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--json", default=None)
    ap.add_argument("--sensor-height", type=float, default=1.723)
    args = ap.parse_args()
    if not args.data.is_dir() or not any(args.data.glob("*.label")):
        print(
            f"skipped: no SemanticKITTI .bin/.label scans at {args.data} (real data is not "
            "shipped with drivable; see the README)"
        )
        return 0
    res = bench_clouds([args.data], runs=args.runs, sensor_height=args.sensor_height)
    print(
        f"SemanticKITTI ground, {len(res['scans'])} scans, {args.runs} runs each after a "
        f"warm-up, {today()}, {machine()}"
    )
    print(
        f"command: python benchmarks/kitti.py {args.data} --runs {args.runs} "
        f"--sensor-height {args.sensor_height}\n"
    )
    print(clouds_markdown(res))
    config = make_config("lidar", {"robot": {"sensor_height": args.sensor_height}})
    # where the time goes: the fused method's stages on one thread, median over the scans
    set_threads(1)
    stages: dict[str, list] = {}
    for p in sorted(args.data.glob("*.bin")):
        pts = read_cloud(p).points
        classify(pts, config=config)
        for _ in range(args.runs):
            for k, v in classify(pts, config=config).seconds.items():
                stages.setdefault(k, []).append(1000 * v)
    set_threads(None)
    split = ", ".join(f"{k} {np.median(v):.1f}" for k, v in stages.items())
    print(f"\nper stage on one thread (ms, median): {split}")
    # the same scans on all cores (the `threads` option's default)
    speed = [
        thread_speedup(read_cloud(p).points, args.runs, config)
        for p in sorted(args.data.glob("*.bin"))
    ]
    one = np.median([s["ms_one_thread"] for s in speed])
    all_ = np.median([s["ms_all_cores"] for s in speed])
    print(
        f"\nthe table times one thread, as Patchwork++ runs; with all {speed[0]['cores']} cores "
        f"(`--threads`, default all): median {all_:.1f} ms against {one:.1f} ms on one, "
        f"{one / all_:.2f} times as fast"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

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

from drivable.bench import bench_clouds, clouds_markdown, machine, today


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
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

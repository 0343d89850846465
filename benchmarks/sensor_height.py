"""The sensor's height found from the data: ground F1 without ``--sensor-height`` next to
the F1 with it, on the labelled SemanticKITTI scans and on simulated spinning-LiDAR scans of
a street from 0.3 m (a small robot) to 2.5 m (a truck), level and with the sensor pitched
and rolled by 10 degrees.

    python benchmarks/sensor_height.py DATA_DIR
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from drivable.bench import machine, markdown_table, today
from drivable.config import make_config
from drivable.evaluate import binary_scores, kitti_ground_scores, read_kitti_labels
from drivable.geometry import axis_rotation
from drivable.io import read_cloud
from drivable.pipeline import classify
from drivable.sim.lidar import simulate_lidar, street
from drivable.types import Cloud

KITTI_HEIGHT = 1.723


def with_and_without(cloud, height, score):
    given = classify(cloud, config=make_config("lidar", {"robot": {"sensor_height": height}}))
    found = classify(cloud)
    est = found.sensor_height
    return [
        f"{height:.3f}",
        "-" if est.height is None else f"{est.height:.3f}",
        f"{est.confidence:.2f}",
        f"{score(found):.2f}",
        f"{score(given):.2f}",
        f"{score(found) - score(given):+.2f}",
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    args = ap.parse_args()
    rows = []
    kitti = args.data / "semantickitti_squeezesegv3"
    for scan in sorted(kitti.glob("*.bin")):
        cloud = read_cloud(scan)
        sem = read_kitti_labels(scan.with_suffix(".label"))

        def score(r, sem=sem, cloud=cloud):
            return kitti_ground_scores(r.point_labels == 1, sem, cloud.points[:, 2])["f1"]

        rows.append([f"SemanticKITTI {scan.name}"] + with_and_without(cloud, KITTI_HEIGHT, score))
    for height in (0.3, 0.6, 1.0, 1.73, 2.5):
        for tilt in (None, ("y", 10.0), ("y", -10.0), ("x", 10.0), ("x", -10.0)):
            pts, ring, truth = simulate_lidar(
                street(np.random.default_rng(1), height), height, seed=1
            )
            label = "level"
            if tilt is not None:  # the scan as a pitched or rolled sensor records it
                axis, deg = tilt
                pts = pts @ axis_rotation(axis, np.radians(deg))
                label = f"{'pitch' if axis == 'y' else 'roll'} {deg:+.0f} deg"
            cloud = Cloud(pts, np.arange(len(pts)), len(pts), ring=ring)

            def score(r, truth=truth):
                return 100 * binary_scores(r.point_labels == 1, truth == 1)["f1"]

            rows.append([f"simulated street, {label}"] + with_and_without(cloud, height, score))
    print(f"Sensor height from the data, {today()}, {machine()}")
    print(f"command: python benchmarks/sensor_height.py {args.data}\n")
    print(
        markdown_table(
            [
                "scan",
                "true height (m)",
                "estimated (m)",
                "confidence",
                "ground F1 % without",
                "with",
                "difference",
            ],
            rows,
        )
    )


if __name__ == "__main__":
    main()

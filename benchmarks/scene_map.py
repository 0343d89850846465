"""The multi-scan map of a whole labelled scene (issue #42 item 5): each frame classified
(the ``lidar`` profile, the sensor told 1.84 m above the road), the frames fused into one
log-odds map at their poses as ``drivable map velodyne/*.bin --poses poses.txt`` fuses them
(:func:`drivable.maps.fuse_results`), and every labelled point of every frame looked up in
the map cell where it lies (placed by its frame's full 3 x 4 pose).

    python benchmarks/scene_map.py SCENE_DIR... [--json out.json]

SCENE_DIR as in benchmarks/scenes.py (``velodyne/*.bin``, ``labels/*.label``,
``poses.txt``; ``../shared/data/real/nuscenes_segnet4d_seq/0001``). Truth per point: the
ground ids (24-27) drivable, the objects' (1-23, 28, 29) not; noise, vegetation and the car
itself (0, 30, 31) and the moving objects (32-39) are left out of the F1. Per scene: the
cell F1 of "drivable" over those points (each point a sample of its cell), its precision
and recall, and the share of points whose cell the map does not know. The moving objects'
trail: the map's obstacle cells that a moving object's point fell in, where no static
object's point ever did and the ground was seen in some frame: the cells a car driving by
leaves behind.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from drivable import classify
from drivable.bench import machine, today
from drivable.config import make_config
from drivable.labels import Label
from drivable.maps import fuse_results

GROUND = (24, 25, 26, 27)
LEFT_OUT = (0, 30, 31)
MOVING = tuple(range(32, 40))
SENSOR_HEIGHT = 1.84  # m: the nuScenes LIDAR_TOP above the road (SOURCES.md §9)


def refuse(message: str):
    """One line on stderr and exit code 2, nothing written."""
    import sys

    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def read_poses_3x4(path: Path, frames: int) -> np.ndarray:
    """The KITTI 3 x 4 sensor-to-world poses ``[K, 3, 4]``; one line naming the file where
    it is missing, has fewer rows than frames, a row that is not 12 numbers, or a 3 x 3
    part that is no rotation."""
    if not path.is_file():
        refuse(f"{path}: missing (the scene's poses)")
    rows = [ln.split() for ln in path.read_text().splitlines() if ln.strip()]
    if len(rows) < frames or any(len(r) != 12 for r in rows):
        refuse(f"{path}: want {frames} rows of 12 numbers, one a frame")
    try:
        poses = np.array(rows, np.float64).reshape(-1, 3, 4)[:frames]
    except ValueError:
        refuse(f"{path}: not numbers")
    for k, pose in enumerate(poses, 1):
        r = pose[:, :3]
        if not np.isfinite(pose).all() or np.abs(r.T @ r - np.eye(3)).max() > 1e-4:
            refuse(f"{path}: row {k} is not a rigid 3 x 4 (its 3 x 3 part no rotation)")
    return poses


def scene_map(folder: Path) -> dict:
    from scenes import read_scene

    frames = read_scene(folder)
    poses = read_poses_3x4(folder / "poses.txt", len(frames))
    told = make_config("lidar", {"robot": {"sensor_height": SENSOR_HEIGHT}})
    results, placed = [], []
    for (_, pts, _), pose in zip(frames, poses):
        results.append(classify(pts[:, :3].astype(np.float64), config=told))
        # the grid in the sensor's frame, fused at the pose's x, y and yaw (drivable map's)
        placed.append([pose[0, 3], pose[1, 3], np.arctan2(pose[1, 0], pose[0, 0])])
    world = fuse_results(results, np.array(placed), told.grid.cell_size, source=folder)
    labels = world.labels()
    spec = world.spec
    h, w = labels.shape
    got, truth, unknown = [], [], 0
    moving_cells, static_cells, ground_cells = set(), set(), set()
    for (_, pts, lab), pose in zip(frames, poses):
        xyz = pts[:, :3].astype(np.float64) @ pose[:, :3].T + pose[:, 3]
        col = np.floor((xyz[:, 0] - spec.origin[0]) / spec.resolution).astype(np.int64)
        row = np.floor((xyz[:, 1] - spec.origin[1]) / spec.resolution).astype(np.int64)
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        flat = np.where(inside, row * w + col, -1)
        cell_label = np.where(inside, labels.reshape(-1)[np.maximum(flat, 0)], Label.UNKNOWN)
        moving_cells.update(flat[np.isin(lab, MOVING) & inside].tolist())
        static = (lab >= 1) & (lab <= 23) | np.isin(lab, (28, 29))
        static_cells.update(flat[static & inside].tolist())
        ground_cells.update(flat[np.isin(lab, GROUND) & inside].tolist())
        scored = ~np.isin(lab, LEFT_OUT + MOVING)
        known = np.isin(cell_label, (Label.DRIVABLE, Label.OBSTACLE))
        unknown += int(np.sum(scored & ~known))
        got.append(cell_label[scored] == Label.DRIVABLE)
        truth.append(np.isin(lab[scored], GROUND))
    g, t = np.concatenate(got), np.concatenate(truth)
    tp = float(np.sum(g & t))
    precision = tp / max(float(np.sum(g)), 1.0)
    recall = tp / max(float(np.sum(t)), 1.0)
    f1 = 2 * precision * recall / max(precision + recall, 1e-12)
    obstacle = labels.reshape(-1) == Label.OBSTACLE
    trail = [c for c in moving_cells - static_cells if c in ground_cells and obstacle[c]]
    return {
        "scene": folder.name,
        "frames": len(frames),
        "f1": 100 * f1,
        "precision": 100 * precision,
        "recall": 100 * recall,
        "unknown_share": unknown / max(len(g), 1),
        "moving_cells": len(moving_cells - static_cells),
        "trail_cells": len(trail),
        "cells": int(h * w),
    }


def markdown(rows: list[dict]) -> str:
    out = [
        "| scene | frames | map cell F1 (drivable) | precision | recall | points in unknown "
        "cells | cells a moving object crossed | of them left obstacle (its trail) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['scene']} | {r['frames']} | {r['f1']:.2f} | {r['precision']:.2f} "
            f"| {r['recall']:.2f} | {100 * r['unknown_share']:.1f} % | {r['moving_cells']} "
            f"| {r['trail_cells']} |"
        )
    return "\n".join(out)


def main() -> int:
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+", type=Path)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = [scene_map(s) for s in args.scenes]
    print(f"The multi-scan map of whole labelled scenes, {today()}, {machine()}")
    print(
        "command: python benchmarks/scene_map.py "
        + " ".join(f"{s.parent.name}/{s.name}" for s in args.scenes)
        + "\n"
    )
    print(markdown(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Whole labelled LiDAR scenes, frame by frame (issue #42): per-frame ground F1, precision
and recall of drivable's default path (the sensor's height found from the data), its told
path (the height given) and Patchwork++ told, scored the same way, in one process on one
thread; per scene the mean, the worst frame and the time ratios against Patchwork++.

    python benchmarks/scenes.py SCENE_DIR... [--sensor-height 1.84] [--runs 3] [--markdown]

A SCENE_DIR holds ``velodyne/NNNNNN.bin`` (float32 x y z intensity) and
``labels/NNNNNN.label`` (uint8 nuScenes-lidarseg ids), as
``shared/data/real/nuscenes_segnet4d_seq/0001``. Ground as SOURCES.md §9 scores it: ids
24-27; left out: 0 (noise), 30 (vegetation), 31 (the car itself). Timing keeps every result
as a caller's loop keeps them (a list of results), each method's frames in turn, the
methods alternating round by round. Patchwork++ from the optional extra (pip install
'drivable[bench]').
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from drivable import classify, set_threads
from drivable.bench import PEER, load_peer, machine, markdown_table, today
from drivable.config import make_config
from drivable.labels import Label

GROUND = (24, 25, 26, 27)
LEFT_OUT = (0, 30, 31)


def read_scene(folder: Path) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``(name, points [N, 4] float32, labels [N] uint8)`` per frame, in name order; one
    line naming the frame where its labels do not match its points."""
    frames = []
    for scan in sorted((folder / "velodyne").glob("*.bin")):
        raw = np.fromfile(scan, np.float32)
        if raw.size % 4:
            raise SystemExit(f"error: {scan}: not float32 x y z intensity ({raw.size} floats)")
        pts = raw.reshape(-1, 4)
        label_path = folder / "labels" / (scan.stem + ".label")
        if not label_path.is_file():
            raise SystemExit(f"error: {label_path}: missing (the labels of {scan.name})")
        labels = np.fromfile(label_path, np.uint8)
        if labels.size != len(pts):
            raise SystemExit(f"error: {label_path}: {labels.size} labels for {len(pts)} points")
        frames.append((scan.stem, pts, labels))
    if not frames:
        raise SystemExit(f"error: {folder}: no velodyne/*.bin")
    return frames


def ground_scores(pred_ground: np.ndarray, labels: np.ndarray) -> dict:
    """Precision, recall and F1 (%) of the ground over the points scored."""
    scored = ~np.isin(labels, LEFT_OUT)
    truth = np.isin(labels, GROUND)[scored]
    pred = pred_ground[scored]
    tp = float(np.sum(pred & truth))
    precision = tp / max(float(pred.sum()), 1.0)
    recall = tp / max(float(truth.sum()), 1.0)
    f1 = 2 * precision * recall / max(precision + recall, 1e-12)
    return {"precision": 100 * precision, "recall": 100 * recall, "f1": 100 * f1}


def run_scene(frames, sensor_height: float, runs: int) -> dict:
    told = make_config("lidar", {"robot": {"sensor_height": sensor_height}})
    default = make_config("lidar")
    peer = load_peer(sensor_height)
    methods = {
        "default": lambda pts: classify(pts[:, :3].astype(np.float64), config=default),
        "told": lambda pts: classify(pts[:, :3].astype(np.float64), config=told),
    }
    if peer is not None:
        methods[PEER] = peer
    # the labels once, then the time of each method over the whole scene, its results kept
    per_frame = {name: [] for name in methods}
    for name, fn in methods.items():
        for _, pts, labels in frames:
            out = fn(pts)
            ground = out if name == PEER else out.point_labels == Label.DRIVABLE
            per_frame[name].append(ground_scores(ground, labels))
    times = {name: [] for name in methods}  # seconds a frame, per round
    for _ in range(runs):
        for name, fn in methods.items():
            kept = []
            t0 = time.perf_counter()
            for _, pts, _ in frames:
                kept.append(fn(pts))  # as a caller's loop keeps its results
            times[name].append((time.perf_counter() - t0) / len(frames))
            del kept
    out = {"frames": len(frames), "points_median": int(np.median([len(p) for _, p, _ in frames]))}
    for name in methods:
        f1 = np.array([s["f1"] for s in per_frame[name]])
        worst = int(np.argmin(f1))
        out[name] = {
            "f1_mean": float(f1.mean()),
            "precision_mean": float(np.mean([s["precision"] for s in per_frame[name]])),
            "recall_mean": float(np.mean([s["recall"] for s in per_frame[name]])),
            "f1_worst": float(f1[worst]),
            "worst_frame": frames[worst][0],
            "ms_per_frame": 1000 * float(np.median(times[name])),
            "f1_per_frame": f1.round(2).tolist(),
        }
    if peer is not None:
        for name in ("default", "told"):
            out[name]["ratio"] = out[name]["ms_per_frame"] / out[PEER]["ms_per_frame"]
    return out


def markdown(results: dict, sensor_height: float, runs: int) -> str:
    rows = []
    for scene, r in results.items():
        for name, label in (("default", "drivable, height from the data"),
                            ("told", f"drivable, told {sensor_height:g} m"),
                            (PEER, f"Patchwork++, told {sensor_height:g} m")):  # fmt: skip
            if name not in r:
                continue
            m = r[name]
            ratio = f"{m['ratio']:.2f}" if "ratio" in m else "1"
            rows.append([
                scene, label, f"{m['f1_mean']:.2f}", f"{m['precision_mean']:.2f}",
                f"{m['recall_mean']:.2f}", f"{m['f1_worst']:.2f} ({m['worst_frame']})",
                f"{m['ms_per_frame']:.2f}", ratio,
            ])  # fmt: skip
    table = markdown_table(
        ["scene", "method", "ground F1 (mean)", "precision", "recall",
         "worst frame F1", "ms a frame", "time / Patchwork++"],
        rows,
    )  # fmt: skip
    first = next(iter(results.values()))
    caption = (
        f"{len(results)} scenes of {first['frames']} frames, about {first['points_median']} "
        f"points each; one thread; the median of {runs} rounds, every result kept as a "
        f"caller's loop keeps them; {today()}, {machine()}"
    )
    return f"{caption}\n\n{table}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", type=Path, nargs="+")
    ap.add_argument("--sensor-height", type=float, default=1.84)  # SOURCES.md §9: the HDL-32E
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    scenes = [s for s in args.scenes if (s / "velodyne").is_dir()]
    if not scenes:
        print(f"skipped: no scene with velodyne/*.bin at {', '.join(map(str, args.scenes))}")
        return 0
    set_threads(1)
    results = {s.name: run_scene(read_scene(s), args.sensor_height, args.runs) for s in scenes}
    set_threads(None)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    print(
        markdown(results, args.sensor_height, args.runs)
        if args.markdown
        else json.dumps(results, indent=1)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

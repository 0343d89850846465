"""Per-method accuracy on the simulator's scenes (several seeds), the thesis' comparison
(4.3.4) as measured data.

    python benchmarks/sim_scenes.py [--seeds 5] [--json out.json]

Per reading within 3.5 m of the sensor, readings whose truth is ambiguous left out:
obstacle F1, false obstacles as a share of drivable readings, and the share of 10 cm cliff
edge pieces with an obstacle cell within 15 cm on the near side.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from _common import machine, markdown_table, today
from drivable.evaluate import cliff_edge_recall, reading_scores
from drivable.pipeline import classify
from drivable.sim import build_scene, simulate_sweep

SCENES = ["stepfield", "bar", "box", "wall", "floor", "ramp15", "ramp30", "slotted", "cliff",
          "hole", "stairs", "arena"]
METHODS = ["variance", "pca", "depth", "fused"]


def run(seeds: int) -> dict:
    results: dict = {}
    for scene in SCENES:
        per = {m: [] for m in METHODS}
        for seed in range(1, seeds + 1):
            sweep, truth = simulate_sweep(build_scene(scene, seed), seed=seed)
            near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
            for m in METHODS:
                r = classify(sweep, m)
                sc = reading_scores(r.point_labels, truth.labels, near)
                rec, pieces = cliff_edge_recall(r.grid.labels, r.grid.origin, r.grid.resolution,
                                                truth.cliff_edges, truth.cliff_normals)
                per[m].append((sc["obstacle"]["f1"], sc["false_obstacle_rate"],
                               rec if pieces else np.nan))
        results[scene] = {m: dict(zip(("obstacle_f1", "false_obstacle_rate", "cliff_edge_recall"),
                                      np.nanmean(np.array(v, float), axis=0).tolist()))
                          for m, v in per.items()}
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    import warnings

    warnings.simplefilter("ignore", RuntimeWarning)
    res = run(args.seeds)
    header = ["scene"] + [f"{m} F1 / FP % / cliff" for m in METHODS]
    rows = []
    for scene, per in res.items():
        row = [scene]
        for m in METHODS:
            v = per[m]
            cliff = "-" if np.isnan(v["cliff_edge_recall"]) else f"{v['cliff_edge_recall']:.2f}"
            row.append(f"{v['obstacle_f1']:.3f} / {100 * v['false_obstacle_rate']:.2f} / {cliff}")
        rows.append(row)
    print(f"Simulated scenes, {args.seeds} seeds each, {today()}, {machine()}")
    print(f"command: python benchmarks/sim_scenes.py --seeds {args.seeds}\n")
    print(markdown_table(header, rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    sys.exit(main())

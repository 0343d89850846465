"""``drivable demo``: the main job on the built-in default. Simulate the default rescue
arena, classify it with the fused method, write every output and score it against the
simulator's truth."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .evaluate import cliff_edge_recall, reading_scores
from .io._atomic import atomic_output_dir
from .outputs import write_result
from .pipeline import classify
from .sim import build_scene, simulate_sweep, write_truth
from .sweep import write_sweep


def run_demo(out: Path, seed: int = 0) -> tuple[dict, dict]:
    """Run the demo into ``out``. Returns the summary and the accuracy against the truth."""
    t0 = time.perf_counter()
    sweep, truth = simulate_sweep(build_scene("arena", seed), seed=seed)
    t_sim = time.perf_counter() - t0
    result = classify(sweep, method="fused")
    max_range = result.config.grid.max_range
    near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= max_range
    sc = reading_scores(result.point_labels, truth.labels, near)
    recall, pieces = cliff_edge_recall(
        result.grid.labels,
        result.grid.origin,
        result.grid.resolution,
        truth.cliff_edges,
        truth.cliff_normals,
        max_range=max_range,
    )
    accuracy = {
        "obstacle_f1": sc["obstacle"]["f1"],
        "obstacle_precision": sc["obstacle"]["precision"],
        "obstacle_recall": sc["obstacle"]["recall"],
        "drivable_f1": sc["drivable"]["f1"],
        "false_obstacle_rate": sc["false_obstacle_rate"],
        "cliff_edge_recall": recall,
        "cliff_edge_pieces": pieces,
        "evaluated_readings": sc["readings"],
        "max_range": max_range,
    }
    with atomic_output_dir(out, kind="demo") as tmp:
        write_sweep(tmp / "arena.npz", sweep)
        write_truth(tmp / "arena.truth.npz", truth, sweep)
        summary = write_result(
            result,
            tmp,
            source="arena.npz",
            seconds={"simulation": t_sim},
            extra={"accuracy_vs_truth": accuracy, "seed": seed},
        )
    return summary, accuracy

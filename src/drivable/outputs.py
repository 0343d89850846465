"""The output folder of ``classify`` and ``demo``: labels, the cloud, the grid, the nav2
map, the configuration, pictures and the summary, written into a folder that
:func:`drivable.io._atomic.atomic_output_dir` renames into place when complete."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import __version__
from .io import ply
from .io._atomic import json_text
from .labels import Label
from .maps import write_cost_map, write_grid_npz, write_nav2_map

SUMMARY = "summary.json"


def summary_dict(result, source: str, seconds: dict, extra: dict | None = None) -> dict:
    """The summary of one classification: counts per label, the grid, the parameters used
    and seconds per stage."""
    cells = np.bincount(result.grid.labels.reshape(-1), minlength=4)
    summary = {
        "drivable_version": __version__,
        "input": source,
        "method": result.method,
        "profile": result.config.profile,
        "readings": int(result.point_labels.size),
        "points": int(len(result.cloud)),
        "reading_labels": result.counts(),
        "cell_labels": {Label(i).name.lower(): int(cells[i]) for i in range(4)},
        "grid": {
            "shape": list(result.grid.labels.shape),
            "origin": list(result.grid.origin),
            "resolution": result.grid.resolution,
        },
        "seconds": {k: round(v, 6) for k, v in seconds.items()},
        "sensor_height": None if result.sensor_height is None else result.sensor_height.as_dict(),
        "sensor": {"position": [float(v) for v in result.sensor], "source": result.sensor_source},
        "config": result.config.model_dump(),
    }
    if extra:
        summary.update(extra)
    return summary


def labels_as_cost(labels: np.ndarray) -> np.ndarray:
    """The cost of labels alone: 0 drivable, 100 obstacle, -1 unknown or out of range."""
    cost = np.full(labels.shape, -1.0, np.float32)
    cost[labels == Label.DRIVABLE] = 0.0
    cost[labels == Label.OBSTACLE] = 100.0
    return cost


def write_result(
    result,
    directory: Path,
    *,
    source: str,
    pictures: bool = True,
    extra: dict | None = None,
    seconds: dict | None = None,
) -> dict:
    """Write every output of ``classify`` into ``directory`` (which exists) and return the
    summary. ``pictures``: ``all`` (or True), ``fast`` (the pictures drawn straight from the
    arrays: classes.png, depth.png) or ``none`` (or False). ``seconds`` adds stages timed
    outside :func:`~drivable.pipeline.classify` (e.g. the simulation); the files' and
    pictures' own times are added too."""
    pictures = {True: "all", False: "none"}.get(pictures, pictures)
    t0 = time.perf_counter()
    grid = result.grid
    np.save(directory / "point_labels.npy", result.point_labels)
    # the classified points with their labels, for `drivable view` and any PLY viewer
    ply.write(
        directory / "points.ply",
        result.cloud.points,
        labels=result.cloud.per_point(result.point_labels),
    )
    write_grid_npz(directory / "grid.npz", grid.labels, grid.origin, grid.resolution, grid.layers)
    write_nav2_map(directory, grid.labels, grid.origin, grid.resolution)
    # the graded cost for a planner that takes it (nav2's raw mode); a method that makes no
    # ground (variance, depth) grades nothing: 0 drivable, 100 obstacle, -1 else
    cost = grid.layers["cost"] if "cost" in grid.layers else labels_as_cost(grid.labels)
    write_cost_map(directory, cost, grid.origin, grid.resolution)
    (directory / "config.json").write_text(json_text(result.config.model_dump()))
    all_seconds = {**result.seconds, **(seconds or {})}
    seconds_files = time.perf_counter() - t0
    if pictures != "none":
        t1 = time.perf_counter()
        write_pictures(
            result,
            directory,
            title=f"{Path(source).name}: {result.method}",
            fast=pictures == "fast",
        )
        all_seconds["pictures"] = time.perf_counter() - t1
    all_seconds["outputs"] = seconds_files
    summary = summary_dict(result, source, all_seconds, extra)
    (directory / SUMMARY).write_text(json_text(summary))
    return summary


def write_pictures(result, directory: Path, title: str = "", fast: bool = False) -> None:
    """``classes.png`` and, for sweeps, ``depth.png`` (drawn from the arrays, milliseconds);
    unless ``fast``, ``features.png`` and ``side.png`` too (matplotlib: axes and legends)."""
    for draw in picture_writers(result, directory, title, fast).values():
        draw()


def picture_writers(result, directory: Path, title: str = "", fast: bool = False) -> dict:
    """The pictures :func:`write_pictures` writes, by file name, each a function of no
    arguments that draws it (so that a benchmark can time them one by one)."""
    from . import viz

    # a file name that is not UTF-8 (surrogates) is drawn with its bytes escaped: matplotlib
    # and Pillow refuse it as text
    title = title.encode("utf-8", "backslashreplace").decode("utf-8")
    grid = result.grid
    labels_per_point = result.cloud.per_point(result.point_labels)
    writers = {
        "classes.png": lambda: viz.write_classes_png(
            directory / "classes.png",
            grid.labels,
            grid.origin,
            grid.resolution,
            points=result.cloud.points,
            point_labels=labels_per_point,
            sensor_xy=result.sensor[:2],
            title=title,
        )
    }
    if result.depth is not None and result.depth_image_shape is not None:
        marks = (
            result.point_labels.reshape(result.depth_image_shape) == Label.OBSTACLE
        ) & result.depth.obstacle
        writers["depth.png"] = lambda: viz.write_depth_png(
            directory / "depth.png",
            result.depth,
            marks | result.depth.obstacle,
            look=result.depth.look,
            title=title,
        )
    if not fast:
        writers["features.png"] = lambda: viz.write_features_png(
            directory / "features.png", grid.layers, grid.origin, grid.resolution, title=title
        )
        writers["side.png"] = lambda: viz.write_side_png(
            directory / "side.png",
            result.cloud.points,
            labels_per_point,
            max_range=result.config.grid.max_range,
            title=title,
        )
    return writers

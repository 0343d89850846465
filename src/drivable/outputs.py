"""The output folder of ``classify`` and ``demo``: written to a temporary folder beside DIR
and renamed into place, so a failed run leaves no half-written DIR and a good DIR is only
replaced by a complete new one."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from . import __version__
from .errors import InputError
from .labels import Label
from .maps import write_grid_npz, write_nav2_map

OUR_MARKER = "summary.json"


@contextmanager
def atomic_output_dir(out_dir: str | os.PathLike):
    """Yield a temporary folder; on success it becomes ``out_dir``. An existing ``out_dir``
    that is not empty and not one of ours (no ``summary.json``) is never replaced."""
    out = Path(out_dir)
    if out.exists():
        if not out.is_dir():
            raise InputError(out, "exists and is not a folder")
        if any(out.iterdir()) and not (out / OUR_MARKER).exists():
            raise InputError(out, "exists, is not empty and holds no drivable output; "
                                  "choose another --out")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield tmp
        old = None
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
            os.replace(out, old / "x")
        os.replace(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def summary_dict(result, source: str, extra: dict | None = None) -> dict:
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
        "grid": {"shape": list(result.grid.labels.shape), "origin": list(result.grid.origin),
                 "resolution": result.grid.resolution},
        "seconds": {k: round(v, 6) for k, v in result.seconds.items()},
        "config": result.config.model_dump(),
    }
    if extra:
        summary.update(extra)
    return summary


def write_result(result, directory: Path, *, source: str, pictures: bool = True,
                 extra: dict | None = None) -> dict:
    """Write every output of DESIGN.md's ``classify`` into ``directory`` (which exists)."""
    t0 = time.perf_counter()
    grid = result.grid
    np.save(directory / "point_labels.npy", result.point_labels)
    # the classified points with their labels, for `drivable view` and any PLY viewer
    from .io import ply

    ply.write(directory / "points.ply", result.cloud.points,
              labels=result.point_labels[result.cloud.index])
    write_grid_npz(directory / "grid.npz", grid.labels, grid.origin, grid.resolution, grid.layers)
    write_nav2_map(directory, grid.labels, grid.origin, grid.resolution)
    (directory / "config.json").write_text(json.dumps(result.config.model_dump(), indent=2))
    seconds_files = time.perf_counter() - t0
    if pictures:
        t1 = time.perf_counter()
        write_pictures(result, directory, title=f"{Path(source).name}: {result.method}")
        result.seconds["pictures"] = time.perf_counter() - t1
    result.seconds["outputs"] = seconds_files
    summary = summary_dict(result, source, extra)
    (directory / OUR_MARKER).write_text(json.dumps(summary, indent=2))
    return summary


def write_pictures(result, directory: Path, title: str = "") -> None:
    from . import viz

    grid = result.grid
    labels_per_point = result.point_labels[result.cloud.index]
    viz.write_classes_png(directory / "classes.png", grid.labels, grid.origin, grid.resolution,
                          points=result.cloud.points, point_labels=labels_per_point,
                          sensor_xy=result.sensor[:2], title=title)
    viz.write_features_png(directory / "features.png", grid.layers, grid.origin, grid.resolution,
                           title=title)
    viz.write_side_png(directory / "side.png", result.cloud.points, labels_per_point,
                       max_range=result.config.grid.max_range, title=title)
    if result.depth is not None and result.depth_image_shape is not None:
        marks = (result.point_labels.reshape(result.depth_image_shape) == Label.OBSTACLE) \
            & result.depth.obstacle
        viz.write_depth_png(directory / "depth.png", result.depth, marks | result.depth.obstacle,
                            look=result.depth.look, title=title)

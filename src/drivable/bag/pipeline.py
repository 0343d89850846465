"""Whole bags through the pipeline: sweeps written as files, or every sweep classified with
a fused map over all of them and ``results.mcap``."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io._atomic import atomic_output_dir, write_json_atomic
from ..jobs import Settings
from ..maps import fuse_results, write_map_folder
from ..names import THESIS_CELL
from ..outputs import write_result
from ..pipeline import classify
from ..sweep import write_sweep
from .results import write_results
from .rig import Rig, rig_dict
from .sweeps import sweeps_from_bag


def write_bag_sweeps(bag: Path, rig: Rig, out: Path):
    """``DIR/sweep_NNN.npz`` per half-nod in time order and ``DIR/rig.json`` (the values
    used, the latency included). Returns the sweeps and the report."""
    sweeps, report = sweeps_from_bag(bag, rig)
    with atomic_output_dir(out, kind="bag sweeps") as tmp:
        for i, sweep in enumerate(sweeps):
            write_sweep(tmp / f"sweep_{i:03d}.npz", sweep)
        write_json_atomic(
            tmp / "rig.json", {**rig_dict(rig, report.latency), "report": report.as_dict()}
        )
    return sweeps, report


def classify_bag(
    bag: Path,
    rig: Rig,
    out: Path,
    *,
    method: str = "fused",
    config=None,
    pictures: bool = True,
    resolution: float = THESIS_CELL,
):
    """Every sweep of a bag classified (one folder each), a fused map over all of them (the
    rig standing still) and ``results.mcap``. Returns the summary."""
    sweeps, report = sweeps_from_bag(bag, rig)
    results = [(float(s.stamps[-1]), classify(s, method=method, config=config)) for s in sweeps]
    poses = np.array(report.poses) if report.poses else np.zeros((len(results), 3))
    world = fuse_results([r for _, r in results], poses, resolution, source=bag)
    with atomic_output_dir(out, kind="bag classify") as tmp:
        per_sweep = []
        for i, ((stamp, res), sweep) in enumerate(zip(results, sweeps)):
            folder = tmp / f"sweep_{i:03d}"
            folder.mkdir()
            summary = write_result(res, folder, source=sweep.source, pictures=pictures)
            per_sweep.append(
                {
                    "folder": folder.name,
                    "stamp": stamp,
                    "scans": sweep.shape[0],
                    "reading_labels": summary["reading_labels"],
                }
            )
        (tmp / "map").mkdir()
        counts = write_map_folder(tmp / "map", world, poses, title=f"{len(results)} sweeps fused")
        write_results(tmp / "results", results, world, rig.sensor_height, poses)
        summary = {
            "input": str(bag),
            "method": method,
            "sweeps": per_sweep,
            "map_cells": counts,
            "report": report.as_dict(),
        }
        write_json_atomic(tmp / "rig.json", rig_dict(rig, report.latency))
        write_json_atomic(tmp / "summary.json", summary)
    return summary


def classify_bag_input(
    bag: Path,
    rig: Path | None,
    out: Path,
    *,
    method: str = "fused",
    settings: Settings | None = None,
    pictures: str = "all",
    resolution: float | None = None,
) -> dict:
    """``drivable classify BAG --rig RIG``: every sweep of the bag, a fused map over them
    (``resolution`` metres a cell; default the configuration's cell size) and
    ``results.mcap``. ``settings``: the job's (:class:`~drivable.jobs.Settings`); the sensor
    height, where set, is the rig's. Returns the summary."""
    from .rig import read_rig

    settings = Settings() if settings is None else settings
    if rig is None:
        raise InputError(bag, "a bag needs --rig RIG.toml (which topics, the mount, the timing)")
    the_rig = read_rig(rig)
    if settings.sensor_height is not None:
        the_rig = the_rig.model_copy(update={"sensor_height": settings.sensor_height})
    # the height goes with the rig's mount (the sweeps say it), not over the profile
    cfg = replace(settings, sensor_height=None).resolve("tilting-laser")
    return classify_bag(
        bag,
        the_rig,
        out,
        method=method,
        config=cfg,
        pictures=pictures,
        resolution=cfg.grid.cell_size if resolution is None else resolution,
    )

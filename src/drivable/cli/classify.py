"""``drivable assemble`` and ``drivable classify``: one input, a bag or a batch."""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.markup import escape

from ..errors import InputError
from ..names import (
    DEFAULT_METHOD,
)
from ._app import app
from ._common import (
    Method,
    PictureSet,
    Profile,
    _direction,
    _load_input,
    _number,
    _print_summary,
    _replace_option,
    _table,
    _user_errors,
    _warn_dead_band,
    _xyz,
    console,
    err_console,
)


@app.command()
def assemble(
    sweep: Path = typer.Argument(..., help="Sweep .npz (see the docs, File formats)."),
    out: Path = typer.Option(..., "--out", "-o", help="Cloud to write: .npy, .ply or .pcd."),
    calibration: list[Path] = typer.Option(
        None,
        help="Servo calibration JSON, one per joint in chain order, for sweeps that carry pwm.",
    ),
    replace: bool = _replace_option(),
):
    """Assemble a sweep into one 3-D point cloud (thesis 3.2).

    Example: drivable assemble sweep.npz --out cloud.ply
    """
    from ..io import WRITERS, write_cloud
    from ..io._atomic import check_single_output, refuse_inputs_as_outputs
    from ..sweep import assemble as assemble_sweep

    with _user_errors():
        if out.suffix.lower() not in WRITERS:
            raise InputError(out, f"cannot write '{out.suffix}' (writable: {', '.join(WRITERS)})")
        refuse_inputs_as_outputs([out], [sweep, *(calibration or [])])
        # a PLY of ours says so in its header; a .npy or .pcd carries no mark of who wrote
        # it: an existing one only with --replace
        from ..io.ply import written_by_drivable

        check_single_output(out, "cloud", ours=written_by_drivable, replace=replace)
        sw = _load_input(sweep, calibration, sweep_only=True)
        cloud = assemble_sweep(sw)
        write_cloud(out, cloud.points)
    table = _table(f"{sweep.name} -> {out.name}")
    table.add_row("scans x beams", f"{sw.shape[0]} x {sw.shape[1]}", "")
    table.add_row("points", str(len(cloud)), "")
    table.add_row("invalid readings", str(sw.n_readings - len(cloud)), "")
    if len(cloud):
        lo, hi = cloud.points.min(axis=0), cloud.points.max(axis=0)
        for k, axis in enumerate("xyz"):
            table.add_row(f"extent {axis}", f"{lo[k]:.3f} .. {hi[k]:.3f}", "m")
    console.print(table)


@app.command()
def classify(
    inputs: list[Path] = typer.Argument(
        ...,
        help="Sweep .npz, point cloud (.bin .npy .pcd .ply .las) or bag; several, folders "
        "or globs make a batch (DIR/NAME per input).",
    ),
    out: Path = typer.Option(
        ..., "--out", "-o", help="Output folder (replaced only when complete)."
    ),
    method: Method = typer.Option(DEFAULT_METHOD, help="Classifier."),
    profile: Profile = typer.Option(
        None, help="Default: tilting-laser for a sweep, lidar for a cloud."
    ),
    config: Path = typer.Option(None, help="TOML/YAML/JSON file overriding the profile."),
    calibration: list[Path] = typer.Option(
        None, help="Servo calibration JSON, one per joint, for sweeps that carry pwm."
    ),
    pictures: PictureSet = typer.Option(
        "all",
        help="all (classes, depth, features, side), fast (classes and depth, drawn straight "
        "from the arrays) or none.",
    ),
    no_pictures: bool = typer.Option(False, "--no-pictures", help="The same as --pictures none."),
    sensor_height: float = typer.Option(
        None,
        callback=_number("--sensor-height", 0, 100, lo_open=True, optional=True),
        help="Sensor above the ground under the robot, metres "
        "(e.g. 1.73 for KITTI); a sweep's mount may "
        "already say.",
    ),
    sensor: str = typer.Option(
        None,
        help="The sensor's X,Y,Z in the cloud's frame, metres (a georeferenced cloud; default "
        "the origin, or a guess where the origin lies far outside the cloud).",
    ),
    gravity: str = typer.Option(
        None,
        help="The direction of gravity X,Y,Z in the data's frame (an IMU at rest: minus its "
        "acceleration): slopes and heights are judged against it (default: a sweep's own, "
        "else -z).",
    ),
    rig: Path = typer.Option(
        None, help="For a bag: the rig file (TOML) that says how its topics become sweeps."
    ),
    workers: int = typer.Option(
        None,
        min=1,
        max=1024,
        help="A batch on a local Dask cluster of N workers (default: all cores).",
    ),
    scheduler: str = typer.Option(
        None, help="A batch on an existing Dask cluster instead: tcp://HOST:PORT."
    ),
):
    """Classify a sweep or a LiDAR scan: labels per reading and per cell, a nav2 map and
    pictures. A bag (with --rig): every sweep, a fused map and results.mcap. Many inputs:
    a batch on Dask, one folder each and DIR/index.json, resumable.

    Examples: drivable classify sweep.npz --out result; drivable classify 000000.bin --out
    kitti --method pca; drivable classify scans/ --out all --workers 2
    """
    from ..bag.pipeline import classify_bag_input
    from ..inputs import is_bag, is_batch, opens_as_bag
    from ..io._atomic import refuse_inputs_as_outputs
    from ..jobs import Settings, classify_input

    chosen_pictures = "none" if no_pictures else pictures.value
    with _user_errors():
        refuse_inputs_as_outputs([out], [*inputs, config, rig, *(calibration or [])])
        batch = is_batch(inputs) or workers is not None or scheduler is not None
        if gravity is not None and (batch or rig is not None or is_bag(inputs[0])):
            raise InputError(
                "--gravity",
                "for one sweep or cloud only (a bag's IMU topic levels its sweeps; for a batch, "
                "set gravity in the --config file)",
            )
        settings = Settings(
            config=config,
            profile=profile.value if profile else None,
            sensor_height=sensor_height,
            sensor=None if sensor is None else _xyz(sensor, "--sensor"),
            gravity=None if gravity is None else _direction(gravity, "--gravity"),
        )
        if batch:
            return _classify_batch(
                inputs, out, method.value, settings, chosen_pictures, workers, scheduler, rig
            )
        input = inputs[0]
        if opens_as_bag(input, rig):
            summary = classify_bag_input(
                input, rig, out, method=method.value, settings=settings, pictures=chosen_pictures
            )
            return _print_bag_summary(summary, out)
        summary, result = classify_input(
            input,
            out,
            method=method.value,
            settings=settings,
            calibrations=calibration,
            pictures=chosen_pictures,
            on_data=lambda data, small_steps: _warn_dead_band(input, data, small_steps),
        )
        if result.sensor_source == "guessed":
            x, y, z = result.sensor
            err_console.print(
                f"[yellow]warning:[/] {escape(str(input))}: the origin lies far outside the "
                f"cloud; classified around its densest spot ({x:.2f}, {y:.2f}, {z:.2f}) as the "
                "sensor: give --sensor X,Y,Z"
            )
    _print_summary(summary, out)


def _classify_batch(inputs, out, method, settings, pictures, workers, scheduler, rig):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from ..batch import run_batch
    from ..inputs import expand_inputs
    from ..io._atomic import refuse_inputs_as_outputs

    files = expand_inputs(inputs)
    refuse_inputs_as_outputs([out], files)
    columns = (
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        "{task.fields[rate]}",
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=err_console, transient=True) as bar:
        task = bar.add_task("classifying", total=len(files), rate="")
        t0 = time.perf_counter()

        def progress(done, total):
            rate = done / max(time.perf_counter() - t0, 1e-9)
            bar.update(task, completed=done, total=total, rate=f"{rate:.1f}/s")

        index = run_batch(
            files,
            out,
            method=method,
            settings=settings,
            pictures=pictures,
            workers=workers,
            scheduler=scheduler,
            rig=rig,
            progress=progress,
        )
    states = [e["status"] for e in index.values()]
    done, failed = states.count("done"), states.count("failed")
    skipped = sum(s.startswith("skipped") for s in states)
    for path, entry in index.items():
        if entry["status"] == "failed":
            err_console.print(f"[bold red]failed:[/] {escape(entry.get('error', path))}")
    console.print(
        f"{done} classified, {skipped} skipped (already complete), {failed} failed "
        f"-> {escape(str(out))} (index.json)"
    )
    if failed:
        raise InputError(out, f"{failed} of {len(index)} inputs failed (see index.json)")


def _print_bag_summary(summary: dict, out: Path) -> None:
    rep = summary["report"]
    console.print(
        f"{len(summary['sweeps'])} sweeps classified from {rep['scans']} scans (latency "
        f"{rep['latency']:.3f} s); fused map {summary['map_cells']['drivable']} drivable, "
        f"{summary['map_cells']['obstacle']} obstacle cells -> {escape(str(out))}: "
        "sweep_NNN/, map/, results/ (results.mcap inside), rig.json, summary.json"
    )

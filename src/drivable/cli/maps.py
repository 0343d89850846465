"""``drivable map``: sweeps fused into one map at their poses."""

from __future__ import annotations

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
    _load_input,
    _number,
    _user_errors,
    console,
)


@app.command(name="map")
def map_command(
    sweeps: list[Path] = typer.Argument(
        ..., help="Sweeps (.npz) or clouds, one per pose (.truth.npz files are left out)."
    ),
    poses: Path = typer.Option(..., help="Text file: x y yaw per sweep, or KITTI 3x4 rows."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    resolution: float = typer.Option(
        0.1, callback=_number("--resolution", 0.005, 100), help="World cell size, metres."
    ),
    method: Method = typer.Option(DEFAULT_METHOD, help="Classifier for each sweep."),
    calibration: list[Path] = typer.Option(None, help="Servo calibrations for pwm sweeps."),
):
    """Fuse sweeps taken at known robot poses into one map, with log-odds per cell (the
    probabilistic step after Stanley's height test, thesis 2.4.1): one noisy sweep does not
    block a cell for good.

    Example: drivable simulate drive --out drive; drivable map drive/sweep_*.npz --poses
    drive/poses.txt --out drive_map
    """
    from ..io._atomic import atomic_output_dir, refuse_inputs_as_outputs, write_json_atomic
    from ..maps import fuse_results, read_poses, write_map_folder
    from ..pipeline import classify as run

    inputs = [p for p in sweeps if not p.name.endswith(".truth.npz")]
    with _user_errors():
        if not inputs:
            raise InputError(sweeps[0], "only .truth.npz files given; give the sweeps")
        refuse_inputs_as_outputs([out], [*sweeps, poses, *(calibration or [])])
        pose_arr = read_poses(poses)
        if len(pose_arr) != len(inputs):
            raise InputError(poses, f"{len(pose_arr)} poses for {len(inputs)} sweeps")
        results = [run(_load_input(p, calibration), method=method.value) for p in inputs]
        world = fuse_results(results, pose_arr, resolution, source=poses)
        with atomic_output_dir(out, kind="map") as tmp:
            counts = write_map_folder(tmp, world, pose_arr, title=f"{len(inputs)} sweeps fused")
            write_json_atomic(
                tmp / "summary.json",
                {
                    "sweeps": [str(p) for p in inputs],
                    "poses": pose_arr,
                    "method": method.value,
                    "resolution": resolution,
                    "cell_labels": counts,
                },
            )
    h, w = world.shape
    console.print(
        f"{len(inputs)} sweeps fused into {h} x {w} cells: {counts['drivable']} "
        f"drivable, {counts['obstacle']} obstacle, {counts['unknown']} unknown -> "
        f"{escape(str(out))}"
    )

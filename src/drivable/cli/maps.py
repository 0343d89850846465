"""``drivable map``: sweeps fused into one map at their poses."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from ..errors import InputError
from ..names import (
    DEFAULT_METHOD,
    THESIS_CELL,
)
from ._app import app
from ._common import (
    Method,
    _number,
    _user_errors,
    _warn_dead_band,
    console,
)


@app.command(name="map")
def map_command(
    sweeps: list[Path] = typer.Argument(
        ...,
        help="Sweeps (.npz) or clouds, one per pose (.truth.npz and world_truth.npz files "
        "are left out).",
    ),
    poses: Path = typer.Option(..., help="Text file: x y yaw per sweep, or KITTI 3x4 rows."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    resolution: float = typer.Option(
        THESIS_CELL,
        callback=_number("--resolution", 0.005, 100),
        help="World cell size, metres (the thesis' 10 cm).",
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
    from ..inputs import is_truth_file
    from ..io._atomic import refuse_inputs_as_outputs
    from ..jobs import map_inputs

    inputs = [p for p in sweeps if not is_truth_file(p)]
    with _user_errors():
        if not inputs:
            raise InputError(sweeps[0], "only .truth.npz files given; give the sweeps")
        refuse_inputs_as_outputs([out], [*sweeps, poses, *(calibration or [])])
        world, counts = map_inputs(
            inputs,
            poses,
            out,
            method=method.value,
            resolution=resolution,
            calibrations=calibration,
            on_data=_warn_dead_band,
        )
    h, w = world.shape
    console.print(
        f"{len(inputs)} sweeps fused into {h} x {w} cells: {counts['drivable']} "
        f"drivable, {counts['obstacle']} obstacle, {counts['unknown']} unknown -> "
        f"{escape(str(out))}"
    )

"""``drivable calibrate fit|repeatability``: servo calibration with the laser (thesis 3.3, 4.2)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from ._app import calibrate_app
from ._common import (
    _table,
    _user_errors,
    console,
)


@calibrate_app.command("fit")
def calibrate_fit(
    log: Path = typer.Argument(..., help="Calibration log .npz (see the README, Formats)."),
    out: Path = typer.Option(
        ...,
        "--out",
        "-o",
        help="Calibration JSON to write (pictures go beside it: STEM_fit.png, STEM_stairs.png).",
    ),
    k: int = typer.Option(
        40, min=0, max=10000, help="Beams on each side of the centre beam (eq. 3.6)."
    ),
):
    """Calibrate a servo with the laser against a flat floor (thesis 3.3): ticks per degree,
    offset, residual, dead band.

    Example: drivable calibrate fit log.npz --out tilt.json
    """
    from ..calibration import calibrate, read_calibration_log, summary_rows, write_calibration
    from ..io._atomic import refuse_inputs_as_outputs

    with _user_errors():
        pictures_beside = [out.parent / f"{out.stem}_{kind}.png" for kind in ("fit", "stairs")]
        refuse_inputs_as_outputs([out, *pictures_beside], [log])
        result = calibrate(read_calibration_log(log), k=k)
        pictures = write_calibration(result, out)
    table = _table(f"{result['axis']} servo calibration from {log.name}")
    for what, value, unit in summary_rows(result):
        table.add_row(what, escape(value), unit)
    console.print(table)
    console.print(f"wrote {escape(str(out))} and {', '.join(p.name for p in pictures)}")


@calibrate_app.command("repeatability")
def calibrate_repeatability(
    log: Path = typer.Argument(..., help="Repeatability log .npz (with 'series')."),
    out: Path = typer.Option(None, "--out", "-o", help="Also write the rows as JSON."),
    k: int = typer.Option(
        40, min=0, max=10000, help="Beams on each side of the centre beam (eq. 3.6)."
    ),
):
    """Standard deviation of repeated approaches per series (thesis 4.2.3).

    Example: drivable calibrate repeatability rep.npz
    """
    from ..calibration import read_calibration_log, repeatability
    from ..io._atomic import refuse_inputs_as_outputs, write_json_atomic

    with _user_errors():
        refuse_inputs_as_outputs([out], [log])
        rows = repeatability(read_calibration_log(log), k=k)
        if out is not None:
            write_json_atomic(out, rows)
    table = Table(title=f"repeatability of {escape(log.name)} (thesis 4.2.3)")
    for c, just in (
        ("series", "left"),
        ("scans", "right"),
        ("mean (deg)", "right"),
        ("std (deg)", "right"),
    ):
        table.add_column(c, justify=just)
    for r in rows:
        table.add_row(
            escape(r["series"]), str(r["scans"]), f"{r['mean_deg']:.3f}", f"{r['std_deg']:.4f}"
        )
    console.print(table)

"""``drivable bag info|sweeps|calibrate``: ROS 1 / ROS 2 bags."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from ._app import bag_app
from ._common import (
    _table,
    _user_errors,
    console,
)


@bag_app.command("info")
def bag_info(bag: Path = typer.Argument(..., help="A ROS 1 .bag, or a ROS 2 bag folder.")):
    """Topics, types, counts, rates and time span of a bag, and which topics look like scans,
    joint angles, IMU, odometry and tf.

    Example: drivable bag info lidarServo/
    """
    from ..bag.reader import bag_info as read_info

    with _user_errors():
        info = read_info(bag)
    table = Table(title=f"{escape(str(bag))}: {info['duration_s']:.1f} s")
    for c, just in (
        ("topic", "left"),
        ("type", "left"),
        ("messages", "right"),
        ("rate (Hz)", "right"),
        ("looks like", "left"),
    ):
        table.add_column(c, justify=just)
    for name, t in sorted(info["topics"].items()):
        rate = "-" if t["rate_hz"] is None else f"{t['rate_hz']:.1f}"
        table.add_row(escape(name), escape(t["type"]), str(t["count"]), rate, t["role"])
    console.print(table)


@bag_app.command("sweeps")
def bag_sweeps(
    bag: Path = typer.Argument(..., help="A ROS 1 .bag, or a ROS 2 bag folder."),
    rig: Path = typer.Option(..., help="Rig file (TOML): which topics, the mount, the timing."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder: sweep_NNN.npz, rig.json."),
):
    """One sweep file per half-nod (the joint moving one way), one joint angle per beam.

    Example: drivable bag sweeps lidarServo/ --rig turboslam.toml --out sweeps
    """
    from ..bag.pipeline import write_bag_sweeps
    from ..bag.rig import read_rig
    from ..io._atomic import refuse_inputs_as_outputs

    with _user_errors():
        refuse_inputs_as_outputs([out], [bag, rig])
        sweeps, report = write_bag_sweeps(bag, read_rig(rig), out)
    console.print(
        f"{len(sweeps)} sweeps of {report.beams} beams from {report.scans} scans "
        f"({report.empty_scans} empty, {report.scans_without_joint} without a joint angle "
        f"before and after them, dropped); latency {report.latency:.3f} s"
        + (" (estimated from the floor)" if report.latency_estimated else "")
        + f" -> {escape(str(out))}"
    )


@bag_app.command("calibrate")
def bag_calibrate(
    bag: Path = typer.Argument(..., help="A ROS 1 .bag, or a ROS 2 bag folder."),
    rig: Path = typer.Option(..., help="Rig file (TOML) to start from."),
    out: Path = typer.Option(..., "--out", "-o", help="The fitted rig file (TOML) to write."),
):
    """Fit the scan latency, the nodding joint's zero and its axis height so that the floor
    seen by the up- and down-going half-nods comes out at one height and flat; the report
    shows the floor first on half-logs the fit did not see (each half fitted, the other
    measured), then on this log. The axis height is fitted only where that helps the unseen
    halves; a fit that leaves them worse than the rig as it is is refused (exit 2, nothing
    written).

    Example: drivable bag calibrate lidarServo/ --rig turboslam.toml --out fitted.toml
    """
    from ..bag.calibrate import CARRY_OVER, rig_toml, self_calibrate
    from ..bag.rig import read_rig
    from ..io._atomic import check_file_target, refuse_inputs_as_outputs, write_bytes_atomic

    with _user_errors():
        refuse_inputs_as_outputs([out], [bag, rig])
        check_file_target(out)
        fitted, rep = self_calibrate(bag, read_rig(rig))
        write_bytes_atomic(out, rig_toml(fitted).encode())
    table = _table(f"self-calibration of {bag.name} ({rep.joint} joint)")

    def interval(iv, scale=1.0, fmt=".3f"):
        return f"{scale * iv[0]:{fmt}} .. {scale * iv[1]:{fmt}}"

    table.add_row("scan latency", f"{rep.latency:.3f}", f"s ({interval(rep.latency_interval)})")
    table.add_row(
        "joint zero shift",
        f"{rep.zero_shift_deg:+.2f}",
        f"deg ({interval(rep.zero_interval_deg, fmt='+.2f')})",
    )
    table.add_row(
        "axis offset z shift",
        f"{1000 * rep.offset_dz:+.0f}",
        f"mm (kept: {rep.dz_kept_because})"
        if rep.dz_kept_because
        else f"mm ({interval(rep.offset_interval, 1000, '+.0f')})",
    )
    rows = []
    if rep.held_out is not None:
        rows += [("held out", rep.held_out), ("held out, rig as it is", rep.held_out_unfitted)]
    rows += [("after (this log)", rep.after), ("before (this log)", rep.before)]
    for name, st in rows:
        table.add_row(f"floor heights std, {name}", f"{st.heights_std_mm:.1f}", "mm")
        table.add_row(f"floor spread median, {name}", f"{st.spread_median_mm:.1f}", "mm")
    console.print(table)
    if rep.held_out is None:
        verdict = "too short to hold half of it out: the axis height kept, the fit unchecked"
    elif rep.carries_over:
        verdict = (
            f"the fit carries over: held out {rep.held_out.heights_std_mm:.1f} mm, at most "
            f"{CARRY_OVER:g} x the {rep.after.heights_std_mm:.1f} mm of the log it saw"
        )
    else:
        verdict = (
            f"warning: held out {rep.held_out.heights_std_mm:.1f} mm, more than {CARRY_OVER:g} x "
            f"the {rep.after.heights_std_mm:.1f} mm of the log it saw: the fit follows this "
            "log's noise in part"
        )
    console.print(
        f"{verdict}. (The intervals hold the values within 5 % of the best fit; 'held out' fits "
        "one half of the log and measures the other, both ways, and decides whether the axis "
        "height is fitted at all; 'after' is what the fitted rig's sweeps of this log show, as "
        f"bag sweeps writes them) -> {escape(str(out))}",
        soft_wrap=True,
    )

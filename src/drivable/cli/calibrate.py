"""``drivable calibrate record|fit|repeatability``: servo calibration with the laser (thesis 3.3,
4.2)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from ..names import CALIBRATION_PROTOCOLS as PROTOCOLS
from ._app import calibrate_app
from ._common import (
    RollServo,
    _choice,
    _device_gone,
    _device_timeout_option,
    _laser_height_option,
    _need_pyserial,
    _number,
    _progress_bar,
    _replace_option,
    _roll_servo_option,
    _table,
    _user_errors,
    console,
    err_console,
)

CalibrationAxis = _choice("CalibrationAxis", ("tilt", "roll"))
CalibrationProtocol = _choice("CalibrationProtocol", PROTOCOLS)


@calibrate_app.command("fit")
def calibrate_fit(
    log: Path = typer.Argument(..., help="Calibration log .npz (see the docs, File formats)."),
    out: Path = typer.Option(
        ...,
        "--out",
        "-o",
        help="Calibration JSON to write (pictures go beside it: STEM_fit.png, STEM_stairs.png).",
    ),
    k: int = typer.Option(
        40, min=0, max=10000, help="Beams on each side of the centre beam (eq. 3.6)."
    ),
    replace: bool = _replace_option(),
):
    """Calibrate a servo with the laser against a flat floor (thesis 3.3): ticks per degree,
    offset, residual, dead band.

    Example: drivable calibrate fit log.npz --out tilt.json
    """
    from ..calibration import calibrate, read_calibration_log, summary_rows, write_calibration
    from ..io._atomic import (
        check_single_output,
        json_with,
        matplotlib_png,
        refuse_inputs_as_outputs,
    )

    with _user_errors():
        pictures_beside = [out.parent / f"{out.stem}_{kind}.png" for kind in ("fit", "stairs")]
        refuse_inputs_as_outputs([out, *pictures_beside], [log])
        check_single_output(
            out, "calibration", suffixes=(".json",), ours=json_with("axis"), replace=replace
        )
        for picture in pictures_beside:
            check_single_output(picture, "picture", ours=matplotlib_png, replace=replace)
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


@calibrate_app.command("record")
def calibrate_record(
    laser: str = typer.Option(..., help="The URG-04LX's serial port."),
    servo: str = typer.Option(..., help="The servo controller, PORT or PORT:KIND."),
    axis: CalibrationAxis = typer.Option("tilt", help="The joint to calibrate."),
    out: Path = typer.Option(..., "--out", "-o", help="The calibration log .npz to write."),
    protocol: CalibrationProtocol = typer.Option(
        "thesis",
        help="thesis: every PWM value of the range, up and back down (4.2); fit: 60 steps "
        "both ways and a slow one-tick sweep (the stairs); coarse: steps of --step ticks; "
        "repeatability: the three series of 4.2.3 at --target.",
    ),
    scans_per_command: int = typer.Option(
        3,
        min=1,
        max=100,
        help="Scans at each command, once the servo stands (eq. 3.6 averages them: the "
        "servo jitters).",
    ),
    step: int = typer.Option(15, min=1, max=900, help="coarse: ticks a step."),
    target: float = typer.Option(
        None, help="repeatability: the set-point, deg (default 45 for tilt, 20 for roll)."
    ),
    resume: bool = typer.Option(
        False, "--resume", help="Go on with an interrupted recording in --out."
    ),
    roll_servo: RollServo = _roll_servo_option(),
    sensor_height: float = _laser_height_option(),
    axis_height: float = typer.Option(
        None,
        callback=_number("--axis-height", 0, 100, lo_open=True, optional=True),
        help="The axis above the floor, m (default: the roll-tilt mount's at --sensor-height).",
    ),
    radius: float = typer.Option(
        None,
        callback=_number("--radius", 0, 10, optional=True),
        help="The laser's centre from the axis, m (default: the roll-tilt mount's).",
    ),
    timeout: float = typer.Option(
        1.0, callback=_number("--timeout", 0, 60, lo_open=True), help="Seconds a reply may take."
    ),
    device_timeout: float = _device_timeout_option(),
):
    """Record a calibration log on the robot (thesis 3.3, 4.2): the servo stepped through
    the protocol while the laser looks at a flat floor, the other joint at its zero. The log
    is written as it grows: an interruption keeps what it has (calibrate fit takes it), and
    --resume goes on from there.

    Example: drivable calibrate record --laser /dev/ttyACM0 --servo /dev/ttyUSB0 --axis tilt
    --out tilt_log.npz, then drivable calibrate fit tilt_log.npz --out tilt.json
    """
    import contextlib

    from ..errors import InputError
    from ..io._atomic import check_file_target

    with _user_errors():
        _need_pyserial("drivable calibrate record")
        from ..calibration.record import (
            AXES,
            axis_geometry,
            calibration_plan,
            record_calibration,
        )
        from ..devices.scip import open_laser
        from ..devices.servo import open_controller, roll_tilt_joints
        from ..errors import DeviceError
        from ..geometry import roll_tilt_mount
        from ..hardware import roll_servo as roll_model

        if out.suffix != ".npz":
            raise InputError(out, "a calibration log is a .npz")
        if out.exists() and not resume:
            raise InputError(out, "exists: --resume to go on with it, or another --out")
        if resume and not out.exists():
            raise InputError(out, "nothing to resume: no such log")
        check_file_target(out)
        h, r = axis_geometry(axis.value, roll_tilt_mount(sensor_height=sensor_height))
        h = h if axis_height is None else axis_height
        r = r if radius is None else radius
        with contextlib.ExitStack() as stack:
            controller = open_controller(servo, timeout=timeout)
            stack.callback(controller.close)
            joints = roll_tilt_joints(controller, roll=roll_model(roll_servo.value))
            model = joints[AXES[axis.value]].model
            if target is None:
                target = 45.0 if axis.value == "tilt" else 20.0
            plan = calibration_plan(model, protocol.value, step=step, target_deg=target)
            urg = open_laser(laser, timeout=timeout, patience_s=device_timeout)
            stack.callback(urg.close)
            done = [0]

            def progress(k, total):
                done[0] = k
                bar(k, total)

            try:
                with _progress_bar(f"{axis.value}: {protocol.value}") as bar:
                    log = record_calibration(
                        urg, joints, axis.value, plan, out,
                        scans_per_command=scans_per_command, axis_height=h, radius=r,
                        resume=resume, progress=progress,
                    )  # fmt: skip
            except KeyboardInterrupt:
                err_console.print(
                    f"interrupted: {done[0]} of {plan.pwm.size} commands in {escape(str(out))}; "
                    "--resume goes on"
                )
                raise typer.Exit(130) from None
            except DeviceError as exc:  # gone past --device-timeout: what was recorded is kept
                kept = f"{out} keeps what was recorded: --resume goes on" if out.exists() else ""
                _device_gone(exc, kept)
            except InputError as exc:  # a device failed: what was recorded is on disk
                if not out.exists() or exc.source == str(out):
                    raise
                raise InputError(
                    exc.source, f"{exc.problem}; {out} keeps what was recorded: --resume goes on"
                ) from None
    console.print(
        f"{axis.value} calibration log: {log['pwm'].size} commands x {scans_per_command} scans "
        f"({protocol.value}, axis {h:.3f} m above the floor, radius {r:.3f} m) -> "
        f"{escape(str(out))}; next: drivable calibrate "
        f"{'repeatability' if protocol.value == 'repeatability' else 'fit'} {escape(str(out))}"
        + ("" if protocol.value == "repeatability" else " --out calib.json"),
        soft_wrap=True,
    )

"""``drivable scan`` and ``drivable simulate device``: the laser and the servo board, real or
simulated."""

from __future__ import annotations

import contextlib
import math
import time
from pathlib import Path

import typer
from rich.markup import escape

from ..errors import InputError
from ._app import app, simulate_app
from ._common import (
    Plan,
    RollServo,
    _choice,
    _device_gone,
    _device_timeout_option,
    _faults_option,
    _laser_height_option,
    _need_pyserial,
    _number,
    _parse_drive,
    _progress_bar,
    _robot_tilt,
    _roll_servo_option,
    _user_errors,
    _xyz,
    console,
    err_console,
    stop_taken,
)


@simulate_app.command("device")
def simulate_device(
    scene: str = typer.Argument("arena", help="Scene the simulated laser looks into."),
    scene_option: str = typer.Option(
        None, "--scene", help="The same as the SCENE argument (give one or the other)."
    ),
    seed: int = typer.Option(0, min=0, help="Seed of the scene and of the sensor noise."),
    tilt: float = typer.Option(
        30.0, callback=_number("--tilt", -90, 90), help="Where the tilt servo starts, deg."
    ),
    sensor_height: float = _laser_height_option(),
    seconds: float = typer.Option(
        0.0, callback=_number("--seconds", 0, 1e6), help="Serve this long (0: until Ctrl-C)."
    ),
    faults: str = _faults_option(),
    drive: str = typer.Option(
        None,
        help="The robot drives while it scans, SPEED[,TURN] (m/s, rad/s): each scan cast "
        "from where it is then, its wheel odometry ('O t x y yaw' lines, 20 Hz, drifting) "
        "served on a third pty, printed third.",
    ),
    robot_tilt: str = typer.Option(
        None,
        help="The robot stands tilted, ROLL,PITCH (deg, pitch nose up): the scans are cast "
        "through its tilted body and the board's accelerometer (A) reads it.",
    ),
    roll_servo: RollServo = _roll_servo_option(),
):
    """The thesis' sensor head simulated on two pseudo-terminals: a URG-04LX speaking SCIP 2.0
    and the servo board speaking the firmware's protocol. Every scan is cast at the servos'
    real angles of that moment (dead band, settling, jitter). Prints the laser's port, then
    the board's (then, with --drive, the odometry's); serves until Ctrl-C.

    Example: drivable simulate device stepfield, then in another shell
    drivable scan --laser LASER --servo BOARD --plan nod --out sweep.npz
    """
    from ..sim import SCENES

    with _user_errors():
        if scene_option is not None:
            if scene != "arena" and scene != scene_option:
                raise InputError("--scene", f"{scene_option!r} and the argument {scene!r} differ")
            scene = scene_option
        if scene not in SCENES:
            raise InputError(scene, f"unknown scene (known: {', '.join(SCENES)})")
        _need_pyserial("drivable simulate device")
        from ..hardware import roll_servo as roll_model
        from ..sim.faults import parse_faults
        from ..sim.rig import simulated_rig

        rig = simulated_rig(
            scene,
            seed=seed,
            sensor_height=sensor_height,
            start_deg=(0.0, tilt),
            faults=parse_faults(faults) if faults else None,
            drive=_parse_drive(drive, scene),
            robot_tilt=_robot_tilt(robot_tilt, scene),
            roll_servo=roll_model(roll_servo.value),
        )
    with rig:
        print(rig.laser.path, flush=True)
        print(rig.board.path, flush=True)
        if rig.odometry is not None:
            print(rig.odometry.path, flush=True)
        err_console.print(
            f"a simulated URG-04LX in {scene!r} on {rig.laser.path}, its servo board (roll 0, "
            f"tilt {tilt:g} deg) on {rig.board.path}: drivable scan --laser {rig.laser.path} "
            f"--servo {rig.board.path} --plan nod --out sweep.npz; Ctrl-C stops"
        )
        deadline = time.monotonic() + seconds if seconds else math.inf
        try:
            while time.monotonic() < deadline:
                time.sleep(min(0.2, max(deadline - time.monotonic(), 0.0)))
        except KeyboardInterrupt:
            stop_taken()


DeadBand = _choice("DeadBand", ("merge", "refuse"))


@app.command()
def scan(
    laser: str = typer.Option(
        ...,
        "--laser",
        help="Serial port of a Hokuyo URG-04LX (SCIP 2.0; a SCIP 1.1 one is switched), "
        "e.g. /dev/ttyACM0, or the port `drivable simulate device` prints.",
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Sweep .npz to write."),
    servo: str = typer.Option(
        None,
        help="Servo controller PORT[:KIND], KIND drivable (the thesis' board, firmware/; the "
        "default) or maestro (Pololu, channels 0 roll, 1 tilt). With it: a directed scan.",
    ),
    plan: Plan = typer.Option(
        None, help="Scan plan of a directed scan (needs --servo); without it, --count scans."
    ),
    scans: int = typer.Option(
        None, min=2, max=10000, help="Scans of the plan (its default: nod 86, roll 101, ...)."
    ),
    calibration: list[Path] = typer.Option(
        None,
        help="calib.json of each joint (roll, then tilt), from `drivable calibrate`: its line "
        "and dead band. Without: the thesis' servo (17.3913 ticks/deg).",
    ),
    roll_servo: RollServo = _roll_servo_option(),
    dead_band: DeadBand = typer.Option(
        "merge", help="Plan steps under a servo's dead band: merge them, or refuse the plan."
    ),
    readback: bool = typer.Option(
        False, help="Also wait until the controller reads back each command."
    ),
    clip: bool = typer.Option(
        False,
        "--clip",
        help="A plan beyond a joint's reach is clipped to it (and says so); without: refused.",
    ),
    accel: str = typer.Option(
        None,
        help="The accelerometer at rest, X,Y,Z in the robot's frame (m/s^2), or 'board': the "
        "drivable board's own (its A, thesis A.1.2): the laser is levelled (held scans, and a "
        "plan's (0, 0) tuple) and gravity recorded for the classification.",
    ),
    count: int = typer.Option(10, min=1, max=100000, help="Scans to record where it stands."),
    tilt: float = typer.Option(
        0.0, callback=_number("--tilt", -90, 90), help="The laser's tilt (held), deg."
    ),
    roll: float = typer.Option(
        0.0, callback=_number("--roll", -90, 90), help="The laser's roll (held), deg."
    ),
    sensor_height: float = _laser_height_option(),
    baudrate: int = typer.Option(115200, min=1, help="Serial baud rate (USB ignores it)."),
    timeout: float = typer.Option(
        1.0, callback=_number("--timeout", 0, 60, lo_open=True), help="Seconds a reply may take."
    ),
    device_timeout: float = _device_timeout_option(),
):
    """Record scans from a laser into a sweep file: with --servo and --plan a directed 3-D
    scan (thesis A.1.3: one scan per tuple of joint angles, each taken once the servos
    stand); without, --count scans where the laser stands (at --roll and --tilt, or levelled
    by --accel when a --servo holds it).

    Example: drivable scan --laser /dev/ttyACM0 --servo /dev/ttyUSB0 --plan nod --out sweep.npz
    """
    from ..geometry import roll_tilt_mount
    from ..io._atomic import check_file_target, refuse_inputs_as_outputs
    from ..sweep import write_sweep

    with _user_errors():
        _need_pyserial("drivable scan")
        from ..devices.directed import gravity_of, level_joints
        from ..devices.scip import open_laser
        from ..errors import DeviceGone

        if plan is not None and servo is None:
            raise InputError("--plan", "a directed scan needs the servo controller: --servo PORT")
        if plan is not None and plan.value == "pan":  # the board's channels roll and tilt
            raise InputError(
                "--plan", "pan turns a pan-tilt mount; this one is roll-tilt (roll, tilt)"
            )
        if calibration and len(calibration) != 2:
            raise InputError("--calibration", "one calib.json for each joint: roll, then tilt")
        refuse_inputs_as_outputs([out], calibration or [])
        check_file_target(out)  # before the laser runs: a bad target loses no recording
        mount = roll_tilt_mount(sensor_height=sensor_height)
        from_board = accel == "board"
        if from_board and servo is None:
            raise InputError("--accel", "board: the servo board's accelerometer needs --servo")
        acc = _xyz(accel, "--accel", "m/s^2") if accel and not from_board else None
        with contextlib.ExitStack() as stack:
            joints = (
                _servo_joints(servo, calibration, baudrate, timeout, stack, roll_servo.value)
                if servo
                else []
            )
            planned = None
            if plan is not None:  # beyond a joint's reach: refused (or clipped) before any scan
                from ..hardware import check_reach, scan_plan

                planned, clipped = check_reach(
                    scan_plan(plan.value, scans),
                    [j.model for j in joints],
                    [j.name for j in mount.joints],
                    clip=clip,
                )
                if clipped:
                    err_console.print(f"plan {plan.value}: {escape(clipped)}")
            if from_board:
                import numpy as np

                from ..devices.servo import board_attitude

                read = board_attitude(joints[0].controller, servo)
                acc = np.mean([read() for _ in range(8)], axis=0)
            gravity = gravity_of(acc) if acc is not None else None
            angles = (roll, tilt)
            level = None
            if acc is not None:
                level = level_joints(acc, mount)
                angles = tuple(level)
            urg = open_laser(laser, baudrate=baudrate, timeout=timeout, patience_s=device_timeout)
            stack.callback(urg.close)
            try:
                sweep = _record(urg, joints, plan, planned, level, mount, dead_band, readback,
                                gravity, angles, count)  # fmt: skip
            except DeviceGone as gone:
                kept = ""
                if gone.partial is not None:  # what was taken, beside (never over) --out
                    partial = out.with_name(out.stem + ".partial.npz")
                    refuse_inputs_as_outputs([partial], calibration or [])
                    write_sweep(partial, gone.partial)
                    kept = f"the {gone.partial.shape[0]} scans taken are in {partial}"
                _device_gone(gone, kept)
        write_sweep(out, sweep)
    valid = int(sweep.valid_mask().sum())
    model = urg.parameters.get("MODL", "laser")
    console.print(
        f"{escape(model)} on {escape(laser)}: {sweep.shape[0]} scans x {sweep.shape[1]} "
        f"beams, {valid} valid readings -> {escape(str(out))}"
    )


def _record(urg, joints, plan, planned, level, mount, dead_band, readback, gravity, angles, count):
    """The scan command's recording: a directed sweep along ``planned`` (the plan's joint
    angles, within reach), or ``count`` scans where the laser stands."""
    from ..devices.directed import directed_sweep
    from ..devices.record import record_sweep

    if planned is not None:
        with _progress_bar("scanning") as progress:
            sweep, commands = directed_sweep(
                urg,
                joints,
                planned if level is None else planned + level[None, :],
                mount=mount,
                policy=dead_band.value,
                readback=readback,
                gravity=gravity,
                progress=progress,
            )
        err_console.print(f"plan {plan.value}: {escape(commands.summary())}")
        return sweep
    for joint, angle in zip(joints, angles):
        joint.controller.set_ticks(joint.channel, joint.ticks(angle))
    if joints:  # from wherever they were: the longest turn
        time.sleep(max(float(j.model.settle_time(90.0)) for j in joints))
        angles = tuple(j.angle_deg(j.ticks(a)) for j, a in zip(joints, angles))
    return record_sweep(
        urg,
        count,
        joints_rad=[math.radians(a) for a in angles],
        mount=mount,
        gravity=gravity,
    )


def _servo_joints(spec, calibration, baudrate, timeout, stack, roll_servo="thesis"):
    """The roll and tilt joints on channels 0 and 1 of the controller ``spec``, the roll
    joint on the servo named ``roll_servo``."""
    from ..devices.servo import open_controller, roll_tilt_joints
    from ..hardware import roll_servo as roll_model

    roll = roll_model(roll_servo)
    controller = open_controller(spec, baudrate=baudrate, timeout=timeout)
    stack.callback(controller.close)
    return roll_tilt_joints(controller, calibration, roll=roll)

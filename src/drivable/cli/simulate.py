"""``drivable simulate scene|calibration|drive``: the simulator's files."""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from ..errors import InputError
from ._app import simulate_app
from ._common import (
    Axis,
    LogKind,
    Plan,
    _choice,
    _laser_height_option,
    _number,
    _replace_option,
    _user_errors,
    check_sweep_outputs,
    console,
)


@simulate_app.command("scene")
def simulate_scene(
    scene: str = typer.Argument(None, help="Scene name (see --list)."),
    out: Path = typer.Option(None, "--out", "-o", help="Sweep .npz to write (truth beside it)."),
    seed: int = typer.Option(0, min=0, help="Seed of the scene and of the sensor noise."),
    plan: Plan = typer.Option("nod", help="Scan plan."),
    sensor_height: float = _laser_height_option(),
    list_scenes: bool = typer.Option(False, "--list", help="List the scenes and exit."),
    bag: Path = typer.Option(
        None,
        help="Write a ROS 2 bag folder (MCAP) of a nod up and back "
        "down instead: LaserScan, JointState, tf_static; the true latency, "
        "a matching rig.toml and the sweep beside its storage.",
    ),
    latency: float = typer.Option(
        0.05,
        callback=_number("--latency", 0, 5),
        help="With --bag: seconds the scans reach the bag late.",
    ),
    imu: bool = typer.Option(False, "--imu", help="With --bag: an IMU topic (/imu) too."),
    pitch: float = typer.Option(
        0.0, callback=_number("--pitch", -30, 30), help="With --bag: the robot pitched, deg."
    ),
    odometry: str = typer.Option(
        None, help="With --bag: an odometry topic (/odom) with the pose X,Y,YAW (m, m, rad)."
    ),
    replace: bool = _replace_option(),
):
    """A scene's sweep and its truth (SWEEP.truth.npz beside it).

    Examples: drivable simulate scene --list; drivable simulate scene stepfield --seed 3 --out
    sf.npz
    """
    from ..io._atomic import atomic_file
    from ..sim import SCENES, build_scene, simulate_sweep, write_truth
    from ..sweep import write_sweep

    if list_scenes or scene is None:
        table = Table(title="scenes")
        table.add_column("name")
        table.add_column("what it holds")
        for name in SCENES:
            table.add_row(name, escape(build_scene(name).description))
        table.add_row("calibration", "drivable simulate calibration: a calibration log")
        table.add_row("drive", "drivable simulate drive: sweeps along the course, poses, truth")
        table.add_row("random", "drivable simulate random --seed N: an arena drawn at random")
        table.add_row("device", "drivable simulate device: the sensor head on two ptys")
        console.print(table)
        return
    with _user_errors():
        if scene not in SCENES:
            raise InputError(
                scene,
                f"unknown scene (known: {', '.join(SCENES)}; and the commands calibration, "
                "drive, random, device)",
            )
        if bag is not None:
            from ..bag.simulate import write_simulated_bag

            pose = None
            if odometry is not None:
                try:
                    pose = tuple(float(v) for v in odometry.split(","))
                except ValueError:
                    pose = ()
                if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
                    raise InputError("--odometry", f"{odometry!r} is not X,Y,YAW")
            meta = write_simulated_bag(
                bag,
                scene,
                seed=seed,
                latency=latency,
                sensor_height=sensor_height,
                pitch_deg=pitch,
                pose=pose,
                imu=imu,
            )
            console.print(
                f"{scene}: a bag of {meta['scans']} scans (latency {latency:g} s) -> "
                f"{escape(str(bag))} (rig.toml, sweep.npz, simulation.json inside)"
            )
            return
        if out is None:
            raise InputError(scene, "give --out FILE.npz (or --bag FOLDER)")
        tpath = check_sweep_outputs(out, replace)
        sweep, truth = simulate_sweep(
            build_scene(scene, seed), plan=plan.value, seed=seed, sensor_height=sensor_height
        )
        # the sweep and its truth land together, or neither (nor is an older pair touched)
        with atomic_file(out) as sweep_tmp, atomic_file(tpath) as truth_tmp:
            write_sweep(sweep_tmp, sweep)
            write_truth(truth_tmp, truth, sweep)
    valid = int(sweep.valid_mask().sum())
    console.print(
        f"{scene}: {sweep.shape[0]} scans x {sweep.shape[1]} beams, {valid} valid "
        f"readings -> {escape(str(out))} (truth: {escape(tpath.name)})"
    )


@simulate_app.command("calibration")
def simulate_calibration(
    out: Path = typer.Option(..., "--out", "-o", help="Calibration log .npz to write."),
    axis: Axis = typer.Option("tilt", help="Servo axis."),
    kind: LogKind = typer.Option(
        "fit",
        help="fit (a PWM sweep up and back down, then a slow one), coarse (steps of --step "
        "ticks), thesis (every PWM value 3475-4375, thesis 4.2), or repeatability (4.2.3).",
    ),
    spoil: float = typer.Option(
        0.0,
        callback=_number("--spoil", 0, 1),
        help="Share of PWM values with an object in front of the laser.",
    ),
    one_way: bool = typer.Option(False, "--one-way", help="Up only, not up and back down."),
    step: int = typer.Option(15, min=1, max=900, help="For coarse: the PWM step, ticks."),
    scans_per_command: int = typer.Option(
        1, min=1, max=100, help="For repeatability: scans at each command (eq. 3.6 averages them)."
    ),
    seed: int = typer.Option(0, min=0, help="Seed of the sensor and servo noise."),
    replace: bool = _replace_option(),
):
    """A simulated calibration log: the servo stepped over a flat floor, true values in it.

    Example: drivable simulate calibration --out log.npz --spoil 0.1
    """
    from ..io._atomic import check_single_output, npz_with
    from ..sim.datasets import calibration_log, write_calibration_log

    with _user_errors():
        check_single_output(
            out, "calibration log", suffixes=(".npz",), ours=npz_with("pwm"), replace=replace
        )
        log = calibration_log(
            axis.value,
            kind.value,
            seed=seed,
            spoil=spoil,
            one_way=one_way,
            step=step,
            scans_per_command=scans_per_command,
        )
        write_calibration_log(out, log)
    console.print(
        f"calibration log ({log['axis']}, {kind.value}): {log['pwm'].size} commands, "
        f"PWM {log['pwm'].min()}-{log['pwm'].max()} -> {escape(str(out))}"
    )


OdometryKind = _choice("OdometryKind", ("exact", "wheel"))
NodWay = _choice("NodWay", ("far-to-near", "near-to-far", "both"))


@simulate_app.command("drive")
def simulate_drive(
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    seed: int = typer.Option(0, min=0, help="Seed of the course and the sensor noise."),
    sensor_height: float = _laser_height_option(),
    speed: float = typer.Option(
        None,
        callback=_number("--speed", 0, 5, lo_open=True, optional=True),
        help="Drive at this speed (m/s) while nodding, 8 m along the lane: each sweep with "
        "its scans' poses (default: stand for each sweep at six poses).",
    ),
    scans: int = typer.Option(20, min=2, max=1000, help="With --speed: scans a nod (0.1 s)."),
    odometry: OdometryKind = typer.Option(
        "exact", help="With --speed: exact poses, or wheel odometry (1 percent, 0.5 deg/m)."
    ),
    nod: NodWay = typer.Option(
        "far-to-near",
        help="With --speed: each nod far to near (the plan's order), near to far, or both "
        "(down and back up in turn).",
    ),
):
    """Sweeps along a 10 m course (standing at six poses, or --speed: driving while nodding),
    poses.txt and the world truth, for `drivable map`.

    Example: drivable simulate drive --out drive; drivable simulate drive --speed 0.5 --out d
    """
    from ..sim.datasets import write_drive_dataset

    with _user_errors():
        n = write_drive_dataset(
            out,
            seed=seed,
            sensor_height=sensor_height,
            speed=speed,
            scans=scans,
            odometry=odometry.value,
            nod=nod.value,
        )
    console.print(
        f"drive through the course: {n} sweeps, poses.txt and world_truth.npz -> {escape(str(out))}"
    )


@simulate_app.command("random")
def simulate_random_arena(
    seed: int = typer.Option(..., min=0, help="The arena's seed: the same seed, the same arena."),
    out: Path = typer.Option(..., "--out", "-o", help="The sweep .npz (its truth beside it)."),
    replace: bool = _replace_option(),
):
    """A random arena from the grammar (see the docs, "Random arenas"): a floor (plain,
    slotted, a hole, a drop or stairs), one to three things on it, the laser's height, the
    servos and the laser's noise, all drawn by the seed; scanned once, with its truth.

    Example: drivable simulate random --seed 1000 --out arena.npz
    """
    from ..io._atomic import atomic_file
    from ..sim.random_arena import simulate_random
    from ..sim.truth import write_truth
    from ..sweep import write_sweep

    with _user_errors():
        tpath = check_sweep_outputs(out, replace)
        sweep, truth, arena = simulate_random(seed)
        with atomic_file(out) as sweep_tmp, atomic_file(tpath) as truth_tmp:
            write_sweep(sweep_tmp, sweep)
            write_truth(truth_tmp, truth, sweep)
    console.print(
        f"random arena {seed}: {escape(arena.describe())} -> {escape(str(out))} "
        f"(truth: {escape(tpath.name)})"
    )

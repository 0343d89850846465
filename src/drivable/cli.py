"""The ``drivable`` command line: it parses, calls the Python API and prints.

Commands and groups: ``demo``, ``compile``, ``scan``, ``assemble``, ``classify``, ``run``,
``map``, ``evaluate``, ``bench``, ``view``; ``simulate scene|calibration|drive|device``,
``calibrate fit|repeatability``, ``bag info|sweeps|calibrate``. The short spellings work
too: ``drivable simulate stepfield ...`` (the ``scene`` command), ``drivable calibrate LOG
...`` (the ``fit`` command).

Errors a user can act on are one line on stderr, ``error: FILE: problem``, and exit code 2:
bad options (their allowed range in the message), bad files, and writes the disk refuses.
``drivable run`` exits 3 when a device stayed away past ``--device-timeout``.
"""

from __future__ import annotations

import contextlib
import enum
import math
import signal
import sys
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from typer.core import TyperGroup

from .classify import DEFAULT_METHOD, METHODS
from .config import PROFILES
from .errors import InputError
from .hardware import THESIS_SENSOR_HEIGHT

console = Console(highlight=False)
err_console = Console(stderr=True, highlight=False, soft_wrap=True)


def _default_group(command: str, when_empty: bool):
    """A command group whose first argument, when it names no subcommand, goes to
    ``command`` (so that older spellings keep working)."""

    class DefaultGroup(TyperGroup):
        def parse_args(self, ctx, args):
            if (
                args
                and args[0] not in self.commands
                and args[0] not in ("--help", "-h")
                or not args
                and when_empty
            ):
                args.insert(0, command)
            return super().parse_args(ctx, args)

    return DefaultGroup


_common = dict(add_completion=False, rich_markup_mode=None, pretty_exceptions_enable=False)
app = typer.Typer(
    no_args_is_help=True,
    **_common,
    help="Where can a mobile robot drive? Terrain classification from actuated "
    "2-D laser sweeps and 3-D LiDAR scans. Start with: drivable demo",
)
simulate_app = typer.Typer(
    cls=_default_group("scene", when_empty=True),
    **_common,
    help="Simulate the thesis' scanner: a scene's sweep, a calibration log, or a drive.",
)
calibrate_app = typer.Typer(
    cls=_default_group("fit", when_empty=False),
    no_args_is_help=True,
    **_common,
    help="Servo calibration with the laser (thesis 3.3, 4.2).",
)
bag_app = typer.Typer(
    no_args_is_help=True,
    **_common,
    help="ROS 1 / ROS 2 bags (sqlite3, MCAP): what they hold, and their sweeps "
    "(pip install 'drivable[bag]').",
)


@app.callback()
def _everywhere(
    threads: int = typer.Option(
        None,
        min=1,
        max=4096,
        help="Threads for the compiled kernels (default: all cores, or DRIVABLE_THREADS); "
        "the results are the same with any number.",
    ),
    max_memory: str = typer.Option(
        None,
        help="Refuse work whose estimated peak exceeds this (4G, 512M; default: the memory "
        "available less a margin, or DRIVABLE_MAX_MEMORY).",
    ),
):
    from ._memory import budget, set_max_memory
    from ._threads import set_threads
    from ._threads import threads as threads_now

    set_threads(threads)
    with _user_errors():
        threads_now()  # a bad DRIVABLE_THREADS: one line, before any work
        set_max_memory(max_memory)
        budget()  # a bad DRIVABLE_MAX_MEMORY likewise


app.add_typer(simulate_app, name="simulate")
app.add_typer(calibrate_app, name="calibrate")
app.add_typer(bag_app, name="bag")


@contextlib.contextmanager
def _user_errors():
    """Bad input: one line naming the file and the problem, exit code 2."""
    try:
        yield
    except InputError as exc:
        _fail(str(exc))
    except OSError as exc:  # the disk or the folder said no, where no writer said it better
        where = exc.filename or "drivable"
        _fail(f"{where}: {exc.strerror or exc or type(exc).__name__}")


def _fail(message: str, code: int = 2):
    err_console.print(f"[bold red]error:[/] {escape(' '.join(message.split()))}")
    raise typer.Exit(code)


def _number(
    name: str,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    optional: bool = False,
):
    """A typer callback: the option must be a finite number in [lo, hi] (lo excluded where
    ``lo_open``); the message gives the range."""

    def check(value):
        if value is None and optional:
            return value
        bad = value is None or not math.isfinite(value)
        bad = bad or (lo is not None and (value <= lo if lo_open else value < lo))
        bad = bad or (hi is not None and value > hi)
        if bad:
            low = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
            high = "" if hi is None else f"<= {hi:g}"
            raise typer.BadParameter(
                f"{value} is not a finite number {' and '.join(x for x in (low, high) if x)}",
                param_hint=name,
            )
        return value

    return check


def _choice(name: str, values) -> type[enum.Enum]:
    """A str Enum of ``values``: typer lists them in --help and refuses anything else."""
    return enum.Enum(name, {v: v for v in values}, type=str)


Method = _choice("Method", METHODS)
Profile = _choice("Profile", PROFILES)
Plan = _choice("Plan", ("nod", "roll", "roll90", "pan"))
Axis = _choice("Axis", ("tilt", "roll"))
LogKind = _choice("LogKind", ("fit", "coarse", "thesis", "repeatability"))
Protocol = _choice("Protocol", ("patchwork++", "patchwork"))
PictureSet = _choice("PictureSet", ("all", "fast", "none"))
_METHODS_HELP = ", ".join(METHODS)


# ----------------------------------------------------------------------------- demo


def _laser_height_option():
    """``--sensor-height`` of a simulated or held laser: the thesis robot's 0.45 m."""
    return typer.Option(
        THESIS_SENSOR_HEIGHT,
        callback=_number("--sensor-height", 0, 100, lo_open=True),
        help="Laser centre above the floor, metres.",
    )


@app.command()
def demo(
    out: Path = typer.Option(Path("drivable-demo"), "--out", "-o", help="Output folder."),
    seed: int = typer.Option(0, min=0, help="Seed of the arena and the sensor noise."),
):
    """The main job on the built-in default: simulate a rescue arena (a stepfield, a 15 deg
    ramp, a bar and a cliff), classify it with the fused method, write every output and
    score it against the simulator's truth."""
    from .demo import run_demo

    with _user_errors():
        summary, acc = run_demo(out, seed)
    scores = {
        "obstacle F1 vs truth": (
            f"{acc['obstacle_f1']:.3f}",
            f"{acc['evaluated_readings']} readings <= {acc['max_range']:g} m",
        ),
        "drivable F1 vs truth": (f"{acc['drivable_f1']:.3f}", ""),
        "false obstacles": (f"{100 * acc['false_obstacle_rate']:.2f}", "% of drivable"),
        "cliff edge found": (
            f"{100 * acc['cliff_edge_recall']:.0f}",
            f"% of {acc['cliff_edge_pieces']} pieces of 10 cm",
        ),
    }
    _print_summary(summary, out, scores)


# ----------------------------------------------------------------------------- simulate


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
):
    """A scene's sweep and its truth (SWEEP.truth.npz beside it).

    Examples: drivable simulate --list; drivable simulate stepfield --seed 3 --out sf.npz
    """
    from .io._atomic import atomic_file
    from .sim import SCENES, build_scene, simulate_sweep, truth_path_for, write_truth
    from .sweep import write_sweep

    if list_scenes or scene is None:
        table = Table(title="scenes")
        table.add_column("name")
        table.add_column("what it holds")
        for name in SCENES:
            table.add_row(name, escape(build_scene(name).description))
        table.add_row("calibration", "drivable simulate calibration: a calibration log")
        table.add_row("drive", "drivable simulate drive: sweeps along the course, poses, truth")
        console.print(table)
        return
    with _user_errors():
        if scene not in SCENES:
            raise InputError(
                scene,
                f"unknown scene (known: {', '.join(SCENES)}; and the commands calibration, drive)",
            )
        if bag is not None:
            from .bag.simulate import write_simulated_bag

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
        sweep, truth = simulate_sweep(
            build_scene(scene, seed), plan=plan.value, seed=seed, sensor_height=sensor_height
        )
        tpath = truth_path_for(out)
        # the sweep and its truth land together, or neither (nor is an older pair touched)
        with atomic_file(out) as sweep_tmp, atomic_file(tpath) as truth_tmp:
            write_sweep(sweep_tmp, sweep)
            write_truth(truth_tmp, truth)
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
):
    """A simulated calibration log: the servo stepped over a flat floor, true values in it.

    Example: drivable simulate calibration --out log.npz --spoil 0.1
    """
    from .sim.datasets import calibration_log, write_calibration_log

    with _user_errors():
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


@simulate_app.command("drive")
def simulate_drive(
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    seed: int = typer.Option(0, min=0, help="Seed of the course and the sensor noise."),
    sensor_height: float = _laser_height_option(),
):
    """Sweeps at six poses along a 10 m course, poses.txt and the world truth, for
    `drivable map`.

    Example: drivable simulate drive --out drive
    """
    from .sim.datasets import write_drive_dataset

    with _user_errors():
        n = write_drive_dataset(out, seed=seed, sensor_height=sensor_height)
    console.print(
        f"drive through the course: {n} sweeps, poses.txt and world_truth.npz -> {escape(str(out))}"
    )


# ----------------------------------------------------------------------------- bag


@bag_app.command("info")
def bag_info(bag: Path = typer.Argument(..., help="A ROS 1 .bag, or a ROS 2 bag folder.")):
    """Topics, types, counts, rates and time span of a bag, and which topics look like scans,
    joint angles, IMU, odometry and tf.

    Example: drivable bag info lidarServo/
    """
    from .bag.reader import bag_info as read_info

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
    from .bag.pipeline import write_bag_sweeps
    from .bag.rig import read_rig
    from .io._atomic import refuse_inputs_as_outputs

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
    seen by the up- and down-going half-nods comes out at one height and flat.

    Example: drivable bag calibrate lidarServo/ --rig turboslam.toml --out fitted.toml
    """
    from .bag.calibrate import rig_toml, self_calibrate
    from .bag.rig import read_rig
    from .io._atomic import check_file_target, refuse_inputs_as_outputs, write_bytes_atomic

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
        f"mm ({interval(rep.offset_interval, 1000, '+.0f')})",
    )
    for name, st in (("before", rep.before), ("after", rep.after)):
        table.add_row(f"floor heights std, {name}", f"{st.heights_std_mm:.1f}", "mm")
        table.add_row(f"floor spread median, {name}", f"{st.spread_median_mm:.1f}", "mm")
    console.print(table)
    console.print(
        f"(the intervals hold the values within 5 % of the best fit) -> {escape(str(out))}"
    )


# ----------------------------------------------------------------------------- assemble


def _need_pyserial(command: str) -> None:
    try:
        import serial  # noqa: F401
    except ImportError:
        raise InputError(
            command, "devices need pyserial: pip install 'drivable[devices]'"
        ) from None


def _faults_option():
    return typer.Option(
        None,
        help="Faults of the simulated head, KIND=VALUE,...: drop=P, delay=P:SECONDS, "
        "damage=P, busy=P (per scan), close=EVERY:FOR (the laser's port away), reset=EVERY "
        "(the servo board), seed=N. E.g. drop=0.05,close=20:3",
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
):
    """The thesis' sensor head simulated on two pseudo-terminals: a URG-04LX speaking SCIP 2.0
    and the servo board speaking the firmware's protocol. Every scan is cast at the servos'
    real angles of that moment (dead band, settling, jitter). Prints the laser's port, then
    the board's; serves until Ctrl-C.

    Example: drivable simulate device stepfield, then in another shell
    drivable scan --laser LASER --servo BOARD --plan nod --out sweep.npz
    """
    from .sim import SCENES

    with _user_errors():
        if scene_option is not None:
            if scene != "arena" and scene != scene_option:
                raise InputError("--scene", f"{scene_option!r} and the argument {scene!r} differ")
            scene = scene_option
        if scene not in SCENES:
            raise InputError(scene, f"unknown scene (known: {', '.join(SCENES)})")
        _need_pyserial("drivable simulate device")
        from .sim.faults import parse_faults
        from .sim.rig import simulated_rig

        rig = simulated_rig(
            scene,
            seed=seed,
            sensor_height=sensor_height,
            start_deg=(0.0, tilt),
            faults=parse_faults(faults) if faults else None,
        )
    with rig:
        print(rig.laser.path, flush=True)
        print(rig.board.path, flush=True)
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
            pass


DeadBand = _choice("DeadBand", ("merge", "refuse"))


@app.command(name="compile")
def compile_kernels(
    processes: int = typer.Option(
        None, min=1, max=64, help="Processes at once (default: one per pipeline path)."
    ),
):
    """Compile every kernel now, into the package's own cache, on all cores: what the first
    run would otherwise spend (the README's install command runs it)."""
    from .warmup import compile_kernels as run

    seconds = run(processes)
    console.print(f"compiled the kernels in {seconds:.1f} s; later runs load them from the cache")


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
    dead_band: DeadBand = typer.Option(
        "merge", help="Plan steps under a servo's dead band: merge them, or refuse the plan."
    ),
    readback: bool = typer.Option(
        False, help="Also wait until the controller reads back each command."
    ),
    accel: str = typer.Option(
        None,
        help="The accelerometer at rest, X,Y,Z in the robot's frame (m/s^2): the laser is "
        "levelled (held scans) and gravity recorded for the classification.",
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
):
    """Record scans from a laser into a sweep file: with --servo and --plan a directed 3-D
    scan (thesis A.1.3: one scan per tuple of joint angles, each taken once the servos
    stand); without, --count scans where the laser stands (at --roll and --tilt, or levelled
    by --accel when a --servo holds it).

    Example: drivable scan --laser /dev/ttyACM0 --servo /dev/ttyUSB0 --plan nod --out sweep.npz
    """
    from .geometry import roll_tilt_mount
    from .io._atomic import check_file_target, refuse_inputs_as_outputs
    from .sweep import write_sweep

    with _user_errors():
        _need_pyserial("drivable scan")
        from .devices.directed import directed_sweep, gravity_of, level_joints
        from .devices.record import record_sweep
        from .devices.scip import Urg

        if plan is not None and servo is None:
            raise InputError("--plan", "a directed scan needs the servo controller: --servo PORT")
        if calibration and len(calibration) != 2:
            raise InputError("--calibration", "one calib.json for each joint: roll, then tilt")
        refuse_inputs_as_outputs([out], calibration or [])
        check_file_target(out)  # before the laser runs: a bad target loses no recording
        mount = roll_tilt_mount(sensor_height=sensor_height)
        acc = _xyz(accel, "--accel", "m/s^2") if accel else None
        gravity = gravity_of(acc) if acc else None
        angles = (roll, tilt)
        if acc is not None:
            angles = tuple(level_joints(acc, mount))
        with contextlib.ExitStack() as stack:
            joints = _servo_joints(servo, calibration, baudrate, timeout, stack) if servo else []
            urg = Urg.open(laser, baudrate=baudrate, timeout=timeout)
            stack.callback(urg.close)
            urg.start()
            if plan is not None:
                from .hardware import scan_plan

                with _progress_bar("scanning") as progress:
                    sweep, commands = directed_sweep(
                        urg,
                        joints,
                        scan_plan(plan.value, scans),
                        mount=mount,
                        policy=dead_band.value,
                        readback=readback,
                        gravity=gravity,
                        progress=progress,
                    )
                err_console.print(f"plan {plan.value}: {escape(commands.summary())}")
            else:
                for joint, angle in zip(joints, angles):
                    joint.controller.set_ticks(joint.channel, joint.ticks(angle))
                if joints:  # from wherever they were: the longest turn
                    time.sleep(max(float(j.model.settle_time(90.0)) for j in joints))
                    angles = tuple(j.angle_deg(j.ticks(a)) for j, a in zip(joints, angles))
                sweep = record_sweep(
                    urg,
                    count,
                    joints_rad=[math.radians(a) for a in angles],
                    mount=mount,
                    gravity=gravity,
                )
        write_sweep(out, sweep)
    valid = int(sweep.valid_mask().sum())
    model = urg.parameters.get("MODL", "laser")
    console.print(
        f"{escape(model)} on {escape(laser)}: {sweep.shape[0]} scans x {sweep.shape[1]} "
        f"beams, {valid} valid readings -> {escape(str(out))}"
    )


def _servo_joints(spec, calibration, baudrate, timeout, stack):
    """The roll and tilt joints on channels 0 and 1 of the controller ``spec``."""
    from .devices.servo import open_controller, roll_tilt_joints

    controller = open_controller(spec, baudrate=baudrate, timeout=timeout)
    stack.callback(controller.close)
    return roll_tilt_joints(controller, calibration)


@contextlib.contextmanager
def _progress_bar(what: str):
    """A rich progress bar on stderr; yields ``progress(done, total)``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    columns = ("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn())
    with Progress(*columns, TimeRemainingColumn(), console=err_console, transient=True) as bar:
        task = bar.add_task(what, total=None)
        yield lambda done, total: bar.update(task, completed=done, total=total)


@app.command()
def assemble(
    sweep: Path = typer.Argument(..., help="Sweep .npz (see the README, Formats)."),
    out: Path = typer.Option(..., "--out", "-o", help="Cloud to write: .npy, .ply or .pcd."),
    calibration: list[Path] = typer.Option(
        None,
        help="Servo calibration JSON, one per joint in chain order, for sweeps that carry pwm.",
    ),
):
    """Assemble a sweep into one 3-D point cloud (thesis 3.2).

    Example: drivable assemble sweep.npz --out cloud.ply
    """
    from .io import WRITERS, write_cloud
    from .io._atomic import refuse_inputs_as_outputs
    from .sweep import assemble as assemble_sweep

    with _user_errors():
        if out.suffix.lower() not in WRITERS:
            raise InputError(out, f"cannot write '{out.suffix}' (writable: {', '.join(WRITERS)})")
        refuse_inputs_as_outputs([out], [sweep, *(calibration or [])])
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


# ----------------------------------------------------------------------------- classify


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
    from .inputs import is_bag, is_batch
    from .io._atomic import refuse_inputs_as_outputs
    from .jobs import Settings, classify_bag_input, classify_input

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
        if rig is not None or is_bag(input):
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


def _xyz(text: str, option: str, unit: str = "metres") -> tuple[float, float, float]:
    from .types import MAX_COORDINATE

    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(option, f"{text!r} is not X,Y,Z (three finite numbers, {unit})")
    if unit == "metres" and max(abs(v) for v in values) > MAX_COORDINATE:
        raise InputError(option, f"{text!r}: each coordinate at most {MAX_COORDINATE:g} m")
    return values


def _direction(text: str, option: str) -> tuple[float, float, float]:
    g = _xyz(text, option, "any length")
    if math.hypot(*g) < 1e-9:
        raise InputError(option, f"{text!r} is the zero vector")
    return g


def _classify_batch(inputs, out, method, settings, pictures, workers, scheduler, rig):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from .batch import run_batch
    from .inputs import expand_inputs
    from .io._atomic import refuse_inputs_as_outputs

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


# ----------------------------------------------------------------------------- calibrate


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

    Example: drivable calibrate fit log.npz --out tilt.json (or: drivable calibrate log.npz
    --out tilt.json)
    """
    from .calibration import calibrate, read_calibration_log, summary_rows, write_calibration
    from .io._atomic import refuse_inputs_as_outputs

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
    from .calibration import read_calibration_log, repeatability
    from .io._atomic import refuse_inputs_as_outputs, write_json_atomic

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


# ----------------------------------------------------------------------------- map


@app.command(name="run")
def run_command(
    robot_file: Path = typer.Argument(
        None,
        metavar="[ROBOT.toml]",
        help="The robot from a file (see the README): devices, "
        "plan, classifier, map, outputs, transports.",
    ),
    simulate: str = typer.Option(
        None, help="Run the robot against the simulated sensor head in this scene."
    ),
    ros2_in: bool = typer.Option(
        False,
        "--ros2-in",
        help="Take the sweeps from a ROS 2 robot's own rt/scan and rt/joint_states (roll, "
        "tilt) instead of driving the devices (pip install 'drivable[ros2]').",
    ),
    dds: bool = typer.Option(
        False,
        help="Publish on ROS 2's topics over DDS: rt/drivable/points, rt/drivable/obstacles, "
        "rt/drivable/ground, rt/map, rt/tf (ROS_DOMAIN_ID; CYCLONEDDS_URI).",
    ),
    sensor_height: float = _laser_height_option(),
    foxglove: bool = typer.Option(
        False,
        help="Serve the live view (cloud, map, pose) to the Foxglove app on 127.0.0.1 "
        "(pip install 'drivable[live]').",
    ),
    foxglove_port: int = typer.Option(
        8765, min=0, max=65535, help="The live view's port (0: any free one)."
    ),
    record: Path = typer.Option(None, help="Record the live view's channels to this .mcap."),
    replace: bool = typer.Option(
        False,
        "--replace",
        help="An existing --record file is replaced (whole, when the new recording ends) "
        "instead of refused.",
    ),
    out: Path = typer.Option(None, "--out", "-o", help="Output folder: the map and the sweeps."),
    sweeps: int = typer.Option(None, min=1, help="Stop after this many sweeps (default: Ctrl-C)."),
    plan: Plan = typer.Option("nod", help="Scan plan of each directed scan."),
    scans: int = typer.Option(None, min=2, max=10000, help="Scans a sweep (the plan's own)."),
    method: Method = typer.Option(DEFAULT_METHOD, help="Classifier for each sweep."),
    resolution: float = typer.Option(
        0.1, callback=_number("--resolution", 0.005, 100), help="Map cell size, metres."
    ),
    laser_turn: float = typer.Option(
        0.1,
        callback=_number("--laser-turn", 0, 1, lo_open=True),
        help="The simulated laser's turn, s (the URG-04LX: 0.1).",
    ),  # fmt: skip
    seed: int = typer.Option(0, min=0, help="Seed of the scene and the sensor noise."),
    faults: str = _faults_option(),
    device_timeout: float = typer.Option(
        10.0,
        callback=_number("--device-timeout", 0, 86400, lo_open=True),
        help="A device down longer than this ends the run (exit code 3, the map written), s.",
    ),
):
    """The robot live (thesis appendix A.1): the laser-scanner module takes directed scans,
    obstacle detection classifies each sweep, the map module fuses them, the outputs module
    writes the map; a dispatcher routes every message. A line per sweep: time per stage and
    the map. Ctrl-C (or SIGTERM) stops within a second, the map written first.

    Example: drivable run --simulate stepfield --sweeps 3 --out run
    """
    from .geometry import roll_tilt_mount
    from .io._atomic import check_output_dir, refuse_inputs_as_outputs
    from .runtime import simulated_robot
    from .runtime.robot import ros2_robot
    from .sim import SCENES

    def progress(line):
        err_console.print(escape(line))

    with _user_errors():
        if robot_file is not None:
            from .runtime.config import read_robot_config, robot_from_config

            if simulate is not None or ros2_in:
                raise InputError(robot_file, "the file gives the source: no --simulate/--ros2-in")
            cfg = read_robot_config(robot_file)
            out = out or (robot_file.parent / cfg.output.dir)
            base = robot_file.parent
            refuse_inputs_as_outputs(
                [out, cfg.foxglove.record and base / cfg.foxglove.record],
                [robot_file, *(base / c for c in cfg.servo.calibration)]
                + [cfg.classify.config and base / cfg.classify.config],
            )
            check_output_dir(out, "run")
            if cfg.foxglove.record:
                _check_recording(base / cfg.foxglove.record, replace or cfg.foxglove.replace)
            out, robot = robot_from_config(
                cfg, robot_file.parent, out=out, sweeps=sweeps, progress=progress, replace=replace
            )
            return _run_robot(robot, out)
        if (simulate is None) == (not ros2_in):
            raise InputError("drivable run", "give --simulate SCENE or --ros2-in (one of them)")
        if out is None:
            raise InputError("drivable run", "--out DIR: where the map and the sweeps go")
        check_output_dir(out, "run")
        if record is not None:
            from .io._atomic import check_file_target

            refuse_inputs_as_outputs([record], [out])
            check_file_target(record)
            _check_recording(record, replace)
        if ros2_in:
            robot = ros2_robot(
                out,
                mount=roll_tilt_mount(sensor_height=sensor_height),
                method=method.value,
                resolution=resolution,
                sweeps=sweeps,
                progress=progress,
                dds=dds,
                foxglove_port=foxglove_port if foxglove else None,
                record=record,
                replace_record=replace,
            )
        else:
            if simulate not in SCENES:
                raise InputError(simulate, f"unknown scene (known: {', '.join(SCENES)})")
            _need_pyserial("drivable run --simulate")
            from .sim.faults import parse_faults

            robot = simulated_robot(
                simulate,
                out,
                plan=plan.value,
                scans=scans,
                method=method.value,
                resolution=resolution,
                sweeps=sweeps,
                seed=seed,
                sensor_height=sensor_height,
                laser_turn=laser_turn,
                faults=parse_faults(faults) if faults else None,
                device_timeout=device_timeout,
                progress=progress,
                dds=dds,
                foxglove_port=foxglove_port if foxglove else None,
                record=record,
                replace_record=replace,
            )
    _run_robot(robot, out)


def _check_recording(path: Path, replace: bool) -> None:
    if path.exists() and not replace:
        raise InputError(
            path, "exists; give another path, or --replace to replace it when the new one ends"
        )


def _run_robot(robot, out: Path) -> None:
    if robot.view is not None:
        err_console.print(f"live view: ws://127.0.0.1:{robot.view.port} (the Foxglove app)")
    sweeps = robot.detection.sweeps
    try:
        done = robot.run(sweeps)
    except KeyboardInterrupt:  # Ctrl-C: the robot's normal stop (the map was written)
        done = robot.map.sweeps
    except SystemExit as exc:  # SIGTERM (see _terminate), as a service manager stops it
        if exc.code != 128 + signal.SIGTERM:
            raise
        done = robot.map.sweeps
    for failure in robot.dispatcher.failures:
        err_console.print(f"[bold red]module failed:[/] {escape(failure)}")
    outputs = robot.outputs
    if not robot.saved:  # the disk said no: the files of the last good write stay
        lost = len(outputs.pending) + outputs.lost
        _fail(
            f"{outputs.error or out}: {done} sweeps mapped but {lost} sweeps and the newest "
            f"map not written; on disk: {outputs.written} sweeps and the map of "
            f"{outputs.map_written}"
        )
    console.print(
        f"{done} sweeps mapped -> {escape(str(out))}: {outputs.written} sweep files, the map "
        f"of {outputs.map_written} sweeps",
        soft_wrap=True,
    )
    if robot.stopped_by is not None:  # a device gone: the map so far is written, then this
        _fail(robot.stopped_by, code=3)
    if robot.dispatcher.failures:
        raise typer.Exit(1)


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
    from .io._atomic import atomic_output_dir, refuse_inputs_as_outputs, write_json_atomic
    from .maps import fuse_results, read_poses, write_map_folder
    from .pipeline import classify as run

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


# ----------------------------------------------------------------------------- evaluate


@app.command()
def evaluate(
    pred: Path = typer.Argument(
        ...,
        help="point_labels.npy, a classify output folder, or a folder of per-frame predictions.",
    ),
    truth: Path = typer.Argument(
        ...,
        help="Simulator truth (.truth.npz), a SemanticKITTI .label, or a folder of .label files.",
    ),
    protocol: Protocol = typer.Option(
        "patchwork++",
        help="SemanticKITTI ground protocol: "
        "patchwork++ (vegetation left out) or patchwork "
        "(vegetation below -1.2975 m is ground).",
    ),
    cloud: Path = typer.Option(None, help="The scan (or a folder of STEM.bin) for distance bands."),
    json_out: Path = typer.Option(None, "--json", help="Write the scores as JSON too."),
    workers: int = typer.Option(
        None, min=1, max=1024, help="Many frames on a local Dask cluster of N workers."
    ),
    scheduler: str = typer.Option(None, help="Many frames on an existing Dask cluster."),
):
    """Score predictions against truth: precision, recall, F1, IoU for drivable/ground and
    obstacles, coverage, per distance band, and (simulator) the cliff-edge recall.

    Examples: drivable evaluate out/ arena.truth.npz; drivable evaluate kitti/ 000000.label
    """
    from .evaluate import evaluate_paths
    from .io._atomic import check_file_target, refuse_inputs_as_outputs, write_json_atomic

    with _user_errors():
        if json_out is not None:
            refuse_inputs_as_outputs([json_out], [pred, truth, cloud])
            check_file_target(json_out)
        res = evaluate_paths(
            pred, truth, protocol.value, cloud, workers=workers, scheduler=scheduler
        )
        if json_out is not None:
            write_json_atomic(json_out, res, make_parent=False)
    if res["kind"] == "simulator":
        _print_sim_scores(res, truth)
    else:
        _print_kitti_scores(res, protocol.value)


def _print_sim_scores(res: dict, truth: Path) -> None:
    table = Table(
        title=f"against {escape(truth.name)} ({escape(res['scene'])}), readings within 3.5 m"
    )
    table.add_column("metric")
    for c in ("precision", "recall", "F1", "IoU"):
        table.add_column(c, justify="right")
    keys = ("precision", "recall", "f1", "iou")
    for cls in ("drivable", "obstacle"):
        s = res["overall"][cls]
        table.add_row(cls, *(f"{s[k]:.3f}" for k in keys))
    for cls in ("drivable", "obstacle"):
        for band, sc in res["bands"].items():
            table.add_row(f"{cls} {band}", *(f"{sc[cls][k]:.3f}" for k in keys))
    console.print(table)
    edge = ""
    if res.get("cliff_edge_pieces"):
        edge = (
            f"; cliff edge {100 * res['cliff_edge_recall']:.0f} % of "
            f"{res['cliff_edge_pieces']} pieces"
        )
    console.print(
        f"coverage {100 * res['overall']['coverage']:.1f} % of labelled readings; "
        f"false obstacles {100 * res['overall']['false_obstacle_rate']:.2f} % of "
        f"drivable{edge}"
    )


def _print_kitti_scores(res: dict, protocol: str) -> None:
    table = Table(title=f"SemanticKITTI ground ({protocol} protocol), %")
    table.add_column("frame")
    for c in ("P", "R", "F1", "IoU", "obstacle F1", "coverage"):
        table.add_column(c, justify="right")
    keys = ("precision", "recall", "f1", "iou")
    for frame, r in res["frames"].items():
        g = r["ground"]
        table.add_row(
            escape(frame),
            *(f"{g[k]:.2f}" for k in keys),
            f"{r['obstacle']['f1']:.2f}",
            f"{r['coverage']:.1f}",
        )
    m = res["mean"]
    table.add_row("mean (frames, then sequences)", *(f"{m[k]:.2f}" for k in keys), "", "")
    console.print(table)
    first = next(iter(res["frames"].values()))
    if "bands" in first:
        bands = Table(title="ground F1 per distance band, %")
        bands.add_column("frame")
        for b in first["bands"]:
            bands.add_column(b, justify="right")
        for frame, r in res["frames"].items():
            bands.add_row(escape(frame), *(f"{v['f1']:.2f}" for v in r["bands"].values()))
        console.print(bands)


# ----------------------------------------------------------------------------- bench


@app.command()
def bench(
    data: list[Path] = typer.Argument(
        None,
        help="Clouds or folders of them (KITTI .bin with "
        ".label beside are scored), or sweep .npz files.",
    ),
    runs: int = typer.Option(10, min=1, max=100000, help="Timed runs after one warm-up."),
    methods: str = typer.Option(
        DEFAULT_METHOD, help=f"Comma-separated methods to time ({_METHODS_HELP})."
    ),
    out: Path = typer.Option(None, "--out", "-o", help="Folder for bench.md and bench.json."),
    scenes: bool = typer.Option(
        False, "--scenes", help="The thesis' comparison (4.3.4) on the simulator's scenes instead."
    ),
    seeds: int = typer.Option(5, min=1, max=1000, help="Seeds per scene for --scenes."),
    sensor_height: float = typer.Option(
        None,
        callback=_number("--sensor-height", 0, 100, lo_open=True, optional=True),
        help="Sensor height above the ground for our methods, metres (Patchwork++ assumes 1.723).",
    ),
):
    """Time our methods and, when installed (pip install 'drivable[bench]'), Patchwork++ on
    the same scans in one process; per-stage times on sweeps; or --scenes for the thesis'
    comparison table.

    Examples: drivable bench data/kitti --runs 10 --out bench; drivable bench --scenes
    """
    from . import bench as b
    from .io._atomic import atomic_output_dir, json_text, refuse_inputs_as_outputs

    with _user_errors():
        if out is not None and out.exists() and not out.is_dir():
            raise InputError(out, "exists and is not a folder; --out names a folder")
        refuse_inputs_as_outputs([out], data or [])
        if scenes:
            text, res = b.run_scenes(seeds)
        else:
            if not data:
                raise InputError("bench", "give clouds, sweeps or folders, or --scenes")
            names = tuple(m.strip() for m in methods.split(",") if m.strip())
            text, res = b.run(data, runs=runs, methods=names, sensor_height=sensor_height)
        if out is not None:
            with atomic_output_dir(out, kind="bench") as tmp:
                (tmp / "bench.md").write_text(text + "\n")
                (tmp / "bench.json").write_text(json_text(res))
    console.print(escape(text), soft_wrap=True)


# ----------------------------------------------------------------------------- view


@app.command()
def view(
    directory: Path = typer.Argument(..., help="A classify (or demo) output folder."),
    port: int = typer.Option(8765, min=0, max=65535, help="Port on localhost (0: any free one)."),
):
    """Show the labelled cloud and the grid in 3-D in a browser (three.js, served on
    localhost from the package; no network). Stop with Ctrl-C.

    Example: drivable demo && drivable view drivable-demo
    """
    from .view import serve

    with _user_errors():
        try:
            server = serve(directory, port)
        except OSError as exc:
            raise InputError(
                f"port {port}", f"cannot listen on localhost ({exc.strerror})"
            ) from None
    host, bound = server.server_address[:2]
    console.print(
        f"drivable view of {escape(str(directory))}: open http://{host}:{bound}/ (Ctrl-C stops)"
    )
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()


# ----------------------------------------------------------------------------- helpers


def _table(title: str) -> Table:
    table = Table(title=escape(title), show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    return table


def _warn_dead_band(path, data, small_steps) -> None:
    """Where the scan plan steps a joint by less than its dead band: one warning each."""
    for joint, count, band in small_steps:
        name = data.mount.joints[joint].name
        err_console.print(
            f"[yellow]warning:[/] {escape(str(path))}: {count} of {data.shape[0] - 1} steps of "
            f"joint '{escape(name)}' are smaller than its dead band ({band:g} ticks); the servo "
            "does not move for them (thesis 4.2.2), so those scans' angles are off"
        )


def _load_input(path: Path, calibration: list[Path] | None, sweep_only: bool = False):
    """A sweep (its pwm through the calibrations, if given) or a cloud, with the warnings."""
    from .inputs import load_input, load_sweep

    data, small_steps = (load_sweep if sweep_only else load_input)(path, calibration)
    _warn_dead_band(path, data, small_steps)
    return data


_OUTPUT_FILES = (
    "point_labels.npy",
    "points.ply",
    "grid.npz",
    "map.yaml + map.pgm",
    "config.json",
    "summary.json",
)


def _print_summary(summary: dict, out: Path, scores: dict | None = None) -> None:
    table = _table(
        f"{Path(summary['input']).name}: {summary['method']} ({summary['profile']} profile)"
    )
    table.add_row("readings", str(summary["readings"]), "")
    for name, n in summary["reading_labels"].items():
        table.add_row(f"  {name.replace('_', ' ')}", str(n), "readings")
    for name, n in summary["cell_labels"].items():
        table.add_row(f"  {name.replace('_', ' ')}", str(n), "cells")
    height = summary.get("sensor_height")
    if height is not None and height["value"] is not None:
        how = height["source"]
        if how == "estimated":
            how = f"estimated from the data, confidence {height['confidence']:.2f}"
        table.add_row("sensor height", f"{height['value']:.3f}", f"m ({how})")
    elif height is not None:
        err_console.print(
            f"[yellow]warning:[/] {escape(str(summary['input']))}: no confident sensor height "
            f"from the data (confidence {height['confidence']:.2f}): the reachable ground was "
            "seeded at any height near the sensor; give --sensor-height"
        )
    for name, (value, unit) in (scores or {}).items():
        table.add_row(name, value, unit)
    for stage, sec in summary["seconds"].items():
        table.add_row(f"time: {stage}", f"{1000 * sec:.1f}", "ms")
    console.print(table)
    files = list(_OUTPUT_FILES) + sorted(p.name for p in out.glob("*.png"))
    console.print(f"outputs in [bold]{escape(str(out))}[/]: {', '.join(files)}")


def _terminate(signum, frame):
    # SIGTERM unwinds like Ctrl-C: temporary outputs are removed on the way out
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> None:
    """The console script: usage errors become one line and exit code 2, as input errors."""
    signal.signal(signal.SIGTERM, _terminate)
    try:
        rc = app(args=argv, standalone_mode=False, prog_name="drivable")
    except typer.Abort:
        err_console.print("aborted")
        sys.exit(130)
    except typer.TyperException as exc:  # usage errors: a bad option, a missing argument
        if type(exc).__name__ == "NoArgsIsHelpError":  # a bare group: its help, as asked
            print(exc.format_message())
            sys.exit(0)
        ctx = getattr(exc, "ctx", None)
        where = f"{ctx.command_path}: " if ctx is not None else ""
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        err_console.print(f"[bold red]error:[/] {escape(where + ' '.join(message.split()))}")
        sys.exit(getattr(exc, "exit_code", 2))
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(rc if isinstance(rc, int) else 0)


if __name__ == "__main__":
    main()

"""``drivable run``: the robot's modules live, on a device, a simulated head or ROS 2."""

from __future__ import annotations

import signal
from pathlib import Path

import typer
from rich.markup import escape

from ..errors import InputError
from ..runtime.spec import ATTITUDES, LEVELLING, NODS, ROBOT_PLANS, RobotSpec
from ._app import app
from ._common import (
    Method,
    RollServo,
    _choice,
    _fail,
    _faults_option,
    _laser_height_option,
    _need_pyserial,
    _number,
    _parse_drive,
    _robot_tilt,
    _roll_servo_option,
    _user_errors,
    console,
    err_console,
    stop_taken,
)

RobotPlan = _choice("RobotPlan", ROBOT_PLANS)
Levelling = _choice("Levelling", LEVELLING)
NodWay = _choice("NodWay", NODS)
Attitude = _choice("Attitude", ATTITUDES)
_DEFAULT = RobotSpec(out=Path("run"))  # the defaults, written once in RobotSpec


@app.command(name="run")
def run_command(
    robot_file: Path = typer.Argument(
        None,
        metavar="[ROBOT.toml]",
        help="The robot from a file (see the docs, The robot, live): devices, "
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
    cloud_topic: str = typer.Option(
        None,
        help="With --ros2-in: a LiDAR's sensor_msgs/PointCloud2 topic (e.g. /points) instead "
        "of the laser's scans; each cloud classified with the lidar profile, placed through "
        "/tf and /tf_static where the robot publishes them.",
    ),
    ros2_name: list[str] = typer.Option(
        None,
        "--ros2-name",
        help="Remap a ROS 2 name, KEY=NAME (repeatable): the topics points, obstacles, "
        "ground, map, local_grid, tf, tf_static, diagnostics, scan, joint_states, odom, cloud "
        "and the "
        "frames map_frame, odom_frame, base_frame.",
    ),
    dds: bool = typer.Option(
        False,
        help="Publish on ROS 2's topics over DDS: rt/drivable/points, rt/drivable/obstacles, "
        "rt/drivable/ground, rt/map, rt/tf (ROS_DOMAIN_ID; CYCLONEDDS_URI).",
    ),
    ros2: bool = typer.Option(
        False,
        "--ros2",
        help="Run as a ROS 2 node (rclpy, in RMW_IMPLEMENTATION's middleware) named drivable: "
        "it publishes as --dds does, and with --ros2-in subscribes through the node too; "
        "--ros-args after the options as for any ROS 2 node (-r __node:=, -r __ns:=, "
        "-r from:=to, -p key:=value, --params-file). Without rclpy: the Cyclone DDS path.",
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
    view: bool = typer.Option(
        False,
        help="Serve the live map view to a browser on 127.0.0.1 (drivable view's page, over a "
        "websocket): the map as it grows, the newest sweep, the current 2-D scan and the "
        "robot (pip install 'drivable[live]').",
    ),
    view_port: int = typer.Option(
        8000, min=0, max=65535, help="The browser view's port (0: any free one)."
    ),
    replace: bool = typer.Option(
        False,
        "--replace",
        help="An existing --record file is replaced (whole, when the new recording ends) "
        "instead of refused.",
    ),
    out: Path = typer.Option(None, "--out", "-o", help="Output folder: the map and the sweeps."),
    sweeps: int = typer.Option(None, min=1, help="Stop after this many sweeps (default: Ctrl-C)."),
    plan: RobotPlan = typer.Option(_DEFAULT.plan, help="Scan plan of each directed scan."),
    scans: int = typer.Option(None, min=2, max=10000, help="Scans a sweep (the plan's own)."),
    method: Method = typer.Option(_DEFAULT.method, help="Classifier for each sweep."),
    config: Path = typer.Option(
        None, help="The classifier's TOML/YAML/JSON file over its profile (drivable classify's)."
    ),
    resolution: float = typer.Option(
        _DEFAULT.resolution,
        callback=_number("--resolution", 0.005, 100, optional=True),
        help="Map cell size, metres (default: the classifier's cell, 0.1 m for the tilting "
        "laser, 0.4 m for a LiDAR).",
    ),
    laser_turn: float = typer.Option(
        _DEFAULT.laser_turn,
        callback=_number("--laser-turn", 0, 1, lo_open=True),
        help="The simulated laser's turn, s (the URG-04LX: 0.1).",
    ),  # fmt: skip
    drive: str = typer.Option(
        None,
        help="With --simulate: the robot drives while it scans, SPEED[,TURN] (m/s, rad/s); "
        "its wheel odometry (1 percent of distance, 0.5 deg/m of drift) places each scan.",
    ),
    odometry: str = typer.Option(
        None,
        help="A robot's wheel odometry port (lines 'O t x y yaw'): each scan placed at its "
        "pose (see the docs, A moving robot).",
    ),
    levelling: Levelling = typer.Option(
        _DEFAULT.levelling,
        help="before-sweep: read the attitude sensor (the board's accelerometer, its A) "
        "before each sweep and turn the plan so that the scan plane stands level (thesis "
        "A.1.2); every sweep records gravity either way, where there is a sensor.",
    ),
    nod: NodWay = typer.Option(
        _DEFAULT.nod,
        help="The way each nod runs: auto (near to far while the odometry says the robot "
        "drives forward, else the plan's own), far-to-near, near-to-far, or both (in turn).",
    ),
    attitude: Attitude = typer.Option(
        None,
        help="The attitude sensor: board (its accelerometer, firmware/), or imu "
        "(sensor_msgs/Imu on /imu, with --ros2-in); --levelling before-sweep reads the "
        "board's unless told.",
    ),
    robot_tilt: str = typer.Option(
        None,
        help="With --simulate: the robot stands tilted, ROLL,PITCH (deg, pitch nose up), "
        "as on a slope; its board's accelerometer reads it.",
    ),
    roll_servo: RollServo = _roll_servo_option(),
    seed: int = typer.Option(_DEFAULT.seed, min=0, help="Seed of the scene and the sensor noise."),
    faults: str = _faults_option(),
    device_timeout: float = typer.Option(
        _DEFAULT.device_timeout,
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
    from ..io._atomic import check_output_dir, output_locked, refuse_inputs_as_outputs
    from ..runtime.robot import build_robot
    from ..sim import SCENES

    def progress(line):
        err_console.print(escape(line))

    from ..runtime.robot_params import start_parameters
    from ..runtime.ros2_node import ROS_ARGS

    ros_args = tuple(ROS_ARGS)
    with _user_errors():
        if ros_args and not (ros2 or robot_file is not None):
            raise InputError("--ros-args", "are for the ROS 2 node: give --ros2")
        if robot_file is not None:
            from ..runtime.config import read_robot_file, robot_spec

            if simulate is not None or ros2_in:
                raise InputError(robot_file, "the file gives the source: no --simulate/--ros2-in")
            if roll_servo.value != _DEFAULT.roll_servo:
                raise InputError(robot_file, "the file gives the servos: [servo] roll")
            if config is not None:
                raise InputError(robot_file, "the file gives the classifier: [classify] config")
            if cloud_topic is not None or ros2_name:
                raise InputError(robot_file, "the file gives the ROS 2 names: its [ros2] section")
            cfg = read_robot_file(robot_file)
            base = robot_file.parent
            if ros2:
                raise InputError(robot_file, "the file says whether to be a node: [ros2] node")
            spec = robot_spec(cfg, base, out=out, sweeps=sweeps, replace=replace, ros_args=ros_args)
            if ros_args and not spec.ros2_node:
                raise InputError(
                    "--ros-args", f"are for the ROS 2 node: {robot_file} has no [ros2] node = true"
                )
            spec = start_parameters(spec, progress)  # -p / --params-file over the file's keys
            refuse_inputs_as_outputs(
                [spec.out, spec.record],
                [robot_file, *spec.calibrations]
                + [cfg.classify.config and base / cfg.classify.config],
            )
            check_output_dir(spec.out, "run")
            if spec.record is not None:
                _check_recording(spec.record, spec.replace_record, spec.out)
            with output_locked(spec.out):  # a second run on the same folder: refused
                return _run_robot(build_robot(spec, progress), spec.out)
        if (simulate is None) == (not ros2_in):
            raise InputError("drivable run", "give --simulate SCENE or --ros2-in (one of them)")
        names = _ros2_names(ros2_name, cloud_topic)
        if names.cloud is not None and not ros2_in:
            raise InputError("--cloud-topic", "takes a ROS 2 robot's clouds: give --ros2-in")
        if out is None:
            raise InputError("drivable run", "--out DIR: where the map and the sweeps go")
        refuse_inputs_as_outputs([out, record], [config])
        check_output_dir(out, "run")
        if record is not None:
            from ..io._atomic import check_file_target

            refuse_inputs_as_outputs([record], [out])
            check_file_target(record)
            _check_recording(record, replace, out)
        if ros2_in and roll_servo.value != _DEFAULT.roll_servo:
            raise InputError("--roll-servo", "turns our own servos: a ROS 2 robot's are its own")
        if simulate is not None:
            if simulate not in SCENES:
                raise InputError(simulate, f"unknown scene (known: {', '.join(SCENES)})")
            _need_pyserial("drivable run --simulate")
        from ..config import load_config
        from ..runtime.spec import RobotSpec
        from ..sim.faults import parse_faults

        spec = RobotSpec(
            out=out,
            simulate=simulate,
            drive=_parse_drive(drive, simulate),
            odometry_port=odometry,
            ros2_in=ros2_in,
            device_timeout=device_timeout,
            seed=seed,
            laser_turn=laser_turn,
            faults=parse_faults(faults) if faults and simulate is not None else None,
            sensor_height=sensor_height,
            plan=plan.value,
            scans=scans,
            roll_servo=roll_servo.value,
            attitude=None if attitude is None else attitude.value,
            levelling=levelling.value,
            nod=nod.value,
            robot_tilt=_robot_tilt(robot_tilt, simulate),
            method=method.value,
            config=None if config is None else load_config(config),
            resolution=resolution,
            sweeps=sweeps,
            dds=dds or ros2,
            ros2_node=ros2,
            ros_args=ros_args,
            foxglove_port=foxglove_port if foxglove else None,
            view_port=view_port if view else None,
            record=record,
            replace_record=replace,
            ros2=names,
        )
        spec = start_parameters(spec, progress)  # -p / --params-file over the options' keys
        with output_locked(out):
            robot = build_robot(spec, progress)
            _run_robot(robot, out)


@app.command(name="ros2-params")
def ros2_params_command(
    robot_file: Path = typer.Argument(
        None, metavar="[ROBOT.toml]", help="The robot file whose classifier settings to write."
    ),
    profile: str = typer.Option(
        None, help="Without a robot file: the profile's settings (tilting-laser, lidar)."
    ),
    node: str = typer.Option("/drivable", help="The node's full name (namespace and name)."),
    out: Path = typer.Option(
        None, "--out", "-o", help="The params file to write (default: print)."
    ),
):
    """The classifier's settings as a ROS 2 params file for drivable's node: every
    classify.SECTION.KEY with its description (and, from a robot file, its keys: scan.plan,
    laser.port, ...), for drivable run --ros2 --ros-args --params-file FILE, or for a
    launch file.

    Example: drivable ros2-params robot.toml --out params.yaml
    """
    from ..config import make_config
    from ..io._atomic import check_file_target, refuse_inputs_as_outputs, write_bytes_atomic
    from ..runtime.ros2_params import params_yaml

    with _user_errors():
        if robot_file is not None and profile is not None:
            raise InputError(robot_file, "the file gives the profile: no --profile")
        if not node.startswith("/") or any(ch.isspace() for ch in node):
            raise InputError("--node", f"{node!r} is not a node's full name (/namespace/name)")
        if robot_file is not None:  # the settings the run's node declares (robot.py)
            from ..runtime.config import read_robot_file, robot_spec

            spec = robot_spec(read_robot_file(robot_file), robot_file.parent)
            config = spec.config or make_config("tilting-laser")
        else:
            spec = None
        if robot_file is None:
            from ..names import PROFILE_NAMES

            if profile is not None and profile not in PROFILE_NAMES:
                raise InputError("--profile", f"{profile!r}: one of {', '.join(PROFILE_NAMES)}")
            config = make_config(profile or "tilting-laser")
        text = params_yaml(config, node, spec)
        if out is None:
            console.print(text, end="", markup=False, highlight=False, soft_wrap=True)
            return
        refuse_inputs_as_outputs([out], [robot_file])
        check_file_target(out)
        write_bytes_atomic(out, text.encode())
    err_console.print(f"-> {escape(str(out))}")


def _ros2_names(pairs: list[str] | None, cloud_topic: str | None):
    from ..runtime.spec import Ros2Names

    given = []
    for pair in pairs or []:
        key, sep, name = pair.partition("=")
        if not sep:
            raise InputError("--ros2-name", f"{pair!r} is not KEY=NAME")
        given.append((key.strip(), name))
    try:
        names = Ros2Names().with_names(given)
    except ValueError as exc:
        raise InputError("--ros2-name", str(exc)) from None
    if cloud_topic is None:
        return names
    try:
        return names.with_names([("cloud", cloud_topic)])
    except ValueError:
        raise InputError("--cloud-topic", f"{cloud_topic!r} is not a ROS 2 topic") from None


def _check_recording(path: Path, replace: bool, out: Path) -> None:
    """A recording's path: a file whose folder exists, not inside the output folder (which
    drivable replaces whole), and not an existing file unless --replace."""
    from ..io._atomic import _within, check_file_target

    if _within(path.resolve(), out.resolve()):
        raise InputError(
            path, f"is inside the output folder {out}, which drivable replaces: give one beside it"
        )
    check_file_target(path)
    if path.exists() and not replace:
        raise InputError(
            path, "exists; give another path, or --replace to replace it when the new one ends"
        )


def _run_robot(robot, out: Path) -> None:
    if robot.view is not None:
        err_console.print(f"live view: ws://127.0.0.1:{robot.view.port} (the Foxglove app)")
    if robot.live_view is not None:
        err_console.print(f"live view: {robot.live_view.url} (a browser)")
    sweeps = robot.detection.sweeps
    try:
        done = robot.run(sweeps)
    except KeyboardInterrupt:  # Ctrl-C: the robot's normal stop (the map was written)
        stop_taken()
        done = robot.map.sweeps
    except SystemExit as exc:  # SIGTERM (see _terminate), as a service manager stops it
        if exc.code != 128 + signal.SIGTERM:
            raise
        stop_taken()
        done = robot.map.sweeps
    for failure in robot.dispatcher.failures:
        err_console.print(f"[bold red]module failed:[/] {escape(failure)}")
    outputs = robot.outputs
    lost = len(outputs.pending) + outputs.lost
    # the disk said no (or a second Ctrl-C cut the last write short): where anything is not
    # on disk, say what is; the files of the last good write stay
    if not robot.saved and (lost or outputs.map_written < done):
        _fail(
            f"{outputs.error or out}: {done} sweeps mapped but {lost} sweeps and the newest "
            f"map not written; on disk: {outputs.written} sweeps and the map of "
            f"{outputs.map_written}"
        )
    if done == 0 and outputs.written == 0 and not out.exists():  # nothing came: no folder
        console.print(
            f"0 sweeps mapped: no sweep arrived, so {escape(str(out))} was not made",
            soft_wrap=True,
        )
    else:
        console.print(
            f"{done} sweeps mapped -> {escape(str(out))}: {outputs.written} sweep files, the "
            f"map of {outputs.map_written} sweeps",
            soft_wrap=True,
        )
    if robot.stopped_by is not None:  # a device gone: the map so far is written, then this
        _fail(robot.stopped_by, code=3)
    if robot.dispatcher.failures:
        raise typer.Exit(1)

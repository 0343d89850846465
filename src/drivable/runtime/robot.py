"""A whole robot on the bus: devices, the four modules, and a clean stop."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field

import numpy as np

from .bus import Dispatcher
from .modules import (
    HealthModule,
    LaserScannerModule,
    MapModule,
    ObstacleDetectionModule,
    OutputModule,
)
from .spec import RobotSpec


@dataclass
class Robot:
    dispatcher: Dispatcher
    detection: ObstacleDetectionModule
    map: MapModule
    outputs: OutputModule
    closers: list = field(default_factory=list)
    link: object = None  # the ROS 2 link, where there is one
    view: object = None  # the Foxglove server, where there is one
    live_view: object = None  # the browser's live view (--view), where there is one
    saved: bool = False  # every sweep and the map on disk at the stop
    health: HealthModule | None = None
    rig: object = None  # the simulated head, where the robot runs against it

    def run(self, sweeps: int | None, timeout: float | None = None) -> int:
        """Until ``sweeps`` are in the map (None: until Ctrl-C / SIGTERM), then stop: what is
        not on disk yet is written (``saved`` says whether all of it landed). Returns the
        sweeps mapped."""
        self.dispatcher.start()
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while sweeps is None or self.map.sweeps < sweeps:
                if deadline is not None and time.monotonic() > deadline:
                    break
                if self.dispatcher.failures or self.stopped_by is not None:
                    break
                time.sleep(0.02)
            # the last sweep's messages reach every module before they stop
            drain = time.monotonic() + 10.0
            while any(len(m.inbox) for m in self.dispatcher.modules) and time.monotonic() < drain:
                time.sleep(0.01)
        finally:
            self.dispatcher.stop(1.0)
            # the last writes on this thread: a daemon thread would die with the process
            self.saved = self.outputs.finish()
            if self.link is not None:
                self.link.flush(1.0)
            for close in self.closers:
                with contextlib.suppress(Exception):
                    close()
        return self.map.sweeps

    @property
    def stopped_by(self) -> str | None:
        """Why the robot stopped on its own: a device gone past its timeout, or the
        directed scans failing past the retries' limit; None while neither."""
        if self.health is not None and self.health.gone is not None:
            g = self.health.gone
            return f"{g.device}: gone for {g.down_s:.1f} s ({g.error})"
        if self.detection.gave_up is not None:
            return self.detection.gave_up
        return None


def build_robot(spec: RobotSpec, progress=None) -> Robot:
    """The robot ``spec`` describes, its devices opened (or the simulated head started, or
    the ROS 2 input subscribed). ``progress(line)`` hears the status lines."""
    # the classifier loaded before any device starts: its imports (numba, scipy; seconds on
    # a busy machine) would otherwise come out of the first sweep, and a device's timeout
    from .. import pipeline  # noqa: F401

    _check_attitude(spec)
    if spec.source == "ros2":
        return _ros2_robot(spec, progress)
    if spec.source == "lidar":
        return _lidar_robot(spec, progress)
    if spec.source == "simulate":
        return _simulated_robot(spec, progress)
    return _device_robot(spec, spec.laser_port, spec.servo_port, spec.timeout, progress)


def assemble_robot(
    spec: RobotSpec, source, *, plan_deg, progress=None, closers=(), link=None
) -> Robot:
    """The modules around a source of sweeps (the laser-scanner module, or the ROS 2 input):
    obstacle detection, the map, the outputs, and where asked ROS 2 out and the live view."""
    dispatcher = Dispatcher()
    dispatcher.add(source)
    detection = dispatcher.add(
        ObstacleDetectionModule(
            plan_deg, method=spec.method, config=spec.config, sweeps=spec.sweeps
        )
    )
    resolution = spec.resolution
    if resolution is None:  # the classifier's cell: the map is no finer than what it fuses
        from ..config import make_config

        resolution = (spec.config or make_config("tilting-laser")).grid.cell_size
    world = dispatcher.add(MapModule(resolution))
    outputs = dispatcher.add(
        OutputModule(spec.out, world, progress, spec.save_every, spec.keep_sweeps)
    )
    robot = Robot(dispatcher, detection, world, outputs, list(closers))
    robot.health = dispatcher.add(HealthModule(progress))
    if spec.dds or link is not None:
        from .ros2_modules import Ros2PublisherModule

        # our own laser (not a ROS 2 robot's): its scans shared on rt/scan, rt/joint_states
        robot.link = link or _open_link(
            spec, progress, laser=isinstance(source, LaserScannerModule)
        )
        if hasattr(robot.link, "bind_config"):  # a ROS 2 node: the settings as parameters
            from ..config import make_config

            try:
                robot.link.bind_config(detection, spec.config or make_config("tilting-laser"))
                if not spec.dds:  # else declared with the publisher, whose map they set
                    robot.link.bind_robot(spec)
            except BaseException:
                robot.link.close()  # its thread would outlive the refusal
                raise
        _say_link(spec, robot.link, progress)
        if spec.dds:
            publisher = Ros2PublisherModule(robot.link, fade_s=spec.map_decay_s or None)
            dispatcher.add(publisher)
            if hasattr(robot.link, "bind_robot"):  # map.decay_s applies while it runs
                robot.link.bind_robot(spec, live={"map.decay_s": publisher.set_fade})
    if spec.foxglove_port is not None or spec.record is not None:
        from .foxglove_view import FoxgloveModule

        robot.view = dispatcher.add(
            FoxgloveModule(
                8765 if spec.foxglove_port is None else spec.foxglove_port,
                mcap=spec.record,
                replace=spec.replace_record,
            )
        )
    if spec.view_port is not None:
        from .live_view import LiveViewModule

        robot.live_view = dispatcher.add(
            LiveViewModule(spec.view_port, mount=getattr(source, "mount", None))
        )
        robot.closers.append(robot.live_view.server.shutdown)
    return robot


def _simulated_robot(spec: RobotSpec, progress) -> Robot:
    """The robot against the simulated sensor head in ``spec.simulate``: the drivers talk to
    it over its ptys as they would to the hardware, with ``spec.faults``
    (:class:`~drivable.sim.faults.Faults`) injected where given."""
    from ..hardware import roll_servo
    from ..sim.rig import simulated_rig

    rig = simulated_rig(
        spec.simulate,
        seed=spec.seed,
        sensor_height=spec.sensor_height,
        scan_period=spec.laser_turn,
        faults=spec.faults,
        drive=spec.drive,
        robot_tilt=spec.robot_tilt,
        roll_servo=roll_servo(spec.roll_servo),
    )
    if rig.odometry is not None:  # the drivers read its odometry as a robot's
        from dataclasses import replace

        spec = replace(spec, odometry_port=rig.odometry.path)
    try:
        # a reply may take three of the simulated laser's turns (at least the real 1 s)
        timeout = max(1.0, 3 * spec.laser_turn)
        robot = _device_robot(spec, rig.laser.path, rig.board.path, timeout, progress, rig.mount)
    except BaseException:
        rig.close()
        raise
    robot.closers.append(rig.close)
    robot.rig = rig
    return robot


def _device_robot(spec: RobotSpec, laser: str, servo: str, timeout, progress, mount=None):
    """The robot on a URG-04LX at ``laser`` and a servo controller ``servo`` (PORT[:KIND]),
    roll on channel 0 and tilt on 1, each joint through its ``calib.json`` where given."""
    from ..devices.scip import open_laser
    from ..devices.servo import board_attitude, open_controller, roll_tilt_joints
    from ..geometry import roll_tilt_mount
    from ..hardware import check_reach, roll_servo, scan_plan

    mount = mount or roll_tilt_mount(sensor_height=spec.sensor_height)
    # a scan's reply that comes late, but whole, is still used; the driver retries a failed
    # scan, and the laser module rides out a longer absence request by request
    urg = open_laser(laser, baudrate=spec.baudrate, timeout=timeout, late_s=timeout)
    closers = [lambda: urg.close()]  # the port it holds then, after any reopening
    try:
        controller = open_controller(servo, baudrate=spec.baudrate, timeout=timeout)
        closers.append(lambda: controller.close())
        joints = roll_tilt_joints(
            controller, list(spec.calibrations) or None, roll=roll_servo(spec.roll_servo)
        )
        odometry = None
        if spec.odometry_port is not None:
            from ..devices.odometry import OdometryReader

            odometry = OdometryReader.open(spec.odometry_port)
            closers.append(odometry.close)
        source = LaserScannerModule(
            urg,
            joints,
            mount,
            device_timeout=spec.device_timeout,
            odometry=odometry,
            attitude=board_attitude(controller, servo) if spec.attitude_source == "board" else None,
            levelling=spec.levelling,
            nod=spec.nod,
        )
        plan = scan_plan(spec.plan, spec.scans)
        # a plan its servos cannot reach: refused now, in one line (not a device gone later)
        check_reach(plan, [j.model for j in joints], [j.name for j in mount.joints], hint=None)
        return assemble_robot(spec, source, plan_deg=plan, progress=progress, closers=closers)
    except BaseException:
        for close in closers:
            with contextlib.suppress(Exception):
                close()
        raise


def _check_attitude(spec: RobotSpec) -> None:
    from ..errors import InputError

    ours = spec.source in ("devices", "simulate")
    if spec.levelling != "off" and not ours:
        raise InputError(
            "--levelling", "levels our own servos: a ROS 2 robot's joints are not ours to turn"
        )
    if spec.attitude == "imu" and spec.source != "ros2":
        raise InputError("--attitude", "imu: a ROS 2 robot's sensor_msgs/Imu, with --ros2-in")
    if spec.attitude == "board" and not ours:
        raise InputError("--attitude", "board: the drivable board's accelerometer, not on ROS 2")
    if any(spec.robot_tilt) and spec.source != "simulate":
        raise InputError("--robot-tilt", "tilts the simulated robot: with a scene to simulate")


def _open_link(spec: RobotSpec, progress, **kw):
    """The ROS 2 link the spec asks for: an rclpy node (``--ros2``) where rclpy imports,
    else the Cyclone DDS link; the start-up line says which."""
    from .ros2_node import open_link

    return open_link(spec.ros2, node=spec.ros2_node, ros_args=spec.ros_args, **kw)


def _say_link(spec: RobotSpec, link, progress) -> None:
    """The start-up line of the ROS 2 link: the node and its middleware, or why not."""
    from .ros2_node import rclpy_available

    if progress is None:
        return
    if hasattr(link, "describe"):
        progress(link.describe())
    elif spec.ros2_node and not rclpy_available():
        progress(
            "ROS 2's rclpy not found: on Cyclone DDS, not a node in the ROS graph "
            "(pip install ros-rclpy ros-rmw-fastrtps-cpp ros-sensor-msgs ros-nav-msgs)"
        )
    if not hasattr(link, "describe") and spec.dds:
        # measured: benchmarks/ros2_delivery.py (issue #44)
        progress(
            "ROS 2 over Cyclone DDS: a Fast DDS subscriber at ROS defaults loses most clouds "
            "of 0.5 MB and more (its UDP receive buffer is small); run --ros2 where rclpy is "
            "installed, or give the subscriber a Fast DDS profile with a 4 MB UDP receive "
            "buffer (docs: ROS 2)"
        )


def _ros2_robot(spec: RobotSpec, progress, gap_s: float = 0.5) -> Robot:
    """The robot on a ROS 2 robot's own laser: sweeps from ``rt/scan`` and
    ``rt/joint_states`` (see :class:`~drivable.runtime.ros2_modules.Ros2SweepSource`)."""
    from ..geometry import roll_tilt_mount
    from .ros2_modules import Ros2SweepSource

    mount = roll_tilt_mount(sensor_height=spec.sensor_height)
    link = _open_link(spec, progress, subscribe=True, imu=spec.attitude == "imu")
    source = Ros2SweepSource(link, mount, gap_s=gap_s)
    if progress is not None:
        n = spec.ros2
        extra = f", {n.imu}" if spec.attitude == "imu" else ""
        progress(f"waiting for {n.scan} and {n.joint_states} (and {n.odom}{extra}, where sent)")
    plan = np.zeros((2, mount.n_joints))
    return assemble_robot(spec, source, plan_deg=plan, progress=progress, link=link)


def _lidar_robot(spec: RobotSpec, progress) -> Robot:
    """The robot on a LiDAR's clouds (``spec.cloud_topic``): each classified with the lidar
    profile (or ``spec.config``), placed through tf where the robot publishes it (see
    :class:`~drivable.runtime.ros2_modules.Ros2CloudSource`)."""
    from dataclasses import replace

    from ..config import make_config
    from .ros2_modules import Ros2CloudSource

    link = _open_link(spec, progress)
    source = Ros2CloudSource(link)
    if progress is not None:
        n = spec.ros2
        progress(f"waiting for {n.cloud} (and {n.tf}, {n.tf_static}, {n.odom}, where sent)")
    spec = replace(spec, config=spec.config or make_config("lidar"))
    plan = np.zeros((2, 2))  # no directed scans: the LiDAR turns on its own
    return assemble_robot(spec, source, plan_deg=plan, progress=progress, link=link)

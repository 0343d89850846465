"""What makes a robot, in one value: :class:`RobotSpec`. The command line (``drivable run``)
and the robot file (:class:`~drivable.runtime.config.RobotFile`) each build one, and
:func:`~drivable.runtime.robot.build_robot` takes it whole. Each default is written here
once; this module imports nothing heavy, so that ``--help`` can show them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..names import DEFAULT_METHOD, PLAN_NAMES, ROBOT_SENSOR_HEIGHT

# thesis A.1.2 levels the laser by its attitude sensor; doing it before each sweep is ours
LEVELLING = ("off", "before-sweep")
# the way each nod runs: auto (near to far while the odometry says the robot drives forward,
# else the plan's own), far-to-near (the tilt rising), near-to-far, or both (in turn)
NODS = ("auto", "far-to-near", "near-to-far", "both")
ATTITUDES = ("board", "imu")  # the board's accelerometer, or a ROS 2 robot's IMU

# the robot's mount is roll-tilt (thesis Fig. 3.1): every plan but the pan-tilt mount's
ROBOT_PLANS = tuple(p for p in PLAN_NAMES if p != "pan")


@dataclass(frozen=True)
class Ros2Names:
    """The ROS 2 names drivable uses, each remappable (``drivable run --ros2-name KEY=NAME``,
    the robot file's ``[ros2]``): topics as ROS 2 spells them (``/map``; on the wire
    ``rt/map``), and the frames of REP 105. The map goes out in ``map_frame`` where a
    ``map -> odom`` transform exists, else in ``odom_frame``; a LiDAR's cloud is placed
    through ``base_frame``, whose ground is the sensor height's zero."""

    points: str = "/drivable/points"
    obstacles: str = "/drivable/obstacles"
    ground: str = "/drivable/ground"
    map: str = "/map"
    local_grid: str = "/drivable/local_grid"  # the map's window round the robot, 2 Hz, odom
    tf: str = "/tf"
    tf_static: str = "/tf_static"
    diagnostics: str = "/diagnostics"
    scan: str = "/scan"
    joint_states: str = "/joint_states"
    odom: str = "/odom"
    imu: str = "/imu"  # sensor_msgs/Imu, with attitude = "imu"
    cloud: str | None = None  # a LiDAR's PointCloud2 in (e.g. /points); None: none
    map_frame: str = "map"
    odom_frame: str = "odom"
    base_frame: str = "base_link"

    def wire(self, key: str) -> str:
        """The DDS topic of a ROS 2 topic name: ``/map`` -> ``rt/map``."""
        return "rt/" + getattr(self, key).lstrip("/")

    def with_names(self, pairs) -> Ros2Names:
        """These names with ``pairs`` (``(key, name)``) over them; an unknown key or an
        empty name is refused (ValueError, naming it)."""
        from dataclasses import fields, replace

        known = {f.name for f in fields(self)}
        update = {}
        for key, name in pairs:
            if key not in known:
                raise ValueError(f"unknown ROS 2 name {key!r} (known: {', '.join(sorted(known))})")
            name = str(name).strip()
            if not name or any(ch.isspace() for ch in name):
                raise ValueError(f"{key}: {name!r} is not a ROS 2 name")
            update[key] = name
        return replace(self, **update)


@dataclass(frozen=True)
class RobotSpec:
    """One robot: where its sweeps come from (``laser_port`` + ``servo_port``, a scene to
    ``simulate``, or ``ros2_in``), how they are taken, classified and mapped, and where the
    results go."""

    out: Path
    # the source: the devices, the simulated head, or a ROS 2 robot's own laser
    laser_port: str | None = None
    servo_port: str | None = None  # PORT or PORT:KIND (drivable, maestro)
    simulate: str | None = None
    ros2_in: bool = False
    # the devices (the URG-04LX's serial settings: its datasheet; a reply within 1 s)
    baudrate: int = 115200
    timeout: float = 1.0
    device_timeout: float = 10.0  # s a device may stay away before the run ends (exit 3)
    calibrations: tuple[Path, ...] = ()
    roll_servo: str = "thesis"  # the roll joint's servo (hardware.ROLL_SERVOS): thesis, wide
    odometry_port: str | None = None  # wheel odometry, O t x y yaw lines (devices.odometry)
    # the simulated head
    drive: tuple[float, float] | None = None  # it drives (m/s, rad/s), its odometry served
    seed: int = 0
    laser_turn: float = 0.1  # s: the URG-04LX's 100 ms a turn (its datasheet)
    faults: object = None  # drivable.sim.faults.Faults
    # the mount and the scan plan; a LiDAR's height comes from tf, else from its clouds
    sensor_height: float = ROBOT_SENSOR_HEIGHT
    plan: str = "nod"
    scans: int | None = None
    # the attitude sensor (thesis A.1.2): "board" (its accelerometer, firmware protocol 2)
    # or "imu" (sensor_msgs/Imu on ros2.imu); levelling "before-sweep" turns each plan so
    # that the scan plane is level (with our own servos: the board's accelerometer)
    attitude: str | None = None
    levelling: str = "off"
    nod: str = "auto"
    robot_tilt: tuple[float, float] = (0.0, 0.0)  # the simulated robot stands tilted, deg
    # classification and the map
    method: str = DEFAULT_METHOD
    config: object = None  # drivable.config.Config; None: the profile's
    resolution: float | None = None  # the map's cell, m; None: the classifier's cell size
    map_decay_s: float = 30.0  # the local grid forgets a cell unseen this long (0: never)
    # (0.1 m for the tilting laser, the thesis' cell of 3.4.1; 0.4 m for a LiDAR)
    # the outputs and the transports
    sweeps: int | None = None  # None: until Ctrl-C / SIGTERM
    save_every: int = 1
    keep_sweeps: int | None = None
    dds: bool = False
    # a ROS 2 node through rclpy where it imports (drivable run --ros2), with the
    # --ros-args that followed the command; else the Cyclone link
    ros2_node: bool = False
    ros_args: tuple[str, ...] = ()
    foxglove_port: int | None = None
    view_port: int | None = None  # the browser's live view (drivable run --view); None: none
    record: Path | None = None
    replace_record: bool = False
    ros2: Ros2Names = Ros2Names()  # with ros2_in and ros2.cloud: a LiDAR's clouds in

    @property
    def attitude_source(self) -> str | None:
        """Where gravity comes from: levelling our own servos reads the board's
        accelerometer unless told otherwise."""
        if self.attitude is None and self.levelling != "off":
            return "board"
        return self.attitude

    @property
    def source(self) -> str:
        """``devices``, ``simulate``, ``ros2`` (scans and joint states) or ``lidar`` (clouds)."""
        if self.ros2_in:
            return "lidar" if self.ros2.cloud else "ros2"
        return "simulate" if self.simulate is not None else "devices"

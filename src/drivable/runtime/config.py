"""``drivable run ROBOT.toml``: a robot from a file. Every section is optional; what is left
out takes the thesis' defaults. Relative paths are relative to the file.

    [laser]                      # the URG-04LX; or simulate = "stepfield" for the simulated head
    port = "/dev/ttyACM0"
    device_timeout = 10          # s: a device down longer ends the run (exit code 3)
    faults = "drop=0.05"         # the simulated head only: see drivable run --help
    drive = [0.3, 0.0]           # the simulated head drives (m/s, rad/s) while it scans
    robot_tilt = [5.0, 4.0]      # the simulated robot stands tilted (roll, pitch; deg)
    [odometry]
    port = "/dev/ttyUSB1"        # wheel odometry, lines "O t x y yaw": each scan at its pose
    [servo]
    port = "/dev/ttyUSB0"
    kind = "drivable"            # or "maestro"
    calibration = ["roll.json", "tilt.json"]
    roll = "thesis"              # the roll servo; "wide" (+-90 deg, 1.0-2.5 ms) for roll90
    [scan]
    plan = "nod"                 # nod, roll, roll90 (the robot's mount is roll-tilt)
    scans = 86
    levelling = "before-sweep"   # the scan plane levelled before each sweep (thesis A.1.2)
    nod = "auto"                 # or far-to-near, near-to-far, both (each sweep in turn)
    [attitude]
    source = "board"             # the board's accelerometer (firmware/, A); "imu" with [ros2]
    [robot]
    sensor_height = 0.45         # m
    [classify]
    method = "fused"
    profile = "tilting-laser"
    config = "classifier.toml"   # drivable classify --config's file
    [map]
    resolution = 0.1             # m; left out: the classifier's cell (0.1 m, a LiDAR's 0.4 m)
    [output]
    dir = "run"
    sweeps = 0                   # 0: until Ctrl-C / SIGTERM
    save_every = 1               # write the map every N sweeps (0: at the stop only)
    keep_sweeps = 0              # only the newest N sweep files on disk (0: all)
    [ros2]
    publish = false              # /drivable/*, /map, /tf, /tf_static, /diagnostics
    subscribe = false            # sweeps from /scan + /joint_states instead of the devices
    cloud = "/points"            # with subscribe: a LiDAR's PointCloud2 instead of scans
    map = "/map"                 # any topic or frame renamed (drivable run --ros2-name)
    base_frame = "base_link"
    [view]
    port = 8000                  # the browser's live view (drivable run --view); left out: none
    [foxglove]
    port = 8765                  # the live view; left out: none
    record = "live.mcap"
    replace = false              # an existing recording: refused (true: replaced at the end)
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator

from ..config import Model, read_toml_model, sourced
from ..errors import InputError
from ..names import METHOD_NAMES, PROFILE_NAMES, ROLL_SERVO_NAMES
from .spec import ATTITUDES, LEVELLING, NODS, ROBOT_PLANS, RobotSpec, Ros2Names

_DEFAULT = RobotSpec(out=Path("run"))  # the defaults, written once in RobotSpec


@sourced(
    {
        "port": "ours: none unless given",
        "simulate": "ours: none unless given",
        "baudrate": "datasheet: URG-04LX, 115200 bit/s (USB: any)",
        "timeout": "ours: a reply within 1 s (the URG-04LX answers in 100 ms a turn)",
        "turn_s": "datasheet: URG-04LX, 100 ms a turn",
        "seed": "ours: the first seed",
        "faults": "ours: none unless given",
        "drive": "ours: none unless given",
        "robot_tilt": "ours: none unless given",
        "device_timeout": "ours: long enough for a USB laser unplugged and plugged in again",
    }
)
class LaserSection(Model):
    port: str | None = Field(None, description="serial port of the URG-04LX")
    simulate: str | None = Field(None, description="a scene: the simulated sensor head")
    baudrate: int = Field(_DEFAULT.baudrate, gt=0)
    timeout: float = Field(_DEFAULT.timeout, gt=0, le=60, description="s a reply may take")
    turn_s: float = Field(
        _DEFAULT.laser_turn, gt=0, le=1, description="the simulated laser's turn, s"
    )
    seed: int = Field(_DEFAULT.seed, ge=0)
    faults: str | None = Field(None, description="the simulated head's faults (--faults)")
    drive: tuple[float, float] | None = Field(
        None, description="the simulated head drives: speed m/s, turn rad/s (--drive)"
    )
    robot_tilt: tuple[float, float] | None = Field(
        None, description="the simulated robot stands tilted: roll, pitch, deg (--robot-tilt)"
    )

    @field_validator("drive")
    @classmethod
    def _drive_in_reach(cls, v):  # the bounds of --drive
        if v is not None and not (0 <= v[0] <= 5 and abs(v[1]) <= 2):
            raise ValueError("speed 0-5 m/s and turn within +-2 rad/s")
        return v

    @field_validator("robot_tilt")
    @classmethod
    def _tilt_in_reach(cls, v):  # the bounds of --robot-tilt
        if v is not None and not (abs(v[0]) <= 45 and abs(v[1]) <= 45):
            raise ValueError("roll and pitch each within +-45 deg")
        return v

    device_timeout: float = Field(
        _DEFAULT.device_timeout,
        gt=0,
        le=86400,
        description="a device down longer ends the run (exit 3), s",
    )


@sourced(
    {
        "port": "ours: none unless given",
    }
)
class OdometrySection(Model):
    port: str | None = Field(None, description="wheel odometry, lines 'O t x y yaw'")


@sourced(
    {
        "port": "ours: none unless given",
        "kind": "ours: the thesis' own board (firmware/)",
        "calibration": "ours: none: the thesis' servo line (its §4.2.2)",
        "roll": "thesis §4.2 (its servo's 3475-4375 ticks); wide: ours, a 180-degree servo "
        "over the firmware's whole 1.0-2.5 ms for Fig. 4.2 right (hardware.WIDE_SERVO)",
    }
)
class ServoSection(Model):
    port: str | None = None
    kind: Literal["drivable", "maestro"] = "drivable"
    calibration: list[str] = Field(default_factory=list, description="calib.json per joint")
    roll: Literal[ROLL_SERVO_NAMES] = Field(
        "thesis",
        description="the roll joint's servo: thesis (3475-4375 ticks, +-25.9 deg) or wide "
        "(1843-4608 ticks, +-90 deg, for --plan roll90)",
    )


@sourced(
    {
        "plan": "ours: a nod 0-44 deg (the thesis' Fig. 4.1 shows a nod, no range)",
        "scans": "ours: the plan's own (86 for the nod: steps above the dead band)",
        "levelling": "ours: off unless asked",
        "nod": "ours: near to far while driving forward (benchmarks/driving.py)",
    }
)
class ScanSection(Model):
    plan: Literal[ROBOT_PLANS] = _DEFAULT.plan
    scans: int | None = Field(None, ge=2, le=10000)
    levelling: Literal[LEVELLING] = Field(
        _DEFAULT.levelling, description="before-sweep: the scan plane levelled first"
    )
    nod: Literal[NODS] = Field(
        _DEFAULT.nod,
        description="the way each nod runs: auto (near to far while driving forward), "
        "far-to-near, near-to-far, both (in turn)",
    )


@sourced(
    {
        "source": "ours: none unless given",
    }
)
class AttitudeSection(Model):
    source: Literal[ATTITUDES] | None = Field(
        None, description="board (its accelerometer) or imu (sensor_msgs/Imu, ROS 2)"
    )


@sourced(
    {
        "sensor_height": "ours: our robot's 0.45 m (the thesis gives none)",
    }
)
class RobotSection(Model):
    sensor_height: float = Field(
        _DEFAULT.sensor_height, gt=0, le=100, description="laser centre above floor, m"
    )


@sourced(
    {
        "method": "ours: the fused method (beats each of the thesis' three)",
        "profile": "ours: none unless given",
        "config": "ours: none unless given",
    }
)
class ClassifySection(Model):
    method: str = _DEFAULT.method
    profile: Literal[PROFILE_NAMES] | None = None
    config: str | None = None


@sourced(
    {
        "resolution": "ours: the classifier's cell (the thesis' 10 cm, its §3.4.1)",
        "decay_s": "ours: 30 s unseen, about 3 m of driving at 0.1 m/s, nav2's local "
        "costmap's usual 3-5 m window: a box or a person gone from where the laser no longer "
        "looks is not kept for ever round the robot (issue #45)",
    }
)
class MapSection(Model):
    resolution: float | None = Field(
        _DEFAULT.resolution, ge=0.005, le=100, description="cell size, m (the classifier's)"
    )
    decay_s: float = Field(
        _DEFAULT.map_decay_s,
        ge=0,
        le=86400,
        description="the local grid's cells not seen for this long are unknown again (/map "
        "keeps them; 0: never), s",
    )


@sourced(
    {
        "dir": "ours: a folder run/ beside the file",
        "sweeps": "ours: until stopped",
        "save_every": "ours: after every sweep (at most once a second)",
        "keep_sweeps": "ours: all of them",
    }
)
class OutputSection(Model):
    dir: str = "run"
    sweeps: int = Field(0, ge=0, description="0: until stopped")
    save_every: int = Field(
        _DEFAULT.save_every,
        ge=0,
        description="sweeps between writes of the map (0: at the stop only)",
    )
    keep_sweeps: int = Field(
        0, ge=0, description="only the newest N sweep files stay on disk (0: all of them)"
    )


@sourced(
    {
        "publish": "ours: off unless asked",
        "subscribe": "ours: off unless asked",
        "node": "ours: off unless asked (the Cyclone DDS path needs no ROS 2 install)",
        "imu": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "points": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "obstacles": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "ground": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "map": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "local_grid": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "tf": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "tf_static": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "diagnostics": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "scan": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "joint_states": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "odom": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "cloud": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "map_frame": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "odom_frame": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
        "base_frame": "ours: ROS 2's own names (REP 105 frames, nav2's /map), spec.Ros2Names",
    }
)
class Ros2Section(Model):
    publish: bool = False
    subscribe: bool = False
    node: bool = Field(
        False,
        description="an rclpy node in the graph (drivable run --ros2), where ROS 2 is installed",
    )
    # the names of spec.Ros2Names, each left out: its default
    points: str | None = None
    obstacles: str | None = None
    ground: str | None = None
    map: str | None = None
    local_grid: str | None = None
    tf: str | None = None
    tf_static: str | None = None
    diagnostics: str | None = None
    scan: str | None = None
    joint_states: str | None = None
    odom: str | None = None
    imu: str | None = Field(None, description="sensor_msgs/Imu, with [attitude] source = 'imu'")
    cloud: str | None = Field(None, description="a LiDAR's PointCloud2 topic, with subscribe")
    map_frame: str | None = None
    odom_frame: str | None = None
    base_frame: str | None = None

    def names(self, source) -> Ros2Names:
        flags = ("publish", "subscribe", "node")
        given = [(k, v) for k, v in self.model_dump().items() if k not in flags]
        try:
            return Ros2Names().with_names([(k, v) for k, v in given if v is not None])
        except ValueError as exc:
            raise InputError(source, f"[ros2] {exc}") from None


@sourced(
    {
        "port": "ours: none unless given",
    }
)
class ViewSection(Model):
    port: int | None = Field(None, ge=0, le=65535, description="the browser's live view")


@sourced(
    {
        "port": "ours: none unless given",
        "record": "ours: none unless given",
        "replace": "ours: an existing recording is refused (nothing lost)",
    }
)
class FoxgloveSection(Model):
    port: int | None = Field(None, ge=0, le=65535)
    record: str | None = None
    replace: bool = Field(False, description="an existing recording is replaced, not refused")


@sourced(
    {
        "laser": "ours: each section's own defaults",
        "servo": "ours: each section's own defaults",
        "odometry": "ours: each section's own defaults",
        "scan": "ours: each section's own defaults",
        "attitude": "ours: each section's own defaults",
        "robot": "ours: each section's own defaults",
        "classify": "ours: each section's own defaults",
        "map": "ours: each section's own defaults",
        "output": "ours: each section's own defaults",
        "ros2": "ours: each section's own defaults",
        "view": "ours: each section's own defaults",
        "foxglove": "ours: each section's own defaults",
    }
)
class RobotFile(Model):
    laser: LaserSection = LaserSection()
    servo: ServoSection = ServoSection()
    odometry: OdometrySection = OdometrySection()
    scan: ScanSection = ScanSection()
    attitude: AttitudeSection = AttitudeSection()
    robot: RobotSection = RobotSection()
    classify: ClassifySection = ClassifySection()
    map: MapSection = MapSection()
    output: OutputSection = OutputSection()
    ros2: Ros2Section = Ros2Section()
    view: ViewSection = ViewSection()
    foxglove: FoxgloveSection = FoxgloveSection()


def read_robot_file(path: Path) -> RobotFile:
    """The file, checked: a wrong key, type or value is one line naming it."""
    cfg = read_toml_model(path, RobotFile, "robot")
    if cfg.classify.method not in METHOD_NAMES:
        raise InputError(path, f"[classify] unknown method {cfg.classify.method!r}")
    sources = [cfg.laser.port is not None, cfg.laser.simulate is not None, cfg.ros2.subscribe]
    if sum(sources) != 1:
        raise InputError(
            path, "give one source: [laser] port, [laser] simulate, or [ros2] subscribe = true"
        )
    if cfg.laser.simulate is not None:
        from ..sim import SCENES

        if cfg.laser.simulate not in SCENES:
            raise InputError(
                path,
                f"[laser] simulate: unknown scene {cfg.laser.simulate!r} (known: "
                f"{', '.join(SCENES)})",
            )
    if cfg.laser.faults:
        from ..sim.faults import parse_faults

        parse_faults(cfg.laser.faults, f"{path}: [laser] faults")
    cfg.ros2.names(path)  # a bad name: one line now
    if cfg.ros2.cloud is not None and not cfg.ros2.subscribe:
        raise InputError(path, "[ros2] cloud: a LiDAR's clouds come with subscribe = true")
    if cfg.laser.robot_tilt is not None and cfg.laser.simulate is None:
        raise InputError(path, "[laser] robot_tilt: tilts the simulated head (simulate = SCENE)")
    if cfg.laser.robot_tilt is not None and max(map(abs, cfg.laser.robot_tilt)) > 45:
        raise InputError(path, "[laser] robot_tilt: each within +-45 deg")
    ours = not cfg.ros2.subscribe
    if cfg.scan.levelling != "off" and not ours:
        raise InputError(path, "[scan] levelling: levels our own servos, not a ROS 2 robot's")
    if cfg.attitude.source == "imu" and (ours or cfg.ros2.cloud is not None):
        raise InputError(
            path, "[attitude] source = imu: a ROS 2 robot's IMU, with [ros2] subscribe"
        )
    if cfg.attitude.source == "board" and not ours:
        raise InputError(path, "[attitude] source = board: the drivable board, not on ROS 2")
    if cfg.laser.drive is not None and cfg.laser.simulate is None:
        raise InputError(path, "[laser] drive: drives the simulated head (simulate = SCENE)")
    if cfg.laser.port is not None and cfg.servo.port is None:
        raise InputError(path, "[servo] port: a directed scan needs the servo controller")
    return cfg


def _rel(base: Path, p) -> Path | None:
    return None if p is None else (Path(p) if Path(p).is_absolute() else base / p)


def robot_spec(
    cfg: RobotFile, base: Path, *, out=None, sweeps=None, replace=False, ros_args=()
) -> RobotSpec:
    """The :class:`~drivable.runtime.spec.RobotSpec` a robot file says (relative paths from
    ``base``, its folder); ``out``, ``sweeps`` and ``replace`` are the command line's, over
    the file's, ``ros_args`` the ``--ros-args`` for its ROS 2 node."""
    from ..config import load_config
    from ..sim.faults import parse_faults

    profile = cfg.classify.profile
    servo = cfg.servo.port
    if servo is not None and cfg.servo.kind == "maestro":
        servo += ":maestro"
    return RobotSpec(
        out=Path(out) if out is not None else _rel(base, cfg.output.dir),
        laser_port=cfg.laser.port,
        servo_port=servo,
        simulate=cfg.laser.simulate,
        ros2_in=cfg.ros2.subscribe,
        baudrate=cfg.laser.baudrate,
        timeout=cfg.laser.timeout,
        device_timeout=cfg.laser.device_timeout,
        calibrations=tuple(_rel(base, c) for c in cfg.servo.calibration),
        roll_servo=cfg.servo.roll,
        seed=cfg.laser.seed,
        drive=cfg.laser.drive,
        odometry_port=cfg.odometry.port,
        laser_turn=cfg.laser.turn_s,
        faults=parse_faults(cfg.laser.faults) if cfg.laser.faults else None,
        sensor_height=cfg.robot.sensor_height,
        plan=cfg.scan.plan,
        scans=cfg.scan.scans,
        levelling=cfg.scan.levelling,
        nod=cfg.scan.nod,
        attitude=cfg.attitude.source,
        robot_tilt=cfg.laser.robot_tilt or (0.0, 0.0),
        method=cfg.classify.method,
        config=(
            load_config(_rel(base, cfg.classify.config), profile)
            if cfg.classify.config or profile
            else None
        ),
        resolution=cfg.map.resolution,
        map_decay_s=cfg.map.decay_s,
        sweeps=sweeps if sweeps is not None else (cfg.output.sweeps or None),
        save_every=cfg.output.save_every,
        keep_sweeps=cfg.output.keep_sweeps or None,
        dds=cfg.ros2.publish or cfg.ros2.node,
        ros2_node=cfg.ros2.node,
        ros_args=ros_args,
        foxglove_port=cfg.foxglove.port,
        view_port=cfg.view.port,
        record=_rel(base, cfg.foxglove.record),
        replace_record=replace or cfg.foxglove.replace,
        ros2=cfg.ros2.names(base),
    )

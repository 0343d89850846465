"""``drivable run ROBOT.toml``: a robot from a file. Every section is optional; what is left
out takes the thesis' defaults. Relative paths are relative to the file.

    [laser]                      # the URG-04LX; or simulate = "stepfield" for the simulated head
    port = "/dev/ttyACM0"
    device_timeout = 10          # s: a device down longer ends the run (exit code 3)
    faults = "drop=0.05"         # the simulated head only: see drivable run --help
    [servo]
    port = "/dev/ttyUSB0"
    kind = "drivable"            # or "maestro"
    calibration = ["roll.json", "tilt.json"]
    [scan]
    plan = "nod"                 # nod, roll, roll90
    scans = 86
    [robot]
    sensor_height = 0.45         # m
    [classify]
    method = "fused"
    profile = "tilting-laser"
    config = "classifier.toml"   # drivable classify --config's file
    [map]
    resolution = 0.1             # m
    [output]
    dir = "run"
    sweeps = 0                   # 0: until Ctrl-C / SIGTERM
    save_every = 1               # write the map every N sweeps (0: at the stop only)
    keep_sweeps = 0              # only the newest N sweep files on disk (0: all)
    [ros2]
    publish = false              # rt/drivable/*, rt/map, rt/tf
    subscribe = false            # sweeps from rt/scan + rt/joint_states instead of the devices
    [foxglove]
    port = 8765                  # the live view; left out: none
    record = "live.mcap"
    replace = false              # an existing recording: refused (true: replaced at the end)
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from ..classify import METHODS
from ..config import read_toml_model
from ..errors import InputError
from ..hardware import THESIS_SENSOR_HEIGHT


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class LaserSection(_Section):
    port: str | None = Field(None, description="serial port of the URG-04LX")
    simulate: str | None = Field(None, description="a scene: the simulated sensor head")
    baudrate: int = Field(115200, gt=0)
    timeout: float = Field(1.0, gt=0, le=60, description="s a reply may take")
    turn_s: float = Field(0.1, gt=0, le=1, description="the simulated laser's turn, s")
    seed: int = Field(0, ge=0)
    faults: str | None = Field(None, description="the simulated head's faults (--faults)")
    device_timeout: float = Field(
        10.0, gt=0, le=86400, description="a device down longer ends the run (exit 3), s"
    )


class ServoSection(_Section):
    port: str | None = None
    kind: Literal["drivable", "maestro"] = "drivable"
    calibration: list[str] = Field(default_factory=list, description="calib.json per joint")


class ScanSection(_Section):
    plan: Literal["nod", "roll", "roll90"] = "nod"
    scans: int | None = Field(None, ge=2, le=10000)


class RobotSection(_Section):
    sensor_height: float = Field(
        THESIS_SENSOR_HEIGHT, gt=0, le=100, description="laser centre above floor, m"
    )


class ClassifySection(_Section):
    method: str = "fused"
    profile: str | None = None
    config: str | None = None


class MapSection(_Section):
    resolution: float = Field(0.1, ge=0.005, le=100, description="cell size, m")


class OutputSection(_Section):
    dir: str = "run"
    sweeps: int = Field(0, ge=0, description="0: until stopped")
    save_every: int = Field(
        1, ge=0, description="sweeps between writes of the map (0: at the stop only)"
    )
    keep_sweeps: int = Field(
        0, ge=0, description="only the newest N sweep files stay on disk (0: all of them)"
    )


class Ros2Section(_Section):
    publish: bool = False
    subscribe: bool = False


class FoxgloveSection(_Section):
    port: int | None = Field(None, ge=0, le=65535)
    record: str | None = None
    replace: bool = Field(False, description="an existing recording is replaced, not refused")


class RobotConfig(_Section):
    laser: LaserSection = LaserSection()
    servo: ServoSection = ServoSection()
    scan: ScanSection = ScanSection()
    robot: RobotSection = RobotSection()
    classify: ClassifySection = ClassifySection()
    map: MapSection = MapSection()
    output: OutputSection = OutputSection()
    ros2: Ros2Section = Ros2Section()
    foxglove: FoxgloveSection = FoxgloveSection()


def read_robot_config(path: Path) -> RobotConfig:
    """The file, checked: a wrong key, type or value is one line naming it."""
    cfg = read_toml_model(path, RobotConfig, "robot")
    if cfg.classify.method not in METHODS:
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
    if cfg.laser.port is not None and cfg.servo.port is None:
        raise InputError(path, "[servo] port: a directed scan needs the servo controller")
    return cfg


def robot_from_config(
    cfg: RobotConfig, base: Path, *, out=None, sweeps=None, progress=None, replace=False
):
    """A :class:`~drivable.runtime.robot.Robot` as ``cfg`` says; ``out`` and ``sweeps``
    override its output section."""
    from ..config import load_config
    from ..geometry import roll_tilt_mount
    from .robot import device_robot, ros2_robot, simulated_robot

    def rel(p):
        return None if p is None else (base / p if not Path(p).is_absolute() else Path(p))

    profile = cfg.classify.profile
    common = dict(
        method=cfg.classify.method,
        resolution=cfg.map.resolution,
        sweeps=sweeps if sweeps is not None else (cfg.output.sweeps or None),
        progress=progress,
        dds=cfg.ros2.publish,
        foxglove_port=cfg.foxglove.port,
        record=rel(cfg.foxglove.record),
        replace_record=replace or cfg.foxglove.replace,
        config=(
            load_config(rel(cfg.classify.config), profile)
            if cfg.classify.config or profile
            else None
        ),
        save_every=cfg.output.save_every,
        keep_sweeps=cfg.output.keep_sweeps or None,
    )
    out = Path(out) if out is not None else rel(cfg.output.dir)
    mount = roll_tilt_mount(sensor_height=cfg.robot.sensor_height)
    if cfg.ros2.subscribe:
        return out, ros2_robot(out, mount=mount, **common)
    scan = dict(plan=cfg.scan.plan, scans=cfg.scan.scans)
    if cfg.laser.simulate is not None:
        from ..sim.faults import parse_faults

        robot = simulated_robot(
            cfg.laser.simulate,
            out,
            faults=parse_faults(cfg.laser.faults) if cfg.laser.faults else None,
            device_timeout=cfg.laser.device_timeout,
            seed=cfg.laser.seed,
            sensor_height=cfg.robot.sensor_height,
            laser_turn=cfg.laser.turn_s,
            **scan,
            **common,
        )
        return out, robot
    servo = cfg.servo.port + (":maestro" if cfg.servo.kind == "maestro" else "")
    robot = device_robot(
        out,
        cfg.laser.port,
        servo,
        mount=mount,
        calibrations=[rel(c) for c in cfg.servo.calibration] or None,
        timeout=cfg.laser.timeout,
        baudrate=cfg.laser.baudrate,
        device_timeout=cfg.laser.device_timeout,
        **scan,
        **common,
    )
    return out, robot

"""What makes a robot, in one value: :class:`RobotSpec`. The command line (``drivable run``)
and the robot file (:class:`~drivable.runtime.config.RobotFile`) each build one, and
:func:`~drivable.runtime.robot.build_robot` takes it whole. Each default is written here
once; this module imports nothing heavy, so that ``--help`` can show them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..names import DEFAULT_METHOD, PLAN_NAMES, THESIS_SENSOR_HEIGHT

# the robot's mount is roll-tilt (thesis Fig. 4.1): every plan but the pan-tilt mount's
ROBOT_PLANS = tuple(p for p in PLAN_NAMES if p != "pan")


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
    # the simulated head
    seed: int = 0
    laser_turn: float = 0.1  # s: the URG-04LX's 100 ms a turn (its datasheet)
    faults: object = None  # drivable.sim.faults.Faults
    # the mount and the scan plan
    sensor_height: float = THESIS_SENSOR_HEIGHT
    plan: str = "nod"
    scans: int | None = None
    # classification and the map (0.1 m: the thesis' cell, 3.4.1)
    method: str = DEFAULT_METHOD
    config: object = None  # drivable.config.Config; None: the profile's
    resolution: float = 0.1
    # the outputs and the transports
    sweeps: int | None = None  # None: until Ctrl-C / SIGTERM
    save_every: int = 1
    keep_sweeps: int | None = None
    dds: bool = False
    foxglove_port: int | None = None
    record: Path | None = None
    replace_record: bool = False

    @property
    def source(self) -> str:
        """``devices``, ``simulate`` or ``ros2``."""
        if self.ros2_in:
            return "ros2"
        return "simulate" if self.simulate is not None else "devices"

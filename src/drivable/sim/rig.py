"""The thesis' sensor head simulated: a URG-04LX and the servo board on two ptys, the laser's
every scan cast in a scene at the servos' real angles of that moment. ``drivable simulate
device``, ``drivable run --simulate`` and the tests drive the real drivers against it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import Mount, roll_tilt_mount
from ..hardware import ROBOT_SENSOR_HEIGHT, ROLL_SERVO, TILT_SERVO, ServoModel
from .board import SimulatedBoard, SimulatedServos
from .scanner import laser_readings
from .scenes import build_scene
from .urg import PARAMETERS, STEPS, SimulatedUrg


def _steps_mm(ranges: np.ndarray) -> np.ndarray:
    """The simulator's readings of steps 44-725 (m) as the URG-04LX's millimetres of all 769
    steps; no echo (NaN) or beyond DMAX reads the error code 0, as the real sensor's."""
    ranges = np.atleast_2d(ranges)
    mm = np.zeros((ranges.shape[0], STEPS), np.int64)
    ok = np.where(np.isfinite(ranges) & (ranges <= 5.6), ranges, 0.0)
    mm[:, 44 : 44 + ranges.shape[1]] = np.round(ok * 1000.0).astype(np.int64)
    return mm


@dataclass
class SimulatedRig:
    """The thesis' sensor head simulated: a URG-04LX on a pty whose every scan is cast at the
    servos' real angles of that moment (dead band, settling and jitter included), and the
    servo board on another pty. ``real_deg`` records the real angles of each scan served
    (the truth a test scores against)."""

    laser: SimulatedUrg
    board: SimulatedBoard
    servos: SimulatedServos
    scene: object
    mount: Mount
    sensor_height: float
    real_deg: list
    schedule: object = None  # the scheduled faults, where asked (faults.FaultSchedule)
    drive: object = None  # the robot driving through the scene (odometry.Drive), where asked
    odometry: object = None  # its wheel odometry on a pty (odometry.SimulatedOdometry)

    def close(self) -> None:
        if self.schedule is not None:
            self.schedule.stop()
        self.laser.close()
        self.board.close()
        if self.odometry is not None:
            self.odometry.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def simulated_rig(
    scene_name: str,
    *,
    seed: int = 0,
    sensor_height: float = ROBOT_SENSOR_HEIGHT,
    start_deg: tuple[float, float] = (0.0, 0.0),
    scan_period: float = 0.1,
    faults=None,
    drive: tuple[float, float] | None = None,
    robot_tilt: tuple[float, float] = (0.0, 0.0),
    roll_servo: ServoModel = ROLL_SERVO,
) -> SimulatedRig:
    """A :class:`SimulatedRig` in ``scene_name`` (roll-tilt mount, the thesis' servos), with
    ``faults`` (:class:`~drivable.sim.faults.Faults`) where given; with ``drive`` (speed
    m/s, turn rad/s) the robot drives from the origin while it scans, each scan cast from
    where it is then, and its wheel odometry is served on a third pty. ``robot_tilt``
    (roll, pitch; deg, pitch nose up) has the robot stand tilted, as on a slope: the scans
    are cast through its tilted body, and the board's accelerometer reads gravity so.
    ``roll_servo`` is the servo on the roll joint (the wide one for Fig. 4.2 right's +-90
    deg: :data:`~drivable.hardware.WIDE_SERVO`)."""
    from dataclasses import replace

    from .odometry import Drive, SimulatedOdometry

    scene = build_scene(scene_name, seed)
    if any(robot_tilt):
        scene = replace(scene, robot_tilt=tuple(float(a) for a in robot_tilt))
    up = scene.robot_rotation(0.0).T @ np.array([0.0, 0.0, 1.0])  # at rest: the reaction
    mount = roll_tilt_mount(sensor_height=sensor_height)
    servos = SimulatedServos((roll_servo, TILT_SERVO), seed=seed, start_deg=start_deg)
    rng = np.random.default_rng(seed + 1)
    real_deg: list = []

    moving = None if drive is None else Drive(*drive, seed=seed)

    def ranges_mm():
        real = servos.angles_deg()
        real_deg.append(real)
        pose = (0.0, 0.0, 0.0)
        if moving is not None:  # cast where the robot is at the scan's middle beam
            first, last = laser.scanning
            middle = (first + last) / 2 * scan_period / int(PARAMETERS["ARES"])  # step 0: now
            pose = tuple(moving.true_pose(moving.clock() + middle))
        ranges = laser_readings(
            scene, real, mount=mount, sensor_height=sensor_height, rng=rng, robot_pose=pose
        )
        return _steps_mm(ranges)[0]

    laser = SimulatedUrg(ranges_mm, scan_period=scan_period, faults=faults)
    board = SimulatedBoard(servos, up=lambda: up, seed=seed)
    rig = SimulatedRig(laser, board, servos, scene, mount, sensor_height, real_deg)
    if moving is not None:
        rig.drive, rig.odometry = moving, SimulatedOdometry(moving)
    if faults is not None and (faults.close_every or faults.reset_every):
        from .faults import FaultSchedule

        rig.schedule = FaultSchedule(faults, laser, board)
    return rig

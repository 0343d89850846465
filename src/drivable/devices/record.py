"""Recording from a laser into a sweep file, and the simulated laser that a scene drives.

With no servo controller the laser holds one pose: the joints of every scan are the fixed
angles the user gives, so the file is a sweep the pipeline reads like any other
(``drivable classify scans.npz``). With one, see :mod:`drivable.devices.directed`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import Mount, roll_tilt_mount
from ..sweep import Sweep
from .scip import Urg
from .servo import SimulatedServos
from .sim_servo import SimulatedBoard
from .sim_urg import STEPS, SimulatedUrg

STREAM_MAX = 99  # MD/MS ask for at most 99 scans at a time


def record_sweep(
    urg: Urg, count: int, *, joints_rad, mount: Mount | None = None, gravity=None
) -> Sweep:
    """``count`` scans streamed (``MD``) from a started laser, the laser's own steps and
    range limits (``PP``), host time stamps (``TM``), ``joints_rad`` for every scan;
    ``gravity`` (cloud frame) where known."""
    mount = roll_tilt_mount() if mount is None else mount
    joints = np.asarray(joints_rad, np.float64).reshape(-1)
    if joints.size != mount.n_joints:
        raise ValueError(f"{mount.n_joints} joint angles needed, got {joints.size}")
    scans = []
    while len(scans) < count:
        scans.extend(urg.stream(min(STREAM_MAX, count - len(scans))))
    return sweep_of_scans(urg, scans, np.tile(joints, (len(scans), 1)), mount, gravity=gravity)


def sweep_of_scans(urg: Urg, scans, joints_rad, mount: Mount, *, pwm=None, gravity=None) -> Sweep:
    """A sweep of the laser's scans (:class:`~drivable.devices.scip.Scan`, one per row of
    ``joints_rad``): the laser's own steps and range limits (``PP``), each scan's host time,
    the commands ``pwm`` and ``gravity`` (cloud frame) where given."""
    p = urg.parameters
    return Sweep(
        ranges=np.stack([s.ranges for s in scans]).astype(np.float32),
        angle_min=float(urg.step_angle(scans[0].first_step)),
        angle_increment=urg.angle_increment,
        mount=mount,
        joints=np.asarray(joints_rad, np.float64),
        pwm=pwm,
        range_min=int(p["DMIN"]) / 1000.0,
        range_max=int(p["DMAX"]) / 1000.0,
        stamps=np.array([s.host_time for s in scans]),
        source=urg.name,
        gravity=None if gravity is None else np.asarray(gravity, np.float64),
    )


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

    def close(self) -> None:
        if self.schedule is not None:
            self.schedule.stop()
        self.laser.close()
        self.board.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def simulated_rig(
    scene_name: str,
    *,
    seed: int = 0,
    sensor_height: float = 0.45,
    start_deg: tuple[float, float] = (0.0, 0.0),
    scan_period: float = 0.1,
    faults=None,
) -> SimulatedRig:
    """A :class:`SimulatedRig` in ``scene_name`` (roll-tilt mount, the thesis' servos), with
    ``faults`` (:class:`~drivable.devices.faults.Faults`) where given."""
    from ..sim.scanner import laser_readings
    from ..sim.scenes import build_scene

    scene = build_scene(scene_name, seed)
    mount = roll_tilt_mount(sensor_height=sensor_height)
    servos = SimulatedServos(seed=seed, start_deg=start_deg)
    rng = np.random.default_rng(seed + 1)
    real_deg: list = []

    def ranges_mm():
        real = servos.angles_deg()
        real_deg.append(real)
        ranges = laser_readings(scene, real, mount=mount, sensor_height=sensor_height, rng=rng)
        return _steps_mm(ranges)[0]

    laser = SimulatedUrg(ranges_mm, scan_period=scan_period, faults=faults)
    board = SimulatedBoard(servos)
    rig = SimulatedRig(laser, board, servos, scene, mount, sensor_height, real_deg)
    if faults is not None and (faults.close_every or faults.reset_every):
        from .faults import FaultSchedule

        rig.schedule = FaultSchedule(faults, laser, board)
    return rig

"""Recording from a laser into a sweep file, and the simulated laser that a scene drives.

With no servo controller attached (its driver is still to come) the laser holds one pose:
the joints of every scan are the fixed angles the user gives, so the file is a sweep the
pipeline reads like any other (``drivable classify scans.npz``).
"""

from __future__ import annotations

import itertools

import numpy as np

from ..geometry import Mount, roll_tilt_mount
from ..sweep import Sweep
from .scip import Urg
from .sim_urg import STEPS, SimulatedUrg

STREAM_MAX = 99  # MD/MS ask for at most 99 scans at a time


def record_sweep(urg: Urg, count: int, *, joints_rad, mount: Mount | None = None) -> Sweep:
    """``count`` scans streamed (``MD``) from a started laser, the laser's own steps and
    range limits (``PP``), host time stamps (``TM``), ``joints_rad`` for every scan."""
    mount = roll_tilt_mount() if mount is None else mount
    joints = np.asarray(joints_rad, np.float64).reshape(-1)
    if joints.size != mount.n_joints:
        raise ValueError(f"{mount.n_joints} joint angles needed, got {joints.size}")
    scans = []
    while len(scans) < count:
        scans.extend(urg.stream(min(STREAM_MAX, count - len(scans))))
    first = scans[0].first_step
    p = urg.parameters
    return Sweep(
        ranges=np.stack([s.ranges for s in scans]).astype(np.float32),
        angle_min=float(urg.step_angle(first)),
        angle_increment=urg.angle_increment,
        mount=mount,
        joints=np.tile(joints, (len(scans), 1)),
        range_min=int(p["DMIN"]) / 1000.0,
        range_max=int(p["DMAX"]) / 1000.0,
        stamps=np.array([s.host_time for s in scans]),
        source=urg.name,
    )


def simulated_laser(
    scene_name: str,
    *,
    seed: int = 0,
    tilt_deg: float = 0.0,
    sensor_height: float = 0.45,
    n_distinct: int = 16,
    scan_period: float = 0.1,
) -> SimulatedUrg:
    """A simulated URG-04LX whose readings are the simulator's, the laser tilted by
    ``tilt_deg`` in ``scene_name``: ``n_distinct`` scans (their own sensor noise) served in
    turn. Steps outside the 44-725 the simulator casts read the error code 0."""
    from ..sim.scanner import simulate_sweep
    from ..sim.scenes import build_scene

    scene = build_scene(scene_name, seed)
    plan = np.tile([0.0, tilt_deg], (n_distinct, 1))
    sweep, _ = simulate_sweep(scene, plan=plan, sensor_height=sensor_height, seed=seed)
    mm = np.zeros((n_distinct, STEPS), np.int64)
    # no echo (NaN) or beyond DMAX reads the error code 0, as the real sensor's
    ranges = np.where(np.isfinite(sweep.ranges) & (sweep.ranges <= 5.6), sweep.ranges, 0.0)
    mm[:, 44 : 44 + sweep.shape[1]] = np.round(ranges * 1000.0).astype(np.int64)
    turn = itertools.count()
    return SimulatedUrg(lambda: mm[next(turn) % n_distinct], scan_period=scan_period)

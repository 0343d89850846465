"""Recording from a laser into a sweep file.

With no servo controller the laser holds one pose: the joints of every scan are the fixed
angles the user gives, so the file is a sweep the pipeline reads like any other
(``drivable classify scans.npz``). With one, see :mod:`drivable.devices.directed`.
"""

from __future__ import annotations

import numpy as np

from ..errors import DeviceGone
from ..geometry import Mount, roll_tilt_mount
from ..sweep import Sweep
from .scip import ScipError, Urg

STREAM_MAX = 99  # MD/MS ask for at most 99 scans at a time


def record_sweep(
    urg: Urg, count: int, *, joints_rad, mount: Mount | None = None, gravity=None
) -> Sweep:
    """``count`` scans streamed (``MD``) from a started laser, the laser's own steps and
    range limits (``PP``), host time stamps (``TM``), ``joints_rad`` for every scan;
    ``gravity`` (cloud frame) where known. A stream that fails is recovered by the driver
    (:meth:`~drivable.devices.scip.Urg.after_failure`) and goes on for the scans still
    missing; a laser away past its patience raises :class:`~drivable.errors.DeviceGone`
    with the scans taken."""
    mount = roll_tilt_mount() if mount is None else mount
    joints = np.asarray(joints_rad, np.float64).reshape(-1)
    if joints.size != mount.n_joints:
        raise ValueError(f"{mount.n_joints} joint angles needed, got {joints.size}")
    scans = []
    failing = None
    while len(scans) < count:
        try:
            for scan in urg.stream(min(STREAM_MAX, count - len(scans))):
                scans.append(scan)
                failing = None
        except ScipError as exc:
            try:
                failing = urg.after_failure(exc, failing)
            except ScipError as gone:
                partial = None
                if scans:
                    rows = np.tile(joints, (len(scans), 1))
                    partial = sweep_of_scans(urg, scans, rows, mount, gravity=gravity)
                raise DeviceGone(gone.source, gone.problem, partial) from None
    return sweep_of_scans(urg, scans, np.tile(joints, (len(scans), 1)), mount, gravity=gravity)


def sweep_of_scans(urg: Urg, scans, joints_rad, mount: Mount, *, pwm=None, gravity=None) -> Sweep:
    """A sweep of the laser's scans (:class:`~drivable.devices.scip.Scan`, one per row of
    ``joints_rad``): the laser's own steps and range limits (``PP``), each scan's host time
    (that of its middle beam),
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
        # each scan at the time of its middle beam: where a moving robot's pose is taken
        stamps=np.array([urg.beam_time(s, (s.first_step + s.last_step) / 2) for s in scans]),
        source=urg.name,
        gravity=None if gravity is None else np.asarray(gravity, np.float64),
    )

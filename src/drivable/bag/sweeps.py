"""Scans and joint angles of a bag become sweeps.

Real actuated-laser logs record a ``sensor_msgs/LaserScan`` topic and the servo angle on
another topic, unsynchronised, with the scanner turning while the servo moves. So:

- every beam gets its own time, ``stamp - latency + i * time_increment`` (a ``time_increment``
  of 0 is derived from ``scan_time`` or the scan rate), and its own joint angles,
  interpolated at that time; a scan with no joint sample before and after it is dropped and
  counted, never extrapolated;
- the beams ``angle_min + i * angle_increment`` are resampled to one fixed grid per bag;
  empty scans are dropped and counted; readings above ``range_max`` are invalid;
- a half-nod (a run of scans while the joint moves one way) is one sweep;
- ``latency = "auto"``: the latency for which the floor seen by the up- and the down-going
  half-nods comes out at one height.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..sweep import Sweep, assemble
from ..trajectory import Trajectory, planar_poses
from .reader import messages, open_bag
from .rig import Rig

TWO_PI = 2 * np.pi


@dataclass
class Scans:
    """The scans of a bag, in bag order: times in seconds from ``t0_ns``."""

    t0_ns: int
    stamps: np.ndarray
    angle_min: np.ndarray
    angle_increment: np.ndarray
    beam_dt: np.ndarray
    range_min: np.ndarray
    range_max: np.ndarray
    ranges: list
    empty: int = 0
    # a dict to keep each scan's ranges on the beam grid and its beams' time offsets in,
    # made once: they do not depend on the latency, which a self-calibration tries a hundred
    # times (None: made each time, nothing kept, as a long bag's import wants)
    resampled: dict | None = field(default=None, repr=False, compare=False)


@dataclass
class JointStream:
    """One joint's angle samples: times (seconds from the scans' ``t0_ns``), radians."""

    times: np.ndarray
    angles: np.ndarray


@dataclass
class SweepReport:
    """What became of the bag's scans."""

    scans: int = 0
    empty_scans: int = 0
    scans_without_joint: int = 0
    scans_in_sweeps: int = 0
    beams: int = 0
    latency: float = 0.0
    latency_estimated: bool = False
    latency_table: dict = field(default_factory=dict)
    half_nods: list = field(default_factory=list)
    poses: list | None = None  # x, y, yaw per sweep from odometry (None: standing still)

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _monotonic(times: np.ndarray, source, topic: str) -> None:
    back = np.flatnonzero(np.diff(times) < 0)
    if back.size:
        raise InputError(
            source, f"topic {topic}: stamps go back in time at message {int(back[0]) + 1}"
        )


def read_scans(reader, rig: Rig, source) -> Scans:
    """The scan topic's LaserScans: their stamps, beam layouts and ranges."""
    times, msgs = messages(reader, rig.scan_topic, source, stamp=rig.timing.stamp)
    if not msgs:
        raise InputError(source, f"topic {rig.scan_topic} has no messages")
    if not hasattr(msgs[0], "ranges") or not hasattr(msgs[0], "angle_increment"):
        raise InputError(source, f"topic {rig.scan_topic} is not sensor_msgs/LaserScan")
    _monotonic(times, source, rig.scan_topic)
    t0 = int(times[0])
    stamps = (times - t0) / 1e9
    keep = [i for i, m in enumerate(msgs) if len(m.ranges) > 0]
    period = float(np.median(np.diff(stamps))) if len(stamps) > 1 else 0.1
    angle_min, inc, dt, rmin, rmax, ranges = [], [], [], [], [], []
    for i in keep:
        m = msgs[i]
        r = np.asarray(m.ranges, np.float32)
        step = float(m.angle_increment)
        if not np.isfinite(step) or step == 0 or not np.isfinite(m.angle_min):
            raise InputError(
                source,
                f"topic {rig.scan_topic}: message {i} has angle_min "
                f"{m.angle_min}, angle_increment {m.angle_increment}",
            )
        full = _beams_per_turn(step, r.size, m)
        if m.time_increment > 0:
            beam_dt = float(m.time_increment)
        elif m.scan_time > 0:
            beam_dt = float(m.scan_time) / full
        else:
            beam_dt = period / full
        angle_min.append(float(m.angle_min))
        inc.append(step)
        dt.append(beam_dt)
        rmin.append(float(m.range_min))
        rmax.append(float(m.range_max))
        ranges.append(r)
    if not ranges:
        raise InputError(source, f"topic {rig.scan_topic}: every scan is empty")
    return Scans(
        t0,
        stamps[keep],
        np.array(angle_min),
        np.array(inc),
        np.array(dt),
        np.array(rmin),
        np.array(rmax),
        ranges,
        empty=len(msgs) - len(keep),
    )


def _beams_per_turn(step: float, n: int, msg) -> int:
    """Beams of one whole scan: a full turn for a 360-degree scanner, else its span."""
    span = abs(float(msg.angle_max) - float(msg.angle_min))
    if span >= TWO_PI - 2 * abs(step) or n * abs(step) >= TWO_PI - 2 * abs(step):
        return max(int(round(TWO_PI / abs(step))), n)
    return max(n, int(round(span / abs(step))) + 1)


def read_joint(reader, joint, rig: Rig, t0_ns: int, source) -> JointStream:
    """One joint's angles (radians, by the rig's unit, scale and zero) over time."""
    times, msgs = messages(reader, joint.topic, source, stamp=rig.timing.stamp)
    if not msgs:
        raise InputError(source, f"topic {joint.topic} has no messages")
    _monotonic(times, source, joint.topic)
    values = np.empty(len(msgs))
    for i, m in enumerate(msgs):
        if hasattr(m, "position") and hasattr(m, "name"):  # sensor_msgs/JointState
            names = list(m.name)
            if joint.field not in names:
                raise InputError(
                    source,
                    f"topic {joint.topic}: no joint {joint.field!r} in "
                    f"message {i} (has {', '.join(names)})",
                )
            values[i] = float(m.position[names.index(joint.field)])
        elif hasattr(m, joint.field):
            values[i] = float(getattr(m, joint.field))
        else:
            raise InputError(source, f"topic {joint.topic} has no field {joint.field!r}")
    if not np.isfinite(values).all():
        bad = int(np.flatnonzero(~np.isfinite(values))[0])
        raise InputError(source, f"topic {joint.topic}: angle {values[bad]} in message {bad}")
    return JointStream((times - t0_ns) / 1e9, np.asarray(joint.angle(values), np.float64))


@dataclass
class Extras:
    """The optional streams of a rig: IMU accelerations and odometry poses (times in seconds
    from the scans' ``t0_ns``)."""

    imu_times: np.ndarray | None = None
    imu_acc: np.ndarray | None = None  # [K, 3], m/s^2, the laser-at-rest frame
    odom_times: np.ndarray | None = None
    odom_pose: np.ndarray | None = None  # [K, 3] x, y, yaw (unwrapped)


def read_extras(reader, rig: Rig, t0_ns: int, source) -> Extras:
    """The rig's IMU and odometry topics, where it names them."""
    out = Extras()
    if rig.imu_topic:
        times, msgs = messages(reader, rig.imu_topic, source, stamp=rig.timing.stamp)
        if not msgs or not hasattr(msgs[0], "linear_acceleration"):
            raise InputError(source, f"topic {rig.imu_topic} holds no sensor_msgs/Imu messages")
        acc = np.array(
            [
                [m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
                for m in msgs
            ]
        )
        if not np.isfinite(acc).all():
            raise InputError(source, f"topic {rig.imu_topic}: accelerations not finite")
        out.imu_times, out.imu_acc = (times - t0_ns) / 1e9, acc
    if rig.odometry_topic:
        times, msgs = messages(reader, rig.odometry_topic, source, stamp=rig.timing.stamp)
        if not msgs or not hasattr(msgs[0], "pose"):
            raise InputError(source, f"topic {rig.odometry_topic} holds no nav_msgs/Odometry")
        _monotonic(times, source, rig.odometry_topic)
        pose = []
        for m in msgs:
            p, q = m.pose.pose.position, m.pose.pose.orientation
            yaw = np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
            pose.append([p.x, p.y, yaw])
        pose = np.array(pose, np.float64)
        if not np.isfinite(pose).all():
            raise InputError(source, f"topic {rig.odometry_topic}: poses not finite")
        pose[:, 2] = np.unwrap(pose[:, 2])
        out.odom_times, out.odom_pose = (times - t0_ns) / 1e9, pose
    return out


def _gravity(extras: Extras, t0: float, t1: float, source, topic) -> np.ndarray:
    """The direction of gravity over ``[t0, t1]``: minus the mean acceleration (at rest an
    accelerometer reads +g upward)."""
    sel = (extras.imu_times >= t0) & (extras.imu_times <= t1)
    if not sel.any():
        raise InputError(source, f"topic {topic} has no message during the sweep at {t0:.2f} s")
    g = -extras.imu_acc[sel].mean(axis=0)
    return g / np.linalg.norm(g)


@dataclass(frozen=True)
class BeamGrid:
    angle_min: float
    angle_increment: float
    n_beams: int
    wraps: bool


def beam_grid(scans: Scans) -> BeamGrid:
    """One fixed beam grid for all scans: the median increment, from the smallest start
    (a whole turn for a 360-degree scanner)."""
    inc = float(np.median(scans.angle_increment))
    ends = scans.angle_min + scans.angle_increment * np.array([len(r) - 1 for r in scans.ranges])
    wraps = bool(np.median(np.abs(ends - scans.angle_min)) >= TWO_PI - 3 * abs(inc))
    start = float(np.median(scans.angle_min)) if wraps else float(scans.angle_min.min())
    n = int(round(TWO_PI / abs(inc))) if wraps else int(round((ends.max() - start) / inc)) + 1
    return BeamGrid(start, inc, n, wraps)


def _resample(scans: Scans, grid: BeamGrid, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Scan ``k``'s ranges on the grid, and each grid beam's time offset from its stamp."""
    r = scans.ranges[k]
    phi = scans.angle_min[k] + scans.angle_increment[k] * np.arange(r.size)
    b = np.round((phi - grid.angle_min) / grid.angle_increment).astype(np.int64)
    out = np.full(grid.n_beams, np.nan, np.float32)
    if grid.wraps:
        b %= grid.n_beams
        ok = np.ones(b.size, bool)
    else:
        ok = (b >= 0) & (b < grid.n_beams)
    out[b[ok]] = r[ok]
    grid_phi = grid.angle_min + grid.angle_increment * np.arange(grid.n_beams)
    steps = (grid_phi - scans.angle_min[k]) / scans.angle_increment[k]
    if grid.wraps:
        steps %= TWO_PI / abs(scans.angle_increment[k])
    return out, np.clip(steps, 0, None) * scans.beam_dt[k]


def half_nods(angle: np.ndarray, min_scans: int, min_span: float) -> list[np.ndarray]:
    """Runs of scans while the joint moves one way (a pause joins the run before it)."""
    direction = np.sign(np.diff(angle, prepend=angle[:1]))
    if direction.size > 1:
        direction[0] = direction[1]
    for i in range(1, direction.size):
        if direction[i] == 0:
            direction[i] = direction[i - 1]
    cuts = np.flatnonzero(np.diff(direction) != 0) + 1
    return [
        seg
        for seg in np.split(np.arange(angle.size), cuts)
        if seg.size >= min_scans and np.ptp(angle[seg]) >= min_span
    ]


def build_sweeps(
    scans: Scans,
    joints: list[JointStream],
    rig: Rig,
    latency: float,
    source: str = "bag",
    extras: Extras | None = None,
) -> tuple[list[Sweep], SweepReport]:
    """Sweeps (one joint angle per beam, ``joints [S, B, J]``) at a given latency; with
    ``extras``, each sweep's gravity (IMU) and pose (odometry)."""
    grid = beam_grid(scans)
    report = SweepReport(
        scans=len(scans.ranges) + scans.empty,
        empty_scans=scans.empty,
        beams=grid.n_beams,
        latency=latency,
    )
    n = len(scans.ranges)
    t_first = scans.stamps - latency
    t_last = t_first + scans.beam_dt * (grid.n_beams - 1)
    covered = np.ones(n, bool)
    for js in joints:
        covered &= (t_first >= js.times[0]) & (t_last <= js.times[-1])
    report.scans_without_joint = int((~covered).sum())
    idx = np.flatnonzero(covered)
    if idx.size == 0:
        topics = ", ".join(j.topic for j in rig.joints)
        raise InputError(source, f"no scan lies within the joint topics' time span ({topics})")
    ranges = np.empty((idx.size, grid.n_beams), np.float32)
    offsets = np.empty((idx.size, grid.n_beams))
    for row, k in enumerate(idx):
        if scans.resampled is None:
            ranges[row], offsets[row] = _resample(scans, grid, k)
            continue
        if k not in scans.resampled:
            scans.resampled[k] = _resample(scans, grid, k)
        ranges[row], offsets[row] = scans.resampled[k]
    beam_t = t_first[idx, None] + offsets
    angles = np.stack([np.interp(beam_t, js.times, js.angles) for js in joints], axis=-1)
    # the half-nods follow the joint that moves most
    mid = angles[:, grid.n_beams // 2, :]
    lead = int(np.argmax(np.ptp(mid, axis=0)))
    mount = rig.mount()
    range_max = rig.sweeps.range_max or float(np.median(scans.range_max))
    range_min = (
        rig.sweeps.range_min
        if rig.sweeps.range_min is not None
        else float(np.median(scans.range_min))
    )
    sweeps = []
    poses = []
    for seg in half_nods(mid[:, lead], rig.sweeps.min_scans, np.radians(rig.sweeps.min_span_deg)):
        scan_ids = idx[seg]
        t_span = (float(beam_t[seg].min()), float(beam_t[seg].max()))
        gravity = None
        if extras is not None and extras.imu_acc is not None:
            gravity = _gravity(extras, *t_span, source, rig.imu_topic)
        beam_poses = None
        if extras is not None and extras.odom_pose is not None:
            # every beam at the robot's pose of its own time: a moving robot's sweep placed
            # reading by reading in the odometry frame
            trajectory = Trajectory(
                extras.odom_times,
                planar_poses(extras.odom_pose),
                source=f"{source}: topic {rig.odometry_topic}",
                slack=0.05,
            )
            beam_poses = trajectory.at(beam_t[seg])
            t_mid = 0.5 * (t_span[0] + t_span[1])
            poses.append(
                [
                    float(np.interp(t_mid, extras.odom_times, extras.odom_pose[:, k]))
                    for k in range(3)
                ]
            )
        sweeps.append(
            Sweep(
                ranges[seg],
                grid.angle_min,
                grid.angle_increment,
                mount,
                angles[seg],
                None,
                max(range_min, 0.0),
                range_max,
                scans.stamps[scan_ids] + scans.t0_ns / 1e9,
                source=f"{source} scans {scan_ids[0]}-{scan_ids[-1]}",
                gravity=gravity,
                poses=beam_poses,
            )
        )
        report.half_nods.append([int(scan_ids[0]), int(scan_ids[-1])])
    if extras is not None and extras.odom_pose is not None:
        report.poses = poses
    report.scans_in_sweeps = int(sum(s.shape[0] for s in sweeps))
    if not sweeps:
        raise InputError(
            source,
            f"no half-nod of at least {rig.sweeps.min_scans} scans and "
            f"{rig.sweeps.min_span_deg:g} deg in the bag",
        )
    return sweeps, report


def floor_height(points: np.ndarray) -> tuple[float, float, float]:
    """The dominant horizontal surface below the laser: the densest 2 cm height bin among
    the points within 3 m and below it (bins fixed at whole 2 cm, not at the lowest point,
    which an outlier moves), then the points within 5 cm of their own median, twice over
    (so that where the bin falls does not move the answer by a bin's width); the median and
    spread (std) of those points, and their share of the points within 3 m and below."""
    near = (np.hypot(points[:, 0], points[:, 1]) < 3.0) & (points[:, 2] < 0)
    z = points[near, 2]
    if z.size < 20:
        return float("nan"), float("nan"), 0.0
    bin_m = 0.02
    first = np.floor(z.min() / bin_m) * bin_m
    hist, edges = np.histogram(z, bins=np.arange(first, bin_m + 1e-9, bin_m))
    centre = edges[np.argmax(hist)] + bin_m / 2
    for _ in range(2):
        on = np.abs(z - centre) < 0.05
        centre = float(np.median(z[on]))
    on = np.abs(z - centre) < 0.05
    return float(np.median(z[on])), float(np.std(z[on])), float(on.mean())


def latency_spread(scans, joints, rig, latency: float, source) -> float:
    """How far apart the half-nods put the floor at ``latency``: the std of their floor
    heights (NaN with fewer than two half-nods)."""
    sweeps, _ = build_sweeps(scans, joints, rig, latency, source)
    heights = np.array([floor_height(assemble(s).points)[0] for s in sweeps])
    heights = heights[np.isfinite(heights)]
    return float(np.std(heights)) if heights.size >= 2 else float("nan")


def estimate_latency(scans, joints, rig, source="bag", lo: float = -0.1, hi: float = 0.5):
    """The latency (s) that makes the up- and down-going half-nods agree on the floor's
    height: a coarse search over [lo, hi], then a finer one around its best. Returns the
    latency and the spread at each latency tried."""
    period = float(np.median(np.diff(scans.stamps))) if len(scans.stamps) > 1 else 0.1
    table = {}

    def tried(values):
        for v in values:
            v = round(float(v), 5)
            if v not in table:
                try:
                    table[v] = latency_spread(scans, joints, rig, v, source)
                except InputError:
                    table[v] = float("nan")

    coarse = max(period / 4, 0.01)
    tried(np.arange(lo, hi + 1e-9, coarse))
    finite = {k: v for k, v in table.items() if np.isfinite(v)}
    if not finite:
        return 0.0, table
    best = min(finite, key=finite.get)
    tried(np.arange(best - coarse, best + coarse + 1e-9, period / 40))
    finite = {k: v for k, v in table.items() if np.isfinite(v)}
    return min(finite, key=finite.get), dict(sorted(table.items()))


def sweeps_from_bag(path: str | Path, rig: Rig) -> tuple[list[Sweep], SweepReport]:
    """The half-nod sweeps of a bag by its rig, the latency given or estimated."""
    with open_bag(path) as reader:
        scans = read_scans(reader, rig, path)
        joints = [read_joint(reader, j, rig, scans.t0_ns, path) for j in rig.joints]
        extras = read_extras(reader, rig, scans.t0_ns, path)
    if rig.timing.latency == "auto":
        latency, table = estimate_latency(scans, joints, rig, str(path))
        sweeps, report = build_sweeps(scans, joints, rig, latency, str(path), extras)
        report.latency_estimated, report.latency_table = True, table
    else:
        sweeps, report = build_sweeps(
            scans, joints, rig, float(rig.timing.latency), str(path), extras
        )
    return sweeps, report

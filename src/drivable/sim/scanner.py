"""A simulated Hokuyo URG-04LX on the thesis' servo mounts, taking a scan plan.

A scan plan is a list of joint-angle tuples, one scan per tuple, like the thesis'
``GetLaserscanDirectedM`` request (appendix A.1.3). The sweep file records what the robot
knows (the commanded angles and PWM values); the truth records the real servo angles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..calibration.protocols import SERIES, calibration_commands
from ..geometry import (
    Joint,
    Mount,
    beam_directions,
    chain_transforms,
    pan_tilt_mount,
    roll_tilt_mount,
)
from ..hardware import (
    HOKUYO_URG04LX,
    ROBOT_SENSOR_HEIGHT,
    ROLL_SERVO,
    TILT_SERVO,
    LaserModel,
    ServoModel,
    check_reach,
    plan_servos,
    scan_plan,
)
from ..sweep import Sweep
from .raycast import cast
from .scene import Scene
from .truth import Truth, cell_truth, label_hits


def _ranges_to_indices(start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """Concatenated ``arange(start[i], stop[i])`` for all i, without a Python loop."""
    lengths = np.maximum(stop - start, 0)
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    offsets = np.repeat(start - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
    return np.arange(total) + offsets


def _scan_plane_candidates(origins_s, rot_s, laser: LaserModel):
    """Broad phase: a box can only be hit by the scans whose plane passes within its bounding
    sphere, and within such a scan only by the beams inside the sphere's angular width."""
    n_beams = laser.n_beams
    normals = rot_s[:, :, 2]

    def candidates(k, box):
        rel = box.center - origins_s
        dist_plane = np.einsum("si,si->s", rel, normals)
        scans = np.flatnonzero(np.abs(dist_plane) <= box.radius)
        if scans.size == 0:
            return np.zeros(0, np.int64)
        r = rel[scans]
        u = np.einsum("si,si->s", r, rot_s[scans, :, 0])
        v = np.einsum("si,si->s", r, rot_s[scans, :, 1])
        in_plane = np.hypot(u, v)
        # the sphere's circle in the scan plane, seen from the laser: its angular half-width
        circle = np.sqrt(np.maximum(box.radius**2 - dist_plane[scans] ** 2, 0.0))
        inside = in_plane <= circle + 1e-9
        half = np.where(
            inside, np.pi, np.arcsin(np.clip(circle / np.maximum(in_plane, 1e-12), 0, 1))
        )
        centre = np.arctan2(v, u)
        lo = (
            np.floor((centre - half - laser.angle_min) / laser.angle_increment).astype(np.int64) - 1
        )
        hi = np.ceil((centre + half - laser.angle_min) / laser.angle_increment).astype(np.int64) + 2
        full = inside | (hi - lo >= n_beams)
        lo = np.where(full, 0, np.clip(lo, 0, n_beams))
        hi = np.where(full, n_beams, np.clip(hi, 0, n_beams))
        # beam angles wrap at +-pi: where the interval crosses it, take the whole scan
        wraps = ((centre - half) < -np.pi) | ((centre + half) > np.pi)
        lo = np.where(wraps, 0, lo)
        hi = np.where(wraps, n_beams, hi)
        return _ranges_to_indices(scans * n_beams + lo, scans * n_beams + hi)

    return candidates


def simulate_sweep(
    scene: Scene,
    *,
    plan: str | np.ndarray = "nod",
    mount: Mount | None = None,
    sensor_height: float = ROBOT_SENSOR_HEIGHT,
    laser: LaserModel = HOKUYO_URG04LX,
    servos: tuple[ServoModel, ServoModel] | None = None,
    max_slope_deg: float = 20.0,
    seed: int = 0,
    robot_pose=(0.0, 0.0, 0.0),
    odometry=None,
    clip: bool = False,
) -> tuple[Sweep, Truth]:
    """Scan ``scene`` once and return the sweep (what the robot records) and its truth.

    ``plan`` is a preset name (see :func:`scan_plan`) or ``[S, J]`` joint angles in degrees.
    ``robot_pose`` ``(x, y, yaw)`` places the robot in the scene (metres, radians), or
    ``[S, 3]`` one pose a scan: the robot drives while it nods. ``odometry`` ``[S, 3]``
    (what the robot believes, e.g. :func:`wheel_odometry` of the true poses; default: the
    true poses of a driving robot, none for a standing one) goes into the sweep's
    ``poses``. The truth's frame is the laser at rest at the middle scan. ``servos``
    (default: :func:`~drivable.hardware.plan_servos` of the plan): a plan beyond a joint's
    reach is refused in one line, or with ``clip`` clipped to it (``sweep.source`` says).
    """
    rng = np.random.default_rng(seed)
    if mount is None:
        mount = (
            pan_tilt_mount(sensor_height=sensor_height)
            if (isinstance(plan, str) and plan == "pan")
            else roll_tilt_mount(sensor_height=sensor_height)
        )
    plan_deg = scan_plan(plan) if isinstance(plan, str) else np.asarray(plan, float)
    if servos is None:
        servos = plan_servos(plan) if isinstance(plan, str) else (ROLL_SERVO, TILT_SERVO)
    plan_deg, clipped = check_reach(plan_deg, servos, [j.name for j in mount.joints], clip=clip)
    # the robot commands PWM ticks; it believes the nominal angle of each command
    pwm = np.stack([servos[j].ticks(plan_deg[:, j]) for j in range(plan_deg.shape[1])], axis=1)
    commanded = np.stack([servos[j].angle_deg(pwm[:, j]) for j in range(pwm.shape[1])], axis=1)
    real = np.stack([servos[j].run(pwm[:, j], rng) for j in range(pwm.shape[1])], axis=1)

    rays = _cast_rays(scene, mount, real, sensor_height, laser, robot_pose)
    t, box, normal, origins, dirs = rays.t, rays.box, rays.normal, rays.origins, rays.dirs
    sensor, world_rot = rays.sensor, rays.world_rot
    n_scans, n_beams = plan_deg.shape[0], laser.n_beams

    ranges, wild = _hokuyo_readings(t.reshape(n_scans, n_beams), laser, rng)
    hit_world = origins + dirs * np.where(np.isfinite(t), t, np.nan)[:, None]
    labels, _ = label_hits(scene, hit_world, box, normal, max_slope_deg)
    labels = labels.reshape(n_scans, n_beams)
    mixed = _apply_mixed_pixels(ranges, t.reshape(n_scans, n_beams), laser, rng)
    valid = (ranges > laser.range_min) & (ranges <= laser.range_max)
    labels[mixed | wild | ~valid] = 0
    # the cloud frame: the laser centre at rest, axes of the robot
    to_cloud = lambda p: (p - sensor) @ world_rot  # noqa: E731
    points = to_cloud(hit_world).reshape(n_scans, n_beams, 3).astype(np.float32)
    points[~valid] = np.nan
    edges = scene.cliff_edges.reshape(-1, 2)
    edges_c = ((edges - sensor[:2]) @ world_rot[:2, :2]).reshape(-1, 2, 2)
    normals_c = scene.cliff_normals @ world_rot[:2, :2]
    cell_labels, cell_origin, cell_res = cell_truth(scene, sensor, world_rot, max_slope_deg)

    sweep = Sweep(
        ranges.astype(np.float32),
        laser.angle_min,
        laser.angle_increment,
        mount,
        np.radians(commanded),
        pwm,
        laser.range_min,
        laser.range_max,
        np.arange(n_scans) * 0.1,
        source=f"simulated {scene.name}" + (f" ({clipped})" if clipped else ""),
        # a tilted robot's IMU: gravity in the robot's frame
        gravity=world_rot.T @ np.array([0.0, 0.0, -1.0]) if any(scene.robot_tilt) else None,
        poses=_sweep_poses(robot_pose, odometry),
    )
    truth = Truth(
        labels=labels.astype(np.uint8),
        points=points,
        surface=box.reshape(n_scans, n_beams),
        true_joints=np.radians(real),
        cell_labels=cell_labels,
        cell_origin=cell_origin,
        cell_resolution=cell_res,
        cliff_edges=edges_c,
        cliff_normals=normals_c,
        surface_names=[b.name for b in scene.boxes],
        surface_roles=[b.role for b in scene.boxes],
        scene=scene.name,
        seed=seed,
        sensor_height=sensor_height,
        max_slope_deg=max_slope_deg,
    )
    return sweep, truth


def _sweep_poses(robot_pose, odometry):
    from ..trajectory import planar_poses

    if odometry is not None:
        return planar_poses(odometry)
    if np.asarray(robot_pose).ndim == 2:
        return planar_poses(robot_pose)
    return None


def drive_along(start, speed: float, seconds, yaw_rate: float = 0.0) -> np.ndarray:
    """``[N, 3]`` (x, y, yaw) of a robot that leaves ``start`` (x, y, yaw) at ``speed`` m/s
    turning at ``yaw_rate`` rad/s, at the ``seconds`` [N] since it left."""
    t = np.asarray(seconds, float)
    x0, y0, yaw0 = start
    yaw = yaw0 + yaw_rate * t
    if abs(yaw_rate) < 1e-12:
        return np.column_stack([x0 + speed * t * np.cos(yaw0), y0 + speed * t * np.sin(yaw0), yaw])
    r = speed / yaw_rate
    x = x0 + r * (np.sin(yaw) - np.sin(yaw0))
    y = y0 - r * (np.cos(yaw) - np.cos(yaw0))
    return np.column_stack([x, y, yaw])


def wheel_odometry(
    true_poses, rng, *, distance_error: float = 0.01, yaw_deg_per_m: float = 0.5
) -> np.ndarray:
    """What wheel odometry makes of a drive ``[N, 3]`` (x, y, yaw): each step's distance off
    by ``distance_error`` of it (one scale error for the drive, drawn once, as a worn wheel
    gives) and a heading drift of ``yaw_deg_per_m`` degrees per metre driven (its sign drawn
    once); integrated from the first pose, so that the error grows with the distance."""
    p = np.asarray(true_poses, float)
    step = np.diff(p[:, :2], axis=0)
    dist = np.hypot(step[:, 0], step[:, 1])
    scale = 1.0 + distance_error * rng.choice([-1.0, 1.0])
    drift = np.radians(yaw_deg_per_m) * rng.choice([-1.0, 1.0])
    dyaw = np.diff(p[:, 2]) + drift * dist
    out = np.empty_like(p)
    out[0] = p[0]
    heading = np.arctan2(step[:, 1], step[:, 0]) - p[:-1, 2]  # the step's angle to the heading
    for k in range(len(step)):
        yaw = out[k, 2]
        out[k + 1, 0] = out[k, 0] + scale * dist[k] * np.cos(yaw + heading[k])
        out[k + 1, 1] = out[k, 1] + scale * dist[k] * np.sin(yaw + heading[k])
        out[k + 1, 2] = yaw + dyaw[k]
    return out


@dataclass
class _Rays:
    t: np.ndarray  # [S * B] distance to the first surface, inf where none
    box: np.ndarray
    normal: np.ndarray
    origins: np.ndarray  # [S * B, 3] world frame
    dirs: np.ndarray
    sensor: np.ndarray  # the laser centre at rest, world frame
    world_rot: np.ndarray  # the robot's yaw


def _cast_rays(scene, mount, real_deg, sensor_height, laser, robot_pose) -> _Rays:
    """The beams of the real mechanism at joint angles ``real_deg`` [S, J], cast into the
    scene (world frame)."""
    rot, trans = chain_transforms(mount, np.radians(real_deg))
    poses = np.asarray(robot_pose, float)
    if poses.ndim == 1:  # one pose for the whole sweep: the robot stands
        poses = np.broadcast_to(poses, (rot.shape[0], 3))
    # each scan from where the robot is when it takes it (a driving robot)
    rots = np.stack([scene.robot_rotation(yaw) for yaw in poses[:, 2]])
    sensors = np.column_stack([poses[:, :2], np.zeros(len(poses))])
    sensors = sensors + rots[:, :, 2] * sensor_height
    rot_w = rots @ rot
    origins_s = np.einsum("sij,sj->si", rots, trans) + sensors
    mid = len(poses) // 2  # the sweep's own frame: the laser at rest at the middle scan
    world_rot, sensor = rots[mid], sensors[mid]
    dirs = beam_directions(rot_w, laser.beam_angles).reshape(-1, 3)
    origins = np.repeat(origins_s, laser.n_beams, axis=0)
    t, box, normal = cast(
        origins, dirs, scene.boxes, _scan_plane_candidates(origins_s, rot_w, laser)
    )
    return _Rays(t, box, normal, origins, dirs, sensor, world_rot)


def laser_readings(
    scene: Scene,
    real_deg,
    *,
    mount: Mount,
    sensor_height: float,
    rng: np.random.Generator,
    laser: LaserModel = HOKUYO_URG04LX,
    robot_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """What the laser reads ``[S, B]`` (m, error codes under 0.02) with its joints at the
    real angles ``real_deg`` [S, J] (deg): the readings of :func:`simulate_sweep`, for the
    simulated devices, which scan one pose at a time."""
    real = np.atleast_2d(np.asarray(real_deg, float))
    rays = _cast_rays(scene, mount, real, sensor_height, laser, robot_pose)
    t = rays.t.reshape(real.shape[0], laser.n_beams)
    ranges, _ = _hokuyo_readings(t, laser, rng)
    _apply_mixed_pixels(ranges, t, laser, rng)
    return ranges


def _hokuyo_readings(t: np.ndarray, laser: LaserModel, rng) -> tuple[np.ndarray, np.ndarray]:
    """True distances -> what the URG-04LX reports: noise that grows with range, millimetre
    steps, error codes (0-19 mm) where no echo returns or out of range, rare outliers.
    Returns the readings and the mask of outliers."""
    d = t.copy()
    sigma = np.where(d <= 1.0, laser.noise_near, laser.noise_rel * np.where(np.isfinite(d), d, 0))
    noisy = d + rng.normal(size=d.shape) * sigma
    no_echo = ~np.isfinite(d) | (noisy > laser.range_max) | (noisy < laser.range_min)
    out = np.round(np.where(no_echo, 0.0, noisy) * 1000.0) / 1000.0
    codes = rng.integers(0, 20, size=d.shape) / 1000.0
    out = np.where(no_echo, codes, out)
    wild = (rng.random(d.shape) < laser.outlier_rate) & ~no_echo
    out[wild] = np.round(rng.uniform(laser.range_min + 0.01, out[wild]) * 1000) / 1000
    return out, wild


def _apply_mixed_pixels(ranges, t, laser: LaserModel, rng) -> np.ndarray:
    """At a range jump between neighbouring beams, some readings fall between the two
    surfaces (mixed pixels). Returns the mask of readings so changed (and the outliers)."""
    finite = np.isfinite(t)
    jump = np.zeros_like(finite)
    tf = np.where(finite, t, 0.0)
    big = finite[:, :-1] & finite[:, 1:] & (np.abs(tf[:, :-1] - tf[:, 1:]) > laser.mixed_pixel_jump)
    jump[:, 1:] |= big
    mix = jump & (rng.random(t.shape) < laser.mixed_pixel_rate)
    s_idx, b_idx = np.nonzero(mix)
    w = rng.uniform(0.2, 0.8, size=s_idx.size)
    ranges[s_idx, b_idx] = (
        np.round((w * t[s_idx, b_idx] + (1 - w) * t[s_idx, b_idx - 1]) * 1000) / 1000
    )
    return mix


def _floor_scans(
    angles_deg: np.ndarray, axis: str, axis_height: float, radius: float, laser: LaserModel, rng
) -> np.ndarray:
    """URG-04LX scans of a flat floor ``axis_height`` below the servo axis, the laser
    ``radius`` above it, the servo at each of ``angles_deg``."""
    phi = laser.beam_angles
    mount = Mount((Joint(axis, "y" if axis == "tilt" else "x", (0.0, 0.0, -radius)),))
    rot, trans = chain_transforms(mount, np.radians(angles_deg)[:, None])
    dirs = beam_directions(rot, phi)
    floor_z = -(axis_height + radius)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (floor_z - trans[:, None, 2]) / dirs[..., 2]
    t = np.where(t > 0, t, np.inf)
    ranges, _ = _hokuyo_readings(t, laser, rng)
    return ranges


def _log_arrays(pwm, ranges, laser: LaserModel, axis: str, axis_height: float, radius: float):
    """The keys every calibration log has (the docs, "File formats": the calibration log)."""
    return {
        "pwm": np.asarray(pwm, np.int64),
        "ranges": np.asarray(ranges, np.float32),
        "angle_min": np.float64(laser.angle_min),
        "angle_increment": np.float64(laser.angle_increment),
        "axis": np.array(axis),
        "axis_height": np.float64(axis_height),
        "radius": np.float64(radius),
    }


def simulate_calibration(
    axis: str = "tilt",
    *,
    protocol: str = "default",
    n_pwm: int = 60,
    repeats: int = 3,
    slow_ticks: int = 120,
    step: int = 15,
    both: bool = True,
    axis_height: float = 0.41,
    radius: float = 0.04,
    laser: LaserModel = HOKUYO_URG04LX,
    servo: ServoModel | None = None,
    spoil_share: float = 0.0,
    seed: int = 0,
) -> dict:
    """A calibration log (the docs' calibration log format): the servo is stepped through the
    PWM commands of ``protocol`` (see :func:`calibration_commands`) over a flat floor with
    ``repeats`` scans at each. ``spoil_share`` of the commands see an object 0.3-0.6 m away
    (a foot, a cable) over a dozen beams near the centre beam. The truth goes into the log as
    ``true_ticks_per_degree``, ``true_offset_ticks``, ``true_deadband_ticks`` and
    ``true_angles_deg``."""
    if axis not in ("tilt", "roll"):
        raise ValueError("axis must be 'tilt' or 'roll'")
    rng = np.random.default_rng(seed)
    servo = servo or (TILT_SERVO if axis == "tilt" else ROLL_SERVO)
    pwm = calibration_commands(
        servo, protocol, n_pwm=n_pwm, slow_ticks=slow_ticks, step=step, both=both
    )
    real = servo.run(np.repeat(pwm, repeats), rng)  # per scan, jitter included
    ranges = _floor_scans(real, axis, axis_height, radius, laser, rng)
    phi = laser.beam_angles
    n_spoiled = int(round(spoil_share * pwm.size))
    spoiled = (
        rng.choice(pwm.size, size=n_spoiled, replace=False) if n_spoiled else np.array([], int)
    )
    centre = int(np.argmin(np.abs(phi - (0.0 if axis == "tilt" else -np.pi / 2))))
    for k in spoiled:  # an object 0.3-0.6 m away over a dozen beams near the centre
        rows = slice(k * repeats, (k + 1) * repeats)
        cols = slice(centre - int(rng.integers(3, 8)), centre + int(rng.integers(3, 8)))
        ranges[rows, cols] = rng.uniform(0.3, 0.6)
    return {
        **_log_arrays(pwm, ranges.reshape(pwm.size, repeats, -1), laser, axis, axis_height, radius),
        "true_ticks_per_degree": np.float64(servo.ticks_per_degree),
        "true_offset_ticks": np.float64(servo.offset_ticks),
        "true_deadband_ticks": np.float64(servo.deadband_ticks),
        "true_angles_deg": real.reshape(pwm.size, repeats),
        "spoiled": np.isin(np.arange(pwm.size), spoiled),
    }


def simulate_repeatability(
    axis: str = "tilt",
    *,
    target_deg: float = 45.0,
    scans: int = 200,
    scans_per_command: int = 1,
    axis_height: float = 0.41,
    radius: float = 0.04,
    laser: LaserModel = HOKUYO_URG04LX,
    servo: ServoModel | None = None,
    seed: int = 0,
) -> dict:
    """A repeatability log as in thesis 4.2.3: ``scans`` scans of the ``axis`` servo at
    ``target_deg`` for each of three series: standing still, approached from 35 deg, and
    approached from a random angle in 40-50 deg. ``series [K]`` names each command's series.
    ``scans_per_command`` scans are taken at each (the servo standing, jittering): eq. 3.6
    then averages over them as over its beams."""
    if axis not in ("tilt", "roll"):
        raise ValueError("axis must be 'tilt' or 'roll'")
    rng = np.random.default_rng(seed)
    servo = servo or (TILT_SERVO if axis == "tilt" else ROLL_SERVO)
    target = int(servo.ticks(target_deg))
    still = servo.run(np.full(scans, target), rng, start_ticks=target)
    fixed_cmds = np.tile([int(servo.ticks(target_deg - 10.0)), target], scans)
    fixed = servo.run(fixed_cmds, rng)[1::2]
    rand_from = servo.ticks(rng.uniform(target_deg - 5.0, target_deg + 5.0, scans))
    rand_cmds = np.column_stack([rand_from, np.full(scans, target)]).reshape(-1)
    random_ = servo.run(rand_cmds, rng)[1::2]
    real = np.concatenate([still, fixed, random_])
    m = int(scans_per_command)
    per_scan = np.repeat(real, m)
    if m > 1:  # each further scan of a command: the standing servo's own jitter again
        extra = rng.normal(0.0, servo.jitter_std_deg, per_scan.size)
        per_scan = per_scan + np.where(np.arange(per_scan.size) % m == 0, 0.0, extra)
    ranges = _floor_scans(per_scan, axis, axis_height, radius, laser, rng).reshape(real.size, m, -1)
    names = [
        SERIES[0],
        SERIES[1].format(low=target_deg - 10),
        SERIES[2].format(target=target_deg),
    ]
    return {
        **_log_arrays(np.full(real.size, target), ranges, laser, axis, axis_height, radius),
        "series": np.repeat(np.array(names), scans),
        "true_angles_deg": real,
    }


def drive_poses(n: int = 6, step: float = 1.0) -> np.ndarray:
    """Robot poses ``[n, 3]`` (x, y, yaw) along the course's lane, turning a little."""
    k = np.arange(n)
    return np.column_stack([k * step, 0.1 * np.sin(k), 0.08 * np.cos(1.3 * k)])


def simulate_drive(scene: Scene, poses: np.ndarray, *, seed: int = 0, **kw) -> list:
    """One sweep (and its truth) at each pose: a drive through ``scene``."""
    return [
        simulate_sweep(scene, robot_pose=tuple(p), seed=seed + i, **kw) for i, p in enumerate(poses)
    ]

"""The sweep: a depth image of 2-D scans with the mount's joint angles per scan; its file,
and its assembly into one 3-D cloud (thesis 3.2).

File format (the docs' "File formats"): an ``.npz`` with ``ranges [S, B]`` float32 (metres),
``angle_min``/``angle_increment`` (radians), optional ``range_min``/``range_max``, ``joints
[S, J]`` float64 (radians, chain order) or ``pwm [S, J]`` int (raw servo commands, used with a
calibration), ``mount`` (JSON), optional ``stamps [S]`` (seconds), ``gravity [3]`` and
``poses [S, 7]`` or ``[S, B, 7]`` (the robot's base in the odometry frame at each scan or
beam: x y z qx qy qz qw; a sweep with poses assembles into the odometry frame).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .geometry import Mount, assemble_points, beams_beyond_a_turn, chain_transforms
from .io._atomic import write_npz_atomic
from .io.npz import read_npz
from .types import Cloud

# Hokuyo error codes are 0-20 mm (thesis 3.4.3); no reading at or below this is real.
ERROR_CODE_MAX = 0.02


@dataclass(frozen=True, eq=False)
class Sweep:
    """One 3-D sweep of an actuated 2-D laser.

    ``ranges`` is the ``[S, B]`` depth image in metres (rows = scans in acquisition order,
    columns = beams); beam ``b`` looks along ``phi = angle_min + b * angle_increment``.
    ``joints`` is ``[S, J]`` joint angles in radians (chain order of ``mount``), or ``[S, B,
    J]`` with one angle per beam (a scanner that turns while the servo moves), or None when
    the sweep carries raw ``pwm`` commands that a calibration turns into angles.
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    mount: Mount
    joints: np.ndarray | None = None
    pwm: np.ndarray | None = None
    range_min: float = ERROR_CODE_MAX
    range_max: float = float("inf")
    stamps: np.ndarray | None = None
    source: str = field(default="sweep", compare=False)
    gravity: np.ndarray | None = None
    poses: np.ndarray | None = None  # [S, 7] or [S, B, 7]: the base in odom at each scan

    @property
    def shape(self) -> tuple[int, int]:
        return self.ranges.shape

    @property
    def n_readings(self) -> int:
        return int(self.ranges.size)

    @property
    def beam_angles(self) -> np.ndarray:
        """``[B]`` beam angles phi in radians."""
        return self.angle_min + self.angle_increment * np.arange(self.ranges.shape[1])

    def valid_mask(self, ranges: np.ndarray | None = None) -> np.ndarray:
        """``[S, B]`` True where a reading is a real echo: finite, above the error codes
        (<= 0.02 m) and inside ``[range_min, range_max]``."""
        r = self.ranges if ranges is None else ranges
        with np.errstate(invalid="ignore"):
            return (
                np.isfinite(r)
                & (r > ERROR_CODE_MAX)
                & (r >= self.range_min)
                & (r <= self.range_max)
            )

    def with_joints(self, joints: np.ndarray) -> Sweep:
        """A copy with joint angles filled in (e.g. from a PWM calibration)."""
        from dataclasses import replace

        return replace(self, joints=np.asarray(joints, dtype=np.float64))

    def __repr__(self) -> str:
        s, b = self.shape
        kind = "joints" if self.joints is not None else "pwm"
        return f"Sweep({s} scans x {b} beams, {self.mount.name} mount, {kind})"


def scan_transforms(sweep: Sweep) -> tuple[np.ndarray, np.ndarray]:
    """The laser's pose through the mount's joint chain (eqs. 3.2-3.4): rotation
    ``[S, 3, 3]`` and translation ``[S, 3]`` per scan, or ``[S, B, 3, 3]`` and ``[S, B, 3]``
    per beam where the sweep has one joint angle per beam."""
    if sweep.joints is None:
        raise InputError(sweep.source, "sweep has pwm but no joint angles: give a --calibration")
    joints = sweep.joints
    if joints.ndim == 3:
        s, b, j = joints.shape
        rot, trans = chain_transforms(sweep.mount, joints.reshape(s * b, j))
        return rot.reshape(s, b, 3, 3), trans.reshape(s, b, 3)
    return chain_transforms(sweep.mount, joints)


def leveling_rotation(gravity) -> np.ndarray:
    """The rotation ``[3, 3]`` that turns the direction ``gravity`` (cloud frame) into
    ``(0, 0, -1)``: applied to a sweep, its z axis points up against gravity (the thesis'
    levelling, Lageausgleich), so that slopes are judged against gravity."""
    g = np.asarray(gravity, np.float64)
    g = g / np.abs(g).max()  # first to about 1: the norm of (1e200, 0, -1e200) overflows
    g = g / np.linalg.norm(g)
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(g, down)
    s, c = np.linalg.norm(axis), float(np.dot(g, down))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * kx @ kx  # Rodrigues


def leveled_transforms(sweep: Sweep, transforms=None):
    """The scans' chain transforms (see :func:`scan_transforms`), turned by the sweep's
    :func:`leveling_rotation` where it records gravity."""
    rot, trans = scan_transforms(sweep) if transforms is None else transforms
    if sweep.gravity is None:
        return rot, trans
    r = leveling_rotation(sweep.gravity)
    return r @ rot, trans @ r.T


def base_height(sweep: Sweep) -> float:
    """The laser's centre at rest above the robot's base (the mount's sensor height; 0 where
    the mount does not say, the poses then being the laser's own)."""
    h = sweep.mount.sensor_height
    return 0.0 if h is None else float(h)


def placed_transforms(sweep: Sweep, transforms=None):
    """The scans' transforms into the frame the sweep is classified in: the laser's centre
    at rest, levelled where the sweep records gravity (:func:`leveled_transforms`); and
    where it records ``poses``, each scan (or beam) at its own pose in the odometry frame:
    ``p_odom = R_pose (p + (0, 0, h)) + t_pose``, ``h`` the laser above the base."""
    from .trajectory import rotation_matrices

    rot, trans = leveled_transforms(sweep, transforms)
    if sweep.poses is None:
        return rot, trans
    poses = sweep.poses
    r_pose, t_pose = rotation_matrices(poses[..., 3:]), poses[..., :3]
    if poses.ndim == 3 and rot.ndim == 3:  # a pose a beam, the chain a scan
        b = poses.shape[1]
        rot = np.broadcast_to(rot[:, None], (rot.shape[0], b, 3, 3))
        trans = np.broadcast_to(trans[:, None], (trans.shape[0], b, 3))
    elif poses.ndim == 2 and rot.ndim == 4:  # a pose a scan, the chain a beam
        r_pose, t_pose = r_pose[:, None], t_pose[:, None]
    lifted = trans + np.array([0.0, 0.0, base_height(sweep)])
    rot_out = np.einsum("...ij,...jk->...ik", r_pose, rot)
    trans_out = np.einsum("...ij,...j->...i", r_pose, lifted) + t_pose
    return np.ascontiguousarray(rot_out), np.ascontiguousarray(trans_out)


def sweep_sensor(sweep: Sweep) -> np.ndarray | None:
    """Where the laser's centre stood at the sweep's middle scan, in the odometry frame
    (None for a sweep without poses: the origin of its own frame)."""
    if sweep.poses is None:
        return None
    from .trajectory import rotation_matrices

    mid = sweep.poses[sweep.poses.shape[0] // 2]
    if mid.ndim == 2:
        mid = mid[mid.shape[0] // 2]
    return rotation_matrices(mid[3:]) @ np.array([0.0, 0.0, base_height(sweep)]) + mid[:3]


def sweep_path(sweep: Sweep) -> np.ndarray | None:
    """Where the laser's centre stood at each scan ``[S, 3]`` (the pose of its middle beam),
    in the odometry frame; None for a sweep without poses."""
    if sweep.poses is None:
        return None
    from .trajectory import rotation_matrices

    poses = np.asarray(sweep.poses, np.float64)
    if poses.ndim == 3:
        poses = poses[:, poses.shape[1] // 2]
    up = np.array([0.0, 0.0, base_height(sweep)])
    return rotation_matrices(poses[:, 3:]) @ up + poses[:, :3]


def assemble(sweep: Sweep, ranges: np.ndarray | None = None, transforms=None) -> Cloud:
    """Turn a sweep into one 3-D cloud (thesis 3.2).

    Every valid reading goes through eq. 3.1 and the mount's joint chain (eqs. 3.2-3.4).

    Parameters
    ----------
    sweep : the sweep, with joint angles.
    ranges : optional ``[S, B]`` replacing the sweep's own (e.g. median-filtered) ranges.
    transforms : optional ``(rot, trans)`` of :func:`leveled_transforms`, where already known.

    Returns
    -------
    Cloud
        In the frame of the laser centre at rest (x forward, y left, z up), levelled where
        the sweep records gravity (z then points up against it); in the odometry frame,
        each reading at its own pose, where the sweep records ``poses``. Its ``index`` maps
        each point to its reading ``(s, b)`` as ``s * B + b``.
    """
    r = sweep.ranges if ranges is None else ranges
    rot, trans = placed_transforms(sweep) if transforms is None else transforms
    # valid (as valid_mask): d > 0.02 m (error codes), d >= range_min, d <= range_max
    lo = max(ERROR_CODE_MAX, float(np.nextafter(sweep.range_min, -np.inf)))
    points, index = assemble_points(r, sweep.beam_angles, rot, trans, limits=(lo, sweep.range_max))
    return Cloud(points, index, sweep.n_readings, image_shape=sweep.shape, source=sweep.source)


# ----------------------------------------------------------------------------- file I/O


def scalar_value(data, key: str, source) -> float:
    """``data[key]`` as one float, or :class:`InputError` naming ``source``."""
    arr = np.asarray(data[key])
    if arr.shape != () and arr.size != 1:
        raise InputError(source, f"'{key}' must be a scalar, got shape {arr.shape}")
    if arr.dtype.kind not in "biuf":
        raise InputError(source, f"'{key}' must be a number, got dtype {arr.dtype}")
    return float(arr.reshape(()))


def read_sweep(path: str | os.PathLike) -> Sweep:
    """Read and validate a sweep ``.npz`` (the docs, "File formats").

    Raises :class:`InputError` with a one-line message naming the file and the problem for a
    missing key, a wrong dtype or shape, mismatched scan counts, an invalid mount, non-finite
    joint angles or angle increment, an empty sweep, or a file that is not a (complete) zip.
    """
    path = Path(path)
    # only the arrays a sweep has: a member of another name is never decompressed
    return sweep_from_arrays(read_npz(path, keys=SWEEP_KEYS), source=str(path))


def sweep_from_arrays(data: dict, source: str = "sweep") -> Sweep:
    """Validate a dict of arrays as a sweep (the body of :func:`read_sweep`)."""
    for key in ("ranges", "angle_min", "angle_increment", "mount"):
        if key not in data:
            raise InputError(source, f"missing key '{key}'")
    if "joints" not in data and "pwm" not in data:
        raise InputError(source, "missing key 'joints' (or 'pwm')")
    ranges = np.asarray(data["ranges"])
    if ranges.ndim != 2:
        raise InputError(source, f"'ranges' must be 2-D [scans, beams], got shape {ranges.shape}")
    if not np.issubdtype(ranges.dtype, np.floating):
        raise InputError(source, f"'ranges' must be float32, got dtype {ranges.dtype}")
    if ranges.size == 0:
        raise InputError(source, f"empty sweep (ranges shape {ranges.shape})")
    ranges = ranges.astype(np.float32, copy=False)
    n_scans = ranges.shape[0]

    angle_min = scalar_value(data, "angle_min", source)
    angle_increment = scalar_value(data, "angle_increment", source)
    if not np.isfinite(angle_min):
        raise InputError(source, "'angle_min' is not finite")
    if not np.isfinite(angle_increment) or angle_increment == 0:
        raise InputError(
            source, f"'angle_increment' must be finite and non-zero, got {angle_increment}"
        )
    turns = beams_beyond_a_turn(angle_min, angle_increment, ranges.shape[1])
    if turns:
        raise InputError(source, turns)
    range_min = scalar_value(data, "range_min", source) if "range_min" in data else ERROR_CODE_MAX
    range_max = scalar_value(data, "range_max", source) if "range_max" in data else float("inf")
    if np.isnan(range_min) or np.isnan(range_max) or range_min > range_max:
        raise InputError(source, f"bad range limits [{range_min}, {range_max}]")

    mount_raw = np.asarray(data["mount"])
    if mount_raw.dtype.kind not in "US" or mount_raw.size != 1:
        raise InputError(source, "'mount' must be a JSON string")
    mount_text = mount_raw.reshape(()).item()
    if isinstance(mount_text, bytes):
        mount_text = mount_text.decode("utf-8", "replace")
    mount = Mount.from_json(mount_text, source)

    joints = pwm = None
    for key in ("joints", "pwm"):
        if key not in data:
            continue
        arr = np.asarray(data[key])
        if arr.ndim == 1 and mount.n_joints == 1:
            arr = arr[:, None]
        per_beam = key == "joints" and arr.ndim == 3
        if arr.ndim != 2 and not per_beam:
            raise InputError(
                source,
                f"'{key}' must be 2-D [scans, joints]"
                + (" or 3-D [scans, beams, joints]" if key == "joints" else "")
                + f", got shape {arr.shape}",
            )
        if arr.shape[0] != n_scans:
            raise InputError(source, f"'ranges' has {n_scans} scans but '{key}' has {arr.shape[0]}")
        if per_beam and arr.shape[1] != ranges.shape[1]:
            raise InputError(
                source, f"'ranges' has {ranges.shape[1]} beams but 'joints' has {arr.shape[1]}"
            )
        if arr.shape[-1] != mount.n_joints:
            raise InputError(
                source,
                f"mount names {mount.n_joints} joints but '{key}' has {arr.shape[-1]} columns",
            )
        if key == "joints":
            if not np.issubdtype(arr.dtype, np.floating):
                raise InputError(source, f"'joints' must be float64 radians, got dtype {arr.dtype}")
            bad = ~np.isfinite(arr)
            if bad.any():
                where = np.argwhere(bad)[0]
                s, j = int(where[0]), int(where[-1])
                raise InputError(
                    source,
                    f"joint angle not finite (scan {s}, joint {j}: {arr[tuple(where)]}); "
                    f"{int(bad.sum())} such values",
                )
            joints = arr.astype(np.float64, copy=False)
        else:
            if not np.issubdtype(arr.dtype, np.integer):
                raise InputError(source, f"'pwm' must be integer ticks, got dtype {arr.dtype}")
            pwm = arr.astype(np.int64, copy=False)

    stamps = None
    if "stamps" in data:
        stamps = np.asarray(data["stamps"])
        if not (np.issubdtype(stamps.dtype, np.number) and stamps.dtype.kind != "c"):
            raise InputError(
                source, f"'stamps' must be numbers (seconds), got dtype {stamps.dtype}"
            )
        stamps = stamps.astype(np.float64)
        if stamps.shape != (n_scans,):
            raise InputError(source, f"'stamps' must have shape ({n_scans},), got {stamps.shape}")
    gravity = None
    if "gravity" in data:
        gravity = np.asarray(data["gravity"])
        if (
            gravity.shape != (3,)
            or gravity.dtype.kind not in "iuf"
            or not np.isfinite(gravity).all()
        ):
            raise InputError(
                source, f"'gravity' must be 3 finite numbers, got {gravity.dtype} {gravity.shape}"
            )
        gravity = gravity.astype(np.float64)
        if np.abs(gravity).max() < 1e-6:
            raise InputError(source, "'gravity' is the zero vector")
        gravity = gravity / np.abs(gravity).max()  # the norm of 1e200s would overflow
        gravity = gravity / np.linalg.norm(gravity)
    poses = None
    if "poses" in data:
        from .trajectory import check_poses

        poses = check_poses(data["poses"], source, n_scans, ranges.shape[1])
    return Sweep(
        ranges,
        angle_min,
        angle_increment,
        mount,
        joints,
        pwm,
        range_min,
        range_max,
        stamps,
        source,
        gravity,
        poses,
    )


SWEEP_KEYS = (
    "ranges", "angle_min", "angle_increment", "range_min", "range_max", "mount", "joints",
    "pwm", "stamps", "gravity", "poses",
)  # fmt: skip


def readings_digest(ranges) -> str:
    """A sweep's readings in 16 hex digits (SHA-256 of its shape and its float32 ranges as
    a sweep file holds them): the truth and the classification each record it, so that
    ``evaluate`` refuses a prediction made from another sweep than the truth's."""
    import hashlib

    r = np.ascontiguousarray(ranges, dtype=np.float32)
    digest = hashlib.sha256(repr(r.shape).encode())
    digest.update(r.tobytes())
    return digest.hexdigest()[:16]


def write_sweep(path: str | os.PathLike, sweep: Sweep) -> Path:
    """Write a sweep ``.npz`` atomically (temporary file, then rename)."""
    path = Path(path)
    arrays = {
        "ranges": np.asarray(sweep.ranges, dtype=np.float32),
        "angle_min": np.float64(sweep.angle_min),
        "angle_increment": np.float64(sweep.angle_increment),
        "range_min": np.float64(sweep.range_min),
        "range_max": np.float64(sweep.range_max),
        "mount": np.array(sweep.mount.to_json()),
    }
    if sweep.joints is not None:
        arrays["joints"] = np.asarray(sweep.joints, dtype=np.float64)
    if sweep.pwm is not None:
        arrays["pwm"] = np.asarray(sweep.pwm, dtype=np.int64)
    if sweep.stamps is not None:
        arrays["stamps"] = np.asarray(sweep.stamps, dtype=np.float64)
    if sweep.gravity is not None:
        arrays["gravity"] = np.asarray(sweep.gravity, dtype=np.float64)
    if sweep.poses is not None:
        arrays["poses"] = np.asarray(sweep.poses, dtype=np.float64)
    write_npz_atomic(path, arrays)
    return path

"""Where the robot was when: a trajectory of timed poses (odometry, tf, a simulated drive)
that answers "the pose at time t" by interpolation, linear for the position and slerp for
the rotation, and says which times it cannot answer.

A pose is ``(x, y, z, qx, qy, qz, qw)``: the robot's base in the odometry frame (REP 105's
``odom <- base_link``), the sweep format's ``poses`` row.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

# a quaternion whose norm is off 1 by more than this is refused (float32 rounding is 1e-7)
UNIT_TOLERANCE = 1e-3


def planar_poses(xy_yaw) -> np.ndarray:
    """``[N, 3]`` (x, y, yaw) -> ``[N, 7]`` poses on the floor (z 0, turned about z)."""
    p = np.atleast_2d(np.asarray(xy_yaw, np.float64))
    half = p[:, 2] / 2
    zeros = np.zeros(len(p))
    return np.column_stack([p[:, 0], p[:, 1], zeros, zeros, zeros, np.sin(half), np.cos(half)])


def yaw_of(poses) -> np.ndarray:
    """The heading (rad) of ``[..., 7]`` poses."""
    q = np.asarray(poses, np.float64)[..., 3:]
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def rotation_matrices(quaternions) -> np.ndarray:
    """``[..., 4]`` unit quaternions (x, y, z, w) -> ``[..., 3, 3]`` rotations."""
    q = np.asarray(quaternions, np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def check_poses(poses, source, n_scans: int, n_beams: int) -> np.ndarray:
    """A sweep's ``poses``: ``[S, 7]`` or ``[S, B, 7]``, finite, each quaternion of norm 1
    (within :data:`UNIT_TOLERANCE`); float64. One line naming the problem otherwise."""
    arr = np.asarray(poses)
    if arr.dtype.kind not in "iuf":
        raise InputError(source, f"'poses' must be numbers, got dtype {arr.dtype}")
    if arr.shape not in ((n_scans, 7), (n_scans, n_beams, 7)):
        raise InputError(
            source,
            f"'poses' must be [{n_scans}, 7] (x y z qx qy qz qw a scan) or "
            f"[{n_scans}, {n_beams}, 7] (a beam), got shape {arr.shape}",
        )
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr).all(axis=-1)
    if bad.any():
        raise InputError(source, f"a pose is not finite (scan {int(np.argwhere(bad)[0][0])})")
    from .types import MAX_COORDINATE

    far = np.abs(arr[..., :3]).max(axis=-1) > MAX_COORDINATE
    if far.any():
        raise InputError(
            source,
            f"the pose of scan {int(np.argwhere(far)[0][0])} lies beyond "
            f"{MAX_COORDINATE:g} m (half the Earth's circumference)",
        )
    norm = np.linalg.norm(arr[..., 3:], axis=-1)
    off = np.abs(norm - 1.0) > UNIT_TOLERANCE
    if off.any():
        k = tuple(np.argwhere(off)[0])
        raise InputError(
            source,
            f"the quaternion of scan {k[0]} has norm {norm[k]:.6g}, not 1 (x y z qx qy qz qw)",
        )
    arr[..., 3:] /= norm[..., None]
    return arr


class Trajectory:
    """Timed poses ``stamps [K]`` (s, increasing) and ``poses [K, 7]``: :meth:`at` any times
    within ``[stamps[0], stamps[-1]]`` (a time up to ``slack`` seconds outside takes the
    nearest end, as a message a few ms before the first odometry does)."""

    def __init__(self, stamps, poses, *, source="odometry", slack: float = 0.0):
        t = np.asarray(stamps, np.float64).reshape(-1)
        p = np.asarray(poses, np.float64).reshape(-1, 7)
        if len(t) != len(p) or len(t) == 0:
            raise InputError(source, f"{len(t)} stamps for {len(p)} poses")
        order = np.argsort(t, kind="stable")
        self.stamps, self.poses, self.source, self.slack = t[order], p[order], source, slack

    def covers(self, times) -> np.ndarray:
        t = np.asarray(times, np.float64)
        return (t >= self.stamps[0] - self.slack) & (t <= self.stamps[-1] + self.slack)

    def at(self, times) -> np.ndarray:
        """The poses ``[..., 7]`` at ``times`` (any shape); :class:`InputError` saying which
        times lie outside what the trajectory holds."""
        t = np.asarray(times, np.float64)
        outside = ~self.covers(t)
        if outside.any():
            bad = t[outside]
            raise InputError(
                self.source,
                f"{int(outside.sum())} times lie outside the poses' {self.stamps[0]:.3f}-"
                f"{self.stamps[-1]:.3f} s (the first: {bad.reshape(-1)[0]:.3f} s)",
            )
        flat = np.clip(t.reshape(-1), self.stamps[0], self.stamps[-1])
        if len(self.stamps) == 1:
            return np.broadcast_to(self.poses[0], (*t.shape, 7)).copy()
        k = np.clip(np.searchsorted(self.stamps, flat, side="right") - 1, 0, len(self.stamps) - 2)
        t0, t1 = self.stamps[k], self.stamps[k + 1]
        share = np.where(t1 > t0, (flat - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
        a, b = self.poses[k], self.poses[k + 1]
        xyz = a[:, :3] + share[:, None] * (b[:, :3] - a[:, :3])
        quat = slerp(a[:, 3:], b[:, 3:], share)
        return np.column_stack([xyz, quat]).reshape(*t.shape, 7)


def slerp(q0, q1, share) -> np.ndarray:
    """The rotation ``share`` (0..1) of the way from ``q0`` to ``q1`` (quaternions x y z w,
    ``[4]`` or row-wise ``[N, 4]``), the short way round."""
    if np.ndim(q0) == 1:
        return slerp(np.atleast_2d(q0), np.atleast_2d(q1), np.atleast_1d(share))[0]
    q0 = q0 / np.linalg.norm(q0, axis=1, keepdims=True)
    q1 = q1 / np.linalg.norm(q1, axis=1, keepdims=True)
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    near = dot > 0.9995
    sin = np.where(near, 1.0, np.sin(theta))
    w0 = np.where(near, 1 - share, np.sin((1 - share) * theta) / sin)
    w1 = np.where(near, share, np.sin(share * theta) / sin)
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)

"""Kinematics of an actuated 2-D laser scanner (thesis 3.2).

The generic matrices of thesis 3.2.1 (``R_X``, ``R_Y``, ``R_Z``, ``T``), the
laser point of eq. 3.1, and a revolute joint chain that generalises the
"Umkehr-Matrizen" of eqs. 3.2-3.4::

    p = prod_i [ T(c_i) R_axis_i(theta_i) T(-c_i) ] p_L       (outermost joint first)

With all joints at zero every factor is the identity, so ``p = p_L`` (the
thesis' requirement below eq. 3.4).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from ._kernels import assemble_kernel
from .errors import InputError

AXES = ("x", "y", "z")


def rot_x(gamma: float) -> np.ndarray:
    """4x4 rotation about the x axis (thesis 3.2.1, ``R_X``)."""
    c, s = np.cos(gamma), np.sin(gamma)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(beta: float) -> np.ndarray:
    """4x4 rotation about the y axis (thesis 3.2.1, ``R_Y``)."""
    c, s = np.cos(beta), np.sin(beta)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rot_z(alpha: float) -> np.ndarray:
    """4x4 rotation about the z axis (thesis 3.2.1, ``R_Z``)."""
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def translation(t) -> np.ndarray:
    """4x4 translation ``T(t_x, t_y, t_z)`` (thesis 3.2.1)."""
    m = np.eye(4)
    m[:3, 3] = t
    return m


def laser_point(d, phi) -> np.ndarray:
    """Homogeneous point of a reading in the laser frame, ``(d cos phi, d sin phi, 0, 1)`` (eq. 3.1)."""
    d = np.asarray(d, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    return np.stack([d * np.cos(phi), d * np.sin(phi), np.zeros_like(d), np.ones_like(d)], axis=-1)


@dataclass(frozen=True)
class Joint:
    """A revolute joint: rotation about ``axis`` through the point ``offset`` (metres,
    relative to the laser centre with all joints at zero)."""

    name: str
    axis: str
    offset: tuple[float, float, float]

    def __post_init__(self):
        if self.axis not in AXES:
            raise ValueError(f"joint {self.name!r}: axis must be x, y or z, not {self.axis!r}")


@dataclass(frozen=True)
class Mount:
    """A chain of revolute joints, outermost first, and optionally the laser centre's
    height above the floor at rest (metres)."""

    joints: tuple[Joint, ...]
    sensor_height: float | None = None
    name: str = field(default="custom", compare=False)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def to_json(self) -> str:
        return json.dumps(
            {
                "name": self.name,
                "joints": [
                    {"name": j.name, "axis": j.axis, "offset": [float(v) for v in j.offset]}
                    for j in self.joints
                ],
                "sensor_height": self.sensor_height,
            }
        )

    @classmethod
    def from_json(cls, text: str, source: object = "mount") -> "Mount":
        """Parse the sweep file's ``mount`` JSON; raise :class:`InputError` naming ``source``."""
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, TypeError) as exc:
            raise InputError(source, f"mount is not valid JSON ({exc})") from None
        if not isinstance(data, dict) or not isinstance(data.get("joints"), list):
            raise InputError(source, "mount JSON must be an object with a 'joints' list")
        joints = []
        for i, j in enumerate(data["joints"]):
            if not isinstance(j, dict):
                raise InputError(source, f"mount joint {i} is not an object")
            axis = j.get("axis")
            if axis not in AXES:
                raise InputError(source, f"mount joint {i} has axis {axis!r}; use x, y or z")
            offset = j.get("offset", [0.0, 0.0, 0.0])
            try:
                offset = tuple(float(v) for v in offset)
            except (TypeError, ValueError):
                raise InputError(source, f"mount joint {i} offset is not three numbers") from None
            if len(offset) != 3 or not all(np.isfinite(offset)):
                raise InputError(source, f"mount joint {i} offset must be three finite numbers")
            joints.append(Joint(str(j.get("name", f"joint{i}")), axis, offset))
        h = data.get("sensor_height")
        if h is not None:
            try:
                h = float(h)
            except (TypeError, ValueError):
                raise InputError(source, "mount sensor_height is not a number") from None
            if not np.isfinite(h):
                raise InputError(source, "mount sensor_height is not finite")
        return cls(tuple(joints), h, str(data.get("name", "custom")))


def roll_tilt_mount(r_x: float = 0.06, r_y: float = 0.04, sensor_height: float | None = 0.45) -> Mount:
    """The thesis' roll-tilt unit (Fig. 3.1): roll about x through ``(0,0,-r_X)``, then tilt
    about y through ``(0,0,-r_Y)``; p = S_rRoll S_rTilt p_L (eqs. 3.2, 3.3)."""
    return Mount(
        (Joint("roll", "x", (0.0, 0.0, -r_x)), Joint("tilt", "y", (0.0, 0.0, -r_y))),
        sensor_height,
        "roll-tilt",
    )


def pan_tilt_mount(r_z: float = 0.03, r_y: float = 0.04, sensor_height: float | None = 0.45) -> Mount:
    """The thesis' pan-tilt unit (Fig. 3.2): pan about z through ``(0,r_Z,0)``, then tilt about
    y through ``(0,0,-r_Y)``; p = S_rPan S_rTilt p_L (eqs. 3.4, 3.3)."""
    return Mount(
        (Joint("pan", "z", (0.0, r_z, 0.0)), Joint("tilt", "y", (0.0, 0.0, -r_y))),
        sensor_height,
        "pan-tilt",
    )


MOUNT_PRESETS = {"roll-tilt": roll_tilt_mount, "pan-tilt": pan_tilt_mount}


def _axis_rotations(axis: str, theta: np.ndarray) -> np.ndarray:
    """Batched 3x3 rotations ``[S, 3, 3]`` about one axis, right-hand rule (thesis 3.2.1)."""
    c, s = np.cos(theta), np.sin(theta)
    one, zero = np.ones_like(theta), np.zeros_like(theta)
    if axis == "x":
        rows = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif axis == "y":
        rows = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    else:
        rows = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def chain_transforms(mount: Mount, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``[S, 3, 3]`` and translation ``[S, 3]`` of the laser for each scan.

    ``joints`` is ``[S, J]`` in radians, chain order. Each joint contributes
    ``T(c) R(theta) T(-c)`` = rotation ``R`` and translation ``c - R c``; the factors are
    multiplied outermost first, so ``p = R_s p_L + t_s``.
    """
    joints = np.asarray(joints, dtype=np.float64)
    n_scans = joints.shape[0]
    rot = np.broadcast_to(np.eye(3), (n_scans, 3, 3)).copy()
    trans = np.zeros((n_scans, 3))
    for i, joint in enumerate(mount.joints):
        r_i = _axis_rotations(joint.axis, joints[:, i])
        c = np.asarray(joint.offset, dtype=np.float64)
        t_i = c - r_i @ c
        # [R|t] [R_i|t_i] = [R R_i | R t_i + t]
        trans = np.einsum("sij,sj->si", rot, t_i) + trans
        rot = rot @ r_i
    return rot, trans


def assemble_points(
    ranges: np.ndarray,
    beam_angles: np.ndarray,
    rot: np.ndarray,
    trans: np.ndarray,
    valid: np.ndarray | None = None,
    limits: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """3-D points of the valid readings of an ``[S, B]`` depth image: those where ``valid``,
    or (compiled, one pass) those with ``limits[0] < d <= limits[1]``.

    Since ``p_L`` has z = 0 (eq. 3.1), ``p = d (cos phi R[:,0] + sin phi R[:,1]) + t``:
    a per-scan pair of columns, no 4x4 product per reading. Returns ``points [N, 3]``
    (float64, metres) and ``index [N]`` (int64), the row-major reading index ``s * B + b``
    of each point.
    """
    ranges = np.asarray(ranges)
    n_scans, n_beams = ranges.shape
    if limits is not None and valid is None:
        compiled = assemble_kernel(ranges, *limits, np.asarray(beam_angles, np.float64), rot, trans)
        if compiled is not None:
            return compiled
        with np.errstate(invalid="ignore"):
            valid = (ranges > limits[0]) & (ranges <= limits[1]) & np.isfinite(ranges)
    if valid is None:
        valid = np.isfinite(ranges)
    index = np.flatnonzero(valid)
    scan = index // n_beams
    beam = index - scan * n_beams
    d = ranges.reshape(-1)[index].astype(np.float64)
    dc = d * np.cos(beam_angles)[beam]
    ds = d * np.sin(beam_angles)[beam]
    points = np.empty((index.size, 3))
    for k in range(3):
        # one coordinate at a time keeps temporaries at N floats
        col = points[:, k]
        np.multiply(rot[scan, k, 0], dc, out=col)
        col += rot[scan, k, 1] * ds
        col += trans[scan, k]
    return points, index

"""Kinematics of an actuated 2-D laser scanner (thesis 3.2).

This module owns the mount (a chain of revolute joints), the rotations about the axes of
thesis 3.2.1 (``R_X``, ``R_Y``, ``R_Z``), the beam directions of the laser point of eq. 3.1,
and the chain that generalises the "Umkehr-Matrizen" of eqs. 3.2-3.4::

    p = prod_i [ T(c_i) R_axis_i(theta_i) T(-c_i) ] p_L       (outermost joint first)

With all joints at zero every factor is the identity, so ``p = p_L`` (the
thesis' requirement below eq. 3.4).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from ._assembly_kernel import (
    assemble_beams_kernel,
    assemble_kernel,
    beam_directions_kernel,
    chain_transforms_kernel,
)
from .errors import InputError
from .hardware import ROBOT_SENSOR_HEIGHT

AXES = ("x", "y", "z")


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
    def from_json(cls, text: str, source: object = "mount") -> Mount:
        """Parse the sweep file's ``mount`` JSON; raise :class:`InputError` naming ``source``."""
        from .io.text import loads_json

        try:
            data = loads_json(text)
        except (ValueError, TypeError, RecursionError) as exc:
            raise InputError(source, f"mount is not valid JSON ({type(exc).__name__})") from None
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
            if isinstance(data.get("sensor_height"), bool) or not np.isfinite(h):
                raise InputError(
                    source, f"mount sensor_height {data.get('sensor_height')!r} is not a height"
                )
            if not 0 < h <= 100:  # the classifier's robot.sensor_height range (config.py)
                raise InputError(source, f"mount sensor_height {h:g} m: above 0 and at most 100")
        return cls(tuple(joints), h, str(data.get("name", "custom")))


def roll_tilt_mount(
    r_x: float = 0.06, r_y: float = 0.04, sensor_height: float | None = ROBOT_SENSOR_HEIGHT
) -> Mount:
    """The thesis' roll-tilt unit (Fig. 3.1): roll about x through ``(0,0,-r_X)``, then tilt
    about y through ``(0,0,-r_Y)``; p = S_rRoll S_rTilt p_L (eqs. 3.2, 3.3)."""
    return Mount(
        (Joint("roll", "x", (0.0, 0.0, -r_x)), Joint("tilt", "y", (0.0, 0.0, -r_y))),
        sensor_height,
        "roll-tilt",
    )


def pan_tilt_mount(
    r_z: float = 0.03, r_y: float = 0.04, sensor_height: float | None = ROBOT_SENSOR_HEIGHT
) -> Mount:
    """The thesis' pan-tilt unit (Fig. 3.2): pan about z through ``(0,r_Z,0)``, then tilt about
    y through ``(0,0,-r_Y)``; p = S_rPan S_rTilt p_L (eqs. 3.4, 3.3)."""
    return Mount(
        (Joint("pan", "z", (0.0, r_z, 0.0)), Joint("tilt", "y", (0.0, 0.0, -r_y))),
        sensor_height,
        "pan-tilt",
    )


def beams_beyond_a_turn(angle_min: float, increment: float, n_beams: int) -> str | None:
    """Why ``n_beams`` beams ``increment`` apart from ``angle_min`` (rad) are no scan line
    (they turn more than once, or start beyond two turns), or None: a sweep file and a
    LaserScan are held to the same rule."""
    if abs(angle_min) > 4 * np.pi or abs(increment) * (n_beams - 1) > 2 * np.pi + 1e-6:
        return f"{n_beams} beams of {increment} rad from {angle_min} rad go beyond one turn"
    return None


def axis_rotation(axis: str, theta) -> np.ndarray:
    """Rotations ``[..., 3, 3]`` about the ``x``, ``y`` or ``z`` axis by ``theta`` (radians,
    any shape), right-hand rule: the 3x3 parts of ``R_X``, ``R_Y``, ``R_Z`` (thesis 3.2.1)."""
    theta = np.asarray(theta, dtype=np.float64)
    if axis not in ("x", "y", "z"):
        raise ValueError(f"axis must be x, y or z, not {axis!r}")
    c, s = np.cos(theta), np.sin(theta)
    # written in place: stacking nested lists cost most of a bag's assembly
    out = np.zeros((*theta.shape, 3, 3))
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]  # the plane it turns
    k = 3 - i - j  # the axis itself
    out[..., k, k] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def chain_transforms(mount: Mount, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``[S, 3, 3]`` and translation ``[S, 3]`` of the laser for each scan.

    ``joints`` is ``[S, J]`` in radians, chain order. Each joint contributes
    ``T(c) R(theta) T(-c)`` = rotation ``R`` and translation ``c - R c``; the factors are
    multiplied outermost first, so ``p = R_s p_L + t_s``.
    """
    joints = np.ascontiguousarray(joints, dtype=np.float64)
    axes = np.array(["xyz".index(j.axis) for j in mount.joints], np.int64)
    offsets = np.array([j.offset for j in mount.joints], np.float64).reshape(-1, 3)
    return chain_transforms_kernel(joints, axes, offsets)


def beam_directions(rot: np.ndarray, beam_angles: np.ndarray) -> np.ndarray:
    """Unit direction ``[S, B, 3]`` of each beam in the cloud frame.

    The laser point of eq. 3.1, ``p_L = (d cos phi, d sin phi, 0)``, turned by the scan's
    rotation ``rot [S, 3, 3]`` (or each beam's, ``[S, B, 3, 3]``): ``cos phi R[:, 0] + sin phi
    R[:, 1]``.
    """
    phi = np.asarray(beam_angles, np.float64)
    c, s = np.cos(phi)[None, :, None], np.sin(phi)[None, :, None]
    if rot.ndim == 4:
        return c * rot[..., 0] + s * rot[..., 1]
    return beam_directions_kernel(np.ascontiguousarray(rot, np.float64), np.cos(phi), np.sin(phi))


def assemble_points(
    ranges: np.ndarray,
    beam_angles: np.ndarray,
    rot: np.ndarray,
    trans: np.ndarray,
    limits: tuple[float, float],
):
    """3-D points of the readings ``limits[0] < d <= limits[1]`` of an ``[S, B]`` depth image,
    in one compiled pass; ``rot``, ``trans`` per scan (``[S, 3, 3]``, ``[S, 3]``) or per beam
    (``[S, B, 3, 3]``, ``[S, B, 3]``).

    Since ``p_L`` has z = 0 (eq. 3.1), ``p = d (cos phi R[:, 0] + sin phi R[:, 1]) + t``: a
    per-scan pair of columns, no 4x4 product per reading (eqs. 3.2-3.4).

    Returns
    -------
    points : ``[N, 3]`` float64, metres.
    index : ``[N]`` int64, the row-major reading index ``s * B + b`` of each point.
    """
    phi = np.asarray(beam_angles, np.float64)
    kernel = assemble_beams_kernel if rot.ndim == 4 else assemble_kernel
    return kernel(
        np.ascontiguousarray(ranges),
        float(limits[0]),
        float(limits[1]),
        np.cos(phi),
        np.sin(phi),
        np.ascontiguousarray(rot, np.float64),
        np.ascontiguousarray(trans, np.float64),
    )

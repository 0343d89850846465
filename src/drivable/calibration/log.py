"""The calibration log (thesis 3.3): PWM commands and the laser's scans at each, with the
axis geometry; read from a ``.npz``."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..hardware import pwm_to_seconds
from ..io.npz import read_npz
from ..sweep import scalar_value


def pwm_to_ms(ticks) -> np.ndarray:
    """The same in milliseconds."""
    return pwm_to_seconds(ticks) * 1000.0


@dataclass(frozen=True, eq=False)
class CalibrationLog:
    """``pwm [K]`` commands, ``ranges [K, M, B]`` (M scans per command), the beam layout, the
    axis ("tilt" or "roll"), ``axis_height`` h and ``radius`` r in metres, and any extra
    arrays of the file (``series`` for repeatability logs, the simulator's true values)."""

    pwm: np.ndarray
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    axis: str
    axis_height: float
    radius: float
    extra: dict
    source: str


def read_calibration_log(path: str | os.PathLike) -> CalibrationLog:
    path = Path(path)
    data = read_npz(path)
    for key in ("pwm", "ranges", "angle_min", "angle_increment", "axis", "axis_height", "radius"):
        if key not in data:
            raise InputError(path, f"missing key '{key}'")
    pwm = np.asarray(data["pwm"])
    if pwm.ndim != 1 or not np.issubdtype(pwm.dtype, np.integer):
        raise InputError(path, f"'pwm' must be a 1-D integer array, got {pwm.dtype} {pwm.shape}")
    ranges = np.asarray(data["ranges"])
    if ranges.dtype.kind not in "biuf":
        raise InputError(path, f"'ranges' must be numbers (metres), got dtype {ranges.dtype}")
    ranges = ranges.astype(np.float64)
    if ranges.ndim == 2:
        ranges = ranges[:, None, :]
    if ranges.ndim != 3:
        raise InputError(path, f"'ranges' must be [K, B] or [K, M, B], got shape {ranges.shape}")
    if ranges.shape[0] != pwm.size:
        raise InputError(path, f"'ranges' has {ranges.shape[0]} entries but 'pwm' has {pwm.size}")
    if ranges.shape[0] == 0 or ranges.shape[2] == 0:
        raise InputError(path, f"'ranges' is empty (shape {ranges.shape})")
    axis_raw = np.asarray(data["axis"])
    axis = str(axis_raw.reshape(()).item()) if axis_raw.size == 1 else repr(axis_raw.tolist())
    if axis not in ("tilt", "roll"):
        raise InputError(path, f"'axis' must be 'tilt' or 'roll', got {axis!r}")
    angle_min = scalar_value(data, "angle_min", path)
    inc = scalar_value(data, "angle_increment", path)
    if not np.isfinite(angle_min):
        raise InputError(path, "'angle_min' is not finite")
    if not np.isfinite(inc) or inc == 0:
        raise InputError(path, "'angle_increment' must be finite and non-zero")
    h, r = scalar_value(data, "axis_height", path), scalar_value(data, "radius", path)
    if not (np.isfinite(h) and h > 0 and np.isfinite(r) and r >= 0):
        raise InputError(path, f"axis_height must be > 0 and radius >= 0 (got h={h}, r={r})")
    if h > 100 or r > 100:  # metres: a mount on a robot (eq. 3.7 squares them)
        raise InputError(path, f"axis_height and radius at most 100 m (got h={h:g}, r={r:g})")
    known = {"pwm", "ranges", "angle_min", "angle_increment", "axis", "axis_height", "radius"}
    return CalibrationLog(
        pwm.astype(np.int64),
        ranges,
        angle_min,
        inc,
        axis,
        h,
        r,
        {k: v for k, v in data.items() if k not in known},
        str(path),
    )


def direction_of_motion(pwm: np.ndarray) -> np.ndarray:
    """+1 where a command moved the servo up, -1 down; a repeated command keeps the direction
    before it (the first commands take the first move's)."""
    step = np.sign(np.diff(np.asarray(pwm, np.int64), prepend=pwm[0]))
    moving = np.flatnonzero(step)
    if moving.size == 0:
        return np.ones(step.size, np.int64)
    step[: moving[0]] = step[moving[0]]
    for i in range(moving[0] + 1, step.size):
        if step[i] == 0:
            step[i] = step[i - 1]
    return step.astype(np.int64)

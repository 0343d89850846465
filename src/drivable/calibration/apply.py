"""Calibrations applied: a sweep's PWM commands turned into joint angles (eq. 3.5 inverted,
the up- or down-going line where both were fitted), and the joints whose plan steps by less
than their dead band (thesis 4.2.2)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..sweep import Sweep
from .files import ServoCalibration, check_calibration_axes, read_calibration
from .log import direction_of_motion


def pwm_to_radians(pwm: np.ndarray, calibration, direction=None) -> np.ndarray:
    """Joint angle of each command by the calibration, ``alpha = (p - b) / m`` (eq. 3.5).

    Where the calibration fitted the up- and the down-going lines and ``direction`` (+1 / -1
    per command, see :func:`direction_of_motion`) is given, each command takes the offset of
    the way the servo moved: it lags the command that way (the hysteresis)."""
    cal = (
        calibration
        if isinstance(calibration, ServoCalibration)
        else ServoCalibration.from_report(calibration)  # a fit's report, as it came
    )
    p = np.asarray(pwm, float)
    b = np.full(p.shape, cal.offset_ticks)
    if direction is not None and cal.both_directions:
        b = np.where(np.asarray(direction) > 0, cal.up_offset_ticks, cal.down_offset_ticks)
    return np.radians((p - b) / cal.ticks_per_degree)


def apply_calibrations(sweep: Sweep, paths: list) -> tuple[Sweep, list]:
    """A sweep's ``pwm`` turned into joint angles, one calibration file per joint; and the
    joints whose commands step by less than their dead band (see
    :func:`steps_below_dead_band`)."""
    if sweep.pwm is None:
        raise InputError(sweep.source, "sweep has no 'pwm' to calibrate")
    if len(paths) != sweep.pwm.shape[1]:
        raise InputError(
            sweep.source,
            f"sweep has {sweep.pwm.shape[1]} joints but {len(paths)} calibration files were given",
        )
    cals = [read_calibration(p) for p in paths]
    check_calibration_axes(cals, paths, [j.name for j in sweep.mount.joints])
    joints = np.column_stack(
        [
            pwm_to_radians(sweep.pwm[:, j], c, direction_of_motion(sweep.pwm[:, j]))
            for j, c in enumerate(cals)
        ]
    )
    return sweep.with_joints(joints), steps_below_dead_band(sweep.pwm, cals)


def steps_below_dead_band(
    pwm: np.ndarray, calibrations: list[ServoCalibration]
) -> list[tuple[int, int, float]]:
    """Joints whose scan plan moves them by less than their dead band between scans (thesis
    4.2.2: the servo then does not move, and the sweep's angles are wrong): ``(joint, number
    of such steps, dead band in ticks)`` for each joint where it happens."""
    out = []
    for j, cal in enumerate(calibrations):
        band = cal.deadband_ticks
        if band is None or band <= 0:
            continue
        step = np.abs(np.diff(np.asarray(pwm)[:, j]))
        small = int(np.sum((step > 0) & (step < band)))
        if small:
            out.append((j, small, float(band)))
    return out


def load_calibrated_sweep(path, calibrations: list | None) -> tuple[Sweep, list]:
    """A sweep file with joint angles: its own, or its ``pwm`` through the calibration files
    (one per joint; they win over recorded joints, since the user asked for them). Also the
    joints whose scan plan steps by less than their dead band (see
    :func:`steps_below_dead_band`)."""
    from ..sweep import read_sweep

    sweep = read_sweep(path)
    if calibrations:
        return apply_calibrations(sweep, calibrations)
    if sweep.joints is None:
        raise InputError(
            path, "sweep has 'pwm' but no 'joints': give --calibration FILE (one per joint)"
        )
    return sweep, []

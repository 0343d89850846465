"""Servo calibration with the laser itself (thesis 3.3, 4.2).

For each commanded PWM value the floor distance along the beams around phi = 0 (tilt) or
+-90 deg (roll) gives ``d_ground`` (eq. 3.6), the known geometry (axis height ``h``, laser-
to-axis radius ``r``) gives the servo angle (eqs. 3.7-3.9), and a robust line through
(angle, PWM) gives ticks per degree ``m`` and offset ``b`` of ``p(alpha) = m alpha + b``
(eq. 3.5). A slow sweep shows the dead band (the stairs of Fig. 4.4); repeated approaches of
one set-point show the repeatability (thesis 4.2.3).

The rooms: :mod:`.log` (the log and PWM units), :mod:`.fit` (the fit), :mod:`.files`
(``calib.json`` and :class:`ServoCalibration`), :mod:`.apply` (angles from PWM) and
:mod:`.pictures`. Names are loaded when first used, so that a driver reading a calib.json
does not import the fitter (scipy) or matplotlib.
"""

from __future__ import annotations

from .._lazy import lazy_names

_WHERE = {
    "CalibrationLog": "log",
    "direction_of_motion": "log",
    "pwm_to_ms": "log",
    "read_calibration_log": "log",
    "calibrate": "fit",
    "dead_band": "fit",
    "fit_line": "fit",
    "ground_distance": "fit",
    "measured_angles": "fit",
    "repeatability": "fit",
    "servo_angle_deg": "fit",
    "slow_runs": "fit",
    "slow_segment": "fit",
    "summary_rows": "fit",
    "ServoCalibration": "files",
    "check_calibration_axes": "files",
    "read_calibration": "files",
    "write_calibration": "files",
    "apply_calibrations": "apply",
    "load_calibrated_sweep": "apply",
    "pwm_to_radians": "apply",
    "steps_below_dead_band": "apply",
    "write_calibration_pictures": "pictures",
}

__all__ = sorted(_WHERE)

__getattr__, __dir__ = lazy_names(__name__, _WHERE)

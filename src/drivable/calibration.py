"""Servo calibration with the laser itself (thesis 3.3, 4.2).

For each commanded PWM value the floor distance along the beams around phi = 0 (tilt) or
+-90 deg (roll) gives ``d_ground`` (eq. 3.6), the known geometry (axis height ``h``, laser-
to-axis radius ``r``) gives the servo angle (eqs. 3.7-3.9), and a robust line through
(angle, PWM) gives ticks per degree ``m`` and offset ``b`` of ``p(alpha) = m alpha + b``
(eq. 3.5). A slow sweep shows the dead band (the stairs of Fig. 4.4); repeated approaches of
one set-point show the repeatability (thesis 4.2.3).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from .errors import InputError
from .hardware import pwm_to_seconds
from .io.npz import read_npz
from .io.text import loads_json, read_text_file
from .sweep import ERROR_CODE_MAX, Sweep, scalar_value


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


def ground_distance(
    ranges: np.ndarray, phi: np.ndarray, *, centre: float, k: int, tolerance: float = 0.03
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``d_ground`` per command (eq. 3.6) from ``ranges [K, M, B]``: the mean of
    ``cos(phi_i - centre) d_i`` over the ``2k + 1`` beams around ``centre`` and all M scans,
    leaving out readings that are invalid or off the floor line (more than ``tolerance`` as a
    share of the median away from it: a foot, a cable). Returns d_ground [K] (NaN where no
    reading is left), readings used [K] and readings rejected [K]."""
    i0 = int(np.argmin(np.abs(phi - centre)))
    lo, hi = max(i0 - k, 0), min(i0 + k + 1, phi.size)
    d = ranges[:, :, lo:hi]
    g = np.cos(phi[lo:hi] - centre) * d  # eq. 3.6, per reading
    valid = np.isfinite(d) & (d > ERROR_CODE_MAX)
    g = np.where(valid, g, np.nan).reshape(d.shape[0], -1)
    import warnings

    with warnings.catch_warnings():  # a command with no valid reading has no median: NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        # a floor puts all these at one distance; an object in front of the laser comes nearer
        med = np.nanmedian(g, axis=1)
    with np.errstate(invalid="ignore"):
        on_floor = np.abs(g - med[:, None]) <= tolerance * med[:, None]
    used = on_floor.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(used > 0, np.nansum(np.where(on_floor, g, 0.0), axis=1) / used, np.nan)
    return mean, used, g.shape[1] - used


def servo_angle_deg(d_ground: np.ndarray, *, h: float, r: float) -> np.ndarray:
    """Servo angle from the ground distance (eqs. 3.7-3.9): ``c = sqrt(d^2 + r^2)``,
    ``beta = 180 deg - acos(r / c) - acos(h / c)``. NaN where ``c < h`` or ``c < r``."""
    c = np.sqrt(d_ground**2 + r**2)  # eq. 3.7
    with np.errstate(invalid="ignore"):
        ok = (c >= h) & (c >= r)
        beta = (
            180.0
            - np.degrees(np.arccos(np.clip(r / c, -1, 1)))
            - np.degrees(np.arccos(np.clip(h / c, -1, 1)))
        )  # eqs. 3.8, 3.9
    return np.where(ok, beta, np.nan)


def _centre(log: CalibrationLog, phi: np.ndarray, k: int) -> np.ndarray:
    """Beam direction to use per command: 0 for tilt; for roll the side (+-90 deg) that sees
    the floor (more valid readings; the nearer floor on a tie)."""
    if log.axis == "tilt":
        return np.zeros(log.pwm.size)
    out = np.empty(log.pwm.size)
    sides = []
    for c in (-np.pi / 2, np.pi / 2):
        d, used, _ = ground_distance(log.ranges, phi, centre=c, k=k)
        sides.append((c, d, used))
    (c0, d0, u0), (c1, d1, u1) = sides
    pick_first = (u0 > u1) | (
        (u0 == u1) & (np.nan_to_num(d0, nan=np.inf) <= np.nan_to_num(d1, nan=np.inf))
    )
    out[:] = np.where(pick_first, c0, c1)
    return out


def measured_angles(log: CalibrationLog, k: int = 40) -> dict:
    """Angle (deg) per command, with the readings used and rejected."""
    phi = log.angle_min + log.angle_increment * np.arange(log.ranges.shape[2])
    centres = _centre(log, phi, k)
    d = np.full(log.pwm.size, np.nan)
    used = np.zeros(log.pwm.size, np.int64)
    rejected = np.zeros(log.pwm.size, np.int64)
    for c in np.unique(centres):
        sel = centres == c
        d[sel], used[sel], rejected[sel] = ground_distance(log.ranges[sel], phi, centre=c, k=k)
    return {
        "d_ground": d,
        "angle_deg": servo_angle_deg(d, h=log.axis_height, r=log.radius),
        "used": used,
        "rejected": rejected,
    }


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


def slow_runs(pwm: np.ndarray, max_step: int = 2, min_len: int = 20) -> list[np.ndarray]:
    """Runs of at least ``min_len`` commands, each changing by at most ``max_step`` ticks and
    all one way (a slow sweep up, or down: where the dead band shows as stairs)."""
    pwm = np.asarray(pwm, np.int64)
    d = np.diff(pwm)
    runs = []
    start, run_dir = None, 0
    for i in range(d.size):
        small = abs(d[i]) <= max_step
        same_way = run_dir == 0 or d[i] == 0 or np.sign(d[i]) == run_dir
        if start is not None and small and same_way:
            run_dir = run_dir or int(np.sign(d[i]))
            continue
        if start is not None and i - start + 1 >= min_len:
            runs.append(np.arange(start, i + 1))
        start, run_dir = (i, int(np.sign(d[i]))) if small else (None, 0)
    if start is not None and d.size - start + 1 >= min_len:
        runs.append(np.arange(start, d.size + 1))
    return runs


def slow_segment(pwm: np.ndarray, max_step: int = 2, min_len: int = 20) -> np.ndarray:
    """Mask of all slow runs (see :func:`slow_runs`)."""
    mask = np.zeros(np.asarray(pwm).size, bool)
    for run in slow_runs(pwm, max_step, min_len):
        mask[run] = True
    return mask


def dead_band(pwm: np.ndarray, angle_deg: np.ndarray, direction: int | None = None) -> dict | None:
    """Stair step of a slow sweep one way (Fig. 4.4): most command changes leave the servo
    where it is, so the spread of the angle differences between neighbouring commands is the
    noise; where the difference stands out of it by three times, the way the servo moves,
    it moved. The step is the median distance between moves, in ticks."""
    ok = np.isfinite(angle_deg)
    p, a = np.asarray(pwm)[ok], np.asarray(angle_deg)[ok]
    if p.size < 10:
        return None
    diff = np.diff(a)
    noise = 1.4826 * np.median(np.abs(diff - np.median(diff)))
    big = np.abs(diff) > max(3 * noise, 1e-6)
    if direction is not None:
        big &= np.sign(diff) == np.sign(direction)  # angles grow with the ticks (m > 0)
    jumps = np.flatnonzero(big) + 1
    if jumps.size < 3:
        return None
    step_ticks = float(np.median(np.abs(np.diff(p[jumps]))))
    step_deg = float(np.median(np.abs(diff)[jumps - 1]))
    return {"ticks": step_ticks, "degrees": step_deg, "moves": int(jumps.size)}


def fit_line(angle_deg: np.ndarray, pwm: np.ndarray, direction: np.ndarray | None = None) -> dict:
    """Robust ``p = m alpha + b`` (eq. 3.5), with one intercept per direction of motion where
    ``direction`` (+1 / -1 per sample) holds both: the servo lags the command the way it
    moves, so the up- and the down-going samples lie on two parallel lines.

    Theil-Sen gives the slope; each intercept is the median of its direction's residuals
    ``p - m alpha``; the samples within 3.5 robust standard deviations of their line (the
    residuals centred on their median) are the inliers; least squares on them gives the
    result, twice over. Returns ``m``, the intercepts (``b`` their mean, ``b_up``,
    ``b_down``), the inlier mask and the residuals in degrees.

    Raises
    ------
    ValueError
        When fewer than 3 samples agree on the line: no fit is reported from nothing.
    """
    angle_deg = np.asarray(angle_deg, np.float64)
    pwm = np.asarray(pwm, np.float64)
    d = np.ones(pwm.size, np.int64) if direction is None else np.asarray(direction, np.int64)
    both = (d > 0).sum() >= 3 and (d < 0).sum() >= 3
    if not both:
        d = np.full(pwm.size, 1 if (d > 0).sum() >= (d < 0).sum() else -1, np.int64)
    slope = float(stats.theilslopes(pwm, angle_deg)[0])
    keys = sorted(int(k) for k in np.unique(d))
    b = {k: float(np.median((pwm - slope * angle_deg)[d == k])) for k in keys}
    inlier = np.ones(pwm.size, bool)
    for _ in range(2):
        res = pwm - slope * angle_deg - np.array([b[k] for k in d])
        centre = np.median(res)
        mad = 1.4826 * np.median(np.abs(res - centre))
        inlier = np.abs(res - centre) <= max(3.5 * mad, 1e-9)
        if inlier.sum() < 3:
            raise ValueError("fewer than 3 samples agree on a line")
        design = np.column_stack([angle_deg] + [(d == k).astype(float) for k in keys])
        sol, *_ = np.linalg.lstsq(design[inlier], pwm[inlier], rcond=None)
        slope = float(sol[0])
        b = {k: float(v) for k, v in zip(keys, sol[1:])}
    res_deg = angle_deg - (pwm - np.array([b[k] for k in d])) / slope
    return {
        "m": slope,
        "b": float(np.mean(list(b.values()))),
        "b_up": b.get(1),
        "b_down": b.get(-1),
        "inlier": inlier,
        "residual_deg": res_deg,
        "both_directions": bool(both),
    }


def calibrate(log: CalibrationLog, k: int = 40) -> dict:
    """The full calibration of one servo axis (eqs. 3.5-3.9); raises :class:`InputError`
    when it cannot be."""
    if "series" in log.extra:
        raise InputError(
            log.source,
            "this is a repeatability log (it has 'series'): use drivable calibrate repeatability",
        )
    if np.unique(log.pwm).size < 2:
        raise InputError(log.source, "PWM never changes: nothing to fit")
    meas = measured_angles(log, k)
    no_floor = meas["used"] == 0
    if no_floor.all():
        raise InputError(log.source, "no floor in view around the chosen beams at any PWM value")
    bad_geometry = ~no_floor & ~np.isfinite(meas["angle_deg"])
    if bad_geometry.all():
        raise InputError(
            log.source,
            "geometry cannot be (c < h or c < r in eqs. 3.7-3.9) at "
            f"every PWM value, e.g. {int(log.pwm[0])}",
        )
    usable = np.isfinite(meas["angle_deg"])
    runs = slow_runs(log.pwm)
    slow = slow_segment(log.pwm)
    direction = direction_of_motion(log.pwm)
    # a log with coarse steps and a slow sweep: the line from the coarse steps (where the
    # servo reached every command), the dead band from the slow sweep's stairs
    fit_sel = usable & ~slow if (usable & ~slow).sum() >= 5 else usable
    if fit_sel.sum() < 3:
        raise InputError(
            log.source,
            f"only {int(fit_sel.sum())} PWM values usable; at least 3 are needed to fit eq. 3.5",
        )
    span = np.ptp(meas["angle_deg"][fit_sel])
    if span < 1.0 or np.unique(log.pwm[fit_sel]).size < 2:
        raise InputError(
            log.source, f"the measured angles span {span:.2f} deg, under 1 deg: nothing to fit"
        )
    try:
        line = fit_line(
            meas["angle_deg"][fit_sel], log.pwm[fit_sel].astype(float), direction[fit_sel]
        )
    except ValueError:
        raise InputError(
            log.source, "fewer than 3 PWM values agree on a line (eq. 3.5): too noisy to fit"
        ) from None
    inlier_res = line["residual_deg"][line["inlier"]]
    residual_std = float(np.std(inlier_res, ddof=1)) if inlier_res.size > 1 else float("nan")
    bands: dict = {}
    for run in runs:
        run_dir = int(np.sign(log.pwm[run[-1]] - log.pwm[run[0]]))
        band = dead_band(log.pwm[run], meas["angle_deg"][run], run_dir)
        if band is not None:
            bands.setdefault("up" if run_dir > 0 else "down", []).append(band["ticks"])
    per_dir = {k: float(np.median(v)) for k, v in bands.items()}
    deadband = float(np.mean(list(per_dir.values()))) if per_dir else None
    steps = np.abs(np.diff(log.pwm[fit_sel]))
    steps = steps[steps > 0]
    if deadband is not None:
        note = "from the stairs of the slow sweep (thesis Fig. 4.4)"
    elif not runs:
        smallest = int(steps.min()) if steps.size else 0
        note = (
            f"not observable: every PWM step is {smallest} ticks or more, and no slow "
            "sweep shows the stairs"
        )
    else:
        note = "not observable: the slow sweep shows no stairs"
    m = line["m"]
    hysteresis = line["b_up"] - line["b_down"] if line["both_directions"] else None
    problems = {
        "no_floor_pwm": [int(p) for p in log.pwm[no_floor]],
        "impossible_geometry_pwm": [int(p) for p in log.pwm[bad_geometry]],
        "outlier_pwm": [int(p) for p in log.pwm[fit_sel][~line["inlier"]]],
    }
    return {
        "axis": log.axis,
        "ticks_per_degree": m,
        "offset_ticks": line["b"],
        "ms_per_degree": float(pwm_to_ms(m)),
        "residual_deg": residual_std,
        "up": None if line["b_up"] is None else {"offset_ticks": line["b_up"]},
        "down": None if line["b_down"] is None else {"offset_ticks": line["b_down"]},
        "hysteresis_ticks": hysteresis,
        "hysteresis_deg": None if hysteresis is None else hysteresis / m,
        "deadband_ticks": deadband,
        "deadband_deg": None if deadband is None else deadband / m,
        "deadband_up_ticks": per_dir.get("up"),
        "deadband_down_ticks": per_dir.get("down"),
        "deadband_note": note,
        "pwm_range": [int(log.pwm.min()), int(log.pwm.max())],
        "pwm_range_ms": [float(pwm_to_ms(log.pwm.min())), float(pwm_to_ms(log.pwm.max()))],
        "samples_used": int(line["inlier"].sum()),
        "samples_rejected": int(fit_sel.sum() - line["inlier"].sum()),
        "slow_sweep_samples": int(slow.sum()),
        "readings_used": int(meas["used"].sum()),
        "readings_rejected": int(meas["rejected"].sum()),
        "beams_k": k,
        "axis_height": log.axis_height,
        "radius": log.radius,
        **problems,
        "_plot": {
            "pwm": log.pwm,
            "angle_deg": meas["angle_deg"],
            "fit": fit_sel,
            "slow": slow,
            "direction": direction,
            "inlier": line["inlier"],
            "residual_deg": line["residual_deg"],
        },
    }


def repeatability(log: CalibrationLog, k: int = 40) -> list[dict]:
    """Standard deviation of the reached angle per series of repeated approaches (thesis
    4.2.3). The log's ``series [K]`` names each scan's series (one series if absent)."""
    meas = measured_angles(log, k)
    series = log.extra.get("series")
    names = np.asarray(series).astype(str) if series is not None else np.full(log.pwm.size, "all")
    out = []
    for name in dict.fromkeys(names.tolist()):
        a = meas["angle_deg"][names == name]
        a = a[np.isfinite(a)]
        if a.size < 2:
            raise InputError(log.source, f"series {name!r} has fewer than two usable scans")
        out.append(
            {
                "series": name,
                "scans": int(a.size),
                "mean_deg": float(a.mean()),
                "std_deg": float(a.std(ddof=1)),
            }
        )
    return out


# ----------------------------------------------------------------------------- use


def _finite(value) -> bool:
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an integer too large for a float
        return False


def _reason(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return text[:80] if text.startswith("a number of") else type(exc).__name__


def read_calibration(path: str | os.PathLike) -> dict:
    """A ``calib.json`` written by ``drivable calibrate``, checked."""
    path = Path(path)
    text = read_text_file(path, "calibration")
    try:
        data = loads_json(text)
    except (ValueError, RecursionError) as exc:
        raise InputError(path, f"not a calibration JSON ({_reason(exc)})") from None
    if not isinstance(data, dict):
        raise InputError(path, f"calibration must be a JSON object, got {type(data).__name__}")
    for side in ("up", "down"):
        line = data.get(side)
        if line is not None and not (
            isinstance(line, dict)
            and isinstance(line.get("offset_ticks"), (int, float))
            and _finite(line["offset_ticks"])
        ):
            raise InputError(path, f"calibration '{side}' is not a line with a finite offset_ticks")
    for key in ("ticks_per_degree", "offset_ticks"):
        value = data.get(key)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not _finite(value):
            raise InputError(path, f"calibration lacks a finite '{key}'")
        data[key] = float(value)
    band = data.get("deadband_ticks")
    if band is not None and (not isinstance(band, (int, float)) or not _finite(band)):
        data["deadband_ticks"] = None  # unknown: no dead-band warning
    if data["ticks_per_degree"] == 0:
        raise InputError(path, "ticks_per_degree is zero")
    return data


def check_calibration_axes(calibrations: list[dict], paths: list, joint_names) -> None:
    """Each calibration is of the joint it is given for: its ``axis`` (``calibrate`` records
    it) names that joint. A swapped pair, a duplicate, or an axis the mount has not is
    refused, with the order the mount wants; one without an ``axis`` (written by hand) is
    taken for the joint it is given for."""
    names = [str(n) for n in joint_names]
    want = ", ".join(names)
    axes = [c.get("axis") for c in calibrations]
    for path, axis in zip(paths, axes):
        if axis is None:  # written by hand: taken for the joint it is given for
            continue
        if not isinstance(axis, str) or axis not in names:
            raise InputError(
                path, f"calibration of a '{axis}' servo, but the mount's joints are {want}"
            )
    for k, (path, axis) in enumerate(zip(paths, axes)):
        if axis is None:
            continue
        if axes.count(axis) > 1:
            raise InputError(path, f"two calibrations of the '{axis}' joint (one each: {want})")
        if axis != names[k]:
            raise InputError(
                path,
                f"calibration of the '{axis}' joint given for joint {k} ('{names[k]}'): give "
                f"them in the mount's order: {want}",
            )


def pwm_to_radians(pwm: np.ndarray, calibration: dict, direction=None) -> np.ndarray:
    """Joint angle of each command by the calibration, ``alpha = (p - b) / m`` (eq. 3.5).

    Where the calibration fitted the up- and the down-going lines and ``direction`` (+1 / -1
    per command, see :func:`direction_of_motion`) is given, each command takes the offset of
    the way the servo moved: it lags the command that way (the hysteresis)."""
    p = np.asarray(pwm, float)
    b = np.full(p.shape, float(calibration["offset_ticks"]))
    up, down = calibration.get("up"), calibration.get("down")
    if direction is not None and isinstance(up, dict) and isinstance(down, dict):
        d = np.asarray(direction)
        b = np.where(d > 0, float(up["offset_ticks"]), float(down["offset_ticks"]))
    return np.radians((p - b) / calibration["ticks_per_degree"])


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
    pwm: np.ndarray, calibrations: list[dict]
) -> list[tuple[int, int, float]]:
    """Joints whose scan plan moves them by less than their dead band between scans (thesis
    4.2.2: the servo then does not move, and the sweep's angles are wrong): ``(joint, number
    of such steps, dead band in ticks)`` for each joint where it happens."""
    out = []
    for j, cal in enumerate(calibrations):
        band = cal.get("deadband_ticks")
        if not isinstance(band, (int, float)) or band <= 0:
            continue
        step = np.abs(np.diff(np.asarray(pwm)[:, j]))
        small = int(np.sum((step > 0) & (step < band)))
        if small:
            out.append((j, small, float(band)))
    return out


def _save_atomic(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    from .io._atomic import atomic_file

    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=90, format="png")
    finally:
        plt.close(fig)


def write_calibration_pictures(result: dict, directory: Path, stem: str) -> list[Path]:
    """``STEM_fit.png`` (PWM against angle with the line, or the up- and down-going lines,
    and the residuals on a scale where the inliers show, Fig. 4.3) and, where there was a
    slow sweep, ``STEM_stairs.png`` (Fig. 4.4: the stairs, outliers left out of the scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot = result["_plot"]
    m = result["ticks_per_degree"]
    paths = []
    fig, (ax, axr) = plt.subplots(
        2, 1, figsize=(7, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]}
    )
    sel = plot["fit"]
    a, p, d = plot["angle_deg"][sel], plot["pwm"][sel], plot["direction"][sel]
    inl = plot["inlier"]
    lines = [("up", 1, "tab:blue"), ("down", -1, "tab:orange")]
    lines = [(n, k, c) for n, k, c in lines if result[n] is not None] or [("all", 1, "tab:blue")]
    # the scale of the used samples: rejected ones (a blocked view reads as 60-90 deg) are
    # drawn at the edge instead of squashing the line
    x_lo, x_hi = float(np.min(a[inl])) - 2.0, float(np.max(a[inl])) + 2.0
    y_lo, y_hi = float(np.min(p[inl])) - 40.0, float(np.max(p[inl])) + 40.0
    xs = np.linspace(x_lo + 2.0, x_hi - 2.0, 2)
    for name, k, colour in lines:
        mine = (d == k) if name != "all" else np.ones(d.size, bool)
        b = result[name]["offset_ticks"] if name != "all" else result["offset_ticks"]
        ax.plot(a[inl & mine], p[inl & mine], ".", ms=3, color=colour, label=f"{name} (used)")
        ax.plot(xs, m * xs + b, "-", color=colour, lw=1, label=f"p = {m:.3f} alpha + {b:.1f}")
    if (~inl).any():
        ax.plot(
            np.clip(a[~inl], x_lo, x_hi),
            np.clip(p[~inl], y_lo, y_hi),
            "x",
            color="red",
            label="rejected (at the edge where outside)",
        )
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_ylabel("PWM (ticks)")
    hyst = result.get("hysteresis_ticks")
    extra = f", hysteresis {hyst:.1f} ticks" if hyst is not None else ""
    ax.set_title(
        f"{result['axis']} servo calibration (thesis Fig. 4.3): "
        f"{result['residual_deg']:.3f} deg residual{extra}",
        fontsize=10,
    )
    ax.legend(fontsize=7)
    res = plot["residual_deg"]
    ok = res[inl]
    lim = 4 * max(float(np.max(np.abs(ok))) if ok.size else 0.1, 0.05)
    axr.plot(a[inl], res[inl], ".", ms=2, color="tab:blue")
    axr.plot(np.clip(a[~inl], x_lo, x_hi), np.clip(res[~inl], -lim, lim), "x", color="red", ms=4)
    axr.set_ylim(-lim, lim)
    axr.axhline(0, color="black", lw=0.8)
    axr.set_xlabel("angle (deg)")
    axr.set_ylabel("residual (deg)")
    axr.set_title("residuals of the used samples; rejected ones at the edge (red)", fontsize=8)
    fig.tight_layout()
    path = directory / f"{stem}_fit.png"
    _save_atomic(fig, path)
    paths.append(path)
    if plot["slow"].any():
        fig, ax = plt.subplots(figsize=(7, 3.5))
        slow = plot["slow"] & np.isfinite(plot["angle_deg"])
        # a window of 120 ticks, as Fig. 4.4: over the whole range the stairs are too fine
        centre = float(np.median(plot["pwm"][slow])) if slow.any() else 0.0
        slow &= np.abs(plot["pwm"] - centre) <= 60
        ps, ang, dirs = plot["pwm"][slow], plot["angle_deg"][slow], plot["direction"][slow]
        # the scale of the stairs: where the commanded line runs, not where outliers lie
        cmd = (ps - result["offset_ticks"]) / m
        near = np.abs(ang - cmd) < 1.0
        for k, colour, name in ((1, "tab:blue", "going up"), (-1, "tab:orange", "going down")):
            mine = (dirs == k) & near
            if mine.any():
                order = np.argsort(ps[mine]) if k > 0 else np.argsort(-ps[mine])
                ax.step(
                    ps[mine][order], ang[mine][order], where="post", lw=1, color=colour, label=name
                )
        ax.plot(ps, cmd, "--", color="gray", lw=0.8, label="commanded (mean line)")
        if (~near).any():
            ax.plot(
                ps[~near],
                np.clip(ang[~near], cmd.min(), cmd.max()),
                "x",
                color="red",
                ms=4,
                label="off the floor line (left out)",
            )
        lo, hi = np.percentile(cmd, [0, 100])
        ax.set_ylim(lo - 0.5, hi + 0.5)
        band = result["deadband_ticks"]
        ax.set_title(
            "dead band: the servo moves every "
            + (f"{band:.0f} ticks" if band else "? ticks")
            + " (thesis Fig. 4.4)",
            fontsize=10,
        )
        ax.set_xlabel("PWM (ticks)")
        ax.set_ylabel("measured angle (deg)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = directory / f"{stem}_stairs.png"
        _save_atomic(fig, path)
        paths.append(path)
    return paths


def load_calibrated_sweep(path, calibrations: list | None) -> tuple[Sweep, list]:
    """A sweep file with joint angles: its own, or its ``pwm`` through the calibration files
    (one per joint; they win over recorded joints, since the user asked for them). Also the
    joints whose scan plan steps by less than their dead band (see
    :func:`steps_below_dead_band`)."""
    from .sweep import read_sweep

    sweep = read_sweep(path)
    if calibrations:
        return apply_calibrations(sweep, calibrations)
    if sweep.joints is None:
        raise InputError(
            path, "sweep has 'pwm' but no 'joints': give --calibration FILE (one per joint)"
        )
    return sweep, []


def write_calibration(result: dict, out: Path) -> list[Path]:
    """``calib.json`` and its pictures beside it (``STEM_fit.png``, ``STEM_stairs.png``),
    each written atomically; nothing is left behind when one of them fails."""
    from .io._atomic import check_file_target, write_json_atomic

    out = Path(out)
    if out.is_dir():
        raise InputError(out, "is a folder; --out names the calibration JSON file")
    out.parent.mkdir(parents=True, exist_ok=True)
    check_file_target(out)
    pictures = write_calibration_pictures(result, out.parent, out.stem)
    report = {k: v for k, v in result.items() if not k.startswith("_")}
    write_json_atomic(out, report)
    return pictures

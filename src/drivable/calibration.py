"""Servo calibration with the laser itself (thesis 3.3, 4.2).

For each commanded PWM value the floor distance along the beams around phi = 0 (tilt) or
+-90 deg (roll) gives ``d_ground`` (eq. 3.6), the known geometry (axis height ``h``, laser-
to-axis radius ``r``) gives the servo angle (eqs. 3.7-3.9), and a robust line through
(angle, PWM) gives ticks per degree ``m`` and offset ``b`` of ``p(alpha) = m alpha + b``
(eq. 3.5). A slow sweep shows the dead band (the stairs of Fig. 4.4); repeated approaches of
one set-point show the repeatability (thesis 4.2.3).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from .errors import InputError
from .io.npz import read_npz
from .sweep import ERROR_CODE_MAX, Sweep, scalar_value

PWM_CLOCK_HZ = 1_843_200  # 14.7456 MHz / 8 (thesis 4.2.1)


def pwm_to_seconds(ticks) -> np.ndarray:
    """Length of the PWM high phase, ``t = p / 1843200`` s (thesis eq. 4.1)."""
    return np.asarray(ticks, dtype=np.float64) / PWM_CLOCK_HZ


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


def slow_segment(pwm: np.ndarray, max_step: int = 2, min_len: int = 20) -> np.ndarray:
    """Mask of the longest run of commands changing by at most ``max_step`` ticks (a slow
    sweep, where the dead band shows), if it has ``min_len`` commands."""
    steps = np.abs(np.diff(pwm)) <= max_step
    best, best_start, start = 0, 0, 0
    run = 0
    for i, small in enumerate(steps):
        if small:
            if run == 0:
                start = i
            run += 1
            if run > best:
                best, best_start = run, start
        else:
            run = 0
    mask = np.zeros(pwm.size, bool)
    if best + 1 >= min_len:
        mask[best_start : best_start + best + 1] = True
    return mask


def dead_band(pwm: np.ndarray, angle_deg: np.ndarray) -> dict | None:
    """Stair step of a slow sweep (Fig. 4.4): most command changes leave the servo where it
    is, so the spread of the angle differences between neighbouring commands is the noise;
    where the difference stands out of it by three times, the servo moved. The step is the
    median distance between moves, in ticks."""
    ok = np.isfinite(angle_deg)
    p, a = pwm[ok], angle_deg[ok]
    if p.size < 10:
        return None
    diff = np.diff(a)
    noise = 1.4826 * np.median(np.abs(diff - np.median(diff)))
    jumps = np.flatnonzero(np.abs(diff) > max(3 * noise, 1e-6)) + 1
    if jumps.size < 3:
        return None
    step_ticks = float(np.median(np.diff(p[jumps])))
    step_deg = float(np.median(np.abs(np.diff(a))[jumps - 1]))
    return {"ticks": step_ticks, "degrees": step_deg, "moves": int(jumps.size)}


def fit_line(angle_deg: np.ndarray, pwm: np.ndarray) -> dict:
    """Robust ``p = m alpha + b`` (eq. 3.5): Theil-Sen, then least squares on the samples
    within 3.5 robust standard deviations of it. Returns m, b, inlier mask, residuals (deg)."""
    slope, intercept, _, _ = stats.theilslopes(pwm, angle_deg)
    res_deg = angle_deg - (pwm - intercept) / slope
    mad = 1.4826 * np.median(np.abs(res_deg - np.median(res_deg)))
    inlier = np.abs(res_deg) <= max(3.5 * mad, 1e-9)
    if inlier.sum() >= 3:
        slope, intercept = np.polyfit(angle_deg[inlier], pwm[inlier], 1)
        res_deg = angle_deg - (pwm - intercept) / slope
    return {"m": float(slope), "b": float(intercept), "inlier": inlier, "residual_deg": res_deg}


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
    slow = slow_segment(log.pwm)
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
    line = fit_line(meas["angle_deg"][fit_sel], log.pwm[fit_sel].astype(float))
    inlier_res = line["residual_deg"][line["inlier"]]
    residual_std = float(np.std(inlier_res, ddof=1)) if inlier_res.size > 1 else 0.0
    band = dead_band(log.pwm[slow], meas["angle_deg"][slow]) if slow.any() else None
    problems = {
        "no_floor_pwm": [int(p) for p in log.pwm[no_floor]],
        "impossible_geometry_pwm": [int(p) for p in log.pwm[bad_geometry]],
        "outlier_pwm": [int(p) for p in log.pwm[fit_sel][~line["inlier"]]],
    }
    return {
        "axis": log.axis,
        "ticks_per_degree": line["m"],
        "offset_ticks": line["b"],
        "ms_per_degree": float(pwm_to_ms(line["m"])),
        "residual_deg": residual_std,
        "deadband_ticks": None if band is None else band["ticks"],
        "deadband_deg": None if band is None else band["ticks"] / line["m"],
        "pwm_range": [int(log.pwm.min()), int(log.pwm.max())],
        "pwm_range_ms": [float(pwm_to_ms(log.pwm.min())), float(pwm_to_ms(log.pwm.max()))],
        "samples_used": int(line["inlier"].sum()),
        "samples_rejected": int((~slow).sum() - line["inlier"].sum())
        if fit_sel is not usable
        else int(log.pwm.size - line["inlier"].sum()),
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


def read_calibration(path: str | os.PathLike) -> dict:
    """A ``calib.json`` written by ``drivable calibrate``, checked."""
    path = Path(path)
    if path.is_dir():
        raise InputError(path, "is a folder, not a calibration file")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(path, "no such calibration file") from None
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise InputError(path, f"not a calibration JSON ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise InputError(path, f"calibration must be a JSON object, got {type(data).__name__}")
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


def pwm_to_radians(pwm: np.ndarray, calibration: dict) -> np.ndarray:
    """Joint angle of a command by the calibration, ``alpha = (p - b) / m`` (eq. 3.5)."""
    return np.radians(
        (np.asarray(pwm, float) - calibration["offset_ticks"]) / calibration["ticks_per_degree"]
    )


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
    joints = np.column_stack([pwm_to_radians(sweep.pwm[:, j], c) for j, c in enumerate(cals)])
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
    """``STEM_fit.png`` (PWM against angle with the line and the residuals, Fig. 4.3) and,
    where there was a slow sweep, ``STEM_stairs.png`` (Fig. 4.4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot = result["_plot"]
    m, b = result["ticks_per_degree"], result["offset_ticks"]
    paths = []
    fig, (ax, axr) = plt.subplots(
        2, 1, figsize=(7, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]}
    )
    sel = plot["fit"]
    a, p = plot["angle_deg"][sel], plot["pwm"][sel]
    inl = plot["inlier"]
    ax.plot(a[inl], p[inl], ".", ms=4, label="measured (used)")
    if (~inl).any():
        ax.plot(a[~inl], p[~inl], "x", color="red", label="rejected")
    xs = np.linspace(np.nanmin(a), np.nanmax(a), 2)
    ax.plot(
        xs,
        m * xs + b,
        "-",
        color="black",
        lw=1,
        label=f"p = {m:.3f} alpha + {b:.1f}  ({result['residual_deg']:.3f} deg residual)",
    )
    ax.set_ylabel("PWM (ticks)")
    ax.set_title(f"{result['axis']} servo calibration (thesis Fig. 4.3)", fontsize=10)
    ax.legend(fontsize=8)
    axr.plot(a, plot["residual_deg"], ".", ms=3)
    axr.axhline(0, color="black", lw=0.8)
    axr.set_xlabel("angle (deg)")
    axr.set_ylabel("residual (deg)")
    fig.tight_layout()
    path = directory / f"{stem}_fit.png"
    _save_atomic(fig, path)
    paths.append(path)
    if plot["slow"].any():
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ps, ang = plot["pwm"][plot["slow"]], plot["angle_deg"][plot["slow"]]
        ax.step(ps, ang, where="post", lw=1)
        ax.plot(ps, (ps - b) / m, "--", color="gray", lw=0.8, label="commanded")
        band = result["deadband_ticks"]
        ax.set_title(
            "dead band: the servo moves every "
            + (f"{band:.0f} ticks" if band else "? ticks")
            + " (thesis Fig. 4.4)",
            fontsize=10,
        )
        ax.set_xlabel("PWM (ticks)")
        ax.set_ylabel("measured angle (deg)")
        ax.legend(fontsize=8)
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

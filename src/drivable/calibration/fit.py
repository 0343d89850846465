"""The fit (thesis 3.3, 4.2): the floor distance around the centre beams (eq. 3.6), the servo
angle from the axis geometry (eqs. 3.7-3.9), a robust line ``p = m alpha + b`` (eq. 3.5), the
dead band from a slow sweep's stairs (Fig. 4.4), and the repeatability (4.2.3)."""

from __future__ import annotations

import numpy as np
from scipy import stats

from ..errors import InputError
from ..sweep import ERROR_CODE_MAX
from .log import CalibrationLog, direction_of_motion, pwm_to_ms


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
    # eq. 3.6, per reading; cos of the angle to the centre beam (the thesis: cos phi_i, the
    # same where the centre beam is at 0 deg)
    g = np.cos(phi[lo:hi] - centre) * d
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


# a fit whose inliers scatter more than this is no servo's line (ours: the thesis' servo
# scatters 0.2-0.5 deg, 4.2.3; ten times that and more is a wrong log, not a worn servo)
MAX_RESIDUAL_DEG = 5.0

# beams either side of the centre beam for eq. 3.6: ours (81 beams, about 28 deg of the
# URG-04LX; the thesis leaves k open, 3.3)
CENTRE_BEAMS = 40


def measured_angles(log: CalibrationLog, k: int = CENTRE_BEAMS) -> dict:
    """Angle (deg) per command, with the readings used and rejected. Eqs. 3.7-3.9 give the
    angle's size; the roll's sign is the side its floor lies on (the beams at -90 deg: a
    roll one way, +90 deg: the other), so that a log across the roll's zero (the thesis'
    protocol, every PWM value) is one line, not a V."""
    phi = log.angle_min + log.angle_increment * np.arange(log.ranges.shape[2])
    centres = _centre(log, phi, k)
    d = np.full(log.pwm.size, np.nan)
    used = np.zeros(log.pwm.size, np.int64)
    rejected = np.zeros(log.pwm.size, np.int64)
    for c in np.unique(centres):
        sel = centres == c
        d[sel], used[sel], rejected[sel] = ground_distance(log.ranges[sel], phi, centre=c, k=k)
    angle = servo_angle_deg(d, h=log.axis_height, r=log.radius)
    if log.axis == "roll":  # the floor on the +90 deg side: rolled the negative way
        angle = np.where(centres > 0, -angle, angle)
    return {
        "d_ground": d,
        "angle_deg": angle,
        "used": used,
        "rejected": rejected,
    }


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


MAX_STAIR = 40  # ticks: the widest dead band looked for (ours; the thesis' is 7-8, 4.2.2)
KEEP = 0.8  # the share of samples a staircase is judged on (ours): a foot or a cable in view


def _trimmed_fit(design: np.ndarray, a: np.ndarray, keep: float = KEEP) -> tuple[float, np.ndarray]:
    """Least trimmed squares (two concentration steps): the line that fits the best ``keep``
    share of the samples, and the sum of their squared residuals. Readings spoilt by an
    object in view (a few percent of a log) then cannot pull the staircase."""
    coef = np.linalg.lstsq(design, a, rcond=None)[0]
    n = max(int(keep * a.size), 3)
    for _ in range(2):
        r2 = (a - design @ coef) ** 2
        best = np.argpartition(r2, n - 1)[:n]
        coef = np.linalg.lstsq(design[best], a[best], rcond=None)[0]
    r2 = (a - design @ coef) ** 2
    return float(np.partition(r2, n - 1)[:n].sum()), coef


def dead_band(pwm: np.ndarray, angle_deg: np.ndarray, direction: int | None = None) -> dict | None:
    """Stair step of a slow one-tick sweep one way (Fig. 4.4). The servo moves once the
    commands have gone its dead band D from where it last moved to, so a slow sweep's angles
    follow a regular staircase: the servo stands at the command ``r(p) = phi + D
    floor((p - phi) / D)`` it last moved to, ``alpha = (r(p) - b) / m`` (eq. 3.5). For each
    whole step D and phase phi the line of the angles on ``r(p)`` is fitted (least trimmed
    squares, :func:`_trimmed_fit`); the step whose staircase leaves the least residual is the
    dead band. All of the sweep's samples vote on one lattice of steps, so per-scan noise
    that hides single stairs (0.1 deg against stairs of 0.3-0.7 deg) does not bias it, as
    counting the jumps that stood out of the noise did."""
    ok = np.isfinite(angle_deg)
    p, a = np.asarray(pwm, np.float64)[ok], np.asarray(angle_deg, np.float64)[ok]
    if p.size < 10:
        return None
    sign = float(direction) if direction else float(np.sign(p[-1] - p[0]) or 1.0)
    q = sign * p  # a sweep down is a sweep up of -p
    span = float(np.ptp(q))
    best = (np.inf, None, 0.0)
    for step in range(2, min(MAX_STAIR, int(span // 3)) + 1):  # 3 stairs or more
        for phase in range(step):
            stood = phase + step * np.floor((q - phase) / step)
            if np.unique(stood).size < 2:
                continue
            cost, coef = _trimmed_fit(np.column_stack([stood, np.ones_like(stood)]), a)
            if cost < best[0]:
                best = (cost, step, float(coef[0]))
    cost, step, slope = best
    if step is None or slope * sign <= 0:  # no staircase rising the way the servo moves
        return None
    # the line alone (no stairs) must fit worse than the staircase: else none is seen
    line_cost, _ = _trimmed_fit(np.column_stack([q, np.ones_like(q)]), a)
    if line_cost <= cost:
        return None
    return {"ticks": float(step), "degrees": abs(slope) * step, "moves": int(span // step)}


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


def calibrate(log: CalibrationLog, k: int = CENTRE_BEAMS) -> dict:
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
    if not residual_std <= MAX_RESIDUAL_DEG:
        raise InputError(
            log.source,
            f"the fit's residual is {residual_std:.3g} deg (a servo's is under "
            f"{MAX_RESIDUAL_DEG:g}): the log is no servo's line (the wrong --axis, the floor "
            "not in view, or the servo not moving)",
        )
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


def repeatability(log: CalibrationLog, k: int = CENTRE_BEAMS) -> list[dict]:
    """Standard deviation of the reached angle per series of repeated approaches (thesis
    4.2.3). The log's ``series [K]`` names each scan's series (one series if absent); every
    series repeats one PWM command (a calibration log's sweep is refused: its spread is the
    sweep's, not the servo's)."""
    series = log.extra.get("series")
    names = np.asarray(series).astype(str) if series is not None else np.full(log.pwm.size, "all")
    if names.shape != (log.pwm.size,):
        raise InputError(log.source, f"'series' must name each of the {log.pwm.size} scans")
    for name in dict.fromkeys(names.tolist()):
        commands = np.unique(log.pwm[names == name])
        if commands.size > 1:
            raise InputError(
                log.source,
                f"not a repeatability log: {'series ' + repr(name) if series is not None else 'it'}"
                f" holds {commands.size} PWM commands ({commands.min()}-{commands.max()}), where "
                "4.2.3 repeats one (a calibration log is for drivable calibrate fit)",
            )
    meas = measured_angles(log, k)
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


def summary_rows(result: dict) -> list[tuple[str, str, str]]:
    """A fit's report as ``(what, value, unit)`` rows, as ``drivable calibrate`` prints them."""
    rows = [
        ("ticks per degree (m, eq. 3.5)", f"{result['ticks_per_degree']:.4f}", "ticks/deg"),
        ("  as time", f"{1000 * result['ms_per_degree']:.3f}", "us/deg"),
        ("offset (b, eq. 3.5)", f"{result['offset_ticks']:.1f}", "ticks"),
        ("residual std", f"{result['residual_deg']:.3f}", "deg"),
    ]
    if result["hysteresis_ticks"] is not None:
        up, down = result["up"]["offset_ticks"], result["down"]["offset_ticks"]
        rows.append(("up / down offsets", f"{up:.1f} / {down:.1f}", "ticks"))
        rows.append(
            (
                "hysteresis (up - down)",
                f"{result['hysteresis_ticks']:.1f} ({result['hysteresis_deg']:.2f} deg)",
                "ticks",
            )
        )
    if result["deadband_ticks"] is not None:
        sides = ", ".join(
            f"{k} {result[f'deadband_{k}_ticks']:.0f}"
            for k in ("up", "down")
            if result[f"deadband_{k}_ticks"] is not None
        )
        band = f"{result['deadband_ticks']:.0f} ({result['deadband_deg']:.2f} deg; {sides})"
        rows.append(("dead band", band, "ticks"))
    else:
        rows.append(("dead band", result["deadband_note"], ""))
    lo, hi = result["pwm_range"]
    ms = result["pwm_range_ms"]
    rows += [
        ("PWM range", f"{lo}-{hi} ({ms[0]:.3f}-{ms[1]:.3f} ms, eq. 4.1)", "ticks"),
        (
            "PWM values used / rejected",
            f"{result['samples_used']} / {result['samples_rejected']}",
            "",
        ),
        (
            "readings used / rejected",
            f"{result['readings_used']} / {result['readings_rejected']}",
            "",
        ),
    ]
    return rows

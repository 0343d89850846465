"""Self-calibration from an ordinary log (``drivable bag calibrate``): a static floor seen by
the up- and the down-going half-nods must come out at one height, and flat. The scan
latency, the zero of the joint that nods and the height of its axis offset are searched
for, one after the other, for the least

    J = std of the half-nods' floor heights + median floor spread within a half-nod

(both in mm, the floor within 1.5 m). The thesis calibrated its servo against a floor with a
rig (``drivable calibrate``, thesis 3.3); this does it from the data a robot records anyway.
Each value is reported with the interval of values whose J lies within 5 % of the best (a
plain measure of how sharply the data decide it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..sweep import assemble
from .reader import open_bag
from .rig import Rig
from .sweeps import (
    JointStream,
    Scans,
    build_sweeps,
    estimate_latency,
    floor_height,
    read_joint,
    read_scans,
)

WITHIN = 1.5  # m: the floor near the laser, where the servo's angle error matters least
TOLERANCE = 0.05  # the interval of values within 5 % of the best J


@dataclass
class FloorStats:
    heights_std_mm: float
    spread_median_mm: float
    spread_max_mm: float
    half_nods: int

    @property
    def objective(self) -> float:
        return self.heights_std_mm + self.spread_median_mm


@dataclass
class CalibrationReport:
    latency: float
    latency_interval: tuple
    zero_shift_deg: float
    zero_interval_deg: tuple
    offset_dz: float
    offset_interval: tuple
    before: FloorStats
    after: FloorStats
    joint: str
    tried: dict = field(default_factory=dict)
    dz_determined: bool = True
    held_out: FloorStats | None = None  # fit on one half of the log, measured on the other
    held_out_unfitted: FloorStats | None = None  # the rig's own values on those halves
    dz_kept_because: str = ""  # why the axis height was kept ("" where it was fitted)

    @property
    def carries_over(self) -> bool | None:
        """The half-nods' floor heights held out spread at most CARRY_OVER times as much
        as on the log the fit saw."""
        if self.held_out is None:
            return None
        return bool(self.held_out.heights_std_mm <= CARRY_OVER * self.after.heights_std_mm)


def floor_stats(scans, joints, rig: Rig, latency: float, source) -> FloorStats:
    """The floor of every half-nod within 1.5 m: how far apart their heights are and how
    much each one spreads."""
    sweeps, _ = build_sweeps(scans, joints, rig, latency, source)
    heights, spreads = [], []
    for sw in sweeps:
        pts = assemble(sw).points
        h, spread, _ = floor_height(pts[np.hypot(pts[:, 0], pts[:, 1]) < WITHIN])
        if np.isfinite(h):
            heights.append(h)
            spreads.append(spread)
    if len(heights) < 2:
        return FloorStats(float("nan"), float("nan"), float("nan"), len(heights))
    return FloorStats(
        1000 * float(np.std(heights)),
        1000 * float(np.median(spreads)),
        1000 * float(np.max(spreads)),
        len(heights),
    )


def _shifted(joints, lead: int, shift: float):
    out = list(joints)
    out[lead] = JointStream(joints[lead].times, joints[lead].angles + shift)
    return out


def _with_offset(rig: Rig, lead: int, dz: float) -> Rig:
    j = rig.joints[lead]
    moved = j.model_copy(update={"offset": (j.offset[0], j.offset[1], j.offset[2] + dz)})
    return rig.model_copy(
        update={"joints": [moved if i == lead else x for i, x in enumerate(rig.joints)]}
    )


def _search(values, cost):
    """The best of ``values`` by ``cost``, the interval within TOLERANCE of it, all costs."""
    table = {float(v): cost(float(v)) for v in values}
    finite = {k: v for k, v in table.items() if np.isfinite(v)}
    if not finite:
        return float(values[len(values) // 2]), (float("nan"), float("nan")), table
    best = min(finite, key=finite.get)
    near = [k for k, v in finite.items() if v <= finite[best] * (1 + TOLERANCE)]
    return best, (min(near), max(near)), table


DZ_RANGE = (-0.05, 0.05)  # m: the axis height's search (ours)
UNDETERMINED = 0.8  # an interval this share of its search or wider: the data do not decide


@dataclass
class _Fit:
    shift_deg: float
    zero_interval: tuple
    dz: float
    dz_interval: tuple
    dz_determined: bool
    latency: float
    latency_interval: tuple
    tables: dict


def _fit(scans, joints, rig: Rig, lead: int, source, free_dz: bool = True) -> _Fit:
    """The nodding joint's zero, its axis height and the latency, one after the other, for
    the least J (the module's text). The axis height is kept where ``free_dz`` is False, or
    where the data do not decide it: its 5 % interval spans most of the search, or the best
    lies on the search's edge (the floor would have it further still, or cannot tell). A value
    the floor cannot tell apart would fit the noise of this log and carry it to the next."""
    latency, _ = estimate_latency(scans, joints, rig, source)
    period = float(np.median(np.diff(scans.stamps))) if len(scans.stamps) > 1 else 0.1

    def cost_zero(shift_deg):
        return floor_stats(
            scans, _shifted(joints, lead, np.radians(shift_deg)), rig, latency, source
        ).objective

    shift, _, t1 = _search(np.arange(-5.0, 5.0001, 0.25), cost_zero)
    shift, zero_iv, t2 = _search(np.arange(shift - 0.25, shift + 0.2501, 0.05), cost_zero)
    shifted = _shifted(joints, lead, np.radians(shift))

    def cost_dz(dz):
        return floor_stats(scans, shifted, _with_offset(rig, lead, dz), latency, source).objective

    dz, dz_iv, t3, determined = 0.0, (float("nan"), float("nan")), {}, False
    if free_dz:
        dz, dz_iv, t3 = _search(np.arange(DZ_RANGE[0], DZ_RANGE[1] + 1e-9, 0.005), cost_dz)
        span = DZ_RANGE[1] - DZ_RANGE[0]
        on_edge = min(abs(dz - DZ_RANGE[0]), abs(dz - DZ_RANGE[1])) < 1e-9
        determined = bool(
            np.isfinite(dz_iv[0]) and (dz_iv[1] - dz_iv[0]) < UNDETERMINED * span and not on_edge
        )
        if not determined:
            dz = 0.0
    fitted_rig = _with_offset(rig, lead, dz)

    def cost_latency(lat):
        return floor_stats(scans, shifted, fitted_rig, lat, source).objective

    latency, lat_iv, t4 = _search(
        np.arange(latency - period / 4, latency + period / 4 + 1e-9, period / 40), cost_latency
    )
    tables = {"zero_deg": {**t1, **t2}, "offset_dz": t3, "latency": t4}
    return _Fit(float(shift), zero_iv, float(dz), dz_iv, determined, float(latency), lat_iv, tables)


def _apply(fit: _Fit, scans, joints, rig: Rig, lead: int, source) -> FloorStats:
    """The floor of ``scans`` with ``fit``'s values: what the fitted rig's sweeps show."""
    shifted = _shifted(joints, lead, np.radians(fit.shift_deg))
    return floor_stats(scans, shifted, _with_offset(rig, lead, fit.dz), fit.latency, source)


def _part(scans: Scans, keep: np.ndarray) -> Scans:
    return Scans(
        scans.t0_ns,
        scans.stamps[keep],
        scans.angle_min[keep],
        scans.angle_increment[keep],
        scans.beam_dt[keep],
        scans.range_min[keep],
        scans.range_max[keep],
        [r for r, k in zip(scans.ranges, keep) if k],
        resampled={},
    )


def _pooled(results: list[FloorStats]) -> FloorStats:
    return FloorStats(
        float(np.mean([r.heights_std_mm for r in results])),
        float(np.mean([r.spread_median_mm for r in results])),
        float(np.max([r.spread_max_mm for r in results])),
        int(sum(r.half_nods for r in results)),
    )


@dataclass
class HeldOut:
    """What a fit gives on data it did not see: fitted on the log's first half and measured
    on its second, and the other way round (the mean of the two)."""

    fitted: FloorStats  # the fit's values on the half it did not see
    unfitted: FloorStats  # the rig's own values on those same halves
    free_dz: bool  # the axis height fitted: it lowered J on both unseen halves


def held_out(scans, joints, rig: Rig, lead: int, source, start_latency: float = 0.0):
    """The held-out check, which also decides whether the axis height is fitted at all: it
    is, only where fitting it lowers J on both halves the fit did not see (a parameter that
    helps only the half it was fitted on is fitted to noise). None where a half holds fewer
    than two half-nods."""
    middle = float(np.median(scans.stamps))
    by_dz: dict[bool, list[FloorStats]] = {True: [], False: []}
    unfitted = []
    for first in (True, False):
        fit_on = scans.stamps < middle if first else scans.stamps >= middle
        parts = _part(scans, fit_on), _part(scans, ~fit_on)
        as_is = [floor_stats(p, joints, rig, start_latency, source) for p in parts]
        if min(st.half_nods for st in as_is) < 2:
            return None
        unfitted.append(as_is[1])
        for free_dz in (True, False):
            fit = _fit(parts[0], joints, rig, lead, source, free_dz=free_dz)
            by_dz[free_dz].append(_apply(fit, parts[1], joints, rig, lead, source))
    wins = all(a.objective < b.objective for a, b in zip(by_dz[True], by_dz[False]))
    return HeldOut(_pooled(by_dz[wins]), _pooled(unfitted), wins)


CARRY_OVER = 1.5  # held out at most 1.5 x the log's own figure (issue #46's target)


def self_calibrate(path, rig: Rig) -> tuple[Rig, CalibrationReport]:
    """The rig with the latency, the nodding joint's zero and (where the data decide it) its
    axis height fitted; the report says what the fit gives on data it did not see first
    (``held_out``: fit on one half of the log, measured on the other, both ways), then what
    the fitted rig's sweeps show on this log (``after``, what the fit minimised).

    The axis height is fitted only where that lowers J on both unseen halves. A fit that
    does not lower J on the unseen halves below the rig's own values is refused: it would
    carry this log's noise into the next one."""
    with open_bag(path) as reader:
        scans = read_scans(reader, rig, path)
        joints = [read_joint(reader, j, rig, scans.t0_ns, path) for j in rig.joints]
    scans.resampled = {}  # tried at a hundred latencies: each scan resampled once
    source = str(path)
    spans = [np.ptp(j.angles) for j in joints]
    lead = int(np.argmax(spans))
    start_latency = 0.0 if rig.timing.latency == "auto" else float(rig.timing.latency)
    before = floor_stats(scans, joints, rig, start_latency, source)
    if before.half_nods < 2:
        raise InputError(
            path, "self-calibration needs at least two half-nods that see a floor within 1.5 m"
        )
    check = held_out(scans, joints, rig, lead, source, start_latency)
    if check is not None and check.fitted.objective >= check.unfitted.objective:
        raise InputError(
            path,
            "the fit does not carry over to the half of the log it did not see (J "
            f"{check.fitted.objective:.1f} mm held out, {check.unfitted.objective:.1f} mm with "
            "the rig as it is): rig kept, nothing written",
        )
    fit = _fit(scans, joints, rig, lead, source, free_dz=check is not None and check.free_dz)
    fitted_rig = _with_offset(rig, lead, fit.dz)
    after = _apply(fit, scans, joints, rig, lead, source)
    j = fitted_rig.joints[lead]
    # joint angle = scale * (value - zero) [unit]: a shift s moves zero by -s / scale
    per_unit = 1.0 if j.unit == "deg" else np.pi / 180.0
    new_zero = j.zero - fit.shift_deg * per_unit / j.scale
    joints_out = [
        x if i != lead else j.model_copy(update={"zero": float(new_zero)})
        for i, x in enumerate(fitted_rig.joints)
    ]
    out = fitted_rig.model_copy(
        update={
            "joints": joints_out,
            "timing": fitted_rig.timing.model_copy(update={"latency": round(fit.latency, 5)}),
        }
    )
    report = CalibrationReport(
        fit.latency,
        fit.latency_interval,
        fit.shift_deg,
        fit.zero_interval,
        fit.dz,
        fit.dz_interval,
        before,
        after,
        j.name,
        fit.tables,
        dz_determined=fit.dz_determined,
        held_out=None if check is None else check.fitted,
        held_out_unfitted=None if check is None else check.unfitted,
        dz_kept_because=(
            "too short a log to hold half of it out"
            if check is None
            else "fitting it did not lower J on both halves the fit did not see"
            if not check.free_dz
            else ""
            if fit.dz_determined
            else "not decided by this log"
        ),
    )
    return out, report


def rig_toml(rig: Rig) -> str:
    """A rig as TOML, the format :func:`~drivable.bag.rig.read_rig` reads."""

    def value(v):
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(round(float(v), 6)) if isinstance(v, float) else str(v)

    data = rig.model_dump()
    lines = [
        f"{k} = {value(v)}"
        for k, v in data.items()
        if k not in ("joints", "timing", "sweeps") and v is not None
    ]
    for j in data["joints"]:
        lines += ["", "[[joints]]"] + [f"{k} = {value(v)}" for k, v in j.items()]
    for table in ("timing", "sweeps"):
        lines += ["", f"[{table}]"] + [
            f"{k} = {value(v)}" for k, v in data[table].items() if v is not None
        ]
    return "\n".join(lines) + "\n"

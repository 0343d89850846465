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


def self_calibrate(path, rig: Rig) -> tuple[Rig, CalibrationReport]:
    """The rig with the latency, the nodding joint's zero and its axis height fitted."""
    with open_bag(path) as reader:
        scans = read_scans(reader, rig, path)
        joints = [read_joint(reader, j, rig, scans.t0_ns, path) for j in rig.joints]
    source = str(path)
    spans = [np.ptp(j.angles) for j in joints]
    lead = int(np.argmax(spans))
    start_latency = 0.0 if rig.timing.latency == "auto" else float(rig.timing.latency)
    before = floor_stats(scans, joints, rig, start_latency, source)
    if before.half_nods < 2:
        raise InputError(
            path, "self-calibration needs at least two half-nods that see a floor within 1.5 m"
        )
    latency, _ = estimate_latency(scans, joints, rig, source)
    period = float(np.median(np.diff(scans.stamps))) if len(scans.stamps) > 1 else 0.1

    def cost_zero(shift_deg):
        return floor_stats(
            scans, _shifted(joints, lead, np.radians(shift_deg)), rig, latency, source
        ).objective

    coarse = np.arange(-5.0, 5.0001, 0.25)
    shift, _, t1 = _search(coarse, cost_zero)
    shift, zero_iv, t2 = _search(np.arange(shift - 0.25, shift + 0.2501, 0.05), cost_zero)
    shifted = _shifted(joints, lead, np.radians(shift))

    def cost_dz(dz):
        return floor_stats(scans, shifted, _with_offset(rig, lead, dz), latency, source).objective

    dz, dz_iv, t3 = _search(np.arange(-0.05, 0.05001, 0.005), cost_dz)
    fitted_rig = _with_offset(rig, lead, dz)

    def cost_latency(lat):
        return floor_stats(scans, shifted, fitted_rig, lat, source).objective

    latency, lat_iv, t4 = _search(
        np.arange(latency - period / 4, latency + period / 4 + 1e-9, period / 40), cost_latency
    )
    after = floor_stats(scans, shifted, fitted_rig, latency, source)
    j = fitted_rig.joints[lead]
    # joint angle = scale * (value - zero) [unit]: a shift s moves zero by -s / scale
    per_unit = 1.0 if j.unit == "deg" else np.pi / 180.0
    new_zero = j.zero - shift * per_unit / j.scale
    joints_out = [
        x if i != lead else j.model_copy(update={"zero": float(new_zero)})
        for i, x in enumerate(fitted_rig.joints)
    ]
    out = fitted_rig.model_copy(
        update={
            "joints": joints_out,
            "timing": fitted_rig.timing.model_copy(update={"latency": round(float(latency), 5)}),
        }
    )
    report = CalibrationReport(
        float(latency),
        lat_iv,
        float(shift),
        zero_iv,
        float(dz),
        dz_iv,
        before,
        after,
        j.name,
        {"zero_deg": {**t1, **t2}, "offset_dz": t3, "latency": t4},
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

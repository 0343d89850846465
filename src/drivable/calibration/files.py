"""``calib.json``: the fit's report written, and read back checked as a typed
:class:`ServoCalibration` (what the drivers and the sweep loader use)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..io.text import loads_json, read_text_file


def _finite(value) -> bool:
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an integer too large for a float
        return False


def _reason(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return text[:80] if text.startswith("a number of") else type(exc).__name__


TICKS_PER_DEGREE_RANGE = (0.01, 1e4)  # |m| of eq. 3.5 any servo and board could have
MAX_TICKS = 1e6  # an offset b beyond this is no PWM command (the thesis' board: 0-4608)


@dataclass(frozen=True)
class ServoCalibration:
    """One servo's line ``p = m alpha + b`` (eq. 3.5): ``ticks_per_degree`` m and
    ``offset_ticks`` b, the offsets of the up- and down-going lines where both were fitted
    (the hysteresis), the dead band (ticks; None: not observed), and the joint it is of
    (``axis``; None for a hand-written file)."""

    ticks_per_degree: float
    offset_ticks: float
    axis: str | None = None
    up_offset_ticks: float | None = None
    down_offset_ticks: float | None = None
    deadband_ticks: float | None = None

    @classmethod
    def from_report(cls, report: dict, source="calibration") -> ServoCalibration:
        """From a fit's report (:func:`~drivable.calibration.fit.calibrate`) or its JSON,
        checked: a finite, non-zero m, a finite b, lines with finite offsets."""
        sides = {}
        for side in ("up", "down"):
            line = report.get(side)
            if line is not None and not (
                isinstance(line, dict)
                and isinstance(line.get("offset_ticks"), (int, float))
                and _finite(line["offset_ticks"])
            ):
                raise InputError(
                    source, f"calibration '{side}' is not a line with a finite offset_ticks"
                )
            sides[side] = None if line is None else float(line["offset_ticks"])
        numbers = {}
        for key in ("ticks_per_degree", "offset_ticks"):
            value = report.get(key)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not _finite(value):
                raise InputError(source, f"calibration lacks a finite '{key}'")
            numbers[key] = float(value)
        if numbers["ticks_per_degree"] == 0:
            raise InputError(source, "ticks_per_degree is zero")
        # a servo's line: a PWM board's ticks are 0.1-10 us and a servo turns 0.01-10 deg a
        # microsecond (the thesis' 17.4 ticks/deg, eq. 3.5); outside, no servo's fit
        m, b = abs(numbers["ticks_per_degree"]), numbers["offset_ticks"]
        if not TICKS_PER_DEGREE_RANGE[0] <= m <= TICKS_PER_DEGREE_RANGE[1]:
            raise InputError(
                source,
                f"ticks_per_degree {numbers['ticks_per_degree']:g} is no servo's (|m| within "
                f"{TICKS_PER_DEGREE_RANGE[0]:g}-{TICKS_PER_DEGREE_RANGE[1]:g} ticks/deg)",
            )
        for what, value in (
            ("offset_ticks", b),
            *((f"{k} offset_ticks", v) for k, v in sides.items() if v is not None),
        ):
            if abs(value) > MAX_TICKS:
                raise InputError(source, f"{what} {value:g} is beyond {MAX_TICKS:g} ticks")
        band = report.get("deadband_ticks")
        if band is not None and (
            not isinstance(band, (int, float)) or isinstance(band, bool) or not _finite(band)
        ):
            band = None  # unknown: no dead-band warning
        elif band is not None and not 0 <= band <= MAX_TICKS:
            band = None  # no servo's: unknown, as above
        return cls(
            numbers["ticks_per_degree"],
            numbers["offset_ticks"],
            axis=report.get("axis"),  # as written: check_calibration_axes refuses a non-name
            up_offset_ticks=sides["up"],
            down_offset_ticks=sides["down"],
            deadband_ticks=None if band is None else float(band),
        )

    @property
    def both_directions(self) -> bool:
        return self.up_offset_ticks is not None and self.down_offset_ticks is not None


def read_calibration(path: str | os.PathLike) -> ServoCalibration:
    """A ``calib.json`` written by ``drivable calibrate``, checked."""
    path = Path(path)
    text = read_text_file(path, "calibration")
    try:
        data = loads_json(text)
    except (ValueError, RecursionError) as exc:
        raise InputError(path, f"not a calibration JSON ({_reason(exc)})") from None
    if not isinstance(data, dict):
        raise InputError(path, f"calibration must be a JSON object, got {type(data).__name__}")
    return ServoCalibration.from_report(data, path)


def check_calibration_axes(calibrations: list[ServoCalibration], paths: list, joint_names) -> None:
    """Each calibration is of the joint it is given for: its ``axis`` (``calibrate`` records
    it) names that joint. A swapped pair, a duplicate, or an axis the mount has not is
    refused, with the order the mount wants; one without an ``axis`` (written by hand) is
    taken for the joint it is given for."""
    names = [str(n) for n in joint_names]
    want = ", ".join(names)
    axes = [c.axis for c in calibrations]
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


def write_calibration(result: dict, out: Path) -> list[Path]:
    """``calib.json`` and its pictures beside it (``STEM_fit.png``, ``STEM_stairs.png``),
    each written atomically; nothing is left behind when one of them fails."""
    from ..io._atomic import check_file_target, write_json_atomic
    from .pictures import write_calibration_pictures

    out = Path(out)
    if out.is_dir():
        raise InputError(out, "is a folder; --out names the calibration JSON file")
    out.parent.mkdir(parents=True, exist_ok=True)
    check_file_target(out)
    pictures = write_calibration_pictures(result, out.parent, out.stem)
    report = {k: v for k, v in result.items() if not k.startswith("_")}
    write_json_atomic(out, report)
    return pictures

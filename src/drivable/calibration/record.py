"""Recording a calibration log on the robot (thesis 3.3, 4.2): the servo stepped through a
protocol's PWM commands while the laser looks at a flat floor, ``N`` scans at each once the
servo stands, the other joint held at its zero.

The log is written as it grows (atomically, every ``checkpoint_s`` seconds and at the end or
the stop), so an interrupted recording keeps what it had: a valid log of the commands done,
which ``calibrate fit`` takes as it is, and which :func:`record_calibration` with
``resume`` goes on from. Beside the log's own keys it holds ``planned_pwm`` (the whole
protocol), ``planned_before`` (repeatability: the command before each), ``protocol``,
``scans_per_command`` and ``complete``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io._atomic import write_npz_atomic
from .protocols import calibration_commands, repeatability_plan

AXES = {"roll": 0, "tilt": 1}  # the channels of the roll-tilt mount (firmware/README.md)


@dataclass(frozen=True)
class CalibrationPlan:
    """The commands to record: ``pwm [K]``, ``before [K]`` (a command sent first, -1: none;
    the repeatability series), ``series`` (names, repeatability only)."""

    protocol: str
    pwm: np.ndarray
    before: np.ndarray
    series: np.ndarray | None = None


def calibration_plan(
    servo,
    protocol: str,
    *,
    step: int = 15,
    target_deg: float | None = None,
    approaches: int = 200,
    seed: int = 0,
) -> CalibrationPlan:
    """The PWM commands of ``protocol`` (``thesis``, ``fit``, ``coarse``, ``repeatability``:
    ``approaches`` a series) for ``servo`` (a :class:`~drivable.hardware.ServoModel`: its
    range and line)."""
    if protocol == "repeatability":
        target = 45.0 if target_deg is None else target_deg
        plan = repeatability_plan(servo, target, scans=approaches, seed=seed)
        return CalibrationPlan(protocol, np.full(plan.before.size, plan.target), plan.before,
                               plan.series)  # fmt: skip
    pwm = calibration_commands(servo, protocol, step=step).astype(np.int64)
    return CalibrationPlan(protocol, pwm, np.full(pwm.size, -1, np.int64))


def axis_geometry(axis: str, mount) -> tuple[float, float]:
    """Axis height above the floor and the laser's radius about it (m) of the roll-tilt
    mount's ``axis`` at rest (the other joint at zero): the laser ``sensor_height`` above
    the floor, the axis its joint offset below it."""
    joint = next(j for j in mount.joints if j.name == axis)
    radius = float(np.linalg.norm(joint.offset))
    return float(mount.sensor_height) - radius, radius


def _resumed(path: Path, plan: CalibrationPlan, axis: str, scans: int) -> dict:
    from ..io.npz import read_npz

    data = read_npz(path)
    for key, want in (("axis", axis), ("protocol", plan.protocol)):
        if key not in data or str(np.asarray(data[key]).reshape(()).item()) != want:
            raise InputError(path, f"cannot resume: not a {want} recording of its {key}")
    if "planned_pwm" not in data or not np.array_equal(data["planned_pwm"], plan.pwm):
        raise InputError(path, "cannot resume: its planned commands differ from this protocol's")
    if int(np.asarray(data.get("scans_per_command", -1))) != scans:
        raise InputError(path, "cannot resume: it took another number of scans a command")
    return data


def record_calibration(
    urg,
    joints,
    axis: str,
    plan: CalibrationPlan,
    out: Path,
    *,
    scans_per_command: int = 1,
    axis_height: float,
    radius: float,
    resume: bool = False,
    progress=None,
    checkpoint_s: float = 10.0,
) -> dict:
    """Record ``plan`` on the ``axis`` joint of ``joints`` (roll, tilt: the
    :class:`~drivable.devices.servo.ServoJoint` of each) with a started laser ``urg``; the
    log goes to ``out`` as it grows. ``progress(done, total)`` hears each command. Returns
    the log's arrays. A device that fails, or Ctrl-C, leaves the log of the commands done
    on disk, then raises."""
    out = Path(out)
    index = AXES[axis]
    joint = joints[index]
    done_pwm: list[int] = []
    ranges: list[np.ndarray] = []
    if resume:
        old = _resumed(out, plan, axis, scans_per_command)
        done_pwm = [int(p) for p in old["pwm"]]
        ranges = list(np.asarray(old["ranges"], np.float32))

    def arrays() -> dict:
        return _arrays(urg, axis, plan, done_pwm, ranges, scans_per_command, axis_height, radius)

    if len(done_pwm) >= plan.pwm.size:
        return arrays()
    # the other joint at its zero; this one from the far end of its range: the first wait
    # is the longest turn
    for k, other in enumerate(joints):
        if k != index:
            other.controller.set_ticks(other.channel, other.ticks(0.0))
    last: int | None = None
    written = time.monotonic()
    try:
        for i in range(len(done_pwm), plan.pwm.size):
            if plan.before[i] >= 0:
                last = _move(joint, int(plan.before[i]), last)
            last = _move(joint, int(plan.pwm[i]), last)
            scans = [urg.scan() for _ in range(scans_per_command)]
            ranges.append(np.stack([s.ranges for s in scans]).astype(np.float32))
            done_pwm.append(int(plan.pwm[i]))
            if progress is not None:
                progress(len(done_pwm), plan.pwm.size)
            if time.monotonic() - written > checkpoint_s:
                write_npz_atomic(out, arrays())
                written = time.monotonic()
    finally:
        if done_pwm:  # whatever stopped it, what was recorded is on disk
            log = arrays()
            write_npz_atomic(out, log)
    return log


def _move(joint, ticks: int, last: int | None) -> int:
    """Command ``ticks`` and wait until the servo stands: its model's turn and settling
    (from an unknown start, its longest turn). A servo moves only once the commands add up
    to its dead band, and then at a step that is itself small: every command waits the
    settling time, so that no scan catches the servo in motion on a stair."""
    m = joint.model
    joint.controller.set_ticks(joint.channel, ticks)
    if last is None:
        delta = (m.pwm_max - m.pwm_min) / m.ticks_per_degree
    else:
        delta = abs(ticks - last) / m.ticks_per_degree
    time.sleep(delta / m.speed_deg_s + m.settle_s)
    return ticks


def _arrays(urg, axis, plan, pwm, ranges, scans, axis_height, radius) -> dict:
    k = len(pwm)
    arrays = {
        "pwm": np.asarray(pwm, np.int64),
        "ranges": np.stack(ranges) if ranges else np.zeros((0, scans, 0), np.float32),
        # every scan from the laser's own first step (AMIN; the URG-04LX: 44)
        "angle_min": np.float64(urg.step_angle(int(urg.parameters["AMIN"]))),
        "angle_increment": np.float64(urg.angle_increment),
        "axis": np.array(axis),
        "axis_height": np.float64(axis_height),
        "radius": np.float64(radius),
        "protocol": np.array(plan.protocol),
        "planned_pwm": plan.pwm,
        "planned_before": plan.before,
        "scans_per_command": np.int64(scans),
        "complete": np.bool_(k == plan.pwm.size),
    }
    if plan.series is not None:
        arrays["series"] = plan.series[:k]
    return arrays

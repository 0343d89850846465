"""What a calibration log records (thesis 3.3, 4.2): the PWM commands of each protocol, for
the recorder on the robot (:mod:`.record`) and the simulator alike."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..hardware import ServoModel


def calibration_commands(
    servo: ServoModel,
    protocol: str = "default",
    *,
    n_pwm: int = 60,
    slow_ticks: int = 120,
    step: int = 15,
    both: bool = True,
    lo_deg: float = 6.0,
) -> np.ndarray:
    """The PWM commands of a calibration log.

    ``default`` (``fit``): ``n_pwm`` values over the range up and (every other one) back
    down, then a slow sweep of ``slow_ticks`` one-tick commands (the stairs of Fig. 4.4).
    ``coarse``: steps of ``step`` ticks over the whole range. ``thesis``: every value from
    ``pwm_min`` to ``pwm_max`` (thesis 4.2). ``coarse`` and ``thesis`` run up and back down
    where ``both``. ``lo_deg`` (ours): the floor is far and grazed below it.
    """
    lo = int(servo.ticks(lo_deg))
    if protocol in ("default", "fit"):
        up = np.unique(servo.ticks(np.linspace(lo_deg, servo.angle_deg(servo.pwm_max), n_pwm)))
        coarse = np.concatenate([up, up[::-1][1::2]]) if both else up
        start = int(servo.ticks(lo_deg + 5.0))
        return np.concatenate([coarse, np.arange(start, min(start + slow_ticks, servo.pwm_max))])
    if protocol == "coarse":
        up = np.arange(lo, servo.pwm_max + 1, step)
    elif protocol == "thesis":
        up = np.arange(servo.pwm_min, servo.pwm_max + 1)
    else:
        raise ValueError(f"unknown calibration protocol {protocol!r} (fit, coarse, thesis)")
    return np.concatenate([up, up[::-1][1:]]) if both else up


SERIES = ("still", "from {low:g} deg", "from random {target:g} +- 5 deg")


@dataclass(frozen=True)
class RepeatabilityPlan:
    """Thesis 4.2.3's three series at one set-point ``target`` (ticks): ``before[i]`` the
    command sent first (-1: none, the servo stands), then ``target``, where the scans are
    taken; ``series[i]`` names each."""

    target: int
    before: np.ndarray
    series: np.ndarray


def repeatability_plan(
    servo: ServoModel, target_deg: float = 45.0, scans: int = 200, seed: int = 0
) -> RepeatabilityPlan:
    """``scans`` approaches per series: standing still; from ``target_deg - 10``; from a
    random angle within +-5 deg of it (thesis 4.2.3)."""
    rng = np.random.default_rng(seed)
    target = int(servo.ticks(target_deg))
    low = int(servo.ticks(target_deg - 10.0))
    rand = servo.ticks(rng.uniform(target_deg - 5.0, target_deg + 5.0, scans))
    before = np.concatenate([np.full(scans, -1), np.full(scans, low), rand]).astype(np.int64)
    names = [
        SERIES[0],
        SERIES[1].format(low=target_deg - 10),
        SERIES[2].format(target=target_deg),
    ]
    return RepeatabilityPlan(target, before, np.repeat(np.array(names), scans))

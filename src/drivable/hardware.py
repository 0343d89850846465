"""The thesis' hardware as numbers and models, for the drivers, the simulator and the runtime
alike: the servo board's PWM clock (thesis 4.2.1), the hobby servos (eq. 3.5 and the dead band
of 4.2.2), the Hokuyo URG-04LX, the scan plans, and the robot's laser height.

Nothing here talks to a device or simulates one: :mod:`drivable.devices` drives the real
ones, :mod:`drivable.sim` stands in for them.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .config import sourced
from .names import PLAN_NAMES as PLANS
from .names import ROBOT_SENSOR_HEIGHT, ROLL_SERVO_NAMES

__all__ = [
    "ADXL335",
    "HOKUYO_URG04LX",
    "PLANS",
    "PWM_CLOCK_HZ",
    "ROLL_SERVO",
    "ROLL_SERVOS",
    "ROBOT_SENSOR_HEIGHT",
    "TICKS_PER_US",
    "TILT_SERVO",
    "AccelerometerModel",
    "LaserModel",
    "ServoModel",
    "pwm_to_seconds",
    "scan_plan",
]

PWM_CLOCK_HZ = 1_843_200  # 14.7456 MHz / 8 (thesis 4.2.1)


def pwm_to_seconds(ticks) -> np.ndarray:
    """Length of the PWM high phase, ``t = p / 1843200`` s (thesis eq. 4.1).

    >>> float(pwm_to_seconds(3500)) * 1000  # our zero (3500 ticks) at 0 deg: 1.899 ms
    1.8988715277777777
    """
    return np.asarray(ticks, dtype=np.float64) / PWM_CLOCK_HZ


TICKS_PER_US = PWM_CLOCK_HZ / 1e6  # 1.8432


@sourced(
    {
        "ticks_per_degree": "thesis §4.2.2 (17.3913 ticks a degree, from its Fig. 4.3)",
        "offset_ticks": "ours: the simulated servo's zero, inside the thesis' 3475-4375 (§4.2)",
        "pwm_min": "thesis §4.2 (the PWM commands 3475-4375)",
        "pwm_max": "thesis §4.2 (the PWM commands 3475-4375)",
        "deadband_ticks": "thesis §4.2.2 (the servo moves for a change of 7-8 ticks)",
        "settle_bias_deg": "ours: chosen so that the simulated laser measures the table of "
        "thesis §4.2.3 (an input, so that table is a check of the estimator, not a result)",
        "settle_std_deg": "ours: chosen with settle_bias_deg, as it",
        "jitter_std_deg": "ours: chosen with settle_bias_deg, as it",
        "speed_deg_s": "datasheet: a typical hobby servo, 0.16 s per 60 deg (the thesis gives "
        "no speed)",
        "settle_s": "ours: a guess of a hobby servo's settling (not measured)",
    }
)
class ServoModel(BaseModel):
    """One servo. Angles in degrees at this interface, ticks of the 1.8432 MHz PWM timer."""

    model_config = ConfigDict(frozen=True)

    ticks_per_degree: float = Field(17.3913, description="m of eq. 3.5, ticks/deg (thesis 4.2.2)")
    offset_ticks: float = Field(3500.0, description="b of eq. 3.5: PWM at 0 deg, ticks")
    pwm_min: int = Field(3475, description="lowest command, ticks (thesis 4.2)")
    pwm_max: int = Field(4375, description="highest command, ticks (thesis 4.2)")
    deadband_ticks: float = Field(7.5, description="smallest command change that moves it, ticks")
    # chosen so that the simulated laser measures the thesis' table of 4.2.3 (its numbers
    # include the laser's own noise, so the servo's share is smaller)
    settle_bias_deg: float = Field(0.20, description="stops short of the target by this, deg")
    settle_std_deg: float = Field(0.10, description="spread of where a move stops, deg")
    jitter_std_deg: float = Field(0.06, description="spread while standing, deg")
    # the thesis gives no speed; a typical hobby servo's datasheet: 0.16 s per 60 deg
    speed_deg_s: float = Field(375.0, gt=0, description="turning speed, deg/s")
    settle_s: float = Field(0.03, ge=0, description="still moving after it arrives, s")

    def settle_time(self, delta_deg) -> np.ndarray:
        """Seconds from a command until the servo stands: the turn at ``speed_deg_s``, then
        ``settle_s``; a command inside the dead band moves nothing (0 s)."""
        delta = np.abs(np.asarray(delta_deg, float))
        moves = delta * self.ticks_per_degree >= self.deadband_ticks
        return np.where(moves, delta / self.speed_deg_s + self.settle_s, 0.0)

    def ticks(self, angle_deg) -> np.ndarray:
        """Command for an angle, ``p = m alpha + b`` (eq. 3.5), rounded and clipped to range.

        >>> TILT_SERVO.ticks([0.0, 10.0, 90.0]).tolist()  # 90 deg is past pwm_max
        [3500, 3674, 4375]
        """
        p = np.rint(self.ticks_per_degree * np.asarray(angle_deg, float) + self.offset_ticks)
        return np.clip(p, self.pwm_min, self.pwm_max).astype(np.int64)

    def angle_deg(self, ticks) -> np.ndarray:
        """The angle a command asks for, ``alpha = (p - b) / m`` (eq. 3.5 inverted)."""
        return (np.asarray(ticks, float) - self.offset_ticks) / self.ticks_per_degree

    @property
    def reach_deg(self) -> tuple[float, float]:
        """The lowest and highest angle its commands ``pwm_min`` .. ``pwm_max`` reach, deg."""
        a, b = float(self.angle_deg(self.pwm_min)), float(self.angle_deg(self.pwm_max))
        return (min(a, b), max(a, b))

    def run(
        self, commands: np.ndarray, rng: np.random.Generator, start_ticks: float | None = None
    ) -> np.ndarray:
        """Real angles (deg) after each command of a sequence, in order.

        The servo remembers the command it last moved to; a new command closer than the dead
        band leaves it where it is (the stairs of Fig. 4.4), a larger one moves it to the
        target less a bias in the direction it came from, plus settling noise.
        """
        commands = np.asarray(commands)
        real = np.empty(commands.shape[0])
        ref = float(commands[0] if start_ticks is None else start_ticks)
        pos = float(self.angle_deg(ref))
        last_dir = 0.0
        for i, c in enumerate(commands):
            if abs(c - ref) >= self.deadband_ticks:
                last_dir = float(np.sign(c - ref))
                ref = float(c)
                pos = (
                    float(self.angle_deg(c))
                    - last_dir * self.settle_bias_deg
                    + rng.normal(0.0, self.settle_std_deg)
                )
            real[i] = pos + rng.normal(0.0, self.jitter_std_deg)
        return real


TILT_SERVO = ServoModel()
ROLL_SERVO = ServoModel(offset_ticks=3925.0)
# Fig. 4.2 right rolls the laser to +-90 deg, which the thesis' 3475-4375 ticks (51.75 deg)
# cannot reach. Ours: a 180-degree hobby servo over the firmware's whole 1.0-2.5 ms
# (1843-4608 ticks, its hard limits), its zero in the middle: 15.35 ticks a degree, +-90 deg
# (the thesis names no servo for that scan). The simulated head rolls with it for roll90
# and pans with it for pan.
WIDE_SERVO = ServoModel(ticks_per_degree=15.35, offset_ticks=3226.0, pwm_min=1843, pwm_max=4608)

# the roll joint's servo by the name a robot file or --roll-servo gives (names.ROLL_SERVO_NAMES)
ROLL_SERVOS = {"thesis": ROLL_SERVO, "wide": WIDE_SERVO}
assert tuple(ROLL_SERVOS) == ROLL_SERVO_NAMES
# the firmware's limits at power-up (firmware/servo.c, limit_lo / limit_hi: thesis 4.2)
FIRMWARE_LIMITS = (3475, 4375)


def roll_servo(name: str) -> ServoModel:
    """The roll servo named ``name`` (``thesis`` or ``wide``)."""
    from .errors import InputError

    if name not in ROLL_SERVOS:
        raise InputError("--roll-servo", f"unknown servo {name!r} ({', '.join(ROLL_SERVOS)})")
    return ROLL_SERVOS[name]


def plan_servos(plan: str | None) -> tuple[ServoModel, ServoModel]:
    """The simulated head's servos (first joint, tilt) for a plan: the wide one for the
    plans that need more than the thesis' range (roll90, pan), the thesis' otherwise."""
    return (WIDE_SERVO if plan in ("roll90", "pan") else ROLL_SERVO, TILT_SERVO)


def check_reach(plan_deg, models, names, *, clip: bool = False, hint: str | None = "--clip"):
    """``plan_deg`` [S, J] against each joint's reach (``models``' ``reach_deg``): a plan
    that leaves it is refused in one line naming the joint, the angle and the reach, or,
    with ``clip``, clipped. Returns the plan and what was clipped (None: nothing)."""
    from .errors import InputError

    plan = np.asarray(plan_deg, float)
    clipped = []
    out = plan.copy()
    for j, (model, name) in enumerate(zip(models, names)):
        lo, hi = model.reach_deg
        col = plan[:, j]
        outside = (col < lo - 1e-9) | (col > hi + 1e-9)
        if not outside.any():
            continue
        worst = float(col[outside][np.argmax(np.abs(col[outside]))])
        if not clip:
            wider = name == "roll" and model.reach_deg[1] < WIDE_SERVO.reach_deg[1]
            raise InputError(
                "--plan",
                f"{name} at {worst:g} deg is outside its reach {lo:.1f} .. {hi:.1f} deg "
                f"({model.pwm_min}-{model.pwm_max} ticks)"
                + (f"; {hint} clips the plan to it" if hint else "")
                + ("; a wide roll servo reaches +-90 (--roll-servo wide)" if wider else ""),
            )
        out[:, j] = np.clip(col, lo, hi)
        clipped.append(f"{name} {int(outside.sum())} of {len(col)} angles to {lo:.1f} .. {hi:.1f}")
    return out, ("clipped: " + "; ".join(clipped)) if clipped else None


_PP = "datasheet: URG-04LX, as its SCIP 2.0 PP reports (steps 44-725, front 384, 1024 a turn)"


@sourced(
    {
        "n_beams": _PP,
        "angle_min": _PP,
        "angle_increment": _PP,
        "range_min": "datasheet: URG-04LX, 20 mm (PP's DMIN)",
        "range_max": "datasheet: URG-04LX, 5600 mm (PP's DMAX)",
        "noise_near": "datasheet: URG-04LX, +-10 mm up to 1 m",
        "noise_rel": "datasheet: URG-04LX, 1 % of the range beyond 1 m",
        "mixed_pixel_jump": "ours: a range jump that mixes two surfaces (not measured)",
        "mixed_pixel_rate": "ours: how often a jump's beam reads a mix (not measured)",
        "outlier_rate": "ours: rare wild readings (not measured)",
    }
)
class LaserModel(BaseModel):
    """A 2-D laser scanner. Defaults: Hokuyo URG-04LX (SCIP 2.0 ``PP``: steps 44-725, front
    step 384, 1024 steps per turn, 20-5600 mm)."""

    model_config = ConfigDict(frozen=True)

    n_beams: int = Field(682, description="beams per scan")
    angle_min: float = Field(-340 * 2 * np.pi / 1024, description="first beam, rad")
    angle_increment: float = Field(2 * np.pi / 1024, description="beam step, rad (0.352 deg)")
    range_min: float = Field(0.02, description="m")
    range_max: float = Field(5.6, description="m")
    noise_near: float = Field(0.010, description="range noise std up to 1 m, m")
    noise_rel: float = Field(0.01, description="range noise std beyond 1 m, share of range")
    mixed_pixel_jump: float = Field(0.15, description="range jump between beams that mixes, m")
    mixed_pixel_rate: float = Field(0.3, description="share of jump beams that read a mix")
    outlier_rate: float = Field(0.0005, description="share of readings that are random")

    @property
    def beam_angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(self.n_beams)


HOKUYO_URG04LX = LaserModel()


_ADXL = "datasheet: ADXL335 (ratiometric: "


@sourced(
    {
        "zero_g": _ADXL + "0 g at half the supply, 1.5 V of 3 V, typ.)",
        "per_g": _ADXL + "300 mV/g at 3 V, a tenth of the supply a g, typ.)",
        "adc_counts": "datasheet: ATmega8 / ATmega328P ADC, ADC = Vin 1024 / Vref (10 bits)",
        "samples": "ours: the firmware sums 16 conversions an axis (firmware/servo.c)",
        "noise_g": "ours: the simulated reading's spread a conversion (the datasheet's "
        "300 ug/sqrt(Hz) over its 50 Hz filter, and a count of the ADC's)",
    }
)
class AccelerometerModel(BaseModel):
    """The attitude sensor of thesis A.1.2 as the board's firmware reads it: a 3-axis analog
    accelerometer (an ADXL335-class part, its supply on AREF) on ADC0-2, each axis the sum of
    ``samples`` conversions. Mounted with its x forward, y left and z up (the robot's frame):
    at rest it reads +1 g up, the reaction to gravity."""

    model_config = ConfigDict(frozen=True)

    zero_g: float = Field(0.5, description="output at 0 g, share of the supply")
    per_g: float = Field(0.1, description="sensitivity, share of the supply per g")
    adc_counts: int = Field(1024, description="ADC steps over the reference")
    samples: int = Field(16, ge=1, description="conversions summed per axis")
    noise_g: float = Field(0.004, ge=0, description="spread of one conversion, g")

    def to_g(self, sums) -> np.ndarray:
        """The firmware's ``A x y z`` sums as accelerations (g, robot frame). A conversion
        reads k for inputs from k to k + 1 steps (the datasheet's transfer): half a step is
        added back, else the three axes' bias turns gravity by 0.4 deg."""
        share = (np.asarray(sums, np.float64) / self.samples + 0.5) / self.adc_counts
        return (share - self.zero_g) / self.per_g

    def to_sums(self, accel_g, rng: np.random.Generator | None = None) -> np.ndarray:
        """What the firmware answers for an acceleration (g): each conversion
        ``floor(Vin 1024 / Vref)`` of the sensor's output, noise where ``rng`` is given,
        clipped to the ADC's range, summed."""
        a = np.asarray(accel_g, np.float64)
        share = self.zero_g + self.per_g * np.repeat(a[..., None], self.samples, axis=-1)
        if rng is not None:
            share = share + self.per_g * self.noise_g * rng.standard_normal(share.shape)
        counts = np.clip(np.floor(share * self.adc_counts), 0, self.adc_counts - 1)
        return counts.sum(axis=-1).astype(np.int64)


ADXL335 = AccelerometerModel()


def scan_plan(kind: str = "nod", n_scans: int | None = None) -> np.ndarray:
    """Joint angles ``[S, 2]`` in degrees, chain order (roll, tilt) or (pan, tilt).

    ``nod``: tilt 0 -> 44 deg, roll 0 (the default; the thesis' Fig. 4.1 shows a nod but gives
    neither its range nor its scans: ours); ``roll``: roll -25 ->
    +25 deg at 30 deg tilt (Fig. 4.2 left); ``roll90``: the roll at +90 deg with the tilt
    swept 0 -> 44 deg, then at -90 deg swept back (Fig. 4.2 right: "gamma = +-90"; the
    tilt's range ours, within its servo's reach); ``pan``: pan -60 -> +60 deg at 25 deg
    tilt (pan-tilt mount).
    """
    if kind == "nod":
        n = n_scans or 86
        return np.stack([np.zeros(n), np.linspace(0.0, 44.0, n)], axis=1)
    if kind == "roll":
        n = n_scans or 101
        return np.stack([np.linspace(-25.0, 25.0, n), np.full(n, 30.0)], axis=1)
    if kind == "roll90":
        n = n_scans or 90
        half = (n + 1) // 2
        tilt = np.r_[np.linspace(0.0, 44.0, half), np.linspace(44.0, 0.0, n - half)]
        return np.stack([np.r_[np.full(half, 90.0), np.full(n - half, -90.0)], tilt], axis=1)
    if kind == "pan":
        n = n_scans or 121
        return np.stack([np.linspace(-60.0, 60.0, n), np.full(n, 25.0)], axis=1)
    raise ValueError(f"unknown scan plan {kind!r} (nod, roll, roll90, pan)")

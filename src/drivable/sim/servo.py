"""A hobby servo commanded in PWM ticks (thesis 3.3.1, 4.2).

Linear ticks per angle (eq. 3.5), a dead band (the servo moves only when the command differs
from the one it last moved to by ``deadband_ticks``, thesis 4.2.2 and Fig. 4.4), a settling
error that depends on the direction of approach, and jitter while it stands (thesis 4.2.3:
0.0918 deg still, 0.1470 deg from a fixed start, 0.2497 deg from random starts).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..calibration import PWM_CLOCK_HZ, pwm_to_seconds  # noqa: F401 - part of this module's API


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
        """Command for an angle, ``p = m alpha + b`` (eq. 3.5), rounded and clipped to range."""
        p = np.rint(self.ticks_per_degree * np.asarray(angle_deg, float) + self.offset_ticks)
        return np.clip(p, self.pwm_min, self.pwm_max).astype(np.int64)

    def angle_deg(self, ticks) -> np.ndarray:
        """The angle a command asks for, ``alpha = (p - b) / m`` (eq. 3.5 inverted)."""
        return (np.asarray(ticks, float) - self.offset_ticks) / self.ticks_per_degree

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


class LiveServo:
    """One servo moving in time, for the simulated devices: :meth:`command` at a moment,
    :meth:`angle_at` any later moment (deg). The same dead band, bias, settling spread and
    jitter as :meth:`ServoModel.run`; between, it turns at ``speed_deg_s``."""

    def __init__(self, model: ServoModel, rng: np.random.Generator, ticks: int | None = None):
        self.model = model
        self.rng = rng
        self.ref = int(model.ticks(0.0) if ticks is None else ticks)  # the command it moved to
        self._from = self._to = float(model.angle_deg(self.ref))
        self._t0 = self._t1 = 0.0

    def command(self, ticks: int, now: float) -> float:
        """Command ``ticks`` at time ``now`` (s); returns when it will stand (s)."""
        if abs(ticks - self.ref) < self.model.deadband_ticks:
            return max(now, self._t1)
        direction = float(np.sign(ticks - self.ref))
        start = self._position(now)
        self.ref = int(ticks)
        self._to = (
            float(self.model.angle_deg(ticks))
            - direction * self.model.settle_bias_deg
            + self.rng.normal(0.0, self.model.settle_std_deg)
        )
        self._from, self._t0 = start, now
        self._t1 = now + float(self.model.settle_time(self._to - start))
        return self._t1

    def _position(self, t: float) -> float:
        if t >= self._t1 or self._t1 <= self._t0:
            return self._to
        turn = abs(self._to - self._from) / self.model.speed_deg_s
        share = min((t - self._t0) / turn, 1.0) if turn > 0 else 1.0
        return self._from + share * (self._to - self._from)

    def angle_at(self, t: float) -> float:
        """The real angle at ``t`` (deg): where the turn has got to, plus the jitter."""
        return self._position(t) + self.rng.normal(0.0, self.model.jitter_std_deg)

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

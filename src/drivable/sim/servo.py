"""A hobby servo commanded in PWM ticks (thesis 3.3.1, 4.2).

Linear ticks per angle (eq. 3.5), a dead band (the servo moves only when the command differs
from the one it last moved to by ``deadband_ticks``, thesis 4.2.2 and Fig. 4.4), a settling
error that depends on the direction of approach, and jitter while it stands (thesis 4.2.3:
0.0918 deg still, 0.1470 deg from a fixed start, 0.2497 deg from random starts).
"""

from __future__ import annotations

import numpy as np

from ..hardware import ServoModel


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

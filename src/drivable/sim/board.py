"""The thesis' servo board simulated on a pseudo-terminal: the protocol of
``firmware/servo.c`` (``firmware/README.md``) in front of :class:`SimulatedServos`, so that
``drivable scan --servo PORT`` drives simulated servos as it drives the real board."""

from __future__ import annotations

import time

import numpy as np

from ..devices.servo import ServoController, ServoError, frame
from ..hardware import (
    ADXL335,
    FIRMWARE_LIMITS,
    ROLL_SERVO,
    TILT_SERVO,
    AccelerometerModel,
    ServoModel,
)
from .pty import PtyPeer
from .servo import LiveServo


class SimulatedServos(ServoController):
    """Servos in this process with the thesis' behaviour: each channel a
    :class:`~drivable.sim.servo.LiveServo` (roll, then tilt by default). ``clock`` gives the
    time (``time.monotonic``); :meth:`angles_deg` the real angles now."""

    def __init__(
        self,
        models: tuple[ServoModel, ...] = (ROLL_SERVO, TILT_SERVO),
        *,
        seed: int = 0,
        clock=time.monotonic,
        start_deg: tuple[float, ...] | None = None,
        name: str = "simulated servos",
    ):
        rng = np.random.default_rng(seed)
        start = start_deg or (0.0,) * len(models)
        self.models = models
        self.servos = [LiveServo(m, rng, int(m.ticks(a))) for m, a in zip(models, start)]
        self.channels = len(models)
        self.clock = clock
        self.name = name
        self.commands = [int(m.ticks(a)) for m, a in zip(models, start)]

    def set_ticks(self, channel: int, ticks: int) -> None:
        self._check_channel(channel)
        m = self.models[channel]
        if not m.pwm_min <= ticks <= m.pwm_max:
            raise ServoError(self.name, f"{ticks} ticks is outside {m.pwm_min}-{m.pwm_max}")
        self.command(channel, ticks)

    def command(self, channel: int, ticks: int) -> float:
        """Move a channel without the range check (a board's own limits apply); returns when
        it will stand (the clock's seconds)."""
        self.commands[channel] = int(ticks)
        return self.servos[channel].command(int(ticks), self.clock())

    def get_ticks(self, channel: int) -> int:
        self._check_channel(channel)
        return self.commands[channel]

    def angles_deg(self, t: float | None = None) -> np.ndarray:
        now = self.clock() if t is None else t
        return np.array([s.angle_at(now) for s in self.servos])


HARD_MIN, HARD_MAX = 1843, 4608  # 1.0-2.5 ms, as the firmware allows


class SimulatedBoard(PtyPeer):
    """Serves the board's protocol for ``servos`` (channel 0 roll, 1 tilt) until
    :meth:`close`; the firmware's limits 3475-4375 ticks. Its accelerometer (``A``) reads
    ``up()``, the reaction to gravity in the robot's frame (g; level: 0 0 1), through
    ``accelerometer``'s scale and noise."""

    def __init__(
        self,
        servos: SimulatedServos,
        *,
        mcu: str = "atmega8",
        up=None,
        accelerometer: AccelerometerModel = ADXL335,
        seed: int = 0,
    ):
        self.servos = servos
        self.mcu = mcu
        self.up = up if up is not None else (lambda: np.array([0.0, 0.0, 1.0]))
        self.accelerometer = accelerometer
        self.accel_rng = np.random.default_rng(seed + 7)
        self.limits = [list(FIRMWARE_LIMITS) for _ in range(servos.channels)]
        self.pulse = [0] * servos.channels  # 0: no pulse sent yet
        super().__init__()
        self.start_serving()

    def _reply(self, body: str) -> None:
        self._write(frame(body))

    def reset(self) -> None:
        """A reset (power dip, watchdog): every channel sends no pulse until its next ``S``
        and the limits are the power-up ones again, as the firmware's after power-up; the
        servos hold where they are."""
        self.pulse = [0] * self.servos.channels
        self.limits = [list(FIRMWARE_LIMITS) for _ in range(self.servos.channels)]
        self.resets = getattr(self, "resets", 0) + 1

    def _answer(self, line: bytes) -> None:
        if not line:
            return
        if len(line) > 31:
            return self._reply("E 5")
        text = line.decode("ascii", "replace")
        body, star, _ = text.rpartition("*")
        if not star or frame(body).rstrip(b"\n") != line:
            return self._reply("E 1")
        cmd, args = body[:1], body[1:].split()
        if body[1:2] not in ("", " ") or not all(a.isdigit() for a in args):
            return self._reply("E 3")
        v = [int(a) for a in args]
        if cmd == "V" and not v:
            return self._reply(f"V 2 drivable-servo {self.mcu}")
        if cmd == "A" and not v:
            x, y, z = self.accelerometer.to_sums(self.up(), self.accel_rng)
            return self._reply(f"A {x} {y} {z}")
        if cmd not in "SGL" or not cmd:
            return self._reply("E 2")
        if not v or v[0] >= self.servos.channels:
            return self._reply("E 3")
        c = v[0]
        lo, hi = self.limits[c]
        if cmd == "S" and len(v) == 2:
            if not lo <= v[1] <= hi:
                return self._reply("E 4")
            self.pulse[c] = v[1]
            self.servos.command(c, v[1])
            return self._reply(f"S {c} {v[1]}")
        if cmd == "G" and len(v) == 1:
            return self._reply(f"G {c} {self.pulse[c]}")
        if cmd == "L" and len(v) in (1, 3):
            if len(v) == 3:
                now = self.pulse[c]
                if not HARD_MIN <= v[1] <= v[2] <= HARD_MAX or (now and not v[1] <= now <= v[2]):
                    return self._reply("E 4")
                self.limits[c] = [v[1], v[2]]
            return self._reply(f"L {c} {self.limits[c][0]} {self.limits[c][1]}")
        return self._reply("E 3")

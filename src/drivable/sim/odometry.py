"""A robot's wheel odometry simulated on a pty: the line protocol of
:mod:`drivable.devices.odometry` (``O t x y yaw``), 20 times a second, of a robot that drives
through the scene while its laser nods. What it says drifts as wheel odometry does: the
distance off by ``distance_error`` of it, the heading by ``yaw_deg_per_m`` per metre (each
sign drawn once from the seed)."""

from __future__ import annotations

import threading
import time

import numpy as np

from .pty import PtyPeer
from .scanner import drive_along

RATE_HZ = 20.0


class Drive:
    """A robot leaving ``start`` (x, y, yaw) at ``speed`` m/s, turning at ``yaw_rate``
    rad/s, from ``t0`` on ``clock``: :meth:`true_pose` and what its odometry believes."""

    def __init__(self, speed, yaw_rate=0.0, *, start=(0.0, 0.0, 0.0), seed=0,
                 distance_error=0.01, yaw_deg_per_m=0.5, clock=time.monotonic):  # fmt: skip
        rng = np.random.default_rng(seed + 7)
        self.speed, self.yaw_rate, self.start, self.clock = speed, yaw_rate, start, clock
        self.t0 = clock()
        # a scale error on the distance and a drift per metre: a drive at a slightly other
        # speed and turn (wheel odometry's errors, integrated)
        self.believed_speed = speed * (1.0 + distance_error * rng.choice([-1.0, 1.0]))
        drift = np.radians(yaw_deg_per_m) * rng.choice([-1.0, 1.0])
        self.believed_turn = yaw_rate + drift * speed

    def true_pose(self, t: float | None = None) -> np.ndarray:
        since = (self.clock() if t is None else t) - self.t0
        return drive_along(self.start, self.speed, [since], self.yaw_rate)[0]

    def believed_pose(self, t: float) -> np.ndarray:
        return drive_along(self.start, self.believed_speed, [t - self.t0], self.believed_turn)[0]


class SimulatedOdometry(PtyPeer):
    """Sends the drive's odometry on a pty until :meth:`close`; its ``t`` is this host's
    monotonic clock less a second (a sender's clock is not the host's)."""

    def __init__(self, drive: Drive, rate_hz: float = RATE_HZ):
        super().__init__()
        self.drive, self.period = drive, 1.0 / rate_hz
        self.sent = 0
        self.start_serving()
        self._ticker = threading.Thread(target=self._send, daemon=True)
        self._ticker.start()

    def _send(self) -> None:
        while not self._closed:
            now = self.drive.clock()
            x, y, yaw = self.drive.believed_pose(now)
            self._write(f"O {now - 1.0:.6f} {x:.6f} {y:.6f} {yaw:.6f}\n".encode())
            self.sent += 1
            time.sleep(self.period)

    def _answer(self, line: bytes) -> None:
        pass  # odometry only talks

"""Wheel odometry over a serial line, for a robot with no ROS: one line a pose,

    O <t> <x> <y> <yaw>\\n

``t`` in seconds on the sender's own clock, ``x``, ``y`` in metres and ``yaw`` in radians in
the odometry frame (REP 105's ``odom``; the robot's start at the origin). Other lines are
skipped. Each pose is put on the host's clock by the offset of the line that came soonest
after its time (the smallest ``arrival - t`` seen, as the laser's clock is put on the host's
by its ``TM`` replies), so that a scan's host time finds the robot's pose then.
"""

from __future__ import annotations

import collections
import contextlib
import math
import threading
import time

import numpy as np

from ..errors import InputError

KEEP_S = 30.0  # poses kept: a sweep of 86 scans at 0.1 s, many times over


def parse_line(line: bytes):
    """``(t, x, y, yaw)`` of an ``O`` line, or None for any other line or a bad one."""
    parts = line.strip().split()
    if len(parts) != 5 or parts[0] != b"O":
        return None
    try:
        values = tuple(float(v) for v in parts[1:])
    except ValueError:
        return None
    return values if all(math.isfinite(v) for v in values) else None


class OdometryReader:
    """Reads an odometry port in a thread of its own; :meth:`poses_at` the robot's poses
    ``[N, 7]`` at host times (None where the poses held do not cover them)."""

    def __init__(self, port, name: str, *, clock=time.monotonic):
        self.port, self.name, self.clock = port, name, clock
        self.offset = math.inf  # host time - sender time, the smallest seen
        self.samples: collections.deque = collections.deque()  # (sender t, x, y, yaw)
        self.lines = self.skipped = 0
        self.error: str | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name=f"odometry {name}", daemon=True)
        self._thread.start()

    @classmethod
    def open(cls, path: str, baudrate: int = 115200) -> OdometryReader:
        try:
            import serial
        except ImportError:
            raise InputError(
                path, "odometry needs pyserial: pip install 'drivable[devices]'"
            ) from None
        try:
            port = serial.Serial(path, baudrate=baudrate, timeout=0.1)
        except (OSError, ValueError) as exc:
            raise InputError(path, f"cannot open the odometry port ({exc})") from None
        return cls(port, path)

    def _read(self) -> None:
        buf = b""
        while not self._stop.is_set():
            try:
                chunk = self.port.read(4096)
            except (OSError, ValueError, TypeError) as exc:  # the port gone
                self.error = f"the odometry port failed ({exc})"
                return
            arrival = self.clock()
            buf += chunk or b""
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                pose = parse_line(line)
                if pose is None:
                    self.skipped += 1
                    continue
                with self._lock:
                    self.lines += 1
                    self.offset = min(self.offset, arrival - pose[0])
                    self.samples.append(pose)
                    while self.samples and self.samples[0][0] < pose[0] - KEEP_S:
                        self.samples.popleft()

    def newest(self) -> tuple[float, float, float] | None:
        with self._lock:
            return None if not self.samples else tuple(self.samples[-1][1:])

    def forward_speed(self, window_s: float = 0.5) -> float:
        """The robot's speed along its heading over the last ``window_s`` (m/s; backwards
        negative; 0 with fewer than two poses in it)."""
        with self._lock:
            if len(self.samples) < 2:
                return 0.0
            arr = np.array(self.samples)
        recent = arr[arr[:, 0] >= arr[-1, 0] - window_s]
        if len(recent) < 2 or recent[-1, 0] <= recent[0, 0]:
            return 0.0
        step = recent[-1, 1:3] - recent[0, 1:3]
        heading = np.array([np.cos(recent[-1, 3]), np.sin(recent[-1, 3])])
        return float(step @ heading / (recent[-1, 0] - recent[0, 0]))

    def poses_at(self, host_times) -> np.ndarray | None:
        from ..trajectory import Trajectory, planar_poses

        with self._lock:
            if len(self.samples) < 2:
                return None
            arr = np.array(self.samples)
            offset = self.offset
        trajectory = Trajectory(arr[:, 0] + offset, planar_poses(arr[:, 1:]), slack=0.05)
        times = np.asarray(host_times, float)
        return trajectory.at(times) if trajectory.covers(times).all() else None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        with contextlib.suppress(Exception):  # closing what may be gone already
            self.port.close()

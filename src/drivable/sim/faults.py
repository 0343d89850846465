"""Faults for the simulated sensor head, so that the live robot is tested against what real
hardware does: a laser that drops, delays or damages replies, answers busy, or is unplugged
and plugged in again, and a servo board that resets.

``--faults SPEC`` (``drivable simulate device``, ``drivable run --simulate``, the robot file's
``[laser] faults``) is a comma-separated list of ``KIND=VALUE``:

- ``drop=P``: a scan's reply is not sent, with probability ``P`` per scan (a ``GD``/``GS``
  or one scan of an ``MD``/``MS`` stream);
- ``delay=P:D``: a scan's reply comes ``D`` seconds late, with probability ``P``;
- ``damage=P``: a byte of a scan's data is changed (its checksum fails), probability ``P``
  (streamed scans too);
- ``busy=P``: a scan is answered with status ``0E`` (not ``00``), probability ``P``; a
  streamed one with ``50`` (hardware trouble), then ``98`` before the next (C-42-03320B p. 11);
- ``close=T:D``: every ``T`` seconds the laser's port goes away for ``D`` seconds (the cable
  pulled, then plugged in again at the same path);
- ``stall=N:D``: after every ``N``-th scan the laser answers nothing for ``D`` seconds
  (a stream pauses), then goes on as before;
- ``reset=T``: every ``T`` seconds the servo board resets (its channels send no pulse
  until their next ``S``, as the firmware does after power-up);
- ``seed=N``: the random draws' seed.

Example: ``drop=0.05,delay=0.05:0.5,close=20:3,reset=15``.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError


@dataclass
class Faults:
    drop: float = 0.0
    delay: float = 0.0
    delay_s: float = 0.0
    damage: float = 0.0
    busy: float = 0.0
    close_every: float | None = None
    close_for: float = 0.0
    reset_every: float | None = None
    stall_after: int = 0
    stall_s: float = 0.0
    seed: int = 0
    injected: dict = field(default_factory=dict)  # kind -> how many were injected

    def __post_init__(self):
        self._rng = np.random.default_rng(self.seed)
        self._lock = threading.Lock()

    def draw(self, kind: str) -> bool:
        """Whether a scan gets the fault ``kind`` (its probability), counted."""
        p = getattr(self, kind)
        with self._lock:
            hit = p > 0 and self._rng.random() < p
            if hit:
                self.count(kind)
        return hit

    def count(self, kind: str) -> None:
        self.injected[kind] = self.injected.get(kind, 0) + 1


def _number(text: str, source, kind: str, lo: float, hi: float) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not lo <= value <= hi:
        raise InputError(source, f"{kind}: {text!r} is not a number in [{lo:g}, {hi:g}]")
    return value


def parse_faults(text: str | None, source: object = "--faults") -> Faults:
    """The faults of a SPEC (see the module's text); one :class:`InputError` for a bad one."""
    faults = Faults()
    if not text:
        return faults
    for item in str(text).split(","):
        kind, eq, value = item.strip().partition("=")
        if not eq:
            raise InputError(source, f"{item.strip()!r} is not KIND=VALUE (see --help)")
        parts = value.split(":")
        if kind in ("drop", "damage", "busy") and len(parts) == 1:
            setattr(faults, kind, _number(parts[0], source, kind, 0, 1))
        elif kind == "delay" and len(parts) == 2:
            faults.delay = _number(parts[0], source, kind, 0, 1)
            faults.delay_s = _number(parts[1], source, kind, 0, 60)
        elif kind == "close" and len(parts) == 2:
            faults.close_every = _number(parts[0], source, kind, 0.1, 86400)
            faults.close_for = _number(parts[1], source, kind, 0, 3600)
        elif kind == "stall" and len(parts) == 2:
            faults.stall_after = int(_number(parts[0], source, kind, 1, 1e6))
            faults.stall_s = _number(parts[1], source, kind, 0, 3600)
        elif kind == "reset" and len(parts) == 1:
            faults.reset_every = _number(parts[0], source, kind, 0.1, 86400)
        elif kind == "seed" and len(parts) == 1 and parts[0].isdigit():
            faults.seed = int(parts[0])
        else:
            raise InputError(
                source,
                f"unknown fault {item.strip()!r} (drop=P, delay=P:S, damage=P, busy=P, "
                "close=EVERY:FOR, stall=N:S, reset=EVERY, seed=N)",
            )
    faults.__post_init__()
    return faults


class FaultSchedule:
    """The scheduled faults of a rig: the laser's port hung up every ``close_every`` seconds
    for ``close_for``, the board reset every ``reset_every``; in a thread until :meth:`stop`."""

    def __init__(self, faults: Faults, laser, board):
        self.faults, self.laser, self.board = faults, laser, board
        self._stop = threading.Event()
        self._threads = []
        self.outages: list[tuple[float, float]] = []  # (down, back up), time.monotonic
        if faults.close_every:
            self._threads.append(threading.Thread(target=self._closer, daemon=True))
        if faults.reset_every:
            self._threads.append(threading.Thread(target=self._resetter, daemon=True))
        for t in self._threads:
            t.start()

    def _closer(self) -> None:
        f = self.faults
        while not self._stop.wait(f.close_every):
            self.laser.hang_up()
            f.count("close")
            down = time.monotonic()
            if self._stop.wait(f.close_for):
                return
            self.laser.reopen()
            self.outages.append((down, time.monotonic()))

    def _resetter(self) -> None:
        while not self._stop.wait(self.faults.reset_every):
            self.board.reset()
            self.faults.count("reset")

    def stop(self) -> None:
        self._stop.set()

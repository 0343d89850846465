"""Devices (optional extra ``drivable[devices]``, pyserial): the Hokuyo URG-04LX over SCIP
2.0 (:mod:`.scip`), the servo controllers (:mod:`.servo`), directed scans and levelling
(:mod:`.directed`) and recording into sweeps (:mod:`.record`). The drivers import neither the
simulator nor the calibration fitter; the simulated laser and board that stand in for these
devices are in :mod:`drivable.sim`."""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class Laser(Protocol):
    """What the commands and the runtime use of a laser (:class:`.scip.Urg` is one): its
    scans and their timing, its recovery and its counters. A driver of another laser
    provides these and raises :class:`~drivable.errors.DeviceError` for every fault."""

    name: str
    parameters: dict  # SCIP's PP: AMIN, AMAX, AFRT, ARES, SCAN, DMIN, DMAX
    late: int  # replies used although they came late
    late_s: float  # a reply may come this much after the timeout and still be used
    retries: int  # scans taken again after a failure
    reconnects: int  # ports reopened
    patience_s: float  # how long a failing laser is recovered before its error counts

    @property
    def angle_increment(self) -> float: ...

    def step_angle(self, step): ...

    def beam_time(self, scan, step) -> float: ...

    def scan(self, first=None, last=None, cluster: int = 1, *, two_char: bool = False): ...

    def stream(self, count: int, first=None, last=None, cluster: int = 1, skip: int = 0): ...

    def after_failure(self, exc, failing=None): ...

    def quiet(self) -> None: ...

    def reopen(self) -> None: ...

    def close(self) -> None: ...


@runtime_checkable
class ServoBoard(Protocol):
    """What the commands and the runtime use of a servo controller
    (:class:`.servo.DrivableBoard`, :class:`.servo.Maestro`): a pulse per channel in ticks
    of the 1.8432 MHz timer (eq. 4.1), read back, the port reopened after a fault;
    :class:`~drivable.errors.DeviceError` (``ServoError``) for every fault."""

    name: str

    def set_ticks(self, channel: int, ticks: int) -> None: ...

    def get_ticks(self, channel: int) -> int: ...

    def reopen(self) -> None: ...

    def close(self) -> None: ...

"""Servo controllers behind one interface: pulse widths in PWM ticks of the thesis' timer
(1 843 200 ticks a second, eq. 4.1: ``t = p / 1 843 200 s``), in microseconds, or joint angles
through a calibration (eq. 3.5, ``p = m alpha + b``).

Two kinds:
- :class:`DrivableBoard`: the thesis' own controller, an ATmega8 (Crumb8-USB) or ATmega328P
  (Arduino Uno / Nano) running ``firmware/servo.c``; its line protocol is in ``firmware/README.md``.
- :class:`Maestro`: a Pololu Maestro, compact protocol (Set Target ``0x84`` and Get Position
  ``0x90``, both in quarter-microseconds).
Simulated servos with the thesis' behaviour, behind the same interface, are in
:mod:`drivable.sim.board`.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np

from ..errors import DeviceError, InputError
from ..hardware import (
    ADXL335,
    FIRMWARE_LIMITS,
    ROLL_SERVO,
    TICKS_PER_US,
    TILT_SERVO,
    AccelerometerModel,
    ServoModel,
)

KINDS = ("drivable", "maestro")


class ServoError(DeviceError):
    """The servo controller failed or answered out of protocol: one line naming the port."""


def _open_serial(path: str, baudrate: int, timeout: float):
    try:
        import serial
    except ImportError:
        raise InputError(path, "devices need pyserial: pip install 'drivable[devices]'") from None
    try:
        return serial.Serial(path, baudrate=baudrate, timeout=timeout)
    except (OSError, ValueError) as exc:
        raise ServoError(path, f"cannot open the servo controller's port ({exc})") from None


class ServoController:
    """Channels of pulse widths. Subclasses send :meth:`set_ticks` and read :meth:`get_ticks`."""

    name = "servos"
    channels = 2

    def set_ticks(self, channel: int, ticks: int) -> None:
        raise NotImplementedError

    def get_ticks(self, channel: int) -> int:
        raise NotImplementedError

    def set_us(self, channel: int, us: float) -> None:
        """A pulse of ``us`` microseconds (rounded to the nearest tick)."""
        self.set_ticks(channel, round(us * TICKS_PER_US))

    def get_us(self, channel: int) -> float:
        return self.get_ticks(channel) / TICKS_PER_US

    def close(self) -> None:
        pass

    def reopen(self) -> None:
        """The port closed and opened again and the handshake repeated, after a failure;
        a controller without a port of its own has nothing to reopen."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _check_channel(self, channel: int) -> None:
        if not 0 <= channel < self.channels:
            raise ServoError(self.name, f"no channel {channel} (0-{self.channels - 1})")


def frame(body: str) -> bytes:
    """A line of the board's protocol: ``BODY*HH\\n``, HH the byte sum of BODY mod 256 in
    upper-case hex."""
    return f"{body}*{sum(body.encode()) & 0xFF:02X}\n".encode()


class _Damaged(ServoError):
    """The board answered ``E 1``: the line it got was damaged on the way."""


BOARD_ERRORS = {
    "1": "a checksum it did not accept",
    "2": "an unknown command",
    "3": "bad arguments",
    "4": "a value outside its limits",
    "5": "a line too long",
}


class DrivableBoard(ServoController):
    """The thesis' controller running ``firmware/servo.c`` (115200 8N1), on a pyserial port or
    anything with ``write`` and ``readline``."""

    def __init__(self, port, *, name: str | None = None):
        self.port = port
        self.name = name or str(getattr(port, "port", "servo board"))
        self.firmware = ""
        self.resent = 0  # lines sent again after the board found them damaged
        # limits asked for beyond the firmware's power-up ones: a reset forgets them, so
        # every start (a reopen after a fault) sends them again
        self.wanted_limits: dict[int, tuple[int, int]] = {}

    @classmethod
    def open(cls, path: str, baudrate: int = 115200, timeout: float = 1.0) -> DrivableBoard:
        board = cls(_open_serial(path, baudrate, timeout), name=path)
        board._open_args = (path, baudrate, timeout)
        try:
            board.start()
        except BaseException:
            board.close()
            raise
        return board

    def reopen(self) -> None:
        args = getattr(self, "_open_args", None)
        if args is None:
            return
        with contextlib.suppress(Exception):
            self.port.close()
        self.port = _open_serial(*args)
        self.start()

    def start(self) -> str:
        """Flush what a reset left on the line, then ``V``: the firmware's name, checked."""
        try:  # a newline ends a half line a previous program left in the board
            self.port.write(b"\n")
            time.sleep(0.05)
            if hasattr(self.port, "reset_input_buffer"):
                self.port.reset_input_buffer()  # with the error that half line got
        except (OSError, ValueError) as exc:
            raise ServoError(self.name, f"the servo controller's port failed ({exc})") from None
        self.firmware = self._request("V", "V")
        if "drivable-servo" not in self.firmware:
            raise ServoError(self.name, f"not the drivable servo firmware ({self.firmware!r})")
        for channel, (lo, hi) in self.wanted_limits.items():
            self._apply_limits(channel, lo, hi)
        return self.firmware

    def close(self) -> None:
        self.port.close()

    def _request(self, body: str, tag: str, resends: int = 2) -> str:
        """Send a line, read the reply; a line the board got damaged (``E 1``, its checksum)
        is sent again, as the checksum is there for, up to ``resends`` times."""
        for _ in range(resends):
            try:
                return self._exchange(body, tag)
            except _Damaged:
                self.resent += 1
        return self._exchange(body, tag)

    def _exchange(self, body: str, tag: str) -> str:
        if not getattr(self.port, "is_open", True):
            raise ServoError(self.name, "the servo controller's port is closed (gone, not back)")
        try:
            self.port.write(frame(body))
            line = self.port.readline()
        except (OSError, ValueError) as exc:
            raise ServoError(self.name, f"the servo controller's port failed ({exc})") from None
        if not line.endswith(b"\n"):
            raise ServoError(self.name, "no answer from the servo controller in time")
        text = line.rstrip(b"\r\n").decode("ascii", "replace")
        reply, _, check = text.rpartition("*")
        if not reply or frame(reply).rstrip(b"\n") != text.encode():
            raise ServoError(self.name, f"a reply with a bad checksum ({text!r})")
        if reply == "E 1":
            raise _Damaged(self.name, f"the controller refused {body!r}: {BOARD_ERRORS['1']}")
        if reply.startswith("E "):
            why = BOARD_ERRORS.get(reply[2:], f"error {reply[2:]}")
            raise ServoError(self.name, f"the controller refused {body!r}: {why}")
        if reply.split(" ")[0] != tag:
            raise ServoError(self.name, f"{reply!r} in answer to {body!r}")
        return reply

    def _numbers(self, body: str, tag: str, count: int) -> list[int]:
        parts = self._request(body, tag).split(" ")[1:]
        try:
            values = [int(v) for v in parts]
        except ValueError:
            values = []
        if len(values) != count:
            raise ServoError(self.name, f"a reply to {body!r} without {count} numbers")
        return values

    def set_ticks(self, channel: int, ticks: int) -> None:
        self._check_channel(channel)
        self._numbers(f"S {channel} {int(ticks)}", "S", 2)

    def get_ticks(self, channel: int) -> int:
        self._check_channel(channel)
        return self._numbers(f"G {channel}", "G", 2)[1]

    def limits(self, channel: int) -> tuple[int, int]:
        self._check_channel(channel)
        lo, hi = self._numbers(f"L {channel}", "L", 3)[1:]
        return lo, hi

    def set_limits(self, channel: int, lo: int, hi: int) -> None:
        """The channel's limits (``L c lo hi``), read back; kept, and sent again whenever
        the board is started again (a reset brings back its power-up limits)."""
        self._check_channel(channel)
        self._apply_limits(channel, int(lo), int(hi))
        self.wanted_limits[channel] = (int(lo), int(hi))

    def _apply_limits(self, channel: int, lo: int, hi: int) -> None:
        got = self._numbers(f"L {channel} {lo} {hi}", "L", 3)[1:]
        if tuple(got) != (lo, hi):
            raise ServoError(self.name, f"channel {channel} kept limits {got}, not {lo}-{hi}")

    def accel_sums(self) -> list[int]:
        """``A``: the accelerometer on ADC0-2, each axis the sum of the firmware's
        conversions (protocol 2; a board flashed before it answers ``E 2``)."""
        try:
            return self._numbers("A", "A", 3)
        except ServoError as exc:
            if BOARD_ERRORS["2"] not in str(exc):
                raise
            raise ServoError(
                self.name,
                f"the board's firmware has no accelerometer command ({self.firmware or 'old'}): "
                "flash firmware/ of this drivable",
            ) from None

    def acceleration(self, model: AccelerometerModel = ADXL335):
        """The accelerometer's reading in g (robot frame; at rest it points up)."""
        return model.to_g(self.accel_sums())


class Maestro(ServoController):
    """A Pololu Maestro, compact protocol: Set Target ``0x84, channel, low 7 bits, high 7 bits``
    of the pulse in quarter-microseconds; Get Position ``0x90, channel`` answers two bytes,
    low first. A tick (0.543 us) is not a whole number of quarter-microseconds: a command is
    rounded to the nearest quarter, and read back as the nearest tick."""

    def __init__(self, port, *, channels: int = 6, name: str | None = None):
        self.port = port
        self.channels = channels
        self.name = name or str(getattr(port, "port", "Maestro"))

    @classmethod
    def open(cls, path: str, baudrate: int = 115200, timeout: float = 1.0, channels: int = 6):
        maestro = cls(_open_serial(path, baudrate, timeout), channels=channels, name=path)
        try:
            maestro.errors()  # Set Target has no answer: make sure a Maestro listens
        except BaseException:
            maestro.close()
            raise
        return maestro

    def errors(self) -> int:
        """Get Errors (``0xA1``): the Maestro's error bits, which the read clears."""
        self._write(bytes([0xA1]))
        reply = self._read2(
            "no Maestro answers Get Errors (not a Maestro, or not in USB dual port / UART mode?)"
        )
        return reply[0] | reply[1] << 8

    def _read2(self, silent: str) -> bytes:
        try:
            reply = self.port.read(2)
        except (OSError, ValueError) as exc:
            raise ServoError(self.name, f"the Maestro's port failed ({exc})") from None
        if len(reply) != 2:
            raise ServoError(self.name, silent)
        return reply

    def close(self) -> None:
        self.port.close()

    @staticmethod
    def quarter_us(ticks: int) -> int:
        return round(ticks * 4.0 / TICKS_PER_US)

    def set_ticks(self, channel: int, ticks: int) -> None:
        self._check_channel(channel)
        q = self.quarter_us(ticks)
        if not 0 <= q < 1 << 14:
            raise ServoError(self.name, f"{ticks} ticks is beyond the Maestro's range")
        self._write(bytes([0x84, channel, q & 0x7F, (q >> 7) & 0x7F]))

    def get_ticks(self, channel: int) -> int:
        self._check_channel(channel)
        self._write(bytes([0x90, channel]))
        reply = self._read2("no position from the Maestro in time")
        return round((reply[0] | reply[1] << 8) / 4.0 * TICKS_PER_US)

    def _write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except (OSError, ValueError) as exc:
            raise ServoError(self.name, f"the Maestro's port failed ({exc})") from None


class ServoJoint:
    """One joint of the mount on one channel: an angle (deg) through the joint's line
    ``p = m alpha + b`` (eq. 3.5, from a ``calib.json`` or a servo model), its dead band, and
    the servo's timing for the wait until it stands."""

    def __init__(self, controller: ServoController, channel: int, model: ServoModel):
        self.controller = controller
        self.channel = channel
        self.model = model

    @classmethod
    def calibrated(cls, controller, channel: int, calibration, timing: ServoModel):
        """The line and the dead band of a :class:`~drivable.calibration.ServoCalibration`
        (``drivable calibrate``'s JSON); the speed from ``timing``."""
        band = calibration.deadband_ticks
        model = timing.model_copy(
            update={
                "ticks_per_degree": calibration.ticks_per_degree,
                "offset_ticks": calibration.offset_ticks,
                "deadband_ticks": band if band else timing.deadband_ticks,
            }
        )
        return cls(controller, channel, model)

    def ticks(self, angle_deg: float) -> int:
        return int(self.model.ticks(angle_deg))

    def angle_deg(self, ticks: int) -> float:
        return float(self.model.angle_deg(ticks))


def roll_tilt_joints(
    controller: ServoController, calibrations=None, *, roll: ServoModel = ROLL_SERVO
) -> list[ServoJoint]:
    """The roll and tilt joints on channels 0 and 1: each through its ``calib.json`` (paths,
    roll then tilt) where given, else its servo's model (the thesis' 17.3913 ticks/deg;
    ``roll`` the roll joint's servo, e.g. :data:`~drivable.hardware.WIDE_SERVO`). A servo
    whose commands leave the firmware's power-up limits gets its own on the board (``L``)."""
    from ..calibration.files import check_calibration_axes, read_calibration

    models = (roll, TILT_SERVO)
    if not calibrations:
        joints = [ServoJoint(controller, k, m) for k, m in enumerate(models)]
    else:
        if len(calibrations) != len(models):
            raise InputError(calibrations[0], "one calib.json for each joint: roll, then tilt")
        cals = [read_calibration(c) for c in calibrations]
        check_calibration_axes(cals, calibrations, ("roll", "tilt"))
        joints = [
            ServoJoint.calibrated(controller, k, c, m) for k, (c, m) in enumerate(zip(cals, models))
        ]
    for joint in joints:
        joint_limits(joint)
    return joints


def joint_limits(joint: ServoJoint) -> None:
    """The board's limits for a joint whose servo reaches past the firmware's power-up ones
    (3475-4375 ticks): set with ``L``, read back, and sent again after a reset. A controller
    without limits of its own (a Maestro: its range is set in its own settings) is left."""
    lo, hi = int(joint.model.pwm_min), int(joint.model.pwm_max)
    if (lo, hi) == FIRMWARE_LIMITS or not hasattr(joint.controller, "set_limits"):
        return
    joint.controller.set_limits(joint.channel, lo, hi)


def open_controller(spec: str, *, baudrate: int = 115200, timeout: float = 1.0):
    """``PORT`` or ``PORT:KIND`` (``drivable``, the default, or ``maestro``)."""
    path, kind = spec, "drivable"
    head, sep, tail = spec.rpartition(":")
    if sep and tail in KINDS:
        path, kind = head, tail
    elif sep and tail and "/" not in tail and not tail.isdigit():
        raise InputError(spec, f"unknown servo controller kind {tail!r} ({', '.join(KINDS)})")
    if kind == "maestro":
        return Maestro.open(path, baudrate=baudrate, timeout=timeout)
    return DrivableBoard.open(path, baudrate=baudrate, timeout=timeout)


def board_attitude(controller, port: str):
    """The board's accelerometer (``A``), checked once: a board without it (another kind,
    or flashed before protocol 2) or a reading far from 1 g (none connected, or the robot
    not at rest) is one line naming the port."""
    read = getattr(controller, "acceleration", None)
    if read is None:
        raise InputError(port, "the attitude sensor is read by the drivable board (its A)")
    g = float(np.linalg.norm(read()))
    if not 0.7 <= g <= 1.3:
        raise InputError(
            port,
            f"the board's accelerometer reads {g:.2f} g, not about 1 g (none connected, or "
            "the robot not at rest?)",
        )
    return read

"""The Hokuyo URG-04LX over SCIP 2.0 (thesis appendix A: the ``ActiveLaserscannerModule``'s
laser), as Hokuyo documents the protocol.

A command is ASCII ending in a line feed. Every reply starts with the command echoed, then
a status line (two characters and a checksum; ``00`` is OK, ``99`` a scan of a stream),
then data lines, each at most 64 characters and a checksum, then an empty line. The
checksum of a line is ``(sum of its characters & 0x3F) + 0x30``. Values are 6 bits a
character plus 0x30: 3 characters (18 bits) a reading for ``GD``/``MD``, 2 (12 bits) for
``GS``/``MS``, 4 for a timestamp; a value may be split across the end of a line, so the
data lines are joined before decoding. Readings under 20 mm are error codes: invalid.

Which section of Hokuyo's specification (C-42-03320B, "Communication Protocol Specification
For SCIP2.0") each part follows:

- §2 switching a SCIP 1.1 sensor to SCIP 2.0 (``SCIP2.0``): :meth:`Urg.quiet`;
- §6 the 2-, 3- and 4-character encodings: :func:`encode`, :func:`decode`;
- §7 the communication format (echo, status and sum, data blocks of 64 characters and a
  sum, the empty line) and its checksum: :meth:`Urg._reply`, :func:`checksum`;
- §8.1 ``MD``/``MS``: the laser switches on by itself and off after the last scan asked
  for: :meth:`Urg.stream`;
- §8.2 ``GD``/``GS``: measure only with the laser on (status ``10`` otherwise):
  :meth:`Urg.scan` sends ``BM`` first where the laser is off, and again on a ``10``;
- §8.3 ``BM``: ``00`` on, ``02`` already on, ``01`` a laser malfunction:
  :meth:`Urg.switch_on`;
- §8.4 ``QT`` and §8.5 ``RS`` switch the laser off (``RS`` resets the timer too):
  :meth:`Urg.quiet`, :meth:`Urg.reset`;
- §8.6 ``TM``: the adjust mode switches the laser off and accepts no other command:
  :meth:`Urg.sync_time` leaves it (``TM2``) even when a ``TM1`` fails, and
  :meth:`Urg.quiet` sends ``TM2`` where ``QT`` gets no answer;
- §8.11 ``VV`` and §8.12 ``PP``: :meth:`Urg.start`;
- §9 the statuses of an invalid command (``0A``-``0I``): a one-line :class:`ScipError`.

A failed scan (a timeout, a damaged reply, a busy status, a port gone) is recovered here,
in the driver, for every command that uses it (:meth:`Urg.after_failure`).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

import numpy as np

from ..errors import DeviceError, InputError

ERROR_CODE_MM = 20  # readings under this are error codes (thesis 3.4.3)
LASER_OFF = b"10"  # GD/GS: "Laser is off" (C-42-03320B §8.2)
RESUMED = b"98"  # MD/MS: "resumption of process after confirming normal laser operation" (p. 11)
# §7: data lines of at most 64 characters and a sum; VV/PP lines are longer (a product
# name): a line past this, or a reply of more lines than a whole GD scan has (769 readings
# of 3 characters: 37 lines and the time stamp), is not SCIP 2.0's (ours, with margin)
MAX_LINE = 1024
MAX_REPLY_LINES = 128


class ScipError(DeviceError):
    """The laser answered something a SCIP 2.0 sensor does not: one line naming the port."""


def checksum(text: bytes) -> int:
    """A line's checksum character: ``(sum & 0x3F) + 0x30``."""
    return (sum(text) & 0x3F) + 0x30


def encode(values, chars: int) -> bytes:
    """Values as SCIP characters, ``chars`` (2, 3 or 4) each, 6 bits a character + 0x30."""
    out = bytearray()
    for v in np.asarray(values, np.int64):
        for k in range(chars - 1, -1, -1):
            out.append(((int(v) >> (6 * k)) & 0x3F) + 0x30)
    return bytes(out)


def decode(data: bytes, chars: int) -> np.ndarray:
    """SCIP characters back to values (``len(data)`` a multiple of ``chars``)."""
    raw = np.frombuffer(data, np.uint8).astype(np.int64) - 0x30
    if raw.size % chars or (raw < 0).any() or (raw > 0x3F).any():
        raise ValueError("not SCIP-encoded data")
    raw = raw.reshape(-1, chars)
    weights = 1 << (6 * np.arange(chars - 1, -1, -1))
    return raw @ weights


def data_lines(payload: bytes, width: int = 64) -> list[bytes]:
    """A payload cut into lines of at most ``width`` characters, each with its checksum."""
    return [
        payload[i : i + width] + bytes([checksum(payload[i : i + width])])
        for i in range(0, len(payload), width)
    ]


@dataclass
class Scan:
    """One scan: ``ranges`` in metres (NaN where an error code), the sensor's timestamp
    (ms, unwrapped) and the host time it maps to, and the steps it covers."""

    ranges: np.ndarray
    timestamp_ms: int
    host_time: float
    first_step: int
    last_step: int
    cluster: int


class Urg:
    """A URG-04LX on a serial port (pyserial), or anything with ``write``, ``readline`` and
    ``close``. Every read has a timeout: a silent or unplugged sensor is an error, never a
    hang."""

    def __init__(self, port, *, timeout: float = 1.0, name: str | None = None):
        self.port = port
        self.name = name or str(getattr(port, "port", "laser"))
        self.timeout = timeout
        self.parameters: dict[str, str] = {}
        self.version: dict[str, str] = {}
        self._last_raw_ms = None
        self._wraps = 0
        self._offset = None  # host seconds at sensor time 0
        self._anchor_ms = 0  # the sensor time of the TM sync
        self.clock_rate = 1.0  # host seconds per sensor second (drift), from the scans
        self.drift_min_span_s = 10.0  # scans spanning less than this leave the rate alone
        self._arrivals: list[tuple[int, float]] = []  # (sensor ms, host arrival s)
        self._buffer = bytearray()  # what the port gave beyond the last line
        self.late_s = 0.0  # a scan's reply may come this much after the timeout, and is used
        self.late = 0  # replies used although they came late
        # off at power-up and after QT, RS and TM0 (C-42-03320B §8.3-8.6); GD/GS need it on
        self.laser_on = False
        # recovery (after_failure): a failed scan is taken again up to scan_attempts times,
        # and for patience_s seconds more (a laser that stalls or is replugged comes back)
        self.scan_attempts = 3
        self.patience_s = 0.0
        self.retries = 0  # scans (or streams) taken again after a failure
        self.reconnects = 0  # ports reopened, the handshake repeated
        self.give_up = lambda: False  # a caller stopping: no more retries

    @classmethod
    def open(cls, path: str, baudrate: int = 115200, timeout: float = 1.0) -> Urg:
        try:
            import serial
        except ImportError:
            raise InputError(
                path, "devices need pyserial: pip install 'drivable[devices]'"
            ) from None
        try:
            port = serial.Serial(path, baudrate=baudrate, timeout=timeout)
        except (OSError, ValueError) as exc:  # serial.SerialException is an OSError
            raise ScipError(path, f"cannot open the laser's port ({exc})") from None
        urg = cls(port, timeout=timeout, name=path)
        urg._open_args = (path, baudrate, timeout)
        return urg

    def close(self) -> None:
        self.port.close()

    def reopen(self) -> None:
        """After a timeout, a damaged reply or a closed port: the port closed and opened
        again (a USB laser unplugged comes back at its path), and the SCIP 2.0 handshake
        repeated (``QT``, ``SCIP2.0`` where needed, ``VV``, ``PP``, ``TM``)."""
        args = getattr(self, "_open_args", None)
        if args is None:
            raise ScipError(self.name, "this laser was not opened by its path; cannot reopen it")
        with contextlib.suppress(Exception):
            self.port.close()
        fresh = Urg.open(*args)
        self.port, self._buffer = fresh.port, bytearray()
        self.laser_on = False  # a replugged USB laser powered up again: off (§8.3)
        self.start()

    # ------------------------------------------------------------------ the wire

    def _readline(self) -> bytes:
        # pyserial's readline reads a byte a call (2 kB a scan); take what has arrived at once
        if not hasattr(self.port, "in_waiting"):
            line = self.port.readline()
            if len(line) > MAX_LINE:
                raise ScipError(self.name, f"a line of {len(line)} characters (not SCIP 2.0's)")
            return line
        buf = self._buffer
        # a device that trickles bytes without a line feed: each read returns, so the
        # port's timeout never passes; the line as a whole has one too
        deadline = time.monotonic() + max(5.0, 3 * self.timeout)  # generous: a busy host
        while (end := buf.find(b"\n")) < 0:
            if len(buf) > MAX_LINE:
                buf.clear()
                raise ScipError(
                    self.name, f"more than {MAX_LINE} characters without a line's end "
                    "(not a SCIP 2.0 sensor?)",
                )  # fmt: skip
            if time.monotonic() > deadline:
                return b""  # as a timeout: what came stays for a late rest
            chunk = self.port.read(max(1, self.port.in_waiting))
            if not chunk:  # the port's timeout passed: what came stays for a late rest
                return b""
            buf += chunk
        line = bytes(buf[: end + 1])
        del buf[: end + 1]
        return line

    def _line(self) -> bytes:
        if not getattr(self.port, "is_open", True):  # pyserial's in_waiting fails on None
            raise ScipError(self.name, "the laser's port is closed (gone, and not back yet)")
        try:
            line = self._readline()
        except ScipError:
            raise
        except (OSError, ValueError) as exc:
            raise ScipError(self.name, f"the laser's port failed ({exc})") from None
        if not line.endswith(b"\n"):
            raise ScipError(
                self.name, "no answer from the laser in time (unplugged, or not a SCIP 2.0 sensor?)"
            )
        return line[:-1].rstrip(b"\r")

    def _send(self, command: bytes) -> None:
        if not getattr(self.port, "is_open", True):
            raise ScipError(self.name, "the laser's port is closed (gone, and not back yet)")
        try:
            self.port.write(command + b"\n")
        except (OSError, ValueError) as exc:
            raise ScipError(self.name, f"the laser's port failed ({exc})") from None

    def _reply(self, command: bytes, ok=(b"00",), late_s: float = 0.0) -> tuple[bytes, list[bytes]]:
        """The status and data lines of a reply to ``command`` (echo checked). ``late_s``:
        a reply that has not begun within the timeout is waited for that much longer, and
        used when it comes whole (a busy sensor or bus is late, not wrong)."""
        try:
            echo = self._line()
        except ScipError:
            if late_s <= 0:
                raise
            deadline = time.monotonic() + late_s
            while True:
                try:
                    echo = self._line()
                    self.late += 1
                    break
                except ScipError:
                    if time.monotonic() > deadline:
                        raise
        if echo != command:
            raise ScipError(
                self.name,
                f"expected the echo {command.decode()!r}, got "
                f"{echo[:20].decode('ascii', 'replace')!r}",
            )
        status = self._status()
        if status not in ok:
            raise ScipError(
                self.name, f"{command[:2].decode()}: status {status.decode('ascii', 'replace')!r}"
            )
        lines = []
        while True:
            line = self._line()
            if not line:
                return status, lines
            lines.append(line)
            if len(lines) > MAX_REPLY_LINES:
                raise ScipError(
                    self.name, f"{command[:2].decode()}: a reply of more than "
                    f"{MAX_REPLY_LINES} lines (not SCIP 2.0's)",
                )  # fmt: skip

    def _status(self) -> bytes:
        line = self._line()
        if len(line) != 3 or checksum(line[:2]) != line[2]:
            # SCIP 1.1 answers a SCIP 2.0 command with a status alone: no checksum
            raise ScipError(self.name, f"bad status line {line[:10].decode('ascii', 'replace')!r}")
        return line[:2]

    @staticmethod
    def _checked(lines: list[bytes], name: str) -> bytes:
        payload = bytearray()
        for line in lines:
            if len(line) < 2 or checksum(line[:-1]) != line[-1]:
                raise ScipError(name, "a data line's checksum does not match (a damaged line)")
            payload += line[:-1]
        return bytes(payload)

    # ------------------------------------------------------------------ commands

    def start(self) -> dict:
        """Stop any stream (``QT``), switch to SCIP 2.0 where the sensor speaks 1.1, read
        its version (``VV``) and parameters (``PP``)."""
        self.quiet()
        self.version = self._key_values(b"VV")
        self.parameters = self._key_values(b"PP")
        self._check_parameters()
        self.sync_time()
        return self.parameters

    def _check_parameters(self) -> None:
        """``PP``'s values (§8.12) as the driver uses them: whole positive numbers of at most
        6 digits, ``AMIN <= AFRT <= AMAX < ARES``, ``DMIN < DMAX``; else one line."""
        p = self.parameters
        values = {}
        for key in ("DMIN", "DMAX", "ARES", "AMIN", "AMAX", "AFRT", "SCAN"):
            if key not in p:
                raise ScipError(self.name, f"PP did not say {key}")
            text = p[key].strip()
            if not (text.isdigit() and len(text) <= 6):
                raise ScipError(self.name, f"PP: {key} is {text[:20]!r}, not a whole number")
            values[key] = int(text)
        if values["ARES"] <= 0 or values["SCAN"] <= 0:
            raise ScipError(self.name, "PP: ARES and SCAN must be above 0")
        if not values["AMIN"] <= values["AFRT"] <= values["AMAX"] < values["ARES"]:
            raise ScipError(
                self.name,
                f"PP: steps AMIN {values['AMIN']}, AFRT {values['AFRT']}, AMAX "
                f"{values['AMAX']} of ARES {values['ARES']} are not in order",
            )
        if not values["DMIN"] < values["DMAX"]:
            raise ScipError(
                self.name, f"PP: DMIN {values['DMIN']} is not below DMAX {values['DMAX']} mm"
            )
        p.update({k: str(v) for k, v in values.items()})

    def quiet(self) -> None:
        """Stop whatever the sensor is doing (``QT``) and skip what was still on its way, a
        stream left running by an earlier program included, up to QT's own reply. A SCIP 1.1
        sensor answers with a status without a checksum: switch it (``SCIP2.0``), ask again.
        A sensor left in the time-adjust mode (an earlier program stopped between ``TM0``
        and ``TM2``) accepts nothing else (§8.6): no answer to ``QT`` gets a ``TM2``, then
        ``QT`` again."""
        switched = left_adjust = False
        while True:
            self._send(b"QT")
            deadline = time.monotonic() + max(2.0, 3 * self.timeout)
            silent = False
            try:
                while self._line() != b"QT":
                    if time.monotonic() > deadline:
                        raise ScipError(
                            self.name,
                            "QT: no reply among the sensor's output (a SCIP 2.0 sensor?)",
                        )
            except ScipError:
                if not getattr(self.port, "is_open", True) or left_adjust:
                    raise
                silent = True
            if silent:
                left_adjust = True
                self._send(b"TM2")  # 00, or 03 where the mode was off: either way, out
                self._drain()
                continue
            status = self._line()
            if status == b"00" + bytes([checksum(b"00")]):
                self.laser_on = False  # QT switches the laser off (§8.4)
                # QT's reply ends with an empty line; lines without end are no sensor's
                for _ in range(MAX_REPLY_LINES):
                    if not self._line() or time.monotonic() > deadline:
                        break
                else:
                    raise ScipError(
                        self.name, f"QT: a reply of more than {MAX_REPLY_LINES} lines "
                        "(not SCIP 2.0's)",
                    )  # fmt: skip
                return
            if switched:
                raise ScipError(
                    self.name,
                    f"QT: status {status[:10].decode('ascii', 'replace')!r}, not SCIP 2.0's",
                )
            switched = True
            self._drain()
            self._send(b"SCIP2.0")  # a SCIP 1.1 sensor: switch, then start over
            self._drain()

    def _drain(self) -> None:
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            try:
                line = self._readline()
            except (OSError, ValueError):
                break
            if not line:
                break
        self._buffer.clear()

    def switch_on(self) -> None:
        """Switch the laser on (``BM``, C-42-03320B §8.3): ``00`` on, ``02`` already on, ``01``
        a laser that cannot be switched on (malfunction)."""
        self._send(b"BM")
        status, _ = self._reply(b"BM", ok=(b"00", b"01", b"02"))
        if status == b"01":
            raise ScipError(
                self.name, "BM: status '01', the laser cannot be switched on (a laser malfunction)"
            )
        self.laser_on = True

    def reset(self) -> None:
        """``RS`` (§8.5): the sensor's settings back to its defaults, the laser off and its
        timer reset; the clock is synchronised again and the laser switched on by the next
        scan."""
        self._send(b"RS")
        self._reply(b"RS")
        self.laser_on = False
        self.sync_time()

    def _key_values(self, command: bytes) -> dict:
        self._send(command)
        _, lines = self._reply(command)
        out = {}
        for line in lines:
            body, semi, mark = line[:-2], line[-2:-1], line[-1]
            if semi != b";" or checksum(body) != mark or b":" not in body:
                raise ScipError(
                    self.name,
                    f"{command.decode()}: bad line {line[:20].decode('ascii', 'replace')!r}",
                )
            key, value = body.decode("ascii", "replace").split(":", 1)
            out[key] = value
        return out

    @property
    def angle_increment(self) -> float:
        return 2 * np.pi / int(self.parameters["ARES"])

    @property
    def step_time(self) -> float:
        """Seconds from one step to the next: a turn (``60 / SCAN`` rpm) over ``ARES`` steps
        (the URG-04LX: 0.1 s / 1024)."""
        return 60.0 / int(self.parameters["SCAN"]) / int(self.parameters["ARES"])

    def beam_time(self, scan, step) -> float:
        """The host time a step of ``scan`` was measured: its time stamp is that of step 0
        (SCIP 2.0, C-42-03320B p. 12), each step ``step_time`` later."""
        return scan.host_time + float(step) * self.step_time

    def step_angle(self, step) -> np.ndarray:
        """Beam angle (rad, counter-clockwise, 0 ahead) of a step."""
        return (np.asarray(step, np.float64) - int(self.parameters["AFRT"])) * self.angle_increment

    def sync_time(self, rounds: int = 5) -> float:
        """The sensor's clock against the host's: ``TM0``, ``TM1`` a few times (the
        round trip halved, the shortest kept), ``TM2``. Returns the offset (s)."""
        self._send(b"TM0")
        self._reply(b"TM0")
        self.laser_on = False  # the adjust mode switches the laser off (§8.6)
        try:
            best = self._time_rounds(rounds)
        except BaseException:
            # the adjust mode accepts no other command (§8.6): leave it before giving up
            with contextlib.suppress(Exception):
                self._send(b"TM2")
                self._drain()
            raise
        self._send(b"TM2")
        self._reply(b"TM2")
        self._offset, self._anchor_ms = best[1], best[2]
        self._last_raw_ms, self._wraps = None, 0
        self.clock_rate, self._arrivals = 1.0, []
        return self._offset

    def _time_rounds(self, rounds: int):
        """``TM1`` ``rounds`` times: the shortest round trip's (rtt, offset, sensor ms)."""
        best = None
        for _ in range(rounds):
            t0 = time.monotonic()
            self._send(b"TM1")
            _, lines = self._reply(b"TM1")
            t1 = time.monotonic()
            stamp = self._checked(lines[:1], self.name)
            if len(stamp) != 4:
                raise ScipError(self.name, "TM1: the timestamp is not 4 characters")
            ms = int(decode(stamp, 4)[0])
            rtt = t1 - t0
            if best is None or rtt < best[0]:
                best = (rtt, (t0 + t1) / 2 - ms / 1000.0, ms)
        return best

    def host_time(self, ms: int) -> float:
        """Host time (s, ``time.monotonic``) of an unwrapped sensor time (ms): the TM offset,
        and the sensor clock's rate against the host's from then on."""
        return (self._offset or 0.0) + (
            self._anchor_ms + (ms - self._anchor_ms) * self.clock_rate
        ) / 1000.0

    def _track_drift(self, ms: int, arrival: float) -> None:
        """The clock rate from scan arrivals: a scan arrives at its stamp plus a delay that
        is never negative, so the earliest arrivals (for their stamps) of the first and the
        last third of the scans trace the clock; their slope is the rate."""
        self._arrivals.append((ms, arrival))
        if len(self._arrivals) > 3000:
            del self._arrivals[: len(self._arrivals) - 3000]
        span = (self._arrivals[-1][0] - self._arrivals[0][0]) / 1000.0
        if span < self.drift_min_span_s or len(self._arrivals) < 6:
            return
        if len(self._arrivals) % 20:  # the rate changes slowly: every 20th scan is enough
            return
        third = len(self._arrivals) // 3
        early = min(self._arrivals[:third], key=lambda p: p[1] - p[0] / 1000.0)
        late = min(self._arrivals[-third:], key=lambda p: p[1] - p[0] / 1000.0)
        if late[0] > early[0]:
            rate = (late[1] - early[1]) / ((late[0] - early[0]) / 1000.0)
            if abs(rate - 1.0) < 0.05:  # a crystal is off by ppm: anything else is noise
                self.clock_rate = rate

    def _unwrap(self, raw_ms: int) -> int:
        """The 24-bit millisecond clock unwrapped (it wraps every 4.66 hours)."""
        if self._last_raw_ms is not None and raw_ms < self._last_raw_ms - (1 << 23):
            self._wraps += 1
        self._last_raw_ms = raw_ms
        return raw_ms + (self._wraps << 24)

    def _scan_from(self, lines, chars, first, last, cluster) -> Scan:
        if not lines:
            raise ScipError(self.name, "a scan without its timestamp")
        stamp = self._checked(lines[:1], self.name)
        if len(stamp) != 4:
            raise ScipError(self.name, "a scan's timestamp is not 4 characters")
        payload = self._checked(lines[1:], self.name)
        n = (last - first) // cluster + 1
        if len(payload) != n * chars:
            raise ScipError(
                self.name, f"a scan of {len(payload) // chars} readings, {n} expected (truncated)"
            )
        try:
            mm = decode(payload, chars)
            raw_ms = int(decode(stamp, 4)[0])
        except ValueError:
            raise ScipError(self.name, "a scan holds characters SCIP does not use") from None
        ranges = np.where(mm < ERROR_CODE_MM, np.nan, mm / 1000.0).astype(np.float32)
        ms = self._unwrap(raw_ms)
        self._track_drift(ms, time.monotonic())
        return Scan(ranges, ms, self.host_time(ms), first, last, cluster)

    def scan(
        self,
        first: int | None = None,
        last: int | None = None,
        cluster: int = 1,
        *,
        two_char: bool = False,
    ) -> Scan:
        """One scan, ``GD`` (3 characters a reading) or ``GS`` (2: ranges under 4096 mm), the
        laser switched on first where it is off. A scan that fails is taken again after
        :meth:`after_failure`'s recovery."""
        failing = None
        while True:
            try:
                return self._scan_once(first, last, cluster, two_char)
            except ScipError as exc:
                failing = self.after_failure(exc, failing)

    def _scan_once(self, first, last, cluster, two_char) -> Scan:
        first = int(self.parameters["AMIN"]) if first is None else first
        last = int(self.parameters["AMAX"]) if last is None else last
        code = b"GS" if two_char else b"GD"
        command = code + b"%04d%04d%02d" % (first, last, cluster)
        if not self.laser_on:  # GD/GS measure only with the laser on (§8.2)
            self.switch_on()
        self._send(command)
        status, lines = self._reply(command, ok=(b"00", LASER_OFF), late_s=self.late_s)
        if status == LASER_OFF:  # off although we switched it on (reset by itself): once more
            self.laser_on = False
            self.switch_on()
            self._send(command)
            _, lines = self._reply(command, late_s=self.late_s)
        return self._scan_from(lines, 2 if two_char else 3, first, last, cluster)

    def after_failure(
        self, exc: ScipError, failing: tuple[float, int] | None = None
    ) -> tuple[float, int]:
        """After a scan or a stream failed with ``exc``: recover, or raise ``exc`` where the
        laser has failed ``scan_attempts`` times in a row and for longer than ``patience_s``
        (or the caller gives up). Recovery is a ``QT``, which skips what is left of the reply
        and stops a stream; where even that gets no answer, the port is reopened and the
        handshake repeated (:meth:`reopen`). ``failing``: what the last call returned (when
        the failures began, how many) for the next one; ``None`` after a success."""
        now = time.monotonic()
        since, count = failing if failing is not None else (now, 0)
        count += 1
        out_of_patience = now - since >= self.patience_s
        if (count >= self.scan_attempts and out_of_patience) or self.give_up():
            raise exc
        self.retries += 1
        try:
            self.quiet()
        except ScipError:
            try:
                self.reopen()
                self.reconnects += 1
            except ScipError:
                if out_of_patience:  # no patience left: the port gone is the error
                    raise
                time.sleep(min(self.timeout, 0.5))  # the port not back yet: wait, then again
        return since, count

    def stream(
        self,
        count: int,
        first: int | None = None,
        last: int | None = None,
        cluster: int = 1,
        skip: int = 0,
        *,
        two_char: bool = False,
    ):
        """``count`` scans in a row (``MD``/``MS``, 1-99), ``skip`` scans left out between."""
        first = int(self.parameters["AMIN"]) if first is None else first
        last = int(self.parameters["AMAX"]) if last is None else last
        code = b"MS" if two_char else b"MD"
        command = code + b"%04d%04d%02d%01d%02d" % (first, last, cluster, skip, count)
        self._send(command)
        self._reply(command)  # the acknowledgement: echo, 00, empty line
        done = False
        try:
            for remaining in range(count - 1, -1, -1):
                echo = command[:-2] + b"%02d" % remaining
                status, lines = self._reply(echo, ok=(b"99", RESUMED), late_s=self.late_s)
                if status == RESUMED:  # back after a hardware trouble: its scan follows
                    _, lines = self._reply(echo, ok=(b"99",), late_s=self.late_s)
                yield self._scan_from(lines, 2 if two_char else 3, first, last, cluster)
            done = True
            self.laser_on = False  # off again after the scans asked for (§8.1)
        finally:
            if not done:
                with contextlib.suppress(ScipError):
                    self.quiet()  # stopped early: the sensor would go on streaming


def open_laser(
    path: str,
    *,
    baudrate: int = 115200,
    timeout: float = 1.0,
    patience_s: float = 0.0,
    late_s: float = 0.0,
) -> Urg:
    """The laser at ``path``, started (``QT``, ``VV``, ``PP``, ``TM``): the one way every
    command (``scan``, ``calibrate record``, ``run``) opens it. ``patience_s``: how long a
    failing laser is recovered before its error ends the command (``--device-timeout``);
    ``late_s``: how late a whole reply may come and still be used."""
    urg = Urg.open(path, baudrate=baudrate, timeout=timeout)
    urg.patience_s, urg.late_s = patience_s, late_s
    try:
        urg.start()
    except BaseException:
        urg.close()
        raise
    return urg

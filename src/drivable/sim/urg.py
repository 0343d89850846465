"""A simulated URG-04LX serving SCIP 2.0 on a pseudo-terminal, so that the whole chain runs
with no hardware: ``drivable simulate device`` prints the path a driver opens.

The readings come from a callable (the simulator's ray caster at the laser's current pose,
in ``drivable simulate device``), as millimetres for every step 0-768. Faults can be asked
for, for the tests: a damaged checksum, a truncated scan, garbage, the port closed mid-scan.

It answers as Hokuyo's specification (C-42-03320B, "Communication Protocol Specification
For SCIP2.0") says, section by section, not as the driver expects:

- §2: a sensor in SCIP 1.1 answers only ``SCIP2.0`` (a status without a checksum else);
- §8.1 ``MD``/``MS``: ``00`` echoed, then the scans (``99``); the laser switches on by
  itself and off after the last scan asked for; statuses ``04``/``05`` for a bad range;
- §8.2 ``GD``/``GS``: status ``10`` while the laser is off; ``04``/``05`` for a bad range;
- §8.3 ``BM``: ``00`` (on), ``02`` (already on), ``01`` (a laser malfunction, asked for
  by ``laser_malfunction``); the laser is off at power-up and when replugged;
- §8.4 ``QT``: the laser off, a stream stopped; §8.5 ``RS``: the laser off, the timer reset;
- §8.1: ``MD``/``MS`` for ``00`` scans stream until ``QT`` (each scan's echo ``00``);
  a streamed scan that meets ``busy`` is answered with status ``50`` ("hardware trouble")
  alone, and the next one is preceded by ``98`` ("resumption of process after confirming
  normal laser operation"), p. 11; ``drop``, ``delay`` and ``damage`` meet streamed scans;
- §8.6 ``TM``: ``TM0`` the adjust mode on and the laser off (``02`` when already on),
  ``TM1`` the time (``04`` outside the adjust mode), ``TM2`` off (``03`` when already off);
  in the adjust mode the sensor "will not accept any other commands": read here as no
  answer at all (the specification names no status for it, and §9's are for undefined
  commands), so a driver left waiting must leave the mode (``TM2``) itself;
- §8.11 ``VV``, §8.12 ``PP``; §9: ``0E`` for an undefined command.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable

import numpy as np

from ..devices.scip import checksum, data_lines, encode
from .pty import PtyPeer

PARAMETERS = {
    "MODL": "URG-04LX(Hokuyo Automatic Co.,Ltd.)",
    "DMIN": "20",
    "DMAX": "5600",
    "ARES": "1024",
    "AMIN": "44",
    "AMAX": "725",
    "AFRT": "384",
    "SCAN": "600",
}
VERSION = {
    "VEND": "Hokuyo Automatic Co.,Ltd.",
    "PROD": "SOKUIKI Sensor URG-04LX",
    "FIRM": "3.4.03(drivable simulation)",
    "PROT": "SCIP 2.0",
    "SERI": "H0000000",
}
STEPS = 769  # 0..768 as the URG-04LX counts them


class SimulatedUrg(PtyPeer):
    """Serves SCIP 2.0 on a pty until :meth:`close`. ``ranges_mm()`` gives the readings of
    all steps for the next scan; ``scan_period`` seconds a turn (between streamed scans, and
    from a ``GD``/``GS`` to its reply);
    ``scip1`` starts in SCIP 1.1 (it answers only ``SCIP2.0``); ``clock_start_ms`` sets
    the 24-bit clock (near 2^24 to see it wrap), ``clock_rate`` its speed (drift)."""

    def __init__(
        self,
        ranges_mm: Callable[[], np.ndarray],
        *,
        scan_period: float = 0.1,
        scip1: bool = False,
        clock_start_ms: int = 0,
        clock_rate: float = 1.0,
        faults=None,
        laser_malfunction: bool = False,
    ):
        self.ranges_mm = ranges_mm
        self.scanning = (0, STEPS - 1)
        self.faults = faults  # drivable.sim.faults.Faults: drawn for every GD/GS
        self.scan_period = scan_period
        self.scip2 = not scip1
        self.fault: str | None = None
        self.served: list[np.ndarray] = []  # every scan sent, as the step readings (mm)
        self.clock_rate = clock_rate
        self._t0 = time.monotonic() - clock_start_ms / 1000.0 / clock_rate
        self.laser_on = False  # off at power-up in SCIP 2.0 (§8.3)
        self.adjust_mode = False  # TM0 .. TM2 (§8.6)
        self.laser_malfunction = laser_malfunction  # BM answers 01 (§8.3)
        self.commands: list[bytes] = []  # every command received, in order
        self.silent_until = 0.0  # a stall (faults' stall=N:D): nothing answered until then
        self._scans_served = 0
        super().__init__()
        self._streaming = threading.Event()
        self._streamer: threading.Thread | None = None
        self.start_serving()

    # ------------------------------------------------------------------ serving

    def _clock(self) -> int:
        return int((time.monotonic() - self._t0) * 1000 * self.clock_rate) % (1 << 24)

    def _ok(self, echo: bytes, status: bytes = b"00", lines=()) -> bytes:
        out = echo + b"\n" + status + bytes([checksum(status)]) + b"\n"
        for ln in lines:
            out += ln + b"\n"
        return out + b"\n"

    def reopen(self) -> None:
        """Plugged in again: a USB laser powers up, its laser off (§8.3)."""
        self.laser_on, self.adjust_mode = False, False
        super().reopen()

    @staticmethod
    def _range_status(first: int, last: int) -> bytes | None:
        """§8.1/§8.2: ``04`` an end step out of range, ``05`` an end before the start."""
        if last > STEPS - 1:
            return b"04"
        if last < first:
            return b"05"
        return None

    def _answer(self, cmd: bytes) -> None:
        self.commands.append(cmd)
        if time.monotonic() < self.silent_until:
            return  # stalled: the command is lost
        if not self.scip2:
            if cmd == b"SCIP2.0":
                self.scip2 = True
                self.laser_on = False  # switched to SCIP 2.0 by command: off (§8.3)
                self._write(b"SCIP2.0\n0\n\n")
            else:
                self._write(cmd + b"\nE\n\n")  # SCIP 1.1: status without a checksum
            return
        if self.adjust_mode and cmd not in (b"TM0", b"TM1", b"TM2"):
            return  # §8.6: in the adjust mode no other command is accepted
        if cmd in (b"QT", b"RS"):
            self._end_stream()  # QT stops a running MD/MS stream, as the sensor's does
            self.laser_on = False  # both switch the laser off (§8.4, §8.5)
            if cmd == b"RS":  # ... and RS resets the timer and leaves the adjust mode
                self._t0, self.adjust_mode = time.monotonic(), False
            self._write(self._ok(cmd))
        elif cmd == b"BM":
            if self.laser_malfunction:
                self._write(self._ok(cmd, b"01"))
            else:
                self._write(self._ok(cmd, b"02" if self.laser_on else b"00"))
                self.laser_on = True
        elif cmd in (b"TM0", b"TM2"):
            on = cmd == b"TM0"
            if self.adjust_mode == on:  # 02: already on, 03: already off (§8.6)
                self._write(self._ok(cmd, b"02" if on else b"03"))
                return
            self.adjust_mode = on
            if on:
                self.laser_on = False  # "in adjustment mode laser is switched off"
            self._write(self._ok(cmd))
        elif cmd == b"SCIP2.0":
            self._write(self._ok(cmd, b"0E"))  # already in SCIP 2.0
        elif cmd == b"TM1":
            if not self.adjust_mode:
                self._write(self._ok(cmd, b"04"))  # adjust mode off when asked the time
                return
            stamp = encode([self._clock()], 4)
            self._write(self._ok(cmd, lines=[stamp + bytes([checksum(stamp)])]))
        elif cmd in (b"VV", b"PP"):
            # its motor speed is the simulated turn's (a test's fast laser turns faster)
            rpm = str(int(round(60.0 / self.scan_period)))
            table = VERSION if cmd == b"VV" else {**PARAMETERS, "SCAN": rpm}
            lines = []
            for k, v in table.items():
                body = f"{k}:{v}".encode()
                lines.append(body + b";" + bytes([checksum(body)]))
            self._write(self._ok(cmd, lines=lines))
        elif cmd[:2] in (b"GD", b"GS") and len(cmd) == 12:
            first, last, cluster = int(cmd[2:6]), int(cmd[6:10]), max(int(cmd[10:12]), 1)
            bad = self._range_status(first, last)
            if bad is not None or not self.laser_on:
                self._write(self._ok(cmd, bad or b"10"))  # 10: "Laser is off" (§8.2)
                return
            head = cmd + b"\n" + b"00" + bytes([checksum(b"00")]) + b"\n"
            begun = time.monotonic()  # the scan begun at the request ends a turn later
            late = 0.0
            f = self.faults
            if f is not None:
                if f.draw("busy"):
                    self._write(self._ok(cmd, b"0E"))
                    return
                if f.draw("drop"):
                    return
                late = f.delay_s if f.draw("delay") else 0.0
                if f.draw("damage"):
                    self.fault = "checksum"
            reply = self._scan(first, last, cluster, 2 if cmd[1:2] == b"S" else 3, head)
            time.sleep(max(0.0, begun + self.scan_period + late - time.monotonic()))
            self._write(reply)
            self._after_scan()
        elif cmd[:2] in (b"MD", b"MS") and len(cmd) == 15:
            first, last, cluster = int(cmd[2:6]), int(cmd[6:10]), max(int(cmd[10:12]), 1)
            skip, count = int(cmd[12:13]), int(cmd[13:15])
            bad = self._range_status(first, last)
            if bad is not None:
                self._write(self._ok(cmd, bad))
                return
            self._end_stream()
            self._write(self._ok(cmd))
            self.laser_on = True  # "Laser switches on automatically before the measurement"
            chars = 2 if cmd[1:2] == b"S" else 3
            args = (cmd, first, last, cluster, skip, count, chars)
            self._streaming = threading.Event()
            self._streamer = threading.Thread(target=self._stream, args=args, daemon=True)
            self._streamer.start()
        else:
            self._write(self._ok(cmd, b"0E"))  # unknown command

    def _after_scan(self) -> None:
        """A stall after every N-th scan (``stall=N:D``): D seconds without an answer."""
        self._scans_served += 1
        f = self.faults
        if f is not None and f.stall_after and self._scans_served % f.stall_after == 0:
            self.silent_until = time.monotonic() + f.stall_s
            f.count("stall")

    def _stream(self, cmd, first, last, cluster, skip, count, chars) -> None:
        # the scans of an MD/MS, in their own thread so that a QT can stop them
        stop = self._streaming
        # 00 scans: continuous until QT, each scan's echo 00 (§8.1)
        remainders = itertools.repeat(0) if count == 0 else range(count - 1, -1, -1)
        resuming = False
        for remaining in remainders:
            if stop.wait(self.scan_period * (skip + 1)) or self._stop.is_set():
                return
            while time.monotonic() < self.silent_until:  # stalled: the stream waits
                if stop.wait(0.05):
                    return
            echo = cmd[:13] + b"%02d" % remaining
            head = echo + b"\n" + b"99" + bytes([checksum(b"99")]) + b"\n"
            f = self.faults  # a stream's scans meet the link's faults too
            if f is not None and f.draw("busy"):
                # p. 11: a scan whose status is not 99 is its echo and status alone; 50-97
                # "hardware trouble", then 98 "resumption of process after confirming normal
                # laser operation" before the scans go on
                self._write(echo + b"\n" + self._status_line(b"50") + b"\n")
                resuming = True
                continue
            if resuming:
                self._write(echo + b"\n" + self._status_line(b"98") + b"\n")
                resuming = False
            if f is not None and f.draw("drop"):
                continue
            late = f.delay_s if f is not None and f.draw("delay") else 0.0
            if late and stop.wait(late):
                return
            if f is not None and f.draw("damage"):
                self.fault = "checksum"
            # a scan begun is sent whole: QT waits for it (join), then answers, as the
            # sensor does, so that the driver skips it on its way to QT's reply
            self._write(self._scan(first, last, cluster, chars, head))
            self._after_scan()
        self.laser_on = False  # "switched off after completing the number of scans" (§8.1)

    @staticmethod
    def _status_line(status: bytes) -> bytes:
        return status + bytes([checksum(status)]) + b"\n"

    def _end_stream(self) -> None:
        if self._streamer is not None:
            self._streaming.set()
            self._streamer.join()
            self._streamer = None

    def _scan(self, first: int, last: int, cluster: int, chars: int, head: bytes) -> bytes:
        """A scan's reply after its ``head`` (echo and status), faults applied."""
        self.scanning = (first, last)  # the steps asked for: a moving scene reads their time
        mm = np.asarray(self.ranges_mm(), np.int64)
        self.served.append(mm)
        group = [mm[s : min(s + cluster, last + 1)].min() for s in range(first, last + 1, cluster)]
        values = np.asarray(group, np.int64)
        if chars == 2:
            values = np.minimum(values, 4095)
        stamp = encode([self._clock()], 4)
        lines = [stamp + bytes([checksum(stamp)])] + data_lines(encode(values, chars))
        fault, self.fault = self.fault, None
        if fault == "checksum":
            bad = lines[1]
            lines[1] = bad[:-1] + bytes([((bad[-1] - 0x30 + 1) & 0x3F) + 0x30])
        elif fault == "truncate":
            lines = lines[:-1]
        elif fault == "garbage":
            return head + b"\x07\xff garbage\n\n"
        elif fault == "close":
            self._write(head + b"\n".join(lines[:2]))  # the reply cut off mid-line
            self.close()
            return b""
        return head + b"\n".join(lines) + b"\n\n"

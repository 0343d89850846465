"""A simulated URG-04LX serving SCIP 2.0 on a pseudo-terminal, so that the whole chain runs
with no hardware: ``drivable simulate device`` prints the path a driver opens.

The readings come from a callable (the simulator's ray caster at the laser's current pose,
in ``drivable simulate device``), as millimetres for every step 0-768. Faults can be asked
for, for the tests: a damaged checksum, a truncated scan, garbage, the port closed mid-scan.
"""

from __future__ import annotations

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

    def _answer(self, cmd: bytes) -> None:
        if not self.scip2:
            if cmd == b"SCIP2.0":
                self.scip2 = True
                self._write(b"SCIP2.0\n0\n\n")
            else:
                self._write(cmd + b"\nE\n\n")  # SCIP 1.1: status without a checksum
            return
        if cmd in (b"QT", b"RS"):
            self._end_stream()  # QT stops a running MD/MS stream, as the sensor's does
            self._write(self._ok(cmd))
        elif cmd in (b"TM0", b"TM2", b"BM"):
            self._write(self._ok(cmd))
        elif cmd == b"SCIP2.0":
            self._write(self._ok(cmd, b"0E"))  # already in SCIP 2.0
        elif cmd == b"TM1":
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
        elif cmd[:2] in (b"MD", b"MS") and len(cmd) == 15:
            first, last, cluster = int(cmd[2:6]), int(cmd[6:10]), max(int(cmd[10:12]), 1)
            skip, count = int(cmd[12:13]), int(cmd[13:15])
            self._end_stream()
            self._write(self._ok(cmd))
            chars = 2 if cmd[1:2] == b"S" else 3
            args = (cmd, first, last, cluster, skip, count, chars)
            self._streaming = threading.Event()
            self._streamer = threading.Thread(target=self._stream, args=args, daemon=True)
            self._streamer.start()
        else:
            self._write(self._ok(cmd, b"0E"))  # unknown command

    def _stream(self, cmd, first, last, cluster, skip, count, chars) -> None:
        # the scans of an MD/MS, in their own thread so that a QT can stop them
        stop = self._streaming
        for remaining in range(count - 1, -1, -1):
            if stop.wait(self.scan_period * (skip + 1)) or self._stop.is_set():
                return
            echo = cmd[:13] + b"%02d" % remaining
            head = echo + b"\n" + b"99" + bytes([checksum(b"99")]) + b"\n"
            # a scan begun is sent whole: QT waits for it (join), then answers, as the
            # sensor does, so that the driver skips it on its way to QT's reply
            self._write(self._scan(first, last, cluster, chars, head))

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

"""SCIP 2.0 decoding speed: one URG-04LX scan (682 readings, steps 44-725) from its reply's
bytes to ranges in metres, the checksums of all its lines checked; ``GD`` (3 characters a
reading, 32 data lines) and ``GS`` (2 characters, 22 lines). The reply is served from memory,
so the time is the driver's alone (no serial port).

    python benchmarks/scip.py [--runs 2000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from drivable.bench import machine, markdown_table, today
from drivable.devices.scip import Urg, checksum, data_lines, encode

TARGET_MS = 0.2


class MemoryPort:
    """Answers every ``write`` with the same prepared reply."""

    def __init__(self, reply: bytes):
        self.reply = reply
        self.lines: list[bytes] = []

    def write(self, data: bytes) -> int:
        self.lines = self.reply.splitlines(keepends=True)[::-1]
        return len(data)

    def readline(self) -> bytes:
        return self.lines.pop() if self.lines else b""

    def close(self) -> None:
        pass


def reply(command: bytes, mm: np.ndarray, chars: int) -> bytes:
    stamp = encode([123456], 4)
    lines = [command, b"00" + bytes([checksum(b"00")]), stamp + bytes([checksum(stamp)])]
    return b"\n".join(lines + data_lines(encode(mm, chars))) + b"\n\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2000)
    args = ap.parse_args()
    mm = np.random.default_rng(0).integers(20, 4095, 682)
    rows = []
    for code, chars in ((b"GD", 3), (b"GS", 2)):
        command = code + b"0044072501"
        urg = Urg(MemoryPort(reply(command, mm, chars)), name="memory")
        urg.parameters = {"AMIN": "44", "AMAX": "725", "ARES": "1024", "AFRT": "384"}
        scan = urg.scan(two_char=chars == 2)
        assert np.array_equal(scan.ranges, (mm / 1000.0).astype(np.float32))  # decoded right
        times = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            urg.scan(two_char=chars == 2)
            times.append(time.perf_counter() - t0)
        med = 1000 * float(np.median(times))
        rows.append(
            [
                code.decode(),
                str(len(data_lines(encode(mm, chars)))),
                f"{med:.3f}",
                f"{1000 * float(np.percentile(times, 90)):.3f}",
                "yes" if med < TARGET_MS else "no",
            ]
        )
    print(f"SCIP decoding, median of {args.runs} scans, {today()}, {machine()}")
    print(f"command: python benchmarks/scip.py --runs {args.runs}\n")
    print(
        markdown_table(
            ["reply", "data lines", "ms a scan (median)", "ms (90th pct)", f"under {TARGET_MS} ms"],
            rows,
        )
    )


if __name__ == "__main__":
    main()

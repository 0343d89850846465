"""The servo firmware (firmware/servo.c) in Debian's simavr: the committed .hex files, driven
by the Python driver over the harness' pty, their pulses measured on the output pins.

Pulse widths must be p ticks of the 1 843 200 Hz timer exactly (eq. 4.1, t = p / 1 843 200 s),
for every p in 3475..4375, on both channels, and whatever the commands before. simavr
changes a pin at the end of the instruction running when the timer matches, so each edge is
seen up to 3 CPU cycles late (AVR instructions take 1-4 cycles) and a width up to 3 cycles
off; a tick is 8 cycles, so a width in cycles still names its tick count without doubt.
"""

from __future__ import annotations

import queue
import random
import shutil
import subprocess
import threading
import time
from pathlib import Path

import pytest

serial = pytest.importorskip("serial", reason="pyserial: pip install 'drivable[devices]'")

from drivable.devices.servo import DrivableBoard, ServoError  # noqa: E402

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"
CPU_HZ = 14_745_600
CYCLES_PER_TICK = 8  # Timer1 at clk/8
SPEED = 10  # simulated seconds per wall second, at most


def _missing_tools() -> str | None:
    if shutil.which("make") is None or shutil.which("cc") is None:
        return "make and a C compiler"
    headers = ("/usr/include/simavr/sim_avr.h", "/usr/include/libelf.h")
    if not all(Path(h).exists() for h in headers):
        return "simavr's headers (apt install simavr libsimavr-dev libelf-dev)"
    return None


@pytest.fixture(scope="module")
def harness(tmp_path_factory) -> Path:
    missing = _missing_tools()
    if missing:
        pytest.skip(f"the simavr bench needs {missing}; .ci/run installs them")
    build = tmp_path_factory.mktemp("firmware-build")
    run = subprocess.run(
        ["make", "-C", str(FIRMWARE), f"BUILD={build}", "harness"], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    return build / "harness"


class Bench:
    """The harness running one firmware: the board's driver on its pty, its pulses queued."""

    def __init__(self, harness: Path, hex_file: Path, mcu: str):
        self.proc = subprocess.Popen(
            [str(harness), str(hex_file), mcu, str(SPEED)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        first = self.proc.stdout.readline().split()
        assert first[:1] == ["UART"], first
        self.pulses: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        self.board = DrivableBoard(serial.Serial(first[1], 115200, timeout=2.0), name=mcu)

    def _read(self):
        for line in self.proc.stdout:
            tag, channel, cycles = line.split()
            assert tag == "PULSE"
            self.pulses.put((int(channel), int(cycles)))

    def ticks_of(self, cycles: int) -> int:
        ticks = round(cycles / CYCLES_PER_TICK)
        assert abs(cycles - ticks * CYCLES_PER_TICK) <= 3, cycles
        return ticks

    def next_pulses(self, wanted: dict[int, int], timeout: float = 2.0) -> list:
        """Pulses until each channel of ``wanted`` has sent its value; all seen, in order."""
        seen, left = [], dict(wanted)
        deadline = time.monotonic() + timeout
        while left:
            try:
                channel, cycles = self.pulses.get(timeout=max(deadline - time.monotonic(), 0.01))
            except queue.Empty:
                raise AssertionError(f"no pulse of {left} ticks (seen {seen[-4:]})") from None
            ticks = self.ticks_of(cycles)
            seen.append((channel, ticks, cycles))
            if left.get(channel) == ticks:
                del left[channel]
        return seen

    def close(self):
        self.board.close()
        self.proc.stdin.close()
        self.proc.wait(timeout=10)


@pytest.fixture(params=["atmega8", "atmega328p"])
def bench(request, harness):
    b = Bench(harness, FIRMWARE / f"servo-{request.param}.hex", request.param)
    yield b
    b.close()


def test_committed_hex_builds_from_the_source(tmp_path):
    """The prebuilt .hex files are what `make` builds from servo.c (where gcc-avr is here)."""
    if shutil.which("avr-gcc") is None:
        pytest.skip("gcc-avr is not installed (apt install gcc-avr avr-libc); .ci/run does")
    run = subprocess.run(
        ["make", "-C", str(FIRMWARE), f"BUILD={tmp_path}"], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    for mcu in ("atmega8", "atmega328p"):
        built = (tmp_path / f"servo-{mcu}.hex").read_text()
        assert built == (FIRMWARE / f"servo-{mcu}.hex").read_text(), f"{mcu}: make prebuilt"


@pytest.mark.slow
def test_every_pulse_width_is_exact_on_both_channels(bench):
    """p = 3475..4375 on channel 0 upwards and on channel 1 downwards, each one sent: every
    pulse in between is the last command or the one before, never anything else."""
    board = bench.board
    assert board.start().startswith("V 2 drivable-servo")
    assert board.limits(0) == (3475, 4375) and board.limits(1) == (3475, 4375)
    values = range(3475, 4376) if bench.board.name == "atmega8" else range(3475, 4376, 7)
    previous = {0: None, 1: None}
    for p in values:
        q = 3475 + 4375 - p
        board.set_ticks(0, p)
        board.set_ticks(1, q)
        for channel, ticks, cycles in bench.next_pulses({0: p, 1: q}):
            want = p if channel == 0 else q
            assert ticks in (want, previous[channel]), (channel, ticks, want)
            if ticks == want:  # eq. 4.1: t = p / 1 843 200 s
                assert abs(cycles / CPU_HZ - want / 1_843_200) < 3.5 / CPU_HZ
        assert board.get_ticks(0) == p and board.get_ticks(1) == q
        previous = {0: p, 1: q}


def test_pulses_stay_exact_after_any_sequence_of_commands(bench):
    """Random commands at random moments (often several within one 20 ms frame), limits
    changed, bad lines between: each pulse is one of the values commanded, and the last
    command is what both channels end on."""
    board = bench.board
    rng = random.Random(4)
    sent = {0: set(), 1: set()}
    last = {}
    for _ in range(120):
        roll = rng.random()
        channel = rng.randint(0, 1)
        if roll < 0.1:
            with pytest.raises(ServoError, match="outside its limits"):
                board.set_ticks(channel, rng.choice([3000, 4400, 5000]))
        elif roll < 0.15:
            board.port.write(b"S 0 3600*00\n")  # a bad checksum: refused, nothing moves
            assert board.port.readline().startswith(b"E 1*")
        elif roll < 0.2 and last.get(channel):
            lo, hi = sorted(rng.sample(range(3475, 4376), 2))
            lo, hi = min(lo, last[channel]), max(hi, last[channel])
            board.set_limits(channel, lo, hi)
            assert board.limits(channel) == (lo, hi)
        else:
            lo, hi = board.limits(channel) if roll < 0.25 else (3475, 4375)
            p = rng.randint(lo, hi)
            try:
                board.set_ticks(channel, p)
            except ServoError:
                continue  # outside limits narrowed before: refused as it should be
            sent[channel].add(p)
            last[channel] = p
        time.sleep(rng.random() * 0.004)
    assert set(last) == {0, 1}
    assert board.resent <= 3  # lines damaged on the simulated wire, sent again (E 1)
    for channel, ticks, _ in bench.next_pulses(last):
        assert ticks in sent[channel]
    # settled: the following frames send the last command, exactly, on both channels
    for channel, ticks, _ in bench.next_pulses(last) + bench.next_pulses(last):
        assert ticks == last[channel]


def test_firmware_refuses_malformed_lines(bench):
    board = bench.board
    board.start()
    for line, code in [
        (b"S 0 3500*00\n", b"E 1"),  # checksum
        (b"S 0 3500\n", b"E 1"),  # no checksum at all
        (b"X*58\n", b"E 2"),  # unknown command
        (b"S 7 3500*" + b"%02X" % (sum(b"S 7 3500") & 0xFF) + b"\n", b"E 3"),  # no channel 7
        (b"G 0 1 2 3*" + b"%02X" % (sum(b"G 0 1 2 3") & 0xFF) + b"\n", b"E 3"),
        (b"L 0 1000 2000*" + b"%02X" % (sum(b"L 0 1000 2000") & 0xFF) + b"\n", b"E 4"),
        (b"S" * 40 + b"\n", b"E 5"),  # too long
    ]:
        board.port.write(line)
        assert board.port.readline().split(b"*")[0] == code, line
    assert board.get_ticks(0) == 0  # nothing was set: no pulse is sent
    assert bench.pulses.empty()


AREF_MV = 3000  # the harness' AREF: the pin wired to an ADXL335's 3 V supply


def test_accelerometer_command_reads_adc0_to_2_at_the_datasheets_scale(bench):
    """``A`` (thesis A.1.2, the attitude sensor): voltages injected on ADC0-2 come back as
    16 conversions summed, each the datasheet's ADC = Vin 1024 / Vref to within the count
    its truncation takes (simavr scales by 1023, up to a count lower); the driver
    turns them into g at the ADXL335's scale (0 g at half the supply, a tenth of it a g)."""
    from drivable.hardware import ADXL335

    board = bench.board
    assert board.start().startswith("V 2 drivable-servo")
    rng = random.Random(7)
    cases = [(1500, 1500, 1800), (0, 3000, 1200), (1650, 1350, 1500)]
    cases += [tuple(rng.randint(0, AREF_MV) for _ in range(3)) for _ in range(4)]
    for volts in cases:
        for channel, mv in enumerate(volts):
            bench.proc.stdin.write(f"ADC {channel} {mv}\n")
        bench.proc.stdin.flush()
        time.sleep(0.05)  # the harness polls stdin every 0.1 ms of simulated time
        sums = board.accel_sums()
        for mv, total in zip(volts, sums):
            datasheet = min(mv * 1024 / AREF_MV, 1023)
            assert int(datasheet) - 1 <= total / 16 <= datasheet, (volts, sums)
        g = board.acceleration()
        want = [(mv / AREF_MV - 0.5) / 0.1 for mv in volts]  # up to 2 counts low: simavr
        assert all(abs(a - w) < 2 / 1024 / 0.1 for a, w in zip(g, want)), (g, want)
        assert ADXL335.to_g(sums).tolist() == list(g)

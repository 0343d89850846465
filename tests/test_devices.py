"""The URG-04LX driver (SCIP 2.0) against the protocol's documented examples, a hand-written
byte-level responder, and the simulated sensor on a real pseudo-terminal through pyserial."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from helpers import one_error_line, run_cli

from drivable.devices.scip import ScipError, Urg, checksum, decode, encode
from drivable.errors import InputError
from drivable.sim.urg import SimulatedUrg
from drivable.sweep import read_sweep

# -------------------------------------------------------------- the documented examples


def test_checksum_of_documented_lines():
    # Hokuyo's SCIP 2.0 specification: the VV line "VEND:Hokuyo Automatic Co.,Ltd.;[" and the
    # status "00P"
    assert chr(checksum(b"VEND:Hokuyo Automatic Co.,Ltd.")) == "["
    assert chr(checksum(b"00")) == "P"
    assert chr(checksum(b"99")) == "b"


def test_encoding_of_documented_values():
    # the specification's examples: 1234 in two characters is "CB", 5432 in three is "1Dh"
    assert encode([1234], 2) == b"CB"
    assert encode([5432], 3) == b"1Dh"
    assert decode(b"CB1Dh"[:2], 2).tolist() == [1234]
    assert decode(b"1Dh", 3).tolist() == [5432]
    with pytest.raises(ValueError):
        decode(b"\x10\x10", 2)


# -------------------------------------------------------------- a responder by hand


class ScriptedPort:
    """A port that answers each command with bytes written out by hand from the spec."""

    def __init__(self, replies: dict[bytes, bytes]):
        self.replies = replies
        self.pending = b""
        self.sent: list[bytes] = []

    def write(self, data: bytes) -> int:
        self.sent.append(data)
        self.pending += self.replies.get(data.rstrip(b"\n"), b"")
        return len(data)

    def readline(self) -> bytes:
        if b"\n" not in self.pending:
            line, self.pending = self.pending, b""
            return line  # as pyserial on a timeout: what came, without the line feed
        line, self.pending = self.pending.split(b"\n", 1)
        return line + b"\n"

    def close(self) -> None:
        pass


HAND_REPLIES = {
    b"QT": b"QT\n00P\n\n",
    b"VV": b"VV\n00P\nVEND:Hokuyo Automatic Co.,Ltd.;[\n\n",
    # PP: each line's checksum worked out by hand from its characters
    b"PP": None,  # filled below
    b"TM0": b"TM0\n00P\n\n",
    b"TM1": b"TM1\n00P\n00011\n\n",  # the clock at 1 ms: "0001" and its checksum "1"
    b"TM2": b"TM2\n00P\n\n",
    b"BM": b"BM\n00P\n\n",  # the laser on (C-42-03320B §8.3)
    # three readings of 5432 mm ("1Dh", checksum of "1Dh1Dh1Dh" is "G") at 1 ms
    b"GD0044004601": b"GD0044004601\n00P\n00011\n1Dh1Dh1DhG\n\n",
}


def _pp_lines() -> bytes:
    out = b"PP\n00P\n"
    for key, value in [
        ("DMIN", "20"),
        ("DMAX", "5600"),
        ("ARES", "1024"),
        ("AMIN", "44"),
        ("AMAX", "725"),
        ("AFRT", "384"),
        ("SCAN", "600"),
    ]:
        body = f"{key}:{value}".encode()
        out += body + b";" + bytes([(sum(body) & 0x3F) + 0x30]) + b"\n"
    return out + b"\n"


def test_driver_reads_a_hand_written_reply():
    replies = {**HAND_REPLIES, b"PP": _pp_lines()}
    port = ScriptedPort(replies)
    urg = Urg(port, timeout=0.2, name="hand")
    params = urg.start()
    assert params["AFRT"] == "384" and urg.version["VEND"] == "Hokuyo Automatic Co.,Ltd."
    scan = urg.scan(44, 46)
    np.testing.assert_array_equal(scan.ranges, np.float32([5.432, 5.432, 5.432]))
    assert scan.timestamp_ms == 1
    # the step angles: 0 at AFRT=384, 360/1024 degrees a step, counter-clockwise
    assert urg.step_angle(384) == 0.0
    assert np.isclose(urg.step_angle(384 + 256), np.pi / 2)
    assert port.sent[0] == b"QT\n"
    # the laser switched on after the time sync (TM0 switches it off, §8.6), before GD
    assert port.sent.index(b"BM\n") > port.sent.index(b"TM2\n")
    assert port.sent.index(b"BM\n") < port.sent.index(b"GD0044004601\n")


def test_driver_rejects_a_wrong_checksum_by_hand():
    replies = {**HAND_REPLIES, b"PP": _pp_lines()}
    replies[b"GD0044004601"] = b"GD0044004601\n00P\n00011\n1Dh1Dh1DhH\n\n"
    urg = Urg(ScriptedPort(replies), timeout=0.2, name="hand")
    urg.start()
    with pytest.raises(ScipError, match="checksum"):
        urg.scan(44, 46)


def test_driver_says_when_nothing_answers():
    urg = Urg(ScriptedPort({}), timeout=0.2, name="silent-port")
    with pytest.raises(ScipError, match="silent-port: no answer"):
        urg.start()


# -------------------------------------------------------------- the simulated sensor


class RawClient:
    """Bytes to and from the simulated sensor's pty, with no driver between."""

    def __init__(self, path):
        import serial

        self.port = serial.Serial(path, timeout=2.0)

    def ask(self, command: bytes) -> list[bytes]:
        """The reply's lines up to its empty line (echo, status, data)."""
        self.port.write(command + b"\n")
        return self.read(command)

    def read(self, command: bytes = b"") -> list[bytes]:
        lines = []
        while True:
            line = self.port.readline()
            assert line.endswith(b"\n"), f"no whole reply to {command!r}: {lines}"
            if line == b"\n":
                return lines
            lines.append(line[:-1])

    def status(self, command: bytes) -> str:
        lines = self.ask(command)
        assert lines[0] == command
        assert lines[1][2:3] == bytes([checksum(lines[1][:2])])
        return lines[1][:2].decode()


def test_the_simulated_laser_follows_the_specification():
    # C-42-03320B, section by section, asked with raw bytes (not the driver)
    with SimulatedUrg(_ramp, scan_period=0.02) as sim:
        raw = RawClient(sim.path)
        try:
            gd = b"GD0044072501"
            assert raw.status(gd) == "10"  # §8.2: the laser is off at power-up (§8.3)
            assert raw.status(b"BM") == "00" and raw.status(b"BM") == "02"  # on; already on
            assert raw.status(gd) == "00"
            assert raw.status(b"QT") == "00" and raw.status(gd) == "10"  # §8.4: QT: off
            raw.ask(b"BM")
            assert raw.status(b"TM1") == "04"  # §8.6: the time outside the adjust mode
            assert raw.status(b"TM0") == "00" and raw.status(b"TM0") == "02"
            assert raw.status(b"TM2") == "00" and raw.status(b"TM2") == "03"
            assert raw.status(gd) == "10"  # the adjust mode switched the laser off
            # §8.1: MD switches the laser on by itself, and off after its last scan
            md = b"MD0044072501002"
            assert raw.status(md) == "00"
            for remaining in (b"01", b"00"):
                lines = raw.read()
                assert lines[0] == md[:13] + remaining  # the scans left, echoed
                assert lines[1] == b"99b" and len(lines) > 3
            assert raw.status(gd) == "10"
            raw.ask(b"BM")
            assert raw.status(b"RS") == "00" and raw.status(gd) == "10"  # §8.5: RS: off
            assert raw.status(b"GD0044080001") == "04"  # §8.2: the end step out of range
            assert raw.status(b"GD0100005001") == "05"  # the end before the start
        finally:
            raw.port.close()
    with SimulatedUrg(_ramp, laser_malfunction=True) as sim:
        raw = RawClient(sim.path)
        try:
            assert raw.status(b"BM") == "01"  # §8.3: a laser malfunction
        finally:
            raw.port.close()


def test_the_simulated_laser_in_the_adjust_mode_and_streaming_without_end():
    """C-42-03320B §8.6: in the time-adjust mode the sensor accepts no other command (no
    answer, our reading: the specification names no status), until TM2. §8.1: MD for 00
    scans streams until QT, each scan echoing 00."""
    import time

    with SimulatedUrg(_ramp, scan_period=0.02) as sim:
        raw = RawClient(sim.path)
        raw.port.timeout = 0.5
        try:
            assert raw.status(b"TM0") == "00"
            raw.port.write(b"QT\n")
            assert raw.port.readline() == b""  # not accepted: nothing comes
            raw.port.write(b"BM\n")
            assert raw.port.readline() == b""
            assert raw.status(b"TM1") == "00" and raw.status(b"TM2") == "00"
            assert raw.status(b"QT") == "00"
            md = b"MD0044072501000"
            assert raw.status(md) == "00"
            for _ in range(5):  # more than any count: it goes on
                lines = raw.read()
                assert lines[0] == md and lines[1] == b"99b"
            time.sleep(0.05)
            assert sim.laser_on
        finally:
            raw.port.close()


def test_a_streamed_scan_in_hardware_trouble_is_its_status_alone():
    """C-42-03320B p. 11: a scan of MD whose status is not 99 is its echo and status alone
    (50-97: hardware trouble), and the sensor says 98 (resumption after confirming normal
    laser operation) before its next scan; busy=P puts this on a stream's scans."""
    from drivable.sim.faults import parse_faults

    trouble, resumed = (b"50" + bytes([checksum(b"50")]), b"98" + bytes([checksum(b"98")]))
    with SimulatedUrg(_ramp, scan_period=0.5, faults=parse_faults("busy=1")) as sim:
        raw = RawClient(sim.path)
        try:
            md = b"MD0044072501003"
            assert raw.status(md) == "00"
            assert raw.read() == [md[:13] + b"02", trouble]
            sim.faults.busy = 0.0  # the trouble over (the next scan is 0.5 s away)
            assert raw.read() == [md[:13] + b"01", resumed]
            lines = raw.read()
            assert lines[0] == md[:13] + b"01" and lines[1] == b"99b" and len(lines) > 3
            assert sim.faults.injected["busy"] == 1
        finally:
            raw.port.close()


def test_the_driver_reads_a_stream_on_past_the_sensors_resumption():
    """A 98 before a streamed scan (the sensor back from a trouble) is no failure: the scan
    after it is taken, and nothing is asked again."""
    with SimulatedUrg(_ramp, scan_period=0.02) as sim:
        urg = Urg.open(sim.path, timeout=0.5)
        try:
            urg.start()
            write = sim._write
            sent = []

            def resumed_once(data: bytes):  # the first streamed scan preceded by a 98
                if not sent and data[:2] == b"MD" and b"\n99" in data[:20]:
                    echo = data.split(b"\n", 1)[0]
                    sent.append(echo)
                    write(echo + b"\n98" + bytes([checksum(b"98")]) + b"\n\n")
                write(data)

            sim._write = resumed_once
            scans = list(urg.stream(3))
            assert len(sent) == 1 and len(scans) == 3
            assert urg.retries == 0
            for scan in scans:
                np.testing.assert_array_equal(scan.ranges, _expected(_ramp(), 44, 725, 1))
        finally:
            urg.close()


def test_the_driver_takes_a_sensor_left_in_the_adjust_mode():
    """An earlier program stopped between TM0 and TM2 left the sensor in the adjust mode,
    where QT goes unanswered (§8.6): the driver leaves it (TM2) and starts as usual; a
    TM1 that fails leaves the mode too, so the next start finds the sensor answering."""
    with SimulatedUrg(_ramp, scan_period=0.02) as sim:
        sim.adjust_mode = True
        urg = Urg.open(sim.path, timeout=0.5)
        try:
            urg.start()
            assert not sim.adjust_mode
            np.testing.assert_array_equal(urg.scan().ranges, _expected(_ramp(), 44, 725, 1))
            answer = sim._answer

            def tm1_lost(cmd):  # inside the adjust mode, TM1's answers are lost
                if cmd != b"TM1":
                    answer(cmd)

            sim._answer = tm1_lost
            with pytest.raises(ScipError):
                urg.sync_time()
            assert not sim.adjust_mode  # TM2 was sent on the way out
        finally:
            urg.close()


def test_the_driver_switches_the_laser_on_for_every_kind_of_scan():
    # a laser that is off (power-up), switched off by QT, by RS and by the end of an MD
    # stream: each scan after it measures, because the driver sends BM first
    with SimulatedUrg(_ramp, scan_period=0.02) as sim:
        urg = Urg.open(sim.path, timeout=2.0)
        urg.scan_attempts = 1  # no recovery to hide a status '10'
        try:
            urg.start()
            assert not sim.laser_on
            want = _expected(_ramp(), 44, 725, 1)
            np.testing.assert_array_equal(urg.scan().ranges, want)
            urg.quiet()
            np.testing.assert_array_equal(urg.scan().ranges, want)
            urg.reset()
            np.testing.assert_array_equal(urg.scan().ranges, want)
            assert len(list(urg.stream(2))) == 2
            np.testing.assert_array_equal(urg.scan().ranges, want)
            sim.laser_on = False  # off behind the driver's back (a reset of its own)
            np.testing.assert_array_equal(urg.scan().ranges, want)
            assert sim.commands.count(b"BM") == 5
        finally:
            urg.close()


def test_a_laser_that_cannot_be_switched_on_is_one_line():
    with SimulatedUrg(_ramp, laser_malfunction=True) as sim:
        urg = Urg.open(sim.path, timeout=1.0)
        try:
            urg.start()
            with pytest.raises(ScipError, match="BM: status '01'.*malfunction") as info:
                urg.scan()
            assert "\n" not in str(info.value) and sim.path in str(info.value)
        finally:
            urg.close()


def _ramp() -> np.ndarray:
    # every step its own reading: 20..4000 mm, with error codes (under 20) at 3 steps
    mm = 20 + (np.arange(769) * 37) % 3981
    mm[[100, 200, 300]] = [0, 7, 19]
    return mm


def _expected(mm, first, last, cluster, cap=None):
    group = np.array(
        [mm[s : min(s + cluster, last + 1)].min() for s in range(first, last + 1, cluster)], float
    )
    if cap is not None:
        group = np.minimum(group, cap)
    return np.where(group < 20, np.nan, group / 1000.0).astype(np.float32)


@pytest.fixture
def sim():
    with SimulatedUrg(_ramp, scan_period=0.02) as s:
        yield s


def test_gd_and_gs_bit_exact_on_a_pty(sim):
    urg = Urg.open(sim.path, timeout=10.0)
    try:
        urg.start()
        scan = urg.scan()
        np.testing.assert_array_equal(scan.ranges, _expected(sim.served[-1], 44, 725, 1))
        assert scan.ranges.shape == (682,)
        scan = urg.scan(100, 400, 3)
        np.testing.assert_array_equal(scan.ranges, _expected(sim.served[-1], 100, 400, 3))
        scan = urg.scan(two_char=True)
        np.testing.assert_array_equal(scan.ranges, _expected(sim.served[-1], 44, 725, 1, 4095))
    finally:
        urg.close()


def test_md_stream_bit_exact_and_in_time_order(sim):
    urg = Urg.open(sim.path, timeout=10.0)
    try:
        urg.start()
        scans = list(urg.stream(5))
        assert len(scans) == 5 and len(sim.served) == 5
        for scan, mm in zip(scans, sim.served):
            np.testing.assert_array_equal(scan.ranges, _expected(mm, 44, 725, 1))
        stamps = [s.timestamp_ms for s in scans]
        assert all(b > a for a, b in zip(stamps, stamps[1:]))
        # host times follow the sensor's clock through the TM offset: within the round trip
        now = time.monotonic()
        assert abs(scans[-1].host_time - now) < 2.0  # generous: a loaded machine
    finally:
        urg.close()


def test_a_stream_stopped_early_is_stopped_on_the_sensor(sim):
    urg = Urg.open(sim.path, timeout=10.0)
    try:
        urg.start()
        stream = urg.stream(50)
        next(stream)
        stream.close()  # the caller stops after one scan of 50: the driver sends QT
        time.sleep(0.1)  # a sensor still streaming would have sent some scans by now
        np.testing.assert_array_equal(urg.scan().ranges, _expected(sim.served[-1], 44, 725, 1))
    finally:
        urg.close()


def test_start_skips_a_stream_an_earlier_program_left_running(sim):
    first = Urg.open(sim.path, timeout=10.0)
    first.start()
    first._send(b"MD0044072501050")  # 50 scans asked for, then the program dies
    time.sleep(0.1)
    first.port.close()
    urg = Urg.open(sim.path, timeout=10.0)
    try:
        urg.start()  # QT, the stream's scans skipped up to QT's reply
        n_served = len(sim.served)
        np.testing.assert_array_equal(urg.scan().ranges, _expected(sim.served[-1], 44, 725, 1))
        assert 1 < n_served < 50 and len(sim.served) == n_served + 1
    finally:
        urg.close()


@pytest.mark.slow
def test_a_scip1_sensor_is_switched_to_scip2():
    with SimulatedUrg(_ramp, scip1=True) as sim:
        urg = Urg.open(sim.path, timeout=2.0)
        try:
            assert urg.start()["AMAX"] == "725"
            assert sim.scip2
            np.testing.assert_array_equal(urg.scan().ranges, _expected(sim.served[-1], 44, 725, 1))
        finally:
            urg.close()


@pytest.mark.parametrize(
    "fault, message",
    [
        ("checksum", "checksum"),
        ("truncate", "truncated"),
        ("garbage", "timestamp|characters|checksum"),
        ("close", "port failed|no answer"),
    ],
)
def test_faults_are_one_line_errors_without_a_hang(fault, message):
    with SimulatedUrg(_ramp) as sim:
        urg = Urg.open(sim.path, timeout=1.0)
        try:
            urg.start()
            urg.scan_attempts = 1  # no recovery: the fault itself is the error
            sim.fault = fault
            t0 = time.monotonic()
            with pytest.raises(ScipError, match=message) as info:
                urg.scan()
            assert time.monotonic() - t0 < 10.0  # the 1 s timeout (and its grace), not a hang
            assert "\n" not in str(info.value) and sim.path in str(info.value)
        finally:
            urg.close()


@pytest.mark.parametrize("fault", ["checksum", "truncate", "garbage"])
def test_the_driver_recovers_each_fault_itself(fault):
    # a fault costs one scan taken again (after QT), whoever calls scan(): the driver counts it
    with SimulatedUrg(_ramp) as sim:
        urg = Urg.open(sim.path, timeout=1.0)
        try:
            urg.start()
            sim.fault = fault
            scan = urg.scan()
            np.testing.assert_array_equal(scan.ranges, _expected(_ramp(), 44, 725, 1))
            assert urg.retries >= 1 and urg.reconnects == 0
        finally:
            urg.close()


def test_a_replugged_laser_is_reopened_and_switched_on_again():
    # the cable pulled for 1.5 s: the port is reopened within the driver's patience, the
    # handshake repeated, and the laser (off at power-up, §8.3) switched on again
    with SimulatedUrg(_ramp) as sim:
        urg = Urg.open(sim.path, timeout=0.5)
        try:
            urg.start()
            urg.patience_s = 10.0
            urg.scan()
            sim.hang_up()
            threading.Timer(1.5, sim.reopen).start()
            scan = urg.scan()
            np.testing.assert_array_equal(scan.ranges, _expected(_ramp(), 44, 725, 1))
            assert urg.reconnects >= 1
            assert sim.commands.count(b"BM") >= 2 and sim.laser_on  # before and after
        finally:
            urg.close()


@pytest.mark.slow
def test_the_24_bit_clock_unwraps():
    # the clock starts 1 s before its wrap at 2^24 ms (the start-up takes some of it); 60
    # scans 0.05 s apart pass it
    with SimulatedUrg(_ramp, scan_period=0.05, clock_start_ms=(1 << 24) - 1000) as sim:
        urg = Urg.open(sim.path, timeout=10.0)
        try:
            urg.start()
            stamps = [s.timestamp_ms for s in urg.stream(60)]
        finally:
            urg.close()
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert stamps[0] < (1 << 24) < stamps[-1]
    assert np.all(np.diff(stamps) < 200)


@pytest.mark.slow
def test_the_clock_drift_is_followed():
    # a sensor clock 1 % fast (a crystal is off by ppm: exaggerated so that 3 s show it);
    # without the rate the last scan's host time would be 30 ms off
    with SimulatedUrg(_ramp, scan_period=0.02, clock_rate=1.01) as sim:
        urg = Urg.open(sim.path, timeout=10.0)
        urg.drift_min_span_s = 1.0
        try:
            urg.start()
            errors = []
            for scan in urg.stream(99):
                errors.append(time.monotonic() - scan.host_time)
            for scan in urg.stream(50):
                errors.append(time.monotonic() - scan.host_time)
        finally:
            urg.close()
    assert abs(urg.clock_rate - 1 / 1.01) < 2e-3
    # each scan's host time precedes its arrival (by the transfer: a few ms, more on a loaded
    # machine), never after it; without the rate the last scans would be stamped 30 ms
    # later, after they arrived: impossible
    late = float(np.median(errors[-20:]))
    assert late > -0.002
    naive = (scan.timestamp_ms - urg._anchor_ms) / 1000.0 * (1 - 1 / 1.01)
    assert naive > 0.025 and late - naive < -0.002


def test_a_missing_port_is_one_line():
    with pytest.raises(InputError, match="no-such-port"):
        Urg.open("/dev/no-such-port-for-drivable", timeout=0.1)


# -------------------------------------------------------------- the command line


def test_scan_records_what_the_laser_served(tmp_path):
    from drivable.sim.rig import simulated_rig

    out = tmp_path / "scans.npz"
    with simulated_rig("stepfield", start_deg=(0.0, 30.0), scan_period=0.01) as rig:
        code, _, err = run_cli(
            "scan", "--laser", rig.laser.path, "--count", "120", "--tilt", "30", "--out", out
        )
        assert code == 0, err
        served = np.stack(rig.laser.served)
    sweep = read_sweep(out)
    # 120 scans: two MD requests (99 + 21), every reading as served, steps 44-725
    assert sweep.shape == (120, 682) and served.shape == (120, 769)
    mm = served[:, 44:726]
    np.testing.assert_array_equal(
        sweep.ranges, np.where(mm < 20, np.nan, mm / 1000.0).astype(np.float32)
    )
    np.testing.assert_allclose(sweep.joints, np.tile(np.radians([0.0, 30.0]), (120, 1)))
    assert np.isclose(sweep.angle_min, -340 * 2 * np.pi / 1024)
    assert (sweep.range_min, sweep.range_max) == (0.02, 5.6)
    assert np.all(np.diff(sweep.stamps) > 0)
    # the stepfield's floor in front of a laser 0.45 m up tilted 30 deg down: the beam
    # straight ahead meets it 0.45 / sin(30 deg) = 0.9 m away (the floor's stones vary it)
    assert abs(np.nanmedian(sweep.ranges[:, 340]) - 0.9) < 0.15


def test_scan_rides_out_a_damaged_scan(tmp_path):
    out = tmp_path / "scans.npz"
    with SimulatedUrg(_ramp, scan_period=0.01) as sim:
        sim.fault = "truncate"  # the first scan streamed comes truncated
        code, _, err = run_cli(
            "scan", "--laser", sim.path, "--count", "3", "--out", out, "--timeout", "1.0"
        )
    assert code == 0, err
    want = _expected(_ramp(), 44, 725, 1)
    np.testing.assert_array_equal(read_sweep(out).ranges, np.tile(want, (3, 1)))


def test_scan_rides_out_a_laser_that_stalls(tmp_path):
    # silent for 3 s after every 5th scan (a stream pauses, commands are lost): the driver
    # stops the stream, reopens the port where QT goes unanswered, and streams the rest
    from drivable.sim.faults import parse_faults

    out = tmp_path / "scans.npz"
    with SimulatedUrg(_ramp, scan_period=0.01, faults=parse_faults("stall=5:3")) as sim:
        code, _, err = run_cli("scan", "--laser", sim.path, "--count", "20", "--out", out)
        stalls = sim.faults.injected.get("stall", 0)
    assert code == 0, err
    assert stalls >= 3
    want = _expected(_ramp(), 44, 725, 1)
    np.testing.assert_array_equal(read_sweep(out).ranges, np.tile(want, (20, 1)))


def test_scan_from_a_laser_gone_exits_3_and_keeps_what_it_took(tmp_path):
    from drivable.sim.faults import parse_faults

    out = tmp_path / "scans.npz"
    out.write_bytes(b"a good earlier file")
    with SimulatedUrg(_ramp, scan_period=0.01, faults=parse_faults("stall=4:60")) as sim:
        code, _, err = run_cli(
            "scan", "--laser", sim.path, "--count", "10", "--out", out,
            "--timeout", "0.5", "--device-timeout", "2",
        )  # fmt: skip
    assert code == 3, err
    line = one_error_line(err)
    assert sim.path in line and "scans.partial.npz" in line
    assert out.read_bytes() == b"a good earlier file"
    kept = read_sweep(tmp_path / "scans.partial.npz")
    want = _expected(_ramp(), 44, 725, 1)
    np.testing.assert_array_equal(kept.ranges, np.tile(want, (4, 1)))


def test_scan_with_a_port_that_is_no_laser(tmp_path):
    code, _, err = run_cli("scan", "--laser", tmp_path / "nothing", "--out", tmp_path / "s.npz")
    assert code == 2 and "cannot open the laser's port" in one_error_line(err)
    code, _, err = run_cli("scan", "--laser", "x", "--out", tmp_path / "s.npz", "--count", "0")
    assert code == 2 and "--count" in one_error_line(err)


@pytest.mark.parametrize("scene", [["floor"], ["--scene", "floor"]])
def test_simulate_device_prints_a_port_that_answers(scene):
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "drivable", "simulate", "device", *scene, "--seconds", "20"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        path = proc.stdout.readline().strip()
        urg = Urg.open(path, timeout=2.0)
        try:
            assert urg.start()["MODL"].startswith("URG-04LX")
            ranges = urg.scan().ranges
        finally:
            urg.close()
        # the laser 0.45 m over the flat floor, tilted 30 deg down (the default): straight
        # ahead it meets the floor 0.45 / sin(30 deg) = 0.9 m away
        assert ranges.shape == (682,) and abs(ranges[340] - 0.9) < 0.08
    finally:
        proc.terminate()
        proc.wait(10)


def test_simulate_device_refuses_two_different_scenes(tmp_path):
    code, _, err = run_cli("simulate", "device", "stepfield", "--scene", "floor")
    assert code == 2 and "differ" in one_error_line(err)
    code, _, err = run_cli("simulate", "device", "--scene", "moon")
    assert code == 2 and "unknown scene" in one_error_line(err)


def test_a_scan_is_stamped_at_its_middle_beam(sim):
    """SCIP 2.0's time stamp is that of step 0 (C-42-03320B p. 12); a turn of 1024 steps
    takes 60 / SCAN s (the simulated URG turns in 0.02 s: SCAN 3000 rpm). A scan of steps
    44-725 is stamped 384.5 steps later, the time of its middle beam."""
    from drivable.devices.record import sweep_of_scans
    from drivable.geometry import roll_tilt_mount

    urg = Urg.open(sim.path, timeout=10.0)
    try:
        urg.start()
        assert urg.parameters["SCAN"] == "3000"
        assert urg.step_time == pytest.approx(0.02 / 1024)
        scan = urg.scan(44, 725)
        sweep = sweep_of_scans(urg, [scan], np.zeros((1, 2)), roll_tilt_mount())
    finally:
        urg.close()
    assert sweep.stamps[0] == pytest.approx(scan.host_time + 384.5 * 0.02 / 1024)


class TricklePort:
    """A port that answers every read with a byte and never a line feed."""

    in_waiting = 1
    is_open = True

    def write(self, data):
        return len(data)

    def read(self, n):
        time.sleep(0.0005)
        return b"x"

    def close(self):
        pass


def test_a_port_that_never_ends_a_line_is_one_line_not_a_hang():
    urg = Urg(TricklePort(), timeout=0.2, name="trickle")
    t0 = time.monotonic()
    with pytest.raises(ScipError, match="trickle: (more than 1024 characters|no answer)"):
        urg.start()
    assert time.monotonic() - t0 < 10.0


@pytest.mark.parametrize(
    "key, value, says",
    [
        ("ARES", "0", "ARES and SCAN must be above 0"),
        ("SCAN", "0", "ARES and SCAN must be above 0"),
        ("ARES", "abc", "ARES is 'abc', not a whole number"),
        ("AFRT", "3.5", "AFRT is '3.5', not a whole number"),
        ("ARES", "9" * 5000, "a line of 5008 characters"),
        ("AFRT", "800", "are not in order"),
        ("DMIN", "5600", "DMIN 5600 is not below DMAX 5600"),
    ],
)
def test_a_lying_pp_is_one_line(key, value, says):
    # C-42-03320B §8.12's parameters, each made impossible in turn
    table = {"DMIN": "20", "DMAX": "5600", "ARES": "1024", "AMIN": "44", "AMAX": "725",
             "AFRT": "384", "SCAN": "600", key: value}  # fmt: skip
    out = b"PP\n00P\n"
    for k, v in table.items():
        body = f"{k}:{v}".encode()
        out += body + b";" + bytes([checksum(body)]) + b"\n"
    replies = {**HAND_REPLIES, b"PP": out + b"\n"}
    urg = Urg(ScriptedPort(replies), timeout=0.2, name="liar")
    with pytest.raises(ScipError) as info:
        urg.start()
    assert str(info.value).startswith("liar: ") and says in str(info.value)
    assert "\n" not in str(info.value)


def test_the_drivers_have_the_device_interfaces():
    # what the commands and the runtime use of a laser and a servo board, checked on the
    # real drivers against the simulated devices
    from drivable.devices import Laser, ServoBoard
    from drivable.devices.scip import open_laser
    from drivable.devices.servo import DrivableBoard
    from drivable.sim.rig import simulated_rig

    with simulated_rig("floor", scan_period=0.02) as rig:
        urg = open_laser(rig.laser.path, timeout=2.0)  # started: its PP read
        board = DrivableBoard.open(rig.board.path, timeout=2.0)
        try:
            assert isinstance(urg, Laser) and isinstance(board, ServoBoard)
            assert not isinstance(board, Laser)
        finally:
            urg.close()
            board.close()


class EndlessQtPort:
    """A port that answers QT with its echo and 00, then lines without end."""

    in_waiting = 0
    is_open = True

    def __init__(self):
        self.out = bytearray()

    def write(self, data):
        if data.startswith(b"QT"):
            self.out += b"QT\n00P\n"
        return len(data)

    def read(self, n):
        if not self.out:
            self.out += b"MD004407250100\n"  # lines, each ended, for ever
        chunk, self.out[:] = bytes(self.out), b""
        return chunk

    def close(self):
        pass


def test_a_qt_answered_by_lines_without_end_is_one_line_not_a_hang():
    """Issue #48 (3): quiet()'s drain after QT's 00 read for ever; it stops at the longest
    reply SCIP 2.0 has (MAX_REPLY_LINES) with one line naming the port."""
    urg = Urg(EndlessQtPort(), timeout=0.2, name="endless")
    t0 = time.monotonic()
    with pytest.raises(ScipError, match="endless: QT: a reply of more than 128 lines"):
        urg.quiet()
    assert time.monotonic() - t0 < 10.0

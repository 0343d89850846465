"""The live robot against a misbehaving sensor head (thesis appendix A's robot, with the
faults real hardware has): every fault kind is survived or ends the run with exit code 3,
no traceback reaches the terminal, and the status line counts what happened.

Time bounds here are generous (10 s and more): a busy machine delays everything, and the
tests must not fail for that. What the loop achieves on a quiet machine (recovery within
about a second of a fault ending) is measured by ``benchmarks/soak.py``."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("serial", reason="pyserial: pip install 'drivable[devices]'")

from drivable.errors import InputError
from drivable.sim.faults import parse_faults
from drivable.sweep import read_sweep

pytestmark = pytest.mark.slow  # a live robot or a cluster: the quick loop skips it

FAST = ["--laser-turn", "0.005", "--scans", "30"]


def _run(tmp_path, faults: str, sweeps: int = 3, *extra):
    return subprocess.run(
        [sys.executable, "-m", "drivable", "run", "--simulate", "floor", "--sweeps",
         str(sweeps), *FAST, "--out", str(tmp_path / "run"), "--faults", faults, *extra],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip


def _last_status(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.startswith("status:")]
    assert lines, stderr
    return lines[-1]


def _count(status: str, what: str) -> int:
    """The number before ``what`` in a status line."""
    head = status.split(f" {what}")[0]
    return int(head.split()[-1])


@pytest.mark.parametrize(
    "faults, counted",
    [
        ("drop=0.08,seed=3", "scans taken again"),
        ("damage=0.08,seed=3", "scans taken again"),
        ("busy=0.08,seed=3", "scans taken again"),
        ("delay=0.08:1.4,seed=3", "late replies used"),
        ("close=2.5:1.5", "reconnects"),
        ("reset=2,seed=3", "sweeps failed and asked again"),
        ("stall=40:2", "scans taken again"),
    ],
    ids=["drop", "damage", "busy", "delay", "close", "reset", "stall"],
)
def test_each_fault_kind_is_survived_and_counted(tmp_path, faults, counted):
    done = _run(tmp_path, faults, 3, "--device-timeout", "60")
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    assert "3 sweeps mapped" in done.stdout
    assert "3 sweep files, the map of 3 sweeps" in " ".join(done.stdout.split())
    # the last status line a second before the end may predate the fault: the counters only
    # grow, so the largest is the one that counts
    statuses = [ln for ln in done.stderr.splitlines() if ln.startswith("status:")]
    assert max(_count(s, counted) for s in statuses) >= 1, statuses[-3:]
    out = tmp_path / "run"
    for k in range(3):  # every good sweep is in the map, whole
        assert read_sweep(out / f"sweep_{k:03d}.npz").shape == (30, 682)
    assert json.loads((out / "summary.json").read_text())["sweeps"] == 3


def test_sweeps_resume_after_the_laser_comes_back(tmp_path):
    """The port away for 1.5 s twice: after each outage the next scan is taken soon (within
    10 s here, a bound a loaded machine keeps), and every sweep offered reaches the map."""
    from drivable.runtime import RobotSpec, build_robot

    faults = parse_faults("close=3:1.5")
    spec = RobotSpec(
        tmp_path / "run", simulate="floor", sweeps=6, laser_turn=0.005, scans=30, faults=faults
    )
    robot = build_robot(spec)
    assert robot.run(6, timeout=300) == 6
    outages = robot.rig.schedule.outages
    assert outages, "no outage happened while the robot ran"
    stamps = np.concatenate(
        [read_sweep(p).stamps for p in sorted((tmp_path / "run").glob("sweep_*.npz"))]
    )
    for down, up in outages:
        assert not ((stamps > down + 0.05) & (stamps < up - 0.05)).any()  # nothing while away
        after = stamps[stamps > up]
        if after.size:
            assert after.min() - up < 10.0
    assert robot.outputs.received == 6 and robot.outputs.written == 6
    assert robot.health.reconnects >= 1


def test_a_laser_gone_for_good_ends_the_run_with_exit_3_and_the_map_written(tmp_path):
    done = _run(tmp_path, "close=3:600", 50, "--device-timeout", "2")
    assert done.returncode == 3, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("error: laser: gone for") and "s (" in last
    out = tmp_path / "run"
    mapped = json.loads((out / "summary.json").read_text())["sweeps"]
    assert mapped >= 1 and len(list(out.glob("sweep_*.npz"))) == mapped


def test_a_board_that_lets_no_sweep_finish_is_down(tmp_path):
    """Issue #48, 4: a board that resets every 0.1 s lets every scan through and no sweep
    finish, and every reconnect succeeds: past --device-timeout with no sweep done it is
    down, exit 3 naming the board's reset (before: the run never ended)."""
    done = _run(tmp_path, "reset=0.1", 3, "--device-timeout", "2")
    assert done.returncode == 3, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and "gone for" in last and "the board reset" in last


def test_ctrl_c_while_the_laser_is_away_stops_soon_and_keeps_the_map(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", "--simulate", "floor", *FAST, "--out",
         str(tmp_path / "run"), "--faults", "close=3:600", "--device-timeout", "600"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while "laser recovering" not in (line := proc.stderr.readline()):
            assert time.monotonic() < deadline and proc.poll() is None, line
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        proc.kill()
    assert proc.returncode == 0, stderr
    assert took < 10.0  # about a second on a quiet machine; generous for a loaded one
    assert "Traceback" not in stderr
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["sweeps"] >= 1


@pytest.mark.parametrize(
    "spec, says",
    [
        ("drop=2", "drop: '2' is not a number in [0, 1]"),
        ("close=5", "unknown fault 'close=5'"),
        ("explode=1", "unknown fault 'explode=1'"),
        ("drop", "is not KIND=VALUE"),
    ],
)
def test_a_bad_fault_spec_is_one_line(spec, says):
    with pytest.raises(InputError, match=says.replace("[", r"\[").replace("]", r"\]")):
        parse_faults(spec)

"""Every device command rides out every fault kind of the simulated head (issue #46): the
laser off until BM (the simulated URG, as C-42-03320B says), a scan dropped, late, damaged,
answered busy, the laser silent for a while, its port gone and back. `scan --count`,
`scan --plan` and `calibrate record` each finish with every scan taken (`run` is tested so
in test_faults.py)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import needs, run_cli

from drivable.sim.faults import parse_faults
from drivable.sim.rig import simulated_rig
from drivable.sweep import read_sweep

FAULTS = {
    "laser off until BM": "",
    "drop": "drop=0.15,seed=3",
    "delay": "delay=0.15:0.6,seed=3",
    "damage": "damage=0.15,seed=3",
    "busy": "busy=0.15,seed=3",
    "stall": "stall=7:2",
    "close": "close=1:0.7",
}


def _rig(spec: str):
    return simulated_rig(
        "floor", start_deg=(0.0, 30.0), scan_period=0.02, faults=parse_faults(spec) or None
    )


@needs("serial", reason="pip install 'drivable[devices]'")
@pytest.mark.parametrize("kind", list(FAULTS))
def test_scan_count_survives(tmp_path, kind):
    out = tmp_path / "s.npz"
    with _rig(FAULTS[kind]) as rig:
        code, _, err = run_cli(
            "scan", "--laser", rig.laser.path, "--count", "100", "--tilt", "30", "--out", out,
            "--timeout", "0.5",
        )  # fmt: skip
        injected = dict(rig.laser.faults.injected) if rig.laser.faults else {}
    assert code == 0, err
    sweep = read_sweep(out)
    assert sweep.shape == (100, 682) and np.all(np.diff(sweep.stamps) > 0)
    # the floor 0.45 m below a laser tilted 30 deg down: 0.9 m ahead
    assert abs(np.nanmedian(sweep.ranges[:, 340]) - 0.9) < 0.1
    if kind != "laser off until BM":  # every kind meets the stream's scans too
        assert injected.get(kind, 0) >= 1, injected


@needs("serial", reason="pip install 'drivable[devices]'")
@pytest.mark.parametrize("kind", list(FAULTS))
def test_scan_plan_survives(tmp_path, kind):
    out = tmp_path / "s.npz"
    with _rig(FAULTS[kind]) as rig:
        code, _, err = run_cli(
            "scan", "--laser", rig.laser.path, "--servo", rig.board.path, "--plan", "nod",
            "--scans", "20", "--out", out, "--timeout", "0.5",
        )  # fmt: skip
        injected = dict(rig.laser.faults.injected) if rig.laser.faults else {}
    assert code == 0, err
    sweep = read_sweep(out)
    assert sweep.shape == (20, 682) and sweep.pwm.shape == (20, 2)
    assert np.degrees(sweep.joints[-1, 1]) == pytest.approx(44.0, abs=0.06)
    if kind != "laser off until BM":
        assert sum(injected.values()) >= 1, injected


@needs("serial", reason="pip install 'drivable[devices]'")
@pytest.mark.parametrize("kind", list(FAULTS))
def test_calibrate_record_survives(tmp_path, kind):
    out = tmp_path / "tilt_log.npz"
    with _rig(FAULTS[kind]) as rig:
        code, _, err = run_cli(
            "calibrate", "record", "--laser", rig.laser.path, "--servo", rig.board.path,
            "--axis", "tilt", "--protocol", "coarse", "--step", "150", "--scans-per-command",
            "2", "--out", out, "--timeout", "0.5",
        )  # fmt: skip
    assert code == 0, err
    log = dict(np.load(out))
    assert log["ranges"].shape[:2] == (log["pwm"].size, 2) and log["pwm"].size >= 6


@needs("serial", reason="pip install 'drivable[devices]'")
def test_a_plan_the_servos_cannot_reach_is_one_line(tmp_path):
    """#46: roll90 on the thesis' roll servo (+-25.9 deg) was clipped without a word (scan) or
    ended as a device gone after 11 s (run); pan drove the roll joint of a roll-tilt board."""
    import time

    from helpers import one_error_line

    out = tmp_path / "s.npz"
    with _rig("") as rig:
        ports = ["--laser", rig.laser.path, "--servo", rig.board.path, "--out", out]
        code, _, err = run_cli("scan", *ports, "--plan", "roll90", "--scans", "10")
        assert code == 2 and "roll at 90 deg is outside its reach -25.9 .. 25.9" in err
        assert "--clip clips" in one_error_line(err) and not out.exists()
        code, _, err = run_cli("scan", *ports, "--plan", "pan")
        assert code == 2 and "pan turns a pan-tilt mount" in one_error_line(err)
        code, _, err = run_cli("scan", *ports, "--plan", "roll90", "--scans", "10", "--clip")
        assert code == 0, err
        assert "clipped: roll 10 of 10 angles to -25.9 .. 25.9" in " ".join(err.split())
        assert abs(np.degrees(read_sweep(out).joints[:, 0])).max() < 26.0
    t0 = time.monotonic()
    code, _, err = run_cli(
        "run", "--simulate", "floor", "--plan", "roll90", "--sweeps", "1", "--out",
        tmp_path / "run",
    )  # fmt: skip
    assert code == 2 and "roll at 90 deg is outside its reach" in one_error_line(err)
    assert "--roll-servo wide" in one_error_line(err)
    assert time.monotonic() - t0 < 60  # refused at the start, not a device gone later
    assert not (tmp_path / "run").exists()
    code, out_text, err = run_cli(
        "run", "--simulate", "floor", "--plan", "roll90", "--roll-servo", "wide", "--sweeps",
        "1", "--scans", "20", "--laser-turn", "0.01", "--out", tmp_path / "run",
    )  # fmt: skip
    assert code == 0, err
    roll = np.degrees(read_sweep(tmp_path / "run" / "sweep_000.npz").joints[:, 0])
    assert roll.min() == pytest.approx(-90.0, abs=0.1) and roll.max() == pytest.approx(90, abs=0.1)


@needs("serial", reason="pip install 'drivable[devices]'")
def test_roll90_on_the_board_with_the_wide_roll_servo(tmp_path):
    """#46: Fig. 4.2 right on the live path. With --roll-servo wide the board's roll channel
    gets the wide servo's limits (L 0 1843 4608, beyond the firmware's power-up 3475-4375),
    the sweep rolls to +90 and -90 deg, and a coarse roll calibration (6 to 90 deg) fits the
    servo's own line (15.35 ticks/deg, hardware.WIDE_SERVO)."""
    import json

    from drivable.hardware import WIDE_SERVO

    out = tmp_path / "s.npz"
    rig = simulated_rig("floor", start_deg=(0.0, 30.0), scan_period=0.02, roll_servo=WIDE_SERVO)
    with rig:
        ports = ["--laser", rig.laser.path, "--servo", rig.board.path]
        code, _, err = run_cli(
            "scan", *ports, "--plan", "roll90", "--scans", "10", "--roll-servo", "wide",
            "--out", out, "--timeout", "0.5",
        )  # fmt: skip
        assert code == 0, err
        assert rig.board.limits[0] == [1843, 4608] and rig.board.limits[1] == [3475, 4375]
        roll = np.degrees(read_sweep(out).joints[:, 0])
        assert roll.max() == pytest.approx(90.0, abs=0.1) and roll.min() == pytest.approx(
            -90.0, abs=0.1
        )
        real = np.array(rig.real_deg)[-10:, 0]  # the servo's own angles at the scans
        assert real.max() > 89.0 and real.min() < -89.0
        log = tmp_path / "roll_log.npz"
        code, _, err = run_cli(
            "calibrate", "record", *ports, "--axis", "roll", "--roll-servo", "wide",
            "--protocol", "coarse", "--step", "90", "--scans-per-command", "1", "--out", log,
            "--timeout", "0.5",
        )  # fmt: skip
        assert code == 0, err
    code, _, err = run_cli("calibrate", "fit", log, "--out", tmp_path / "roll.json")
    assert code == 0, err
    fit = json.loads((tmp_path / "roll.json").read_text())
    assert fit["ticks_per_degree"] == pytest.approx(WIDE_SERVO.ticks_per_degree, rel=0.01)
    assert fit["offset_ticks"] == pytest.approx(WIDE_SERVO.offset_ticks, abs=10)


@needs("serial", reason="pip install 'drivable[devices]'")
def test_the_wide_servos_limits_are_sent_again_after_a_board_reset():
    """A reset brings back the firmware's power-up limits (firmware/servo.c): the driver sends
    the wide servo's again whenever it starts the board (the runtime's reopen after a
    fault), and a command below 3475 ticks goes through again."""
    from drivable.devices.servo import DrivableBoard, roll_tilt_joints
    from drivable.errors import DeviceError
    from drivable.hardware import WIDE_SERVO

    with simulated_rig("floor", roll_servo=WIDE_SERVO) as rig:
        board = DrivableBoard.open(rig.board.path, timeout=1.0)
        try:
            roll, _ = roll_tilt_joints(board, roll=WIDE_SERVO)
            board.set_ticks(0, roll.ticks(-80.0))
            rig.board.reset()
            assert rig.board.limits[0] == [3475, 4375]
            with pytest.raises(DeviceError, match="outside its limits"):
                board.set_ticks(0, roll.ticks(-80.0))
            board.reopen()
            assert rig.board.limits[0] == [1843, 4608]
            board.set_ticks(0, roll.ticks(-80.0))
            assert board.get_ticks(0) == roll.ticks(-80.0)
        finally:
            board.close()

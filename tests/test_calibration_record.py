"""``drivable calibrate record`` against the simulated head (thesis 3.3, 4.2): the servo
stepped through a protocol over the simulated floor, the laser and the board driven over
their ptys by the real drivers; the log that comes out is fitted by ``calibrate fit`` and
gives back the simulated servo's line and dead band. An interrupted recording keeps its
log, and resumes."""

from __future__ import annotations

import pytest
from helpers import needs, run_cli

pytestmark = needs("serial", reason="pyserial: pip install 'drivable[devices]'")


class Interrupt(Exception):
    pass


@pytest.mark.slow
def test_a_recorded_log_fits_the_simulated_servo_and_survives_an_interruption(tmp_path):
    from drivable.calibration import calibrate, read_calibration_log
    from drivable.calibration.record import axis_geometry, calibration_plan, record_calibration
    from drivable.devices.scip import Urg
    from drivable.devices.servo import DrivableBoard, roll_tilt_joints
    from drivable.sim.rig import simulated_rig

    out = tmp_path / "tilt_log.npz"
    # a quick laser (40 turns a second, the URG-04LX's 10 a second would take a minute)
    with simulated_rig("floor", seed=3, scan_period=0.025, start_deg=(0.0, 20.0)) as rig:
        urg = Urg.open(rig.laser.path, timeout=1.0)
        urg.start()
        board = DrivableBoard.open(rig.board.path)
        joints = roll_tilt_joints(board)  # the thesis' servo line, uncalibrated
        plan = calibration_plan(joints[1].model, "fit")
        h, r = axis_geometry("tilt", rig.mount)
        assert (h, r) == pytest.approx((0.41, 0.04))

        def stop_at_100(done, total):
            if done == 100:
                raise Interrupt

        with pytest.raises(Interrupt):
            record_calibration(urg, joints, "tilt", plan, out, scans_per_command=3,
                               axis_height=h, radius=r, progress=stop_at_100)  # fmt: skip
        partial = read_calibration_log(out)  # a valid log of what was done
        assert partial.pwm.tolist() == plan.pwm[:100].tolist()
        assert partial.ranges.shape[:2] == (100, 3)
        assert not bool(partial.extra["complete"])
        log = record_calibration(urg, joints, "tilt", plan, out, scans_per_command=3,
                                 axis_height=h, radius=r, resume=True)  # fmt: skip
        assert log["pwm"].tolist() == plan.pwm.tolist() and bool(log["complete"])
        # a resume of another protocol is refused, naming the file
        with pytest.raises(Exception, match="cannot resume"):
            record_calibration(urg, joints, "tilt", calibration_plan(joints[1].model, "coarse"),
                               out, axis_height=h, radius=r, resume=True)  # fmt: skip
        board.close()
        urg.close()
        servo = rig.servos.models[1]
    result = calibrate(read_calibration_log(out))
    # the simulated servo's line (its inputs: 17.3913 ticks/deg, 3500 ticks at 0 deg)
    assert result["ticks_per_degree"] == pytest.approx(servo.ticks_per_degree, rel=0.01)
    assert result["offset_ticks"] == pytest.approx(servo.offset_ticks, abs=3)
    # its dead band of 7.5 ticks, read from the stairs in whole ticks
    assert abs(result["deadband_ticks"] - servo.deadband_ticks) <= 1.0
    code, _, err = run_cli("calibrate", "fit", str(out), "--out", str(tmp_path / "tilt.json"))
    assert code == 0, err


def test_record_refuses_an_existing_log_without_resume_and_a_missing_one_with_it(tmp_path):
    existing = tmp_path / "log.npz"
    existing.write_bytes(b"a good log")
    code, _, err = run_cli("calibrate", "record", "--laser", "/dev/null", "--servo",
                           "/dev/null", "--out", str(existing))  # fmt: skip
    assert code == 2 and "exists: --resume" in err and len(err.strip().splitlines()) == 1
    assert existing.read_bytes() == b"a good log"
    code, _, err = run_cli("calibrate", "record", "--laser", "/dev/null", "--servo",
                           "/dev/null", "--out", str(tmp_path / "new.npz"), "--resume")  # fmt: skip
    assert code == 2 and "nothing to resume" in err


@pytest.mark.slow
def test_a_recorded_repeatability_log_gives_the_three_series(tmp_path):
    """Thesis 4.2.3's three series recorded on the simulated head: standing, from 10 deg
    below, from a random angle near; ``calibrate repeatability`` reads the log as it is, and
    standing still spreads least (only the jitter; an approach adds where it stops)."""
    from drivable.calibration import read_calibration_log, repeatability
    from drivable.calibration.record import axis_geometry, calibration_plan, record_calibration
    from drivable.devices.scip import Urg
    from drivable.devices.servo import DrivableBoard, roll_tilt_joints
    from drivable.sim.rig import simulated_rig

    out = tmp_path / "rep.npz"
    with simulated_rig("floor", seed=5, scan_period=0.025) as rig:
        urg = Urg.open(rig.laser.path, timeout=1.0)
        urg.start()
        board = DrivableBoard.open(rig.board.path)
        joints = roll_tilt_joints(board)
        plan = calibration_plan(joints[1].model, "repeatability", approaches=25)
        h, r = axis_geometry("tilt", rig.mount)
        record_calibration(urg, joints, "tilt", plan, out, axis_height=h, radius=r,
                           scans_per_command=1)  # fmt: skip
        board.close()
        urg.close()
    rows = {row["series"]: row for row in repeatability(read_calibration_log(out))}
    assert set(rows) == {"still", "from 35 deg", "from random 45 +- 5 deg"}
    assert all(row["scans"] == 25 for row in rows.values())
    assert all(abs(row["mean_deg"] - 45.0) < 1.0 for row in rows.values())
    assert rows["still"]["std_deg"] < rows["from random 45 +- 5 deg"]["std_deg"]

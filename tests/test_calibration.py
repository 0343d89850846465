import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from drivable.calibration import (
    apply_calibrations,
    calibrate,
    ground_distance,
    read_calibration_log,
    repeatability,
    servo_angle_deg,
)
from drivable.cli import app
from drivable.errors import InputError
from drivable.io._atomic import write_npz_atomic
from drivable.sim import build_scene, simulate_sweep
from drivable.sim.scanner import simulate_calibration, simulate_repeatability
from drivable.sweep import Sweep, assemble, write_sweep

runner = CliRunner()


def _log(tmp_path, name="log.npz", **kw):
    data = simulate_calibration(**kw)
    write_npz_atomic(tmp_path / name, data)
    return read_calibration_log(tmp_path / name), data


def test_hand_computed_ground_distance_and_angle():
    # one scan, floor h below the axis, laser r above it, tilt beta: the beam at phi meets the
    # floor where cos(phi) d = (h + r cos beta) / sin beta (eq. 3.6 is exact on a floor)
    h, r, beta = 0.41, 0.04, np.radians(30.0)
    phi = np.radians(np.arange(-5, 6) * 0.5)
    x_floor = (h + r * np.cos(beta)) / np.sin(beta)
    ranges = (x_floor / np.cos(phi))[None, None, :]
    d, used, rejected = ground_distance(ranges, phi, centre=0.0, k=5)
    assert abs(d[0] - x_floor) < 1e-9 and used[0] == 11 and rejected[0] == 0
    assert abs(servo_angle_deg(d, h=h, r=r)[0] - 30.0) < 1e-9
    # eqs. 3.7-3.9 by hand
    c = np.hypot(x_floor, r)
    assert abs(180 - np.degrees(np.arccos(r / c)) - np.degrees(np.arccos(h / c)) - 30.0) < 1e-9


@pytest.mark.parametrize("axis", ["tilt", "roll"])
@pytest.mark.parametrize("spoil", [0.0, 0.1])
def test_calibration_recovers_the_servo(tmp_path, axis, spoil):
    log, truth = _log(tmp_path, axis=axis, spoil_share=spoil, seed=1)
    res = calibrate(log)
    m, b = float(truth["true_ticks_per_degree"]), float(truth["true_offset_ticks"])
    assert abs(res["ticks_per_degree"] / m - 1) < 0.01
    assert abs(res["offset_ticks"] - b) / m < 0.3  # degrees
    assert abs(res["deadband_ticks"] - truth["true_deadband_ticks"]) <= 2


def test_spoiled_log_gives_the_same_result(tmp_path):
    clean = calibrate(_log(tmp_path, "a.npz", seed=4)[0])
    spoiled = calibrate(_log(tmp_path, "b.npz", seed=4, spoil_share=0.1)[0])
    assert abs(clean["ticks_per_degree"] - spoiled["ticks_per_degree"]) < 0.02
    assert abs(clean["offset_ticks"] - spoiled["offset_ticks"]) < 0.5
    assert spoiled["readings_rejected"] > clean["readings_rejected"]


def test_repeatability_series(tmp_path):
    write_npz_atomic(tmp_path / "r.npz", simulate_repeatability(seed=2))
    rows = {
        r["series"]: r["std_deg"] for r in repeatability(read_calibration_log(tmp_path / "r.npz"))
    }
    still, fixed, rand = rows.values()
    assert still < fixed < rand  # thesis 4.2.3: 0.0918 < 0.1470 < 0.2497
    assert 0.05 < still < 0.2 and 0.15 < rand < 0.35


def test_bad_logs(tmp_path):
    _, data = _log(tmp_path, seed=0)
    cases = {
        "no floor": (dict(ranges=np.zeros_like(data["ranges"])), "no floor in view"),
        "too few": (dict(pwm=data["pwm"][:2], ranges=data["ranges"][:2]), "at least 3"),
        "geometry": (dict(axis_height=np.float64(50.0)), "c < h"),
        "mismatch": (dict(ranges=data["ranges"][:-1]), "'ranges' has"),
    }
    for name, (over, message) in cases.items():
        bad = {**data, **over}
        write_npz_atomic(tmp_path / f"{name}.npz", bad)
        with pytest.raises(InputError, match=message) as err:
            calibrate(read_calibration_log(tmp_path / f"{name}.npz"))
        assert "\n" not in str(err.value)


def test_calibrated_pwm_sweep_assembles_like_angles(tmp_path):
    sweep, _ = simulate_sweep(build_scene("floor"), seed=0)
    # exact calibrations give exactly the recorded (commanded) angles
    from drivable.hardware import ROLL_SERVO, TILT_SERVO

    paths = []
    for name, servo in (("roll", ROLL_SERVO), ("tilt", TILT_SERVO)):
        p = tmp_path / f"{name}.json"
        p.write_text(
            json.dumps(
                {"ticks_per_degree": servo.ticks_per_degree, "offset_ticks": servo.offset_ticks}
            )
        )
        paths.append(p)
    pwm_only = Sweep(
        sweep.ranges, sweep.angle_min, sweep.angle_increment, sweep.mount, None, sweep.pwm
    )
    exact = assemble(apply_calibrations(pwm_only, paths)[0])
    np.testing.assert_allclose(exact.points, assemble(sweep).points, atol=1e-9)
    # fitted from a simulated log: the floor comes out where the angle sweep puts it
    write_npz_atomic(tmp_path / "tilt.npz", simulate_calibration("tilt", seed=3))
    res = runner.invoke(
        app,
        ["calibrate", "fit", str(tmp_path / "tilt.npz"), "--out", str(tmp_path / "tilt_fit.json")],
    )
    assert res.exit_code == 0, res.output
    assert (tmp_path / "tilt_fit_fit.png").exists() and (tmp_path / "tilt_fit_stairs.png").exists()
    fitted = assemble(apply_calibrations(pwm_only, [paths[0], tmp_path / "tilt_fit.json"])[0])
    ref = assemble(sweep)
    assert np.array_equal(fitted.index, ref.index)
    near = np.hypot(ref.points[:, 0], ref.points[:, 1]) < 3.0
    assert np.median(np.abs(fitted.points[near, 2] - ref.points[near, 2])) < 0.01
    # and through the command line
    write_sweep(tmp_path / "pwm.npz", pwm_only)
    res = runner.invoke(
        app,
        [
            "assemble",
            str(tmp_path / "pwm.npz"),
            "--out",
            str(tmp_path / "c.npy"),
            "--calibration",
            str(paths[0]),
            "--calibration",
            str(paths[1]),
        ],
    )
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app, ["assemble", str(tmp_path / "pwm.npz"), "--out", str(tmp_path / "d.npy")]
    )
    assert res.exit_code == 2 and "--calibration" in res.output


def test_warning_when_the_plan_steps_under_the_dead_band(tmp_path):
    from drivable.hardware import scan_plan

    cal = tmp_path / "tilt.json"
    cal.write_text(
        json.dumps({"ticks_per_degree": 17.3913, "offset_ticks": 3500.0, "deadband_ticks": 8.0})
    )
    roll = tmp_path / "roll.json"
    roll.write_text(json.dumps({"ticks_per_degree": 17.3913, "offset_ticks": 3925.0}))
    for n_scans, warned in ((86, False), (111, True)):  # 9-tick steps, then 7-tick steps
        plan = scan_plan("nod", n_scans)
        sweep, _ = simulate_sweep(build_scene("floor"), plan=plan, seed=0)
        p = write_sweep(
            tmp_path / f"s{n_scans}.npz",
            Sweep(
                sweep.ranges, sweep.angle_min, sweep.angle_increment, sweep.mount, None, sweep.pwm
            ),
        )
        res = runner.invoke(
            app,
            [
                "assemble",
                str(p),
                "--out",
                str(tmp_path / f"c{n_scans}.npy"),
                "--calibration",
                str(roll),
                "--calibration",
                str(cal),
            ],
        )
        assert res.exit_code == 0, res.output
        assert ("smaller than its dead band" in res.output) == warned


def test_repeatability_command_against_the_true_angles(tmp_path):
    """`drivable calibrate repeatability`: one row per series; each series' mean angle is the
    mean of the simulator's true servo angles within the laser's resolution, and the spread
    grows from standing still to random starts as in thesis 4.2.3."""
    from helpers import run_cli

    log = simulate_repeatability(seed=4)
    write_npz_atomic(tmp_path / "rep.npz", log)
    code, out, err = run_cli(
        "calibrate", "repeatability", tmp_path / "rep.npz", "--out", tmp_path / "rows.json"
    )
    assert code == 0, err
    rows = json.loads((tmp_path / "rows.json").read_text())
    names = list(dict.fromkeys(log["series"].tolist()))
    assert [r["series"] for r in rows] == names and all(r["scans"] == 200 for r in rows)
    for r in rows:
        true = log["true_angles_deg"][log["series"] == r["series"]]
        assert abs(r["mean_deg"] - true.mean()) < 0.1, r
        assert r["series"] in out
    assert rows[0]["std_deg"] < rows[2]["std_deg"]


def test_fit_line_offset_is_not_biased_by_one_sided_outliers():
    """Hand-built: p = 17.4 alpha + 3500 exactly, and 8 % of the samples 200 ticks off, all
    to one side (an object in front of the laser reads as a steeper angle)."""
    from drivable.calibration import fit_line

    a = np.arange(0.0, 50.0, 0.5)
    p = 17.4 * a + 3500.0
    bad = np.zeros(a.size, bool)
    bad[::12] = True
    p_obs = np.where(bad, p + 200.0, p)
    f = fit_line(a, p_obs)
    assert f["m"] == pytest.approx(17.4, abs=1e-9) and f["b"] == pytest.approx(3500.0, abs=1e-6)
    np.testing.assert_array_equal(~f["inlier"], bad)


def test_fit_line_two_directions():
    """Up-going samples on p = m alpha + 3507, down-going on p = m alpha + 3493: two
    parallel lines, 14 ticks apart, centred on 3500."""
    from drivable.calibration import direction_of_motion, fit_line

    up = np.arange(3500, 4300, 20)
    pwm = np.concatenate([up, up[::-1][1:]])
    d = direction_of_motion(pwm)
    assert d[0] == 1 and d[-1] == -1 and (d[: up.size] == 1).all()
    a = (pwm - np.where(d > 0, 3507.0, 3493.0)) / 17.4
    f = fit_line(a, pwm.astype(float), d)
    assert f["both_directions"]
    assert (f["b_up"], f["b_down"], f["b"]) == pytest.approx((3507.0, 3493.0, 3500.0), abs=1e-6)
    with pytest.raises(ValueError):  # nothing agrees: no fit is made up
        fit_line(np.array([1.0, 2.0, 3.0]), np.array([0.0, 1e6, -1e6]))


@pytest.mark.parametrize("width", [5, 8, 12])
def test_dead_band_from_stairs_of_known_width(width):
    """A slow sweep whose servo moves every ``width`` ticks, up and then back down."""
    from drivable.calibration import dead_band, slow_runs

    rng = np.random.default_rng(width)
    up = np.arange(3600, 3800)
    pwm = np.concatenate([up, up[::-1][1:]])
    held = np.concatenate(
        [3600 + (up - 3600) // width * width, 3799 - (3799 - up[::-1][1:]) // width * width]
    )
    angle = (held - 3500) / 17.4 + rng.normal(0, 0.002, held.size)
    runs = slow_runs(pwm)
    assert [len(r) for r in runs] == [200, 200]  # one up, one down (the turn shared)
    for run in runs:
        direction = int(np.sign(pwm[run[-1]] - pwm[run[0]]))
        assert dead_band(pwm[run], angle[run], direction)["ticks"] == width


def test_coarse_log_reports_the_dead_band_as_not_observable(tmp_path):
    log = simulate_calibration("tilt", protocol="coarse", step=15, seed=2, spoil_share=0.08)
    write_npz_atomic(tmp_path / "c.npz", log)
    r = calibrate(read_calibration_log(tmp_path / "c.npz"))
    assert r["deadband_ticks"] is None and r["deadband_note"].startswith(
        "not observable: every PWM step is 15"
    )
    assert r["hysteresis_ticks"] is not None and r["samples_used"] > 90
    m = float(log["true_ticks_per_degree"])
    assert abs(r["offset_ticks"] - float(log["true_offset_ticks"])) / m < 0.15
    assert abs(r["ticks_per_degree"] / m - 1) < 0.005


def test_calibration_with_both_directions_corrects_a_nod_up_and_down(tmp_path):
    """A sweep nodding up and back down with the simulated servo (dead band, settle bias):
    turned into angles with the up- and down-going lines, its angles are nearer the truth
    than with the mean line."""
    from drivable.calibration import pwm_to_radians
    from drivable.hardware import TILT_SERVO

    log = simulate_calibration("tilt", protocol="coarse", step=15, seed=3)
    write_npz_atomic(tmp_path / "c.npz", log)
    cal = calibrate(read_calibration_log(tmp_path / "c.npz"))
    up = np.arange(3600, 4300, 15)
    pwm = np.concatenate([up, up[::-1][1:]])
    true = TILT_SERVO.model_copy(update={"jitter_std_deg": 0.0, "settle_std_deg": 0.0}).run(
        pwm, np.random.default_rng(0)
    )
    from drivable.calibration import direction_of_motion

    plain = np.degrees(pwm_to_radians(pwm, cal))
    directed = np.degrees(pwm_to_radians(pwm, cal, direction_of_motion(pwm)))
    err_plain, err_dir = np.abs(plain - true).mean(), np.abs(directed - true).mean()
    assert err_dir < 0.5 * err_plain and err_dir < 0.05, (err_plain, err_dir)


@pytest.mark.parametrize("seed", [2000, 2001, 2002, 2003])
def test_dead_band_from_the_stairs_holds_under_per_scan_noise(seed, tmp_path):
    """The thesis' protocol (every PWM value up and back down) on a servo with a dead band of
    4-12 ticks and a per-scan angle noise of 0.03-0.12 deg (drawn by the seed; these seeds
    were not used to choose the estimator), 5 % of the commands with an object in view: the
    dead band comes back as the stair the servo
    makes, ceil(dead band) ticks, within a tick (thesis 4.2.2)."""
    import math

    from drivable.hardware import TILT_SERVO
    from drivable.io._atomic import write_npz_atomic
    from drivable.sim.scanner import simulate_calibration

    rng = np.random.default_rng(seed)
    band, noise = rng.uniform(4.0, 12.0), rng.uniform(0.03, 0.12)
    servo = TILT_SERVO.model_copy(update={"deadband_ticks": band, "jitter_std_deg": noise})
    write_npz_atomic(tmp_path / "log.npz",
                     simulate_calibration("tilt", protocol="thesis", servo=servo, seed=seed,
                                          spoil_share=0.05))  # fmt: skip
    result = calibrate(read_calibration_log(tmp_path / "log.npz"))
    assert abs(result["deadband_ticks"] - math.ceil(band)) <= 1.0, (band, noise, result)


def test_a_roll_log_across_its_zero_is_one_line(tmp_path):
    # the thesis' protocol, every PWM value 3475-4375: the roll crosses its zero at 3925, and
    # eqs. 3.7-3.9 give only the angle's size; the side the floor lies on gives its sign
    log, truth = _log(tmp_path, axis="roll", protocol="thesis", seed=1)
    res = calibrate(log)
    m, b = float(truth["true_ticks_per_degree"]), float(truth["true_offset_ticks"])
    assert abs(res["ticks_per_degree"] / m - 1) < 0.01  # was -0.086 ticks/deg, a V fitted
    assert abs(res["offset_ticks"] - b) / m < 0.3
    assert res["residual_deg"] < 0.5


def test_a_fit_with_an_absurd_residual_is_refused(tmp_path):
    log, _ = _log(tmp_path, seed=3)
    rng = np.random.default_rng(0)
    scrambled = dataclasses.replace(log, pwm=rng.permutation(log.pwm))  # no line left
    with pytest.raises(InputError, match=r"residual is .* deg .*no servo's line"):
        calibrate(scrambled)

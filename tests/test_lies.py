"""Files that lie about what they are, or belong to something else (issue #48, 10): each is
one line and exit code 2, where it was scored, fitted or mapped with exit 0."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import one_error_line, run_cli

from drivable.calibration import read_calibration
from drivable.errors import InputError


def test_a_prediction_is_not_scored_against_another_scenes_truth(tmp_path):
    """A stepfield's labels against a box's truth of the same shape (86 x 682 readings both)
    scored 0.94 F1 with exit 0. The truth and the classification each record a digest of
    the sweep's readings; a prediction made from another sweep is refused."""
    for scene, seed in (("stepfield", 1), ("box", 2)):
        code, _, err = run_cli(
            "simulate", "scene", scene, "--seed", seed, "--out", tmp_path / f"{scene}.npz"
        )
        assert code == 0, err
    out = tmp_path / "pred"
    assert (
        run_cli("classify", tmp_path / "stepfield.npz", "--out", out, "--pictures", "none")[0] == 0
    )
    code, stdout, err = run_cli("evaluate", out, tmp_path / "stepfield.truth.npz")
    assert code == 0 and "F1" in stdout, err
    for pred in (out, out / "point_labels.npy"):
        code, _, err = run_cli("evaluate", pred, tmp_path / "box.truth.npz")
        assert code == 2
        assert "another sweep than box.truth.npz's" in one_error_line(err)


def _kitti_frame(folder, stem: str, n: int, seed: int):
    rng = np.random.default_rng(seed)
    ground = np.column_stack([rng.uniform(-20, 20, (n, 2)), rng.normal(-1.73, 0.02, n)])
    points = np.column_stack([ground, np.zeros(n)]).astype(np.float32)
    points.tofile(folder / f"{stem}.bin")
    np.full(n, 40, np.uint32).tofile(folder / f"{stem}.label")  # 40: road, ground


def test_evaluate_refuses_a_given_cloud_of_another_frame(tmp_path):
    """--cloud with a scan of another size than the labels was dropped without a word (the
    distance bands left out, exit 0); given by the user, it is one line."""
    _kitti_frame(tmp_path, "000000", 3000, 1)
    _kitti_frame(tmp_path, "000001", 2000, 2)
    out = tmp_path / "pred"
    code, _, err = run_cli("classify", tmp_path / "000000.bin", "--out", out, "--pictures", "none")
    assert code == 0, err
    code, stdout, err = run_cli(
        "evaluate", out, tmp_path / "000000.label", "--cloud", tmp_path / "000000.bin"
    )
    assert code == 0, err
    code, _, err = run_cli(
        "evaluate", out, tmp_path / "000000.label", "--cloud", tmp_path / "000001.bin"
    )
    assert code == 2
    line = one_error_line(err)
    assert "000001.bin" in line and "2000 points, but 000000.label labels 3000" in line


def test_a_calibration_log_is_not_a_repeatability_log(tmp_path):
    """A calibration sweep (171 PWM commands) given to calibrate repeatability gave an 11 deg
    'repeatability' with exit 0: every series must repeat one command (thesis 4.2.3)."""
    from drivable.sim.scanner import simulate_calibration, simulate_repeatability

    np.savez(tmp_path / "fit.npz", **simulate_calibration("tilt", seed=1))
    code, _, err = run_cli("calibrate", "repeatability", tmp_path / "fit.npz")
    assert code == 2
    assert "not a repeatability log" in one_error_line(err)
    rep = simulate_repeatability(seed=1)
    np.savez(tmp_path / "rep.npz", **rep)
    code, stdout, err = run_cli("calibrate", "repeatability", tmp_path / "rep.npz")
    assert code == 0 and "still" in stdout, err
    moved = rep["pwm"].copy()
    moved[np.flatnonzero(rep["series"] == "still")[::2]] += 1  # one series of two commands
    np.savez(tmp_path / "mixed.npz", **dict(rep, pwm=moved))
    code, _, err = run_cli("calibrate", "repeatability", tmp_path / "mixed.npz")
    assert code == 2
    assert "series 'still' holds 2 PWM commands" in one_error_line(err)


@pytest.mark.parametrize(
    "rotation, says",
    [
        ([[0, 0, 0], [0, 0, 0], [0, 0, 0]], "not a rotation"),
        ([[2, 0, 0], [0, 2, 0], [0, 0, 2]], "not a rotation"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, -1]], "not a rotation"),  # a reflection
    ],
)
def test_a_kitti_pose_that_is_no_rotation_is_refused(tmp_path, rotation, says):
    """map --poses with 3 x 4 rows took any 3 x 3 part (yaw from two of its numbers): zeros,
    a scale or a mirror were mapped with exit 0."""
    from drivable.maps import read_poses

    good = np.hstack([np.eye(3), [[1.0], [2.0], [0.0]]]).reshape(-1)
    bad = np.hstack([np.asarray(rotation, float), [[3.0], [4.0], [0.0]]]).reshape(-1)
    path = tmp_path / "poses.txt"
    path.write_text(" ".join(f"{v:.6e}" for v in good) + "\n" + " ".join(map(str, bad)) + "\n")
    with pytest.raises(InputError, match=f"line 2: its 3 x 3 part is {says}"):
        read_poses(path)
    path.write_text(" ".join(f"{v:.6e}" for v in good) + "\n")
    np.testing.assert_allclose(read_poses(path), [[1.0, 2.0, 0.0]])


@pytest.mark.parametrize(
    "change, says",
    [
        ({"ticks_per_degree": 1e-9}, "is no servo's"),
        ({"ticks_per_degree": 1e300}, "is no servo's"),
        ({"offset_ticks": -1e30}, r"beyond 1e\+06 ticks"),
        ({"up": {"offset_ticks": 1e12}}, r"up offset_ticks 1e\+12 is beyond"),
    ],
)
def test_a_calibration_of_absurd_numbers_is_refused(tmp_path, change, says):
    """A calib.json with m = 1e-9 turned every command into 1e12 degrees; m = 1e300 into 0."""
    report = {"ticks_per_degree": 17.39, "offset_ticks": 3500.0, "axis": "tilt"}
    path = tmp_path / "calib.json"
    path.write_text(json.dumps(report))
    assert read_calibration(path).ticks_per_degree == 17.39
    path.write_text(json.dumps({**report, **change}))
    with pytest.raises(InputError, match=says):
        read_calibration(path)

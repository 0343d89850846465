"""A single-file output never loses a user's file (issue #48, 7): a name whose suffix is
not the format's is refused, and so is an existing file, or a side file beside it, that is
not drivable's own of that kind, unless --replace is given. A rerun over drivable's own
output goes on as before."""

from __future__ import annotations

import hashlib

import numpy as np
from helpers import one_error_line, run_cli


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_sweep_is_never_written_over_a_users_file(tmp_path):
    scan = tmp_path / "000000.bin"  # a KITTI scan: float32 x y z intensity
    np.random.default_rng(0).random((1000, 4), np.float32).tofile(scan)
    before = _digest(scan)
    code, _, err = run_cli("simulate", "scene", "stepfield", "--out", scan)
    assert code == 2 and "a sweep is written as .npz" in one_error_line(err)
    code, _, err = run_cli("simulate", "random", "--seed", "1000", "--out", scan)
    assert code == 2 and _digest(scan) == before
    foreign = tmp_path / "data.npz"
    np.savez(foreign, x=np.arange(3))
    before = _digest(foreign)
    code, _, err = run_cli("simulate", "scene", "floor", "--out", foreign)
    assert code == 2 and "not a drivable sweep" in one_error_line(err)
    assert _digest(foreign) == before and not (tmp_path / "data.truth.npz").exists()
    code, _, err = run_cli("simulate", "scene", "floor", "--out", foreign, "--replace")
    assert code == 0, err
    assert _digest(foreign) != before and (tmp_path / "data.truth.npz").exists()


def test_the_truth_beside_a_sweep_is_a_side_output_too(tmp_path):
    side = tmp_path / "arena.truth.npz"
    side.write_bytes(b"a user's file")
    code, _, err = run_cli("simulate", "scene", "floor", "--out", tmp_path / "arena.npz")
    assert code == 2 and "not a drivable truth" in one_error_line(err)
    assert side.read_bytes() == b"a user's file" and not (tmp_path / "arena.npz").exists()


def test_a_rerun_over_its_own_outputs_goes_on(tmp_path):
    sweep = tmp_path / "s.npz"
    for seed in ("1", "2"):
        code, _, err = run_cli("simulate", "scene", "floor", "--seed", seed, "--out", sweep)
        assert code == 0, err
    cloud = tmp_path / "c.ply"
    for _ in range(2):
        code, _, err = run_cli("assemble", sweep, "--out", cloud)
        assert code == 0, err
    log = tmp_path / "log.npz"
    for _ in range(2):
        code, _, err = run_cli("simulate", "calibration", "--out", log)
        assert code == 0, err
    calib = tmp_path / "tilt.json"
    for _ in range(2):
        code, _, err = run_cli("calibrate", "fit", log, "--out", calib)
        assert code == 0, err


def test_clouds_pictures_and_scores_of_a_user_are_kept(tmp_path):
    code, _, err = run_cli("simulate", "scene", "floor", "--out", tmp_path / "s.npz")
    assert code == 0, err
    for name in ("c.ply", "c.npy", "c.pcd"):  # a cloud of the user's, not drivable's
        user = tmp_path / name
        user.write_bytes(b"ply\nformat ascii 1.0\nend_header\n" if name == "c.ply" else b"x")
        code, _, err = run_cli("assemble", tmp_path / "s.npz", "--out", user)
        assert code == 2 and "not a drivable cloud" in one_error_line(err), name
    code, _, err = run_cli("simulate", "calibration", "--out", tmp_path / "log.npz")
    assert code == 0, err
    photo = tmp_path / "tilt_fit.png"
    photo.write_bytes(b"\x89PNG\r\n\x1a\n a photo")
    code, _, err = run_cli(
        "calibrate", "fit", tmp_path / "log.npz", "--out", tmp_path / "tilt.json"
    )
    assert code == 2 and "not a drivable picture" in one_error_line(err)
    assert photo.read_bytes() == b"\x89PNG\r\n\x1a\n a photo"
    assert not (tmp_path / "tilt.json").exists()
    code, _, err = run_cli(
        "classify", tmp_path / "s.npz", "--out", tmp_path / "r", "--pictures", "none"
    )
    assert code == 0, err
    notes = tmp_path / "notes.json"
    notes.write_text('{"mine": 1}')
    code, _, err = run_cli("evaluate", tmp_path / "r", tmp_path / "s.truth.npz", "--json", notes)
    assert code == 2 and "not a drivable scores file" in one_error_line(err)
    assert notes.read_text() == '{"mine": 1}'
    code, _, err = run_cli(
        "evaluate", tmp_path / "r", tmp_path / "s.truth.npz", "--json", tmp_path / "s.txt"
    )
    assert code == 2 and "written as .json" in one_error_line(err)


def test_sweeps_get_the_checks_clouds_get(tmp_path):
    """Issue #48, 5: a gravity of 1e200s is the same direction as its unit vector (its norm
    overflowed, and the sweep was classified upside down); a pose beyond 2e7 m, a mount's
    sensor height of 0 or -1 or true, and beams that turn more than once are refused in
    one line."""
    import json

    from drivable.pipeline import classify
    from drivable.sim.scanner import simulate_sweep
    from drivable.sim.scenes import build_scene
    from drivable.sweep import Sweep, read_sweep, write_sweep

    sweep, _ = simulate_sweep(build_scene("stepfield", 0), plan="nod", seed=0)
    labels = {}
    for name, g in (("unit", (0.0, 0.0, -1.0)), ("huge", (0.0, 0.0, -1e200)),
                    ("big", (1e154, 1e154, -1e154)), ("tilted", (1.0, 1.0, -1.0))):  # fmt: skip
        path = write_sweep(
            tmp_path / f"{name}.npz", Sweep(**{**sweep.__dict__, "gravity": np.array(g)})
        )
        labels[name] = classify(read_sweep(path)).point_labels
    assert np.array_equal(labels["huge"], labels["unit"])
    assert np.array_equal(labels["big"], labels["tilted"])
    poses = np.zeros((sweep.shape[0], 7))
    poses[:, 6] = 1.0
    poses[3, 0] = 1e15
    far = write_sweep(tmp_path / "far.npz", Sweep(**{**sweep.__dict__, "poses": poses}))
    code, _, err = run_cli("classify", far, "--out", tmp_path / "o1")
    assert code == 2 and "beyond 2e+07 m" in one_error_line(err)
    for h in (0, -1, True):
        mount = json.loads(sweep.mount.to_json())
        mount["sensor_height"] = h
        with np.load(write_sweep(tmp_path / "m.npz", sweep)) as z:
            arrays = dict(z)
        arrays["mount"] = np.array(json.dumps(mount))
        np.savez(tmp_path / "m.npz", **arrays)
        code, _, err = run_cli("classify", tmp_path / "m.npz", "--out", tmp_path / "o2")
        assert code == 2 and "sensor_height" in one_error_line(err), h
    turns = Sweep(**{**sweep.__dict__, "angle_increment": 1e308 / sweep.shape[1]})
    with np.load(write_sweep(tmp_path / "t.npz", sweep)) as z:
        arrays = dict(z)
    arrays["angle_increment"] = np.float64(turns.angle_increment)
    np.savez(tmp_path / "t.npz", **arrays)
    code, _, err = run_cli("classify", tmp_path / "t.npz", "--out", tmp_path / "o3")
    assert code == 2 and "beyond one turn" in one_error_line(err)


def test_hand_written_files_and_markers_are_read_bounded(tmp_path):
    """Issue #48, 3: a robot file, a config or a poses file that is a FIFO or a link to
    /dev/zero, or larger than 10 MB, is refused in one line before it is read (a FIFO hung
    for ever, /dev/zero filled the memory); an output marker that is such a thing, or
    100,000 '[', is not drivable's: the folder is refused, in one line."""
    import os

    code, _, err = run_cli("simulate", "scene", "floor", "--out", tmp_path / "s.npz")
    assert code == 0, err
    fifo = tmp_path / "robot.toml"
    os.mkfifo(fifo)
    zero = tmp_path / "config.toml"
    zero.symlink_to("/dev/zero")
    big = tmp_path / "poses.txt"
    big.write_bytes(b"0 0 0\n" * 2_000_000)  # 12 MB
    code, _, err = run_cli("run", fifo, "--out", tmp_path / "r")
    assert code == 2 and "not a regular file" in one_error_line(err)
    code, _, err = run_cli(
        "classify", tmp_path / "s.npz", "--config", zero, "--out", tmp_path / "r"
    )
    assert code == 2 and "not a regular file" in one_error_line(err)
    code, _, err = run_cli("map", tmp_path / "s.npz", "--poses", big, "--out", tmp_path / "r")
    assert code == 2 and "at most 10 MB" in one_error_line(err)
    out = tmp_path / "o"
    code, _, err = run_cli("classify", tmp_path / "s.npz", "--out", out, "--pictures", "none")
    assert code == 0, err
    marker = out / ".drivable-output.json"
    for spoil in ("zero", "deep"):
        marker.unlink()
        if spoil == "zero":
            marker.symlink_to("/dev/zero")
        else:
            marker.write_text("[" * 100_000)
        code, _, err = run_cli("classify", tmp_path / "s.npz", "--out", out, "--pictures", "none")
        assert code == 2 and "drivable did not write" in one_error_line(err), spoil


def test_tracebacks_left_by_issue_48_are_one_line(tmp_path):
    """Issue #48, 6: a binary PLY with a property twice (classify and view), a truth with
    NaN cliff edges or points of the wrong shape (evaluate), a calibration log whose radius
    is 1e300 (eq. 3.7 overflowed): one line each, exit code 2."""
    code, _, err = run_cli("simulate", "scene", "floor", "--out", tmp_path / "s.npz")
    assert code == 0, err
    ply = tmp_path / "twice.ply"
    header = b"ply\nformat binary_little_endian 1.0\nelement vertex 2\n"
    header += b"property float x\nproperty float y\nproperty float z\nproperty float x\n"
    ply.write_bytes(header + b"end_header\n" + np.zeros(8, "<f4").tobytes())
    code, _, err = run_cli("classify", ply, "--out", tmp_path / "r1")
    assert code == 2 and "'x' appears twice" in one_error_line(err)
    code, _, err = run_cli(
        "classify", tmp_path / "s.npz", "--out", tmp_path / "r", "--pictures", "none"
    )
    assert code == 0, err
    with np.load(tmp_path / "s.truth.npz") as z:
        arrays = dict(z)
    for key, value, says in (
        ("cliff_edges", np.full((2, 3), np.nan), "NaN"),
        ("points", np.zeros((len(arrays["points"]), 2)), "'points' must be [S, B, 3]"),
    ):
        spoiled = {**arrays, key: value}
        np.savez(tmp_path / "bad.truth.npz", **spoiled)
        code, _, err = run_cli("evaluate", tmp_path / "r", tmp_path / "bad.truth.npz")
        assert code == 2 and says in one_error_line(err), key
    code, _, err = run_cli("simulate", "calibration", "--out", tmp_path / "log.npz")
    assert code == 0, err
    with np.load(tmp_path / "log.npz") as z:
        log = dict(z)
    log["radius"] = np.float64(1e300)
    np.savez(tmp_path / "far.npz", **log)
    code, _, err = run_cli("calibrate", "fit", tmp_path / "far.npz", "--out", tmp_path / "c.json")
    assert code == 2 and "at most 100 m" in one_error_line(err)


def test_standard_output_on_a_full_device_is_one_line(tmp_path):
    """Issue #48, 6: ``> /dev/full``: the outputs are written, and the answer is one line
    on stderr and exit code 2, not an OSError traceback."""
    import os
    import subprocess
    import sys

    if not os.path.exists("/dev/full"):
        import pytest

        pytest.skip("no /dev/full on this system")
    out = tmp_path / "s.npz"
    with open("/dev/full", "w") as full:
        done = subprocess.run(
            [sys.executable, "-m", "drivable", "simulate", "scene", "floor", "--out", str(out)],
            stdout=full, stderr=subprocess.PIPE, text=True, timeout=300,
        )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert one_error_line(done.stderr) == "error: standard output: No space left on device"
    assert out.is_file() and (tmp_path / "s.truth.npz").is_file()

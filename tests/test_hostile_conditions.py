"""Hostile conditions (bad input, round 3): a disk that is full, a folder that refuses
writes, coordinates at the edge of float32, numbers thousands of digits long, robot files
that look like ours but are not. Each is one line, exit code 2, and nothing half-written."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from helpers import needs, one_error_line, run_cli, write_good_inputs
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivable.errors import InputError
from drivable.outputs import write_result


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """Good inputs, outside the folders the tests make full or read-only."""
    return write_good_inputs(tmp_path_factory.mktemp("good"))


def _mount(path: Path, options: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    try:
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
            capture_output=True,
            timeout=30,
        )
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True, timeout=30)


def _everything(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


# the commands that write, each with what it writes into FOLDER
WRITERS = {
    "classify": lambda g, f: ["classify", g / "sweep.npz", "--out", f / "out"],
    "simulate scene": lambda g, f: ["simulate", "scene", "floor", "--out", f / "s.npz"],
    "simulate drive": lambda g, f: ["simulate", "drive", "--out", f / "drive"],
    "calibrate": lambda g, f: ["calibrate", "fit", g / "log.npz", "--out", f / "tilt.json"],
    "batch classify": lambda g, f: [
        "classify",
        g / "cloud.pcd",
        g / "cloud.npy",
        "--out",
        f / "batch",
        "--workers",
        "1",
    ],  # fmt: skip
}


@pytest.fixture()
def full_disk(tmp_path):
    """A 1 MiB tmpfs with 16 KiB left, where this user may mount one; else a fake
    filesystem that refuses every file our writers finish (ENOSPC)."""
    disk = tmp_path / "disk"
    if _mount(disk, "size=1m"):
        with contextlib.suppress(OSError):  # as full as it gets
            (disk / "fill").write_bytes(bytes(1024 * 1024 - 16 * 1024))
        yield disk, None
        _umount(disk)
    else:
        disk.mkdir(exist_ok=True)
        yield disk, "fake"


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_a_full_disk_is_one_line_and_leaves_nothing(good, full_disk, monkeypatch, command):
    disk, fake = full_disk
    if fake:
        from drivable.io import _atomic

        def refuse(path, directory=False):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        monkeypatch.setattr(_atomic, "_apply_umask", refuse)
        if command == "batch classify":
            pytest.skip("the fake filesystem does not reach the Dask workers' processes")
    before = _everything(disk)
    code, _, err = run_cli(*WRITERS[command](good, disk))
    assert code == 2, err
    if command == "batch classify":  # a line for each input, then the summary
        lines = err.strip().splitlines()
        assert [ln.split(":")[0] for ln in lines] == ["failed", "failed", "error"], err
        assert all("No space left on device" in ln for ln in lines[:2])
    else:
        assert "No space left on device" in one_error_line(err)
    assert _everything(disk) - before <= {
        "batch",
        "batch/index.json",
        "batch/.drivable-output.json",
    }


@pytest.fixture()
def read_only(tmp_path):
    """A folder this user cannot write in: a read-only tmpfs (even root cannot write
    there), or, for another user, a folder without write permission."""
    folder = tmp_path / "ro"
    if os.geteuid() == 0:
        if not _mount(folder, "ro,size=64k"):
            pytest.skip("as root a chmod-ed folder is writable, and no read-only tmpfs mounts")
        yield folder
        _umount(folder)
    else:
        folder.mkdir()
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)


@pytest.mark.parametrize(
    "args",
    [
        lambda g, ro: ["classify", g / "cloud.pcd", "--out", ro / "out"],
        lambda g, ro: ["simulate", "scene", "floor", "--out", ro / "x.npz"],
        lambda g, ro: ["calibrate", "fit", g / "log.npz", "--out", ro / "c.json"],
    ],
    ids=["classify", "simulate", "calibrate"],
)
def test_a_read_only_folder_is_one_line(good, read_only, args):
    code, _, err = run_cli(*args(good, read_only))
    assert code == 2, err
    line = one_error_line(err)
    assert "Read-only file system" in line or "Permission denied" in line, line
    assert not list(read_only.iterdir())


def test_a_batch_input_that_cannot_be_read_fails_alone_without_a_traceback(good, tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root reads a file of mode 000: the unreadable input cannot be made here")
    locked = tmp_path / "locked.npy"
    shutil.copy(good / "cloud.npy", locked)
    locked.chmod(0)
    done = subprocess.run(
        [sys.executable, "-m", "drivable", "classify", str(good / "cloud.pcd"), str(locked),
         "--out", str(tmp_path / "b"), "--workers", "1", "--pictures", "none"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and "Permission denied" in done.stderr


# ----------------------------------------------------------------------------- coordinates


@pytest.mark.parametrize("suffix", [".bin", ".npy"])
def test_a_cloud_with_points_at_1e30_m_is_refused(good, tmp_path, suffix):
    pts = np.load(good / "cloud.npy").astype(np.float32)
    pts[7, 0] = 1e30
    path = tmp_path / f"far{suffix}"
    if suffix == ".bin":
        np.column_stack([pts, np.zeros(len(pts), np.float32)]).tofile(path)
    else:
        np.save(path, pts)
    code, _, err = run_cli("classify", path, "--out", tmp_path / "o")
    assert code == 2
    line = one_error_line(err)
    assert str(path) in line and "1e+30 m at point 7" in line
    assert not (tmp_path / "o").exists()


def test_a_sensor_or_a_pose_at_1e30_m_is_refused(good, tmp_path):
    code, _, err = run_cli("classify", good / "cloud.npy", "--sensor", "1e30,0,0", "--out",
                           tmp_path / "o")  # fmt: skip
    assert code == 2 and "each coordinate at most 2e+07 m" in one_error_line(err)
    (tmp_path / "poses.txt").write_text("1e30 0 0\n")
    code, _, err = run_cli("map", good / "sweep.npz", "--poses", tmp_path / "poses.txt", "--out",
                           tmp_path / "m")  # fmt: skip
    assert code == 2 and "line 1: a position beyond 2e+07 m" in one_error_line(err)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    offset=st.floats(allow_nan=False, allow_infinity=False, width=32),
    spread=st.floats(0.0, 1e7, allow_nan=False),
)
@pytest.mark.slow
def test_coordinates_near_the_float32_limits_are_classified_or_refused(offset, spread):
    """Anywhere from the origin to the float32 limit: a result, or one InputError; never
    another exception (an empty picture, a negative dimension, an overflow)."""
    from drivable.pipeline import classify

    rng = np.random.default_rng(0)
    pts = np.column_stack(
        [rng.uniform(-1, 1, (300, 2)) * spread, rng.normal(-1.7, 0.01, 300)]
    ).astype(np.float32)
    pts[:, 0] += np.float32(offset)
    try:
        result = classify(pts)
    except InputError:
        return
    assert result.point_labels.size == len(pts)
    with tempfile.TemporaryDirectory() as tmp:  # and its pictures, however little is in view
        write_result(result, Path(tmp), source="hypothesis", pictures="all")
        assert (Path(tmp) / "side.png").stat().st_size > 0


# ----------------------------------------------------------------------------- files


def test_numbers_thousands_of_digits_long_are_one_line(good, tmp_path):
    digits = "9" * 5000
    (tmp_path / "c.json").write_text(f'{{"ticks_per_degree": {digits}, "offset_ticks": 1}}')
    (tmp_path / "robot.toml").write_text(f'[laser]\nsimulate = "floor"\nseed = {digits}\n')
    (tmp_path / "cfg.json").write_text(f'{{"grid": {{"cell_size": {digits}}}}}')
    for args, name in (
        (["classify", good / "sweep.npz", "--calibration", tmp_path / "c.json", "--calibration",
          tmp_path / "c.json", "--out", tmp_path / "o"], "c.json"),
        (["run", tmp_path / "robot.toml"], "robot.toml"),
        (["classify", good / "cloud.npy", "--config", tmp_path / "cfg.json", "--out",
          tmp_path / "o"], "cfg.json"),
    ):  # fmt: skip
        code, _, err = run_cli(*args)
        assert code == 2, err
        line = one_error_line(err)
        assert name in line and "a number of 5000 digits" in line


def test_a_robot_file_naming_no_scene_lists_the_scenes(tmp_path):
    (tmp_path / "robot.toml").write_text('[laser]\nsimulate = "nope"\n')
    code, _, err = run_cli("run", tmp_path / "robot.toml")
    assert code == 2
    line = one_error_line(err)
    assert "unknown scene 'nope'" in line and "stepfield" in line


@needs("serial", "foxglove", reason="pip install 'drivable[devices,live]'")
def test_an_existing_recording_is_refused_or_replaced_as_the_operator_says(tmp_path):
    rec = tmp_path / "live.mcap"
    rec.write_bytes(b"an earlier recording")
    (tmp_path / "robot.toml").write_text(
        '[laser]\nsimulate = "floor"\nturn_s = 0.005\n[scan]\nscans = 20\n'
        '[output]\nsweeps = 1\n[foxglove]\nport = 0\nrecord = "live.mcap"\n'
    )
    code, _, err = run_cli("run", tmp_path / "robot.toml")
    assert code == 2 and "--replace" in one_error_line(err)
    assert rec.read_bytes() == b"an earlier recording"
    code, _, err = run_cli("run", tmp_path / "robot.toml", "--replace")
    assert code == 0, err
    assert rec.read_bytes()[:8] == b"\x89MCAP0\r\n"  # the new recording, whole
    assert not list(tmp_path.glob(".*.tmp"))

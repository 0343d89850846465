"""Data safety (the probe of hostile cases): no output may be an input, nothing is written
outside the paths given, ``run`` writes as it goes and says what it wrote, calibrations are
matched to their joints by axis."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import needs, one_error_line, run_cli, write_good_inputs

from drivable.sim import build_scene, simulate_sweep
from drivable.sweep import write_sweep


@pytest.fixture()
def files(tmp_path):
    return write_good_inputs(tmp_path)


def _state(folder: Path) -> dict:
    """Every file under ``folder`` with the hash of its bytes."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _refused_and_untouched(folder: Path, *args, says: str) -> None:
    before = _state(folder)
    code, _, err = run_cli(*args)
    assert code == 2, err
    assert says in one_error_line(err)
    assert _state(folder) == before


@pytest.mark.parametrize(
    "args",
    [
        ("calibrate", "fit", "log.npz", "--out", "log.npz"),
        ("calibrate", "fit", "log.npz", "--out", "./log.npz"),
        ("calibrate", "repeatability", "rep.npz", "--out", "rep.npz"),
        ("evaluate", "pred", "sweep.truth.npz", "--json", "sweep.truth.npz"),
        ("evaluate", "pred", "sweep.truth.npz", "--json", "pred/summary.json"),
        ("classify", "sweep.npz", "--out", "."),
        ("classify", "sweep.npz", "cloud.pcd", "--out", ".", "--workers", "1"),
        ("map", "sweep.npz", "--poses", "poses.txt", "--out", "."),
        ("bench", "cloud.pcd", "--out", "."),
    ],
    ids=lambda a: " ".join(a),
)
def test_no_output_may_be_an_input(files, monkeypatch, args):
    """Each of these overwrote its input (or broke the classify folder it named) with exit
    0: now one line, exit 2, and every file as it was."""
    monkeypatch.chdir(files)
    (files / "poses.txt").write_text("0 0 0\n")
    code, _, err = run_cli("classify", "sweep.npz", "--out", "pred", "--pictures", "none")
    assert code == 0, err
    _refused_and_untouched(files, *args, says="input")


def test_an_input_reached_through_a_symlink_is_still_an_input(files, monkeypatch):
    monkeypatch.chdir(files)
    Path("alias.npz").symlink_to("log.npz")
    _refused_and_untouched(
        files, "calibrate", "fit", "log.npz", "--out", "alias.npz", says="is also an input"
    )


# ----------------------------------------------------------------------------- drivable run

serial = pytest.importorskip("serial", reason="pyserial: pip install 'drivable[devices]'")


def _sweep_files(out: Path) -> list[str]:
    return sorted(p.name for p in out.glob("sweep_*.npz"))


@pytest.mark.slow
def test_run_writes_each_sweep_and_the_map_as_it_goes_and_a_stop_keeps_them(tmp_path):
    """The sweeps and the map are on disk while the robot runs (not only at the stop, when a
    killed writer thread used to leave nothing); Ctrl-C then leaves every finished sweep,
    and the last line says what is on disk."""
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", "--simulate", "floor", "--laser-turn",
         "0.005", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while "map: 2 sweeps" not in proc.stderr.readline():
            assert time.monotonic() < deadline and proc.poll() is None
        # written while running: two sweeps and a map (the map of 2 follows its line soon)
        while time.monotonic() < deadline and (
            len(_sweep_files(out)) < 2 or not (out / "grid.npz").exists()
        ):
            time.sleep(0.05)
        assert _sweep_files(out)[:2] == ["sweep_000.npz", "sweep_001.npz"]
        proc.send_signal(signal.SIGINT)
        stdout, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, stdout
    mapped = int(stdout.split(" sweeps mapped")[0].split()[-1])
    assert f"{mapped} sweep files, the map of {mapped} sweeps" in stdout
    assert len(_sweep_files(out)) == mapped >= 2
    assert np.loadtxt(out / "poses.txt").reshape(-1, 3).shape == (mapped, 3)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sweeps"] == mapped
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.slow
def test_a_disk_that_refuses_some_writes_costs_no_sweep(tmp_path, monkeypatch):
    """A fake filesystem refuses every write while the second and third sweeps come: the
    run says so in one line, keeps the first sweep's files whole, keeps mapping, and writes
    everything once the disk takes writes again."""
    from drivable.io._atomic import GrowingOutputDir
    from drivable.runtime import RobotSpec, build_robot

    original = GrowingOutputDir.commit
    full = {"on": False, "refused": 0}

    def commit(self, write_into):
        if full["on"]:
            full["refused"] += 1
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.out))
        return original(self, write_into)

    monkeypatch.setattr(GrowingOutputDir, "commit", commit)
    lines = []

    def progress(line):
        lines.append(line)
        if line.startswith("map: 1 sweeps"):
            full["on"] = True
            first = json.loads((tmp_path / "run" / "summary.json").read_text())
            assert first["sweeps"] == 1
        if line.startswith("map: 3 sweeps"):
            full["on"] = False

    spec = RobotSpec(tmp_path / "run", simulate="floor", sweeps=4, laser_turn=0.005, scans=30)
    robot = build_robot(spec, progress)
    assert robot.run(4, timeout=300) == 4
    assert full["refused"] >= 2
    warnings = [ln for ln in lines if ln.startswith("warning:")]
    assert len(warnings) == 1 and "No space left on device" in warnings[0]  # said once
    assert robot.saved and robot.outputs.written == 4 and robot.outputs.map_written == 4
    assert _sweep_files(tmp_path / "run") == [f"sweep_{i:03d}.npz" for i in range(4)]


def _mount_tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    try:
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
            capture_output=True, timeout=30,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


@pytest.fixture()
def small_disk(tmp_path):
    """A 2 MB tmpfs (where this user may mount one), nearly full."""
    disk = tmp_path / "small"
    if not _mount_tmpfs(disk, "2m"):
        pytest.skip("cannot mount a tmpfs here (needs root); the fake-filesystem test covers it")
    try:
        (disk / "fill").write_bytes(bytes(1_750_000))
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True, timeout=30)


@pytest.mark.slow
def test_run_on_a_full_disk_exits_2_with_one_line_and_keeps_what_fitted(small_disk):
    out = small_disk / "run"
    done = subprocess.run(
        [sys.executable, "-m", "drivable", "run", "--simulate", "floor", "--sweeps", "3",
         "--laser-turn", "0.005", "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("error:") and "No space left on device" in last
    assert "3 sweeps mapped but" in last
    from drivable.sweep import read_sweep

    kept = _sweep_files(out)
    assert kept and all(read_sweep(out / k).shape[0] > 0 for k in kept)  # whole files
    assert json.loads((out / "summary.json").read_text())["sweeps"] >= 1
    assert not [p for p in small_disk.iterdir() if p.name.endswith(".tmp")]


# ----------------------------------------------------------------------------- calibrations


@pytest.fixture()
def pwm_sweep_and_calibrations(tmp_path):
    """A sweep that carries only pwm, and the calib.json of each of its servos (the
    simulator's own lines, with the axis that ``drivable calibrate`` records)."""
    from drivable.hardware import ROLL_SERVO, TILT_SERVO
    from drivable.sweep import Sweep

    sweep, _ = simulate_sweep(build_scene("floor"), plan="nod", seed=2)
    pwm_only = Sweep(
        sweep.ranges, sweep.angle_min, sweep.angle_increment, sweep.mount, None, sweep.pwm
    )
    write_sweep(tmp_path / "pwm.npz", pwm_only)
    cals = {}
    for axis, servo in (("roll", ROLL_SERVO), ("tilt", TILT_SERVO), ("pan", TILT_SERVO)):
        cals[axis] = tmp_path / f"{axis}.json"
        cals[axis].write_text(
            json.dumps(
                {
                    "axis": axis,
                    "ticks_per_degree": servo.ticks_per_degree,
                    "offset_ticks": servo.offset_ticks,
                }
            )
        )
    return tmp_path, cals


@pytest.mark.parametrize(
    "order, says",
    [
        (
            ("tilt", "roll"),
            "given for joint 0 ('roll'): give them in the mount's order: roll, tilt",
        ),
        (("tilt", "tilt"), "two calibrations of the 'tilt' joint"),
        (("roll", "pan"), "calibration of a 'pan' servo, but the mount's joints are roll, tilt"),
    ],
)
def test_calibrations_are_matched_to_joints_by_axis(pwm_sweep_and_calibrations, order, says):
    """Swapped, the two calibrations gave 5 drivable readings instead of 24,413 with no
    word; now each is checked against the joint it is given for."""
    folder, cals = pwm_sweep_and_calibrations
    args = [a for axis in order for a in ("--calibration", cals[axis])]
    for command in (["classify", folder / "pwm.npz", "--out", folder / "o"], ["assemble",
                    folder / "pwm.npz", "--out", folder / "c.npy"]):  # fmt: skip
        _refused_and_untouched(folder, *command, *args, says=says)
    code, _, err = run_cli(
        "classify", folder / "pwm.npz", "--out", folder / "o", "--pictures", "none",
        "--calibration", cals["roll"], "--calibration", cals["tilt"],
    )  # fmt: skip
    assert code == 0, err


def test_the_servo_controller_takes_calibrations_by_axis_too(pwm_sweep_and_calibrations):
    from drivable.devices.servo import roll_tilt_joints
    from drivable.errors import InputError
    from drivable.sim.board import SimulatedServos

    _, cals = pwm_sweep_and_calibrations
    with pytest.raises(InputError, match="give them in the mount's order: roll, tilt"):
        roll_tilt_joints(SimulatedServos(seed=1), [cals["tilt"], cals["roll"]])
    joints = roll_tilt_joints(SimulatedServos(seed=1), [cals["roll"], cals["tilt"]])
    assert [j.channel for j in joints] == [0, 1]


@needs("rosbags", reason="pip install 'drivable[bag]'")
def test_a_simulated_bag_on_a_full_disk_is_one_line_and_leaves_nothing(small_disk):
    """#48 §8: `simulate scene arena --bag M/bag` left a truncated bag.mcap and named no file.
    The bag is written whole beside its place and renamed: nothing of it stays."""
    bag = small_disk / "M" / "bag"
    code, _, err = run_cli("simulate", "scene", "arena", "--bag", bag)
    assert code == 2, err
    line = one_error_line(err)
    assert str(bag) in line and "No space left on device" in line
    assert not bag.exists() and not list((small_disk / "M").iterdir())


def test_a_batch_marker_on_a_full_disk_leaves_nothing_that_blocks_a_rerun(small_disk):
    """#48 §8: a batch whose marker met a full disk left it 0 bytes long, and every later
    rerun was refused ("not a drivable batch folder"). Written atomically, none is left."""
    pytest.importorskip("distributed", reason="pip install 'drivable[batch]'")
    from drivable.batch import check_batch_folder, run_batch
    from drivable.errors import InputError

    inputs = [small_disk.parent / "a.npy", small_disk.parent / "b.npy"]
    for path in inputs:
        np.save(path, np.zeros((10, 3), np.float32))
    (small_disk / "more").write_bytes(bytes(250_000 - 4096))  # what is left, nearly
    try:
        while True:  # the last few blocks too
            with open(small_disk / "rest", "ab") as fh:
                fh.write(bytes(4096))
    except OSError:
        pass
    out = small_disk / "batch"
    with pytest.raises(InputError, match="No space left"):
        run_batch(inputs, out, workers=1)
    assert not (out / ".drivable-output.json").exists()
    check_batch_folder(out)  # a rerun is not refused


def test_a_second_run_on_the_same_folder_is_refused_while_the_first_writes(tmp_path):
    """#48 §7: two `drivable run` on one --out both exited 0, the second's first commit
    deleting the first one's sweeps. The first holds the folder (a lock beside it); the
    second is one line and exit 2, and the first's sweeps are all there at its end."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "drivable", "run", "--simulate", "floor", "--laser-turn",
           "0.005", "--scans", "20", "--out", str(out)]  # fmt: skip
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while "map: 1 sweeps" not in first.stderr.readline():
            assert time.monotonic() < deadline and first.poll() is None
        second = subprocess.run(cmd + ["--sweeps", "1"], capture_output=True, text=True,
                                timeout=300)  # fmt: skip
        assert second.returncode == 2, second.stderr
        assert "is being written by another drivable" in one_error_line(second.stderr)
        first.send_signal(signal.SIGINT)
        stdout, _ = first.communicate(timeout=60)
    finally:
        first.kill()
    assert first.returncode == 0, stdout
    mapped = int(stdout.split(" sweeps mapped")[0].split()[-1])
    assert len(_sweep_files(out)) == mapped >= 1
    assert not list(tmp_path.glob(".*drivable-lock"))  # let go at the end


def test_a_rerun_keeps_a_users_empty_folder_and_link_inside_the_output(files):
    """#48 §7: a rerun replaced the output folder with a user's empty subfolder and a link to
    a folder in it (neither is a file, so neither was seen). Anything the marker does not
    list is foreign: refused, named, kept."""
    out = files / "result"
    args = ("classify", files / "cloud.pcd", "--out", out, "--pictures", "none")
    code, _, err = run_cli(*args)
    assert code == 0, err
    (out / "notes").mkdir()
    code, _, err = run_cli(*args)
    assert code == 2 and "notes" in one_error_line(err) and (out / "notes").is_dir()
    (out / "notes").rmdir()
    elsewhere = files / "elsewhere"
    elsewhere.mkdir()
    (out / "data").symlink_to(elsewhere)
    code, _, err = run_cli(*args)
    assert code == 2 and "data" in one_error_line(err) and (out / "data").is_symlink()
    (out / "data").unlink()
    code, _, err = run_cli(*args)  # ours alone again: replaced
    assert code == 0, err


def test_an_out_symlink_stays_a_symlink(files):
    """--out naming a link to an empty folder: the result lands in the folder it names, and
    the link is left as it was (it used to be replaced by a real folder)."""
    target = files / "elsewhere"
    target.mkdir()
    link = files / "link"
    link.symlink_to(target)
    code, _, err = run_cli("classify", files / "cloud.pcd", "--out", link, "--pictures", "none")
    assert code == 0, err
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert (target / "point_labels.npy").is_file()
    file_link = files / "tilt.json"
    file_link.symlink_to(files / "calibrations-tilt.json")  # not there yet
    code, _, err = run_cli("calibrate", "fit", files / "log.npz", "--out", file_link)
    assert code == 0, err
    assert file_link.is_symlink() and json.loads(file_link.read_text())["axis"] == "tilt"


@pytest.mark.parametrize(
    "module, args, extra",
    [
        ("distributed", ["classify", "cloud.pcd", "cloud2.pcd", "--out", "o"], "drivable[batch]"),
        ("serial", ["run", "--simulate", "floor", "--out", "o"], "drivable[devices]"),
        ("rosbags", ["bag", "info", "x.bag"], "drivable[bag]"),
    ],
)
def test_a_missing_extra_is_named_not_a_traceback(files, module, args, extra):
    """The first install has no extras: a batch used to raise ModuleNotFoundError."""
    (files / "cloud2.pcd").write_bytes((files / "cloud.pcd").read_bytes())
    (files / "x.bag").write_bytes(b"")
    code = (
        f"import sys; sys.modules[{module!r}] = None\n"
        "from drivable.cli import main\n"
        f"main({args!r})\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=files, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2, done.stderr
    assert extra in one_error_line(done.stderr)
    assert not (files / "o").exists()


# ----------------------------------------------------------------------------- memory

_PEAK = """
import json
import numpy as np
from drivable.config import make_config
from drivable.grid import grid_memory
from drivable.pipeline import classify

def status(key):  # kB in /proc/self/status
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024

rng = np.random.default_rng(0)
pts = np.column_stack([rng.uniform(-14, 14, (100_000, 2)), rng.normal(-1.7, 0.02, 100_000)])
cfg = make_config("lidar")
warm = cfg.model_copy(update={"grid": cfg.grid.model_copy(update={"cell_size": 0.5})})
classify(pts[:1000], config=warm)  # the kernels compiled, the imports done
with open("/proc/self/clear_refs", "w") as fh:  # the peak so far (compiling) forgotten
    fh.write("5")
base = status("VmRSS")
grid = cfg.grid.model_copy(update={"cell_size": 0.02, "max_range": 20.0, "max_cells": 10**8})
result = classify(pts, config=cfg.model_copy(update={"grid": grid}))
peak = status("VmHWM")
print(json.dumps({"measured": peak - base, "estimated": grid_memory(result.grid.spec.shape,
      len(pts)), "cells": int(np.prod(result.grid.spec.shape))}))
"""


@pytest.mark.slow
def test_the_grid_memory_estimate_is_within_2x_of_the_measured_peak():
    """A grid of about 2M cells (0.02 m over 28 m): its peak RSS above the warmed-up
    process (the peak of compiling forgotten first), against the estimate the refusal
    uses."""
    if not Path("/proc/self/clear_refs").exists():
        pytest.skip("needs Linux's /proc/self/clear_refs to reset the peak RSS")
    done = subprocess.run(
        [sys.executable, "-c", _PEAK], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["cells"] > 1_900_000
    assert 0.5 <= got["estimated"] / got["measured"] <= 2.0, got


def test_settings_that_would_exhaust_memory_are_refused_before_allocating(files):
    """cell_size 0.01 with max_cells 1e8 (both allowed) reached 23.6 GB on a KITTI scan
    before the OOM killer; now the estimate is checked against the budget first."""
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-40, 40, (5000, 2)), rng.normal(-1.7, 0.02, 5000)])
    np.save(files / "wide.npy", pts)
    (files / "fine.toml").write_text(
        "[grid]\ncell_size = 0.01\nmax_cells = 100000000\nmax_range = 50.0\n"
    )
    _refused_and_untouched(
        files, "--max-memory", "2G", "classify", files / "wide.npy", "--config",
        files / "fine.toml", "--out", files / "o", says="more than the 2.00 GiB allowed",
    )  # fmt: skip
    _refused_and_untouched(
        files, "--max-memory", "lots", "classify", files / "wide.npy", "--out", files / "o",
        says="'lots' is not a size",
    )  # fmt: skip
    _refused_and_untouched(
        files, "--max-memory", "300M", "classify", files / "wide.npy", files / "cloud.pcd",
        "--workers", "16", "--out", files / "o", says="a local cluster of 2 workers",
    )  # fmt: skip

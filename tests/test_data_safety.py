"""Data safety (the probe of hostile cases): no output may be an input, nothing is written
outside the paths given, ``run`` writes as it goes and says what it wrote, calibrations are
matched to their joints by axis."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from helpers import one_error_line, run_cli

from drivable.io import write_cloud
from drivable.sim import build_scene, simulate_sweep, write_truth
from drivable.sim.scanner import simulate_calibration, simulate_repeatability
from drivable.sweep import write_sweep


@pytest.fixture()
def files(tmp_path):
    sweep, truth = simulate_sweep(build_scene("floor"), plan="nod", seed=1)
    write_sweep(tmp_path / "sweep.npz", sweep)
    write_truth(tmp_path / "sweep.truth.npz", truth)
    np.savez_compressed(tmp_path / "log.npz", **simulate_calibration("tilt", seed=1))
    np.savez_compressed(tmp_path / "rep.npz", **simulate_repeatability(seed=1))
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-5, 5, (2000, 2)), rng.normal(-1.7, 0.01, 2000)])
    write_cloud(tmp_path / "cloud.pcd", pts)
    return tmp_path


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
        ("calibrate", "log.npz", "--out", "log.npz"),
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
        files, "calibrate", "log.npz", "--out", "alias.npz", says="is also an input"
    )

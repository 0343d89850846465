import re
import subprocess
import sys

import numpy as np
import pytest
from helpers import BAD_SWEEPS, one_error_line, run_cli, write_sweep_arrays
from typer.testing import CliRunner

from drivable.cli import app
from drivable.geometry import Joint, Mount
from drivable.io import read_cloud
from drivable.sweep import Sweep, write_sweep

runner = CliRunner()


def _floor_sweep(tmp_path):
    """A tilt-only sweep of a floor: every reading at phi = 0 lies on z = -(h + r)."""
    r, h = 0.04, 0.35
    betas = np.radians([8.0, 15.0, 25.0, 40.0])
    d = (h + r * np.cos(betas)) / np.sin(betas)
    ranges = np.stack([d, d], axis=1).astype(np.float32)  # two beams at phi = 0 and a tiny angle
    mount = Mount((Joint("tilt", "y", (0.0, 0.0, -r)),))
    return (
        write_sweep(tmp_path / "floor.npz", Sweep(ranges, 0.0, 1e-9, mount, betas[:, None])),
        h,
        r,
    )


def test_assemble_writes_cloud(tmp_path):
    path, h, r = _floor_sweep(tmp_path)
    out = tmp_path / "cloud.ply"
    res = runner.invoke(app, ["assemble", str(path), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert re.search(r"points\s+\S\s+8\s", res.output), res.output  # 4 scans x 2 beams
    pts = read_cloud(out).points
    np.testing.assert_allclose(pts[:, 2], -(h + r), atol=1e-5)  # float32 file


def test_bad_sweep_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_text("junk")
    res = subprocess.run(
        [sys.executable, "-m", "drivable", "assemble", str(bad), "--out", str(tmp_path / "c.npy")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(bad) in lines[0] and "not a zip" in lines[0]
    assert not (tmp_path / "c.npy").exists()


def test_assemble_refuses_unknown_output_before_work(tmp_path):
    path, _, _ = _floor_sweep(tmp_path)
    res = runner.invoke(app, ["assemble", str(path), "--out", str(tmp_path / "c.xyz")])
    assert res.exit_code == 2


@pytest.mark.parametrize("case", sorted(BAD_SWEEPS))
def test_every_malformed_sweep_exits_2_with_one_line(tmp_path, case):
    over, message = BAD_SWEEPS[case]
    path = write_sweep_arrays(tmp_path, **over)
    for cmd in (
        ["assemble", path, "--out", tmp_path / "c.npy"],
        ["classify", path, "--out", tmp_path / "out"],
    ):
        code, _, err = run_cli(*cmd)
        assert code == 2, (case, err)
        line = one_error_line(err)
        assert message in line and str(path) in line
    assert not (tmp_path / "c.npy").exists() and not (tmp_path / "out").exists()


def test_failed_classify_keeps_the_good_folder(tmp_path):
    from drivable.sim import build_scene, simulate_sweep

    sweep, _ = simulate_sweep(build_scene("floor"), seed=0)
    good = write_sweep(tmp_path / "good.npz", sweep)
    out = tmp_path / "out"
    assert (
        runner.invoke(app, ["classify", str(good), "--out", str(out), "--no-pictures"]).exit_code
        == 0
    )
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bad = tmp_path / "bad.npz"
    bad.write_bytes(good.read_bytes()[:100])
    res = runner.invoke(app, ["classify", str(bad), "--out", str(out)])
    assert res.exit_code == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".out")] == []
    # a folder that is not ours is never replaced
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    res = runner.invoke(app, ["classify", str(good), "--out", str(mine)])
    assert res.exit_code == 2 and (mine / "notes.txt").read_text() == "keep me"


def test_classify_writes_every_output_and_config_file_applies(tmp_path):
    import json

    from drivable.maps import read_nav2_map
    from drivable.sim import build_scene, simulate_sweep

    sweep, _ = simulate_sweep(build_scene("bar"), seed=0)
    path = write_sweep(tmp_path / "bar.npz", sweep)
    cfg = tmp_path / "robot.toml"
    cfg.write_text("[robot]\nmax_step = 0.1\n[grid]\ncell_size = 0.05\n")
    out = tmp_path / "out"
    res = runner.invoke(app, ["classify", str(path), "--out", str(out), "--config", str(cfg)])
    assert res.exit_code == 0, res.output
    names = {p.name for p in out.iterdir()}
    assert {
        "point_labels.npy",
        "grid.npz",
        "map.yaml",
        "map.pgm",
        "summary.json",
        "config.json",
        "classes.png",
        "features.png",
        "side.png",
        "depth.png",
        "points.ply",
    } <= names
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["robot"]["max_step"] == 0.1
    assert summary["grid"]["resolution"] == 0.05
    labels = np.load(out / "point_labels.npy")
    assert labels.dtype == np.uint8 and labels.size == sweep.n_readings
    with np.load(out / "grid.npz") as g:
        grid_labels = g["labels"]
    nav, _ = read_nav2_map(out / "map.yaml")
    np.testing.assert_array_equal(nav == 100, grid_labels == 2)
    np.testing.assert_array_equal(nav == 0, grid_labels == 1)
    cfg.write_text("[robot]\nmax_step = -1\n")
    res = runner.invoke(
        app, ["classify", str(path), "--out", str(tmp_path / "o2"), "--config", str(cfg)]
    )
    assert res.exit_code == 2 and "robot.max_step" in res.output


@pytest.mark.slow
def test_compile_fills_a_fresh_kernel_cache(tmp_path):
    """`drivable compile` (the README's install step) compiles what the demo's and a LiDAR
    cloud's paths call into the cache, from an empty one."""
    import os

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    run = subprocess.run(
        [sys.executable, "-m", "drivable", "compile"], capture_output=True, text=True, env=env
    )
    assert run.returncode == 0, run.stderr
    assert "compiled the kernels" in run.stdout
    cached = {p.name.split("-")[0] for p in tmp_path.rglob("*.nbi")}
    for kernel in (
        "_median_kernel.prefilter_valid_kernel",
        "_assembly_kernel.assemble_kernel",
        "_binning.sum_points_kernel",
        "_pca_kernel.hierarchical_pca_kernel",
        "_depth_kernels.drops_kernel",
        "_fused_kernels.point_verdicts_kernel",
        "_range_image_kernel.scatter_points_kernel",
    ):
        assert kernel in cached, (kernel, sorted(cached))
    assert len(list(tmp_path.rglob("*.nbc"))) >= len(cached)


@pytest.mark.parametrize(
    "module, allowed",
    [("drivable.cli", set()), ("drivable.devices.scip", {"numpy"})],
    ids=["the command line", "the laser driver"],
)
def test_the_package_face_is_lazy(module, allowed):
    """``drivable --help`` and a driver load none of the heavy libraries they do not use
    (numba's compiler, scipy, pydantic; numpy only where the driver decodes into arrays)."""
    heavy = ("numba", "scipy", "pydantic", "numpy", "matplotlib")
    code = f"import sys, {module}; print(','.join(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert set(filter(None, out.stdout.strip().split(","))) == allowed


def test_the_classify_function_survives_its_subpackage_being_imported():
    import drivable.classifiers  # noqa: F401
    from drivable import classify

    assert callable(classify) and classify.__module__ == "drivable.pipeline"


@pytest.mark.parametrize(
    "args, says",
    [
        (["simulate", "stepfield"], "drivable simulate scene NAME"),
        (["calibrate", "log.npz"], "drivable calibrate fit LOG"),
    ],
)
def test_a_short_spelling_of_0_1_is_answered_with_the_command_to_give(args, says):
    from helpers import one_error_line, run_cli

    code, _, err = run_cli(*args)
    assert code == 2 and says in one_error_line(err)

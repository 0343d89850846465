import subprocess
import sys

import numpy as np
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
    return write_sweep(tmp_path / "floor.npz", Sweep(ranges, 0.0, 1e-9, mount, betas[:, None])), h, r


def test_assemble_writes_cloud(tmp_path):
    path, h, r = _floor_sweep(tmp_path)
    out = tmp_path / "cloud.ply"
    res = runner.invoke(app, ["assemble", str(path), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "points" in res.output and "8" in res.output
    pts = read_cloud(out).points
    np.testing.assert_allclose(pts[:, 2], -(h + r), atol=1e-5)  # float32 file


def test_bad_sweep_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_text("junk")
    res = subprocess.run([sys.executable, "-m", "drivable", "assemble", str(bad), "--out",
                          str(tmp_path / "c.npy")], capture_output=True, text=True)
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(bad) in lines[0] and "not a zip" in lines[0]
    assert not (tmp_path / "c.npy").exists()


def test_assemble_refuses_unknown_output_before_work(tmp_path):
    path, _, _ = _floor_sweep(tmp_path)
    res = runner.invoke(app, ["assemble", str(path), "--out", str(tmp_path / "c.xyz")])
    assert res.exit_code == 2

"""The 3-D view in a real headless Chromium: the page loads, draws with WebGL, and reports the
number of points it drew. The screenshot is kept in test-artifacts/view.png."""

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from drivable.cli import app
from drivable.view import serve_in_thread, view_data

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARTIFACTS = Path(os.environ.get("DRIVABLE_ARTIFACTS", "test-artifacts"))
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--window-size=1200,800",
    "--virtual-time-budget=20000",
]


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("view") / "demo"
    assert CliRunner().invoke(app, ["demo", "--out", str(out)]).exit_code == 0
    return out


def test_view_data_from_a_classify_folder(demo_dir):
    data = view_data(demo_dir)
    pts = np.frombuffer(data["points.bin"], np.float32).reshape(-1, 3)
    labels = np.frombuffer(data["labels.bin"], np.uint8)
    point_labels = np.load(demo_dir / "point_labels.npy")
    summary = json.loads((demo_dir / "summary.json").read_text())
    # one point per reading that became a point (after the prefilter), with its label
    from drivable.config import make_config
    from drivable.pipeline import prefilter
    from drivable.sweep import assemble, read_sweep

    sweep = read_sweep(demo_dir / "arena.npz")
    cloud = assemble(sweep, prefilter(sweep, make_config("tilting-laser")))
    assert pts.shape[0] == labels.size == summary["points"] == len(cloud)
    np.testing.assert_array_equal(labels, point_labels[cloud.index])
    np.testing.assert_allclose(pts, cloud.points, atol=1e-5)  # float32 in the PLY
    grid = json.loads(data["grid.json"])
    assert grid["shape"] == summary["grid"]["shape"]


def test_view_refuses_a_folder_that_is_not_ours(tmp_path):
    res = CliRunner().invoke(app, ["view", str(tmp_path), "--port", "0"])
    assert res.exit_code == 2 and "not a drivable classify folder" in res.output


@pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("CI"),
    reason="Chromium is not installed (apt-get install chromium); CI installs it",
)
def test_page_draws_in_headless_chromium(demo_dir, tmp_path):
    assert CHROMIUM is not None, "CI must have Chromium (see .ci/run)"
    server, url = serve_in_thread(demo_dir)
    try:
        flags = FLAGS + [f"--user-data-dir={tmp_path / 'profile'}"]
        dom = subprocess.run(
            [CHROMIUM, *flags, "--dump-dom", url], capture_output=True, text=True, timeout=180
        ).stdout
        status = re.findall(r'id="status">([^<]*)<', dom)
        drawn = re.findall(r'data-drawn="(\d+)"', dom)
        expected = np.frombuffer(view_data(demo_dir)["labels.bin"], np.uint8).size
        assert status == ["drawn"], status
        assert drawn == [str(expected)]
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        shot = ARTIFACTS / "view.png"
        subprocess.run(
            [CHROMIUM, *flags, f"--screenshot={shot}", url],
            capture_output=True,
            timeout=180,
            check=True,
        )
        from PIL import Image

        img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
        # WebGL drew: the 3-D panel holds the thesis' drivable green, not only the background
        green = (img[..., 1] > 150) & (img[..., 0] < 120) & (img[..., 2] < 140)
        assert green[:, :900].sum() > 1000
    finally:
        server.shutdown()


def test_bundle_matches_its_recorded_inputs():
    """web/bundle.sha256 records the sources, the pinned lockfile and the bundle built from
    them (web/rebuild-check.sh rebuilds and compares); any edit to one without the others
    fails here."""
    import hashlib

    root = Path(__file__).resolve().parents[1]
    lines = (root / "web" / "bundle.sha256").read_text().split("\n")
    recorded = dict(reversed(line.split()) for line in lines if line.strip())
    assert set(recorded) == {
        "web/package.json",
        "web/package-lock.json",
        "web/src/viewer.js",
        "src/drivable/web/viewer.js",
    }
    for rel, digest in recorded.items():
        assert hashlib.sha256((root / rel).read_bytes()).hexdigest() == digest, rel

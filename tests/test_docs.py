"""The documentation site: it builds with ``mkdocs build --strict`` (no broken link, no page
left out of the navigation), its references are what the code makes, the README stays short,
every tutorial block marked ``sh`` runs as it is (against the simulator: the blocks marked
``bash`` need hardware or a ROS 2 robot), and the home page draws in headless Chromium (the
screenshot is kept in test-artifacts/site_home.png)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
ARTIFACTS = Path(os.environ.get("DRIVABLE_ARTIFACTS", "test-artifacts"))
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def test_the_readme_stays_short():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 200


def test_the_cli_reference_is_what_the_commands_say():
    from drivable.reference import cli_reference

    assert (DOCS / "reference" / "cli.md").read_text() == cli_reference(), (
        "docs/reference/cli.md is stale: python -m drivable.reference cli > docs/reference/cli.md"
    )


def _site(tmp_path) -> Path:
    pytest.importorskip("mkdocs", reason="the docs site: pip install '.[docs]' (the test extra)")
    site = tmp_path / "site"
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    return site


@pytest.mark.slow
def test_the_site_builds_strictly_and_its_home_page_draws(tmp_path):
    site = _site(tmp_path)
    assert (site / "index.html").exists() and (site / "reference" / "cli" / "index.html").exists()
    api = (site / "reference" / "api" / "index.html").read_text()
    assert "read_sweep" in api and "with_overrides" in api  # mkdocstrings read the docstrings
    # Sphinx roles are not markdown: mkdocstrings shows ':func:' as it stands (issue #48)
    raw = re.findall(r":(?:func|class|meth|mod|data|attr|exc):<code>", api)
    assert not raw, f"{len(raw)} raw Sphinx roles on the API page"
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("CI must have Chromium (see .ci/run)")
        pytest.skip("Chromium is not installed (apt-get install chromium); CI installs it")
    import http.server
    import threading
    from functools import partial

    handler = partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    shot = ARTIFACTS / "site_home.png"
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    try:
        subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--window-size=1200,900",
             f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
             f"http://127.0.0.1:{server.server_address[1]}/"],
            capture_output=True, timeout=180, check=True,
        )  # fmt: skip
    finally:
        server.shutdown()
    import numpy as np
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    # the theme's header bar drew (material's indigo) and the demo's picture (its green)
    indigo = (img[:40, :, 2] > 150) & (img[:40, :, 0] < 120)
    green = (img[..., 1] > 150) & (img[..., 0] < 120) & (img[..., 2] < 140)
    assert indigo.mean() > 0.5 and green.sum() > 5000


PAGES_WITH_RUNNABLE_BLOCKS = [
    "tutorials/thesis-hardware.md",
    "tutorials/robot-bag.md",
    "tutorials/dataset-cluster.md",
]


def test_every_page_with_commands_to_run_is_tested():
    """A page with an ``sh`` block is in the list the next test runs."""
    pages = {
        str(p.relative_to(DOCS))
        for p in DOCS.rglob("*.md")
        if re.search(r"^```sh$", p.read_text(), re.M)
    }
    assert pages == set(PAGES_WITH_RUNNABLE_BLOCKS)


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES_WITH_RUNNABLE_BLOCKS)
def test_the_tutorials_commands_run_as_they_are(page, tmp_path):
    pytest.importorskip("serial", reason="the simulated head: pip install 'drivable[devices]'")
    text = (DOCS / page).read_text()
    blocks = re.findall(r"^```sh\n(.*?)^```", text, re.S | re.M)
    assert blocks
    script = "set -euo pipefail\n" + "\n".join(blocks)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    run = subprocess.run(
        ["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=900,
    )  # fmt: skip
    assert run.returncode == 0, (run.stdout[-2000:], run.stderr[-3000:])

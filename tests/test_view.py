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
from cdp import FLAGS as CDP_FLAGS
from typer.testing import CliRunner

from drivable.cli import app
from drivable.view import serve_in_thread, view_data

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARTIFACTS = Path(os.environ.get("DRIVABLE_ARTIFACTS", "test-artifacts"))
FLAGS = [*CDP_FLAGS, "--virtual-time-budget=20000"]  # one load, its scripts run


def _dump_dom(url: str, tmp_path) -> str:
    """The page's DOM once headless Chromium has run its scripts."""
    flags = FLAGS + [f"--user-data-dir={tmp_path / 'profile'}"]
    return subprocess.run(
        [CHROMIUM, *flags, "--dump-dom", url], capture_output=True, text=True, timeout=180
    ).stdout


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
@pytest.mark.slow
def test_page_draws_in_headless_chromium(demo_dir, tmp_path):
    assert CHROMIUM is not None, "CI must have Chromium (see .ci/run)"
    server, url = serve_in_thread(demo_dir)
    try:
        flags = FLAGS + [f"--user-data-dir={tmp_path / 'profile'}"]
        dom = _dump_dom(url, tmp_path)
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


HOSTILE = '<img src=x onerror="document.body.dataset.pwned=1">'


@pytest.fixture(scope="module")
def hostile_dir(tmp_path_factory):
    """A classify folder of a cloud whose file name is HTML with a script in it."""
    d = tmp_path_factory.mktemp("hostile")
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-5, 5, (3000, 2)), rng.normal(-1.7, 0.01, 3000)])
    np.save(d / f"{HOSTILE}.npy", pts)
    res = CliRunner().invoke(
        app, ["classify", str(d / f"{HOSTILE}.npy"), "--out", str(d / "out"), "--pictures", "none"]
    )
    assert res.exit_code == 0, res.output
    return d / "out"


@pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("CI"),
    reason="Chromium is not installed (apt-get install chromium); CI installs it",
)
def test_a_hostile_file_name_is_shown_as_text_and_runs_nothing(hostile_dir, tmp_path):
    """The summary's strings went into the page through innerHTML: the name became an
    <img> whose onerror ran. Now they are text: the name shows, nothing runs."""
    assert CHROMIUM is not None, "CI must have Chromium (see .ci/run)"
    server, url = serve_in_thread(hostile_dir)
    try:
        dom = _dump_dom(url, tmp_path)
    finally:
        server.shutdown()
    assert re.findall(r'id="status">([^<]*)<', dom) == ["drawn"]
    assert "pwned" not in dom.split("<table", 1)[0]  # the body carries no data-pwned
    table = dom.split('id="summary"', 1)[1].split("</table>", 1)[0]
    assert "<img" not in table
    assert "&lt;img src=x onerror=" in table  # shown, as text


def test_the_server_answers_only_its_own_names(demo_dir):
    """Against DNS rebinding: a request naming another host is refused."""
    import http.client

    server, url = serve_in_thread(demo_dir)
    try:
        port = server.server_address[1]
        for host, status in (
            (f"127.0.0.1:{port}", 200),
            (f"localhost:{port}", 200),
            (f"evil.example:{port}", 421),
            ("127.0.0.1", 421),
        ):
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            conn.request("GET", "/data/summary.json", headers={"Host": host})
            assert conn.getresponse().status == status, host
            conn.close()
    finally:
        server.shutdown()


def _spoil_grid(folder: Path, dest: Path, **arrays) -> Path:
    shutil.copytree(folder, dest)
    with np.load(dest / "grid.npz") as z:
        data = {k: z[k] for k in z.files}
    for key, value in arrays.items():
        if value is None:
            data.pop(key)
        else:
            data[key] = value
    np.savez_compressed(dest / "grid.npz", **data)
    return dest


@pytest.mark.parametrize(
    "spoil, says",
    [
        (dict(labels=None), "has no 'labels' array"),
        (dict(resolution=np.array("ten")), "'resolution' must be a number"),
        (dict(resolution=np.float64(-1.0)), "'resolution' must be a positive number"),
        (dict(labels=np.zeros((10000, 10000), np.uint8)), "10000 x 10000 cells is too large"),
    ],
    ids=["no labels", "text resolution", "negative resolution", "10000 x 10000"],
)
def test_view_checks_the_folder_before_loading_it(demo_dir, tmp_path, spoil, says):
    """Each was a KeyError or ValueError traceback, or (the 121 KB grid of 10000 x 10000
    labels) 1.8 GB taken before serving; now one line and exit 2."""
    bad = _spoil_grid(demo_dir, tmp_path / "bad", **spoil)
    res = CliRunner().invoke(app, ["view", str(bad), "--port", "0"])
    assert res.exit_code == 2, res.output
    assert says in res.output and len(res.output.strip().splitlines()) == 1


def _raw(port: int, request: bytes) -> bytes:
    """A request as bytes, the whole answer back (the server closes after it)."""
    import socket

    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(request)
        out = b""
        while chunk := s.recv(65536):
            out += chunk
    return out


def test_every_method_checks_the_host_and_nothing_of_the_folder_is_served(
    demo_dir, tmp_path, monkeypatch
):
    """#48: HEAD fell through to a file server of the working folder, for any Host."""
    (tmp_path / "secret.txt").write_text("not for the browser")
    (tmp_path / "link").symlink_to(tmp_path)
    monkeypatch.chdir(tmp_path)  # the folder `drivable view` was started from
    server, _ = serve_in_thread(demo_dir)
    try:
        port = server.server_address[1]
        evil = b"Host: attacker.example\r\n"
        own = b"Host: 127.0.0.1:%d\r\n" % port
        for method in (b"GET", b"HEAD"):
            for path in (b"/secret.txt", b"/link/secret.txt", b"/data/summary.json"):
                reply = _raw(port, method + b" " + path + b" HTTP/1.0\r\n" + evil + b"\r\n")
                assert reply.startswith(b"HTTP/1.0 421"), (method, path, reply[:40])
            for path in (b"/secret.txt", b"/link/secret.txt"):  # never the folder's files
                reply = _raw(port, method + b" " + path + b" HTTP/1.0\r\n" + own + b"\r\n")
                assert reply.startswith(b"HTTP/1.0 404") and b"not for" not in reply
        head = _raw(port, b"HEAD /data/summary.json HTTP/1.0\r\n" + own + b"\r\n")
        assert head.startswith(b"HTTP/1.0 200") and head.endswith(b"\r\n\r\n")  # no body
        # two Host headers: refused, one answer, and the server still answers after it
        two = _raw(port, b"GET / HTTP/1.0\r\n" + own + evil + b"\r\n")
        assert two.startswith(b"HTTP/1.0 421")
        assert _raw(port, b"GET / HTTP/1.0\r\n" + own + b"\r\n").startswith(b"HTTP/1.0 200")
    finally:
        server.shutdown()

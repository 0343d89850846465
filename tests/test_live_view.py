"""The robot's live view (thesis Fig. 4.10) in a real headless Chromium, the page kept open
over the DevTools protocol while the simulated robot runs: its websocket receives each
sweep, a screenshot after two sweeps shows the current scan line (yellow) over the map, and
a browser that stops reading or goes away costs the robot's loop nothing."""

from __future__ import annotations

import os
import socket
import threading
from pathlib import Path

import numpy as np
import pytest
from cdp import CHROMIUM, Browser
from helpers import needs

pytestmark = [
    pytest.mark.slow,
    needs("serial", "websockets", reason="pip install 'drivable[devices,live]'"),
]

ARTIFACTS = Path(os.environ.get("DRIVABLE_ARTIFACTS", "test-artifacts"))


def test_messages_carry_their_header_and_payload_whole():
    from drivable.runtime.live_view import pack, unpack

    payload = np.arange(7, dtype=np.float32).tobytes()
    header, body = unpack(pack("scan", {"pose": [1.0, 2.0, 0.5]}, payload))
    assert header == {"kind": "scan", "pose": [1.0, 2.0, 0.5]} and body == payload


@pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("CI"),
    reason="Chromium is not installed (apt-get install chromium); CI installs it",
)
def test_the_live_view_follows_the_robot_in_a_real_browser(tmp_path):
    from PIL import Image

    from drivable.runtime.robot import build_robot
    from drivable.runtime.spec import RobotSpec

    robot = build_robot(
        RobotSpec(out=tmp_path / "run", simulate="stepfield", view_port=0, sweeps=3, scans=40)
    )
    view = robot.live_view
    # a client that never reads, and one that goes away at once: neither may hold the robot
    stuck = socket.create_connection(("127.0.0.1", view.port))
    stuck.sendall(
        b"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
        % view.port
    )
    from websockets.sync.client import connect

    with connect(f"ws://127.0.0.1:{view.port}/ws"):
        pass  # and gone
    browser = Browser(tmp_path / "profile")
    try:
        page = browser.open(view.url)
        assert browser.wait_for(page, "document.body.dataset.ready", 60) == "1"
        done = threading.Event()
        threading.Thread(
            target=lambda: (robot.run(3, timeout=300), done.set()), daemon=True
        ).start()
        sweeps = browser.wait_for(
            page, "(document.body.dataset.sweeps || '').split(',').length >= 2 && "
            "document.body.dataset.sweeps", 240,
        )  # fmt: skip
        assert sweeps and sweeps.split(",")[:2] == ["1", "2"], sweeps
        shot = browser.screenshot(page, ARTIFACTS / "live_view.png")
        scans = int(browser.evaluate(page, "document.body.dataset.scans || '0'"))
        assert scans >= 40  # the current scan, as each is taken (40 a sweep)
        assert done.wait(240), "the robot did not finish with a stuck client"
        assert robot.map.sweeps == 3
        final = browser.wait_for(
            page, "document.body.dataset.closed && document.body.dataset.sweeps", 30
        )
    finally:
        browser.close()
        stuck.close()
    assert final == "1,2,3"  # each sweep reached the page
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    panel = img[:, :900]
    yellow = (panel[..., 0] > 200) & (panel[..., 1] > 200) & (panel[..., 2] < 80)
    green = (panel[..., 1] > 120) & (panel[..., 0] < 100) & (panel[..., 2] < 120)
    assert yellow.sum() > 50, yellow.sum()  # the current 2-D scan
    assert green.sum() > 2000, green.sum()  # the map's drivable cells and the cloud


@needs("websockets", reason="pip install 'drivable[live]'")
def test_the_live_view_answers_only_its_own_pages(capfd):
    """#48: any web page could open the websocket and watch the robot; two Host headers
    gave a traceback."""
    import socket

    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    from drivable.runtime.live_view import LiveViewModule

    view = LiveViewModule(0)
    try:
        for origin in ("http://evil.example", f"http://127.0.0.1:{view.port + 1}"):
            with pytest.raises(InvalidStatus) as info:
                connect(f"ws://127.0.0.1:{view.port}/ws", origin=origin, open_timeout=30)
            assert info.value.response.status_code == 403
        for origin in (f"http://127.0.0.1:{view.port}", f"http://localhost:{view.port}", None):
            with connect(f"ws://127.0.0.1:{view.port}/ws", origin=origin, open_timeout=30):
                pass  # its own page, or a tool that is no browser (no Origin)
        with socket.create_connection(("127.0.0.1", view.port), timeout=30) as s:
            s.sendall(
                b"GET / HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nHost: evil.example\r\n\r\n" % view.port
            )
            assert s.recv(100).startswith(b"HTTP/1.1 421")
        with socket.create_connection(("127.0.0.1", view.port), timeout=30) as s:
            s.sendall(b"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:%d\r\n" % view.port)  # and gone
    finally:
        view.on_stop()
    assert "Traceback" not in capfd.readouterr().err

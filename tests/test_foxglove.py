"""The live view: `drivable run --foxglove` serves Foxglove's WebSocket protocol on
127.0.0.1. A client written here from the protocol's text (subprotocol ``foxglove.sdk.v1``;
JSON ``advertise`` and ``subscribe``; binary message data: opcode 1, subscription id u32,
timestamp u64, payload) sees the channels and receives a cloud; the recording holds the
same channels, read back by the ``mcap`` reader."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import time

import pytest

pytest.importorskip("foxglove", reason="the live view: pip install 'drivable[live]'")
pytest.importorskip("serial", reason="pyserial: pip install 'drivable[devices]'")
ws_client = pytest.importorskip("websockets.sync.client", reason="websockets (test extra)")


def _live_view_url(proc) -> str:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        if "live view: ws://" in line:
            return line.split("live view: ")[1].split()[0]
    raise AssertionError("drivable run printed no live view address")


@pytest.mark.slow
def test_foxglove_client_sees_the_channels_and_receives_a_cloud(tmp_path):
    record = tmp_path / "live.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", "--simulate", "stepfield", "--sweeps", "3",
         "--laser-turn", "0.005", "--foxglove", "--foxglove-port", "0", "--record", str(record),
         "--out", str(tmp_path / "run")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        url = _live_view_url(proc)
        assert url.startswith("ws://127.0.0.1:")
        with ws_client.connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:
            assert ws.subprotocol == "foxglove.sdk.v1"
            channels = {}
            while "/drivable/points" not in channels:
                msg = json.loads(ws.recv(timeout=10))
                if msg["op"] == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            assert {"/drivable/points", "/drivable/map", "/tf"} <= set(channels)
            assert channels["/drivable/points"]["schemaName"] == "foxglove.PointCloud"
            assert channels["/drivable/map"]["schemaName"] == "foxglove.Grid"
            sub = {"id": 7, "channelId": channels["/drivable/points"]["id"]}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [sub]}))
            while True:
                frame = ws.recv(timeout=60)
                if isinstance(frame, bytes) and frame[0] == 0x01:
                    break
            sub_id, stamp = struct.unpack_from("<IQ", frame, 1)
            payload = frame[13:]
            assert sub_id == 7 and stamp > 0
            assert len(payload) > 17 * 10_000  # thousands of points, 17 bytes each
            for name in (b"red", b"alpha", b"label"):
                assert name in payload[:2000]  # the fields, before the point data
        proc.wait(timeout=120)
        assert proc.returncode == 0, proc.stderr.read()
    finally:
        proc.kill()

    from mcap.reader import make_reader

    with open(record, "rb") as f:
        reader = make_reader(f)
        topics = {}
        for _, channel, _ in reader.iter_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
    assert topics["/drivable/points"] == 3 and topics["/drivable/map"] == 3
    assert topics["/tf"] == 6  # odom -> base_link and base_link -> drivable_laser, a sweep

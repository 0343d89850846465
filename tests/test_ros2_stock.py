"""A stock ROS 2 node hears drivable: rclpy (Kilted, from PyPI's ``ros-*`` wheels) on
``rmw_fastrtps_cpp``, ROS 2's default middleware, subscribed as nav2 and a costmap
subscribe. drivable's own Cyclone test peer shares Cyclone's view of the types and never
saw that Fast DDS endpoints did not match; this one is the real thing.

Everything stays on loopback (Cyclone held to ``lo`` with the one peer 127.0.0.1, Fast DDS
with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), in a domain of this test's own."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip("rclpy", reason="stock ROS 2: pip install ros-rclpy ros-nav-msgs ... (cp311)")
pytest.importorskip("serial", reason="pyserial: pip install 'drivable[devices]'")

from helpers import LOOPBACK

LISTENER = r'''
"""A stock ROS 2 node: the map as nav2's map subscribers take it (reliable, transient
local, depth 1), the clouds with the default QoS; the first of each, and when it came."""
import json, sys, time
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import PointCloud2

rclpy.init()
node = Node("stock_listener")
got = {}

def cloud(name):
    def take(m):
        got.setdefault(name, {"t": time.time(), "width": m.width, "frame": m.header.frame_id,
                              "fields": [f.name for f in m.fields], "point_step": m.point_step})
    return take

def on_map(m):
    got.setdefault("map", {"t": time.time(), "width": m.info.width, "height": m.info.height,
                           "frame": m.header.frame_id, "values": sorted(set(m.data)),
                           "resolution": m.info.resolution})

latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
node.create_subscription(OccupancyGrid, "/map", on_map, latched)
for topic in ("/drivable/points", "/drivable/obstacles", "/drivable/ground"):
    node.create_subscription(PointCloud2, topic, cloud(topic), 10)
deadline = time.time() + float(sys.argv[2])
while time.time() < deadline and len(got) < 4:
    rclpy.spin_once(node, timeout_sec=0.1)
open(sys.argv[1], "w").write(json.dumps(got))
'''


def test_a_stock_ros2_node_on_fast_dds_receives_the_map_and_the_clouds(tmp_path):
    domain = str(40 + (os.getpid() + 13) % 150)
    env = {
        **os.environ,
        "ROS_DOMAIN_ID": domain,
        "CYCLONEDDS_URI": LOOPBACK,
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    (tmp_path / "listener.py").write_text(LISTENER)
    robot = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", "--simulate", "stepfield", "--dds",
         "--laser-turn", "0.03", "--scans", "60", "--out", str(tmp_path / "run")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    lines: list[tuple[float, str]] = []

    def read():
        for line in robot.stderr:
            lines.append((time.time(), line))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 180
        while not any("map: 1 sweeps" in ln for _, ln in lines):
            assert time.monotonic() < deadline and robot.poll() is None, lines[-5:]
            time.sleep(0.05)
        # joins late: the map was published before this node existed (transient local)
        listener = subprocess.run(
            [sys.executable, str(tmp_path / "listener.py"), str(tmp_path / "got.json"), "120"],
            env=env, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert listener.returncode == 0, listener.stderr[-2000:]
    finally:
        robot.send_signal(signal.SIGINT)
        robot.wait(timeout=60)
    got = json.loads((tmp_path / "got.json").read_text())
    assert set(got) == {"map", "/drivable/points", "/drivable/obstacles", "/drivable/ground"}
    m = got["map"]
    assert (m["width"], m["height"], m["frame"]) == (80, 80, "odom")
    assert set(m["values"]) == {-1, 0, 100}  # nav2's unknown, free and occupied
    assert abs(m["resolution"] - 0.1) < 1e-6
    points = got["/drivable/points"]
    assert points["fields"] == ["x", "y", "z", "label"] and points["point_step"] == 13
    assert points["width"] > 1000
    for topic in ("/drivable/obstacles", "/drivable/ground"):
        assert got[topic]["fields"] == ["x", "y", "z"] and got[topic]["width"] > 10

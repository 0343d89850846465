"""Labelled clouds that reach a stock ROS 2 subscriber at ROS defaults (issue #44): a stock
rclpy node (Fast DDS, no XML profile) plays a LiDAR scan as ``sensor_msgs/PointCloud2`` on
``/points`` at 10 Hz with the sensor-data QoS its drivers use, and subscribes to
``/drivable/points`` with the sensor-data QoS (best effort) too, as RViz and nav2's
costmaps do; ``drivable run --ros2-in --cloud-topic /points`` classifies between them, over
each path: ``--ros2`` (drivable's own rclpy node, on Fast DDS) and ``--dds`` (Cyclone DDS).

Counted on the receiving side: the clouds sent, the labelled clouds received, and the
latency from a cloud's stamp (the wall clock when it was sent) to its labelled cloud's
arrival (median, 95th percentile). Target: at least 95 % received at 10 Hz.

    python benchmarks/ros2_delivery.py [KITTI.bin] [--seconds 20] [--rate 10] [--markdown]

Without a scan, a simulated street of 64 rings x 1940 azimuths (about 124k points).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _live import LOOPBACK, street_cloud

from drivable.bench import machine, markdown_table, today

STOCK = r'''
"""A stock ROS 2 LiDAR driver and a stock subscriber in one node, at ROS defaults."""
import json, sys, time
import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from builtin_interfaces.msg import Time
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

pts = np.load(sys.argv[1]).astype(np.float32)
seconds, rate = float(sys.argv[2]), float(sys.argv[3])
rclpy.init()
node = Node("stock_lidar_and_viewer")
fields = [PointField(name=n, offset=4 * k, datatype=7, count=1)
          for k, n in enumerate(("x", "y", "z", "intensity"))]
pub = node.create_publisher(PointCloud2, "/points", qos_profile_sensor_data)
arrivals = []  # (stamp sent, arrival): wall clock both
def on_labelled(m):
    arrivals.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, time.time()))
node.create_subscription(PointCloud2, "/drivable/points", on_labelled, qos_profile_sensor_data)
deadline = time.time() + 120
while pub.get_subscription_count() == 0:
    assert time.time() < deadline, "drivable never subscribed"
    rclpy.spin_once(node, timeout_sec=0.05)
time.sleep(3.0)  # drivable's side learns of this writer a little after this side matched
data = pts.tobytes()
sent, t0 = 0, time.monotonic()
while time.monotonic() - t0 < seconds:
    now = time.time()
    h = Header(stamp=Time(sec=int(now), nanosec=int((now % 1) * 1e9)), frame_id="lidar")
    pub.publish(PointCloud2(header=h, height=1, width=len(pts), fields=fields,
                            is_bigendian=False, point_step=16, row_step=16 * len(pts),
                            data=data, is_dense=True))
    sent += 1
    while time.monotonic() < t0 + sent / rate:
        rclpy.spin_once(node, timeout_sec=0.005)
end = time.time() + 3.0  # the last clouds on their way
while time.time() < end:
    rclpy.spin_once(node, timeout_sec=0.01)
print(json.dumps({"sent": sent, "arrivals": arrivals}), flush=True)
'''


def run(cloud: np.ndarray, transport: str, seconds: float, rate: float, salt: int) -> dict:
    """One path: drivable between the stock node's two topics; what the node received."""
    env = {
        **os.environ,
        "ROS_DOMAIN_ID": str(40 + (os.getpid() + salt) % 150),
        "CYCLONEDDS_URI": LOOPBACK,
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }
    with tempfile.TemporaryDirectory() as tmp:
        np.save(Path(tmp) / "cloud.npy", cloud)
        (Path(tmp) / "stock.py").write_text(STOCK)
        robot = subprocess.Popen(
            [sys.executable, "-m", "drivable", "run", "--ros2-in", "--cloud-topic", "/points",
             transport, "--out", str(Path(tmp) / "run")],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            stock = subprocess.run(
                [sys.executable, str(Path(tmp) / "stock.py"), str(Path(tmp) / "cloud.npy"),
                 str(seconds), str(rate)],
                env=env, capture_output=True, text=True, timeout=seconds + 200,
            )  # fmt: skip
        finally:
            robot.send_signal(signal.SIGINT)
            _, err = robot.communicate(timeout=120)
        if stock.returncode != 0:
            raise SystemExit(f"{transport}: the stock node failed: {stock.stderr[-1500:]}")
    got = json.loads(stock.stdout.strip().splitlines()[-1])
    latency = np.array([1000 * (arrived - stamp) for stamp, arrived in got["arrivals"]])
    return {
        "transport": transport,
        "points": len(cloud),
        "sent": got["sent"],
        "received": len(got["arrivals"]),
        "share": len(got["arrivals"]) / max(got["sent"], 1),
        "latency_ms_median": float(np.median(latency)) if latency.size else float("nan"),
        "latency_ms_p95": float(np.percentile(latency, 95)) if latency.size else float("nan"),
        "start_line": next((ln for ln in err.splitlines() if "ROS 2" in ln), ""),
    }


def markdown(results: list[dict], source: str, seconds: float, rate: float) -> str:
    rows = [
        [
            f"`{r['transport']}`",
            f"{r['sent']}",
            f"{r['received']} ({100 * r['share']:.0f} %)",
            f"{r['latency_ms_median']:.0f} / {r['latency_ms_p95']:.0f} ms",
        ]
        for r in results
    ]
    head = (
        f"{source}: {results[0]['points']} points at {rate:g} Hz for {seconds:g} s, a stock "
        f"rclpy node on Fast DDS at ROS defaults (sensor-data QoS both ways, no XML profile), "
        f"{today()}, {machine()}\n\n"
    )
    table = markdown_table(
        [
            "path",
            "clouds sent",
            "labelled clouds received",
            "latency from the stamp, median / 95 %",
        ],
        rows,
    )
    return head + table


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scan", type=Path, nargs="?", help="a KITTI .bin (default: a simulated street)")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    try:
        import rclpy  # noqa: F401
    except ImportError:
        print("needs ROS 2's rclpy: pip install ros-rclpy ros-rmw-fastrtps-cpp ros-sensor-msgs")
        return 2
    if args.scan is not None:
        cloud = np.fromfile(args.scan, np.float32).reshape(-1, 4)
        source = args.scan.name
    else:
        cloud, source = street_cloud(), "simulated street"
    results = [
        run(cloud, transport, args.seconds, args.rate, salt)
        for salt, transport in enumerate(("--ros2", "--dds"))
    ]
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    print(
        markdown(results, source, args.seconds, args.rate)
        if args.markdown
        else json.dumps(results, indent=1)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

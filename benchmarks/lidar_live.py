"""A LiDAR's clouds live: ``drivable run --ros2-in --cloud-topic /points --dds`` fed by a
second process that publishes a 124k-point cloud at 10 Hz over DDS on loopback (sensor-data
QoS: best effort), as a LiDAR driver does.

Targets (issue #25): over 60 s none dropped, and each labelled cloud published within the
classifier's own time + 5 ms (from the cloud taken off DDS to the labelled cloud written
back, less the classification).

    python benchmarks/lidar_live.py [KITTI.bin] [--seconds 60] [--rate 10] [--markdown]

Without a scan, a simulated street of 64 rings x 1940 azimuths (about 124k points).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _live import LOOPBACK, street_cloud

from drivable.bench import machine, markdown_table, today

PUBLISHER = r'''
"""A LiDAR driver: the cloud of sys.argv[1] (x y z intensity float32) on rt/points, best
effort, at sys.argv[3] Hz for sys.argv[2] s; the count sent to stdout."""
import sys, time
import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic
from drivable.runtime import _ros2_types as T
from drivable.runtime.ros2 import write_cloud

pts = np.load(sys.argv[1]).astype(np.float32)
seconds, rate = float(sys.argv[2]), float(sys.argv[3])
dp = DomainParticipant(int(sys.argv[4]))
writer = DataWriter(dp, Topic(dp, "rt/points", T.PointCloud2),
                    Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5)))
fields = [T.PointField(n, 4 * k, 7, 1) for k, n in enumerate(("x", "y", "z", "intensity"))]
deadline = time.monotonic() + 60
while not writer.get_matched_subscriptions():
    assert time.monotonic() < deadline, "drivable never subscribed"
    time.sleep(0.05)
time.sleep(3.0)  # the other side learns of this writer a little after this side matched
sent, t0 = 0, time.monotonic()
data = pts.tobytes()
while time.monotonic() - t0 < seconds:
    now = time.time()
    sec = int(now)
    header = T.Header(T.Time(sec, int((now - sec) * 1e9)), "lidar")
    msg = T.PointCloud2Bytes(header, 1, len(pts), fields, False, 16, 16 * len(pts), data, True)
    write_cloud(writer, msg)
    sent += 1
    time.sleep(max(0.0, t0 + sent / rate - time.monotonic()))
print(sent, flush=True)
time.sleep(2.0)
'''


def run(cloud: np.ndarray, seconds: float, rate: float) -> dict:
    from drivable.runtime import RobotSpec, build_robot
    from drivable.runtime.ros2_modules import Ros2PublisherModule
    from drivable.runtime.spec import Ros2Names

    os.environ.setdefault("CYCLONEDDS_URI", LOOPBACK)
    domain = str(40 + os.getpid() % 150)
    os.environ["ROS_DOMAIN_ID"] = domain
    with tempfile.TemporaryDirectory() as tmp:
        np.save(Path(tmp) / "cloud.npy", cloud)
        (Path(tmp) / "publisher.py").write_text(PUBLISHER)
        spec = RobotSpec(Path(tmp) / "run", ros2_in=True, ros2=Ros2Names(cloud="/points"), dds=True)
        robot = build_robot(spec)
        publisher = next(m for m in robot.dispatcher.modules if isinstance(m, Ros2PublisherModule))
        publisher.timings = collections.deque(maxlen=100_000)  # every cloud of the run
        robot.dispatcher.start()
        feed = subprocess.Popen(
            [sys.executable, str(Path(tmp) / "publisher.py"), str(Path(tmp) / "cloud.npy"),
             str(seconds), str(rate), domain],
            stdout=subprocess.PIPE, text=True, env=os.environ,
        )  # fmt: skip
        out, _ = feed.communicate(timeout=seconds + 120)
        time.sleep(1.0)
        robot.dispatcher.stop(2.0)
        robot.outputs.finish()
        robot.link.flush(1.0)
        sent = int(out.split()[0])
        source = robot.dispatcher.modules[0]
        latency_ms = sorted(1000 * above for above, _ in publisher.timings)
        classify_ms = sorted(1000 * took for _, took in publisher.timings)
    return {
        "points": len(cloud),
        "seconds": seconds,
        "rate_hz": rate,
        "sent": sent,
        "taken": source.count,
        "published": publisher.published,
        "dropped": sent - publisher.published,
        "dropped_in_queue": robot.detection.inbox.dropped,
        "latency_ms_median": statistics.median(latency_ms) if latency_ms else float("nan"),
        "latency_ms_p95": latency_ms[int(0.95 * (len(latency_ms) - 1))] if latency_ms else 0,
        "latency_ms_max": latency_ms[-1] if latency_ms else float("nan"),
        "classify_ms_median": statistics.median(classify_ms) if classify_ms else float("nan"),
    }


def markdown(res: dict, source: str) -> str:
    rows = [
        ["clouds sent / taken / published", f"{res['sent']} / {res['taken']} / {res['published']}"],
        ["dropped (sent - published)", str(res["dropped"])],
        ["the classifier's own time, median", f"{res['classify_ms_median']:.1f} ms"],
        ["above the classifier, median / 95 % / max",
         f"{res['latency_ms_median']:.1f} / {res['latency_ms_p95']:.1f} / "
         f"{res['latency_ms_max']:.1f} ms"],
    ]  # fmt: skip
    head = (
        f"{source}: {res['points']} points at {res['rate_hz']:g} Hz for {res['seconds']:g} s, "
        f"{today()}, {machine()}\n\n"
    )
    return head + markdown_table(["", "measured"], rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scan", type=Path, nargs="?", help="a KITTI .bin (default: a simulated street)")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    if args.scan is not None:
        cloud = np.fromfile(args.scan, np.float32).reshape(-1, 4)
        source = args.scan.name
    else:
        cloud, source = street_cloud(), "simulated street"
    res = run(cloud, args.seconds, args.rate)
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    print(markdown(res, source) if args.markdown else json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

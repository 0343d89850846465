"""The live robot's loop: latency and sustained rate.

1. Latency: the robot against the simulated sensor head (`drivable run --simulate`), from
   the last scan of a sweep arriving to the map published, less the classifier's own time
   (target: at most 50 ms above it).
2. Sustained rate: sweeps of 75,702 readings (111 scans x 682) offered at 10 a second to
   the whole loop (obstacle detection, the rolling map, ROS 2 out over DDS on loopback where
   cyclonedds is installed, the outputs' per-sweep work), the robot driving along x so the map
   rolls; sweeps done a second, sweeps dropped by the bounded queue, and the process' RSS at
   the start and the end.
3. A 2 MB labelled cloud written to DDS (target: 30 a second or more).

    python benchmarks/runtime.py [--sweeps 8] [--seconds 60]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from _live import LOOPBACK

from drivable.bench import machine, markdown_table, today
from drivable.runtime.bus import Module
from drivable.runtime.messages import DirectedScanResult, LabelledCloud, OccupancyGrid


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


class Probe(Module):
    """Notes when each sweep's result and map pass by."""

    subscriptions = (DirectedScanResult, LabelledCloud, OccupancyGrid)
    queue_size = 10_000

    def __init__(self):
        super().__init__("probe")
        self.result_at, self.classify_s, self.map_at = {}, {}, []

    def handle(self, message):
        now = time.perf_counter()
        if isinstance(message, DirectedScanResult):
            self.result_at[message.request_id] = now
        elif isinstance(message, LabelledCloud):
            self.classify_s[message.request_id] = message.seconds
        else:
            self.map_at.append((message.sweeps, now))


def latency(n_sweeps: int) -> list[str]:
    from drivable.runtime import RobotSpec, build_robot

    with tempfile.TemporaryDirectory() as tmp:
        spec = RobotSpec(Path(tmp) / "run", simulate="stepfield", sweeps=n_sweeps, laser_turn=0.02)
        robot = build_robot(spec)
        probe = robot.dispatcher.add(Probe())
        robot.run(n_sweeps)
    above = []
    for k, t_map in probe.map_at:  # the k-th map: request k's sweep (the robot stands)
        above.append(t_map - probe.result_at[k] - probe.classify_s[k])
    med = statistics.median(above)
    rows = [
        "latency: last scan to map, above the classifier's time",
        f"{len(above)} sweeps",
        f"{1000 * med:.1f} ms (median), {1000 * max(above):.1f} ms (max)",
        "yes" if max(above) <= 0.05 else "no",
    ]
    return rows


class Replay(Module):
    """Offers the prepared sweeps at ``rate`` Hz, the robot 5 cm further along x each time."""

    tick_s = 0.005

    def __init__(self, sweeps, rate):
        super().__init__("replay")
        self.sweeps, self.period, self.sent = sweeps, 1.0 / rate, 0
        self.next_at = None

    def tick(self):
        now = time.perf_counter()
        self.next_at = self.next_at or now
        while now >= self.next_at:
            sweep = self.sweeps[self.sent % len(self.sweeps)]
            self.sent += 1
            self.publish(DirectedScanResult(self.sent, sweep, (0.05 * self.sent, 0.0, 0.0)))
            self.next_at += self.period


def sustained(seconds: float, rate: float = 10.0) -> list[str]:
    from drivable.runtime import RobotSpec
    from drivable.runtime.robot import assemble_robot
    from drivable.sim.scanner import simulate_sweep
    from drivable.sim.scenes import build_scene

    sweeps = [simulate_sweep(build_scene("arena", s), plan=_plan111(), seed=s)[0] for s in range(4)]
    readings = sweeps[0].ranges.size
    dds = _have_cyclonedds()
    if dds:
        os.environ.setdefault("CYCLONEDDS_URI", LOOPBACK)
        os.environ.setdefault("ROS_DOMAIN_ID", "211")
    with tempfile.TemporaryDirectory() as tmp:
        replay = Replay(sweeps, rate)
        spec = RobotSpec(Path(tmp) / "run", dds=dds)
        robot = assemble_robot(spec, replay, plan_deg=_plan111())
        robot.detection.on_start = lambda: None  # the replay, not a laser, sends the sweeps
        robot.detection.inbox.maxlen = 2  # sensor data: keep the newest two
        start_rss = rss_mib()
        robot.dispatcher.start()
        t0 = time.perf_counter()
        time.sleep(seconds)
        done, offered = robot.map.sweeps, replay.sent
        elapsed = time.perf_counter() - t0
        end_rss = rss_mib()
        robot.dispatcher.stop(60.0)
        robot.outputs.finish()  # what the outputs had not written yet, as `run` does
        dropped = robot.detection.inbox.dropped
        files, out_dropped = robot.outputs.written, robot.outputs.inbox.dropped
    return [
        f"sustained: {rate:g} sweeps/s of {readings:,} readings offered"
        + (", ROS 2 out on loopback" if dds else ""),
        f"{elapsed:.0f} s, {offered} offered, {done} mapped, {dropped} dropped; {files} "
        f"sweep files written as they came ({out_dropped} dropped by the outputs)",
        f"{done / elapsed:.1f} sweeps/s; RSS {start_rss:.0f} -> {end_rss:.0f} MiB",
        "yes" if done / elapsed >= 0.95 * rate else "no",
    ]


def cloud_rate(runs: int = 60) -> list[str]:
    """A 2 MB labelled cloud (160,000 points x 13 bytes) built and written to DDS, a reader
    of it matched in this process (loopback)."""
    import numpy as np
    from cyclonedds.core import Policy, Qos
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from drivable.runtime.ros2 import Ros2Link, cloud_message, ros_types, write_cloud

    os.environ.setdefault("CYCLONEDDS_URI", LOOPBACK)
    link = Ros2Link()
    reliable = Policy.Reliability.Reliable(max_blocking_time=10**9)
    topic = Topic(link.participant, "rt/drivable/points", ros_types().PointCloud2)
    reader = DataReader(link.participant, topic, Qos(reliable, Policy.History.KeepLast(10)))
    while not link.points.get_matched_subscriptions():
        time.sleep(0.01)
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(160_000, 3)).astype(np.float32)
    labels = rng.integers(0, 4, 160_000).astype(np.uint8)
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        write_cloud(link.points, cloud_message(pts, labels, "base_link", time.time()))
        times.append(time.perf_counter() - t0)
        reader.take(N=10)
    med = statistics.median(times)
    return [
        "a 2 MB cloud to DDS (PointCloud2, 160,000 points)",
        f"{runs} writes",
        f"{1000 * med:.1f} ms a cloud (median): {1 / med:.0f} Hz",
        "yes" if 1 / med >= 30 else "no",
    ]


def _plan111():
    from drivable.hardware import scan_plan

    return scan_plan("nod", 111)


def _have_cyclonedds() -> bool:
    try:
        import cyclonedds.domain  # noqa: F401
    except ImportError:
        return False
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweeps", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    rows = [latency(args.sweeps), sustained(args.seconds)]
    if _have_cyclonedds():
        rows.append(cloud_rate())
    print(f"Live loop, {today()}, {machine()}")
    print(
        f"command: python benchmarks/runtime.py --sweeps {args.sweeps} --seconds {args.seconds:g}\n"
    )
    print(markdown_table(["measure", "run", "result", "target met"], rows))


if __name__ == "__main__":
    main()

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

from helpers import LOOPBACK, offline_occupancy, robot_beside_a_peer

pytestmark = pytest.mark.slow  # a live robot or a cluster: the quick loop skips it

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


def _environment(salt: int) -> dict:
    """Both sides on loopback, in a domain of this test's own, the ROS side on Fast DDS."""
    return {
        **os.environ,
        "ROS_DOMAIN_ID": str(40 + (os.getpid() + salt) % 150),
        "CYCLONEDDS_URI": LOOPBACK,
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    }


def test_a_stock_ros2_node_on_fast_dds_receives_the_map_and_the_clouds(tmp_path):
    env = _environment(13)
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
    # nav2's unknown, free and lethal, and the graded costs between (issue #45)
    assert {-1, 0, 100} <= set(m["values"]) <= set(range(-1, 101))
    assert abs(m["resolution"] - 0.1) < 1e-6
    points = got["/drivable/points"]
    assert points["fields"] == ["x", "y", "z", "label"] and points["point_step"] == 13
    assert points["width"] > 1000
    for topic in ("/drivable/obstacles", "/drivable/ground"):
        assert got[topic]["fields"] == ["x", "y", "z"] and got[topic]["width"] > 10


PUBLISHER = r'''
"""A stock ROS 2 robot's laser: LaserScan, JointState and Odometry with ROS 2's sensor-data
QoS (best effort), as its drivers publish them; then the map drivable sends back."""
import json, sys, time
import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from builtin_interfaces.msg import Time
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import Imu, JointState, LaserScan
from std_msgs.msg import Header

rclpy.init()
node = Node("stock_laser")
data = np.load(sys.argv[1])
scan_pub = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
joint_pub = node.create_publisher(JointState, "/joint_states", qos_profile_sensor_data)
odom_pub = node.create_publisher(Odometry, "/odom", qos_profile_sensor_data)
imu_pub = node.create_publisher(Imu, "/imu", qos_profile_sensor_data)
got = {}

def on_map(m):
    got["map"] = {"data": list(m.data), "width": m.info.width, "height": m.info.height,
                  "origin": [m.info.origin.position.x, m.info.origin.position.y],
                  "frame": m.header.frame_id}

node.create_subscription(OccupancyGrid, "/map", on_map, QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
deadline = time.time() + 120
while scan_pub.get_subscription_count() == 0 or joint_pub.get_subscription_count() == 0:
    assert time.time() < deadline, "drivable never subscribed"
    rclpy.spin_once(node, timeout_sec=0.05)
# this side has matched drivable's readers; drivable's side learns of these writers a little
# later, and best-effort data sent before then is lost: a robot's laser streams on, this one
# sends its one sweep once both sides know each other
time.sleep(3.0)
ranges, joints, stamps = data["ranges"], data["joints"], data["stamps"]
for k in range(len(ranges)):
    sec = int(stamps[k]); ns = int(round((stamps[k] - sec) * 1e9))
    h = Header(stamp=Time(sec=sec, nanosec=ns), frame_id="laser")
    js = JointState(header=h, name=["roll", "tilt"], position=[float(v) for v in joints[k]])
    joint_pub.publish(js)
    scan_pub.publish(LaserScan(header=h, angle_min=float(data["angle_min"]),
                               angle_increment=float(data["angle_increment"]),
                               scan_time=0.1, range_min=0.02, range_max=5.6,
                               ranges=[float(v) for v in ranges[k]]))
    odom = Odometry(header=h, child_frame_id="base_link")
    odom.pose.pose.orientation.w = 1.0
    odom_pub.publish(odom)
    if "imu" in data:  # an IMU at rest in base_link: it reads the reaction to gravity, up
        imu = Imu(header=Header(stamp=h.stamp, frame_id="base_link"))
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = (
            float(v) for v in data["imu"])
        imu_pub.publish(imu)
    rclpy.spin_once(node, timeout_sec=0.003)
while "map" not in got:
    assert time.time() < deadline, "no map from drivable"
    rclpy.spin_once(node, timeout_sec=0.1)
open(sys.argv[2], "w").write(json.dumps(got["map"]))
'''


def _publish_and_map(tmp_path, sweep, *, salt: int, args=(), transport="--dds", **extra):
    """A stock node publishes ``sweep`` (PUBLISHER, with ``extra`` arrays: ``imu``) while
    ``drivable run --ros2-in TRANSPORT ARGS --sweeps 1`` maps it (``--dds``: Cyclone;
    ``--ros2``: drivable's own rclpy node); the node's ``got.json`` holds what it received.
    Returns the scans' stamps."""
    import numpy as np

    stamps = 100.0 + np.arange(sweep.shape[0]) * 0.1
    np.savez(tmp_path / "sweep.npz", ranges=sweep.ranges.astype(np.float32),
             joints=sweep.joints, stamps=stamps, angle_min=np.float32(sweep.angle_min),
             angle_increment=np.float32(sweep.angle_increment), **extra)  # fmt: skip
    (tmp_path / "publisher.py").write_text(PUBLISHER)
    env = _environment(salt)
    robot = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", "--ros2-in", transport, *args, "--sweeps",
         "1", "--out", str(tmp_path / "run")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        peer = subprocess.run(
            [sys.executable, str(tmp_path / "publisher.py"), str(tmp_path / "sweep.npz"),
             str(tmp_path / "got.json")],
            env=env, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        if peer.returncode != 0:
            robot.send_signal(signal.SIGINT)
        _, err = robot.communicate(timeout=120)
        assert peer.returncode == 0, peer.stderr[-2000:] + err[-3000:]
        assert robot.returncode == 0, err[-2000:]
    finally:
        robot.kill()
    return stamps


@pytest.mark.parametrize("transport", ["--dds", "--ros2"])
def test_drivable_maps_a_stock_ros2_laser_with_sensor_data_qos(tmp_path, transport):
    """The other way: a stock node publishes a sweep as its drivers do (best effort);
    ``drivable run --ros2-in`` maps it, over Cyclone (``--dds``) and as an rclpy node of its
    own (``--ros2``), and the node receives the map that the offline pipeline makes of the
    same data, cell for cell."""
    import numpy as np

    from drivable.sim.scanner import simulate_sweep
    from drivable.sim.scenes import build_scene

    sweep, _ = simulate_sweep(build_scene("stepfield", 0), plan="nod", seed=0)
    stamps = _publish_and_map(
        tmp_path, sweep, salt=29 if transport == "--dds" else 33, transport=transport
    )
    got = json.loads((tmp_path / "got.json").read_text())
    assert got["frame"] == "odom"
    expect, world = offline_occupancy(sweep, stamps)
    assert (got["height"], got["width"]) == world.shape
    received = np.array(got["data"], np.int8).reshape(world.shape)
    assert np.array_equal(received, expect)  # cell for cell
    assert (received == 100).sum() > 50


def test_drivable_judges_slopes_against_a_stock_ros2_imu(tmp_path):
    """A robot standing pitched 8 deg and rolled 3 deg on a flat floor, its IMU on /imu
    (sensor_msgs/Imu, sensor-data QoS) beside the laser: ``--attitude imu`` records the
    gravity it gives in the sweep, and the map is the offline pipeline's of the sweep with
    that gravity, cell for cell."""
    from dataclasses import replace

    import numpy as np

    from drivable.sim.scanner import simulate_sweep
    from drivable.sim.scenes import build_scene
    from drivable.sweep import read_sweep

    scene = replace(build_scene("floor", 0), robot_tilt=(3.0, 8.0))
    sweep, _ = simulate_sweep(scene, plan="nod", seed=0)
    stamps = _publish_and_map(
        tmp_path, sweep, salt=31, args=("--attitude", "imu"), imu=-9.81 * sweep.gravity
    )
    recorded = read_sweep(tmp_path / "run" / "sweep_000.npz").gravity
    assert recorded is not None
    angle = np.degrees(np.arccos(np.clip(recorded @ sweep.gravity, -1, 1)))
    assert angle < 0.05, angle
    got = json.loads((tmp_path / "got.json").read_text())
    expect, world = offline_occupancy(sweep, stamps, gravity=recorded)
    received = np.array(got["data"], np.int8).reshape(world.shape)
    assert np.array_equal(received, expect)
    # judged against gravity, the tilted floor is drivable (0), hardly ever an obstacle
    assert (received == 0).sum() > 20 * max((received == 100).sum(), 1)


LIDAR = r'''
"""A stock ROS 2 LiDAR driver: an organised PointCloud2 (x y z float32, intensity, ring,
NaN where no return came) with ROS 2's sensor-data QoS, and odometry; then what drivable
sends back: the labelled cloud and the map."""
import json, sys, time
import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from builtin_interfaces.msg import Time
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

rclpy.init()
node = Node("stock_lidar")
data = np.load(sys.argv[1])
rings, cols = data["xyz"].shape[:2]
rec = np.zeros((rings, cols), [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("pad", "V4"),
                               ("intensity", "<f4"), ("ring", "<u2"), ("pad2", "V10")])
rec["x"], rec["y"], rec["z"] = np.moveaxis(data["xyz"], 2, 0)
rec["intensity"] = 7.0
rec["ring"] = np.arange(rings)[:, None]
fields = [PointField(name="x", offset=0, datatype=7, count=1),
          PointField(name="y", offset=4, datatype=7, count=1),
          PointField(name="z", offset=8, datatype=7, count=1),
          PointField(name="intensity", offset=16, datatype=7, count=1),
          PointField(name="ring", offset=20, datatype=4, count=1)]
cloud_pub = node.create_publisher(PointCloud2, "/points", qos_profile_sensor_data)
odom_pub = node.create_publisher(Odometry, "/odom", qos_profile_sensor_data)
got = {}

def on_points(m):
    raw = np.frombuffer(bytes(m.data), np.uint8).reshape(-1, m.point_step)
    got["points"] = {"frame": m.header.frame_id, "fields": [f.name for f in m.fields],
                     "stamp": m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                     "labels": raw[:, 12].tolist(),
                     "xyz": np.frombuffer(raw[:, :12].tobytes(), "<f4").reshape(-1, 3).tolist()}

def on_map(m):
    got["map"] = {"width": m.info.width, "height": m.info.height, "frame": m.header.frame_id,
                  "values": sorted(set(m.data))}

node.create_subscription(PointCloud2, "/drivable/points", on_points, 10)
node.create_subscription(OccupancyGrid, "/map", on_map, QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
deadline = time.time() + 120
while cloud_pub.get_subscription_count() == 0:
    assert time.time() < deadline, "drivable never subscribed"
    rclpy.spin_once(node, timeout_sec=0.05)
time.sleep(3.0)  # drivable's side learns of this writer a little after this side matched
k = 0
while ("points" not in got or "map" not in got) and time.time() < deadline:
    h = Header(stamp=Time(sec=200 + k, nanosec=500_000_000), frame_id="lidar")
    cloud_pub.publish(PointCloud2(header=h, height=rings, width=cols, fields=fields,
                                  is_bigendian=False, point_step=32, row_step=32 * cols,
                                  data=rec.tobytes(), is_dense=False))
    odom = Odometry(header=h, child_frame_id="base_link")
    odom.pose.pose.orientation.w = 1.0
    odom_pub.publish(odom)
    k += 1
    end = time.time() + 0.1  # 10 Hz, as a LiDAR turns
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
open(sys.argv[2], "w").write(json.dumps(got))
'''


@pytest.mark.parametrize("transport", ["--dds", "--ros2"])
def test_drivable_classifies_a_stock_lidar_stream_live(tmp_path, transport):
    """``drivable run --ros2-in --cloud-topic /points`` (over Cyclone, ``--dds``, and as an
    rclpy node, ``--ros2``) on a stock LiDAR node's organised cloud (intensity and ring
    beside x y z, NaN where no return came): the node receives every finite point with the
    label the offline pipeline gives the same cloud, in the cloud's own frame and stamp, and
    a map."""
    import numpy as np

    from drivable.pipeline import classify
    from drivable.sim.lidar import simulate_lidar, street

    rng = np.random.default_rng(3)
    pts, ring, _ = simulate_lidar(street(rng, 1.73), 1.73, rings=16, azimuths=512, seed=3)
    xyz = np.full((16, 512, 3), np.nan, np.float32)  # organised: a NaN where nothing came
    az = np.round((np.pi - np.arctan2(pts[:, 1], pts[:, 0])) / (2 * np.pi) * 512).astype(int)
    xyz[ring, az % 512] = pts
    np.savez(tmp_path / "cloud.npz", xyz=xyz)
    (tmp_path / "lidar.py").write_text(LIDAR)
    env = _environment(47 if transport == "--dds" else 53)
    peer, code, err = robot_beside_a_peer(
        ["--ros2-in", "--cloud-topic", "/points", transport, "--out", tmp_path / "run"],
        [tmp_path / "lidar.py", tmp_path / "cloud.npz", tmp_path / "got.json"],
        env,
    )
    assert peer.returncode == 0, peer.stderr[-2000:] + err[-3000:]
    assert code == 0, err[-2000:]
    got = json.loads((tmp_path / "got.json").read_text())
    assert set(got) == {"points", "map"}, err[-2000:]
    sent = xyz.reshape(-1, 3)
    finite = sent[np.isfinite(sent).all(axis=1)]
    expect = classify(finite.astype(np.float64)).point_labels
    points = got["points"]
    assert points["frame"] == "lidar" and points["fields"] == ["x", "y", "z", "label"]
    assert points["stamp"] % 1 == 0.5  # the cloud's own stamp, not the time it was sent back
    assert np.array_equal(np.array(points["xyz"], np.float32), finite)
    assert np.array_equal(np.array(points["labels"], np.uint8), expect)  # point for point
    assert set(np.unique(expect)) >= {1, 2}
    assert got["map"]["frame"] == "odom" and {0, 100} <= set(got["map"]["values"])


GRAPH = r'''
"""A stock ROS 2 user's look at drivable: the graph (ros2 node list, ros2 topic info -v),
its parameters (ros2 param get / describe / set), and its clouds at ROS defaults."""
import json, sys, time
import rclpy
from rclpy.node import Node
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from sensor_msgs.msg import PointCloud2

rclpy.init()
node = Node("stock_user")
got = {"clouds": 0}
def on_cloud(m):
    got["clouds"] += 1
node.create_subscription(PointCloud2, "/robot1/drivable/points", on_cloud, 10)  # defaults
# the map as nav2 takes it (its own OccupancyGrid type registered here too: a graph of
# endpoints whose type this node has never seen waits on Fast DDS' type lookup)
from nav_msgs.msg import OccupancyGrid
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
node.create_subscription(OccupancyGrid, "/robot1/grid", lambda m: None, latched)
node.create_subscription(OccupancyGrid, "/robot1/drivable/local_grid", lambda m: None, 1)
deadline = time.time() + 120
while ("drv", "/robot1") not in node.get_node_names_and_namespaces():
    assert time.time() < deadline, node.get_node_names_and_namespaces()
    rclpy.spin_once(node, timeout_sec=0.1)
while got["clouds"] == 0:  # the first sweep classified
    assert time.time() < deadline, "no labelled cloud"
    rclpy.spin_once(node, timeout_sec=0.1)
got["nodes"] = [list(x) for x in node.get_node_names_and_namespaces()]
def qos(topic):
    return [{"node": f"{p.node_namespace}/{p.node_name}", "type": p.topic_type,
             "reliability": p.qos_profile.reliability.name,
             "durability": p.qos_profile.durability.name, "depth": p.qos_profile.depth}
            for p in node.get_publishers_info_by_topic(topic)]
# the graph's endpoints arrive one by one (discovery): wait for the node's to be known
wanted = ("/robot1/grid", "/robot1/drivable/points", "/robot1/drivable/local_grid")
while not all(node.get_publishers_info_by_topic(t) for t in wanted):
    assert time.time() < deadline, [t for t in wanted if not node.get_publishers_info_by_topic(t)]
    rclpy.spin_once(node, timeout_sec=0.1)
got["publishers"] = {t: qos(t) for t in (*wanted, "/map")}

def call(kind, service, request):
    client = node.create_client(kind, service)
    assert client.wait_for_service(timeout_sec=30), service
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=30)
    return future.result()

names = ["classify.robot.max_step", "classify.grid.min_points"]
values = call(GetParameters, "/robot1/drv/get_parameters", GetParameters.Request(names=names))
got["values"] = [values.values[0].double_value, values.values[1].integer_value]
described = call(DescribeParameters, "/robot1/drv/describe_parameters",
                 DescribeParameters.Request(names=names[:1])).descriptors[0]
got["described"] = [described.description,
                    [[r.from_value, r.to_value] for r in described.floating_point_range]]
def put(name, value):
    p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                  double_value=value))
    r = call(SetParameters, "/robot1/drv/set_parameters", SetParameters.Request(parameters=[p]))
    return [r.results[0].successful, r.results[0].reason]
got["refused"] = put("classify.robot.max_step", 0.0)  # in the range's bounds, not the model's
got["accepted"] = put("classify.robot.max_step", 0.1)
after = got["clouds"]
while got["clouds"] < after + 2:  # sweeps classified with the new value
    assert time.time() < deadline, "no sweep after the change"
    rclpy.spin_once(node, timeout_sec=0.1)
open(sys.argv[1], "w").write(json.dumps(got))
'''


def test_drivable_is_a_ros2_node_with_parameters_a_stock_user_can_set(tmp_path):
    """``drivable run --ros2 --ros-args -r __node:=drv -r __ns:=/robot1 -r map:=grid -p ...
    --params-file ...``: a stock node finds it in the graph under that name and namespace,
    its topics namespaced and remapped with REP 2003's QoS read back (the map reliable and
    transient local, the clouds reliable), gets its clouds at ROS defaults, reads the
    parameters that ``-p`` and the file set, and sets one while it runs: a value the model
    refuses is refused with its reason, the accepted one is in the sweeps after it
    (summary.json's settings)."""
    (tmp_path / "graph.py").write_text(GRAPH)
    (tmp_path / "params.yaml").write_text(
        "/robot1/drv:\n  ros__parameters:\n    classify:\n      grid:\n        min_points: 4\n"
    )
    env = _environment(59)
    peer, code, err = robot_beside_a_peer(
        ["--simulate", "stepfield", "--ros2", "--laser-turn", "0.03", "--scans", "60",
         "--out", tmp_path / "run", "--ros-args", "-r", "__node:=drv",
         "-r", "__ns:=/robot1", "-r", "map:=grid", "-p", "classify.robot.max_step:=0.08",
         "--params-file", tmp_path / "params.yaml"],
        [tmp_path / "graph.py", tmp_path / "got.json"],
        env,
    )  # fmt: skip
    assert peer.returncode == 0, peer.stderr[-2000:] + err[-3000:]
    assert code == 0, err[-2000:]
    assert "ROS 2 node /robot1/drv on rmw_fastrtps_cpp" in err
    got = json.loads((tmp_path / "got.json").read_text())
    assert ["drv", "/robot1"] in got["nodes"]
    pubs = got["publishers"]
    assert pubs["/map"] == []  # remapped: the namespace's grid
    (grid,) = pubs["/robot1/grid"]
    assert (grid["node"], grid["type"]) == ("/robot1/drv", "nav_msgs/msg/OccupancyGrid")
    # (the depth is not in discovery: the graph reads 0 for every endpoint)
    assert (grid["reliability"], grid["durability"]) == ("RELIABLE", "TRANSIENT_LOCAL")
    (points,) = pubs["/robot1/drivable/points"]
    assert (points["reliability"], points["durability"]) == ("RELIABLE", "VOLATILE")
    assert pubs["/robot1/drivable/local_grid"][0]["durability"] == "VOLATILE"
    assert got["clouds"] >= 1
    assert got["values"] == [0.08, 4]  # -p and --params-file
    text, ranges = got["described"]
    assert "highest step the robot climbs, m" in text and ranges == [[0.0, 10.0]]
    assert got["refused"][0] is False and "greater than 0" in got["refused"][1]
    assert got["accepted"] == [True, ""]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["sweeps"] >= 3
    assert summary["config"]["robot"]["max_step"] == 0.1  # the last sweep's settings
    assert summary["config"]["grid"]["min_points"] == 4


def test_bad_ros_args_are_one_line(tmp_path):
    """A ROS argument rcl cannot read, ``--ros-args`` without ``--ros2``, and a parameter
    the model refuses at start: one line each, exit code 2, nothing written."""
    from helpers import one_error_line, run_cli

    base = ["run", "--simulate", "floor", "--sweeps", "1", "--out", tmp_path / "run"]
    code, _, err = run_cli(*base, "--ros2", "--ros-args", "-r", "no-colon-equals")
    assert code == 2 and "ROS 2 did not start" in one_error_line(err)
    code, _, err = run_cli(*base, "--ros-args", "-r", "__node:=x")
    assert code == 2 and "give --ros2" in one_error_line(err)
    code, _, err = run_cli(*base, "--ros2", "--ros-args", "-p", "classify.robot.max_step:=0.0")
    assert code == 2 and "greater than 0" in one_error_line(err)
    assert not (tmp_path / "run").exists()


def test_a_params_file_made_by_drivable_sets_the_node(tmp_path, monkeypatch):
    """``drivable ros2-params --profile lidar`` writes a params file that rcl reads: given
    to a node that starts from the tilting laser's settings (``--params-file``), every
    classifier setting comes out as the lidar profile's, types and all (a double stays a
    double: ``0.4``, ``60.0``)."""
    from helpers import run_cli

    from drivable.config import make_config
    from drivable.runtime.ros2_node import RclpyLink

    params = tmp_path / "params.yaml"
    code, _, err = run_cli("ros2-params", "--profile", "lidar", "--out", params)
    assert code == 0, err
    for key, value in _environment(61).items():
        monkeypatch.setenv(key, value)

    class Target:
        config = None

    target = Target()
    link = RclpyLink(ros_args=("--ros-args", "--params-file", str(params)))
    try:
        link.bind_config(target, make_config("tilting-laser"))
    finally:
        link.close()
    lidar = make_config("lidar").model_dump()
    got = target.config.model_dump()
    # a params file cannot say "none": the lidar profile's robot.height (none) is left out
    # of it, and the node keeps the tilting laser's 0.5 m (the tutorial says so)
    assert lidar["robot"]["height"] is None and got["robot"].pop("height") == 0.5
    lidar["robot"].pop("height")
    for section, values in lidar.items():
        if isinstance(values, dict):
            assert got[section] == values, section
    assert got["grid"]["cell_size"] == 0.4 and got["robot"]["max_step"] == 0.25


def test_the_robot_files_keys_are_parameters_set_at_start_and_fixed_while_it_runs(tmp_path):
    """Every robot-file key is a parameter of its file name (issue #44): ``-p
    scan.scans:=30`` and ``-p robot.sensor_height:=0.5`` at start are what the run takes
    (its sweeps have 30 scans, their mount says 0.5 m), a misspelt one is said in a line;
    a value the model refuses, and a
    key that says what the run is (``output.dir``), are one line with exit code 2 and
    nothing written."""
    from helpers import one_error_line, run_cli

    from drivable.sweep import read_sweep

    env = _environment(67)
    run = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-m", "drivable", "run", "--simulate", "floor", "--ros2",
         "--laser-turn", "0.03", "--sweeps", "1", "--out", str(run), "--ros-args",
         "-p", "scan.scans:=30", "-p", "robot.sensor_height:=0.5", "-p", "scan.scan:=31"],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "not drivable's parameters, ignored: scan.scan\n" in done.stderr  # misspelt: said
    sweep = read_sweep(run / "sweep_000.npz")
    assert sweep.ranges.shape[0] == 30
    assert abs(sweep.mount.sensor_height - 0.5) < 1e-9
    base = ["run", "--simulate", "floor", "--sweeps", "1", "--out", tmp_path / "bad", "--ros2"]
    code, _, err = run_cli(*base, "--ros-args", "-p", "scan.plan:=spiral")
    assert code == 2 and "[scan] invalid setting plan" in one_error_line(err)
    code, _, err = run_cli(*base, "--ros-args", "-p", "output.dir:=elsewhere")
    assert code == 2 and "output.dir: says what the run is" in one_error_line(err)
    assert not (tmp_path / "bad").exists()


def test_a_robot_files_key_is_read_only_while_the_node_runs(monkeypatch):
    """The node declares each robot-file key read-only at the run's value (``-p`` applied
    before the robot is built): ``set_parameters`` of one is refused with rclpy's reason,
    a classifier setting beside it is accepted; a key with no value is declared with its
    type alone. The map's update (``map.decay_s``) is set while it runs: the local grid's
    fading takes the new value, one out of its range is refused."""
    from pathlib import Path

    from rclpy.parameter import Parameter

    from drivable.config import make_config
    from drivable.runtime.robot_params import robot_parameter_table, start_parameters
    from drivable.runtime.ros2_node import RclpyLink
    from drivable.runtime.spec import RobotSpec

    for key, value in _environment(71).items():
        monkeypatch.setenv(key, value)
    args = ("--ros-args", "-p", "scan.plan:=roll")
    spec = start_parameters(RobotSpec(out=Path("run"), simulate="floor", ros2_node=True,
                                      ros_args=args))  # fmt: skip
    assert spec.plan == "roll"
    names = [row[0] for row in robot_parameter_table(spec)]
    assert {"laser.port", "scan.nod", "map.resolution", "ros2.cloud", "output.sweeps"} <= set(names)

    class Target:
        config = None

    link = RclpyLink(ros_args=args)
    try:
        link.bind_config(Target(), make_config("tilting-laser"))
        faded = []
        link.bind_robot(spec, live={"map.decay_s": faded.append})
        node = link.node
        results = node.set_parameters([
            Parameter("scan.plan", Parameter.Type.STRING, "nod"),
            Parameter("classify.robot.max_step", Parameter.Type.DOUBLE, 0.1),
        ])  # fmt: skip
        assert not results[0].successful and "read-only" in results[0].reason
        assert results[1].successful
        assert node.get_parameter("scan.plan").value == "roll"
        assert node.get_parameter("classify.method").value == "fused"
        assert node.get_parameter_or("laser.port").value is None  # none: its type alone
        assert node.get_parameter_or("classify.robot.sensor_height").value is None
        (ok,) = node.set_parameters([Parameter("map.decay_s", Parameter.Type.DOUBLE, 5.0)])
        assert ok.successful and faded == [5.0]
        (no,) = node.set_parameters([Parameter("map.decay_s", Parameter.Type.DOUBLE, -1.0)])
        assert not no.successful and faded == [5.0]
    finally:
        link.close()

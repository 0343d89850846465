"""ROS 2 over DDS, loopback only: the bytes of every message type against rosbags' CDR, and a
peer process with its own type definitions (written here from the ROS 2 .msg files) that
publishes a simulated sweep as LaserScan + JointState and receives drivable's map.

Cyclone DDS is held to the ``lo`` interface, multicast off, the one peer 127.0.0.1, in a
domain of this test's own: no test traffic leaves the machine."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="ROS 2 over DDS: pip install 'drivable[ros2]'")
rosbags = pytest.importorskip("rosbags", reason="rosbags: pip install 'drivable[bag]'")

from helpers import LOOPBACK, needs, offline_occupancy, robot_beside_a_peer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from drivable.labels import Label  # noqa: E402
from drivable.runtime import ros2  # noqa: E402

TS = get_typestore(Stores.ROS2_HUMBLE)


def _ros(name):
    return TS.types[name]


def _header(stamp, frame):
    sec = int(np.floor(stamp))
    return _ros("std_msgs/msg/Header")(
        _ros("builtin_interfaces/msg/Time")(sec, int(round((stamp - sec) * 1e9))), frame
    )


def test_cloud_bytes_equal_rosbags_cdr():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(1000, 3)).astype(np.float32)
    labels = rng.integers(0, 4, 1000).astype(np.uint8)
    ours = ros2.cloud_message(pts, labels, "base_link", 12.25).serialize()  # what write_cloud sends
    F = _ros("sensor_msgs/msg/PointField")
    rec = np.empty(1000, np.dtype([("xyz", "<f4", 3), ("label", "u1")]))
    rec["xyz"], rec["label"] = pts, labels
    theirs = _ros("sensor_msgs/msg/PointCloud2")(
        _header(12.25, "base_link"), 1, 1000,
        [F("x", 0, 7, 1), F("y", 4, 7, 1), F("z", 8, 7, 1), F("label", 12, 2, 1)],
        False, 13, 13000, np.frombuffer(rec.tobytes(), np.uint8), True,
    )  # fmt: skip
    assert ours == bytes(TS.serialize_cdr(theirs, "sensor_msgs/msg/PointCloud2"))
    # and rosbags reads our bytes back to the same points and labels
    back = TS.deserialize_cdr(ours, "sensor_msgs/msg/PointCloud2")
    arr = np.frombuffer(back.data.tobytes(), rec.dtype)
    assert np.array_equal(arr["xyz"], pts) and np.array_equal(arr["label"], labels)


def test_map_and_tf_bytes_equal_rosbags_cdr():
    labels = np.array([[Label.DRIVABLE, Label.OBSTACLE], [Label.UNKNOWN, Label.OUT_OF_RANGE]])
    ours = ros2.grid_message(labels, (-1.5, 2.0), 0.1, "odom", 3.5).serialize()
    P = _ros("geometry_msgs/msg/Pose")
    pose = P(_ros("geometry_msgs/msg/Point")(-1.5, 2.0, 0.0),
             _ros("geometry_msgs/msg/Quaternion")(0.0, 0.0, 0.0, 1.0))  # fmt: skip
    info = _ros("nav_msgs/msg/MapMetaData")(_header(3.5, "").stamp, np.float32(0.1), 2, 2, pose)
    grid = _ros("nav_msgs/msg/OccupancyGrid")(
        _header(3.5, "odom"), info, np.array([0, 100, -1, -1], np.int8)
    )
    assert ours == bytes(TS.serialize_cdr(grid, "nav_msgs/msg/OccupancyGrid"))
    ours = ros2.tf_message((1.0, -2.0, 0.5), 3.5).serialize()
    back = TS.deserialize_cdr(ours, "tf2_msgs/msg/TFMessage")
    tr = back.transforms[0]
    assert tr.header.frame_id == "odom" and tr.child_frame_id == "base_link"
    assert tr.transform.rotation.z == pytest.approx(np.sin(0.25))
    assert tr.transform.translation.x == 1.0


def test_scan_joint_state_and_tf_bytes_equal_rosbags_cdr():
    T = ros2.ros_types()
    h = T.Header(ros2.ros_time(7.125), "laser")
    ranges = [0.5, 1.25, 5.5]
    ours = T.LaserScan(h, -2.0, 2.0, 0.25, 0.0, 0.1, 0.02, 5.6, ranges, []).serialize()
    f32 = np.float32
    theirs = _ros("sensor_msgs/msg/LaserScan")(
        _header(7.125, "laser"), f32(-2.0), f32(2.0), f32(0.25), f32(0.0), f32(0.1),
        f32(0.02), f32(5.6), np.array(ranges, np.float32), np.array([], np.float32),
    )  # fmt: skip
    assert ours == bytes(TS.serialize_cdr(theirs, "sensor_msgs/msg/LaserScan"))
    ours = T.JointState(h, ["roll", "tilt"], [0.1, -0.2], [], []).serialize()
    theirs = _ros("sensor_msgs/msg/JointState")(
        _header(7.125, "laser"), ["roll", "tilt"], np.array([0.1, -0.2]),
        np.array([], float), np.array([], float),
    )  # fmt: skip
    assert ours == bytes(TS.serialize_cdr(theirs, "sensor_msgs/msg/JointState"))
    ours = ros2.tf_message((1.0, -2.0, 0.5), 3.5).serialize()
    V, Q = _ros("geometry_msgs/msg/Vector3"), _ros("geometry_msgs/msg/Quaternion")
    TSd, Tr = _ros("geometry_msgs/msg/TransformStamped"), _ros("geometry_msgs/msg/Transform")
    theirs = _ros("tf2_msgs/msg/TFMessage")(
        [TSd(_header(3.5, "odom"), "base_link",
             Tr(V(1.0, -2.0, 0.0), Q(0.0, 0.0, np.sin(0.25), np.cos(0.25))))]
    )  # fmt: skip
    assert ours == bytes(TS.serialize_cdr(theirs, "tf2_msgs/msg/TFMessage"))
    ours = ros2.static_tf_message(0.45, 3.5).serialize()
    theirs = _ros("tf2_msgs/msg/TFMessage")(
        [TSd(_header(3.5, "base_link"), "drivable_laser",
             Tr(V(0.0, 0.0, 0.45), Q(0.0, 0.0, 0.0, 1.0)))]
    )  # fmt: skip
    assert ours == bytes(TS.serialize_cdr(theirs, "tf2_msgs/msg/TFMessage"))


PEER = textwrap.dedent(
    '''
    """A ROS 2 robot's laser, as a second process: its own types, from the .msg files."""
    import json, sys, time
    from dataclasses import dataclass
    import numpy as np
    import cyclonedds.idl.types as t
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.annotations import final
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    @dataclass
    @final
    class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
        sec: t.int32
        nanosec: t.uint32

    @dataclass
    @final
    class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
        stamp: Time
        frame_id: str

    @dataclass
    @final
    class LaserScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
        header: Header
        angle_min: t.float32
        angle_max: t.float32
        angle_increment: t.float32
        time_increment: t.float32
        scan_time: t.float32
        range_min: t.float32
        range_max: t.float32
        ranges: t.sequence[t.float32]
        intensities: t.sequence[t.float32]

    @dataclass
    @final
    class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
        header: Header
        name: t.sequence[str]
        position: t.sequence[t.float64]
        velocity: t.sequence[t.float64]
        effort: t.sequence[t.float64]

    @dataclass
    @final
    class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
        x: t.float64
        y: t.float64
        z: t.float64

    @dataclass
    @final
    class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
        x: t.float64
        y: t.float64
        z: t.float64
        w: t.float64

    @dataclass
    @final
    class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
        position: Point
        orientation: Quaternion

    @dataclass
    @final
    class MapMetaData(IdlStruct, typename="nav_msgs::msg::dds_::MapMetaData_"):
        map_load_time: Time
        resolution: t.float32
        width: t.uint32
        height: t.uint32
        origin: Pose

    @dataclass
    @final
    class OccupancyGrid(IdlStruct, typename="nav_msgs::msg::dds_::OccupancyGrid_"):
        header: Header
        info: MapMetaData
        data: t.sequence[t.int8]

    @dataclass
    @final
    class PointField(IdlStruct, typename="sensor_msgs::msg::dds_::PointField_"):
        name: str
        offset: t.uint32
        datatype: t.uint8
        count: t.uint32

    @dataclass
    @final
    class PointCloud2(IdlStruct, typename="sensor_msgs::msg::dds_::PointCloud2_"):
        header: Header
        height: t.uint32
        width: t.uint32
        fields: t.sequence[PointField]
        is_bigendian: bool
        point_step: t.uint32
        row_step: t.uint32
        data: t.sequence[t.uint8]
        is_dense: bool

    data = np.load(sys.argv[1])
    dp = DomainParticipant(int(sys.argv[3]))
    rel = Policy.Reliability.Reliable(max_blocking_time=1_000_000_000)
    qos = Qos(rel, Policy.Durability.Volatile, Policy.History.KeepLast(1000))
    scan_w = DataWriter(dp, Topic(dp, "rt/scan", LaserScan), qos)
    joint_w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), qos)
    map_r = DataReader(dp, Topic(dp, "rt/map", OccupancyGrid),
                       Qos(rel, Policy.Durability.TransientLocal, Policy.History.KeepLast(1)))
    cloud_r = DataReader(dp, Topic(dp, "rt/drivable/points", PointCloud2),
                         Qos(rel, Policy.Durability.Volatile, Policy.History.KeepLast(10)))
    deadline = time.monotonic() + 60
    while not (scan_w.get_matched_subscriptions() and joint_w.get_matched_subscriptions()):
        assert time.monotonic() < deadline, "drivable never subscribed"
        time.sleep(0.05)
    ranges, joints, stamps = data["ranges"], data["joints"], data["stamps"]
    for k in range(len(ranges)):
        sec = int(stamps[k]); ns = int(round((stamps[k] - sec) * 1e9))
        h = Header(Time(sec, ns), "laser")
        joint_w.write(JointState(h, ["roll", "tilt"], [float(v) for v in joints[k]], [], []))
        scan_w.write(LaserScan(h, float(data["angle_min"]), 0.0, float(data["angle_increment"]),
                               0.0, 0.1, 0.02, 5.6, [float(v) for v in ranges[k]], []))
        time.sleep(0.002)
    got_map = got_cloud = None
    while got_map is None or got_cloud is None:
        assert time.monotonic() < deadline, "no map from drivable"
        for m in map_r.take():
            got_map = m
        for c in cloud_r.take():
            got_cloud = c
        time.sleep(0.05)
    with open(sys.argv[2], "w") as f:
        json.dump({
            "data": list(got_map.data), "width": got_map.info.width,
            "height": got_map.info.height, "resolution": got_map.info.resolution,
            "origin": [got_map.info.origin.position.x, got_map.info.origin.position.y],
            "frame": got_map.header.frame_id,
            "cloud_fields": [f.name for f in got_cloud.fields],
            "cloud_points": got_cloud.width, "cloud_step": got_cloud.point_step,
        }, f)
    '''
)


@pytest.mark.slow
def test_a_ros2_peer_sends_a_sweep_and_receives_the_map_the_offline_pipeline_makes(tmp_path):
    from drivable.sim.scanner import simulate_sweep
    from drivable.sim.scenes import build_scene

    sweep, _ = simulate_sweep(build_scene("stepfield", 0), plan="nod", seed=0)
    stamps = 100.0 + np.arange(sweep.shape[0]) * 0.1
    np.savez(
        tmp_path / "sweep.npz",
        ranges=sweep.ranges.astype(np.float32),
        joints=sweep.joints,
        stamps=stamps,
        angle_min=np.float32(sweep.angle_min),
        angle_increment=np.float32(sweep.angle_increment),
    )
    (tmp_path / "peer.py").write_text(PEER)
    domain = str(40 + os.getpid() % 150)
    env = {**os.environ, "CYCLONEDDS_URI": LOOPBACK, "ROS_DOMAIN_ID": domain}
    robot = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", "--ros2-in", "--dds", "--sweeps", "1",
         "--out", str(tmp_path / "run")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        peer = subprocess.run(
            [sys.executable, str(tmp_path / "peer.py"), str(tmp_path / "sweep.npz"),
             str(tmp_path / "got.json"), domain],
            env=env, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert peer.returncode == 0, peer.stderr
        out, err = robot.communicate(timeout=60)
        assert robot.returncode == 0, err
    finally:
        robot.kill()
    got = json.loads((tmp_path / "got.json").read_text())
    assert got["cloud_fields"] == ["x", "y", "z", "label"] and got["cloud_step"] == 13
    assert got["frame"] == "odom"

    # the offline result of the same data as it travelled (float32 angles and ranges)
    expect, world = offline_occupancy(sweep, stamps)
    assert (got["height"], got["width"]) == world.shape
    assert got["origin"] == pytest.approx(list(world.origin))
    received = np.array(got["data"], np.int8).reshape(world.shape)
    assert np.array_equal(received, expect)  # cell for cell
    assert (received == 100).sum() > 50


class _Reader:
    def __init__(self, items):
        self.items = list(items)

    def take(self, N=1):
        out, self.items = self.items[:N], self.items[N:]
        return out


def test_sweep_source_pairs_scans_with_joints_splits_at_the_turn_and_takes_the_odometry():
    """A robot's own topics, hand-made: 10 scans while the tilt rises, 5 while it falls;
    each scan takes the joint state at or before its stamp, the sweep ends where the tilt
    turns back, and it carries the pose of the newest odometry."""
    import math

    from drivable.geometry import roll_tilt_mount
    from drivable.runtime.ros2_modules import Ros2SweepSource

    T = ros2.ros_types()
    tilt = list(np.radians(np.linspace(0, 27, 10))) + list(np.radians(np.linspace(24, 12, 5)))
    joints, scans = [], []
    for k, a in enumerate(tilt):
        stamp = 10.0 + 0.1 * k
        joints.append(T.JointState(T.Header(ros2.ros_time(stamp - 0.01), ""), ["tilt", "roll"],
                                   [a, 0.0], [], []))  # fmt: skip
        scans.append(T.LaserScan(T.Header(ros2.ros_time(stamp), "laser"), -1.0, 1.0, 0.5, 0.0,
                                 0.1, 0.02, 5.6, [1.0 + k, 2.0, 3.0, 4.0, 5.0], []))  # fmt: skip
    q = T.Quaternion(0.0, 0.0, math.sin(0.25), math.cos(0.25))
    pose = T.PoseWithCovariance(T.Pose(T.Point(3.0, -1.0, 0.0), q), [0.0] * 36)
    still = T.TwistWithCovariance(T.Twist(T.Vector3(0, 0, 0), T.Vector3(0, 0, 0)), [0.0] * 36)
    odom = T.Odometry(T.Header(ros2.ros_time(10.0), "odom"), "base_link", pose, still)
    link = type("Link", (), {})()
    link.scan, link.joint_states, link.odom = _Reader(scans), _Reader(joints), _Reader([odom])
    link.imu = None
    source = Ros2SweepSource(link, roll_tilt_mount(), gap_s=0.0)
    sent = []
    source.publish = sent.append
    source.tick()
    assert len(sent) == 2  # the rising half, then (no more scans) the falling one
    up, down = sent[0].sweep, sent[1].sweep
    assert up.shape == (10, 5) and down.shape == (5, 5)
    np.testing.assert_allclose(up.joints[:, 1], tilt[:10])  # by name: roll first, then tilt
    np.testing.assert_allclose(up.joints[:, 0], 0.0)
    np.testing.assert_allclose(up.ranges[:, 0], np.arange(1, 11))
    assert sent[0].pose == pytest.approx((3.0, -1.0, 0.5))
    assert up.angle_min == pytest.approx(-1.0) and up.angle_increment == pytest.approx(0.5)


def test_a_scan_waits_for_its_joint_state_when_the_topics_arrive_out_of_order():
    """The joint state of a scan comes late (a lost packet sent again): the scan is paired
    with it once it comes, not with the one before; a turn then ends the sweep."""
    from drivable.geometry import roll_tilt_mount
    from drivable.runtime.ros2_modules import Ros2SweepSource

    T = ros2.ros_types()
    tilt = np.radians([0.0, 5.0, 10.0, 7.0])  # rising, then falling: a turn at the last

    def joint(k):
        return T.JointState(T.Header(ros2.ros_time(10.0 + k), ""), ["roll", "tilt"],
                            [0.0, float(tilt[k])], [], [])  # fmt: skip

    def scan(k):
        return T.LaserScan(T.Header(ros2.ros_time(10.0 + k), "laser"), -1.0, 1.0, 0.5, 0.0,
                           0.1, 0.02, 5.6, [1.0 + k, 2.0, 3.0, 4.0, 5.0], [])  # fmt: skip

    link = type("Link", (), {})()
    link.scan, link.joint_states = (
        _Reader([scan(0), scan(1), scan(2)]),
        _Reader([joint(0), joint(1)]),
    )
    link.odom = link.imu = None
    source = Ros2SweepSource(link, roll_tilt_mount(), gap_s=30.0)
    sent = []
    source.publish = sent.append
    source.tick()
    assert not sent and len(source.waiting) == 1  # scan 2 waits for its joint state
    link.joint_states.items += [joint(2), joint(3)]
    link.scan.items += [scan(3)]
    source.tick()
    assert len(sent) == 1  # the tilt turned at scan 3: scans 0-2 are one sweep
    sweep = sent[0].sweep
    np.testing.assert_allclose(sweep.joints[:, 1], tilt[:3])  # scan 2 with joint state 2
    np.testing.assert_allclose(sweep.ranges[:, 0], [1.0, 2.0, 3.0])


def test_diagnostics_bytes_equal_rosbags_cdr():
    ours = ros2.diagnostics_message(
        [("warn", "drivable: laser", "recovering", "laser", {"down_s": "1.5", "retries": 2}),
         ("ok", "drivable: map", "running", "", {})],
        9.5,
    ).serialize()  # fmt: skip
    S, K = _ros("diagnostic_msgs/msg/DiagnosticStatus"), _ros("diagnostic_msgs/msg/KeyValue")
    theirs = _ros("diagnostic_msgs/msg/DiagnosticArray")(
        _header(9.5, ""),
        [S(1, "drivable: laser", "recovering", "laser", [K("down_s", "1.5"), K("retries", "2")]),
         S(0, "drivable: map", "running", "", [])],
    )  # fmt: skip
    assert ours == bytes(TS.serialize_cdr(theirs, "diagnostic_msgs/msg/DiagnosticArray"))


@pytest.mark.slow
@needs("serial", reason="pip install 'drivable[devices]'")
def test_diagnostics_report_a_laser_that_goes_away(tmp_path, monkeypatch):
    """``drivable run --dds`` against a head whose laser goes away: a DDS reader of
    rt/diagnostics hears a status per module, and the laser WARN (recovering)."""
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    domain = 40 + (os.getpid() + 7) % 150
    env = {**os.environ, "CYCLONEDDS_URI": LOOPBACK, "ROS_DOMAIN_ID": str(domain)}
    monkeypatch.setenv("CYCLONEDDS_URI", LOOPBACK)  # this process's reader too
    T = ros2.ros_types()
    participant = DomainParticipant(domain)
    reader = DataReader(participant, Topic(participant, "rt/diagnostics", T.DiagnosticArray))
    robot = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", "--simulate", "floor", "--dds",
         "--laser-turn", "0.005", "--scans", "30", "--faults", "close=2:600",
         "--device-timeout", "600", "--out", str(tmp_path / "run")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    import time

    seen = {}
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and seen.get("drivable: laser", (None,))[0] != 1:
            for sample in reader.take(10):
                for st in sample.status:
                    seen[st.name] = (st.level, st.message)
            time.sleep(0.1)
    finally:
        robot.terminate()
        robot.communicate(timeout=60)
    assert seen.get("drivable: laser", (None,))[0] == 1, seen  # WARN: recovering
    assert {"drivable: laser scanner", "drivable: map", "drivable: outputs"} <= set(seen)


@pytest.mark.slow
@needs("serial", reason="pip install 'drivable[devices]'")
def test_the_laser_is_shared_on_scan_and_joint_states(tmp_path, monkeypatch):
    """Thesis: one laser for mapping and for the terrain. In device mode every scan goes out
    on rt/scan (LaserScan, the laser's own frame and stamp) and the servo angles on
    rt/joint_states, as a robot's drivers publish them (best effort), so that a 2-D SLAM
    node can use the same laser."""
    import time

    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    domain = 40 + (os.getpid() + 11) % 150
    env = {**os.environ, "CYCLONEDDS_URI": LOOPBACK, "ROS_DOMAIN_ID": str(domain)}
    monkeypatch.setenv("CYCLONEDDS_URI", LOOPBACK)
    T = ros2.ros_types()
    dp = DomainParticipant(domain)
    sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1000))
    scans = DataReader(dp, Topic(dp, "rt/scan", T.LaserScan), sensor)
    joints = DataReader(dp, Topic(dp, "rt/joint_states", T.JointState), sensor)
    t0 = time.time()
    done = subprocess.run(
        [sys.executable, "-m", "drivable", "run", "--simulate", "floor", "--dds", "--sweeps",
         "1", "--laser-turn", "0.01", "--scans", "40", "--out", str(tmp_path / "run")],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    got_scans = [s for s in scans.take(1000) if hasattr(s, "header")]
    got_joints = [s for s in joints.take(1000) if hasattr(s, "header")]
    assert len(got_scans) >= 30 and len(got_joints) >= 30  # best effort: nearly all of 40
    s = got_scans[0]
    assert s.header.frame_id == "laser" and len(s.ranges) == 682
    assert s.angle_min == pytest.approx((44 - 384) * 2 * np.pi / 1024, abs=1e-6)  # step 44
    assert s.angle_max == pytest.approx((725 - 384) * 2 * np.pi / 1024, abs=1e-5)  # step 725
    stamp = s.header.stamp.sec + s.header.stamp.nanosec * 1e-9
    assert t0 - 1 < stamp < time.time() + 1  # ROS time: the wall clock
    assert list(got_joints[0].name) == ["roll", "tilt"]
    tilts = [j.position[1] for j in got_joints]
    assert max(tilts) - min(tilts) > np.radians(20)  # the nod, as it was commanded


TF_PEER = PEER.split("\ndata = np.load")[0] + textwrap.dedent(
    '''

    @dataclass
    @final
    class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
        x: t.float64
        y: t.float64
        z: t.float64

    @dataclass
    @final
    class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
        translation: Vector3
        rotation: Quaternion

    @dataclass
    @final
    class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
        header: Header
        child_frame_id: str
        transform: Transform

    @dataclass
    @final
    class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
        transforms: t.sequence[TransformStamped]

    """A LiDAR robot: /tf_static base_link <- lidar (1.73 m up, turned 90 deg), /tf odom <-
    base_link and map <- odom; the organised cloud as big-endian float64 behind a time
    stamp, the sixth without its x field; then what
    drivable sends back."""
    xyz = np.load(sys.argv[1])["xyz"]
    rows, cols = xyz.shape[:2]
    dp = DomainParticipant(int(sys.argv[3]))
    rel = Policy.Reliability.Reliable(max_blocking_time=1_000_000_000)
    best = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(10))
    static_w = DataWriter(dp, Topic(dp, "rt/tf_static", TFMessage),
                          Qos(rel, Policy.Durability.TransientLocal, Policy.History.KeepLast(10)))
    tf_w = DataWriter(dp, Topic(dp, "rt/tf", TFMessage), Qos(rel, Policy.History.KeepLast(100)))
    cloud_w = DataWriter(dp, Topic(dp, "rt/points", PointCloud2), best)
    points_r = DataReader(dp, Topic(dp, "rt/drivable/points", PointCloud2),
                          Qos(rel, Policy.History.KeepLast(10)))
    map_r = DataReader(dp, Topic(dp, "rt/map", OccupancyGrid),
                       Qos(rel, Policy.Durability.TransientLocal, Policy.History.KeepLast(1)))
    local_r = DataReader(dp, Topic(dp, "rt/drivable/local_grid", OccupancyGrid),
                         Qos(rel, Policy.History.KeepLast(1)))
    def header(t, frame):
        return Header(Time(int(t), int(round((t % 1) * 1e9))), frame)
    def moved(t, parent, child, x, y, z, yaw):
        q = Quaternion(0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2)))
        return TransformStamped(header(t, parent), child, Transform(Vector3(x, y, z), q))
    static_w.write(TFMessage([moved(0.0, "base_link", "lidar", 0.0, 0.0, 1.73, np.pi / 2)]))
    deadline = time.monotonic() + 60
    while not cloud_w.get_matched_subscriptions():
        assert time.monotonic() < deadline, "drivable never subscribed"
        time.sleep(0.05)
    time.sleep(1.0)
    rec = np.zeros((rows, cols), [("t", ">f8"), ("x", ">f8"), ("y", ">f8"), ("z", ">f8")])
    rec["x"], rec["y"], rec["z"] = np.moveaxis(xyz.astype(np.float64), 2, 0)
    good = [PointField("t", 0, 8, 1), PointField("x", 8, 8, 1), PointField("y", 16, 8, 1),
            PointField("z", 24, 8, 1)]
    got = {}
    for k in range(200):
        t = 300.0 + 0.1 * k
        tf_w.write(TFMessage([moved(t - 0.05, "odom", "base_link", 2.0, 0.0, 0.0, 0.0),
                              moved(t - 0.05, "map", "odom", 10.0, 0.0, 0.0, 0.0),
                              moved(t + 0.05, "odom", "base_link", 2.0, 0.0, 0.0, 0.0),
                              moved(t + 0.05, "map", "odom", 10.0, 0.0, 0.0, 0.0)]))
        fields = [good[0], *good[2:]] if k == 5 else good  # the sixth: no x field
        cloud_w.write(PointCloud2(header(t, "lidar"), rows, cols, fields, True, 32, 32 * cols,
                                  list(rec.tobytes()), False))
        time.sleep(0.1)
        for m in points_r.take():
            raw = np.frombuffer(bytes(m.data), np.uint8).reshape(-1, m.point_step)
            got["points"] = {"frame": m.header.frame_id, "labels": raw[:, 12].tolist(),
                             "xyz": np.frombuffer(raw[:, :12].tobytes(), "<f4").tolist()}
        for m in map_r.take():
            got["map"] = {"frame": m.header.frame_id, "x": m.info.origin.position.x,
                          "width": m.info.width, "resolution": m.info.resolution}
        for m in local_r.take():
            got["local"] = {"frame": m.header.frame_id, "x": m.info.origin.position.x,
                            "width": m.info.width, "resolution": m.info.resolution,
                            "values": sorted(set(m.data))}
        if len(got) == 3 and k > 8:
            break
    with open(sys.argv[2], "w") as f:
        json.dump(got, f)
    '''
)


def test_a_lidar_placed_through_tf_and_the_map_in_the_map_frame(tmp_path):
    """tf both ways: the cloud is placed through ``base_link <- lidar`` from /tf_static
    (1.73 m up, turned 90 deg): its labels are the offline pipeline's for the cloud so
    placed, with the sensor there and 1.73 m as its height; the map goes out in ``map``,
    because the robot says ``map <- odom``. A cloud with no x field is counted and said in
    one line, and the next ones are classified. The map's window round the robot goes out
    on /drivable/local_grid in odom."""
    from drivable.config import make_config
    from drivable.pipeline import classify
    from drivable.sim.lidar import simulate_lidar, street

    rng = np.random.default_rng(5)
    pts, ring, _ = simulate_lidar(street(rng, 1.73), 1.73, rings=16, azimuths=256, seed=5)
    xyz = np.full((16, 256, 3), np.nan)
    az = np.round((np.pi - np.arctan2(pts[:, 1], pts[:, 0])) / (2 * np.pi) * 256).astype(int)
    # the lidar turned 90 deg on the robot: in its own frame (x, y) = (y, -x) of the robot's
    xyz[ring, az % 256] = pts[:, [1, 0, 2]] * [1, -1, 1]
    np.savez(tmp_path / "cloud.npz", xyz=xyz)
    (tmp_path / "peer.py").write_text(TF_PEER)
    domain = str(40 + (os.getpid() + 71) % 150)
    env = {**os.environ, "CYCLONEDDS_URI": LOOPBACK, "ROS_DOMAIN_ID": domain}
    peer, code, err = robot_beside_a_peer(
        ["--ros2-in", "--cloud-topic", "/points", "--dds", "--out", tmp_path / "run"],
        [tmp_path / "peer.py", tmp_path / "cloud.npz", tmp_path / "got.json", domain],
        env,
        timeout=180,
    )
    assert peer.returncode == 0, peer.stderr[-2000:] + err[-2000:]
    assert code == 0, err[-2000:]
    got = json.loads((tmp_path / "got.json").read_text())
    assert set(got) == {"points", "map", "local"}, err[-2000:]
    sent = xyz.reshape(-1, 3)
    finite = sent[np.isfinite(sent).all(axis=1)]
    placed = finite[:, [1, 0, 2]] * [-1, 1, 1] + [0.0, 0.0, 1.73]  # turned back, lifted
    config = make_config("lidar", {"robot": {"sensor_height": 1.73}})
    expect = classify(placed, config=config, sensor=(0.0, 0.0, 1.73)).point_labels
    assert got["points"]["frame"] == "base_link"
    xyz_back = np.array(got["points"]["xyz"], np.float32).reshape(-1, 3)
    assert np.allclose(xyz_back, placed, atol=1e-4)
    assert np.array_equal(np.array(got["points"]["labels"], np.uint8), expect)
    assert set(np.unique(expect)) >= {1, 2}
    m = got["map"]
    centre = m["x"] + m["width"] * m["resolution"] / 2  # the window is centred on the robot
    assert m["frame"] == "map" and abs(centre - 12.0) < 1.0  # 2 m in odom, odom 10 m east
    local = got["local"]  # the same window, in odom, for a local costmap
    centre = local["x"] + local["width"] * local["resolution"] / 2
    assert local["frame"] == "odom" and abs(centre - 2.0) < 1.0 and {0, 100} <= set(local["values"])
    refused = [ln for ln in err.splitlines() if "clouds refused" in ln]
    assert len(refused) == 1 and "no 'x' field" in refused[0], err[:3000]


@pytest.mark.parametrize("version_2", [False, True], ids=["XCDR1", "XCDR2"])
@pytest.mark.parametrize("n, labelled", [(0, True), (5, False), (1000, True)])
def test_a_cloud_spliced_into_its_cdr_is_what_cyclone_serialises(version_2, n, labelled):
    """The labelled cloud's bytes, its data spliced in after a serialisation without it, are
    byte for byte Cyclone's own serialisation of the whole message (padded to 4)."""
    rng = np.random.default_rng(n)
    pts = rng.normal(size=(n, 3)).astype(np.float32)
    labels = rng.integers(0, 4, n).astype(np.uint8) if labelled else None
    msg = ros2.cloud_message(pts, labels, "a_frame_of_odd_length", 12.25)
    whole = msg.serialize(use_version_2=version_2)
    assert ros2.cloud_bytes(msg, version_2) == whole.ljust((len(whole) + 3) & ~3, b"\0")


def test_a_bad_ros2_publisher_is_dropped_and_counted_not_raised():
    """What a robot's topics say is input: a LaserScan with no ranges, a NaN increment or
    its range limits swapped, a JointState with one position for two joints, an Odometry
    with NaN and one at 1e30 m with a zero quaternion, mixed into a good stream: each is
    dropped and counted, and the sweep is the one the good messages alone make."""
    import math

    from drivable.geometry import roll_tilt_mount
    from drivable.runtime.ros2_modules import Ros2SweepSource

    T = ros2.ros_types()
    tilt = list(np.radians(np.linspace(0, 27, 10)))

    def header(stamp):
        return T.Header(ros2.ros_time(stamp), "laser")

    def scan(stamp, k, **change):
        fields = dict(angle_min=-1.0, angle_max=1.0, angle_increment=0.5, time_increment=0.0,
                      scan_time=0.1, range_min=0.02, range_max=5.6,
                      ranges=[1.0 + k, 2.0, 3.0, 4.0, 5.0], intensities=[])  # fmt: skip
        fields.update(change)
        return T.LaserScan(header(stamp), **fields)

    def odometry(x, q):
        pose = T.PoseWithCovariance(T.Pose(T.Point(x, 0.0, 0.0), q), [0.0] * 36)
        still = T.TwistWithCovariance(T.Twist(T.Vector3(0, 0, 0), T.Vector3(0, 0, 0)), [0.0] * 36)
        return T.Odometry(T.Header(ros2.ros_time(10.0), "odom"), "base_link", pose, still)

    def streams(bad: bool):
        joints, scans = [], []
        for k, a in enumerate(tilt):
            stamp = 10.0 + 0.1 * k
            joints.append(T.JointState(T.Header(ros2.ros_time(stamp - 0.01), ""),
                                       ["roll", "tilt"], [0.0, a], [], []))  # fmt: skip
            scans.append(scan(stamp, k))
            if bad and k in (3, 6):
                scans += [scan(stamp + 0.001, k, ranges=[]),
                          scan(stamp + 0.002, k, angle_increment=float("nan")),
                          scan(stamp + 0.003, k, range_min=5.6, range_max=0.02)]  # fmt: skip
                joints.append(T.JointState(T.Header(ros2.ros_time(stamp + 0.001), ""),
                                           [], [0.3], [], []))  # fmt: skip
        good_q = T.Quaternion(0.0, 0.0, math.sin(0.25), math.cos(0.25))
        odom = [odometry(3.0, good_q)]
        if bad:
            odom += [odometry(float("nan"), good_q), odometry(1e30, T.Quaternion(0, 0, 0, 0))]
        return scans, joints, odom

    results = {}
    for bad in (False, True):
        scans, joints, odom = streams(bad)
        link = type("Link", (), {})()
        link.scan, link.joint_states, link.odom = _Reader(scans), _Reader(joints), _Reader(odom)
        link.imu = None
        link.names = ros2.Ros2Names()
        source = Ros2SweepSource(link, roll_tilt_mount(), gap_s=0.0)
        sent = []
        source.publish = sent.append
        source.tick()
        results[bad] = (sent, source.refused)
    (good,), refused_none = results[False]
    (kept,), refused = results[True]
    assert refused_none.total == 0 and refused.total == 2 * 3 + 2 + 2
    np.testing.assert_array_equal(kept.sweep.ranges, good.sweep.ranges)
    np.testing.assert_array_equal(kept.sweep.joints, good.sweep.joints)
    assert kept.pose == pytest.approx(good.pose)
    assert good.pose == pytest.approx((3.0, 0.0, 0.5))
    reasons = {reason for _, reason in refused.counts}
    assert "a LaserScan with no ranges" in reasons
    assert any(r.startswith("range_min 5.6") for r in reasons)
    assert any("positions for 2 joints" in r for r in reasons)


def test_a_transform_beyond_reach_is_not_kept():
    """A /tf at 1e30 m, or with a zero quaternion, places nothing: the tree keeps the last
    good transform of that frame (none here)."""
    from drivable.tf import TransformBuffer

    tf = TransformBuffer()
    tf.add("base_link", "lidar", 1.0, (1e30, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    tf.add("base_link", "lidar", 1.0, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
    assert tf.lookup("base_link", "lidar", 1.0) is None
    tf.add("base_link", "lidar", 1.0, (1.0, 0.0, 2.0), (0.0, 0.0, 0.0, 1.0))
    assert tf.lookup("base_link", "lidar", 1.0).translation == pytest.approx((1.0, 0.0, 2.0))


def test_a_source_that_sends_unasked_is_mapped_no_more_than_sweeps():
    """``--sweeps 2`` with a ROS 2 robot's source, which sends whenever a sweep ends: the
    third and fourth sweep are not classified, so that the map holds two."""
    from drivable.runtime.messages import DirectedScanResult, LabelledCloud
    from drivable.runtime.modules import ObstacleDetectionModule
    from drivable.sim.scanner import simulate_sweep
    from drivable.sim.scenes import build_scene

    sweep, _ = simulate_sweep(build_scene("floor", 0), plan="nod", seed=0)
    detection = ObstacleDetectionModule(np.zeros((2, 2)), sweeps=2)
    sent = []
    detection.publish = sent.append
    for k in range(1, 5):
        detection.handle(DirectedScanResult(k, sweep, (0.0, 0.0, 0.0)))
    assert sum(isinstance(m, LabelledCloud) for m in sent) == 2


def test_a_ros2_run_that_got_no_sweep_names_no_folder_it_made(tmp_path):
    """``drivable run --ros2-in`` stopped before any sweep came said '0 sweeps mapped ->
    run: ...', naming a folder it never made; it says which topics it waits on, and that
    nothing was made."""
    import signal
    import time

    domain = str(40 + (os.getpid() + 113) % 150)
    env = {**os.environ, "CYCLONEDDS_URI": LOOPBACK, "ROS_DOMAIN_ID": domain}
    robot = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", "--ros2-in", "--dds", "--out",
         str(tmp_path / "run")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        waiting = robot.stderr.readline()
        assert "waiting for /scan and /joint_states" in waiting, waiting
        time.sleep(1.0)
        robot.send_signal(signal.SIGINT)
        out, err = robot.communicate(timeout=60)
    finally:
        robot.kill()
    assert robot.returncode == 0, err[-2000:]
    assert (
        out.strip().splitlines()[-1]
        == "0 sweeps mapped: no sweep arrived, so " + str(tmp_path / "run") + " was not made"
    )
    assert not (tmp_path / "run").exists()

"""ROS 2 on the wire, with no ROS installation: the runtime's messages as ROS 2's own DDS
topics and types through Cyclone DDS (``pip install 'drivable[ros2]'``; the DDS of
``rmw_cyclonedds_cpp``).

ROS 2 names a topic ``/x`` on DDS ``rt/x`` and a type ``pkg/msg/T`` ``pkg::msg::dds_::T_``;
the fields are the ``.msg`` files' in order. A cloud's ``uint8[]`` is serialised as one block
of bytes (a Python list of 2 million ints would take 60 ms), see :func:`write_cloud`. The
domain is ``ROS_DOMAIN_ID`` (default 0); Cyclone reads its own configuration from
``CYCLONEDDS_URI``, as ROS 2 users set it.

Published (REP 105 frames): ``rt/drivable/points`` (PointCloud2: x y z float32 and a uint8
``label``), ``rt/drivable/obstacles`` and ``rt/drivable/ground`` (x y z: nav2's
``obstacle_layer`` marks with the one and clears with the other), ``rt/map`` (OccupancyGrid,
reliable and transient local as nav2's ``map_server``: 0 free, 100 occupied, -1 unknown; in
``map`` where a ``map -> odom`` transform exists, else ``odom``), and, for our own laser,
``rt/tf`` (``odom`` -> ``base_link``) and ``rt/tf_static`` (``base_link`` ->
``drivable_laser``, the clouds' frame: the laser's centre at rest, the robot's axes, the
laser's height above ``base_link``), ``rt/scan`` and ``rt/joint_states``. Subscribed, where
the robot drives its own laser: ``rt/scan`` (LaserScan), ``rt/joint_states`` (JointState) and
``rt/odom`` (Odometry, the robot's pose); for a LiDAR, its PointCloud2 topic, ``rt/tf`` and
``rt/tf_static``. Every name is remappable (:class:`~drivable.runtime.spec.Ros2Names`).
"""

from __future__ import annotations

import contextlib
import math
import os

import numpy as np

from ..errors import InputError
from ..tf import TransformBuffer
from ..wire import POINT_FIELD_TYPES, fields_of, occupancy_values, pack_points
from .spec import Ros2Names


def _need_cyclonedds():
    try:
        import cyclonedds.idl  # noqa: F401
    except ImportError:
        raise InputError(
            "--dds", "ROS 2 over DDS needs cyclonedds: pip install 'drivable[ros2]'"
        ) from None


def ros_types():
    """The module of ROS 2 message types as Cyclone DDS structs (imported on first use)."""
    _need_cyclonedds()
    from . import _ros2_types

    return _ros2_types


# ----------------------------------------------------------------------------- conversions


def ros_time(seconds: float):
    T = ros_types()
    sec = math.floor(seconds)
    return T.Time(int(sec), int(round((seconds - sec) * 1e9)) % 1_000_000_000)


def cloud_message(points: np.ndarray, labels: np.ndarray | None, frame: str, stamp: float):
    """A PointCloud2 of ``points [N, 3]`` (x y z float32) and, where given, a uint8 ``label``
    field (point_step 13), its data one block of bytes (write it with :func:`write_cloud`)."""
    T = ros_types()
    n = len(points)
    rec = pack_points(points, labels)
    fields = [
        T.PointField(name, off, POINT_FIELD_TYPES[kind], 1)
        for name, off, kind in fields_of(rec.dtype)
    ]
    step, data = rec.dtype.itemsize, rec.tobytes()
    return T.PointCloud2Bytes(
        T.Header(ros_time(stamp), frame), 1, n, fields, False, step, step * n, data, True
    )


def cloud_bytes(cloud, use_version_2: bool) -> bytes:
    """The CDR bytes of a :func:`cloud_message`, padded to 4 bytes. The message is
    serialised with no data (a few hundred bytes), and the data spliced in where its empty
    sequence stands: ``uint8[]`` is a 4-byte length and the bytes, then ``is_dense`` (one
    byte, no padding before it), in XCDR1 and XCDR2 alike. Serialising the whole took 2 ms
    for 1.5 MB; this takes a copy."""
    from dataclasses import replace

    data = bytes(cloud.data)
    head = replace(cloud, data=b"").serialize(use_version_2=use_version_2)
    if head[-5:-1] != b"\0\0\0\0":  # not the layout above: serialise the whole
        whole = cloud.serialize(use_version_2=use_version_2)
        return whole.ljust((len(whole) + 3) & ~3, b"\0")
    little = head[1] & 1  # the encapsulation's byte order (0x0001, 0x0007: little-endian)
    length = len(data).to_bytes(4, "little" if little else "big")
    out = b"".join((head[:-5], length, data, head[-1:]))
    return out.ljust((len(out) + 3) & ~3, b"\0")


def write_cloud(writer, cloud) -> None:
    """Write a :func:`cloud_message` on a PointCloud2 topic: its CDR bytes in one block
    (:func:`cloud_bytes`), as Cyclone's own ``write`` does after serialising."""
    if hasattr(writer, "write_serialized"):  # an rclpy publisher (XCDR1, as rmw's own)
        writer.write_serialized(cloud_bytes(cloud, False))
        return
    from cyclonedds._clayer import ddspy_write

    if ddspy_write(writer._ref, cloud_bytes(cloud, writer._use_version_2)) < 0:
        raise InputError("rt/drivable/points", "DDS refused the cloud")


def grid_message(
    labels: np.ndarray,
    origin,
    resolution: float,
    frame: str,
    stamp: float,
    yaw: float = 0.0,
    cost: np.ndarray | None = None,
):
    """An OccupancyGrid with nav2's values: 0 drivable (with ``cost``: its graded cost,
    0-99), 100 obstacle, -1 unknown; row-major from the cell at ``origin`` (rows along y, as
    the grid's), the grid turned by ``yaw`` in ``frame``."""
    T = ros_types()
    values = occupancy_values(labels, cost)
    h, w = labels.shape
    turn = T.Quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    pose = T.Pose(T.Point(float(origin[0]), float(origin[1]), 0.0), turn)
    info = T.MapMetaData(ros_time(stamp), float(resolution), w, h, pose)
    return T.OccupancyGrid(T.Header(ros_time(stamp), frame), info, values.reshape(-1).tolist())


CLOUD_FRAME = "drivable_laser"  # the laser's centre at rest, the robot's axes


def tf_message(pose, stamp: float):
    """``odom`` -> ``base_link`` at the robot's pose (x, y, yaw), for ``/tf``."""
    T = ros_types()
    x, y, yaw = pose
    q = T.Quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    tr = T.Transform(T.Vector3(float(x), float(y), 0.0), q)
    return T.TFMessage([T.TransformStamped(T.Header(ros_time(stamp), "odom"), "base_link", tr)])


def static_tf_message(sensor_height: float, stamp: float):
    """``base_link`` -> ``drivable_laser`` (the clouds' frame: the laser's centre at rest)
    ``sensor_height`` above it, for ``/tf_static`` (sent once, kept by the late-joining)."""
    T = ros_types()
    up = T.Transform(T.Vector3(0.0, 0.0, float(sensor_height)), T.Quaternion(0, 0, 0, 1.0))
    header = T.Header(ros_time(stamp), "base_link")
    return T.TFMessage([T.TransformStamped(header, CLOUD_FRAME, up)])


DIAGNOSTIC_LEVEL = {"ok": 0, "warn": 1, "error": 2, "stale": 3}


def diagnostics_message(statuses, stamp: float):
    """``diagnostic_msgs/DiagnosticArray`` of ``(level, name, message, hardware_id, values)``
    tuples, ``level`` one of :data:`DIAGNOSTIC_LEVEL`'s names, ``values`` a dict."""
    T = ros_types()
    return T.DiagnosticArray(
        T.Header(ros_time(stamp), ""),
        [
            T.DiagnosticStatus(
                DIAGNOSTIC_LEVEL[level],
                name,
                message,
                hardware,
                [T.KeyValue(str(k), str(v)) for k, v in values.items()],
            )
            for level, name, message, hardware, values in statuses
        ],
    )


# the URG-04LX: 100 ms a turn of 1024 steps (its datasheet), the range its PP gives
URG_SCAN_TIME = 0.1
URG_STEP_TIME = URG_SCAN_TIME / 1024


def scan_message(ranges, angle_min: float, increment: float, stamp: float, frame: str = "laser"):
    """``sensor_msgs/LaserScan`` of one scan: NaN (an error code) as NaN (REP 117: invalid)."""
    T = ros_types()
    ranges = np.asarray(ranges, np.float32)
    return T.LaserScan(
        T.Header(ros_time(stamp), frame),
        float(angle_min),
        float(angle_min + increment * (len(ranges) - 1)),
        float(increment),
        URG_STEP_TIME,
        URG_SCAN_TIME,
        0.02,
        5.6,
        ranges.tolist(),
        [],
    )


def joint_state_message(names, positions, stamp: float):
    T = ros_types()
    return T.JointState(
        T.Header(ros_time(stamp), ""), list(names), [float(p) for p in positions], [], []
    )


def take_clouds(reader, n: int = 10) -> list:
    """Up to ``n`` PointCloud2 samples off ``reader``, their ``data`` as bytes: the CDR bytes
    taken raw and read with :class:`~drivable.runtime._ros2_types.PointCloud2Bytes` (one
    block, where the element-wise reader takes 100 ms for a 2 MB cloud)."""
    T = ros_types()
    if hasattr(reader, "take_serialized"):  # an rclpy subscription's CDR bytes
        return [T.PointCloud2Bytes.deserialize(data) for data in reader.take_serialized(n)]
    from cyclonedds._clayer import ddspy_take
    from cyclonedds.core import InstanceState, SampleState, ViewState

    taken = ddspy_take(reader._ref, SampleState.Any | ViewState.Any | InstanceState.Any, n)
    if isinstance(taken, int):
        return []
    return [T.PointCloud2Bytes.deserialize(data) for data, info in taken if info.valid_data]


def add_transforms(buffer, message, *, static: bool) -> int:
    """The transforms of a ``tf2_msgs/TFMessage`` into a :class:`~drivable.tf.TransformBuffer`;
    returns how many."""
    for ts in message.transforms:
        tr, q = ts.transform.translation, ts.transform.rotation
        buffer.add(
            ts.header.frame_id,
            ts.child_frame_id,
            seconds_of(ts.header),
            (tr.x, tr.y, tr.z),
            (q.x, q.y, q.z, q.w),
            static=static,
        )
    return len(message.transforms)


# ----------------------------------------------------------------------------- checks
# What a ROS 2 peer sends is input too: each message is checked before use, and one that
# fails is dropped and counted (a line at most every few seconds), never raised. Each
# function returns why a message cannot be used, or None.

MAX_BEAMS = 100_000  # a LaserScan longer than this is no laser scanner's (ours: 10x a UST-30LX)


def _finite(*values) -> bool:
    return all(math.isfinite(float(v)) for v in values)


def stamp_problem(header) -> str | None:
    stamp = header.stamp
    if stamp.sec < 0 or stamp.nanosec >= 1_000_000_000:
        return f"stamp {stamp.sec} s {stamp.nanosec} ns is not a time"
    return None


def scan_problem(scan) -> str | None:
    """Why a ``sensor_msgs/LaserScan`` cannot be a row of a sweep (None: it can)."""
    from ..types import MAX_COORDINATE

    n = len(scan.ranges)
    if n == 0:
        return "a LaserScan with no ranges"
    if n > MAX_BEAMS:
        return f"a LaserScan of {n} ranges (at most {MAX_BEAMS})"
    if not _finite(scan.angle_min, scan.angle_increment) or scan.angle_increment == 0:
        return f"angle_min {scan.angle_min}, angle_increment {scan.angle_increment}"
    from ..geometry import beams_beyond_a_turn

    turns = beams_beyond_a_turn(scan.angle_min, scan.angle_increment, n)
    if turns:
        return turns
    lo, hi = scan.range_min, scan.range_max
    if not _finite(lo, hi) or not 0 <= lo < hi or hi > MAX_COORDINATE:
        return f"range_min {lo}, range_max {hi}"
    return stamp_problem(scan.header)


def joint_state_problem(js, n_joints: int, names) -> str | None:
    """Why a ``sensor_msgs/JointState`` gives no angles for the mount's ``n_joints`` joints
    (by ``names``, else the first ones in order)."""
    given = list(js.name)
    if all(n in given for n in names):
        if len(js.position) < len(given):
            return f"{len(given)} names, {len(js.position)} positions"
        values = [js.position[given.index(n)] for n in names]
    elif len(js.position) >= n_joints:
        values = list(js.position[:n_joints])
    else:
        return f"{len(js.position)} positions for {n_joints} joints ({', '.join(names)})"
    if not _finite(*values) or any(abs(v) > 4 * math.pi for v in values):
        return f"joint angles {values} (radians)"
    return stamp_problem(js.header)


def odometry_problem(odometry) -> str | None:
    """Why a ``nav_msgs/Odometry`` gives no pose: NaN, beyond 2e7 m, a zero quaternion."""
    from ..types import MAX_COORDINATE

    p, q = odometry.pose.pose.position, odometry.pose.pose.orientation
    if not _finite(p.x, p.y, p.z) or max(abs(p.x), abs(p.y), abs(p.z)) > MAX_COORDINATE:
        return f"position {p.x}, {p.y}, {p.z}"
    if not _finite(q.x, q.y, q.z, q.w) or q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w < 1e-12:
        return f"orientation {q.x}, {q.y}, {q.z}, {q.w}"
    return stamp_problem(odometry.header)


def full_pose_of(odometry) -> np.ndarray:
    """x, y, z, qx, qy, qz, qw of a nav_msgs/Odometry (a sweep's ``poses`` row)."""
    p, q = odometry.pose.pose.position, odometry.pose.pose.orientation
    pose = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], np.float64)
    norm = np.linalg.norm(pose[3:])
    pose[3:] = pose[3:] / norm if norm > 0 else (0.0, 0.0, 0.0, 1.0)
    return pose


def pose_of(odometry) -> tuple[float, float, float]:
    """x, y and yaw (rad) of a nav_msgs/Odometry: the robot in the odometry frame."""
    from ..trajectory import yaw_of

    pose = full_pose_of(odometry)
    return float(pose[0]), float(pose[1]), float(yaw_of(pose))


def seconds_of(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


# ----------------------------------------------------------------------------- the link


# Cyclone 11 rejects the XTypes type objects that Fast DDS 3 (ROS 2's default middleware)
# sends for nested types, and so never matches their endpoints: a stock ROS 2 node on Fast DDS
# heard none of our messages. For eProsima's participants (vendor id 1.15) Cyclone then
# matches by type name, as ROS 2's own rmw_cyclonedds does in effect. A plain std_msgs/String
# flowed without it; an OccupancyGrid or a PointCloud2 did not.
#
# A LiDAR's clouds are 1-4 MB each, ten a second, best effort: with the kernel's default
# receive buffer (208 KiB here) a burst of fragments overflows it and the cloud is lost (44
# of 100 clouds of 120k points in benchmarks/lidar_live.py). Cyclone asks for 8 MB (the
# kernel gives at most net.core.rmem_max).
INTEROP = (
    '<CycloneDDS><Domain id="any"><Compatibility><IgnoreTypeInformation>1.15'
    "</IgnoreTypeInformation></Compatibility><Internal><SocketReceiveBufferSize "
    'max="8MB"/></Internal></Domain></CycloneDDS>'
)


def cyclone_uri(user: str | None) -> str:
    """``CYCLONEDDS_URI`` with :data:`INTEROP` first: Cyclone reads the parts in order, a
    later one overriding an earlier, so that whatever the user set wins."""
    user = (user or "").strip()
    if INTEROP in user:  # set already (a second link in this process)
        return user
    return f"{INTEROP},{user}" if user else INTEROP


class Ros2Link:
    """One DDS participant in ``ROS_DOMAIN_ID``'s domain with the writers and readers of the
    topics :class:`~drivable.runtime.spec.Ros2Names` names; QoS as ROS 2 sets them (the map
    and ``/tf_static`` reliable and transient local; sensor data best effort; the rest
    reliable, volatile)."""

    def __init__(
        self,
        names: Ros2Names | None = None,
        *,
        subscribe: bool = False,
        laser: bool = False,
        imu: bool = False,
        only: frozenset | None = None,
    ):
        """``only``: the topic keys to make (None: all); the others stay None. An rclpy node
        keeps here only the topics whose message package ROS 2's wheels lack (tf2_msgs)."""
        _need_cyclonedds()
        from cyclonedds.core import Policy, Qos
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        from cyclonedds.util import duration

        T = ros_types()
        names = names or Ros2Names()
        self.names = names
        domain = os.environ.get("ROS_DOMAIN_ID", "0").strip() or "0"
        if not domain.isdigit() or int(domain) > 232:
            raise InputError("ROS_DOMAIN_ID", f"{domain!r} is not a domain id (0-232)")
        # read by Cyclone when the domain starts: this process's first participant
        os.environ["CYCLONEDDS_URI"] = cyclone_uri(os.environ.get("CYCLONEDDS_URI"))
        try:
            self.participant = DomainParticipant(int(domain))
        except Exception as exc:  # a bad CYCLONEDDS_URI, no usable interface
            raise InputError("CYCLONEDDS_URI", f"DDS did not start ({exc})") from None
        reliable = Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100))
        stream = Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10))
        latched = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(1))

        def writer(key, kind, qos=stream):
            if only is not None and key not in only:
                return None
            topic = Topic(self.participant, names.wire(key), kind)
            return DataWriter(self.participant, topic, qos)

        def reader(key, kind, qos):
            if only is not None and key not in only:
                return None
            return DataReader(self.participant, Topic(self.participant, names.wire(key), kind), qos)

        self.points = writer("points", T.PointCloud2)
        self.obstacles = writer("obstacles", T.PointCloud2)
        self.ground = writer("ground", T.PointCloud2)
        self.map = writer("map", T.OccupancyGrid, latched)
        self.tf = writer("tf", T.TFMessage, Qos(reliable, Policy.History.KeepLast(100)))
        self.diagnostics = writer("diagnostics", T.DiagnosticArray)
        self.local_grid = writer(
            "local_grid", T.OccupancyGrid, Qos(reliable, Policy.History.KeepLast(1))
        )
        self.tf_static = writer(
            "tf_static", T.TFMessage, Qos(reliable, Policy.Durability.TransientLocal,
                                                Policy.History.KeepLast(100))
        )  # fmt: skip
        self.transforms = TransformBuffer()  # what the robot's /tf and /tf_static say
        self.scan = self.joint_states = self.odom = self.clouds = self.imu = None
        self.tf_in = self.tf_static_in = None
        cloud_topic = names.cloud
        self.scan_out = self.joints_out = None
        if laser and not subscribe:  # our own laser, shared: as a robot's drivers publish
            sensor = Qos(
                Policy.Reliability.BestEffort,
                Policy.Durability.Volatile,
                Policy.History.KeepLast(5),
            )
            self.scan_out = writer("scan", T.LaserScan, sensor)
            self.joints_out = writer("joint_states", T.JointState, sensor)
        if subscribe:
            # best effort: it matches a robot's sensor-data QoS (best effort, as ROS 2's
            # qos_profile_sensor_data and its drivers publish) and a reliable writer alike;
            # a reliable reader would match only the latter
            best_effort = Policy.Reliability.BestEffort
            deep = Qos(best_effort, Policy.Durability.Volatile, Policy.History.KeepLast(4000))
            self.scan = reader("scan", T.LaserScan, deep)
            self.joint_states = reader("joint_states", T.JointState, deep)
        if imu:  # sensor data, as an IMU's driver publishes it (100-400 Hz)
            deep = Qos(
                Policy.Reliability.BestEffort,
                Policy.Durability.Volatile,
                Policy.History.KeepLast(4000),
            )
            self.imu = reader("imu", T.Imu, deep)
        if subscribe or cloud_topic:
            best_effort = Policy.Reliability.BestEffort
            deep = Qos(best_effort, Policy.Durability.Volatile, Policy.History.KeepLast(4000))
            self.odom = reader("odom", T.Odometry, deep)
            # tf as tf2's listener takes it: /tf best effort (any writer matches), /tf_static
            # reliable and transient local (the transforms sent before we joined)
            self.tf_in = reader("tf", T.TFMessage, deep)
            statics = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(100))
            self.tf_static_in = reader("tf_static", T.TFMessage, statics)
        if cloud_topic:
            # sensor data: best effort, a few deep, so that a hiccup of ours drops none
            clouds = Qos(
                Policy.Reliability.BestEffort,
                Policy.Durability.Volatile,
                Policy.History.KeepLast(10),
            )
            self.clouds = reader("cloud", T.PointCloud2, clouds)

    def flush(self, timeout: float) -> None:
        """Until the subscribers have what was written (reliable), at most ``timeout`` s."""
        from cyclonedds.util import duration

        writers = (self.points, self.obstacles, self.ground, self.map, self.tf, self.tf_static)
        for w in (*writers, self.diagnostics):
            if w is None:
                continue
            # a writer with no reader has nothing to wait for
            with contextlib.suppress(Exception):
                w.wait_for_acks(duration(seconds=timeout))

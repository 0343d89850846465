"""Opening a bag with ``rosbags``: ROS 1 ``.bag``, ROS 2 sqlite3 (``.db3`` + ``metadata.yaml``,
version-5 bags without message definitions included: the ROS 2 Humble type store is the
default) and ROS 2 MCAP; and ``drivable bag info``: topics, types, counts, rates, span, and
which topics look like scans, joint angles, IMU, odometry and tf."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import InputError
from . import require_rosbags

ROLES = {
    "sensor_msgs/msg/LaserScan": "scan",
    "sensor_msgs/msg/JointState": "joint angles",
    "std_msgs/msg/Int32": "joint angles?",
    "std_msgs/msg/Float32": "joint angles?",
    "std_msgs/msg/Float64": "joint angles?",
    "sensor_msgs/msg/Imu": "IMU",
    "nav_msgs/msg/Odometry": "odometry",
    "tf2_msgs/msg/TFMessage": "tf",
    "sensor_msgs/msg/PointCloud2": "cloud",
}


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())[:120]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def bag_path(path: str | Path) -> Path:
    """The path ``rosbags`` opens: a ROS 1 ``.bag`` file, or a ROS 2 bag folder (given as the
    folder, its ``metadata.yaml`` or one of its storage files)."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "no such bag")
    if path.is_file() and path.suffix != ".bag":
        if (path.parent / "metadata.yaml").is_file():
            return path.parent
        raise InputError(
            path, "not a bag: a ROS 1 .bag file, or a ROS 2 bag folder with metadata.yaml"
        )
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise InputError(path, "not a ROS 2 bag folder (no metadata.yaml)")
    return path


@contextmanager
def open_bag(path: str | Path):
    """An open ``rosbags`` AnyReader; every failure to open is one :class:`InputError`."""
    require_rosbags(path)
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    where = bag_path(path)
    try:
        reader = AnyReader([where], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as exc:  # rosbags raises its own errors, sqlite and yaml ones
        raise InputError(path, f"cannot open the bag ({_reason(exc)})") from None
    try:
        yield reader
    finally:
        reader.close()


def messages(reader, topic: str, source, *, stamp: str = "receive"):
    """``(times_ns [K], messages [K])`` of one topic in bag order: bag (receive) times, or
    the messages' header stamps. A topic the bag lacks, or a damaged message, is one
    :class:`InputError` naming the bag and the topic."""
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        known = ", ".join(sorted({c.topic for c in reader.connections}))
        raise InputError(source, f"no topic {topic} in the bag (it has: {known})")
    times, msgs = [], []
    try:
        for conn, t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if stamp == "header" and hasattr(msg, "header"):
                t = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            times.append(t)
            msgs.append(msg)
    except Exception as exc:
        raise InputError(
            source, f"topic {topic}: cannot read its messages ({_reason(exc)})"
        ) from None
    return np.asarray(times, np.int64), msgs


def bag_info(path: str | Path) -> dict:
    """Topics (type, count, rate, role), the time span and the storage of a bag."""
    with open_bag(path) as reader:
        topics = {}
        for conn in reader.connections:
            entry = topics.setdefault(conn.topic, {"type": conn.msgtype, "count": 0})
            entry["count"] += conn.msgcount
        span = (reader.end_time - reader.start_time) / 1e9 if topics else 0.0
        for entry in topics.values():
            entry["rate_hz"] = entry["count"] / span if span > 0 else None
            entry["role"] = ROLES.get(entry["type"], "")
        return {
            "path": str(path),
            "start_ns": int(reader.start_time),
            "end_ns": int(reader.end_time),
            "duration_s": span,
            "topics": topics,
        }

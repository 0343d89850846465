"""``results/``: a bag's classification as a ROS 2 bag folder in MCAP storage: ``ros2 bag play
DIR/results`` plays it, and Foxglove opens its ``results/results.mcap``.

- ``/drivable/points``: ``sensor_msgs/PointCloud2`` per sweep, x, y, z float32 and a uint8
  ``label`` (0 unknown, 1 drivable, 2 obstacle, 3 out of range), in the ``laser`` frame;
- ``/drivable/grid``: ``nav_msgs/OccupancyGrid`` per sweep, and ``/map`` the fused map once
  (nav2's values: 0 free, 100 occupied, -1 unknown), reliable and transient local;
- ``/tf_static``: ``map`` -> ``odom`` and ``base_link`` -> ``laser``; ``/tf``: ``odom`` ->
  ``base_link`` at each sweep (its odometry pose, or standing still) (REP 105).

Stamps are the sweeps' own times (their last scan).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..wire import POINT_FIELD_TYPES, POINT_STEP, fields_of, occupancy_values, pack_points
from . import require_rosbags


def typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def qos(latched: bool = False):
    """A QoS profile: reliable, keep-last; transient local where ``latched`` (as nav2's
    map_server offers /map, and tf_static is)."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    forever = QosTime(sec=2147483647, nsec=4294967295)
    return Qos(
        QosHistory.KEEP_LAST,
        1 if latched else 10,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        forever,
        forever,
        QosLiveliness.AUTOMATIC,
        forever,
        False,
    )


def ros_time(ts, seconds: float):
    sec = int(np.floor(seconds))
    return ts.types["builtin_interfaces/msg/Time"](
        sec=sec, nanosec=int(round((seconds - sec) * 1e9)) % 1_000_000_000
    )


def point_cloud(ts, stamp: float, points: np.ndarray, labels: np.ndarray, frame: str = "laser"):
    """A PointCloud2 of x, y, z float32 and a uint8 label, packed without Python lists."""
    types = ts.types
    rec = pack_points(points, labels)
    field = types["sensor_msgs/msg/PointField"]
    fields = [
        field(name=n, offset=o, datatype=POINT_FIELD_TYPES[kind], count=1)
        for n, o, kind in fields_of(rec.dtype)
    ]
    return types["sensor_msgs/msg/PointCloud2"](
        header=types["std_msgs/msg/Header"](stamp=ros_time(ts, stamp), frame_id=frame),
        height=1,
        width=len(points),
        fields=fields,
        is_bigendian=False,
        point_step=POINT_STEP,
        row_step=POINT_STEP * len(points),
        data=np.frombuffer(rec.tobytes(), np.uint8),
        is_dense=True,
    )


def occupancy_grid(
    ts,
    stamp: float,
    labels: np.ndarray,
    origin,
    resolution: float,
    frame: str = "map",
    cost: np.ndarray | None = None,
):
    types = ts.types
    h, w = labels.shape
    pose = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=float(origin[0]), y=float(origin[1]), z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    info = types["nav_msgs/msg/MapMetaData"](
        map_load_time=ros_time(ts, stamp),
        resolution=float(resolution),
        width=w,
        height=h,
        origin=pose,
    )
    return types["nav_msgs/msg/OccupancyGrid"](
        header=types["std_msgs/msg/Header"](stamp=ros_time(ts, stamp), frame_id=frame),
        info=info,
        data=occupancy_values(labels, cost).reshape(-1),
    )


def _tf(ts, stamp, parent, child, z=0.0, x=0.0, y=0.0, yaw=0.0):
    types = ts.types
    return types["geometry_msgs/msg/TransformStamped"](
        header=types["std_msgs/msg/Header"](stamp=ros_time(ts, stamp), frame_id=parent),
        child_frame_id=child,
        transform=types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z)),
            rotation=types["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2))
            ),
        ),
    )


def write_results(
    path: Path, sweeps: list, world=None, sensor_height: float | None = None, poses=None
) -> Path:
    """Write a rosbag2 folder whose storage is MCAP at ``path`` (its file ``NAME.mcap``).

    ``sweeps`` holds ``(stamp, Result)`` per sweep (a :class:`~drivable.pipeline.Result`);
    ``world`` the fused :class:`~drivable.maps.LogOddsMap`, if any; ``poses`` ``[K, 3]`` the
    robot's x, y, yaw in ``odom`` at each sweep (default: standing still at the origin). The
    laser stands at the origin of ``base_link``, ``sensor_height`` above it.
    """
    require_rosbags(path)
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = typestore()
    t_end = max(t for t, _ in sweeps)
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as bag:
        tf_c = bag.add_connection(
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            typestore=ts,
            offered_qos_profiles=[qos(latched=True)],
        )
        pts_c = bag.add_connection(
            "/drivable/points",
            "sensor_msgs/msg/PointCloud2",
            typestore=ts,
            offered_qos_profiles=[qos()],
        )
        grid_c = bag.add_connection(
            "/drivable/grid",
            "nav_msgs/msg/OccupancyGrid",
            typestore=ts,
            offered_qos_profiles=[qos()],
        )
        map_c = bag.add_connection(
            "/map",
            "nav_msgs/msg/OccupancyGrid",
            typestore=ts,
            offered_qos_profiles=[qos(latched=True)],
        )
        t0 = min(t for t, _ in sweeps)
        tfd_c = bag.add_connection(
            "/tf", "tf2_msgs/msg/TFMessage", typestore=ts, offered_qos_profiles=[qos()]
        )
        message = ts.types["tf2_msgs/msg/TFMessage"]
        tfs = message(
            transforms=[
                _tf(ts, t0, "map", "odom"),
                _tf(ts, t0, "base_link", "laser", sensor_height or 0.0),
            ]
        )
        bag.write(tf_c, int(t0 * 1e9), ts.serialize_cdr(tfs, "tf2_msgs/msg/TFMessage"))
        poses = np.zeros((len(sweeps), 3)) if poses is None else np.asarray(poses, float)
        for (stamp, res), pose in zip(sorted(sweeps, key=lambda s: s[0]), poses):
            x, y, yaw = pose
            moved = message(transforms=[_tf(ts, stamp, "odom", "base_link", 0.0, x, y, yaw)])
            bag.write(tfd_c, int(stamp * 1e9), ts.serialize_cdr(moved, "tf2_msgs/msg/TFMessage"))
            labels = res.cloud.per_point(res.point_labels)
            cloud = point_cloud(ts, stamp, res.cloud.points, labels)
            bag.write(
                pts_c, int(stamp * 1e9), ts.serialize_cdr(cloud, "sensor_msgs/msg/PointCloud2")
            )
            grid = occupancy_grid(
                ts, stamp, res.grid.labels, res.grid.origin, res.grid.resolution, frame="laser",
                cost=res.grid.layers.get("cost"),
            )  # fmt: skip
            bag.write(
                grid_c, int(stamp * 1e9), ts.serialize_cdr(grid, "nav_msgs/msg/OccupancyGrid")
            )
        if world is not None:
            labels = world.labels()
            fused = occupancy_grid(
                ts, t_end, labels, world.origin, world.resolution, cost=world.cost(labels)
            )
            bag.write(
                map_c, int(t_end * 1e9), ts.serialize_cdr(fused, "nav_msgs/msg/OccupancyGrid")
            )
    return Path(path)

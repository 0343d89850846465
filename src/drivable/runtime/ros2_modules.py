"""The runtime's ROS 2 modules: one publishes the labelled clouds, the map and the robot's
pose on ROS 2's topics; the other turns a robot's own LaserScan and JointState topics into
sweeps, the alternative to driving the devices ourselves."""

from __future__ import annotations

import collections
import time
from dataclasses import replace

import numpy as np

from ..labels import Label
from ..sweep import Sweep
from .bus import Module
from .messages import (
    DeviceStatus,
    DirectedScanResult,
    JointState,
    LabelledCloud,
    LaserScan,
    OccupancyGrid,
)
from .ros2 import (
    CLOUD_FRAME,
    Ros2Link,
    add_transforms,
    cloud_message,
    diagnostics_message,
    full_pose_of,
    grid_message,
    joint_state_message,
    pose_of,
    scan_message,
    seconds_of,
    static_tf_message,
    take_clouds,
    tf_message,
    write_cloud,
)
from .spec import RobotSpec

# the local grid's evidence fades after this long unseen: the robot file's [map] decay_s
# (its provenance there); /map keeps everything
LOCAL_FADE_S = RobotSpec.map_decay_s


class Ros2PublisherModule(Module):
    """The labelled clouds, the map and the pose on ROS 2's topics; twice a second the map's
    window round the robot on ``/drivable/local_grid`` (``odom``, for nav2's local costmap,
    stamped now); and once a second ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``):
    a status per module (OK, WARN after a restart, ERROR once stopped) and per device (OK,
    WARN while it recovers, ERROR once gone), as ``rqt_robot_monitor`` and the diagnostic
    aggregator read them."""

    subscriptions = (LabelledCloud, OccupancyGrid, DeviceStatus, LaserScan, JointState)
    tick_s = 0.5  # the local grid's period; the diagnostics every other tick
    queue_size = 64  # the laser's scans come at 10 a second

    def __init__(
        self, link: Ros2Link, *, joints=("roll", "tilt"), fade_s: float | None = LOCAL_FADE_S
    ):
        super().__init__("ros2 out")
        self.link, self.joint_names = link, joints
        self.fade_s = fade_s  # the local grid: cells not seen for this long are unknown again
        self.devices: dict[str, DeviceStatus] = {}
        self.static_sent = None  # the laser's height last sent on /tf_static
        # the newest map window (labels, origin, resolution, cost, last seen), odom
        self.window = None
        self.ticks = 0
        self.published = 0  # labelled clouds written
        # per labelled cloud of an input that came in: the seconds from its arrival to its
        # writing less the classifier's own, and the classifier's; the newest thousand
        self.timings: collections.deque = collections.deque(maxlen=1000)
        # the host's monotonic clock (the scans' stamps) to ROS time (the wall clock)
        self.wall_offset = time.time() - time.monotonic()

    def set_fade(self, seconds: float) -> None:
        """The local grid's fading from now on (``map.decay_s`` set while it runs; 0:
        never)."""
        self.fade_s = float(seconds) or None

    def statuses(self) -> list:
        out = []
        limit = self.dispatcher.max_restarts if self.dispatcher else 3
        for m in self.dispatcher.modules if self.dispatcher else []:
            level = "ok" if not m.restarts else ("warn" if m.restarts <= limit else "error")
            text = "running" if not m.restarts else f"restarted {m.restarts} times: {m.error}"
            values = {"restarts": m.restarts, "dropped": m.inbox.dropped}
            out.append((level, f"drivable: {m.name}", text, "", values))
        for d in self.devices.values():
            level = {"up": "ok", "recovering": "warn"}.get(d.state, "error")
            values = {"down_s": f"{d.down_s:.1f}", "retries": d.retries}
            values |= {"reconnects": d.reconnects, "late": d.late}
            out.append(
                (
                    level,
                    f"drivable: {d.device}",
                    d.state + (f": {d.error}" if d.error else ""),
                    d.device,
                    values,
                )
            )
        return out

    def tick(self) -> None:
        now = time.time()
        if self.window is not None:
            labels, origin, resolution, cost, last_seen = self.window
            if self.fade_s is not None and last_seen is not None:
                stale = last_seen < time.monotonic() - self.fade_s
                labels = np.where(stale, Label.UNKNOWN, labels).astype(np.uint8)
            self.link.local_grid.write(
                grid_message(labels, origin, resolution, self.link.names.odom_frame, now, cost=cost)
            )
        self.ticks += 1
        if self.ticks % 2 == 1:
            self.link.diagnostics.write(diagnostics_message(self.statuses(), now))

    def handle(self, message) -> None:
        now = time.time()
        if isinstance(message, DeviceStatus):
            self.devices[message.device] = message
            return
        if isinstance(message, LaserScan):
            if self.link.scan_out is not None:
                stamp = message.stamp + self.wall_offset
                self.link.scan_out.write(
                    scan_message(message.ranges, message.angle_min, message.angle_increment, stamp)
                )
            return
        if isinstance(message, JointState):
            if self.link.joints_out is not None:
                stamp = message.stamp + self.wall_offset
                self.link.joints_out.write(
                    joint_state_message(self.joint_names, message.positions_rad, stamp)
                )
            return
        if isinstance(message, OccupancyGrid):
            self.window = (
                message.labels, message.origin, message.resolution, message.cost,
                message.last_seen,
            )  # fmt: skip
            # in map where the robot's localisation gives map -> odom (REP 105), else odom
            names = self.link.names
            to_map = self.link.transforms.lookup(names.map_frame, names.odom_frame)
            frame, origin, yaw = names.odom_frame, message.origin, 0.0
            if to_map is not None:
                corner = to_map.apply([[message.origin[0], message.origin[1], 0.0]])[0]
                frame, origin, yaw = names.map_frame, (corner[0], corner[1]), to_map.yaw
            self.link.map.write(
                grid_message(
                    message.labels,
                    origin,
                    message.resolution,
                    frame,
                    now,
                    yaw=yaw,
                    cost=message.cost,
                )  # fmt: skip
            )
            return
        result = message.result
        cloud = result.cloud
        labels = cloud.per_point(result.point_labels)
        pts = np.asarray(cloud.points, np.float32)
        frame = message.frame or CLOUD_FRAME
        stamp = now if message.stamp is None else message.stamp  # the input's own time
        write_cloud(self.link.points, cloud_message(pts, labels, frame, stamp))
        self.published += 1
        if message.received:
            took = time.monotonic() - message.received
            self.timings.append((took - message.seconds, message.seconds))
        for writer, keep in (
            (self.link.obstacles, Label.OBSTACLE),
            (self.link.ground, Label.DRIVABLE),
        ):
            write_cloud(writer, cloud_message(pts[labels == keep], None, frame, stamp))
        if message.frame is None:  # our own laser: where it is, on /tf and /tf_static
            self.link.tf.write(tf_message(message.pose, now))
            if message.sensor_height is not None and message.sensor_height != self.static_sent:
                self.link.tf_static.write(static_tf_message(message.sensor_height, now))
                self.static_sent = message.sensor_height


def _valid(samples) -> list:
    """The samples that carry data: a writer that goes away (a robot's node stopped, a
    liveliness lost) arrives as an invalid sample, a key and a state without the message."""
    from cyclonedds.sub import InvalidSample

    return [s for s in samples if not isinstance(s, InvalidSample)]


class Refusals:
    """Messages a peer sent that cannot be used, by topic and reason: counted, and said in
    one line at most every ``every_s`` seconds (a bad publisher at 100 Hz must not flood
    the console), never raised."""

    def __init__(self, every_s: float = 10.0):
        self.every_s = every_s
        self.counts: dict[tuple[str, str], int] = {}
        self.said_at = -np.inf

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def add(self, topic: str, reason: str, what: str = "messages") -> None:
        import logging

        key = (topic, reason)
        self.counts[key] = self.counts.get(key, 0) + 1
        now = time.monotonic()
        if now - self.said_at >= self.every_s:
            self.said_at = now
            on_topic = sum(n for (t, _), n in self.counts.items() if t == topic)
            logging.getLogger("drivable.runtime").warning(
                "%s: %d %s refused so far, the last: %s", topic, on_topic, what, reason
            )


def _take_tf(link) -> None:
    """What ``/tf_static`` and ``/tf`` sent since, into the link's tf tree."""
    for reader, static in ((link.tf_static_in, True), (link.tf_in, False)):
        if reader is not None:
            for message in _valid(reader.take(N=1000)):
                add_transforms(link.transforms, message, static=static)


class Ros2SweepSource(Module):
    """Sweeps from ``rt/scan`` and ``rt/joint_states``: each scan takes the joint angles of the
    latest joint state at or before its stamp (by the joints' names, else their order); a
    sweep ends where the last joint turns back or after ``gap_s`` with no scan. Where
    ``rt/odom`` covers the sweep's scans, each scan carries the robot's pose at its stamp
    (interpolated: a moving robot's sweep is placed scan by scan); else the sweep is mapped
    at the newest pose (the origin where none came).

    The two topics arrive independently (a lost packet is sent again later), so a scan
    waits until a joint state stamped at or after it has come, which fixes the latest one
    before it; after ``gap_s`` without one it takes what there is.

    Where the link reads ``sensor_msgs/Imu`` (``attitude = "imu"``), its linear
    acceleration is low-pass filtered (thesis A.1.2, :class:`GravityFilter`) and each sweep
    records the gravity it gives, turned into the base frame through tf where the IMU's
    frame is another, so that slopes are judged against gravity."""

    tick_s = 0.01

    def __init__(self, link: Ros2Link, mount, *, joint_names=("roll", "tilt"), gap_s=0.5):
        from ..devices.directed import GravityFilter

        super().__init__("ros2 in")
        self.attitude = GravityFilter(rate=100.0)  # an IMU's usual rate
        self.gravity: np.ndarray | None = None
        self.link, self.mount, self.joint_names, self.gap_s = link, mount, joint_names, gap_s
        self.joints: list[tuple[float, np.ndarray]] = []  # (stamp, positions)
        self.scans: list = []  # (stamp, ranges, joints)
        self.waiting: list = []  # (arrival, scan): scans whose joint state may still come
        self.meta = None
        self.last_arrival = 0.0
        self.count = 0
        self.pose = (0.0, 0.0, 0.0)  # from rt/odom, where the robot publishes it
        self.odometry: list[tuple[float, np.ndarray]] = []  # (stamp, pose [7]), the last 30 s
        self.refused = Refusals()  # messages dropped: a bad publisher does not stop the robot

    def _checked(self, messages, key: str, problem) -> list:
        """The messages of ``key``'s topic that ``problem`` finds nothing wrong with."""
        out = []
        for m in messages:
            why = problem(m)
            if why is None:
                out.append(m)
            else:
                self.refused.add(getattr(self.link.names, key), why)
        return out

    def _take_imu(self) -> None:
        from ..devices.directed import gravity_of

        readings = _valid(self.link.imu.take(N=4000))
        if readings:  # an IMU mounted turned is placed through tf: its newest first
            _take_tf(self.link)
        for imu in readings:
            a = imu.linear_acceleration
            accel = np.array([a.x, a.y, a.z], np.float64)
            if not np.isfinite(accel).all() or np.linalg.norm(accel) < 1e-6:
                continue
            frame, base = imu.header.frame_id, self.link.names.base_frame
            if frame and frame != base:  # through tf, where it is known
                placed = self.link.transforms.lookup(base, frame, seconds_of(imu.header))
                if placed is None:
                    continue
                accel = placed.rotation @ accel
            self.gravity = gravity_of(self.attitude.update(accel))

    def tick(self) -> None:
        if self.link.imu is not None:
            self._take_imu()
        from .ros2 import joint_state_problem, odometry_problem, scan_problem

        if self.link.odom is not None:
            taken = _valid(self.link.odom.take(N=4000))
            for odometry in self._checked(taken, "odom", odometry_problem):
                self.pose = pose_of(odometry)  # the newest: where the robot is now
                self.odometry.append((seconds_of(odometry.header), full_pose_of(odometry)))
            if self.odometry:
                newest = self.odometry[-1][0]
                self.odometry = [o for o in self.odometry if o[0] >= newest - 30.0]
        n = self.mount.n_joints

        def js_problem(js):
            return joint_state_problem(js, n, self.joint_names)

        taken = _valid(self.link.joint_states.take(N=4000))
        for js in self._checked(taken, "joint_states", js_problem):
            self.joints.append((seconds_of(js.header), self._positions(js)))
        now = time.monotonic()
        taken = _valid(self.link.scan.take(N=4000))
        self.waiting += [(now, scan) for scan in self._checked(taken, "scan", scan_problem)]
        while self.waiting:
            arrival, scan = self.waiting[0]
            stamp = seconds_of(scan.header)
            newest = self.joints[-1][0] if self.joints else -np.inf
            if newest < stamp - 1e-9 and now - arrival < self.gap_s:
                break  # its joint state may still be on its way
            self.waiting.pop(0)
            positions = self._joints_at(stamp)
            if positions is None:
                continue  # no joint state at or before it: the scan's pose is unknown
            meta = (scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max)
            if self.scans and (self._turned(positions) or meta != self.meta):
                self._emit()  # a turn, or a scanner whose beams changed: a sweep ends
            self.meta = meta
            self.scans.append((stamp, np.asarray(scan.ranges, np.float32), positions))
            self.last_arrival = arrival
        idle = time.monotonic() - self.last_arrival
        if self.scans and not self.waiting and idle >= self.gap_s:
            self._emit()

    def _positions(self, js) -> np.ndarray:
        names = list(js.name)
        if all(n in names for n in self.joint_names):
            return np.array([js.position[names.index(n)] for n in self.joint_names])
        return np.asarray(js.position[: self.mount.n_joints], np.float64)

    def _joints_at(self, stamp: float):
        before = [p for t, p in self.joints if t <= stamp + 1e-9]
        if not before:
            return None
        self.joints = self.joints[len(before) - 1 :]  # older ones are not needed again
        return before[-1]

    def _turned(self, positions) -> bool:
        if len(self.scans) < 2:
            return False
        a, b = self.scans[-2][2][-1], self.scans[-1][2][-1]
        step = positions[-1] - b
        return (b - a) * step < 0

    def _emit(self) -> None:
        scans, self.scans = self.scans, []
        angle_min, inc, rmin, rmax = self.meta
        beams = min(len(r) for _, r, _ in scans)
        sweep = Sweep(
            ranges=np.stack([r[:beams] for _, r, _ in scans]),
            angle_min=float(angle_min),
            angle_increment=float(inc),
            mount=self.mount,
            joints=np.stack([p for _, _, p in scans]),
            range_min=float(rmin),
            range_max=float(rmax),
            stamps=np.array([t for t, _, _ in scans]),
            source="rt/scan",
            poses=self._poses_at(np.array([t for t, _, _ in scans])),
            gravity=self.gravity,
        )
        self.count += 1
        self.publish(DirectedScanResult(self.count, sweep, self.pose))

    def _poses_at(self, stamps: np.ndarray):
        """The robot's pose at each scan, where the odometry covers them (50 ms either side
        allowed: odometry at 20 Hz or faster); None where it does not."""
        from ..trajectory import Trajectory

        if len(self.odometry) < 2:
            return None
        trajectory = Trajectory(
            [t for t, _ in self.odometry], [p for _, p in self.odometry], slack=0.05
        )
        if not trajectory.covers(stamps).all():
            return None
        return trajectory.at(stamps)


class Ros2CloudSource(Module):
    """A LiDAR's ``sensor_msgs/PointCloud2`` from the link's cloud topic, each cloud a
    :class:`DirectedScanResult` for obstacle detection, as Patchwork++'s ROS 2 node takes
    clouds for ground.

    Where tf gives ``base <- cloud frame`` (``/tf``, ``/tf_static``), the cloud is placed in
    the base frame with the sensor where tf says and its height above the base frame's
    ground as the sensor height; else it is classified in its own frame, the height
    estimated from the data. The pose is ``odom <- base`` from tf at the cloud's stamp, else
    the newest ``rt/odom``. A cloud that cannot be read is counted and said once per
    ``warn_every_s`` (rate-limited), never raised."""

    tick_s = 0.002  # a cloud waits at most this long before it is taken

    def __init__(self, link: Ros2Link, *, warn_every_s: float = 10.0):
        super().__init__("ros2 clouds in")
        self.link, self.names, self.warn_every_s = link, link.names, warn_every_s
        self.count = 0  # clouds handed on
        self.refused = Refusals(warn_every_s)  # clouds and odometry that cannot be used
        self.empty = 0  # clouds with no finite point
        self.pose = (0.0, 0.0, 0.0)  # the newest rt/odom, where tf has no odom -> base

    def tick(self) -> None:
        link = self.link
        _take_tf(link)
        if link.odom is not None:
            from .ros2 import odometry_problem

            for odometry in _valid(link.odom.take(N=1000)):
                why = odometry_problem(odometry)
                if why is not None:
                    self.refused.add(self.names.odom, why)
                    continue
                self.pose = pose_of(odometry)
        for msg in take_clouds(link.clouds, 10):
            self._hand_on(msg, time.monotonic())

    def _hand_on(self, msg, received: float) -> None:
        from ..cloud_msg import CloudRejected, decode_cloud

        topic = self.names.cloud
        try:
            cloud = decode_cloud(msg, source=topic)
        except CloudRejected as exc:
            self.refused.add(topic, str(exc), "clouds")
            return
        if len(cloud) == 0:
            self.empty += 1
            return
        stamp = seconds_of(msg.header)
        frame = msg.header.frame_id or self.names.base_frame
        base = self.link.transforms.lookup(self.names.base_frame, frame, stamp)
        sensor = height = None
        if base is not None:  # placed in the base frame: the sensor where tf says
            cloud = replace(cloud, points=base.apply(cloud.points))
            sensor = tuple(float(v) for v in base.translation)
            height, frame = sensor[2], self.names.base_frame
        odom = self.link.transforms.lookup(self.names.odom_frame, self.names.base_frame, stamp)
        pose = self.pose if odom is None else (*odom.translation[:2], odom.yaw)
        self.count += 1
        self.publish(
            DirectedScanResult(
                self.count,
                cloud,
                tuple(float(v) for v in pose),
                frame=frame,
                stamp=stamp,
                sensor=sensor,
                sensor_height=height,
                received=received,
            )
        )

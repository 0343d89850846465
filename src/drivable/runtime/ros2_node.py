"""drivable as a ROS 2 node (``drivable run --ros2``): an rclpy node in the user's own
middleware (whatever ``RMW_IMPLEMENTATION`` says: Fast DDS, Cyclone, Zenoh), named
``drivable``, in the ROS graph with its publishers and subscriptions, taking ``--ros-args``
(``-r __node:=``, ``-r __ns:=``, topic remapping, ``-p``, ``--params-file``) as every ROS 2
node does.

The link has the same writers and readers as the Cyclone one
(:class:`~drivable.runtime.ros2.Ros2Link`), so that the modules do not know which they
talk to. Messages are made as before and handed to rclpy as their CDR bytes (XCDR1, the
serialised form ``rmw`` itself uses): a 2 MB cloud is one block, never a Python list of
bytes. Topic names are relative where drivable's defaults are used (``map``,
``drivable/points``), so that a namespace applies to them (not ``/tf``, ``/tf_static`` and
``/diagnostics``, global in ROS 2); a name the user gave keeps its slash. ``/tf`` and
``/tf_static`` stay on Cyclone DDS where ROS 2's wheels lack ``tf2_msgs`` (PyPI has none):
the docs say so, and so does the start-up line.

QoS as REP 2003 and ROS 2 set them: the map reliable and transient local (depth 1), the
clouds and the local grid reliable and volatile (SystemDefaultsQoS, depth 10 and 1), the
robot's sensor topics taken with SensorDataQoS (best effort), ``/tf_static`` transient
local."""

from __future__ import annotations

import collections
import contextlib
import importlib
import os
import threading

from ..errors import InputError
from .ros2 import Ros2Link, ros_types
from .spec import Ros2Names

NODE_NAME = "drivable"
ROS_ARGS: list[str] = []  # what followed --ros-args on the command line (drivable.cli.main)
_LINK_ATTRS = (
    "points", "obstacles", "ground", "map", "local_grid", "diagnostics", "tf", "tf_static",
    "scan_out", "joints_out", "scan", "joint_states", "odom", "imu", "tf_in", "tf_static_in",
    "clouds",
)  # fmt: skip

# the message package of each topic key (the ROS 2 type's package and name)
TYPES = {
    "points": ("sensor_msgs", "PointCloud2"),
    "obstacles": ("sensor_msgs", "PointCloud2"),
    "ground": ("sensor_msgs", "PointCloud2"),
    "map": ("nav_msgs", "OccupancyGrid"),
    "local_grid": ("nav_msgs", "OccupancyGrid"),
    "diagnostics": ("diagnostic_msgs", "DiagnosticArray"),
    "tf": ("tf2_msgs", "TFMessage"),
    "tf_static": ("tf2_msgs", "TFMessage"),
    "scan": ("sensor_msgs", "LaserScan"),
    "joint_states": ("sensor_msgs", "JointState"),
    "odom": ("nav_msgs", "Odometry"),
    "imu": ("sensor_msgs", "Imu"),
    "cloud": ("sensor_msgs", "PointCloud2"),
}


def rclpy_available() -> bool:
    """Whether ROS 2's Python client library imports here."""
    try:
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True


def message_type(key: str):
    """The rclpy message class of a topic key, or None where its package is missing."""
    package, name = TYPES[key]
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        return None


GLOBAL = ("tf", "tf_static", "diagnostics")  # absolute in ROS 2 (tf2, diagnostic_updater)


def ros_name(names: Ros2Names, key: str) -> str:
    """The name the node uses for a topic: drivable's default made relative (``/map`` ->
    ``map``), so that ``-r __ns:=/robot1`` puts it under ``/robot1``, except ``/tf``,
    ``/tf_static`` and ``/diagnostics``, which stay global as tf2 and the diagnostic
    aggregator have them; a name given by the user as it is."""
    name = getattr(names, key)
    default = name == getattr(Ros2Names(), key)
    return name.lstrip("/") if default and key not in GLOBAL else name


class _Publisher:
    """An rclpy publisher with the Cyclone writer's ``write``: a message struct in, its CDR
    bytes out."""

    def __init__(self, publisher):
        self.publisher = publisher

    def write(self, message) -> None:
        self.publisher.publish(message.serialize(use_version_2=False))

    def write_serialized(self, data: bytes) -> None:
        self.publisher.publish(data)

    def wait_for_acks(self, timeout_s: float) -> None:
        from rclpy.duration import Duration

        self.publisher.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))


class _Subscription:
    """An rclpy subscription taken raw into a bounded queue, with the Cyclone reader's
    ``take(N=...)``: the newest ``depth`` messages, as the reader's KeepLast history."""

    def __init__(self, node, kind, struct, name: str, qos, depth: int):
        self.struct = struct
        self.queue: collections.deque = collections.deque(maxlen=depth)

        def take(data: bytes) -> None:  # rclpy reads a callback's signature: not a builtin
            self.queue.append(data)

        self.subscription = node.create_subscription(kind, name, take, qos, raw=True)

    def take_serialized(self, n: int) -> list:
        out = []
        while self.queue and len(out) < n:
            out.append(self.queue.popleft())
        return out

    def take(self, N: int = 1) -> list:  # the Cyclone reader's keyword
        return [self.struct.deserialize(data) for data in self.take_serialized(N)]


FASTDDS_PROFILE_VARS = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")


READER = """    <data_reader profile_name="{topic}">
      <unicastLocatorList>
        <locator>
          <udpv4>
            <address>0.0.0.0</address>
          </udpv4>
        </locator>
      </unicastLocatorList>
    </data_reader>
"""


def use_fastdds_profile(large_inputs: tuple[str, ...] = ()) -> str | None:
    """On Fast DDS (``RMW_IMPLEMENTATION`` unset or ``rmw_fastrtps_*``), drivable's own
    profile (``fastdds_profile.xml``, beside this module: why, in its text), with a reader
    profile for each topic of ``large_inputs`` (a LiDAR's clouds), where the user has none;
    returns the profile file written (``FASTDDS_DEFAULT_PROFILES_FILE`` points at it until
    the node's participant has read it: this process only), ``"user"`` (theirs kept) or None
    (another RMW, or ``DRIVABLE_FASTDDS_PROFILE=off``)."""
    import tempfile
    from pathlib import Path
    from xml.sax.saxutils import quoteattr

    rmw = os.environ.get("RMW_IMPLEMENTATION", "").strip()
    if rmw and not rmw.startswith("rmw_fastrtps"):
        return None
    if os.environ.get("DRIVABLE_FASTDDS_PROFILE", "").strip().lower() == "off":
        return None
    if any(os.environ.get(v) for v in FASTDDS_PROFILE_VARS):
        return "user"
    text = Path(__file__).with_name("fastdds_profile.xml").read_text(encoding="utf-8")
    readers = "".join(
        READER.replace('"{topic}"', quoteattr(t if t.startswith("/") else "/" + t))
        for t in large_inputs
    )
    marker = "    <!-- READERS: a data_reader profile per large input topic, made at start -->\n"
    fd, path = tempfile.mkstemp(prefix="drivable-fastdds-", suffix=".xml")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text.replace(marker, readers))
    os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = path
    return path


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """``argv`` without its ROS arguments, and those: from ``--ros-args`` to a ``--`` or the
    end, as ``rcl`` reads them (several ``--ros-args`` blocks allowed)."""
    own, ros = [], []
    inside = False
    for arg in argv:
        if arg == "--ros-args":
            inside = True
            ros.append(arg)
        elif inside and arg == "--":
            inside = False
            ros.append(arg)
        elif inside:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


class RclpyLink:
    """One rclpy node (its own context, spun on a thread of its own) with the writers and
    readers of :class:`~drivable.runtime.ros2.Ros2Link`; see the module's text."""

    def __init__(
        self,
        names: Ros2Names | None = None,
        *,
        subscribe: bool = False,
        laser: bool = False,
        imu: bool = False,
        ros_args: tuple[str, ...] = (),
    ):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import (
            DurabilityPolicy,
            HistoryPolicy,
            QoSProfile,
            ReliabilityPolicy,
            qos_profile_sensor_data,
        )
        from rclpy.signals import SignalHandlerOptions

        from ..tf import TransformBuffer

        T = ros_types()
        names = names or Ros2Names()
        self.names = names
        self.transforms = TransformBuffer()
        self.profile = use_fastdds_profile((names.cloud,) if names.cloud else ())
        self.context = rclpy.Context()
        try:
            rclpy.init(
                args=["drivable", *ros_args],
                context=self.context,
                signal_handler_options=SignalHandlerOptions.NO,  # drivable stops itself
            )
            self.node = Node(NODE_NAME, context=self.context)
        except Exception as exc:  # a bad --ros-args, an RMW that does not load
            raise InputError("--ros-args", f"ROS 2 did not start ({exc})") from None
        finally:
            if self.profile not in (None, "user"):  # read as the participant started: ours only
                os.environ.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
                with contextlib.suppress(OSError):
                    os.unlink(self.profile)
        node = self.node

        def qos(reliable: bool, latched: bool, depth: int) -> QoSProfile:
            return QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=depth,
                reliability=ReliabilityPolicy.RELIABLE
                if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if latched
                else DurabilityPolicy.VOLATILE,
            )

        self.missing: list[str] = []  # topic keys kept on Cyclone: no message package here

        def publisher(key, profile):
            kind = message_type(key)
            if kind is None:
                self.missing.append(key)
                return None
            return _Publisher(node.create_publisher(kind, ros_name(names, key), profile))

        def subscription(key, struct, profile, depth=4000):
            kind = message_type(key)
            if kind is None:
                self.missing.append(key)
                return None
            return _Subscription(node, kind, struct, ros_name(names, key), profile, depth)

        stream = qos(True, False, 10)  # SystemDefaultsQoS: what REP 2003 asks of a producer
        self.points = publisher("points", stream)
        self.obstacles = publisher("obstacles", stream)
        self.ground = publisher("ground", stream)
        self.map = publisher("map", qos(True, True, 1))
        self.local_grid = publisher("local_grid", qos(True, False, 1))
        self.diagnostics = publisher("diagnostics", stream)
        self.tf = publisher("tf", qos(True, False, 100))
        self.tf_static = publisher("tf_static", qos(True, True, 100))
        self.scan_out = self.joints_out = None
        self.scan = self.joint_states = self.odom = self.clouds = self.imu = None
        self.tf_in = self.tf_static_in = None
        if laser and not subscribe:  # our own laser, shared as a driver publishes it
            self.scan_out = publisher("scan", stream)
            self.joints_out = publisher("joint_states", stream)
        sensor = qos_profile_sensor_data  # best effort: matches any sensor driver
        if subscribe:
            self.scan = subscription("scan", T.LaserScan, sensor)
            self.joint_states = subscription("joint_states", T.JointState, sensor)
        if imu:
            self.imu = subscription("imu", T.Imu, sensor)
        if subscribe or names.cloud:
            self.odom = subscription("odom", T.Odometry, sensor)
            self.tf_in = subscription("tf", T.TFMessage, sensor)
            self.tf_static_in = subscription("tf_static", T.TFMessage, qos(True, True, 100))
        if names.cloud:
            self.clouds = subscription("cloud", T.PointCloud2, sensor, depth=10)
        self.missing = sorted(set(self.missing))
        # the topics rclpy cannot carry here on Cyclone DDS, under the same names and QoS
        self.dds = None
        if self.missing:
            self.dds = Ros2Link(
                names, subscribe=subscribe, laser=laser, imu=imu, only=frozenset(self.missing)
            )
            for attr in _LINK_ATTRS:  # the Cyclone link made only the missing ones
                if getattr(self, attr) is None and getattr(self.dds, attr, None) is not None:
                    setattr(self, attr, getattr(self.dds, attr))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(node)
        self.spinner = threading.Thread(target=self._spin, name="rclpy", daemon=True)
        self.spinner.start()

    def bind_robot(self, spec, live=None) -> None:
        """The robot-file keys as this node's parameters, at ``spec``'s values: read-only
        but for ``live`` (``{"map.decay_s": setter}``), see
        :mod:`~drivable.runtime.robot_params`."""
        from .robot_params import RobotParameters

        self.robot_parameters = RobotParameters(self.node, spec, live)

    def bind_config(self, target, config) -> None:
        """The classifier's settings as this node's parameters (see
        :mod:`~drivable.runtime.ros2_params`): ``target.config`` is set from them now and
        at every accepted ``ros2 param set``."""
        from .ros2_params import ConfigParameters

        self.parameters = ConfigParameters(self.node, config, target)

    @property
    def node_name(self) -> str:
        """The node's full name, as ``ros2 node list`` shows it."""
        ns = self.node.get_namespace().rstrip("/")
        return f"{ns}/{self.node.get_name()}"

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, Exception):  # shut down under it: the run ends
            return

    def describe(self) -> str:
        """One line for the start-up: the node, its middleware, what stays on Cyclone."""
        rmw = os.environ.get("RMW_IMPLEMENTATION") or "the default RMW"
        line = f"ROS 2 node {self.node_name} on {rmw}"
        if self.profile == "user":
            line += (
                "; your Fast DDS profile in use (large clouds need a shared-memory segment "
                "of several MB and a UDP receive buffer of 4 MB or more: see the ROS 2 docs)"
            )
        if self.missing:
            topics = ", ".join(getattr(self.names, k) for k in self.missing)
            line += f"; {topics} on Cyclone DDS (no message package for them here)"
        return line

    def flush(self, timeout: float) -> None:
        """Until the subscribers have what was written (reliable), at most ``timeout`` s;
        then the node is shut down."""
        for w in (self.points, self.obstacles, self.ground, self.map, self.diagnostics):
            if isinstance(w, _Publisher):
                with contextlib.suppress(Exception):
                    w.wait_for_acks(timeout)
        if self.dds is not None:
            self.dds.flush(timeout)
        self.close()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.executor.shutdown(timeout_sec=1.0)
        with contextlib.suppress(Exception):
            self.node.destroy_node()
        with contextlib.suppress(Exception):
            self.context.try_shutdown()
        self.spinner.join(timeout=2.0)


def open_link(names: Ros2Names, *, node: bool, ros_args=(), **kw):
    """The ROS 2 link: an rclpy node where ``node`` is asked for and rclpy imports, else the
    Cyclone DDS link (``node`` asked for without rclpy: said by the caller)."""
    if node and rclpy_available():
        return RclpyLink(names, ros_args=tuple(ros_args), **kw)
    if ros_args:
        raise InputError("--ros-args", "needs ROS 2's rclpy (pip install ros-rclpy ...): not found")
    return Ros2Link(names, **kw)

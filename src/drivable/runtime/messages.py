"""The runtime's messages (thesis appendix A.1): typed dataclasses a module publishes and the
dispatcher routes. ``REQUEST`` messages are never dropped; sensor data keeps the newest."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Message:
    REQUEST = False  # requests wait in a queue of their own, never dropped


@dataclass(frozen=True)
class DirectedScanRequest(Message):
    """``GetLaserscanDirectedM``: a list of joint-angle tuples (deg, chain order); one scan
    for each comes back."""

    REQUEST = True
    angles_deg: np.ndarray
    request_id: int = 0


@dataclass(frozen=True)
class DirectedScanResult(Message):
    """``LaserscanDirectedM``: the angle tuples and their scans, as one sweep; or a LiDAR's
    cloud, placed in ``frame`` with the sensor at ``sensor`` and ``sensor_height`` above the
    ground (each None where not known; ``frame`` None: our own laser's).

    Every tuple of the request is answered: ``scan_of[i]`` is the sweep's scan for tuple i
    (-1: none), and ``notes`` names each tuple merged (under the servos' dead band) or
    skipped (out of a joint's reach), and why. ``levelled_deg``: the joint angles the plan
    was turned by to level the scan plane first (thesis A.1.2), where it was."""

    request_id: int
    sweep: object  # drivable.sweep.Sweep, or a drivable.types.Cloud
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: str | None = None
    stamp: float | None = None  # the data's own time (ROS time, s), where it has one
    sensor: tuple[float, float, float] | None = None
    sensor_height: float | None = None
    received: float = 0.0  # time.monotonic() when it came in (the latency's start)
    scan_of: np.ndarray | None = None
    notes: tuple[tuple[int, str], ...] = ()
    levelled_deg: tuple[float, ...] | None = None


@dataclass(frozen=True)
class LevelLaser(Message):
    """Hold the scan plane level (thesis A.1.2, Lageausgleich): the laser scanner turns its
    joints so that the laser's axis stands along the filtered attitude reading."""

    REQUEST = True
    request_id: int = 0


@dataclass(frozen=True)
class LaserLevelled(Message):
    """The joints' angles (deg, chain order) the laser now holds; None (with ``reason``)
    where it could not level."""

    request_id: int
    angles_deg: tuple[float, ...] | None
    reason: str = ""


@dataclass(frozen=True)
class LaserScan(Message):
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    stamp: float


@dataclass(frozen=True)
class JointState(Message):
    positions_rad: np.ndarray
    stamp: float


@dataclass(frozen=True)
class Acceleration(Message):
    """The attitude sensor: an accelerometer reading in the robot's frame (any unit: its
    direction is what counts; at rest it points up)."""

    accel: tuple[float, float, float]
    stamp: float = 0.0


@dataclass(frozen=True)
class Pose(Message):
    """The robot in the odometry frame: x, y (m), yaw (rad)."""

    x: float
    y: float
    yaw: float
    stamp: float = 0.0


@dataclass(frozen=True)
class LabelledCloud(Message):
    """One classified sweep: the pipeline's result, its pose, and the time per stage."""

    request_id: int
    result: object  # drivable.pipeline.Result
    pose: tuple[float, float, float]
    timings: dict = field(default_factory=dict)  # seconds per stage
    seconds: float = 0.0  # the classification's wall time
    sensor_height: float | None = None  # the cloud frame's height above base_link, m
    frame: str | None = None  # the cloud's frame (None: our own laser's, drivable_laser)
    stamp: float | None = None  # the input's own time (ROS time, s)
    received: float = 0.0  # time.monotonic() when the input came in


@dataclass(frozen=True)
class OccupancyGrid(Message):
    """The fused map: labels (drivable / obstacle / unknown), its origin and cell size, and
    its graded cost (0-100, -1 unknown; :meth:`drivable.maps.LogOddsMap.cost`) where made."""

    labels: np.ndarray
    origin: tuple[float, float]
    resolution: float
    sweeps: int
    cost: np.ndarray | None = None
    last_seen: np.ndarray | None = None  # time.monotonic() each cell was last seen (-inf never)


@dataclass(frozen=True)
class SaveMap(Message):
    """Write the map's files now (the outputs module answers with :class:`MapSaved`)."""

    REQUEST = True


@dataclass(frozen=True)
class MapSaved(Message):
    path: str


@dataclass(frozen=True)
class RequestFailed(Message):
    """A request that its module could not carry out (it raised, or its device failed):
    every request is answered, never with silence. The requester decides whether to ask
    again."""

    request: Message
    module: str
    error: str
    device: str | None = None  # the device at fault, where one was


@dataclass(frozen=True)
class DeviceStatus(Message):
    """A device's state (the laser, the servo board): ``up``, ``recovering`` or ``gone``,
    with the seconds it has been down and the counts of retries and reconnects."""

    device: str
    state: str
    down_s: float = 0.0
    retries: int = 0
    reconnects: int = 0
    error: str = ""
    late: int = 0  # replies that came after the timeout and were used

"""A whole robot on the bus: devices, the four modules, and a clean stop."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .bus import Dispatcher
from .modules import LaserScannerModule, MapModule, ObstacleDetectionModule, OutputModule


@dataclass
class Robot:
    dispatcher: Dispatcher
    detection: ObstacleDetectionModule
    map: MapModule
    outputs: OutputModule
    closers: list = field(default_factory=list)
    link: object = None  # the ROS 2 link, where there is one

    def run(self, sweeps: int | None, timeout: float | None = None) -> int:
        """Until ``sweeps`` are in the map (None: until Ctrl-C / SIGTERM), then stop: the map
        and the sweeps are written first. Returns the sweeps mapped."""
        self.dispatcher.start()
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while sweeps is None or self.map.sweeps < sweeps:
                if deadline is not None and time.monotonic() > deadline:
                    break
                if self.dispatcher.failures:
                    break
                time.sleep(0.02)
            # the last sweep's messages reach every module before they stop
            drain = time.monotonic() + 10.0
            while any(len(m.inbox) for m in self.dispatcher.modules) and time.monotonic() < drain:
                time.sleep(0.01)
        finally:
            self.dispatcher.stop(1.0)
            if self.link is not None:
                self.link.flush(1.0)
            for close in self.closers:
                with contextlib.suppress(Exception):
                    close()
        return self.map.sweeps


def simulated_robot(
    scene: str,
    out: Path,
    *,
    plan: str = "nod",
    scans: int | None = None,
    method: str = "fused",
    resolution: float = 0.1,
    sweeps: int | None = None,
    seed: int = 0,
    sensor_height: float = 0.45,
    laser_turn: float = 0.1,
    progress=None,
    dds: bool = False,
) -> Robot:
    """The robot against the simulated sensor head in ``scene``: the drivers talk to it over
    its ptys as they would to the hardware."""
    from ..devices.record import simulated_rig
    from ..devices.scip import Urg
    from ..devices.servo import DrivableBoard, ServoJoint
    from ..sim.scanner import scan_plan
    from ..sim.servo import ROLL_SERVO, TILT_SERVO

    rig = simulated_rig(scene, seed=seed, sensor_height=sensor_height, scan_period=laser_turn)
    urg = Urg.open(rig.laser.path, timeout=max(1.0, 3 * laser_turn))
    urg.start()
    board = DrivableBoard.open(rig.board.path)
    joints = [ServoJoint(board, 0, ROLL_SERVO), ServoJoint(board, 1, TILT_SERVO)]
    dispatcher = Dispatcher()
    dispatcher.add(LaserScannerModule(urg, joints, rig.mount))
    detection = dispatcher.add(
        ObstacleDetectionModule(scan_plan(plan, scans), method=method, sweeps=sweeps)
    )
    world = dispatcher.add(MapModule(resolution))
    outputs = dispatcher.add(OutputModule(out, world, progress))
    robot = Robot(dispatcher, detection, world, outputs, [urg.close, board.close, rig.close])
    if dds:
        _add_ros2_out(robot)
    return robot


def ros2_robot(
    out: Path,
    *,
    mount,
    method: str = "fused",
    resolution: float = 0.1,
    sweeps: int | None = None,
    progress=None,
    dds: bool = True,
    gap_s: float = 0.5,
) -> Robot:
    """The robot on a ROS 2 robot's own laser: sweeps from ``rt/scan`` and
    ``rt/joint_states`` (see :class:`~drivable.runtime.ros2_modules.Ros2SweepSource`)."""
    from .ros2 import Ros2Link
    from .ros2_modules import Ros2SweepSource

    link = Ros2Link(subscribe=True)
    dispatcher = Dispatcher()
    dispatcher.add(Ros2SweepSource(link, mount, gap_s=gap_s))
    detection = dispatcher.add(
        ObstacleDetectionModule(np.zeros((2, mount.n_joints)), method=method, sweeps=sweeps)
    )
    world = dispatcher.add(MapModule(resolution))
    outputs = dispatcher.add(OutputModule(out, world, progress))
    robot = Robot(dispatcher, detection, world, outputs, [])
    robot.link = link
    if dds:
        _add_ros2_out(robot, link)
    return robot


def _add_ros2_out(robot: Robot, link=None) -> None:
    from .ros2 import Ros2Link
    from .ros2_modules import Ros2PublisherModule

    link = link or Ros2Link()
    robot.link = link
    robot.dispatcher.add(Ros2PublisherModule(link))

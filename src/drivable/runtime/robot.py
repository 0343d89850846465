"""A whole robot on the bus: devices, the four modules, and a clean stop."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path

from .bus import Dispatcher
from .modules import LaserScannerModule, MapModule, ObstacleDetectionModule, OutputModule


@dataclass
class Robot:
    dispatcher: Dispatcher
    detection: ObstacleDetectionModule
    map: MapModule
    outputs: OutputModule
    closers: list = field(default_factory=list)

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
            # the last sweep's result reaches the outputs before they are written
            while len(self.outputs.inbox) or len(self.map.inbox):
                time.sleep(0.01)
        finally:
            self.dispatcher.stop(1.0)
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
    return Robot(dispatcher, detection, world, outputs, [urg.close, board.close, rig.close])

"""A whole robot on the bus: devices, the four modules, and a clean stop."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..hardware import THESIS_SENSOR_HEIGHT
from .bus import Dispatcher
from .modules import (
    HealthModule,
    LaserScannerModule,
    MapModule,
    ObstacleDetectionModule,
    OutputModule,
)


@dataclass
class Robot:
    dispatcher: Dispatcher
    detection: ObstacleDetectionModule
    map: MapModule
    outputs: OutputModule
    closers: list = field(default_factory=list)
    link: object = None  # the ROS 2 link, where there is one
    view: object = None  # the Foxglove server, where there is one
    saved: bool = False  # every sweep and the map on disk at the stop
    health: HealthModule | None = None
    rig: object = None  # the simulated head, where the robot runs against it

    def run(self, sweeps: int | None, timeout: float | None = None) -> int:
        """Until ``sweeps`` are in the map (None: until Ctrl-C / SIGTERM), then stop: what is
        not on disk yet is written (``saved`` says whether all of it landed). Returns the
        sweeps mapped."""
        self.dispatcher.start()
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while sweeps is None or self.map.sweeps < sweeps:
                if deadline is not None and time.monotonic() > deadline:
                    break
                if self.dispatcher.failures or self.stopped_by is not None:
                    break
                time.sleep(0.02)
            # the last sweep's messages reach every module before they stop
            drain = time.monotonic() + 10.0
            while any(len(m.inbox) for m in self.dispatcher.modules) and time.monotonic() < drain:
                time.sleep(0.01)
        finally:
            self.dispatcher.stop(1.0)
            # the last writes on this thread: a daemon thread would die with the process
            self.saved = self.outputs.finish()
            if self.link is not None:
                self.link.flush(1.0)
            for close in self.closers:
                with contextlib.suppress(Exception):
                    close()
        return self.map.sweeps

    @property
    def stopped_by(self) -> str | None:
        """Why the robot stopped on its own: a device gone past its timeout, or the
        directed scans failing past the retries' limit; None while neither."""
        if self.health is not None and self.health.gone is not None:
            g = self.health.gone
            return f"{g.device}: gone for {g.down_s:.1f} s ({g.error})"
        if self.detection.gave_up is not None:
            return self.detection.gave_up
        return None


def assemble_robot(
    out: Path,
    source,
    *,
    plan_deg,
    method: str = "fused",
    resolution: float = 0.1,
    sweeps: int | None = None,
    progress=None,
    dds: bool = False,
    foxglove_port: int | None = None,
    record: Path | None = None,
    replace_record: bool = False,
    closers=(),
    link=None,
    config=None,
    save_every: int = 1,
    keep_sweeps: int | None = None,
) -> Robot:
    """The modules around a source of sweeps (the laser-scanner module, or the ROS 2 input):
    obstacle detection, the map, the outputs, and where asked ROS 2 out and the live view."""
    dispatcher = Dispatcher()
    dispatcher.add(source)
    detection = dispatcher.add(
        ObstacleDetectionModule(plan_deg, method=method, config=config, sweeps=sweeps)
    )
    world = dispatcher.add(MapModule(resolution))
    outputs = dispatcher.add(OutputModule(out, world, progress, save_every, keep_sweeps))
    robot = Robot(dispatcher, detection, world, outputs, list(closers))
    robot.health = dispatcher.add(HealthModule(progress))
    if dds or link is not None:
        from .ros2 import Ros2Link
        from .ros2_modules import Ros2PublisherModule

        # our own laser (not a ROS 2 robot's): its scans shared on rt/scan, rt/joint_states
        robot.link = link or Ros2Link(laser=isinstance(source, LaserScannerModule))
        if dds:
            dispatcher.add(Ros2PublisherModule(robot.link))
    if foxglove_port is not None or record is not None:
        from .foxglove_view import FoxgloveModule

        robot.view = dispatcher.add(
            FoxgloveModule(
                8765 if foxglove_port is None else foxglove_port,
                mcap=record,
                replace=replace_record,
            )
        )
    return robot


def simulated_robot(
    scene: str,
    out: Path,
    *,
    seed=0,
    sensor_height=THESIS_SENSOR_HEIGHT,
    laser_turn=0.1,
    faults=None,
    **kw,
):
    """The robot against the simulated sensor head in ``scene``: the drivers talk to it over
    its ptys as they would to the hardware; ``faults``
    (:class:`~drivable.sim.faults.Faults`) injected where given."""
    from ..sim.rig import simulated_rig

    rig = simulated_rig(
        scene, seed=seed, sensor_height=sensor_height, scan_period=laser_turn, faults=faults
    )
    try:
        robot = device_robot(
            out,
            rig.laser.path,
            rig.board.path,
            mount=rig.mount,
            timeout=max(1.0, 3 * laser_turn),
            **kw,
        )
    except BaseException:
        rig.close()
        raise
    robot.closers.append(rig.close)
    robot.rig = rig
    return robot


def device_robot(
    out: Path,
    laser: str,
    servo: str,
    *,
    mount,
    plan: str = "nod",
    scans: int | None = None,
    calibrations=None,
    timeout: float = 1.0,
    baudrate: int = 115200,
    device_timeout: float = 10.0,
    **kw,
) -> Robot:
    """The robot on a URG-04LX at ``laser`` and a servo controller ``servo`` (PORT[:KIND]),
    roll on channel 0 and tilt on 1, each joint through its ``calib.json`` where given."""
    from ..devices.scip import Urg
    from ..devices.servo import open_controller, roll_tilt_joints
    from ..hardware import scan_plan

    urg = Urg.open(laser, baudrate=baudrate, timeout=timeout)
    urg.late_s = timeout  # a scan's reply that comes late, but whole, is still used
    closers = [lambda: urg.close()]  # the port it holds then, after any reopening
    try:
        urg.start()
        controller = open_controller(servo, baudrate=baudrate, timeout=timeout)
        closers.append(lambda: controller.close())
        source = LaserScannerModule(
            urg, roll_tilt_joints(controller, calibrations), mount, device_timeout=device_timeout
        )
        return assemble_robot(out, source, plan_deg=scan_plan(plan, scans), closers=closers, **kw)
    except BaseException:
        for close in closers:
            with contextlib.suppress(Exception):
                close()
        raise


def ros2_robot(out: Path, *, mount, gap_s: float = 0.5, dds: bool = True, **kw) -> Robot:
    """The robot on a ROS 2 robot's own laser: sweeps from ``rt/scan`` and
    ``rt/joint_states`` (see :class:`~drivable.runtime.ros2_modules.Ros2SweepSource`)."""
    from .ros2 import Ros2Link
    from .ros2_modules import Ros2SweepSource

    link = Ros2Link(subscribe=True)
    source = Ros2SweepSource(link, mount, gap_s=gap_s)
    return assemble_robot(
        out, source, plan_deg=np.zeros((2, mount.n_joints)), dds=dds, link=link, **kw
    )

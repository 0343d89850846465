"""The thesis' modules (appendix A.1.2-A.1.3) on the runtime's bus.

- :class:`LaserScannerModule` (``ActiveLaserscannerModule``): holds the laser and the servos,
  answers each :class:`DirectedScanRequest` with a :class:`DirectedScanResult`.
- :class:`ObstacleDetectionModule`: requests 3-D scans, classifies each sweep with the
  pipeline (the workers) and publishes the labelled cloud.
- :class:`MapModule`: the log-odds map in the odometry frame, rolling with the robot.
- :class:`OutputModule`: the files ``drivable map`` writes, on request and when stopping.
"""

from __future__ import annotations

import collections
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..grid import GridSpec
from ..labels import Label
from ..maps import LogOddsMap
from .bus import Module
from .messages import (
    Acceleration,
    DirectedScanRequest,
    DirectedScanResult,
    LabelledCloud,
    LaserLevelled,
    LevelLaser,
    MapSaved,
    OccupancyGrid,
    Pose,
    SaveMap,
)


class Stopped(Exception):
    """The dispatcher is stopping: a long directed scan ends early."""


class LaserScannerModule(Module):
    """Answers directed-scan requests; the attitude sensor's readings (:class:`Acceleration`)
    are filtered (thesis A.1.2) and each sweep records the gravity they give; a
    :class:`LevelLaser` request turns the joints so that the scan plane is level."""

    subscriptions = (DirectedScanRequest, Pose, Acceleration, LevelLaser)

    def __init__(self, urg, joints, mount, *, policy: str = "merge", gravity=None):
        from ..devices.directed import GravityFilter

        super().__init__("laser scanner")
        self.urg, self.joints, self.mount = urg, joints, mount
        self.policy, self.gravity = policy, gravity
        self.pose = (0.0, 0.0, 0.0)
        self.attitude = GravityFilter()

    def handle(self, message) -> None:
        from ..devices.directed import directed_sweep, gravity_of

        if isinstance(message, Pose):
            self.pose = (message.x, message.y, message.yaw)
            return
        if isinstance(message, Acceleration):
            self.gravity = gravity_of(self.attitude.update(message.accel))
            return
        if isinstance(message, LevelLaser):
            self.publish(self._level(message.request_id))
            return

        def progress(done, total):
            if self.stopping:
                raise Stopped

        pose = self.pose
        try:
            sweep, _ = directed_sweep(
                self.urg,
                self.joints,
                message.angles_deg,
                mount=self.mount,
                policy=self.policy,
                gravity=self.gravity,
                progress=progress,
            )
        except Stopped:
            return
        self.publish(DirectedScanResult(message.request_id, sweep, pose))

    def _level(self, request_id: int) -> LaserLevelled:
        from ..devices.directed import hold_joints, level_joints

        if self.attitude.value is None:
            return LaserLevelled(request_id, None, "no attitude reading yet")
        try:
            angles = level_joints(self.attitude.value, self.mount)
        except InputError as exc:  # a reading without a direction, or beyond the joints
            return LaserLevelled(request_id, None, str(exc))
        return LaserLevelled(request_id, hold_joints(self.joints, angles))


class ObstacleDetectionModule(Module):
    """Asks for a directed scan of ``plan_deg``, classifies what comes back, asks again; up to
    ``sweeps`` (None: for ever)."""

    subscriptions = (DirectedScanResult,)

    def __init__(self, plan_deg, *, method: str = "fused", config=None, sweeps: int | None = None):
        super().__init__("obstacle detection")
        self.plan_deg = np.asarray(plan_deg, float)
        self.method, self.config, self.sweeps = method, config, sweeps
        self.requested = 0
        self.done = 0

    def on_start(self) -> None:
        if self.restarts:  # the sweep it failed on is lost: ask for the next
            self.requested = self.done
        self._request()

    def _request(self) -> None:
        if self.sweeps is not None and self.requested >= self.sweeps:
            return
        self.requested += 1
        self.publish(DirectedScanRequest(self.plan_deg, self.requested))

    def handle(self, message: DirectedScanResult) -> None:
        from ..pipeline import classify

        self._request()  # the next sweep is taken while this one is classified
        t0 = time.perf_counter()
        result = classify(message.sweep, self.method, self.config)
        took = time.perf_counter() - t0
        self.done = message.request_id
        self.publish(
            LabelledCloud(
                message.request_id,
                result,
                message.pose,
                dict(result.seconds),
                took,
                getattr(message.sweep.mount, "sensor_height", None),
            )
        )


class MapModule(Module):
    """The log-odds map (:class:`~drivable.maps.LogOddsMap`) in the odometry frame: a square
    window of ``reach`` metres around the robot, moved (rolled) by whole cells when the robot
    comes within ``reach / 2`` of its edge; cells rolled in start unknown."""

    subscriptions = (LabelledCloud,)

    def __init__(self, resolution: float = 0.1, reach: float | None = None):
        super().__init__("map")
        self.resolution, self.reach = resolution, reach
        self.map: LogOddsMap | None = None
        self.sweeps = 0
        self.poses: list = []

    def handle(self, message: LabelledCloud) -> None:
        result, pose = message.result, np.asarray(message.pose, float)
        if self.map is None:
            reach = self.reach or result.config.grid.max_range + 0.5
            self.reach = reach
            self.map = LogOddsMap.covering(pose[None, :], reach, self.resolution)
        self._roll_to(pose)
        self.map.update(result.grid.labels, result.grid.spec, pose)
        self.sweeps += 1
        self.poses.append(pose)
        self.publish(
            OccupancyGrid(self.map.labels(), self.map.origin, self.map.resolution, self.sweeps)
        )

    def _roll_to(self, pose: np.ndarray) -> None:
        m = self.map
        ox, oy = m.origin
        h, w = m.shape
        centre = np.array([ox + w * m.resolution / 2, oy + h * m.resolution / 2])
        shift = pose[:2] - centre
        if np.all(np.abs(shift) <= self.reach / 2):
            return
        cells = np.round(shift / m.resolution).astype(int)  # (x, y)
        for arr in (m.logodds, m.observed):
            rolled = np.roll(arr, (-cells[1], -cells[0]), axis=(0, 1))
            # what wrapped round is new ground: unknown
            if cells[1] > 0:
                rolled[-cells[1] :, :] = 0
            elif cells[1] < 0:
                rolled[: -cells[1], :] = 0
            if cells[0] > 0:
                rolled[:, -cells[0] :] = 0
            elif cells[0] < 0:
                rolled[:, : -cells[0]] = 0
            arr[...] = rolled
        new_origin = (ox + cells[0] * m.resolution, oy + cells[1] * m.resolution)
        m.spec = GridSpec(new_origin, m.resolution, m.shape)


class OutputModule(Module):
    """Writes ``drivable map``'s files into ``out`` (the map, ``grid.npz``, ``classes.png``),
    the newest ``keep_sweeps`` sweeps as ``sweep_NNN.npz`` with their ``poses.txt``, on
    :class:`SaveMap`, every ``save_every`` sweeps, and when stopping.
    ``progress(line)`` gets a line per sweep."""

    subscriptions = (LabelledCloud, OccupancyGrid, SaveMap, DirectedScanResult)
    queue_size = 64  # every sweep must reach the disk

    def __init__(
        self,
        out: Path,
        map_module: MapModule,
        progress=None,
        save_every: int = 0,
        keep_sweeps: int = 50,
    ):
        super().__init__("outputs")
        self.out, self.map_module, self.progress = Path(out), map_module, progress
        self.save_every = save_every  # sweeps between saves while running (0: at the end)
        # the newest sweeps only: a robot running for hours must not fill its memory
        self.sweeps: collections.deque = collections.deque(maxlen=keep_sweeps)
        self.first_kept = 0
        self.t0 = time.monotonic()
        self.last_grid: OccupancyGrid | None = None

    def handle(self, message) -> None:
        if isinstance(message, DirectedScanResult):
            if len(self.sweeps) == self.sweeps.maxlen:
                self.first_kept += 1
            self.sweeps.append((message.sweep, message.pose))
        elif isinstance(message, LabelledCloud) and self.progress:
            stages = ", ".join(f"{k} {1000 * v:.0f} ms" for k, v in message.timings.items())
            self.progress(f"sweep {message.request_id}: {stages}")
        elif isinstance(message, OccupancyGrid):
            self.last_grid = message
            if self.save_every and message.sweeps % self.save_every == 0:
                self.save()
            known = float(np.mean(message.labels != Label.UNKNOWN)) if message.labels.size else 0.0
            if self.progress:
                self.progress(
                    f"map: {message.sweeps} sweeps, {message.labels.shape[0]} x "
                    f"{message.labels.shape[1]} cells, {100 * known:.0f} % known, "
                    f"{time.monotonic() - self.t0:.1f} s"
                )
        elif isinstance(message, SaveMap):
            self.publish(MapSaved(str(self.save())))

    def save(self) -> Path:
        from ..io._atomic import atomic_output_dir, write_json_atomic
        from ..maps import write_map_folder
        from ..sweep import write_sweep

        world = self.map_module.map
        if world is None:
            return self.out
        poses = np.array(self.map_module.poses)
        with atomic_output_dir(self.out, kind="run") as tmp:
            for i, (sweep, _) in enumerate(self.sweeps, start=self.first_kept):
                write_sweep(tmp / f"sweep_{i:03d}.npz", sweep)
            np.savetxt(
                tmp / "poses.txt",
                np.array([p for _, p in self.sweeps]).reshape(-1, 3),
                fmt="%.6f",
                header="x y yaw (m, m, rad)",
            )
            counts = write_map_folder(tmp, world, poses, title=f"{len(poses)} sweeps, live")
            write_json_atomic(
                tmp / "summary.json",
                {"kind": "run", "sweeps": len(poses), "cell_labels": counts},
            )
        return self.out

    def on_stop(self) -> None:
        self.save()

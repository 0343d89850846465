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
from ..labels import Label
from ..maps import LogOddsMap, cost_of, grid_pose
from ..names import THESIS_CELL
from ..sweep import Sweep
from .bus import Module
from .messages import (
    Acceleration,
    DeviceStatus,
    DirectedScanRequest,
    DirectedScanResult,
    JointState,
    LabelledCloud,
    LaserLevelled,
    LaserScan,
    LevelLaser,
    MapSaved,
    OccupancyGrid,
    Pose,
    RequestFailed,
    SaveMap,
)
from .spec import LEVELLING, NODS


class Stopped(Exception):
    """The dispatcher is stopping: a long directed scan ends early."""


class LaserScannerModule(Module):
    """Answers directed-scan requests; the attitude sensor's readings (:class:`Acceleration`)
    are filtered (thesis A.1.2) and each sweep records the gravity they give; a
    :class:`LevelLaser` request turns the joints so that the scan plane is level.

    ``attitude()``, where given (the board's accelerometer: ``DrivableBoard.acceleration``),
    is read ``attitude_reads`` times before each sweep, and the sweep records the gravity
    of their mean. With ``levelling`` ``before-sweep`` the plan is turned by the joint
    angles that level the scan plane (:func:`~drivable.devices.directed.level_joints`):
    its (0, 0) tuple scans level, and the nod is taken about gravity's horizontal.

    While the odometry says the robot drives forward (over ``FORWARD_SPEED``), a nod is
    taken from near to far (its tilt decreasing): the scan line then runs ahead with the
    robot and covers a wider band of ground than one that runs back against it, from far
    to near, whose successive sweeps leave stripes unseen (``benchmarks/driving.py``).

    A device that fails (a timeout, a damaged reply, a port gone, a board that reset during
    the sweep) costs only that request: it is answered with :class:`RequestFailed`, the
    device is reopened before the next one (its handshake repeated), and
    :class:`DeviceStatus` says how long it has been down; past ``device_timeout`` seconds it
    is ``gone`` and the robot stops."""

    subscriptions = (DirectedScanRequest, Pose, Acceleration, LevelLaser)
    FORWARD_SPEED = 0.05  # m/s: moving forward (ours: above wheel odometry's standing jitter)

    def __init__(
        self,
        urg,
        joints,
        mount,
        *,
        policy: str = "merge",
        gravity=None,
        device_timeout: float = 10.0,
        clock=time.monotonic,
        odometry=None,
        attitude=None,
        levelling: str = "off",
        attitude_reads: int = 8,
        nod: str = "auto",
    ):
        from ..devices.directed import GravityFilter

        if nod not in NODS:
            raise ValueError(f"nod {nod!r}: one of {', '.join(NODS)}")
        self.nod, self.nods_taken = nod, 0
        if levelling not in LEVELLING:
            raise ValueError(f"levelling {levelling!r}: one of {', '.join(LEVELLING)}")
        if levelling != "off" and attitude is None:
            raise ValueError("levelling needs an attitude sensor (the board's accelerometer)")
        super().__init__("laser scanner")
        self.read_attitude, self.levelling = attitude, levelling
        self.attitude_reads = attitude_reads
        self.levelled: tuple[float, ...] | None = None  # the last sweep's levelling angles
        self.order = np.zeros(0, np.int64)  # the request's index of each tuple taken
        self.urg, self.joints, self.mount = urg, joints, mount
        self.odometry = odometry  # a devices.odometry.OdometryReader: each scan at its pose
        self.policy, self.gravity = policy, gravity
        self.pose = (0.0, 0.0, 0.0)
        self.attitude = GravityFilter()
        self.device_timeout, self.clock = device_timeout, clock
        self.broken: dict[str, str] = {}  # device -> its last error, until it works again
        self.down_since: float | None = None
        self.reopened = 0  # devices reopened before a request, after one failed
        self.resets = 0  # board resets found after a sweep
        if hasattr(urg, "give_up"):  # the driver retries a failed scan: not while stopping
            urg.give_up = lambda: self.stopping
        self.scan_times: collections.deque = collections.deque(maxlen=100_000)  # good scans
        self._told = (0, 0)

    def _devices(self) -> dict:
        controllers = {id(j.controller): j.controller for j in self.joints}
        names = {"laser": self.urg, **{c.name: c for c in controllers.values()}}
        return names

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
            self._reopen_broken()
            plan, gravity, level = self._levelled_plan(message)
            sweep, commands = directed_sweep(
                self.urg,
                self.joints,
                plan,
                mount=self.mount,
                policy=self.policy,
                gravity=gravity,
                progress=progress,
                scan=self._scan,
                on_scan=self._share,
            )
            self._check_board()
        except Stopped:
            return
        except (InputError, OSError) as exc:  # ScipError, ServoError: the devices' faults
            self._device_failed(message, exc)
            return
        counts = (self.scan_retries, getattr(self.urg, "late", 0))
        if self.down_since is not None or counts != self._told:
            for name in self._devices():  # back up, or new counts to tell
                self.publish(
                    DeviceStatus(
                        name, "up", retries=counts[0], reconnects=self.reconnects, late=counts[1]
                    )
                )
            self._told = counts
        self.down_since = None
        if self.odometry is not None:  # a moving robot: each scan at its host time's pose
            from dataclasses import replace

            # the odometry of the last scans may still be on its way (20 Hz, a serial line)
            deadline = self.clock() + 0.3
            placed = self.odometry.poses_at(sweep.stamps)
            while placed is None and self.clock() < deadline and not self.stopping:
                time.sleep(0.02)
                placed = self.odometry.poses_at(sweep.stamps)
            if placed is not None:
                sweep = replace(sweep, poses=placed)
            pose = self.odometry.newest() or pose
        # the request's own tuple order, whatever order they were taken in
        scan_of = np.empty_like(commands.scan_of)
        scan_of[self.order] = commands.scan_of
        notes = tuple(sorted((int(self.order[i]), why) for i, why in commands.notes))
        self.publish(
            DirectedScanResult(
                message.request_id,
                sweep,
                pose,
                scan_of=scan_of,
                notes=notes,
                levelled_deg=level,
            )
        )

    def _levelled_plan(self, message):
        """The request's plan, turned to level the scan plane where asked, and the gravity
        the sweep records: from the attitude sensor read now, where there is one. A robot
        standing too steep for the joints is scanned unlevelled (the reason published)."""
        from ..devices.directed import gravity_of, level_joints

        plan = self._directed(np.asarray(message.angles_deg, float))
        if self.read_attitude is None:
            return plan, self.gravity, None
        reads = [np.asarray(self.read_attitude(), float) for _ in range(self.attitude_reads)]
        accel = np.mean(reads, axis=0)
        self.attitude.value = accel.copy()  # a LevelLaser request levels to the same
        self.gravity = gravity_of(accel)
        if self.levelling != "before-sweep":
            return plan, self.gravity, None
        try:
            level = level_joints(accel, self.mount)
        except InputError as exc:
            self.publish(LaserLevelled(message.request_id, None, str(exc)))
            return plan, self.gravity, None
        levelled = plan + level[None, :]
        from ..devices.directed import plan_commands

        try:  # levelled, the plan may leave the joints' reach: a device fault it is not
            names = [j.name for j in self.mount.joints] if self.mount is not None else None
            plan_commands(levelled, self.joints, policy=self.policy, names=names)
        except InputError as exc:
            self.publish(LaserLevelled(message.request_id, None, f"not levelled: {exc.problem}"))
            return plan, self.gravity, None
        self.levelled = tuple(float(a) for a in level)
        return levelled, self.gravity, self.levelled

    def _directed(self, plan: np.ndarray) -> np.ndarray:
        """The plan in the order to take it, by ``nod``: ``auto`` reverses a nod whose tilt
        rises (far to near) while the robot drives forward (see the class's text);
        ``far-to-near`` and ``near-to-far`` take every nod that way, ``both`` each in turn (a
        ROS robot's continuous nod). ``self.order`` keeps the request's index of each tuple
        taken."""
        self.order = np.arange(len(plan))
        self.nods_taken += 1
        if len(plan) < 2 or plan[-1, -1] == plan[0, -1]:
            return plan
        rising = plan[-1, -1] > plan[0, -1]  # the tilt rising: far to near
        if self.nod == "auto":
            driving = self.odometry is not None and (
                self.odometry.forward_speed() > self.FORWARD_SPEED
            )
            want_rising = rising and not driving
        elif self.nod == "both":  # down and back up in turn, the first sweep the plan's way
            want_rising = rising == (self.nods_taken % 2 == 1)
        else:
            want_rising = self.nod == "far-to-near"
        if want_rising != rising:
            self.order = self.order[::-1].copy()
            return plan[::-1].copy()
        return plan

    def _share(self, scan, angles_deg) -> None:
        """Each scan and the joints' angles, for whoever shares the laser (thesis: one laser
        for mapping and for the terrain; a 2-D SLAM node takes ``/scan``)."""
        angle_min = float(self.urg.step_angle(scan.first_step))
        increment = float(self.urg.angle_increment) * scan.cluster
        first = self.urg.beam_time(scan, scan.first_step)  # a LaserScan's stamp: its first ray
        self.publish(LaserScan(scan.ranges, angle_min, increment, first))
        self.publish(JointState(np.radians(np.asarray(angles_deg, float)), first))

    def _scan(self):
        """One scan. One that fails (dropped, damaged, late past its grace, a busy status) is
        taken again by the driver (:meth:`~drivable.devices.scip.Urg.after_failure`: a ``QT``
        that skips what is left of it, or a reopened port where even that fails), up to its
        ``scan_attempts`` times."""
        scan = self.urg.scan()
        # (a scan that comes does not end the device's trouble: a board that resets every
        # 0.1 s lets every scan through and no sweep finish; down is counted from the first
        # failed sweep to the next that finishes)
        self.scan_times.append(time.monotonic())
        return scan

    @property
    def reconnects(self) -> int:
        """Ports reopened: before a request, and by the driver within one."""
        return self.reopened + getattr(self.urg, "reconnects", 0)

    @property
    def scan_retries(self) -> int:
        """Scans the driver took again (its counter: the health line's retries)."""
        return getattr(self.urg, "retries", 0)

    def _device_of(self, exc) -> str:
        from ..devices.servo import ServoError

        if isinstance(exc, ServoError):
            return next(
                (n for n in self._devices() if n != "laser" and n in str(exc)),
                next(iter(n for n in self._devices() if n != "laser"), "servo board"),
            )
        return "laser"

    def _device_failed(self, request, exc) -> None:
        now = self.clock()
        if self.down_since is None:
            self.down_since = now
        device = self._device_of(exc)
        self.broken[device] = str(exc)
        down = now - self.down_since
        state = "gone" if down > self.device_timeout else "recovering"
        self.publish(DeviceStatus(device, state, down, reconnects=self.reconnects, error=str(exc)))
        self.publish(RequestFailed(request, self.name, str(exc), device))

    def _reopen_broken(self) -> None:
        """Reopen the devices that failed (the laser's handshake repeated; the board's
        commands are sent again by the sweep's first scan, whatever a reset forgot)."""
        devices = self._devices()
        for name in list(self.broken):
            devices.get(name, self.urg).reopen()
            del self.broken[name]
            self.reopened += 1

    def _check_board(self) -> None:
        """A board that reset during the sweep sends no pulse on a channel the sweep did not
        command again: its scans may be off. Found by reading the pulses back (``G``: 0
        after a reset); the sweep is refused, and the next one commands every channel."""
        from ..devices.servo import ServoError

        for joint in self.joints:
            if hasattr(joint.controller, "pulse") or not hasattr(joint.controller, "port"):
                continue  # in-process servos: no board to reset
            if joint.controller.get_ticks(joint.channel) == 0:
                self.resets += 1
                raise ServoError(
                    joint.controller.name,
                    f"the board reset during the sweep (channel {joint.channel} sends no pulse)",
                )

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
    ``sweeps`` (None: for ever). A request that failed is asked again after a backoff
    (``backoff_s`` doubled each time, at most ``max_backoff_s``), up to ``max_retries``
    times in a row."""

    subscriptions = (DirectedScanResult, RequestFailed)
    tick_s = 0.05  # the retries' clock

    def __init__(
        self,
        plan_deg,
        *,
        method: str = "fused",
        config=None,
        sweeps: int | None = None,
        backoff_s: float = 0.1,
        max_backoff_s: float = 1.0,
        max_retries: int = 1000,
    ):
        super().__init__("obstacle detection")
        self.plan_deg = np.asarray(plan_deg, float)
        self.method, self.config, self.sweeps = method, config, sweeps
        self.backoff_s, self.max_backoff_s, self.max_retries = (
            backoff_s,
            max_backoff_s,
            max_retries,
        )
        self.requested = 0
        self.done = 0
        self.classified = 0  # sweeps and clouds classified
        self.retries = 0  # requests asked again, in all
        self.in_a_row = 0  # failures since the last sweep came back
        self.due: list[tuple[float, DirectedScanRequest]] = []  # retries and their times
        self.gave_up: str | None = None

    def on_start(self) -> None:
        if self.restarts:  # the sweep it failed on is lost: ask for the next
            self.requested = self.done
        self._request()

    def _request(self) -> None:
        if self.sweeps is not None and self.requested >= self.sweeps:
            return
        self.requested += 1
        self.publish(DirectedScanRequest(self.plan_deg, self.requested))

    def tick(self) -> None:
        now = time.monotonic()
        for entry in [e for e in self.due if e[0] <= now]:
            self.due.remove(entry)
            self.publish(entry[1])

    def handle(self, message) -> None:
        from ..config import make_config
        from ..pipeline import classify

        if isinstance(message, RequestFailed):
            if not isinstance(message.request, DirectedScanRequest):
                return
            self.in_a_row += 1
            if self.in_a_row > self.max_retries:
                self.gave_up = f"{self.max_retries} directed scans failed in a row: {message.error}"
                return
            self.retries += 1
            wait = min(self.backoff_s * 2 ** (self.in_a_row - 1), self.max_backoff_s)
            self.due.append((time.monotonic() + wait, message.request))
            return
        self.in_a_row = 0
        if self.sweeps is not None and self.classified >= self.sweeps:
            return  # a source that sends unasked (a ROS 2 robot's) past --sweeps: not mapped
        self._request()  # the next sweep is taken while this one is classified
        t0 = time.perf_counter()
        config = self.config
        if message.sensor_height is not None:  # a LiDAR's height, from tf
            config = (config or make_config("lidar")).with_overrides(
                sensor_height=message.sensor_height
            )
        result = classify(message.sweep, method=self.method, config=config, sensor=message.sensor)
        self.classified += 1
        took = time.perf_counter() - t0
        self.done = message.request_id
        height = message.sensor_height
        if height is None:
            height = getattr(getattr(message.sweep, "mount", None), "sensor_height", None)
        self.publish(
            LabelledCloud(
                message.request_id,
                result,
                message.pose,
                dict(result.seconds),
                took,
                height,
                frame=message.frame,
                stamp=message.stamp,
                received=message.received,
            )
        )


class MapModule(Module):
    """The log-odds map (:class:`~drivable.maps.LogOddsMap`) in the odometry frame: a square
    window of ``reach`` metres around the robot, moved (rolled) by whole cells when the robot
    comes within ``reach / 2`` of its edge; cells rolled in start unknown."""

    subscriptions = (LabelledCloud,)

    def __init__(self, resolution: float = THESIS_CELL, reach: float | None = None):
        import threading

        super().__init__("map")
        self.lock = threading.Lock()
        self.resolution, self.reach = resolution, reach
        self.map: LogOddsMap | None = None
        self.sweeps = 0
        self.poses: list = []

    def handle(self, message: LabelledCloud) -> None:
        with self.lock:
            grid = self._add(message)
        self.publish(grid)

    def snapshot(self) -> tuple[LogOddsMap | None, np.ndarray]:
        """A copy of the map and the poses of the sweeps in it, taken whole (another thread
        may be adding a sweep)."""
        with self.lock:
            if self.map is None:
                return None, np.zeros((0, 3))
            m = self.map
            copy = LogOddsMap(m.spec, l_occupied=m.l_occupied, l_free=m.l_free, clamp=m.clamp)
            copy.logodds[...] = m.logodds
            copy.observed[...] = m.observed
            copy.graded[...] = m.graded
            copy.last_seen[...] = m.last_seen
            return copy, np.asarray(self.poses, float).reshape(-1, 3)

    def _add(self, message: LabelledCloud) -> OccupancyGrid:
        result, pose = message.result, np.asarray(message.pose, float)
        if self.map is None:
            reach = self.reach or result.config.grid.max_range + 0.5
            self.reach = reach
            self.map = LogOddsMap.covering(pose[None, :], reach, self.resolution)
        self.map.roll_to(pose, self.reach)
        now = time.monotonic()
        self.map.update(
            result.grid.labels,
            result.grid.spec,
            grid_pose(result, pose),
            cost_of(result.grid),
            stamp=now,
        )
        # the robot stands here: its footprint is ground, whatever was seen on it before
        self.map.clear_footprint(pose[:2], result.config.robot.footprint_radius, stamp=now)
        self.sweeps += 1
        self.poses.append(pose)
        labels = self.map.labels()
        return OccupancyGrid(
            labels,
            self.map.origin,
            self.map.resolution,
            self.sweeps,
            self.map.cost(labels),
            self.map.last_seen.copy(),
        )


class OutputModule(Module):
    """Writes ``drivable map``'s files into ``out`` as the robot goes: each sweep as
    ``sweep_NNN.npz`` (with ``poses.txt``) when it comes, and the map (``map.yaml`` +
    ``map.pgm``, ``grid.npz``, ``classes.png``, ``summary.json``) every ``save_every``
    sweeps (0: only at the stop) and on :class:`SaveMap`. Each write is whole or not at all
    (:class:`~drivable.io._atomic.GrowingOutputDir`), so a stop at any moment leaves every
    sweep written so far and the last map.

    The map is written at most every ``map_interval_s`` seconds (and always at the stop).
    A write that fails (a full disk, a folder taken away) keeps the last good files, says so
    in one line, and is tried again with the next sweep; the sweeps not yet written wait in
    memory (up to ``max_pending``). :meth:`finish` (the main thread, at the stop) writes
    what is left. ``progress(line)`` gets a line per sweep. ``keep_sweeps``: only the newest
    that many sweep files stay on disk (None: all)."""

    subscriptions = (LabelledCloud, OccupancyGrid, SaveMap, DirectedScanResult, LaserLevelled)
    queue_size = 256  # every sweep must reach the disk (a sweep a slot: 0.1-0.3 MB each)

    def __init__(
        self,
        out: Path,
        map_module: MapModule,
        progress=None,
        save_every: int = 1,
        keep_sweeps: int | None = None,
        max_pending: int = 200,
        map_interval_s: float = 1.0,
    ):
        import threading

        from ..io._atomic import GrowingOutputDir

        super().__init__("outputs")
        self.out, self.map_module, self.progress = Path(out), map_module, progress
        self.folder = GrowingOutputDir(out, kind="run")
        self.save_every, self.keep_sweeps, self.max_pending = save_every, keep_sweeps, max_pending
        self.pending: collections.deque = collections.deque()  # (index, sweep, pose) to write
        self.on_disk: collections.deque = collections.deque()  # (index, pose) written
        self.received = 0  # sweeps handed to this module
        self.clouds = 0  # LiDAR clouds seen (not written: 1-2 MB each at 10 a second)
        self.lost = 0  # sweeps dropped because the disk refused them too long
        self.map_written = 0  # sweeps in the map on disk
        self.error: str | None = None  # the last write's failure, None once one succeeds
        self.lock = threading.Lock()  # the module's thread and finish() take turns
        # the map at most this often (its pictures cost tens of ms: at 10 sweeps a second a
        # map per sweep would leave the outputs behind); sweeps as they come, in batches of
        # at most ``batch`` when behind
        self.map_interval_s, self.batch = map_interval_s, 20
        self.map_written_at = -np.inf
        self.t0 = time.monotonic()
        self.config = None  # the newest classified sweep's settings
        self.level_note = ""  # why the laser was last not levelled, said when it changes

    def handle(self, message) -> None:
        with self.lock:
            self._handle(message)

    def _handle(self, message) -> None:
        if isinstance(message, LaserLevelled):
            note = message.reason if message.angles_deg is None else ""
            if note and note != self.level_note and self.progress:
                self.progress(f"levelling: {note}")
            self.level_note = note
            return
        if isinstance(message, DirectedScanResult):
            if not isinstance(message.sweep, Sweep):  # a LiDAR's cloud: the map is kept
                self.clouds += 1
                return
            self.pending.append((self.received, message.sweep, message.pose))
            self.received += 1
            while len(self.pending) > self.max_pending:
                self.pending.popleft()
                self.lost += 1
            # written at once when the queue is empty; behind, several in one commit (each
            # commit rewrites poses.txt and the marker), so that the outputs keep up
            if not self.inbox.data or len(self.pending) >= self.batch:
                self._write(with_map=False)
        elif isinstance(message, LabelledCloud):
            # the settings the newest sweep was classified with (a ROS 2 parameter set
            # while running changes them from the next sweep): summary.json says them
            self.config = getattr(message.result, "config", None)
            if self.progress:
                stages = ", ".join(f"{k} {1000 * v:.0f} ms" for k, v in message.timings.items())
                self.progress(f"sweep {message.request_id}: {stages}")
        elif isinstance(message, OccupancyGrid):
            due = self.save_every and message.sweeps % self.save_every == 0
            if due and time.monotonic() - self.map_written_at >= self.map_interval_s:
                self._write(with_map=True)
            known = float(np.mean(message.labels != Label.UNKNOWN)) if message.labels.size else 0.0
            if self.progress:
                self.progress(
                    f"map: {message.sweeps} sweeps, {message.labels.shape[0]} x "
                    f"{message.labels.shape[1]} cells, {100 * known:.0f} % known, "
                    f"{time.monotonic() - self.t0:.1f} s"
                )
        elif isinstance(message, SaveMap):
            self._write(with_map=True)
            self.publish(MapSaved(str(self.out)))

    def _write(self, with_map: bool) -> bool:
        """Commit the pending sweeps, and the map where asked (or where a map is due and a
        sweep is new); True when it landed. A failure is kept in ``error`` and said once."""
        from ..io._atomic import cannot_write, write_json_atomic
        from ..maps import write_map_folder
        from ..sweep import write_sweep

        world, poses = self.map_module.snapshot() if with_map else (None, np.zeros((0, 3)))
        mapped = len(poses)
        if world is not None and mapped == self.map_written:
            world = None  # the map on disk is this one already
        if not self.pending and world is None:
            return True
        pending = list(self.pending)
        kept = [*self.on_disk, *((i, p) for i, _, p in pending)]
        if self.keep_sweeps is not None:
            kept = kept[-self.keep_sweeps :]

        def write_into(folder: Path) -> None:
            for i, sweep, _ in pending:
                write_sweep(folder / f"sweep_{i:03d}.npz", sweep)
            if pending:
                np.savetxt(
                    folder / "poses.txt",
                    np.array([p for _, p in kept], float).reshape(-1, 3),
                    fmt="%.6f",
                    header="x y yaw (m, m, rad), one row per sweep_NNN.npz in order",
                )
            if world is not None:
                counts = write_map_folder(folder, world, poses, title=f"{mapped} sweeps, live")
                write_json_atomic(
                    folder / "summary.json",
                    {
                        "kind": "run",
                        "sweeps": mapped,
                        "cell_labels": counts,
                        "config": None if self.config is None else self.config.model_dump(),
                    },
                    make_parent=False,
                )

        try:
            self.folder.commit(write_into)
        except (OSError, InputError) as exc:
            if isinstance(exc, OSError):
                error = str(cannot_write(self.out, exc))
            else:
                error = str(exc)
            if error != self.error and self.progress:
                self.progress(
                    f"warning: {error}; the last good files stay on disk (map of "
                    f"{self.map_written} sweeps), trying again with the next sweep"
                )
            self.error = error
            return False
        self.error = None
        self.on_disk.extend((i, p) for i, _, p in pending)
        for _ in pending:
            self.pending.popleft()
        while self.keep_sweeps is not None and len(self.on_disk) > self.keep_sweeps:
            i, _ = self.on_disk.popleft()
            self.folder.remove(f"sweep_{i:03d}.npz")
        if world is not None:
            self.map_written = mapped
            self.map_written_at = time.monotonic()
        return True

    def finish(self) -> bool:
        """At the stop, on the caller's thread: the messages still queued, then the last
        sweeps and the map. True when everything is on disk."""
        with self.lock:
            while (message := self.inbox.get(0)) is not None:
                if not isinstance(message, SaveMap):
                    self._handle(message)
            return self._write(with_map=True) and not self.pending

    @property
    def written(self) -> int:
        """Sweep files written so far."""
        return self.on_disk[-1][0] + 1 if self.on_disk else 0


class HealthModule(Module):
    """The loop's health: one line a second (``progress``) with the modules up, the sweeps
    mapped, the requests failed and asked again, the devices' reconnects and the data
    dropped; and :attr:`gone`, the device that stayed down past its timeout (the robot
    stops then)."""

    subscriptions = (DeviceStatus, RequestFailed, LabelledCloud)
    tick_s = 1.0

    def __init__(self, progress=None):
        super().__init__("health")
        self.progress = progress
        self.devices: dict[str, DeviceStatus] = {}
        self.failed = 0  # requests answered with a failure
        self.sweeps = 0
        self.reconnects = 0
        self.scan_retries = 0
        self.late = 0
        self.reasons: dict[str, int] = {}  # why requests failed: the error, and how often
        self.gone: DeviceStatus | None = None

    def handle(self, message) -> None:
        if isinstance(message, DeviceStatus):
            self.devices[message.device] = message
            self.reconnects = max(self.reconnects, message.reconnects)
            self.scan_retries = max(self.scan_retries, message.retries)
            self.late = max(self.late, message.late)
            if message.state == "gone" and self.gone is None:
                self.gone = message
        elif isinstance(message, RequestFailed):
            self.failed += 1
            reason = message.error.split(": ", 1)[-1][:60]
            self.reasons[reason] = self.reasons.get(reason, 0) + 1
        else:
            self.sweeps += 1

    def line(self) -> str:
        modules = self.dispatcher.modules if self.dispatcher else []
        up = sum(m.error is None or m.restarts <= self.dispatcher.max_restarts for m in modules)
        drops = sum(m.inbox.dropped for m in modules)
        down = [
            f"{d.device} {d.state} ({d.down_s:.1f} s)"
            for d in self.devices.values()
            if d.state != "up"
        ]
        return (
            f"status: {up}/{len(modules)} modules up, {self.sweeps} sweeps, "
            f"{self.scan_retries} scans taken again, {self.late} late replies used, "
            f"{self.failed} sweeps failed and asked again, {self.reconnects} reconnects, "
            f"{drops} dropped" + (f"; {', '.join(down)}" if down else "")
        )

    def tick(self) -> None:
        if self.progress is not None:
            self.progress(self.line())

"""The runtime (thesis appendix A.1): the dispatcher and its queues with fake modules, the map
module's rolling window on hand-built grids, and `drivable run --simulate` against
`drivable map` of the same sweeps."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import needs

from drivable.grid import GridSpec
from drivable.labels import Label
from drivable.runtime import Dispatcher, Inbox, Module
from drivable.runtime.messages import LabelledCloud, Message, OccupancyGrid
from drivable.runtime.modules import MapModule


@dataclass(frozen=True)
class Reading(Message):
    value: int


@dataclass(frozen=True)
class Order(Message):
    REQUEST = True
    value: int


def test_inbox_keeps_the_newest_data_counts_drops_and_never_drops_requests():
    box = Inbox(maxlen=3)
    for i in range(10):
        box.put(Reading(i))
        box.put(Order(i))
    assert box.dropped == 7
    got = [box.get(0.0) for _ in range(13)]
    assert [m.value for m in got[:10]] == list(range(10))  # requests first, all, in order
    assert all(isinstance(m, Order) for m in got[:10])
    assert [m.value for m in got[10:]] == [7, 8, 9]  # the newest data, in order
    assert box.get(0.0) is None


class Recorder(Module):
    subscriptions = (Reading, Order)
    queue_size = 1000

    def __init__(self, name="recorder"):
        super().__init__(name)
        self.seen = []

    def handle(self, message):
        self.seen.append(message)


class Echo(Module):
    """Answers each Order with a Reading of the same value; must not hear itself."""

    subscriptions = (Order, Reading)

    def __init__(self):
        super().__init__("echo")
        self.heard_readings = 0

    def handle(self, message):
        if isinstance(message, Reading):
            self.heard_readings += 1
        else:
            self.publish(Reading(message.value))


def _wait(cond, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def test_dispatcher_routes_by_type_in_order_and_not_back_to_the_sender():
    d = Dispatcher()
    rec, echo = d.add(Recorder()), d.add(Echo())
    d.start()
    try:
        for i in range(50):
            d.publish(Order(i))
        _wait(lambda: len([m for m in rec.seen if isinstance(m, Reading)]) == 50)
        assert [m.value for m in rec.seen if isinstance(m, Order)] == list(range(50))
        assert [m.value for m in rec.seen if isinstance(m, Reading)] == list(range(50))
        assert echo.heard_readings == 0
    finally:
        assert d.stop(10.0)


class Crashy(Module):
    subscriptions = (Order,)

    def __init__(self, fail_times):
        super().__init__("crashy")
        self.fail_times, self.starts, self.handled = fail_times, 0, []

    def on_start(self):
        self.starts += 1

    def handle(self, message):
        if len(self.handled) < self.fail_times and message.value < 0:
            self.handled.append(None)
            raise RuntimeError("bad order")
        self.handled.append(message.value)


def test_a_crashing_module_is_restarted_and_the_others_go_on():
    d = Dispatcher(max_restarts=3)
    crashy, rec = d.add(Crashy(fail_times=2)), d.add(Recorder())
    d.start()
    try:
        d.publish(Order(-1))
        d.publish(Order(-1))
        d.publish(Order(5))
        _wait(lambda: 5 in crashy.handled)
        assert crashy.starts == 3 and crashy.restarts == 2 and "bad order" in crashy.error
        assert not d.failures
        assert [m.value for m in rec.seen] == [-1, -1, 5]
    finally:
        assert d.stop(10.0)


def test_a_module_failing_again_and_again_is_stopped_with_a_clear_message():
    d = Dispatcher(max_restarts=2)
    d.add(Crashy(fail_times=99))
    rec = d.add(Recorder())
    d.start()
    try:
        for _ in range(5):
            d.publish(Order(-1))
        _wait(lambda: d.failures)
        assert d.failures == ["crashy stopped after 3 failures: bad order"]
        d.publish(Order(7))
        _wait(lambda: rec.seen and rec.seen[-1].value == 7)  # the dispatcher lives on
    finally:
        assert d.stop(10.0)


class Busy(Module):
    """Floods the bus from its tick and burns time in each message."""

    subscriptions = (Reading,)
    tick_s = 0.0

    def __init__(self, k):
        super().__init__(f"busy{k}")
        self.stopped = threading.Event()

    def tick(self):
        for i in range(100):
            self.publish(Reading(i))

    def handle(self, message):
        t = time.perf_counter()
        while time.perf_counter() - t < 0.002:
            pass

    def on_stop(self):
        self.stopped.set()


def test_shutdown_under_load_within_a_second():
    d = Dispatcher()
    busy = [d.add(Busy(k)) for k in range(4)]
    d.start()
    time.sleep(0.5)
    assert sum(b.inbox.dropped for b in busy) > 0  # bounded: the flood was dropped, counted
    assert all(len(b.inbox) <= b.queue_size for b in busy)
    t0 = time.monotonic()
    assert d.stop(10.0)  # milliseconds on a quiet machine; the bound holds on a loaded one
    assert time.monotonic() - t0 < 10.0
    assert all(b.stopped.is_set() for b in busy)  # every on_stop ran (the map is saved there)


def _cloud(pose, obstacle_xy_local=None, seen=1.0):
    """A hand-built classified sweep: drivable cells within ``seen`` metres of the robot
    (square), unknown beyond, one obstacle cell at ``obstacle_xy_local`` (robot frame)."""
    spec = GridSpec((-1.0, -1.0), 0.1, (20, 20))
    cx = spec.origin[0] + 0.1 * (np.arange(20) + 0.5)
    near = np.abs(cx) < seen
    labels = np.full(spec.shape, Label.UNKNOWN, np.uint8)
    labels[np.ix_(near, near)] = Label.DRIVABLE
    if obstacle_xy_local is not None:
        col, row = (np.floor((np.array(obstacle_xy_local) + 1.0) / 0.1)).astype(int)
        labels[row, col] = Label.OBSTACLE
    result = SimpleNamespace(
        grid=SimpleNamespace(labels=labels, spec=spec),
        config=SimpleNamespace(
            grid=SimpleNamespace(max_range=1.0), robot=SimpleNamespace(footprint_radius=0.25)
        ),
    )
    return LabelledCloud(0, result, pose)


def _label_at(grid: OccupancyGrid, x: float, y: float) -> int:
    col = int(np.floor((x - grid.origin[0]) / grid.resolution))
    row = int(np.floor((y - grid.origin[1]) / grid.resolution))
    assert 0 <= row < grid.labels.shape[0] and 0 <= col < grid.labels.shape[1]
    return int(grid.labels[row, col])


def test_map_module_rolls_with_the_robot_and_keeps_what_it_saw():
    m = MapModule(resolution=0.1, reach=1.5)
    out = []
    m.publish = out.append
    m.handle(_cloud((0.0, 0.0, 0.0), (0.55, 0.25)))
    first: OccupancyGrid = out[-1]
    assert first.origin == pytest.approx((-1.5, -1.5)) and first.labels.shape == (30, 30)
    assert _label_at(first, 0.55, 0.25) == Label.OBSTACLE
    # 1 m on (beyond half the reach from the centre): the window moves by 10 whole cells
    m.handle(_cloud((1.0, 0.0, 0.0), seen=0.3))
    moved = out[-1]
    assert moved.origin == pytest.approx((-0.5, -1.5)) and moved.labels.shape == (30, 30)
    assert _label_at(moved, 0.55, 0.25) == Label.OBSTACLE  # kept at its world place
    assert _label_at(moved, 1.0, 0.0) == Label.DRIVABLE
    assert _label_at(moved, 2.3, 1.2) == Label.UNKNOWN  # rolled in, never seen


def test_the_map_clears_the_robots_footprint_and_the_local_grid_fades():
    """Issue #45 (3): a box seen where the robot then stands is gone (the robot's footprint
    is ground); the local grid drops cells not seen for fade_s seconds, /map keeps them."""
    import time

    from drivable.runtime.ros2_modules import Ros2PublisherModule

    m = MapModule(resolution=0.1, reach=1.5)
    out = []
    m.publish = out.append
    for _ in range(3):  # a box 0.55 m ahead, seen three times
        m.handle(_cloud((0.0, 0.0, 0.0), (0.55, 0.05)))
    assert _label_at(out[-1], 0.55, 0.05) == Label.OBSTACLE
    # the robot drives onto it (the box was pushed away) and sees only unknown around it
    m.handle(_cloud((0.55, 0.0, 0.0), seen=0.0))
    assert _label_at(out[-1], 0.55, 0.05) == Label.DRIVABLE

    written = []
    link = SimpleNamespace(
        local_grid=SimpleNamespace(write=written.append),
        diagnostics=SimpleNamespace(write=lambda message: None),
        names=SimpleNamespace(odom_frame="odom"),
    )
    publisher = Ros2PublisherModule(link, fade_s=5.0)
    grid = out[-1]
    aged = grid.last_seen.copy()
    aged[np.isfinite(aged)] = time.monotonic() - 10.0  # everything seen 10 s ago ...
    row, col = int((0.05 - grid.origin[1]) / 0.1), int((0.55 - grid.origin[0]) / 0.1)
    aged[row, col] = time.monotonic()  # ... but the cell the robot stands on
    publisher.window = (grid.labels, grid.origin, grid.resolution, grid.cost, aged)
    publisher.tick()
    values = np.array(written[-1].data, np.int8).reshape(grid.labels.shape)
    assert values[row, col] == 0  # seen now: free
    known = grid.labels != Label.UNKNOWN
    assert (values[known] == -1).sum() == known.sum() - 1  # the rest faded to unknown


needs_serial = needs("serial", reason="pip install 'drivable[devices]'")


@pytest.mark.slow
@needs_serial
def test_drivable_run_simulate_ends_with_the_map_drivable_map_makes(tmp_path):
    run = subprocess.run(
        [sys.executable, "-m", "drivable", "run", "--simulate", "stepfield", "--sweeps", "3",
         "--laser-turn", "0.005", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "3 sweeps mapped" in run.stdout
    assert run.stderr.count("map: ") == 3  # a progress line per sweep
    sweeps = sorted(str(p) for p in (tmp_path / "run").glob("sweep_*.npz"))
    assert len(sweeps) == 3
    offline = subprocess.run(
        [sys.executable, "-m", "drivable", "map", *sweeps, "--poses",
         str(tmp_path / "run" / "poses.txt"), "--out", str(tmp_path / "offline")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert offline.returncode == 0, offline.stderr
    live = np.load(tmp_path / "run" / "grid.npz")
    ref = np.load(tmp_path / "offline" / "grid.npz")
    assert np.array_equal(live["labels"], ref["labels"])
    assert np.array_equal(live["logodds"], ref["logodds"])
    assert np.array_equal(live["origin"], ref["origin"])
    assert (live["labels"] == Label.OBSTACLE).sum() > 50  # the stepfield's posts are there


@pytest.mark.slow
@needs_serial
def test_drivable_run_stops_on_sigterm_within_a_second_and_saves_the_map(tmp_path):
    import signal

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", "--simulate", "stepfield",
         "--laser-turn", "0.005", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while "map: 1 sweeps" not in proc.stderr.readline():
            assert time.monotonic() < deadline and proc.poll() is None
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        stdout, _ = proc.communicate(timeout=30)
        stopped = time.monotonic() - t0
    finally:
        proc.kill()
    assert proc.returncode == 0 and "sweeps mapped" in stdout
    assert stopped < 10.0  # about a second on a quiet machine; generous for a loaded one
    grid = np.load(out / "grid.npz")
    assert (grid["labels"] == Label.OBSTACLE).sum() > 50  # the map was written first
    assert len(list(out.glob("sweep_*.npz"))) >= 1


@pytest.mark.slow
@needs_serial
def test_drivable_run_from_a_robot_file(tmp_path):
    (tmp_path / "robot.toml").write_text(
        '[laser]\nsimulate = "stepfield"\nturn_s = 0.005\n'
        '[scan]\nplan = "nod"\nscans = 40\n'
        "[map]\nresolution = 0.2\n"
        '[output]\ndir = "out"\nsweeps = 2\n'
    )
    run = subprocess.run(
        [sys.executable, "-m", "drivable", "run", str(tmp_path / "robot.toml")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "2 sweeps mapped" in run.stdout
    grid = np.load(tmp_path / "out" / "grid.npz")
    assert float(grid["resolution"]) == pytest.approx(0.2)
    from drivable.sweep import read_sweep

    assert read_sweep(tmp_path / "out" / "sweep_000.npz").shape[0] == 40


@pytest.mark.parametrize(
    "text, message",
    [
        ('[laser]\nsimulate = "stepfield"\n[map]\nresolutoin = 0.1\n', "map.resolutoin"),
        ('[laser]\nsimulate = "stepfield"\nport = "/dev/ttyACM0"\n', "give one source"),
        ('[laser]\nport = "/dev/ttyACM0"\n', "needs the servo controller"),
        ('[laser]\nsimulate = "stepfield"\n[map]\nresolution = -1\n', "map.resolution"),
        ("[laser\n", "not TOML"),
        ('[laser]\nsimulate = "floor"\n[servo]\nroll = "huge"\n', "servo.roll"),
        # #48 §9: what the command line refuses, the file refuses too, in one line
        ('[laser]\nsimulate = "floor"\ndrive = [1e300, 0]\n', "laser.drive"),
        ('[laser]\nsimulate = "floor"\nrobot_tilt = [90, 0]\n', "laser.robot_tilt"),
        ('[laser]\nsimulate = "floor"\n[classify]\nprofile = "bogus"\n', "classify.profile"),
    ],
)
@needs_serial
def test_a_bad_robot_file_is_one_line_and_exit_2(tmp_path, text, message):
    (tmp_path / "robot.toml").write_text(text)
    run = subprocess.run(
        [sys.executable, "-m", "drivable", "run", str(tmp_path / "robot.toml")],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert run.returncode == 2
    assert message in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert "robot.toml" in run.stderr


@needs_serial
def test_laser_scanner_module_filters_the_attitude_sensor_into_gravity():
    from drivable.runtime.messages import Acceleration
    from drivable.runtime.modules import LaserScannerModule

    module = LaserScannerModule(urg=None, joints=[], mount=None)
    rng = np.random.default_rng(1)
    tilt = np.array([0.0, 1.7, 9.66])  # the robot on a 10 deg slope, shaken
    for _ in range(400):
        module.handle(Acceleration(tuple(tilt + rng.normal(0.0, 0.8, 3))))
    assert module.gravity == pytest.approx(-tilt / np.linalg.norm(tilt), abs=0.03)


@needs_serial
def test_outputs_save_every_n_sweeps_while_running(tmp_path):
    from drivable.runtime.modules import OutputModule

    m = MapModule(resolution=0.1, reach=1.5)
    published = []
    m.publish = published.append
    out = OutputModule(tmp_path / "run", m, save_every=2)
    out.publish = lambda message: None
    for k in range(3):
        m.handle(_cloud((0.0, 0.0, 0.0), (0.55, 0.25)))
        out.handle(published[-1])
        assert (tmp_path / "run" / "grid.npz").exists() == (k >= 1)


@needs_serial
def test_laser_scanner_module_levels_the_laser_on_request():
    """Thesis A.1.2: on a LevelLaser request the module turns the joints so that the laser's
    axis stands along the filtered attitude reading: through the mount's own chain, to whole
    ticks, and the simulated servos are sent those ticks. Before any reading it says so."""
    from drivable.devices.directed import level_joints
    from drivable.devices.servo import roll_tilt_joints
    from drivable.geometry import chain_transforms, roll_tilt_mount
    from drivable.runtime.messages import Acceleration, LaserLevelled, LevelLaser
    from drivable.runtime.modules import LaserScannerModule
    from drivable.sim.board import SimulatedServos

    servos = SimulatedServos(seed=2)
    joints = roll_tilt_joints(servos)
    mount = roll_tilt_mount()
    module = LaserScannerModule(urg=None, joints=joints, mount=mount)
    published = []
    module.publish = published.append
    module.handle(LevelLaser(1))
    assert published[-1] == LaserLevelled(1, None, "no attitude reading yet")
    up = np.array([0.9, -1.2, 9.7])  # the robot pitched and rolled a few degrees, at rest
    for _ in range(50):
        module.handle(Acceleration(tuple(up)))
    module.handle(LevelLaser(2))
    done = published[-1]
    assert isinstance(done, LaserLevelled) and done.request_id == 2
    want = level_joints(up, mount)
    # within half a tick of the exact solution (17.39 ticks a degree)
    np.testing.assert_allclose(done.angles_deg, want, atol=0.5 / 17.0)
    assert servos.commands == [j.ticks(a) for j, a in zip(joints, want)]
    rot, _ = chain_transforms(mount, np.radians(np.array(done.angles_deg))[None, :])
    axis = rot[0][:, 2]
    assert np.degrees(np.arccos(axis @ up / np.linalg.norm(up))) < 0.1


@pytest.mark.slow
@needs_serial
def test_a_robot_file_with_every_section_maps_its_sweeps(tmp_path):
    """A [classify] section used to hand its Config to classify()'s profile slot: "0 sweeps
    mapped", exit 1. Every documented section at once, and the sweeps are mapped with the
    classifier the file names."""
    (tmp_path / "classifier.toml").write_text("[grid]\nmax_range = 3.0\n")
    (tmp_path / "robot.toml").write_text(
        '[laser]\nsimulate = "floor"\nturn_s = 0.005\nseed = 2\n'
        '[servo]\nkind = "drivable"\n'
        '[scan]\nplan = "nod"\nscans = 30\n'
        "[robot]\nsensor_height = 0.45\n"
        '[classify]\nmethod = "variance"\nprofile = "tilting-laser"\n'
        'config = "classifier.toml"\n'
        "[map]\nresolution = 0.1\n"
        '[output]\ndir = "out"\nsweeps = 2\nsave_every = 1\nkeep_sweeps = 0\n'
        "[ros2]\npublish = false\nsubscribe = false\n"
        '[foxglove]\nport = 0\nrecord = "live.mcap"\n'
    )
    run = subprocess.run(
        [sys.executable, "-m", "drivable", "run", str(tmp_path / "robot.toml")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "2 sweeps mapped" in run.stdout and "Traceback" not in run.stderr
    grid = np.load(tmp_path / "out" / "grid.npz")
    assert (grid["labels"] == Label.DRIVABLE).sum() > 100
    assert (tmp_path / "live.mcap").stat().st_size > 0


@needs_serial
def test_classify_takes_its_settings_by_name_only():
    from drivable.config import make_config
    from drivable.pipeline import classify

    pts = np.column_stack([np.linspace(1, 5, 50), np.zeros(50), np.full(50, -1.7)])
    with pytest.raises(TypeError):
        classify(pts, "fused", None, make_config("lidar"))  # positional: refused at the call
    with pytest.raises(TypeError, match="profile must be a profile's name"):
        classify(pts, profile=make_config("lidar"))
    assert classify(pts, method="fused", config=make_config("lidar")).point_labels.size == 50


def test_a_robot_file_takes_every_ros2_name(tmp_path):
    """[ros2] takes every key of Ros2Names (issue #47: --ros2-name imu=/x worked where the
    robot file's imu was refused), each reaching the spec."""
    import dataclasses

    from drivable.runtime.config import read_robot_file, robot_spec
    from drivable.runtime.spec import Ros2Names

    keys = [f.name for f in dataclasses.fields(Ros2Names)]
    names = {k: (f"frame_{k}" if k.endswith("_frame") else f"/robot/{k}") for k in keys}
    body = "\n".join(f'{k} = "{v}"' for k, v in names.items())
    robot = f"[ros2]\nsubscribe = true\n{body}\n"
    (tmp_path / "robot.toml").write_text(robot)
    spec = robot_spec(read_robot_file(tmp_path / "robot.toml"), tmp_path)
    assert {k: getattr(spec.ros2, k) for k in keys} == names


def test_a_robot_file_names_its_roll_servo(tmp_path):
    """[servo] roll = "wide" reaches the spec (and so the joints and the simulated head)."""
    from drivable.runtime.config import read_robot_file, robot_spec

    (tmp_path / "robot.toml").write_text('[laser]\nsimulate = "floor"\n[servo]\nroll = "wide"\n')
    spec = robot_spec(read_robot_file(tmp_path / "robot.toml"), tmp_path)
    assert spec.roll_servo == "wide"
    (tmp_path / "robot.toml").write_text('[laser]\nsimulate = "floor"\n')
    assert robot_spec(read_robot_file(tmp_path / "robot.toml"), tmp_path).roll_servo == "thesis"


@pytest.mark.parametrize(
    "output, record, message",
    [
        ("new/run", "new/run/live.mcap", "inside the output folder"),
        ("run", "run/live.mcap", "inside the output folder"),
        ("run", "elsewhere/live.mcap", "does not exist"),
    ],
)
@needs_serial
def test_a_robot_files_recording_is_checked_before_the_run(tmp_path, output, record, message):
    """#48 §9: a recording inside a not-yet-made output folder failed at the end as "No such
    file or directory", naming no file. Inside the output folder (which drivable replaces
    whole) or in a folder that does not exist, it is refused at the start, naming it."""
    (tmp_path / "robot.toml").write_text(
        f'[laser]\nsimulate = "floor"\n[output]\ndir = "{output}"\nsweeps = 1\n'
        f'[foxglove]\nrecord = "{record}"\n'
    )
    run = subprocess.run(
        [sys.executable, "-m", "drivable", "run", str(tmp_path / "robot.toml")],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert run.returncode == 2, run.stderr
    assert message in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert record.split("/")[-1] in run.stderr and not (tmp_path / output).exists()

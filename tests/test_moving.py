"""A moving robot: each scan at its own pose. Poses in the sweep file, a trajectory that
interpolates them, wheel odometry's drift, and a driving sweep classified like a standing
one where its poses are known."""

import dataclasses
import math

import numpy as np
import pytest
from helpers import needs

from drivable.errors import InputError
from drivable.evaluate import reading_scores
from drivable.hardware import scan_plan
from drivable.pipeline import classify
from drivable.sim import build_scene, simulate_sweep
from drivable.sim.scanner import drive_along, wheel_odometry
from drivable.sweep import read_sweep, sweep_from_arrays, write_sweep
from drivable.trajectory import Trajectory, planar_poses, yaw_of


def test_a_trajectory_interpolates_position_and_heading_and_names_times_outside():
    """Two poses 1 s apart: (0, 0) heading 0 and (2, 0) heading 90 deg; at 0.25 s the robot
    is at (0.5, 0) heading 22.5 deg. Times outside are refused with the first of them."""
    traj = Trajectory([10.0, 11.0], planar_poses([[0, 0, 0], [2, 0, math.pi / 2]]))
    p = traj.at([10.25, 11.0])
    assert np.allclose(p[:, :3], [[0.5, 0, 0], [2, 0, 0]])
    assert np.allclose(yaw_of(p), [math.pi / 8, math.pi / 2])
    with pytest.raises(InputError, match=r"2 times lie outside the poses' 10.000-11.000 s .*9.500"):
        traj.at([9.5, 10.5, 11.5])


def test_wheel_odometry_drifts_as_its_errors_say():
    """8 m straight at 1 % distance error and 0.5 deg per metre: the odometry's end lies 8 cm
    off along the way and its heading 4 deg off (to rounding: the drift bends the path)."""
    true = drive_along((0.0, 0.0, 0.0), 0.5, np.arange(161) * 0.1)  # 8 m
    odo = wheel_odometry(true, np.random.default_rng(0))
    assert math.isclose(abs(math.hypot(*odo[-1, :2]) - 8.0), 0.08, abs_tol=0.01)
    assert math.isclose(abs(math.degrees(odo[-1, 2])), 4.0, abs_tol=1e-6)


def test_poses_round_trip_and_bad_poses_are_one_line(tmp_path):
    sweep, _ = simulate_sweep(build_scene("floor", 0), plan=scan_plan("nod", 10), seed=0)
    poses = planar_poses(np.column_stack([np.linspace(0, 1, 10), np.zeros(10), np.zeros(10)]))
    placed = dataclasses.replace(sweep, poses=poses)
    back = read_sweep(write_sweep(tmp_path / "s.npz", placed))
    assert np.array_equal(back.poses, poses)
    arrays = dict(np.load(tmp_path / "s.npz").items())
    for bad, says in (
        (poses[:5], r"'poses' must be \[10, 7\]"),
        (poses * [1, 1, 1, 1, 1, 1, 2], "has norm 2, not 1"),
        (np.where(np.arange(7) == 0, np.nan, poses), "a pose is not finite .scan 0."),
    ):
        with pytest.raises(InputError, match=says):
            sweep_from_arrays({**arrays, "poses": bad}, source="s.npz")


def test_a_sweep_at_the_origin_classifies_as_one_without_poses():
    """Identity poses place every reading where the sweep's own frame has it, lifted by the
    laser's height: the same labels for every reading and every cell."""
    sweep, _ = simulate_sweep(build_scene("arena", 2), seed=2)
    at_origin = dataclasses.replace(sweep, poses=planar_poses(np.zeros((sweep.shape[0], 3))))
    a, b = classify(sweep), classify(at_origin)
    assert np.array_equal(a.point_labels, b.point_labels)
    assert np.array_equal(a.grid.labels, b.grid.labels)
    assert np.allclose(b.sensor, [0.0, 0.0, 0.45])


def test_a_driving_sweep_with_its_poses_classifies_like_a_standing_one():
    """At 0.6 m/s through the course (a 2 s nod: 1.2 m driven), from three places along the
    lane: with each scan's exact pose the readings' obstacle F1 stays within 0.03 of the
    robot standing at the middle pose; placed at the sweep's end pose, as before, it is at
    least 0.015 lower (mean of the three; seed 5, not a seed the benchmark reports)."""
    scene, plan = build_scene("course", 5), scan_plan("nod", 20)

    def f1(sweep, truth):
        near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
        return reading_scores(classify(sweep).point_labels, truth.labels, near)["obstacle"]["f1"]

    stand, placed, before = [], [], []
    for x0 in (1.0, 3.0, 5.0):
        true = drive_along((x0, 0.0, 0.0), 0.6, np.arange(20) * 0.1)
        driving, truth = simulate_sweep(scene, plan=plan, seed=5, robot_pose=true)
        standing, s_truth = simulate_sweep(scene, plan=plan, seed=5, robot_pose=true[10])
        stand.append(f1(standing, s_truth))
        placed.append(f1(driving, truth))
        before.append(f1(dataclasses.replace(driving, poses=None), truth))
    stand, placed, before = np.mean(stand), np.mean(placed), np.mean(before)
    assert placed >= stand - 0.03, (stand, placed)
    assert placed >= before + 0.015, (before, placed)


def test_the_ros2_input_places_each_scan_at_the_odometry_of_its_stamp():
    """Odometry at 10 Hz of a robot driving 1 m/s along x: scans stamped between its
    messages take the interpolated pose; a sweep the odometry does not cover takes none."""
    from types import SimpleNamespace

    from drivable.runtime.ros2_modules import Ros2SweepSource

    source = Ros2SweepSource(SimpleNamespace(), mount=None)
    source.odometry = [(t, planar_poses([[t, 0.0, 0.0]])[0]) for t in np.arange(0, 2.05, 0.1)]
    poses = source._poses_at(np.array([0.25, 1.0, 1.93]))
    assert np.allclose(poses[:, 0], [0.25, 1.0, 1.93]) and np.allclose(poses[:, 6], 1.0)
    assert source._poses_at(np.array([1.9, 2.3])) is None  # past the odometry: not placed


def test_classify_refuses_a_sweep_with_bad_poses_in_one_line(tmp_path):
    from helpers import one_error_line, run_cli

    sweep, _ = simulate_sweep(build_scene("floor", 0), plan=scan_plan("nod", 10), seed=0)
    path = write_sweep(tmp_path / "s.npz", sweep)
    arrays = dict(np.load(path).items())
    np.savez(tmp_path / "bad.npz", **arrays, poses=np.zeros((10, 7)))  # qw 0: no rotation
    code, _, err = run_cli("classify", tmp_path / "bad.npz", "--out", tmp_path / "out")
    assert code == 2 and "the quaternion of scan 0 has norm 0" in one_error_line(err)
    assert not (tmp_path / "out").exists()


@needs("serial", reason="pip install 'drivable[devices]'")
@pytest.mark.slow
def test_a_simulated_robot_driving_while_it_scans_places_each_scan_by_its_odometry(tmp_path):
    """``drivable run --simulate course --drive 0.5``'s robot: the wheel odometry on its pty
    (``O t x y yaw`` lines, another clock than the host's) places each scan; each pose lies
    within the odometry's own error of where the robot truly was at that scan (1 % of the
    distance driven, plus 2.5 cm: the 20 Hz odometry and the scan's time stamp). Driving
    forward, the nod is taken from near to far: its tilt falls through the sweep."""
    from drivable.runtime import RobotSpec, build_robot

    spec = RobotSpec(
        tmp_path / "run", simulate="course", sweeps=3, laser_turn=0.02, scans=20, drive=(0.5, 0.0)
    )
    robot = build_robot(spec)
    assert robot.run(3, timeout=300) == 3
    drive = robot.rig.drive
    placed = near_to_far = 0
    for path in sorted((tmp_path / "run").glob("sweep_*.npz")):
        sweep = read_sweep(path)
        if sweep.poses is None:
            continue
        placed += 1
        true = np.array([drive.true_pose(t) for t in sweep.stamps])
        driven = np.hypot(*true[:, :2].T)
        err = np.hypot(*(sweep.poses[:, :2] - true[:, :2]).T)
        assert np.all(err <= 0.01 * driven + 0.025), (err, driven)
        assert true[-1, 0] > true[0, 0] + 0.1  # it moved during the sweep
        near_to_far += bool(np.all(np.diff(sweep.joints[:, 1]) < 0))
    assert placed >= 2 and near_to_far >= 2


@pytest.mark.parametrize(
    "args, says",
    [
        (["--ros2-in", "--drive", "0.3"], "give --simulate SCENE"),
        (["--simulate", "course", "--drive", "fast"], "is not SPEED[,TURN]"),
        (["--simulate", "course", "--drive", "9"], "SPEED 0-5 m/s"),
    ],
)
def test_a_bad_drive_is_one_line(tmp_path, args, says):
    from helpers import one_error_line, run_cli

    code, _, err = run_cli("run", *args, "--out", tmp_path / "run")
    assert code == 2 and says in one_error_line(err)
    assert not (tmp_path / "run").exists()


def test_simulate_drive_at_a_speed_writes_sweeps_placed_by_their_scans(tmp_path):
    """``drivable simulate drive --speed 1``: 8 m of the lane in 2 s nods, each sweep with
    the exact pose of every scan (1 m/s: 0.1 m a scan); ``poses.txt`` holds each sweep's end,
    and ``drivable map`` fuses the sweeps where their scans were."""
    from helpers import run_cli

    assert run_cli("simulate", "drive", "--speed", "1", "--out", tmp_path / "d")[0] == 0
    files = sorted((tmp_path / "d").glob("sweep_???.npz"))
    assert len(files) == 4
    sweeps = [read_sweep(p) for p in files]
    x = np.concatenate([s.poses[:, 0] for s in sweeps])
    assert np.allclose(x, np.arange(80) * 0.1)
    ends = np.loadtxt(tmp_path / "d" / "poses.txt")
    assert np.allclose(ends[:, 0], [1.9, 3.9, 5.9, 7.9])
    code, out, err = run_cli(
        "map", *files, "--poses", tmp_path / "d" / "poses.txt", "--out", tmp_path / "m"
    )
    assert code == 0, err
    with np.load(tmp_path / "m" / "grid.npz") as z:
        origin, shape = z["origin"], z["labels"].shape
    assert origin[0] + shape[1] * 0.1 > 7.9  # the map reaches the last sweep's end


def test_the_odometry_reader_tells_the_forward_speed():
    """From the poses of the last half second: along the heading, backwards negative."""
    from drivable.devices.odometry import OdometryReader

    class Silent:
        def read(self, n):
            import time

            time.sleep(0.01)
            return b""

        def close(self):
            pass

    reader = OdometryReader(Silent(), "test")
    try:
        assert reader.forward_speed() == 0.0
        heading = 0.7
        for k in range(21):  # 1 s at 20 Hz, 0.4 m/s along the heading
            t = 0.05 * k
            d = 0.4 * t
            reader.samples.append((t, d * math.cos(heading), d * math.sin(heading), heading))
        assert reader.forward_speed() == pytest.approx(0.4)
        reader.samples.clear()
        for k in range(21):  # reversing
            t = 0.05 * k
            reader.samples.append((t, -0.2 * t * math.cos(heading), -0.2 * t * math.sin(heading),
                                   heading))  # fmt: skip
        assert reader.forward_speed() == pytest.approx(-0.2)
    finally:
        reader.close()

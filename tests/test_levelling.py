"""Live levelling (thesis A.1.2): the robot reads the board's accelerometer before each sweep
and turns its plan so that the scan plane stands level; the sweep records gravity, so that
slopes are judged against it. Tested against the simulated head with the robot standing
tilted: its board's accelerometer reads that tilt through the firmware's protocol and the
ADXL335's scale (drivable.hardware.ADXL335)."""

from __future__ import annotations

import numpy as np
from helpers import needs

from drivable.runtime.bus import Module
from drivable.runtime.messages import DirectedScanResult

needs_serial = needs("serial", reason="pyserial: pip install 'drivable[devices]'")

TILT = (5.0, 4.0)  # roll, pitch (deg): the robot stands on a side slope, nose up


class Collect(Module):
    subscriptions = (DirectedScanResult,)

    def __init__(self):
        super().__init__("collect")
        self.results: list[DirectedScanResult] = []

    def handle(self, message):
        self.results.append(message)


def _run(tmp_path, **spec):
    from drivable.runtime.robot import build_robot
    from drivable.runtime.spec import RobotSpec

    robot = build_robot(
        RobotSpec(out=tmp_path / "run", simulate="floor", sweeps=1, scans=30, **spec)
    )
    collect = robot.dispatcher.add(Collect())
    rig = robot.rig
    assert robot.run(1, timeout=120) == 1
    return collect.results[0], rig


def _true_up(tilt) -> np.ndarray:
    from drivable.sim.scenes import build_scene

    scene = build_scene("floor", 0)
    from dataclasses import replace

    return replace(scene, robot_tilt=tilt).robot_rotation(0.0).T @ np.array([0.0, 0.0, 1.0])


@needs_serial
def test_a_tilted_robot_levels_its_scan_plane_before_the_sweep(tmp_path):
    from drivable import assemble, classify
    from drivable.devices.directed import level_joints
    from drivable.geometry import chain_transforms
    from drivable.labels import Label

    result, rig = _run(tmp_path, robot_tilt=TILT, levelling="before-sweep")
    up = _true_up(TILT)
    sweep = result.sweep
    # gravity from the board's accelerometer, through the firmware's sums and the datasheet
    err = np.degrees(np.arccos(np.clip(-sweep.gravity @ up, -1, 1)))
    assert err < 0.2, err
    np.testing.assert_allclose(result.levelled_deg, level_joints(up, rig.mount), atol=0.2)
    # the plan's (0, 0) tuple: the real laser's axis along the world's up, within the
    # servos' own error (their dead band of 7.5 ticks is 0.43 deg)
    first_real = np.radians(rig.real_deg[-len(sweep.ranges)])
    rot, _ = chain_transforms(rig.mount, first_real[None, :])
    world_axis = rig.scene.robot_rotation(0.0) @ rot[0][:, 2]
    assert np.degrees(np.arccos(world_axis[2])) < 0.5
    # the floor, in the cloud that the recorded gravity levels, lies flat at the laser's
    # height along the world's up (0.45 m along the robot's tilted z)
    cloud = assemble(sweep)
    height = cloud.points[:, 2]
    near = np.hypot(cloud.points[:, 0], cloud.points[:, 1]) < 3.0
    floor = near & (height < -0.3)
    assert floor.sum() > 2000
    laser_height = rig.sensor_height * up[2]
    assert abs(np.median(height[floor]) + laser_height) < 0.01
    assert np.std(height[floor]) < 0.015
    labels = classify(sweep).point_labels[cloud.index[floor]]
    assert np.mean(labels == Label.OBSTACLE) < 0.01
    assert np.mean(labels == Label.DRIVABLE) > 0.95


@needs_serial
def test_a_plan_the_joints_cannot_reach_names_each_tuple_it_skipped(tmp_path):
    """Nose down by 4 deg, levelling needs the tilt servo 4 deg above its zero: the thesis'
    servo reaches only 1.4 deg up (3475 ticks, offset 3500, 17.39 a degree; thesis 4.2). The
    tuples out of reach get no scan, and the result names each, and why (thesis A.1.3: one
    scan per tuple, or a reason)."""
    from drivable.hardware import TILT_SERVO

    result, _ = _run(tmp_path, robot_tilt=(0.0, -4.0), levelling="before-sweep")
    plan_tilt = np.linspace(0.0, 44.0, 30) + result.levelled_deg[1]
    reach = TILT_SERVO.ticks_per_degree * plan_tilt + TILT_SERVO.offset_ticks >= 3474.5
    assert (~reach).sum() >= 2
    assert np.array_equal(result.scan_of >= 0, reach)
    skipped = [i for i, why in result.notes if why.startswith("skipped")]
    assert skipped == np.flatnonzero(~reach).tolist()
    assert all("tilt" in why and "outside its reach of 3475-4375" in why for _, why in result.notes)
    assert len(result.sweep.ranges) == reach.sum()


@needs_serial
def test_drivable_scan_levels_by_the_boards_accelerometer(tmp_path):
    """``drivable scan --accel board``: the held laser levelled by the board's own
    accelerometer, the sweep recording its gravity."""
    from helpers import run_cli

    from drivable.devices.directed import level_joints
    from drivable.sim.rig import simulated_rig
    from drivable.sweep import read_sweep

    with simulated_rig("floor", robot_tilt=TILT) as rig:
        code, _, err = run_cli("scan", "--laser", rig.laser.path, "--servo", rig.board.path,
                               "--accel", "board", "--count", "3",
                               "--out", str(tmp_path / "held.npz"))  # fmt: skip
    assert code == 0, err
    sweep = read_sweep(tmp_path / "held.npz")
    up = _true_up(TILT)
    assert np.degrees(np.arccos(np.clip(-sweep.gravity @ up, -1, 1))) < 0.2
    np.testing.assert_allclose(np.degrees(sweep.joints[0]), level_joints(up, rig.mount), atol=0.1)
    code, _, err = run_cli("scan", "--laser", "/dev/null", "--accel", "board",
                           "--out", str(tmp_path / "x.npz"))  # fmt: skip
    assert code == 2 and "needs --servo" in err


@needs_serial
def test_a_levelling_no_tuple_of_the_plan_can_reach_scans_unlevelled_and_says_why(tmp_path):
    """Issue #48, 4: rolled 45 and pitched 45 deg, levelling would need the roll servo at
    -45 deg, beyond its reach (3475-4375 ticks): the devices are fine, so the sweep is taken
    unlevelled, at once, and the reason reaches the console; before, every try failed as a
    device fault and the run ended after --device-timeout as "laser: gone" (exit 3)."""
    lines = []
    from drivable.runtime.robot import build_robot
    from drivable.runtime.spec import RobotSpec

    robot = build_robot(
        RobotSpec(out=tmp_path / "run", simulate="floor", sweeps=1, scans=30,
                  robot_tilt=(45.0, 45.0), levelling="before-sweep"),
        lines.append,
    )  # fmt: skip
    collect = robot.dispatcher.add(Collect())
    assert robot.run(1, timeout=120) == 1 and robot.stopped_by is None
    assert collect.results[0].levelled_deg is None  # taken as the plan says
    said = [ln for ln in lines if ln.startswith("levelling: not levelled")]
    assert len(said) == 1 and "roll at -4" in said[0] and "outside its reach" in said[0]

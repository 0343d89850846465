"""Servo controllers, directed scans and levelling, against simulated peers: the board's
protocol on a pty, a Pololu Maestro peer written here from Pololu's documentation, and the
simulated sensor head whose every scan is cast at the servos' real angles."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import tty

import numpy as np
import pytest

serial = pytest.importorskip("serial", reason="pyserial: pip install 'drivable[devices]'")

from drivable.devices.directed import (  # noqa: E402
    GravityFilter,
    directed_sweep,
    gravity_of,
    level_joints,
    plan_commands,
)
from drivable.devices.scip import Urg  # noqa: E402
from drivable.devices.servo import (  # noqa: E402
    DrivableBoard,
    Maestro,
    ServoError,
    ServoJoint,
    open_controller,
)
from drivable.errors import InputError  # noqa: E402
from drivable.evaluate import evaluate_sim, reading_scores  # noqa: E402
from drivable.geometry import chain_transforms, roll_tilt_mount  # noqa: E402
from drivable.hardware import (  # noqa: E402
    ROLL_SERVO,
    TILT_SERVO,
    ServoModel,
    scan_plan,
)
from drivable.pipeline import classify  # noqa: E402
from drivable.sim.board import SimulatedServos  # noqa: E402
from drivable.sim.rig import simulated_rig  # noqa: E402
from drivable.sim.scanner import simulate_sweep  # noqa: E402
from drivable.sim.scenes import build_scene  # noqa: E402
from drivable.sim.servo import LiveServo  # noqa: E402
from drivable.sim.truth import label_hits  # noqa: E402
from drivable.sweep import read_sweep  # noqa: E402

# ----------------------------------------------------------------------------- the servo model


def test_live_servo_turns_at_its_speed_and_ignores_steps_inside_the_dead_band():
    quiet = ServoModel(settle_std_deg=0.0, jitter_std_deg=0.0, settle_bias_deg=0.0)
    servo = LiveServo(quiet, np.random.default_rng(0), ticks=3500)
    stands = servo.command(3500 + 174, now=10.0)  # 174 ticks = 10.005 deg
    turn = 174 / quiet.ticks_per_degree / quiet.speed_deg_s
    assert stands == pytest.approx(10.0 + turn + quiet.settle_s)
    assert servo.angle_at(10.0 + turn / 2) == pytest.approx(174 / quiet.ticks_per_degree / 2)
    assert servo.angle_at(stands) == pytest.approx(174 / quiet.ticks_per_degree)
    # 7 ticks from the last move: under the dead band of 7.5, nothing moves
    assert servo.command(3500 + 174 + 7, now=20.0) == 20.0  # it stands already
    assert servo.angle_at(21.0) == pytest.approx(174 / quiet.ticks_per_degree)
    assert quiet.settle_time(0.3) == 0.0  # 5.2 ticks: no move, no wait


# ----------------------------------------------------------------------------- the board


def test_board_driver_against_the_simulated_board():
    from drivable.sim.board import SimulatedBoard

    servos = SimulatedServos()
    with SimulatedBoard(servos) as sim:
        board = DrivableBoard.open(sim.path, timeout=1.0)
        try:
            assert board.firmware == "V 2 drivable-servo atmega8"
            assert board.get_ticks(1) == 0  # no pulse before the first command
            board.set_ticks(1, 4000)
            board.set_us(0, 2000.0)  # 2 ms = 3686.4 ticks
            assert board.get_ticks(1) == 4000 and board.get_ticks(0) == 3686
            assert servos.commands == [3686, 4000]
            with pytest.raises(ServoError, match="outside its limits"):
                board.set_ticks(0, 4400)
            board.set_limits(0, 3000, 4500)
            board.set_ticks(0, 4400)
            assert board.limits(0) == (3000, 4500)
            with pytest.raises(ServoError, match="no channel 2"):
                board.set_ticks(2, 4000)
        finally:
            board.close()


def test_board_driver_refuses_a_reply_with_a_bad_checksum_and_a_silent_port():
    master, slave = os.openpty()
    tty.setraw(slave)
    port = serial.Serial(os.ttyname(slave), timeout=0.3)
    try:
        board = DrivableBoard(port, name="fake")
        os.write(master, b"V 2 drivable-servo atmega8*00\n")
        with pytest.raises(ServoError, match="bad checksum"):
            board._request("V", "V")
        with pytest.raises(ServoError, match="no answer"):
            board.get_ticks(0)
    finally:
        port.close()
        os.close(master)
        os.close(slave)


# ----------------------------------------------------------------------------- the Maestro


class MaestroPeer(threading.Thread):
    """A Pololu Maestro's compact protocol as its user's guide gives it: 0x84 channel
    target-low-7-bits target-high-7-bits sets a target in quarter-microseconds; 0x90 channel
    answers the position, low byte first; 0xA1 answers the error bits, two bytes."""

    def __init__(self):
        super().__init__(daemon=True)
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        tty.setraw(self.master)
        self.path = os.ttyname(self.slave)
        self.targets = [0] * 6
        self.start()

    def _read(self, n):
        data = b""
        while len(data) < n:
            chunk = os.read(self.master, n - len(data))
            if not chunk:
                raise EOFError
            data += chunk
        return data

    def run(self):
        try:
            while True:
                cmd = self._read(1)[0]
                if cmd == 0x84:
                    ch, lo, hi = self._read(3)
                    self.targets[ch] = lo | hi << 7
                elif cmd == 0x90:
                    q = self.targets[self._read(1)[0]]
                    os.write(self.master, bytes([q & 0xFF, q >> 8]))
                elif cmd == 0xA1:
                    os.write(self.master, b"\x00\x00")
        except (OSError, EOFError):
            pass

    def close(self):
        for fd in (self.master, self.slave):
            os.close(fd)


def test_maestro_driver_speaks_the_compact_protocol():
    peer = MaestroPeer()
    try:
        maestro = open_controller(f"{peer.path}:maestro", timeout=0.5)
        assert isinstance(maestro, Maestro)
        maestro.set_ticks(1, 3500)  # 1898.9 us = 7595.5 quarter-us -> 7596
        maestro.set_us(0, 1500.0)
        assert maestro.get_ticks(1) == 3500  # read back as the nearest tick
        assert peer.targets[:2] == [6000, round(3500 * 4 / 1.8432)]
        assert maestro.get_us(0) == pytest.approx(1500.0, abs=0.3)
        maestro.close()
    finally:
        peer.close()


def test_maestro_open_refuses_a_port_where_no_maestro_answers():
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        with pytest.raises(ServoError, match="no Maestro answers"):
            Maestro.open(os.ttyname(slave), timeout=0.2)
    finally:
        os.close(master)
        os.close(slave)


def test_controller_spec_names_the_kind():
    with pytest.raises(InputError, match="unknown servo controller kind 'pca9685'"):
        open_controller("/dev/ttyUSB0:pca9685")


# ----------------------------------------------------------------------------- the planner


def _joints(controller=None):
    controller = controller or SimulatedServos()
    return [ServoJoint(controller, 0, ROLL_SERVO), ServoJoint(controller, 1, TILT_SERVO)]


def test_planner_keeps_the_thesis_nod_whole():
    """86 scans over 44 deg: 9 ticks a step, above the 7.5-tick dead band (thesis 4.2.2)."""
    commands = plan_commands(scan_plan("nod"), _joints())
    assert len(commands.pwm) == 86 and commands.held == commands.dropped == 0
    assert np.all(np.diff(commands.pwm[:, 1]) >= 7.5)


def test_planner_merges_steps_under_the_dead_band_and_refuses_on_request():
    plan = scan_plan("nod", 200)  # 3.8 ticks a step
    commands = plan_commands(plan, _joints())
    steps = np.diff(commands.pwm[:, 1])
    assert np.all(steps >= 7.5)  # every scan kept moves the servo
    assert len(commands.pwm) + commands.dropped == 200
    assert commands.pwm[0, 1] == TILT_SERVO.ticks(0.0)
    assert "merged" in commands.summary()
    assert commands.scan_of.min() == 0 and len(commands.notes) == commands.dropped
    with pytest.raises(InputError, match="under its dead band of 7.5"):
        plan_commands(plan, _joints(), policy="refuse")


def test_planner_holds_one_joint_while_the_other_moves():
    plan = np.array([[0.0, 0.0], [0.2, 5.0], [0.4, 10.0], [0.6, 15.0]])  # roll 3.5 ticks a step
    commands = plan_commands(plan, _joints())
    assert len(commands.pwm) == 4 and commands.dropped == 0
    roll = commands.pwm[:, 0]
    # 0.2 deg = 3.5 ticks: held at 3 and 7 ticks, moved once the 7.5 are met (10 ticks)
    assert list(roll - roll[0]) == [0, 0, 0, 10]
    assert commands.held == 2


# ----------------------------------------------------------------------------- levelling


@pytest.mark.parametrize("accel", [(0.0, 0.0, 9.81), (1.2, -0.8, 9.7), (-2.0, 1.5, 9.5)])
def test_level_joints_put_the_scan_plane_level(accel):
    mount = roll_tilt_mount()
    q = level_joints(accel, mount)
    rot, _ = chain_transforms(mount, np.radians(q)[None, :])
    up = np.asarray(accel) / np.linalg.norm(accel)
    assert rot[0][:, 2] @ up == pytest.approx(1.0, abs=1e-9)  # the plane's normal is up
    assert gravity_of(accel) == pytest.approx(-up)


def test_gravity_filter_removes_vibration():
    rng = np.random.default_rng(0)
    f = GravityFilter(tau=0.5, rate=50.0)
    g = np.array([0.5, -0.3, 9.79])
    for _ in range(500):
        value = f.update(g + rng.normal(0.0, 1.0, 3))
    assert np.linalg.norm(value - g) < 0.3  # 1 m/s^2 of shaking down to a tenth or so


def test_level_joints_refuse_a_reading_without_direction():
    with pytest.raises(InputError, match="without a direction"):
        level_joints((0.0, 0.0, 0.0))


# ----------------------------------------------------------------------------- directed scans


def _reading_truth(rig, sweep):
    """Per-reading truth of a recorded sweep: the scene's labels where each beam, at the real
    angles the rig scanned with, meets a surface (invalid readings unlabelled)."""
    from drivable.hardware import HOKUYO_URG04LX
    from drivable.sim.scanner import _cast_rays

    real = np.array(rig.real_deg)
    rays = _cast_rays(rig.scene, rig.mount, real, rig.sensor_height, HOKUYO_URG04LX, (0, 0, 0))
    hit = rays.origins + rays.dirs * np.where(np.isfinite(rays.t), rays.t, np.nan)[:, None]
    labels, _ = label_hits(rig.scene, hit, rays.box, rays.normal, 20.0)
    labels = labels.reshape(sweep.shape)
    labels[~np.isfinite(sweep.ranges) | (sweep.ranges < 0.02)] = 0
    return labels, (hit - rays.sensor).reshape(*sweep.shape, 3)


@pytest.mark.slow
def test_directed_scan_of_the_simulated_head_scores_like_the_simulator(tmp_path):
    """The whole chain: plan -> board -> servos (dead band, settling) -> laser cast at their
    real angles -> SCIP -> sweep file -> classification, scored against the scene's truth.
    Its obstacle F1 is the simulator's own for the same scene and plan, within 0.02."""
    with simulated_rig("stepfield", seed=0, scan_period=0.005) as rig:
        urg = Urg.open(rig.laser.path, timeout=10.0)
        board = DrivableBoard.open(rig.board.path)
        try:
            urg.start()
            sweep, commands = directed_sweep(urg, _joints(board), scan_plan("nod"), mount=rig.mount)
        finally:
            urg.close()
            board.close()
        assert len(rig.real_deg) == 86 == sweep.shape[0]
        # the servos stood where commanded, within their bias and spread (thesis 4.2.3)
        err = np.array(rig.real_deg)[:, 1] - np.degrees(sweep.joints[:, 1])
        assert np.abs(err).max() < 0.8 and abs(err.mean()) < 0.3
        from drivable.sweep import write_sweep

        write_sweep(tmp_path / "sweep.npz", sweep)
        recorded = read_sweep(tmp_path / "sweep.npz")
        assert np.array_equal(recorded.pwm, commands.pwm)
        truth, points = _reading_truth(rig, recorded)

    result = classify(recorded)
    dist = np.hypot(points[..., 0], points[..., 1]).reshape(-1)
    device = reading_scores(result.point_labels.reshape(-1), truth.reshape(-1), dist <= 3.5)

    sim_sweep, sim_truth = simulate_sweep(build_scene("stepfield", 0), plan="nod", seed=0)
    simulated = evaluate_sim(classify(sim_sweep).point_labels, sim_truth)["overall"]
    assert simulated["obstacle"]["f1"] > 0.8
    assert abs(device["obstacle"]["f1"] - simulated["obstacle"]["f1"]) <= 0.02


def test_directed_scan_waits_for_the_servos_to_stand():
    """Scans taken before the servo stands would be cast mid-turn: the wait must cover the
    model's settle time (here a slow servo, 60 deg/s)."""
    slow = TILT_SERVO.model_copy(update={"speed_deg_s": 60.0})
    with simulated_rig("floor", scan_period=0.002) as rig:
        rig.servos.models = (ROLL_SERVO, slow)
        for s, m in zip(rig.servos.servos, rig.servos.models):
            s.model = m
        urg = Urg.open(rig.laser.path, timeout=10.0)
        urg.start()
        joints = [ServoJoint(rig.servos, 0, ROLL_SERVO), ServoJoint(rig.servos, 1, slow)]
        plan = np.array([[0.0, 0.0], [0.0, 20.0], [0.0, 5.0]])
        sweep, _ = directed_sweep(urg, joints, plan, mount=rig.mount, readback=True)
        urg.close()
        real = np.array(rig.real_deg)[:, 1]
        assert np.abs(real - plan[:, 1]).max() < 0.8  # never mid-turn (it is 15-20 deg long)


@pytest.mark.slow
def test_drivable_scan_directed_on_the_simulated_device(tmp_path):
    """`drivable simulate device` in one process, `drivable scan --servo --plan` in another."""
    sim = subprocess.Popen(
        [sys.executable, "-m", "drivable", "simulate", "device", "stepfield", "--tilt", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        laser, board = sim.stdout.readline().strip(), sim.stdout.readline().strip()
        out = tmp_path / "sweep.npz"
        run = subprocess.run(
            [sys.executable, "-m", "drivable", "scan", "--laser", laser, "--servo", board,
             "--plan", "nod", "--scans", "30", "--accel", "0,0,9.81", "--out", str(out)],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert run.returncode == 0, run.stderr
        assert "30 scans x 682 beams" in " ".join(run.stdout.split())
        sweep = read_sweep(out)
        assert sweep.pwm.shape == (30, 2) and sweep.stamps.shape == (30,)
        assert np.all(np.diff(sweep.stamps) > 0)
        assert sweep.gravity == pytest.approx([0.0, 0.0, -1.0])
        assert np.degrees(sweep.joints[-1, 1]) == pytest.approx(44.0, abs=0.06)
        bad = subprocess.run(
            [sys.executable, "-m", "drivable", "scan", "--laser", laser, "--plan", "nod",
             "--out", str(tmp_path / "x.npz")],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert bad.returncode == 2 and "needs the servo controller" in bad.stderr
        assert len(bad.stderr.strip().splitlines()) == 1
    finally:
        sim.terminate()
        sim.wait(timeout=10)

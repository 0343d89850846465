import numpy as np
import pytest

from drivable.hardware import ServoModel, pwm_to_seconds
from drivable.labels import Label
from drivable.sim import build_scene, read_truth, simulate_sweep, write_truth
from drivable.sim.raycast import cast
from drivable.sim.scanner import simulate_calibration
from drivable.sim.scene import OBSTACLE, Box, Scene
from drivable.sweep import assemble, write_sweep

H = 0.45


@pytest.fixture(scope="module")
def floor_sweep():
    return simulate_sweep(build_scene("floor"), seed=3, sensor_height=H)


def test_flat_floor_assembles_at_its_height(floor_sweep):
    sweep, truth = floor_sweep
    floor_idx = [i for i, n in enumerate(truth.surface_names) if n == "floor"][0]
    on_floor = (truth.surface.ravel() == floor_idx) & (truth.labels.ravel() == Label.DRIVABLE)
    # with the real servo angles the only error is range noise (~1 cm, 1 % beyond 1 m)
    real = assemble(sweep.with_joints(truth.true_joints))
    sel = np.isin(real.index, np.flatnonzero(on_floor))
    z = real.points[sel, 2]
    d = np.linalg.norm(real.points[sel], axis=1)
    assert np.all(np.abs(z + H) < 4 * np.maximum(0.01, 0.01 * d) + 0.002)
    assert abs(np.median(z) + H) < 0.003
    # with the commanded angles the servo's settling error adds about 0.2 deg of tilt
    cmd = assemble(sweep)
    zc = cmd.points[np.isin(cmd.index, np.flatnonzero(on_floor)), 2]
    assert abs(np.median(zc) + H) < 0.02


def test_box_hits_only_its_faces():
    box = Box.aligned((1.0, -0.2, 0.0), (1.4, 0.3, 0.3), OBSTACLE, "box", yaw=0.4)
    scene = Scene("one box", "", [box])
    sweep, truth = simulate_sweep(scene, seed=0, sensor_height=H)
    hits = truth.surface.ravel() == 0
    assert hits.sum() > 100
    world = truth.points.reshape(-1, 3)[hits].astype(float) + [0, 0, H]
    local = (world - box.center) @ box.rotation
    on_face = np.isclose(np.abs(local), box.half, atol=2e-5).any(axis=1)
    inside = (np.abs(local) <= box.half + 2e-5).all(axis=1)
    assert on_face.all() and inside.all()
    # everything else missed the only box: error codes of 0-19 mm, never a valid range
    missed = truth.surface.ravel() == -1
    assert np.all(sweep.ranges.ravel()[missed] < 0.02)
    assert not sweep.valid_mask().ravel()[missed].any()


def test_ray_cast_exact_distance():
    box = Box.aligned((2.0, -1.0, -1.0), (3.0, 1.0, 1.0), OBSTACLE, "b")
    t, k, n = cast(np.zeros((2, 3)), np.array([[1.0, 0, 0], [-1.0, 0, 0]]), [box])
    assert t[0] == pytest.approx(2.0) and k[0] == 0 and np.allclose(n[0], [-1, 0, 0])
    assert np.isinf(t[1]) and k[1] == -1


def test_same_seed_same_sweep_byte_for_byte(tmp_path):
    scene = build_scene("stepfield", seed=4)
    a, _ = simulate_sweep(scene, seed=9)
    b, _ = simulate_sweep(build_scene("stepfield", seed=4), seed=9)
    pa, pb = write_sweep(tmp_path / "a.npz", a), write_sweep(tmp_path / "b.npz", b)
    assert pa.read_bytes() == pb.read_bytes()
    c, _ = simulate_sweep(scene, seed=10)
    assert not np.array_equal(a.ranges, c.ranges)


def test_servo_dead_band_stairs():
    """A slow sweep, one tick per command: the servo moves only every dead band (Fig. 4.4)."""
    servo = ServoModel(settle_std_deg=0.0, jitter_std_deg=0.0, settle_bias_deg=0.0)
    cmds = np.arange(3600, 3700)
    real = servo.run(cmds, np.random.default_rng(0))
    jumps = np.flatnonzero(np.diff(real) != 0) + 1
    steps = np.diff(cmds[jumps])
    assert np.all(steps == 8)  # dead band of 7.5 ticks -> moves every 8th tick
    np.testing.assert_allclose(np.diff(real[jumps]), 8 / servo.ticks_per_degree)
    # where it ends depends on where it came from: the same command from above and below
    biased = ServoModel(settle_std_deg=0.0, jitter_std_deg=0.0)
    up = biased.run(np.array([3500, 3700]), np.random.default_rng(0))[-1]
    down = biased.run(np.array([3900, 3700]), np.random.default_rng(0))[-1]
    assert down - up == pytest.approx(2 * biased.settle_bias_deg)


def test_pwm_clock():
    assert pwm_to_seconds(1843) == pytest.approx(1e-3, rel=1e-3)  # thesis 4.2.1


@pytest.mark.parametrize(
    "name",
    [
        "stepfield",
        "bar",
        "box",
        "cliff",
        "hole",
        "stairs",
        "slotted",
        "ramp15",
        "ramp30",
        "wall",
        "arena",
        "cliff_angled",
        "slotted_box",
        "incline",
    ],
)
def test_scene_truth_has_both_classes(name):
    sweep, truth = simulate_sweep(build_scene(name), seed=1)
    counts = np.bincount(truth.labels.ravel(), minlength=3)
    assert counts[Label.DRIVABLE] > 1000 and counts[Label.OBSTACLE] > 100
    # invalid readings never carry a truth label
    assert np.all(truth.labels[~sweep.valid_mask()] == 0)


def test_steep_ramp_is_obstacle_and_gentle_is_not():
    for slope, expect in ((15, Label.DRIVABLE), (30, Label.OBSTACLE)):
        scene = build_scene(f"ramp{slope}")
        _, truth = simulate_sweep(scene, seed=2)
        ramp = truth.surface_names.index("ramp")
        top = (truth.surface == ramp) & (truth.labels != 0)
        values, counts = np.unique(truth.labels[top], return_counts=True)
        assert values[np.argmax(counts)] == expect


def test_truth_file_round_trip(tmp_path, floor_sweep):
    _, truth = floor_sweep
    back = read_truth(write_truth(tmp_path / "t.npz", truth))
    np.testing.assert_array_equal(back.labels, truth.labels)
    np.testing.assert_array_equal(back.cell_labels, truth.cell_labels)
    assert back.scene == "floor" and back.sensor_height == H


def test_calibration_log_geometry():
    log = simulate_calibration("tilt", n_pwm=20, repeats=2, seed=0)
    assert log["ranges"].shape[:2] == (log["pwm"].size, 2)
    # beam at phi ~ 0 meets the floor at d = (h + r cos b) / sin b (to noise)
    b = np.radians(log["true_angles_deg"])
    h, r = float(log["axis_height"]), float(log["radius"])
    phi = log["angle_min"] + log["angle_increment"] * np.arange(log["ranges"].shape[2])
    i0 = np.argmin(np.abs(phi))
    d = log["ranges"][:, :, i0] * np.cos(phi[i0])
    expect = (h + r * np.cos(b)) / np.sin(b)
    assert np.median(np.abs(d - expect) / expect) < 0.02


def test_broad_phase_finds_every_hit():
    """The scan-plane and beam-angle culling changes nothing against brute force."""
    from drivable.geometry import chain_transforms, roll_tilt_mount
    from drivable.hardware import HOKUYO_URG04LX as laser
    from drivable.sim.scanner import _scan_plane_candidates

    scene = build_scene("arena", seed=2)
    joints = np.radians(np.stack([np.linspace(-20, 20, 15), np.linspace(0, 44, 15)], axis=1))
    rot, trans = chain_transforms(roll_tilt_mount(), joints)
    origins_s = trans + [0, 0, H]
    phi = laser.beam_angles
    dirs = (
        np.cos(phi)[None, :, None] * rot[:, None, :, 0]
        + np.sin(phi)[None, :, None] * rot[:, None, :, 1]
    ).reshape(-1, 3)
    origins = np.repeat(origins_s, phi.size, axis=0)
    brute = cast(origins, dirs, scene.boxes)
    culled = cast(origins, dirs, scene.boxes, _scan_plane_candidates(origins_s, rot, laser))
    np.testing.assert_array_equal(brute[1], culled[1])
    np.testing.assert_array_equal(brute[0], culled[0])


def test_bad_truth_files_are_input_errors(tmp_path):
    from drivable.errors import InputError

    junk = tmp_path / "t.truth.npz"
    junk.write_text("not a zip")
    with pytest.raises(InputError, match="not an .npz .zip. file"):
        read_truth(junk)
    with pytest.raises(InputError, match="no such file"):
        read_truth(tmp_path / "missing.truth.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(InputError, match="not a drivable truth file"):
        read_truth(tmp_path / "other.npz")

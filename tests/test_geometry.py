import dataclasses

import numpy as np
import pytest

from drivable.geometry import (
    Joint,
    Mount,
    axis_rotation,
    beam_directions,
    chain_transforms,
    pan_tilt_mount,
    roll_tilt_mount,
)
from drivable.sweep import Sweep, assemble


# the thesis' homogeneous matrices of 3.2.1, written out as the thesis prints them
def rot_x(g):
    c, s = np.cos(g), np.sin(g)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(b):
    c, s = np.cos(b), np.sin(b)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def translation(t):
    m = np.eye(4)
    m[:3, 3] = t
    return m


def laser_point(d, phi):
    """Eq. 3.1: (d cos phi, d sin phi, 0, 1)."""
    return np.array([d * np.cos(phi), d * np.sin(phi), 0.0, 1.0])


def _sweep(ranges, joints, mount, angle_min=-1.0, inc=0.01):
    return Sweep(np.asarray(ranges, np.float32), angle_min, inc, mount, np.asarray(joints, float))


def test_all_joints_zero_gives_laser_point():
    """Thesis, below eq. 3.4: with all angles zero, p_L3D = p_L."""
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.1, 5.0, size=(3, 50))
    for mount in (roll_tilt_mount(0.07, 0.05), pan_tilt_mount(0.03, 0.05)):
        sw = _sweep(ranges, np.zeros((3, 2)), mount)
        cloud = assemble(sw)
        phi = sw.beam_angles[cloud.index % 50]
        d = sw.ranges.reshape(-1)[cloud.index].astype(float)
        expected = np.stack([d * np.cos(phi), d * np.sin(phi), np.zeros_like(d)], axis=1)
        np.testing.assert_allclose(cloud.points, expected, atol=1e-12)


@pytest.mark.parametrize("beta_deg", [5.0, 12.5, 30.0, 60.0])
def test_tilted_beam_meets_floor(beta_deg):
    """Tilt beta about an axis r below the laser centre, floor h below the axis: the beam at
    phi = 0 meets the floor at d = (h + r cos beta) / sin beta, i.e. at z = -(h + r) and
    x = r sin beta + d cos beta."""
    r, h = 0.04, 0.35
    beta = np.radians(beta_deg)
    d = (h + r * np.cos(beta)) / np.sin(beta)
    mount = Mount((Joint("tilt", "y", (0.0, 0.0, -r)),))
    # float32 ranges would round d: use float64 through assemble_points via a float64 sweep
    sw = Sweep(np.array([[d]], dtype=np.float64), 0.0, 0.01, mount, np.array([[beta]]))
    p = assemble(sw).points[0]
    assert abs(p[2] - (-(h + r))) < 1e-9
    assert abs(p[0] - (r * np.sin(beta) + d * np.cos(beta))) < 1e-9
    assert abs(p[1]) < 1e-12


def test_roll_tilt_hand_computed_point():
    # roll gamma = 20 deg about x through (0,0,-0.06); tilt beta = 15 deg about y through
    # (0,0,-0.04); reading d = 2 m at phi = 30 deg.
    g, b, phi, d = np.radians(20), np.radians(15), np.radians(30), 2.0
    rx, ry = 0.06, 0.04
    pl = np.array([d * np.cos(phi), d * np.sin(phi), 0.0])
    # inner joint first: tilt
    q = np.array([0, 0, -ry]) + rot_y(b)[:3, :3] @ (pl - np.array([0, 0, -ry]))
    p = np.array([0, 0, -rx]) + rot_x(g)[:3, :3] @ (q - np.array([0, 0, -rx]))
    # the same by hand, written out
    x1 = np.cos(b) * pl[0] + np.sin(b) * (pl[2] + ry)
    z1 = -np.sin(b) * pl[0] + np.cos(b) * (pl[2] + ry) - ry
    y1 = pl[1]
    y2 = np.cos(g) * y1 - np.sin(g) * (z1 + rx)
    z2 = np.sin(g) * y1 + np.cos(g) * (z1 + rx) - rx
    np.testing.assert_allclose(p, [x1, y2, z2], atol=1e-12)
    sw = Sweep(np.array([[d]]), phi, 0.01, roll_tilt_mount(rx, ry), np.array([[g, b]]))
    np.testing.assert_allclose(assemble(sw).points[0], [x1, y2, z2], atol=1e-12)


def test_pan_tilt_hand_computed_point():
    a, b, phi, d = np.radians(-25), np.radians(10), np.radians(-40), 3.0
    rz, ry = 0.03, 0.05
    pl = np.array([d * np.cos(phi), d * np.sin(phi), 0.0])
    x1 = np.cos(b) * pl[0] + np.sin(b) * ry
    z1 = -np.sin(b) * pl[0] + np.cos(b) * ry - ry
    y1 = pl[1]
    x2 = np.cos(a) * x1 - np.sin(a) * (y1 - rz)
    y2 = np.sin(a) * x1 + np.cos(a) * (y1 - rz) + rz
    sw = Sweep(np.array([[d]]), phi, 0.01, pan_tilt_mount(rz, ry), np.array([[a, b]]))
    np.testing.assert_allclose(assemble(sw).points[0], [x2, y2, z1], atol=1e-12)


def test_chain_matches_homogeneous_matrix_product():
    """The vectorised chain equals the thesis' 4x4 product T(c) R T(-c) per joint."""
    rng = np.random.default_rng(3)
    mount = Mount(
        (
            Joint("a", "z", (0.1, -0.2, 0.05)),
            Joint("b", "x", (0.0, 0.3, -0.1)),
            Joint("c", "y", (0.02, 0.0, -0.04)),
        )
    )
    joints = rng.uniform(-1, 1, size=(5, 3))
    rot, trans = chain_transforms(mount, joints)
    rots = {"x": rot_x, "y": rot_y, "z": rot_z}
    for s in range(5):
        m = np.eye(4)
        for j, joint in enumerate(mount.joints):
            c = np.array(joint.offset)
            m = m @ translation(c) @ rots[joint.axis](joints[s, j]) @ translation(-c)
        np.testing.assert_allclose(rot[s], m[:3, :3], atol=1e-12)
        np.testing.assert_allclose(trans[s], m[:3, 3], atol=1e-12)
        # and a reading through the whole 4x4 chain (eq. 3.1, then eqs. 3.2-3.4)
        d, phi = 2.0, 0.3
        sw = Sweep(np.array([[d]]), phi, 0.01, mount, joints[s : s + 1])
        np.testing.assert_allclose(
            assemble(sw).points[0], (m @ laser_point(d, phi))[:3], atol=1e-12
        )


def test_axis_rotations_are_the_thesis_matrices():
    for axis, ref in (("x", rot_x), ("y", rot_y), ("z", rot_z)):
        np.testing.assert_allclose(axis_rotation(axis, 0.7), ref(0.7)[:3, :3], atol=1e-15)
    batch = axis_rotation("z", np.array([0.0, np.pi / 2]))
    np.testing.assert_allclose(batch[1] @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-15)
    with pytest.raises(ValueError):
        axis_rotation("w", 0.1)


def test_beam_directions_point_at_the_readings():
    """The unit direction of eq. 3.1 turned by the scan's rotation: a reading d along it
    (from the scan's origin) is the assembled point."""
    rng = np.random.default_rng(4)
    mount = roll_tilt_mount(0.06, 0.04)
    joints = rng.uniform(-0.5, 0.5, (4, 2))
    rot, trans = chain_transforms(mount, joints)
    phi = np.linspace(-2.0, 2.0, 9)
    dirs = beam_directions(rot, phi)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1.0, atol=1e-15)
    ranges = rng.uniform(0.5, 4.0, (4, 9))
    sw = Sweep(ranges, phi[0], phi[1] - phi[0], mount, joints)
    expected = trans[:, None, :] + ranges[..., None] * dirs
    np.testing.assert_allclose(assemble(sw).points, expected.reshape(-1, 3), atol=1e-12)


def test_positive_tilt_looks_down():
    sw = _sweep([[1.0]], [[0.0, 0.2]], roll_tilt_mount(), angle_min=0.0)
    assert assemble(sw).points[0, 2] < 0


def test_invalid_readings_never_become_points():
    ranges = np.array([[1.0, np.nan, 0.01, np.inf, 0.0, 2.0]], np.float32)
    sw = _sweep(ranges, [[0.0, 0.0]], roll_tilt_mount())
    cloud = assemble(sw)
    assert cloud.index.tolist() == [0, 5]
    labels = cloud.per_reading(np.array([7, 9], np.uint8))
    assert labels.tolist() == [7, 0, 0, 0, 0, 9]


def test_per_beam_joint_angles():
    """A sweep with one joint angle per beam assembles each reading through its own chain:
    the same as a sweep of one-beam scans at those angles."""
    rng = np.random.default_rng(5)
    mount = roll_tilt_mount(0.06, 0.04)
    s, b = 3, 7
    joints = rng.uniform(-0.5, 0.5, (s, b, 2))
    ranges = rng.uniform(0.5, 4.0, (s, b))
    phi0, inc = -0.6, 0.2
    per_beam = assemble(Sweep(ranges, phi0, inc, mount, joints))
    for k in range(s * b):
        row, col = divmod(k, b)
        one = Sweep(
            ranges[row : row + 1, col : col + 1],
            phi0 + col * inc,
            inc,
            mount,
            joints[row, col][None, :],
        )
        np.testing.assert_allclose(per_beam.points[k], assemble(one).points[0], atol=1e-12)
    rot, trans = chain_transforms(mount, joints.reshape(-1, 2))
    dirs = beam_directions(rot.reshape(s, b, 3, 3), phi0 + inc * np.arange(b))
    expected = trans.reshape(s, b, 3) + ranges[..., None] * dirs
    np.testing.assert_allclose(per_beam.points, expected.reshape(-1, 3), atol=1e-12)


def test_gravity_levels_a_pitched_robot():
    """A robot pitched 25 deg (an extra outer joint at a fixed angle): in its own frame the
    floor is a 25 deg slope, steeper than it may drive. With the gravity an IMU would have
    measured recorded in the sweep, the floor is level again and drivable."""
    from drivable.evaluate import reading_scores
    from drivable.geometry import axis_rotation
    from drivable.pipeline import classify
    from drivable.sim import build_scene, simulate_sweep
    from drivable.sweep import leveling_rotation

    sweep, truth = simulate_sweep(build_scene("floor", 1), seed=1)
    pitch = np.radians(-25.0)
    body = Joint("body", "y", (0.0, 0.0, 0.0))
    mount = Mount((body, *sweep.mount.joints), sweep.mount.sensor_height, "pitched")
    joints = np.column_stack([np.full(sweep.shape[0], pitch), sweep.joints])
    pitched = Sweep(
        sweep.ranges,
        sweep.angle_min,
        sweep.angle_increment,
        mount,
        joints,
        range_min=sweep.range_min,
        range_max=sweep.range_max,
    )
    gravity = axis_rotation("y", pitch) @ np.array([0.0, 0.0, -1.0])
    np.testing.assert_allclose(leveling_rotation(gravity) @ gravity, [0, 0, -1], atol=1e-12)
    leveled = dataclasses.replace(pitched, gravity=gravity)
    np.testing.assert_allclose(assemble(leveled).points, assemble(sweep).points, atol=1e-9)
    near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
    tilted = reading_scores(classify(pitched).point_labels, truth.labels, near)
    level = reading_scores(classify(leveled).point_labels, truth.labels, near)
    assert tilted["drivable"]["recall"] < 0.3  # the floor looks like a 25 deg slope
    assert level["drivable"]["f1"] > 0.99 and level["false_obstacle_rate"] < 0.01

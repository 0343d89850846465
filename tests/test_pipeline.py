"""The classifiers on simulated scenes with known answers (thesis 4.3), and bad input."""

import numpy as np
import pytest

from drivable.errors import InputError
from drivable.evaluate import cliff_edge_recall, reading_scores
from drivable.labels import Label
from drivable.pipeline import classify
from drivable.sim import build_scene, simulate_sweep


@pytest.fixture(scope="module")
def scenes():
    out = {}
    for name in ("stepfield", "bar", "ramp15", "cliff", "floor", "slotted"):
        out[name] = simulate_sweep(build_scene(name, 1), seed=1)
    return out


def _scores(scenes, name, method):
    sweep, truth = scenes[name]
    res = classify(sweep, method=method)
    near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
    return res, truth, reading_scores(res.point_labels, truth.labels, near)


@pytest.mark.parametrize("method,min_f1", [("variance", 0.95), ("pca", 0.97), ("fused", 0.99)])
def test_stepfield_is_found(scenes, method, min_f1):
    res, truth, sc = _scores(scenes, "stepfield", method)
    posts = np.array([n.startswith("post") for n in truth.surface_names + ["-"]])[truth.surface]
    found = np.mean(res.point_labels.reshape(truth.labels.shape)[posts & (truth.labels == 2)] == 2)
    assert found > 0.8
    assert sc["obstacle"]["f1"] >= min_f1
    assert sc["false_obstacle_rate"] < 0.005


@pytest.mark.parametrize(
    "plan, min_f1, first_joint",
    [("roll", 0.98, (-25, 25)), ("roll90", 0.97, (-90, 90)), ("pan", 0.93, (-60, 60))],
)
def test_other_scan_plans_find_the_stepfield(plan, min_f1, first_joint):
    """The thesis' other motions (Figs. 4.2, 3.2): a roll at 30 deg tilt, a tilt sweep with
    the laser rolled to +90 and -90 deg, a pan-tilt mount panning. Each reaches the angles
    it asks for (the wide servo where the thesis' cannot), is assembled through its own
    mount and classified as well as the nod."""
    sweep, truth = simulate_sweep(build_scene("stepfield", 1), seed=1, plan=plan)
    assert sweep.mount.name == ("pan-tilt" if plan == "pan" else "roll-tilt")
    first = np.degrees(sweep.joints[:, 0])
    assert first.min() == pytest.approx(first_joint[0], abs=0.1)
    assert first.max() == pytest.approx(first_joint[1], abs=0.1)
    assert "clipped" not in sweep.source
    res = classify(sweep)
    near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
    sc = reading_scores(res.point_labels, truth.labels, near)
    assert sc["readings"] > 25000
    assert sc["obstacle"]["f1"] >= min_f1
    assert sc["false_obstacle_rate"] < 0.01


def test_a_plan_beyond_a_joints_reach_is_refused_or_clipped_when_asked():
    from drivable.errors import InputError
    from drivable.hardware import ROLL_SERVO, TILT_SERVO

    plan = np.column_stack([np.full(10, 90.0), np.linspace(0, 44, 10)])
    thesis = (ROLL_SERVO, TILT_SERVO)  # the thesis' roll servo: +-25.9 deg
    with pytest.raises(InputError, match=r"roll at 90 deg is outside its reach -25.9 .. 25.9"):
        simulate_sweep(build_scene("floor", 0), plan=plan, servos=thesis)
    sweep, _ = simulate_sweep(build_scene("floor", 0), plan=plan, servos=thesis, clip=True)
    assert "clipped: roll 10 of 10 angles to -25.9 .. 25.9" in sweep.source
    assert np.degrees(sweep.joints[:, 0]).max() == pytest.approx(25.9, abs=0.1)


def test_ramp_is_not_blocked(scenes):
    for method in ("pca", "fused"):
        res, truth, sc = _scores(scenes, "ramp15", method)
        ramp = truth.surface_names.index("ramp")
        top = (truth.surface == ramp) & (truth.labels == Label.DRIVABLE)
        blocked = np.mean(res.point_labels.reshape(truth.labels.shape)[top] == Label.OBSTACLE)
        # what is blocked lies in the cells along the ramp's open sides
        assert blocked < 0.05, method
        assert sc["false_obstacle_rate"] < 0.01


def test_cliff_edge_is_marked_by_fused_only(scenes):
    sweep, truth = scenes["cliff"]
    recalls = {}
    for method in ("variance", "pca", "fused"):
        res = classify(sweep, method=method)
        recalls[method], pieces = cliff_edge_recall(
            res.grid.labels,
            res.grid.origin,
            res.grid.resolution,
            truth.cliff_edges,
            truth.cliff_normals,
        )
    assert pieces > 30
    assert recalls["fused"] >= 0.9
    assert recalls["variance"] < 0.2 and recalls["pca"] < 0.2  # thesis 4.3.4: they cannot


def test_bar_found_by_pca_better_than_by_variance(scenes):
    """Thesis Fig. 4.7: the bar screwed to the floor stands out more clearly in the PCA."""
    _, truth, var = _scores(scenes, "bar", "variance")
    _, _, pca = _scores(scenes, "bar", "pca")
    _, _, fused = _scores(scenes, "bar", "fused")
    assert pca["obstacle"]["recall"] > var["obstacle"]["recall"]
    assert fused["obstacle"]["f1"] >= 0.95


def test_floors_are_free(scenes):
    for name in ("floor", "slotted"):
        _, _, sc = _scores(scenes, name, "fused")
        assert sc["false_obstacle_rate"] < 0.01, name


def test_depth_method_marks_edges_only(scenes):
    res, truth, sc = _scores(scenes, "stepfield", "depth")
    assert res.depth is not None and res.depth.edges.any()
    assert sc["false_obstacle_rate"] < 0.01


def test_point_labels_one_per_reading(scenes):
    sweep, _ = scenes["floor"]
    res = classify(sweep)
    assert res.point_labels.dtype == np.uint8 and res.point_labels.size == sweep.n_readings
    assert np.all(res.point_labels[~sweep.valid_mask().ravel()] == Label.UNKNOWN)


def _plane_cloud(n=20000, seed=0, z=-1.73):
    rng = np.random.default_rng(seed)
    pts = np.column_stack(
        [rng.uniform(-30, 30, n), rng.uniform(-30, 30, n), np.full(n, z) + rng.normal(0, 0.02, n)]
    )
    box = np.column_stack(
        [rng.uniform(8, 10, 2000), rng.uniform(-1, 1, 2000), rng.uniform(-1.7, 0.0, 2000)]
    )
    return np.vstack([pts, box])


def test_lidar_cloud_ground_and_box():
    pts = _plane_cloud()
    res = classify(pts)  # an array gets the lidar profile
    lab = res.point_labels
    near = np.hypot(pts[:, 0], pts[:, 1]) > 3.0
    ground = np.arange(len(pts)) < 20000
    assert np.mean(lab[ground & near] == Label.DRIVABLE) > 0.97
    assert np.mean(lab[~ground] == Label.OBSTACLE) > 0.95


def test_a_cloud_of_columns_is_classified_as_one_of_rows():
    from drivable.types import Cloud

    pts = _plane_cloud()
    by_columns = Cloud(np.asfortranarray(pts), None, len(pts))  # as a PCD's fields stack
    res = classify(by_columns)
    np.testing.assert_array_equal(res.point_labels, classify(pts).point_labels)
    # made row by row once, for every stage: the result's cloud is that copy
    assert res.cloud.points.flags.c_contiguous
    np.testing.assert_array_equal(res.cloud.points, pts)


def test_gravity_levels_a_cloud_from_a_tilted_sensor():
    """The ground and the box as a sensor pitched 25 deg records them: in its frame the
    ground is a 25 deg slope, too steep. Given gravity (what its IMU reads), the ground is
    drivable and the box an obstacle again, the labels one per input point, and the points
    kept as given."""
    from drivable.config import make_config
    from drivable.geometry import axis_rotation

    pts = _plane_cloud()
    rot = axis_rotation("y", np.radians(25.0))  # world -> sensor
    tilted = pts @ rot.T
    gravity = rot @ np.array([0.0, 0.0, -9.81])
    ground = np.arange(len(pts)) < 20000
    near = np.hypot(pts[:, 0], pts[:, 1]) > 3.0
    cfg = make_config("lidar", {"robot": {"sensor_height": 1.73}})
    own = classify(tilted, config=cfg).point_labels
    assert np.mean(own[ground & near] == Label.DRIVABLE) < 0.5
    cfg = make_config("lidar", {"robot": {"sensor_height": 1.73}, "gravity": gravity.tolist()})
    res = classify(tilted, config=cfg)
    assert np.mean(res.point_labels[ground & near] == Label.DRIVABLE) > 0.97
    assert np.mean(res.point_labels[~ground] == Label.OBSTACLE) > 0.95
    np.testing.assert_array_equal(res.cloud.points, tilted)
    with pytest.raises(InputError, match="zero vector"):
        make_config("lidar", {"gravity": [0, 0, 0]})


def test_cloud_far_from_origin_classified_as_at_origin():
    pts = _plane_cloud()
    shift = np.array([1e4, -1e4, 0.0])
    a = classify(pts).point_labels
    b = classify(pts + shift, sensor=shift).point_labels
    assert np.mean(a == b) > 0.999


@pytest.mark.parametrize("bad", ["empty", "nan", "shape"])
def test_bad_arrays_raise_input_error(bad):
    arr = {"empty": np.zeros((0, 3)), "nan": np.array([[0, 0, np.nan]]), "shape": np.zeros((5, 2))}[
        bad
    ]
    with pytest.raises(InputError):
        classify(arr)


def test_degenerate_clouds_give_correct_results():
    one = classify(np.array([[5.0, 0.0, -1.7]]))
    assert one.point_labels.tolist() == [Label.UNKNOWN]
    rng = np.random.default_rng(0)
    same_cell = np.column_stack(
        [rng.uniform(5.0, 5.4, 50), rng.uniform(0.0, 0.4, 50), rng.normal(-1.7, 1e-3, 50)]
    )
    res = classify(same_cell)
    assert np.all(res.point_labels == Label.DRIVABLE)
    far_points = np.array([[1e7, 1e7, 0.0], [1e7, -1e7, 1.0]])  # far, within 2e7 m
    far = classify(far_points, sensor=(0.0, 0.0, 0.0))  # the sensor said to be at the origin
    assert far.point_labels.tolist() == [Label.OUT_OF_RANGE] * 2 and far.sensor_source == "given"
    guessed = classify(far_points)  # not said: a guess inside the cloud, never all out of range
    assert guessed.sensor_source == "guessed" and Label.OUT_OF_RANGE in guessed.point_labels


def test_all_invalid_sweep_raises(scenes):
    sweep, _ = scenes["floor"]
    from drivable.sweep import Sweep

    dead = Sweep(
        np.zeros_like(sweep.ranges),
        sweep.angle_min,
        sweep.angle_increment,
        sweep.mount,
        sweep.joints,
    )
    with pytest.raises(InputError, match="no valid readings"):
        classify(dead)


def test_sensor_height_keeps_a_raised_flat_top_out_of_the_seeds():
    """A flat 4 x 4 m top 1.5 m above the ground beside the sensor (a truck bed) is reachable
    ground only if it seeds the flood; knowing the sensor's height, given or found from the
    data (the ground covers more area than the bed), it is not."""
    rng = np.random.default_rng(4)
    ground = np.column_stack(
        [rng.uniform(-25, 25, 60000), rng.uniform(-25, 25, 60000), rng.normal(-1.73, 0.01, 60000)]
    )
    top = np.column_stack(
        [rng.uniform(3, 7, 8000), rng.uniform(-2, 2, 8000), rng.normal(-0.23, 0.01, 8000)]
    )
    keep = ~((ground[:, 0] > 2.9) & (ground[:, 0] < 7.1) & (np.abs(ground[:, 1]) < 2.1))
    pts = np.vstack([ground[keep], top])
    on_top = np.arange(len(pts)) >= keep.sum()
    from drivable.config import make_config

    found = classify(pts)
    assert found.sensor_height.height == pytest.approx(1.73, abs=0.03)
    assert np.mean(found.point_labels[on_top] == Label.OBSTACLE) > 0.95
    known = classify(pts, config=make_config("lidar", {"robot": {"sensor_height": 1.73}}))
    assert np.mean(known.point_labels[on_top] == Label.OBSTACLE) > 0.95
    assert (
        np.mean(
            known.point_labels[~on_top & (np.hypot(pts[:, 0], pts[:, 1]) > 3)] == Label.DRIVABLE
        )
        > 0.97
    )


def test_rings_from_azimuth_wraps_and_from_elevation():
    from drivable.range_image import estimate_rings, lidar_range_image
    from drivable.types import Cloud

    rings, per = 16, 400
    elev = np.radians(np.linspace(-15, 2, rings))
    az = np.pi - (np.arange(per) + 0.5) * 2 * np.pi / per  # one per azimuth bin, turning clockwise
    r = 10.0
    pts = np.array(
        [
            [r * np.cos(e) * np.cos(a), r * np.cos(e) * np.sin(a), r * np.sin(e)]
            for e in elev
            for a in az
        ]
    )
    truth = np.repeat(np.arange(rings), per)
    np.testing.assert_array_equal(estimate_rings(pts), truth)  # stored ring by ring
    shuffled = np.random.default_rng(0).permutation(len(pts))
    est = estimate_rings(pts[shuffled], n_rings=rings)  # unordered: elevation bins
    assert len(np.unique(est)) == rings
    assert np.all(
        np.diff(est[np.argsort(truth[shuffled], kind="stable")].reshape(rings, per)[:, 0]) > 0
    )
    cloud = Cloud(pts, np.arange(len(pts)), len(pts), ring=truth)
    img = lidar_range_image(cloud, np.zeros(3), n_cols=per)
    assert img.ranges.shape == (rings, per) and img.valid.all()
    assert img.point_index[0, 0] >= 0 and np.allclose(img.ranges, r)
    # the top ring first, +x in the middle column; each pixel's direction points at its point
    assert img.points[0, 0, 2] > img.points[-1, 0, 2]
    np.testing.assert_allclose(img.dirs * r, img.points, atol=1e-12)
    np.testing.assert_array_equal(np.sort(img.point_index.reshape(-1)), np.arange(len(pts)))


def test_depth_method_on_a_lidar_cloud_marks_a_box():
    pts = _plane_cloud()
    res = classify(pts, method="depth")
    assert res.depth is not None
    box = np.arange(len(pts)) >= 20000
    assert np.mean(res.point_labels[box] == Label.OBSTACLE) > 0.2
    assert np.mean(res.point_labels[~box] == Label.OBSTACLE) < 0.02


@pytest.mark.parametrize("offset", [(4e5, 5.6e6, 250.0), (1e7, -1e7, 120.0)])
def test_georeferenced_cloud_keeps_its_coordinates(tmp_path, offset):
    """A cloud offset by UTM-like coordinates, and by 1e7 m: with --sensor it classifies as
    it does at the origin; without, the origin's distance is said in one line and the
    densest spot taken; the outputs keep the input's coordinates to the centimetre."""
    from helpers import run_cli

    from drivable.io import read_cloud

    pts = _plane_cloud()
    offset = np.array(offset)
    at_origin = classify(pts).point_labels
    p = tmp_path / "utm.npy"
    np.save(p, pts + offset)
    code, _, err = run_cli(
        "classify",
        p,
        "--out",
        tmp_path / "a",
        "--no-pictures",
        "--sensor",
        ",".join(f"{v:.3f}" for v in offset),
    )
    assert code == 0, err
    np.testing.assert_array_equal(np.load(tmp_path / "a" / "point_labels.npy"), at_origin)
    back = read_cloud(tmp_path / "a" / "points.ply").points
    np.testing.assert_allclose(back, pts + offset, rtol=0, atol=0.005)
    code, _, err = run_cli("classify", p, "--out", tmp_path / "b", "--no-pictures")
    assert code == 0 and "the origin lies far outside the cloud" in err
    guessed = np.load(tmp_path / "b" / "point_labels.npy")
    assert np.mean(guessed[:20000] == Label.DRIVABLE) > 0.8  # not all out of range
    code, _, err = run_cli("classify", p, "--out", tmp_path / "c", "--sensor", "1,2")
    assert code == 2 and "is not X,Y,Z" in err


def _near_edge_distance(truth, xy):
    """xy distance of points ``[N, 2]`` to the nearest cliff edge segment."""
    best = np.full(len(xy), np.inf)
    for a, b in truth.cliff_edges:
        u = (b - a) / np.linalg.norm(b - a)
        t = np.clip((xy - a) @ u, 0.0, np.linalg.norm(b - a))
        best = np.minimum(best, np.linalg.norm(xy - (a + t[:, None] * u), axis=1))
    return best


@pytest.mark.parametrize("name", ["cliff", "cliff_angled", "stairs"])
def test_drops_are_marked_at_the_rim_not_before_it(name):
    """A drop met head-on, at 35 deg, and descending stairs: every edge piece whose near side
    was seen has an obstacle cell (at 35 deg, 95 %), fewer than 1 % of the drivable readings
    are obstacles, and every floor reading called an obstacle lies at the rim (within 25 cm
    of the edge). With the whole marked cell as the obstacle (``rim_width`` 0) more floor is
    lost."""
    from drivable.config import Config

    sweep, truth = simulate_sweep(build_scene(name, 1), seed=1)
    near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
    res = classify(sweep)
    sc = reading_scores(res.point_labels, truth.labels, near)
    g = res.grid
    edge_args = (g.labels, g.origin, g.resolution, truth.cliff_edges, truth.cliff_normals)
    recall, pieces = cliff_edge_recall(*edge_args, observed_only=True)
    assert pieces > 20 and recall >= (0.95 if name == "cliff_angled" else 1.0)
    assert sc["false_obstacle_rate"] < 0.01
    labels = res.point_labels.reshape(truth.labels.shape)
    false = near & (truth.labels == Label.DRIVABLE) & (labels == Label.OBSTACLE)
    # none at all (the stairs since the prefilter leaves error codes out) holds too
    assert np.all(_near_edge_distance(truth, truth.points[false][:, :2]) < 0.25)
    whole_cells = classify(sweep, config=Config.model_validate({"fused": {"rim_width": 0}}))
    before = reading_scores(whole_cells.point_labels, truth.labels, near)
    # more floor lost, where any is lost at all (the stairs lose none either way)
    assert before["false_obstacle_rate"] > sc["false_obstacle_rate"] or not false.any()


def test_slotted_floor_with_a_box():
    """A 30 cm box on a slotted floor: the box is found, the planks beside it are free."""
    sweep, truth = simulate_sweep(build_scene("slotted_box", 1), seed=1)
    near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
    sc = reading_scores(classify(sweep).point_labels, truth.labels, near)
    assert sc["obstacle"]["f1"] >= 0.97 and sc["false_obstacle_rate"] < 0.01


def test_foot_of_a_steep_ramp_is_an_obstacle():
    """The 30 deg ramp's first centimetres rise less than a step, but the robot cannot climb
    its slope: judged per reading against the ramp's plane, more of them are obstacles than
    by their cells alone (where a cell holds floor and ramp, its plane is gentler)."""
    from drivable.config import Config

    sweep, truth = simulate_sweep(build_scene("ramp30", 1), seed=1)
    labels = classify(sweep).point_labels.reshape(truth.labels.shape)
    ramp = (truth.surface == truth.surface_names.index("ramp")) & (truth.labels == 2)
    foot = ramp & (truth.points[..., 0] < 1.3)  # its first 10 cm, 0 to 5.8 cm up
    assert foot.sum() > 300
    without = classify(sweep, config=Config.model_validate({"fused": {"steep_foot_height": 10}}))
    before = without.point_labels.reshape(truth.labels.shape)
    assert np.mean(labels[foot] == Label.OBSTACLE) > np.mean(before[foot] == Label.OBSTACLE) + 0.08
    # 0.90 with a 10 cm rim before drops; the 5 cm rim chosen on the random arenas leaves a
    # little more of the ramp's top beside its side drops drivable (0.897 on this seed)
    assert np.mean(labels[ramp] == Label.OBSTACLE) > 0.88


def test_gravity_judges_slopes_for_a_robot_on_an_incline():
    """The robot stands on a 10 deg incline, a 25 deg ramp ahead. With the gravity its IMU
    recorded, the incline is drivable and the ramp is not; in the robot's own frame (no
    gravity) the ramp looks like 15 deg and drivable."""
    import dataclasses

    sweep, truth = simulate_sweep(build_scene("incline", 1), seed=1)
    np.testing.assert_allclose(sweep.gravity, [-np.sin(np.radians(10)), 0, -np.cos(np.radians(10))])
    near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
    incline = near & (truth.surface == truth.surface_names.index("incline")) & (truth.labels > 0)
    ramp = near & (truth.surface == truth.surface_names.index("ramp")) & (truth.labels > 0)
    assert np.all(truth.labels[incline] == Label.DRIVABLE)
    assert np.all(truth.labels[ramp] == Label.OBSTACLE)
    level = classify(sweep).point_labels.reshape(truth.labels.shape)
    assert np.mean(level[incline] == Label.DRIVABLE) > 0.99
    assert np.mean(level[ramp] == Label.OBSTACLE) > 0.85
    # the ramp beyond its foot (where its plane meets the incline's) is an obstacle throughout
    assert np.mean(level[ramp & (truth.points[..., 0] > 1.7)] == Label.OBSTACLE) > 0.98
    own_frame = classify(dataclasses.replace(sweep, gravity=None))
    tilted = own_frame.point_labels.reshape(truth.labels.shape)
    assert np.mean(tilted[ramp] == Label.DRIVABLE) > 0.8


def test_scratch_buffers_are_reused_and_no_result_shares_them():
    """classify keeps its largest per-scan arrays for the next scan in the same thread; what
    it returns is never one of them: a later scan leaves an earlier result as it was."""
    from drivable._workspace import release, reusing, scratch

    release()
    assert not np.shares_memory(scratch("t", 10), scratch("t", 10))  # outside: always new
    with reusing():
        a = scratch("t", (3, 4))
        b = scratch("t", 8)  # smaller: a view of the same buffer
        assert np.shares_memory(a, b) and b.shape == (8,) and a.flags.c_contiguous
        assert not np.shares_memory(a, scratch("other", 8))
    rng = np.random.default_rng(5)

    def cloud(n, lift):
        xy = rng.uniform(-15, 15, (n, 2))
        z = np.where(np.hypot(*xy.T) < 4, lift, -1.7) + rng.normal(0, 0.01, n)
        return np.column_stack([xy, z])

    first = classify(cloud(60_000, -0.9))
    kept = {
        "points": first.point_labels.copy(),
        "cells": first.grid.labels.copy(),
        **{k: v.copy() for k, v in first.grid.layers.items()},
    }
    second = classify(cloud(50_000, -1.7))  # another scene, another grid
    assert not np.array_equal(second.point_labels[:50_000], kept["points"][:50_000])
    np.testing.assert_array_equal(first.point_labels, kept["points"])
    np.testing.assert_array_equal(first.grid.labels, kept["cells"])
    for name, layer in first.grid.layers.items():
        np.testing.assert_array_equal(layer, kept[name])
    # the raised disc is an obstacle in the first scene, the floor around it drivable
    assert (first.grid.labels == Label.OBSTACLE).sum() > 50
    assert (first.grid.labels == Label.DRIVABLE).sum() > 1000

import numpy as np
import pytest

from drivable.classifiers.depth_edges import (
    mark_higher_points,
    remove_isolated,
    sobel_x,
    symmetric_difference,
    thin_runs,
)
from drivable.classifiers.fused import between_observed, reachable_ground
from drivable.classifiers.pca import hierarchical_pca
from drivable.classifiers.variance import classify_variance, erode_isolated, trimmed_height_variance
from drivable.grid import GridSpec, cell_stats
from drivable.labels import Label


def test_trimmed_variance_by_hand():
    # one cell, z = 0..9 and an outlier 100; 10 % trimmed drops one lowest and one highest
    z = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 100.0])
    v = trimmed_height_variance(z, np.zeros(11, np.int64), 1, trim_share=0.1)
    assert v[0] == pytest.approx(np.var(np.arange(1, 10), ddof=1))  # eq. 3.11 with n - 1
    v0 = trimmed_height_variance(z, np.zeros(11, np.int64), 1, trim_share=0.0)
    assert v0[0] == pytest.approx(np.var(z, ddof=1))


def test_erosion_removes_isolated_cells_only():
    g = np.zeros((5, 6), bool)
    g[0, 0] = True  # isolated
    g[2, 2] = g[3, 3] = True  # diagonal pair: kept
    out = erode_isolated(g)
    expected = np.zeros_like(g)
    expected[2, 2] = expected[3, 3] = True
    assert out.tolist() == expected.tolist()


def test_variance_needs_both_thresholds():
    v = np.array([[1e-3, 1e-3, 1e-5], [1e-3, 1e-3, 1e-3]])
    d = np.array([[0.1, 0.01, 0.1], [0.1, 0.1, 0.1]])
    count = np.array([[10, 10, 10], [10, 10, 1]])
    lab = classify_variance(
        v, d, count, variance_threshold=4e-4, height_diff_threshold=0.05, min_points=3, erode=False
    )
    assert lab.tolist() == [[2, 1, 1], [2, 2, 0]]


def _cloud_grid(pts, shape=(16, 16), res=0.1):
    spec = GridSpec((0.0, 0.0), res, shape)
    return spec, cell_stats(pts, spec)


def test_pca_flat_plane_is_one_region():
    rng = np.random.default_rng(0)
    pts = np.column_stack(
        [rng.uniform(0, 1.6, 4000), rng.uniform(0, 1.6, 4000), rng.normal(0, 0.002, 4000)]
    )
    spec, st = _cloud_grid(pts)
    res = hierarchical_pca(
        st.sat,
        spec.shape,
        unevenness_threshold=1e-4,
        max_slope_deg=20,
        macro_cells=16,
        min_points=5,
    )
    assert np.all(res.labels == Label.DRIVABLE)
    assert np.unique(res.region).size == 1


def test_pca_splits_around_a_post_down_to_its_cell():
    rng = np.random.default_rng(1)
    floor = np.column_stack(
        [rng.uniform(0, 1.6, 6000), rng.uniform(0, 1.6, 6000), rng.normal(0, 0.002, 6000)]
    )
    post = np.column_stack(
        [rng.uniform(0.81, 0.89, 300), rng.uniform(0.41, 0.49, 300), rng.uniform(0, 0.3, 300)]
    )
    spec, st = _cloud_grid(np.vstack([floor, post]))
    res = hierarchical_pca(
        st.sat,
        spec.shape,
        unevenness_threshold=1e-4,
        max_slope_deg=20,
        macro_cells=16,
        min_points=5,
    )
    assert res.labels[4, 8] == Label.OBSTACLE
    assert (res.labels == Label.OBSTACLE).sum() == 1
    assert np.unique(res.region).size > 4  # split into smaller regions near the post


def test_pca_steep_plane_is_not_drivable():
    x, y = np.meshgrid(np.linspace(0, 0.79, 40), np.linspace(0, 0.79, 40))
    pts = np.column_stack([x.ravel(), y.ravel(), np.tan(np.radians(30)) * x.ravel()])
    spec, st = _cloud_grid(pts, shape=(8, 8))
    res = hierarchical_pca(
        st.sat, spec.shape, unevenness_threshold=1e-4, max_slope_deg=20, macro_cells=8, min_points=5
    )
    assert not np.any(res.labels == Label.DRIVABLE)
    np.testing.assert_allclose(res.slope_deg[res.labels == Label.OBSTACLE], 30.0, atol=1e-6)


@pytest.mark.parametrize(
    "points, label",
    [
        ([(0.02, 0.02, 0.0), (0.08, 0.03, 0.0), (0.05, 0.08, 0.001)], Label.DRIVABLE),
        (
            [(0.02, 0.02, 0.0), (0.08, 0.02, 0.0), (0.02, 0.08, 0.0), (0.08, 0.08, 0.0)],
            Label.DRIVABLE,
        ),  # fmt: skip
        ([(0.02, 0.02, 0.0), (0.08, 0.02, 0.05), (0.05, 0.08, 0.0)], Label.OBSTACLE),  # 40 deg
        (
            [(0.02, 0.02, 0.0), (0.08, 0.02, 0.04), (0.02, 0.08, 0.04), (0.08, 0.08, 0.0)],
            Label.OBSTACLE,
        ),  # fmt: skip  (a twisted cell: uneven)
    ],
)
def test_pca_judges_a_lone_cell_of_few_points_by_them(points, label):
    # thesis 3.4.2, recursivePCA: a 1 x 1 area's u is computed from its points, however few
    # (fewer than the region's min_points); flat and not steep: drivable, else an obstacle
    spec, st = _cloud_grid(np.array(points, float), shape=(1, 1))  # one cell, its own region
    res = hierarchical_pca(
        st.sat, spec.shape, unevenness_threshold=1e-4, max_slope_deg=20, macro_cells=1, min_points=5
    )
    assert res.labels[0, 0] == label


def test_sobel_second_difference_and_thinning_on_a_step():
    img = np.tile(np.r_[np.ones(6), 3 * np.ones(6)], (5, 1))
    valid = np.ones_like(img, bool)
    g, sup = sobel_x(img, valid)
    assert np.all(g[:, 5:7] == -8.0) and np.all(g[:, :4] == 0) and np.all(g[:, 8:] == 0)
    d2 = symmetric_difference(g, sup)
    assert np.abs(d2[2]).tolist() == [0, 0, 0, 0, 8, 8, 8, 8, 0, 0, 0, 0]
    thin = thin_runs(np.abs(d2) > 1, np.abs(d2))
    assert thin[2].sum() == 1  # one run of four -> one pixel
    # an invalid reading inside the mask suppresses the response
    valid[2, 6] = False
    g2, sup2 = sobel_x(img, valid)
    assert np.all(g2[1:4, 5:8] == 0) and sup2[2, 6]


def test_isolated_edge_pixels_removed_and_higher_point_marked():
    e = np.zeros((4, 6), bool)
    e[0, 0] = True
    e[2, 3] = e[3, 3] = True
    kept = remove_isolated(e)
    assert not kept[0, 0] and kept[2, 3] and kept[3, 3]
    img = np.tile([1.0, 1.0, 1.0, 1.0, 3.0, 3.0], (4, 1))
    pts = np.zeros((4, 6, 3))
    pts[..., 2] = np.where(img > 2, -0.8, -0.4)  # the far readings are lower: a drop
    marks = mark_higher_points(img, pts, kept)
    assert marks[2].tolist() == [False, False, False, True, False, False]


def test_an_edge_within_one_height_marks_nothing():
    """depth.edge_min_rise: the five readings an edge pixel joins span 1 cm of height (a
    range growing fast down a flat floor): nothing marked at 4 cm; a 40 cm drop is marked,
    and so is an edge beside a reading with no echo (a cliff's far side)."""
    edges = np.zeros((1, 9), bool)
    edges[0, 4] = True
    img = np.linspace(1.0, 5.0, 9)[None, :]
    flat = np.zeros((1, 9, 3))
    flat[0, :, 2] = np.linspace(-0.45, -0.44, 9)
    assert not mark_higher_points(img, flat, edges, min_rise=0.04).any()
    assert mark_higher_points(img, flat, edges, min_rise=0.0)[0, 6]  # the thesis: marked
    drop = flat.copy()
    drop[0, 5:, 2] = -0.85
    assert np.flatnonzero(mark_higher_points(img, drop, edges, min_rise=0.04)).tolist() == [4]
    no_echo = flat.copy()
    no_echo[0, 5:, :] = np.nan
    assert np.flatnonzero(mark_higher_points(img, no_echo, edges, min_rise=0.04)).tolist() == [4]


def test_reachability_through_steps():
    ground = np.array([[0.0, 0.02, 0.04, 0.30, 0.30], [0.0, 0.02, 0.04, 0.30, 0.30]])
    drivable = np.ones_like(ground, bool)
    seed = np.zeros_like(drivable)
    seed[0, 0] = True
    reach = reachable_ground(ground, drivable, seed, max_step=0.06)
    assert reach.tolist() == [[True, True, True, False, False]] * 2


def test_between_observed_fills_gaps_not_the_land_beyond():
    count = np.zeros((1, 8))
    count[0, [0, 2, 3]] = 5
    out = between_observed(count, gap=2)
    assert out[0].tolist() == [True, True, True, True, False, False, False, False]


def test_fuse_cells_by_hand():
    """One row of cells seen from the left: a step up beyond max_step cuts the flood, a
    steep plane and a depth edge are obstacles, an empty cell between seen ones is not."""
    from drivable.classifiers.fused import fuse_cells

    d, o, u = Label.DRIVABLE, Label.OBSTACLE, Label.UNKNOWN
    pca = np.array([[d, d, d, d, d, d, d, o]], np.uint8)
    slope = np.array([[0, 0, 0, 30, 0, 0, 0, np.nan]], float)
    ground = np.array([[0.0, 0.01, 0.02, 0.03, 0.02, 0.10, 0.10, np.nan]])
    count = np.array([[9, 9, 9, 9, 9, 9, 9, 9]])
    edge = np.zeros((1, 8), bool)
    edge[0, 4] = True
    seed = np.zeros((1, 8), bool)
    seed[0, 0] = True
    kw = dict(
        pca_labels=pca,
        pca_slope=slope,
        ground=ground,
        variance_obstacle=np.zeros((1, 8), bool),
        d_h=np.zeros((1, 8)),
        count=count,
        seed=seed,
        min_points=3,
        max_step=0.06,
        max_slope_deg=20.0,
    )
    got, edge_only = fuse_cells(edge_cells=edge, **kw)
    # 0-2 reachable; 3 steep; 4 an edge; 5, 6 drivable planes but cut off (3 and 4 block)
    assert got.tolist() == [[d, d, d, o, o, o, o, o]]
    # only cell 4 is an obstacle for its edge alone (3 is steep, 7 a PCA obstacle)
    assert edge_only.tolist() == [[False] * 4 + [True] + [False] * 3]
    without, _ = fuse_cells(edge_cells=np.zeros((1, 8), bool), reachability=False, **kw)
    assert without.tolist() == [[d, d, d, o, d, d, d, o]]
    count[0, 1] = 0  # an empty cell between observed ones keeps its plane
    assert fuse_cells(edge_cells=edge, **kw)[0][0, 1] == d
    assert u not in got


def test_refine_points_by_hand():
    """Three flat cells in a row at local height 0 (the grid's local origin 0.5 m up), the
    middle one not reachable: a reading 9 cm above a drivable cell's plane becomes an
    obstacle; one 2 cm above the reachable neighbours' plane in the middle cell becomes
    drivable; one 30 cm up stays; one outside the grid keeps its label."""
    from drivable.classifiers.fused import PointPlanes, refine_points

    d, o, u = Label.DRIVABLE, Label.OBSTACLE, Label.UNKNOWN
    normal = np.zeros((1, 3, 3))
    normal[..., 2] = 1.0
    centroid = np.zeros((1, 3, 3))
    centroid[0, :, 0] = [0.05, 0.15, 0.25]
    centroid[0, :, 1] = 0.05
    reach = np.array([[True, False, True]])
    lo = np.array([0.0, 0.0, 0.5])
    cell = np.array([0, 0, 1, 1, 1, -1], np.int32)
    z_local = np.array([0.01, 0.09, 0.02, 0.30, 0.0, 0.4])
    points = np.column_stack([0.05 + 0.1 * np.maximum(cell, 0), np.full(6, 0.05), z_local + 0.5])
    labels = np.array([d, d, o, o, u, d], np.uint8)
    planes = PointPlanes(normal, centroid, reach, cell, max_cells=2.0)
    got = refine_points(
        labels, points, lo, cell, planes, reach, point_obstacle_height=0.05, ground_tolerance=0.05
    )
    assert got.tolist() == [d, o, d, o, d, d]


def test_drops_across_rows_marks_the_last_floor_point_before_a_cliff():
    """A nodding laser 0.5 m above a floor that ends at x = 1.2 m: one column of rays, each
    row looking less steeply down. Rays past the edge return nothing; the last ray on the
    floor is the edge, and the ground ends on the segment toward where the next ray would
    have met it."""
    from drivable.classifiers.depth_edges import drops_across_rows

    angles = np.radians(np.linspace(60, 15, 10))  # below the horizon, steepest first
    dirs = np.stack([np.cos(angles), np.zeros(10), -np.sin(angles)], -1)[:, None, :]
    origins = np.zeros((10, 3))
    t = 0.5 / np.sin(angles)
    hits = dirs[:, 0] * t[:, None]
    valid = hits[:, 0] <= 1.2
    points = np.where(valid[:, None], hits, np.nan)[:, None, :]
    marks, segments = drops_across_rows(
        points,
        valid[:, None],
        dirs,
        origins,
        np.ones((10, 1), bool),
        max_step=0.06,
        range_max=5.6,
        max_range=3.5,
    )
    last = np.flatnonzero(valid)[-1]
    assert np.flatnonzero(marks[:, 0]).tolist() == [last]
    start, end = segments[0]
    np.testing.assert_allclose(start, hits[last, :2])
    assert hits[last, 0] < end[0] <= hits[last + 1, 0] + 1e-9 and end[0] - start[0] <= 0.5
    # the same floor going on: no drop anywhere
    full, _ = drops_across_rows(
        hits[:, None, :],
        np.ones((10, 1), bool),
        dirs,
        origins,
        np.ones((10, 1), bool),
        max_step=0.06,
        range_max=5.6,
        max_range=3.5,
    )
    assert not full.any()


def _flat_planes(n_cells, slopes_deg, cell=0.1):
    """Planes for a 1 x n row of 10 cm cells, each through its own centre at local height 0,
    rising along x at ``slopes_deg``."""
    a = np.radians(np.asarray(slopes_deg, float))
    normal = np.zeros((1, n_cells, 3))
    normal[0, :, 0], normal[0, :, 2] = -np.sin(a), np.cos(a)
    centroid = np.zeros((1, n_cells, 3))
    centroid[0, :, 0] = cell * (np.arange(n_cells) + 0.5)
    centroid[0, :, 1] = 0.05
    return normal, centroid


def test_ground_away_from_rim_by_hand():
    """A floor (local height 0) in a row of six 10 cm cells; a drop found at x = 0.50 m with
    its segment on to x = 0.58 (the edge likely from 0.54 on). Cells 4 and 5 are obstacles
    for that mark alone. Of their floor readings, those farther than 10 cm from the
    segment's second half are the floor before the rim and drivable again; those within it
    (the rim, the drop's own near end among them) and one 20 cm up (not ground) stay
    obstacles."""
    from drivable.classifiers.depth_edges import DepthFeatures
    from drivable.classifiers.fused import PointPlanes, ground_away_from_rim
    from drivable.grid import GridSpec

    normal, centroid = _flat_planes(6, [0.0] * 6)
    reach = np.array([[True, True, True, True, False, False]])
    spec = GridSpec((0.0, 0.0), 0.1, (1, 6))
    x = np.array([0.05, 0.41, 0.43, 0.47, 0.50, 0.42, 0.52])
    z = np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.20, 0.0])
    points = np.column_stack([x, np.full(x.size, 0.05), z])
    cell = np.floor(x / 0.1).astype(np.int32)
    marked = np.zeros(x.size, bool)
    marked[4] = True  # the drop's near end (the chain marked nothing)
    segment = np.array([[[0.50, 0.05], [0.58, 0.05]]])
    depth = DepthFeatures(marked, None, segment, np.zeros(x.size, bool))
    planes = PointPlanes(normal, centroid, reach, cell, max_cells=2.0)
    rim_cells = np.array([[False, False, False, False, True, True]])
    got = ground_away_from_rim(
        points, np.zeros(3), spec, cell, planes, reach, rim_cells, depth,
        rim_width=0.10, tolerance=0.05,
    )  # fmt: skip
    # 0: not a rim cell; 1, 2 (0.41, 0.43): more than 10 cm before 0.54 -> drivable;
    # 3 (0.47): within it; 4 (the drop's near end, 0.50): within it; 5: 20 cm up;
    # 6 (0.52): within it
    assert got.tolist() == [False, True, True, False, False, False, False]


def test_foot_of_a_steep_ramp_by_hand():
    """Cell 0 is floor (0 deg); a 30 deg ramp rises from x = 0.06 m, its plane in cell 1.
    In the floor cell, readings on the ramp at x = 0.08 and 0.09 (1.2 and 1.7 cm up) are on
    the slope; one on the ramp 0.6 cm up (within the noise), one on the floor and one 4 cm
    up but nearer the floor's plane than the ramp's are not."""
    from drivable.classifiers.fused import PointPlanes, on_steep_neighbour

    tan30 = np.tan(np.radians(30.0))
    normal, centroid = _flat_planes(2, [0.0, 30.0])
    centroid[0, 1, 2] = (0.15 - 0.06) * tan30  # the ramp's plane at its cell's centre
    drivable, steep = np.array([[True, False]]), np.array([[False, True]])
    x = np.array([0.08, 0.09, 0.07, 0.09, 0.02])
    z = np.array([0.02 * tan30, 0.03 * tan30, 0.01 * tan30, 0.0, 0.04])
    points = np.column_stack([x, np.full(x.size, 0.05), z])
    cell = np.floor(x / 0.1).astype(np.int32)
    planes = PointPlanes(normal, centroid, drivable, cell, max_cells=2.0)
    got = on_steep_neighbour(points, np.zeros(3), cell, planes, drivable, steep, lift=0.01)
    assert got.tolist() == [True, True, False, False, False]


def test_depth_edges_see_the_prefiltered_image_unless_told_raw():
    """Two neighbouring spikes in one scan survive the edge chain's own 3x1 median (thesis
    3.4.3) but not the prefilter's 3x3 one (3.4.1): on the prefiltered image (the default,
    chosen on the random arenas' tuning seeds) a floor has no edge; on the measured ranges
    (``depth.raw_ranges``) the spikes make one."""
    from dataclasses import replace

    from drivable import classify
    from drivable.config import Config
    from drivable.sim import build_scene, simulate_sweep

    sweep, truth = simulate_sweep(build_scene("floor", 1), seed=1)
    ranges = sweep.ranges.copy()
    s, b = ranges.shape[0] // 2, ranges.shape[1] // 2
    assert np.all(sweep.valid_mask()[s, b - 1 : b + 3])
    ranges[s, b : b + 2] *= 0.4  # 60 % nearer: over both edge thresholds
    spiked = replace(sweep, ranges=ranges)
    # every edge marks (the thesis' rule): the spikes' points are the prefiltered floor's
    thesis = Config().model_copy(
        update={"depth": Config().depth.model_copy(update={"edge_min_rise": 0.0})}
    )
    depth = thesis.depth.model_copy(update={"raw_ranges": True})
    raw = thesis.model_copy(update={"depth": depth})

    def obstacles(config):
        labels = classify(spiked, method="depth", config=config).point_labels
        return int(np.sum(labels == Label.OBSTACLE))

    assert obstacles(thesis) == 0
    assert obstacles(raw) >= 1


def test_the_floor_beside_a_box_in_its_cell_is_drivable_but_its_foot_is_not():
    # a hand-built cloud, the laser 0.5 m up: floor readings every 2 cm up to x = 1.06, a box
    # whose face stands at x = 1.08 (40 cm high). The cell [1.0, 1.1) holds floor and face:
    # an obstacle cell. Its floor readings 6-8 cm from the face are drivable, those within
    # fused.floor_clearance (5 cm) stay obstacles, and so does the face's foot (its readings
    # at 0-1 cm lie under the higher ones); with the clearance off, all are obstacles
    from drivable.config import make_config
    from drivable.pipeline import classify

    rng = np.random.default_rng(0)
    xs, ys = np.arange(0.3, 1.075, 0.02), np.arange(-0.6, 0.6, 0.02)
    x, y = np.meshgrid(xs, ys)
    floor = np.column_stack([x.ravel(), y.ravel(), rng.normal(0.0, 0.003, x.size)])
    yw, zw = np.meshgrid(ys, np.arange(0.0, 0.4, 0.02))
    face = np.column_stack([np.full(yw.size, 1.08), yw.ravel(), zw.ravel()])
    xt, yt = np.meshgrid(np.arange(1.08, 1.5, 0.02), ys)
    top = np.column_stack([xt.ravel(), yt.ravel(), np.full(xt.size, 0.4)])
    points = np.vstack([floor, face, top])
    fx = floor[:, 0]
    beside, touching = (fx >= 0.995) & (fx < 1.03), fx >= 1.035
    foot = np.zeros(len(points), bool)
    foot[len(floor) : len(floor) + len(face)] = face[:, 2] < 0.015
    for clearance, beside_label in ((0.05, Label.DRIVABLE), (0.0, Label.OBSTACLE)):
        config = make_config("tilting-laser", {"fused": {"floor_clearance": clearance}})
        labels = classify(points, config=config, sensor=(0.0, 0.0, 0.5)).point_labels
        assert (labels[: len(floor)][beside] == beside_label).all(), clearance
        assert (labels[: len(floor)][touching] == Label.OBSTACLE).all()
        assert (labels[foot] == Label.OBSTACLE).all() and foot.sum() == 60
        assert (labels[: len(floor)][fx < 0.9] == Label.DRIVABLE).all()


def test_a_slope_is_measured_only_where_its_readings_spread_down_it():
    # two cells of 10 cm, each plane falling along y at 35 deg: cell 0's readings lie on two
    # scan lines 1 cm apart across the fall line (their plane is ill posed: any slope fits),
    # cell 1's spread 8 cm down it
    from types import SimpleNamespace

    from drivable.classifiers.fused import measured_slopes

    x = np.linspace(0.0, 0.09, 10)
    lines = np.concatenate(
        [np.column_stack([x, np.full(10, y), np.zeros(10)]) for y in (0.04, 0.05)]
    )
    spread = np.column_stack([np.full(9, 0.15), np.linspace(0.01, 0.09, 9), np.zeros(9)])
    points = np.vstack([lines, spread])
    cell = np.array([0] * len(lines) + [1] * len(spread))
    planes = SimpleNamespace(abc=np.array([[0.0, np.tan(np.radians(35.0)), 0.0]] * 2))
    assert measured_slopes(points, cell, planes, np.array([0, 1]), 0.1).tolist() == [False, True]
    assert measured_slopes(points, cell, planes, np.array([1]), 0.1).tolist() == [True]


def _table_sweep():
    # the table scene seen by a nod from -10 deg (up, under the top) to 45 deg on the wide
    # servo: the top's underside is seen, 0.27 m above the laser
    from drivable.hardware import ROLL_SERVO, WIDE_SERVO
    from drivable.sim import build_scene, simulate_sweep

    tilt = np.arange(-10.0, 45.01, 0.5)
    plan = np.column_stack([np.zeros_like(tilt), tilt])
    return simulate_sweep(
        build_scene("table", 4), plan=plan, seed=4, servos=(ROLL_SERVO, WIDE_SERVO)
    )


def test_a_robot_lower_than_a_table_drives_under_it_and_its_legs_block():
    # issue #45 item 2: the table's top 0.72 m up, the robot 0.5 m tall (robot.height): the
    # floor under the table is drivable and the legs obstacles; every reading counting (no
    # height), most of that floor was an obstacle
    from drivable.config import make_config
    from drivable.pipeline import classify

    sweep, truth = _table_sweep()
    names = np.array([*truth.surface_names, "none"])[truth.surface.reshape(-1)]
    p, t = truth.points.reshape(-1, 3), truth.labels.reshape(-1)
    under = (names == "floor") & (t == Label.DRIVABLE)
    under &= (p[:, 0] >= 1.4) & (p[:, 0] <= 2.2) & (np.abs(p[:, 1]) <= 0.5)
    legs = np.char.startswith(names.astype(str), "leg_") & (t == Label.OBSTACLE)
    top = names == "table_top"
    assert under.sum() > 500 and legs.sum() > 300 and top.sum() > 300
    lower = classify(sweep).point_labels.reshape(-1)  # the default robot: 0.5 m
    assert np.mean(lower[under] == Label.DRIVABLE) >= 0.95
    assert np.mean(lower[legs] == Label.OBSTACLE) >= 0.95
    assert np.mean(lower[top] == Label.OBSTACLE) >= 0.99  # an obstacle reading, not a cell's
    every = classify(sweep, config=make_config("tilting-laser", {"robot": {"height": None}}))
    assert np.mean(every.point_labels.reshape(-1)[under] == Label.OBSTACLE) >= 0.5


def test_the_floor_below_a_cliff_is_no_overhang():
    # hand-built: a cell holding the rim of a floor at the robot's level (z = 0) and the
    # lower floor 0.8 m below it; another holding the floor and a table top 0.7 m over it;
    # the robot 0.5 m tall: only the table top overhangs (the cliff's lowest reading is not
    # on the robot's ground)
    from drivable.grid import GridSpec, cell_stats, overhangs

    spec = GridSpec((0.0, 0.0), 0.1, (1, 2))
    points = np.array([[0.02, 0.05, 0.0], [0.08, 0.05, -0.8], [0.12, 0.05, 0.0], [0.18, 0.05, 0.7]])
    st = cell_stats(points, spec)

    class State:
        stats = st

    got = overhangs(points, State, 0.0, 0.5, 0.06)
    assert got.tolist() == [False, False, False, True]


def test_any_within_finds_a_neighbour_across_a_bin_edge_and_no_farther():
    # the floor-beside test's neighbour search: a point 4 cm away (across the bins' edge from
    # the query) counts at a 5 cm radius, one 6 cm away does not, nor any when there is none
    from drivable.classifiers.fused import any_within

    query = np.array([[0.049, 0.0], [1.0, 1.0], [2.0, 2.0]])
    points = np.array([[0.089, 0.0], [1.06, 1.0]])
    assert any_within(query, points, 0.05).tolist() == [True, False, False]
    assert any_within(query, np.zeros((0, 2)), 0.05).tolist() == [False, False, False]

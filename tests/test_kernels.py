"""Each compiled kernel against its numpy/scipy reference (tests/reference.py): exactly, or
to a stated float tolerance where the arithmetic differs."""

import numpy as np
import pytest
import reference
from scipy import ndimage

from drivable.classifiers.fused import (
    PointPlanes,
    bridge_gaps,
    nearest_within,
    on_steep_neighbour,
    point_verdicts,
    points_above_ground,
    reachable_ground,
    refine_points,
)
from drivable.classifiers.pca import hierarchical_pca, plane_fit
from drivable.geometry import chain_transforms, roll_tilt_mount
from drivable.grid import GridSpec, cell_stats, range_masks
from drivable.labels import Label
from drivable.sweep import Sweep, assemble


def test_assembly_matches_reference():
    rng = np.random.default_rng(0)
    ranges = rng.uniform(-0.5, 6.0, size=(30, 100)).astype(np.float32)
    ranges[3, 4], ranges[5, 6] = np.nan, np.inf
    sw = Sweep(
        ranges, -1.0, 0.02, roll_tilt_mount(), rng.uniform(-0.3, 0.6, (30, 2)), range_max=5.6
    )
    cloud = assemble(sw)
    rot, trans = chain_transforms(sw.mount, sw.joints)
    lo = float(np.nextafter(0.02, -np.inf))
    points, index = reference.assemble(ranges, sw.beam_angles, rot, trans, (lo, 5.6))
    np.testing.assert_array_equal(cloud.index, index)
    # the kernel sums r00*dc + r01*ds + t in another order: 1e-12 m is float64 rounding
    np.testing.assert_allclose(cloud.points, points, rtol=0, atol=1e-12)
    assert np.array_equal(cloud.index, np.flatnonzero(sw.valid_mask()))


def test_cell_stats_match_reference():
    rng = np.random.default_rng(1)
    pts = rng.uniform([-1.2, -1.2, -0.5], [1.2, 1.2, 0.5], size=(3000, 3))
    spec = GridSpec((-1.0, -1.0), 0.25, (8, 8))
    st = cell_stats(pts, spec)
    moments, z_min, z_max, cell = reference.cell_moments(pts, spec, st.local_origin)
    np.testing.assert_array_equal(st.cell, cell)
    # bincount adds in the same order as the kernel's loop: the sums agree to rounding
    np.testing.assert_allclose(np.moveaxis(st.moments, 0, -1), moments, rtol=1e-12, atol=1e-12)
    filled = moments[..., 0].reshape(-1) > 0
    np.testing.assert_array_equal(st.z_min.reshape(-1)[filled], z_min[filled])
    np.testing.assert_array_equal(st.z_max.reshape(-1)[filled], z_max[filled])
    sat = np.zeros((9, 9, 10))
    sat[1:, 1:] = np.cumsum(np.cumsum(moments, 0), 1)
    np.testing.assert_allclose(np.moveaxis(st.sat, 0, -1), sat, rtol=1e-12, atol=1e-9)


def test_plane_fit_matches_lapack():
    rng = np.random.default_rng(2)
    m = rng.normal(size=(500, 3, 3))
    cov = m @ m.transpose(0, 2, 1)
    cov[:10] = np.diag([1.0, 0.0, 0.0])  # points on a line along x
    ua, sa, na = plane_fit(cov)
    ub, sb, nb = reference.plane_fit(cov)
    # Jacobi against LAPACK: eigenvalues to 1e-10, directions to 1e-8 (converged to 1e-30
    # of the off-diagonal mass, not bit-identical)
    np.testing.assert_allclose(ua, ub, atol=1e-10)
    np.testing.assert_allclose(sa, sb, atol=1e-8)
    np.testing.assert_allclose(na, nb, atol=1e-8)
    np.testing.assert_allclose(na[:10], [[0, 0, 1]] * 10, atol=1e-12)  # horizontal line: flat


def _random_planes(seed):
    rng = np.random.default_rng(seed)
    h, w = 6, 7
    reach = rng.random((h, w)) < 0.6
    normal = np.zeros((h, w, 3))
    normal[..., 2] = 1.0
    normal[..., 0] = rng.normal(0, 0.1, (h, w))
    normal[..., 2][rng.random((h, w)) < 0.1] = 0.0  # vertical: no height
    centroid = rng.normal(0, 0.2, (h, w, 3))
    n = 2000
    cell = rng.integers(-1, h * w, n).astype(np.int32)
    lo = np.array([3.0, -2.0, 0.5])
    points = np.column_stack([rng.normal(size=(n, 2)), rng.normal(0, 0.1, n)]) + lo
    return rng, reach, normal, centroid, cell, lo, points


def _plane_at(normal, centroid, k, px, py):
    """numpy: the plane z = a x + b y + c of cell k (NaN where k < 0), as eq. 3.15 puts it."""
    with np.errstate(invalid="ignore", divide="ignore"):
        a = (-normal[..., 0] / normal[..., 2]).reshape(-1)
        b = (-normal[..., 1] / normal[..., 2]).reshape(-1)
        c = (centroid[..., 2] - a.reshape(normal.shape[:2]) * centroid[..., 0]).reshape(-1)
        c = c - b * centroid[..., 1].reshape(-1)
        out = a[np.maximum(k, 0)] * px + b[np.maximum(k, 0)] * py + c[np.maximum(k, 0)]
    return np.where(k >= 0, out, np.nan)


def test_per_point_passes_match_the_numpy_composition():
    """The two one-pass kernels against the chain they replace: plane heights at the points
    (numpy), the closest reachable plane around each point (reference.closest_ground) and
    the label rules, exactly (the same formulas in the same order)."""
    rng, reach, normal, centroid, cell, lo, points = _random_planes(3)
    planes = PointPlanes(normal, centroid, reach, cell, max_cells=2.0)
    px, py, pz = (points - lo).T
    nearest_cell = np.where(cell >= 0, planes.nearest[np.maximum(cell, 0)], -1)
    nearest = _plane_at(normal, centroid, nearest_cell, px, py)
    with np.errstate(invalid="ignore"):
        want_high = (cell >= 0) & (pz - nearest > 0.06)
    got_high = points_above_ground(points, lo, cell, planes, 0.06)
    np.testing.assert_array_equal(got_high, want_high)
    assert 0 < want_high.sum() < len(cell)
    # the cells of the high readings marked in the same pass, the others left as they were
    cells = rng.integers(0, 2, reach.shape).astype(np.uint8)
    want_cells = cells.copy()
    want_cells.reshape(-1)[cell[want_high]] = 7
    marked = points_above_ground(points, lo, cell, planes, 0.06, mark=(cells, np.uint8(7)))
    np.testing.assert_array_equal(marked, want_high)
    np.testing.assert_array_equal(cells, want_cells)

    labels = rng.integers(0, 4, len(cell)).astype(np.uint8)
    given = labels.copy()
    reach2 = reach & (rng.random(reach.shape) < 0.8)
    own = _plane_at(normal, centroid, cell, px, py)
    closest = reference.closest_ground(reach2, normal, centroid, cell, px, py, pz, nearest)
    want = labels.copy()
    with np.errstate(invalid="ignore"):
        above = (labels == Label.DRIVABLE) & (points[:, 2] - (own + lo[2]) > 0.05)
        flat = np.isin(labels, [Label.OBSTACLE, Label.UNKNOWN])
        on_ground = flat & (np.abs(points[:, 2] - (closest + lo[2])) <= 0.04)
    ok = cell >= 0
    want[ok & above] = Label.OBSTACLE
    want[ok & on_ground] = Label.DRIVABLE
    got = refine_points(
        labels, points, lo, cell, planes, reach2, point_obstacle_height=0.05, ground_tolerance=0.04
    )
    np.testing.assert_array_equal(got, want)
    assert (got != labels).sum() > 20  # the rules changed readings both ways
    assert np.array_equal(labels, given)  # the input is left as it was


def test_point_verdicts_are_the_passes_one_after_another():
    """The fused method's one pass over the readings against the passes it replaces: cell
    label, refinement, ground away from a rim, then steep feet and high readings as
    obstacles (reference.steep_foot for the foot rule), exactly."""
    rng, reach, normal, centroid, cell, lo, points = _random_planes(4)
    planes = PointPlanes(normal, centroid, reach, cell, max_cells=2.0)
    cells = rng.integers(0, 4, reach.shape).astype(np.uint8)
    steep = rng.random(reach.shape) < 0.3
    high = (rng.random(len(cell)) < 0.05) & (cell >= 0)
    away = (rng.random(len(cell)) < 0.1) & (cell >= 0)
    kw = dict(point_obstacle_height=0.05, ground_tolerance=0.04)
    got = point_verdicts(
        cells, points, lo, cell, planes, reach, steep, high, away, steep_foot_height=0.02, **kw
    )
    table = np.append(cells.reshape(-1), 0)
    want = refine_points(table[cell], points, lo, cell, planes, reach, **kw)
    want[away] = Label.DRIVABLE
    px, py, pz = (points - lo).T
    own = pz - _plane_at(normal, centroid, cell, px, py)
    with np.errstate(invalid="ignore"):
        lifted = own > 0.02

    def height_over(m, i):
        return pz[i] - _plane_at(normal, centroid, np.array([m]), px[i : i + 1], py[i : i + 1])[0]

    foot = lifted & reference.steep_foot(reach, steep, cell, own, height_over)
    want[foot | high] = Label.OBSTACLE
    np.testing.assert_array_equal(got, want)
    assert foot.sum() > 10 and (got != table[cell]).sum() > 50
    on_foot = on_steep_neighbour(points, lo, cell, planes, reach, steep, lift=0.02)
    np.testing.assert_array_equal(on_foot, foot)


def test_pca_matches_breadth_first_reference():
    rng = np.random.default_rng(5)
    floor = np.column_stack(
        [rng.uniform(0, 3.2, 8000), rng.uniform(0, 3.2, 8000), rng.normal(0, 0.003, 8000)]
    )
    posts = np.column_stack(
        [rng.uniform(1.0, 1.4, 800), rng.uniform(2.0, 2.4, 800), rng.uniform(0, 0.3, 800)]
    )
    spec = GridSpec((0.0, 0.0), 0.1, (32, 32))
    st = cell_stats(np.vstack([floor, posts]), spec)
    rough = (st.z_max - st.z_min) > 0.06
    for extra in ({}, {"rough_cells": rough, "cell_min_points": 2}):
        kw = dict(
            unevenness_threshold=1e-4, max_slope_deg=20, macro_cells=16, min_points=5, **extra
        )
        got = hierarchical_pca(st.sat, spec.shape, **kw)
        labels, unevenness, normal, centroid = reference.hierarchical_pca(st.sat, spec.shape, **kw)
        # depth-first and breadth-first visit the same regions: the same decisions; the
        # planes differ by the eigen-solvers' rounding (see test_plane_fit_matches_lapack)
        # and the centroids by one ulp (m / n against m * (1 / n))
        np.testing.assert_array_equal(got.labels, labels)
        np.testing.assert_allclose(got.unevenness, unevenness, atol=1e-12)
        np.testing.assert_allclose(got.normal, normal, atol=1e-9)
        np.testing.assert_allclose(got.centroid, centroid, rtol=1e-15, atol=1e-15)
        assert (got.labels == 2).any() and (got.labels == 1).any()


def test_flood_matches_connected_components():
    rng = np.random.default_rng(6)
    h, w = 40, 50
    ground = np.round(rng.normal(0, 0.04, (h, w)), 3) + np.where(np.arange(w) > 30, 0.3, 0.0)
    drivable = rng.random((h, w)) < 0.7
    seed = np.zeros((h, w), bool)
    seed[20, 5] = True
    for sd in (seed, np.zeros_like(seed)):  # with a seed, and the largest region without
        got = reachable_ground(ground, drivable, sd, max_step=0.06)
        np.testing.assert_array_equal(got, reference.flood(ground, drivable, sd, 0.06))
        assert 0 < got.sum() < drivable.sum()


def test_nearest_within_matches_distance_transform():
    rng = np.random.default_rng(7)
    h, w = 40, 50
    known = rng.random((h, w)) < 0.3
    query = rng.random((h, w)) < 0.5
    near = nearest_within(known, query, 2.5)
    dist = ndimage.distance_transform_edt(~known)
    rows, cols = np.divmod(np.arange(h * w), w)
    got = np.where(near >= 0, np.hypot(rows - near // w, cols - near % w), np.inf)
    want = np.where(dist.reshape(-1) <= 2.5, dist.reshape(-1), np.inf)
    q = query.reshape(-1)
    # ties between equally near cells may pick another cell, at exactly the same distance
    np.testing.assert_array_equal(got[q], want[q])
    assert (near[~q] == -1).all()


def test_nearest_within_breaks_ties_in_row_major_order():
    """Two known cells at one distance (above and left of the query): the one met first in
    row-major scan order, above, wins; a nearer one beats both; none within reach: -1."""
    known = np.zeros((5, 5), bool)
    known[1, 2] = known[2, 1] = True
    query = np.zeros((5, 5), bool)
    query[2, 2] = query[4, 4] = True
    near = nearest_within(known, query, 1.5)
    assert near[2 * 5 + 2] == 1 * 5 + 2 and near[4 * 5 + 4] == -1
    known[3, 3] = True  # diagonal: sqrt(2), farther than the two at 1
    assert nearest_within(known, query, 1.5)[2 * 5 + 2] == 1 * 5 + 2
    known[2, 2] = True  # the cell itself
    assert nearest_within(known, query, 1.5)[2 * 5 + 2] == 2 * 5 + 2


def test_bridge_gaps_joins_regions_across_a_gap_at_one_height_only():
    h, w = 5, 20
    ground = np.zeros((h, w))
    ground[:, 12:] = 0.0
    drivable = np.ones((h, w), bool)
    drivable[:, 8:11] = False  # a 3-cell unseen gap
    unseen = ~drivable
    seed = np.zeros((h, w), bool)
    seed[2, 0] = True
    kw = dict(max_step=0.06, max_cells=3.0)
    assert bridge_gaps(ground, drivable, unseen, seed, **kw)[:, 11:].all()
    assert not bridge_gaps(ground, drivable, unseen, seed, max_step=0.06, max_cells=2.0)[
        :, 11:
    ].any()
    ground[:, 11:] = 0.3  # the far side a step higher: never joined
    assert not bridge_gaps(ground, drivable, unseen, seed, **kw)[:, 11:].any()


def test_range_masks_match_reference():
    rng = np.random.default_rng(8)
    pts = rng.uniform(-80, 80, size=(5000, 3))
    sensor = np.array([1.0, -2.0, 0.5])
    got = range_masks(pts, sensor, 60.0, 2.5)
    want = reference.range_masks(pts, sensor, 60.0, 2.5)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    np.testing.assert_array_equal(got[2], want[2])
    assert range_masks(pts, np.zeros(3), 0.1, 5.0)[2] is None


def test_medians_match_scipy_exactly():
    """The compiled medians give scipy.ndimage's values, edges (mode="nearest") and ties
    included."""
    from drivable._median_kernel import median_3x1_kernel, median_3x3_kernel

    rng = np.random.default_rng(9)
    img = np.round(rng.uniform(0, 5, (37, 53)), 1).astype(np.float32)  # many ties
    img[rng.random(img.shape) < 0.1] = 0.0
    np.testing.assert_array_equal(
        median_3x3_kernel(img), ndimage.median_filter(img, size=3, mode="nearest")
    )
    valid = img > 0
    med = ndimage.median_filter(img, size=(1, 3), mode="nearest")
    all_valid = ndimage.minimum_filter(valid.astype(np.uint8), size=(1, 3), mode="nearest") > 0
    np.testing.assert_array_equal(median_3x1_kernel(img, valid), np.where(all_valid, med, img))


def test_prefilter_over_the_valid_readings_matches_reference():
    """The compiled prefilter (error codes left out of the 3 x 3 window) against the numpy
    reference, on random ranges with error codes, NaN and readings beyond the range."""
    from drivable._median_kernel import prefilter_valid_kernel

    rng = np.random.default_rng(4)
    r = np.round(rng.uniform(0.02, 6.0, (41, 67)), 2).astype(np.float32)  # ties, beyond 5.6
    r[rng.random(r.shape) < 0.15] = 0.005  # error codes
    r[rng.random(r.shape) < 0.05] = np.nan
    got = prefilter_valid_kernel(r, 0.02, 5.6)
    np.testing.assert_array_equal(got, reference.prefilter_valid(r, 0.02, 5.6))
    assert np.isnan(got).sum() > np.isnan(r).sum()  # readings mostly without echo dropped


def test_the_last_row_before_no_echo_keeps_its_range():
    """A nod's far row (3.7 m) between a row with no echo (error codes) and a nearer row
    (2.85 m): with the error codes taking part as 0 its 3 x 3 median is the nearer row's
    2.85 m, a phantom point 10 cm above the floor on a 7 deg beam; over the valid readings
    only (the default) it keeps 3.7 m. A lone spike in a row is still removed."""
    from drivable._median_kernel import prefilter_kernel, prefilter_valid_kernel

    img = np.array([[0.01] * 5, [3.7] * 5, [2.85] * 5, [2.27] * 5], np.float32)
    img[2, 2] = 0.9  # a spike (a foot in front of the beam for one reading)
    thesis_like = prefilter_kernel(img, 0.02, 5.6)
    valid_only = prefilter_valid_kernel(img, 0.02, 5.6)
    assert thesis_like[1, 2] == pytest.approx(2.85) and valid_only[1, 2] == pytest.approx(3.7)
    assert valid_only[2, 2] == pytest.approx(2.85) and thesis_like[2, 2] == pytest.approx(2.85)
    assert np.isnan(valid_only[0]).all()


def test_drops_kernel_matches_reference():
    """The compiled drops across rows against the numpy reference, on the default arena's
    depth image (a cliff, a ramp's open sides, stepfield shadows): the same readings marked,
    the same segments (in another order)."""
    from drivable.classifiers.depth_edges import drops_across_rows, look_mask
    from drivable.config import make_config
    from drivable.pipeline import prefilter
    from drivable.range_image import sweep_range_image
    from drivable.sim import build_scene, simulate_sweep
    from drivable.sweep import leveled_transforms

    sweep, _ = simulate_sweep(build_scene("arena", 0), seed=0)
    ranges = prefilter(sweep, make_config("tilting-laser"))
    transforms = leveled_transforms(sweep)
    img = sweep_range_image(sweep, ranges, assemble(sweep, ranges, transforms), *transforms)
    look = look_mask(img, True)
    args = (img.points, img.valid, img.dirs, img.origins, look)
    kw = dict(max_step=0.06, range_max=5.6, max_range=3.5)
    marks, segments = drops_across_rows(*args, **kw)
    want_marks, want_segments = reference.drops_across_rows(*args, **kw)
    np.testing.assert_array_equal(marks, want_marks)
    assert marks.sum() > 50
    order = lambda seg: seg[np.lexsort(seg.reshape(len(seg), 4).T[::-1])]  # noqa: E731
    np.testing.assert_allclose(order(segments), order(want_segments), atol=1e-12)


def test_between_observed_matches_shifted_masks():
    from drivable.classifiers.fused import between_observed

    rng = np.random.default_rng(5)
    for shape, gap in (((40, 57), 2), ((13, 9), 5), ((6, 6), 0), ((5, 30), 12)):
        count = (rng.random(shape) < 0.3) * rng.integers(1, 9, shape)
        np.testing.assert_array_equal(
            between_observed(count, gap), reference.between_observed(count, gap)
        )


def test_cell_layers_match_numpy_exactly():
    """V_H, the planes' coefficients and the ground under each cell centre: the kernels do
    numpy's operations in numpy's order, so they agree bit for bit (NaN where numpy's is)."""
    from drivable.classifiers.pca import pca_features, plane_coefficients
    from drivable.config import make_config
    from drivable.grid import grid_statistics
    from drivable.sim import build_scene, simulate_sweep

    sweep, _ = simulate_sweep(build_scene("ramp15", 3), seed=3)
    config = make_config("tilting-laser")
    grid = grid_statistics(assemble(sweep).points, np.zeros(3), config.grid)
    st = grid.stats
    # V_H from the moments before they were summed: the reference on the same sums
    points = assemble(sweep).points
    _, use, _ = range_masks(points, np.zeros(3), config.grid.max_range, config.grid.min_range)
    moments, *_ = reference.cell_moments(points[use], grid.spec, st.local_origin)
    np.testing.assert_allclose(
        st.height_variance, reference.moment_variance(np.moveaxis(moments, -1, 0)), atol=1e-12
    )
    pca = pca_features(grid, config)
    res = pca.result
    for j, (got, want) in enumerate(
        zip(
            plane_coefficients(res.normal, res.centroid),
            reference.plane_layers(res.normal, res.centroid),
        )
    ):
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(res.plane[..., j], want)  # as the PCA paints them
    want = reference.ground_heights(
        res.normal, res.centroid, res.labels, grid.spec, st.local_origin
    )
    np.testing.assert_array_equal(pca.ground, want)
    assert np.isfinite(pca.ground).sum() > 500


def test_erosion_matches_the_convolution():
    from drivable.classifiers.variance import erode_isolated

    rng = np.random.default_rng(9)
    for shape, share in (((31, 47), 0.1), ((5, 5), 0.5), ((1, 9), 0.4), ((60, 2), 0.2)):
        obstacle = rng.random(shape) < share
        np.testing.assert_array_equal(erode_isolated(obstacle), reference.erode_isolated(obstacle))


def test_grid_tables_match_numpy_exactly():
    from drivable.grid import _binning, cells_beyond, cells_within, count_table

    rng = np.random.default_rng(9)
    layers = rng.normal(size=(37, 23, 10))
    two_pass = np.zeros((38, 24, 10))
    two_pass[1:, 1:] = layers
    one_pass = two_pass.copy()
    _binning.row_prefix_kernel(two_pass, 0, 37)
    _binning.column_prefix_kernel(two_pass, 0, 23)
    _binning.summed_area_kernel(one_pass)
    # the one-pass table adds in the same order as the two passes: equal bit for bit
    np.testing.assert_array_equal(one_pass, two_pass)
    np.testing.assert_allclose(two_pass[1:, 1:], np.cumsum(np.cumsum(layers, 0), 1), atol=1e-12)
    mask = rng.random((37, 23)) < 0.3
    table = np.zeros((38, 24), np.int64)
    table[1:, 1:] = np.cumsum(np.cumsum(mask, 0), 1)
    np.testing.assert_array_equal(count_table(mask), table)
    spec = GridSpec((-3.0, -2.0), 0.25, (37, 23))
    cx, cy = spec.centers()
    sensor = np.array([0.6, 1.3, 0.0])
    gap = np.hypot(
        np.maximum(np.abs(cx - sensor[0]) - 0.125, 0), np.maximum(np.abs(cy - sensor[1]) - 0.125, 0)
    )
    np.testing.assert_array_equal(cells_beyond(spec, sensor, 2.0), gap > 2.0)
    # a disc centred on a cell centre: cells exactly on its rim (whole cells away along the
    # axes; hypot(2, 1) cells on the diagonal) decide by hypot as numpy's
    on_centre = (-1.875, -1.125)
    cases = [((0.6, 1.3), 1.0), ((-3.5, -2.4), 0.7), ((40.0, 0.0), 1.0)]
    cases += [(on_centre, 0.5), (on_centre, float(np.hypot(0.5, 0.25)))]
    for xy, radius in cases:
        expect = np.hypot(cx - xy[0], cy - xy[1]) <= radius
        np.testing.assert_array_equal(cells_within(spec, xy, radius), expect)


def test_sensor_height_kernels_match_the_numpy_composition():
    from drivable._sensor_height_kernel import _votes, flat_cells_kernel

    rng = np.random.default_rng(11)
    spec = GridSpec((-13.2, -7.6), 0.4, (70, 90))
    labels = rng.integers(0, 3, spec.shape).astype(np.uint8)
    ground = rng.normal(-1.7, 0.05, spec.shape)
    ground[rng.random(spec.shape) < 0.1] = np.nan
    slope = rng.uniform(0, 40, spec.shape)
    slope[rng.random(spec.shape) < 0.05] = np.nan
    sensor, radius = (1.3, 2.1), 9.5
    got = flat_cells_kernel(
        labels, ground, slope, *spec.origin, spec.resolution, *sensor, radius, 25.0, np.uint8(1)
    )
    cx, cy = spec.centers()  # the whole grid, as the estimate once read it
    with np.errstate(invalid="ignore"):
        flat = (
            (labels == 1)
            & np.isfinite(ground)
            & (slope < 25.0)
            & (np.hypot(cx - sensor[0], cy - sensor[1]) <= radius)
        )
    want = np.column_stack([cx[flat] - sensor[0], cy[flat] - sensor[1], ground[flat]])
    assert 100 < len(want) < flat.size // 4  # the circle lies inside the grid: a real crop
    np.testing.assert_array_equal(got, want)

    coefs = np.column_stack([rng.normal(0, 0.05, (50, 2)), rng.normal(-1.7, 0.05, 50)])
    x, y, z = (np.ascontiguousarray(want[:, i]) for i in range(3))
    votes = [_votes(x, y, z, *coef, 0.1) for coef in coefs]
    residual = np.abs(want[:, :2] @ coefs[:, :2].T + coefs[:, 2] - want[:, 2:3])
    np.testing.assert_array_equal(votes, (residual < 0.1).sum(axis=0))


def _splitmix64(seed):
    # SplitMix64 as published (Steele, Lea and Flood 2014; Vigna's splitmix64.c), in
    # Python's integers
    state, mask = seed, 2**64 - 1
    while True:
        state = (state + 0x9E3779B97F4A7C15) & mask
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        yield z ^ (z >> 31)


def test_cell_triples_are_splitmix64_scaled_to_the_cells():
    from drivable._sensor_height_kernel import cell_triples

    draws = _splitmix64(0)
    # the published first outputs from seed 0
    assert [next(draws) for _ in range(3)] == [
        0xE220A8397B1DCDAF,
        0x6E789E6AA1B965F4,
        0x06C45D188009454F,
    ]
    for n, seed in ((3852, 0), (7, 5), (1, 3), (2**31 + 11, 2**40)):
        draws = _splitmix64(seed)
        want = [((next(draws) >> 32) * n) >> 32 for _ in range(300)]
        got = cell_triples(n, 100, seed)
        assert got.shape == (100, 3) and got.dtype == np.int64
        assert got.reshape(-1).tolist() == want
        assert got.min() >= 0 and got.max() < n
    np.testing.assert_array_equal(cell_triples(3852, 50, 0), cell_triples(3852, 50, 0))
    # spread over the cells: each tenth of 1000 cells drawn about as often (3000 draws)
    tenths = np.bincount(cell_triples(1000, 1000, 9).reshape(-1) // 100, minlength=10)
    assert tenths.min() > 240 and tenths.max() < 360


def test_ground_plane_kernel_matches_lapack():
    from drivable._sensor_height_kernel import cell_triples, ground_plane_kernel

    rng = np.random.default_rng(12)
    max_tan = np.tan(np.radians(25.0))
    rows_seen = set()
    for trial in range(24):
        n = int(rng.integers(20, 3000))
        xy = rng.uniform(-20, 20, (n, 2))
        tilt = rng.normal(0, 0.05, 2)
        z = xy @ tilt - 1.7 + rng.normal(0, 0.02, n)
        roof = rng.random(n) < rng.uniform(0, 0.6)  # a second, higher plane: a car's roof
        z[roof] += rng.uniform(0.5, 1.5)
        xyz = np.column_stack([xy, z])
        picks = cell_triples(n, 300, trial)
        voters = np.arange(n) if n <= 800 else np.arange(800) * n // 800
        miss, refits = (1e-6, 2) if trial % 2 else (1e-2, 0)
        status, c0, c1, c2, inliers, rows = ground_plane_kernel(
            xyz, picks, voters, max_tan, 0.1, miss, refits
        )
        want = reference.ground_plane(xyz, picks, voters, max_tan, 0.1, miss, refits)
        assert (status, inliers, rows) == (want[0], want[2], want[3]), trial
        # the same plane; the arithmetic (elimination against LAPACK) differs in rounding
        np.testing.assert_allclose([c0, c1, c2], want[1], rtol=0, atol=1e-9)
        rows_seen.add(rows)
    assert min(rows_seen) < 30 and max(rows_seen) > 60  # the ground share sets the count
    # every cell on one plane: the first flat triple has every vote, and the draws stop
    flat = np.column_stack([xy, xy @ [0.02, -0.01] - 1.7])
    picks = np.array([[0, 0, 1], [0, 1, 2], [3, 4, 5], [6, 7, 8]])
    got = ground_plane_kernel(flat, picks, np.arange(len(flat)), max_tan, 0.1, 1e-6, 2)
    assert (got[0], got[4], got[5]) == (0, len(flat), 2)
    np.testing.assert_allclose(got[1:4], [0.02, -0.01, -1.7], atol=1e-9)
    # three cells on a line: no plane through them
    line = np.column_stack([np.arange(5.0), np.arange(5.0), np.zeros(5)])
    picks = np.array([[0, 1, 2], [1, 2, 3]])
    assert ground_plane_kernel(line, picks, np.arange(5), max_tan, 0.1, 1e-6, 2)[0] == 1
    # a wall: every plane too steep
    wall = np.column_stack([rng.uniform(0, 1, 6), np.zeros(6), rng.uniform(0, 2, 6)])
    wall[:, 1] = wall[:, 0] * 1e-3 + rng.normal(0, 1e-2, 6)
    steep = np.array([[0, 1, 2], [3, 4, 5]])
    assert reference.ground_plane(wall, steep, np.arange(6), max_tan, 0.1, 1e-6, 2)[0] == 2
    assert ground_plane_kernel(wall, steep, np.arange(6), max_tan, 0.1, 1e-6, 2)[0] == 2


def test_sym3_eigen_closed_form_and_its_fallback_match_lapack():
    """The closed form on well-separated eigenvalues, Jacobi where two (nearly) coincide:
    eigenvalues as LAPACK's to 1e-12, each column an eigenvector (residual under 1e-10),
    the distinct one's direction as LAPACK's."""
    from drivable.classifiers._pca_kernel import sym3_eigen

    rng = np.random.default_rng(13)
    spectra = [(0.01, 0.5, 1.0), (1e-6, 0.3, 2.0), (0.01, 1.0, 1.0), (0.01, 0.01, 1.0)]
    spectra += [(0.2, 0.2 * (1 + 1e-6), 1.0), (3e-4, 2.0, 2.0 + 1e-9)]
    for spectrum in spectra:
        for _ in range(50):
            q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            cov = q @ np.diag(spectrum) @ q.T
            vals, vecs = np.empty(3), np.empty((3, 3))
            sym3_eigen(cov.copy(), vals, vecs)
            want_vals, want_vecs = np.linalg.eigh(cov)
            np.testing.assert_allclose(vals, want_vals, rtol=0, atol=1e-12)
            np.testing.assert_allclose(cov @ vecs - vecs * vals, 0.0, atol=1e-10)
            np.testing.assert_allclose(np.abs(vecs.T @ vecs), np.eye(3), atol=1e-10)
            distinct = [
                k
                for k in range(3)
                if all(abs(want_vals[k] - want_vals[j]) > 1e-3 for j in range(3) if j != k)
            ]
            for k in distinct:
                assert abs(vecs[:, k] @ want_vecs[:, k]) > 1 - 1e-10


def test_variance_labels_match_the_numpy_composition():
    from drivable.classifiers.variance import classify_variance, erode_isolated

    rng = np.random.default_rng(14)
    v = rng.uniform(0, 2e-3, (40, 50))
    d = rng.uniform(0, 0.2, (40, 50))
    v[rng.random(v.shape) < 0.1] = np.nan
    count = rng.integers(0, 6, (40, 50)).astype(np.float64)
    for erode in (False, True):
        got = classify_variance(
            v, d, count, variance_threshold=1e-3, height_diff_threshold=0.1, min_points=2,
            erode=erode,
        )  # fmt: skip
        known = count >= 2
        with np.errstate(invalid="ignore"):
            obstacle = known & (v > 1e-3) & (d > 0.1)
        if erode:
            obstacle = erode_isolated(obstacle)
        want = np.where(obstacle, Label.OBSTACLE, np.where(known, Label.DRIVABLE, Label.UNKNOWN))
        np.testing.assert_array_equal(got, want.astype(np.uint8))
        assert (got == Label.OBSTACLE).sum() > 20


def test_bridged_flood_searches_lazily_for_the_same_cells():
    """The flood that searches an unseen cell's nearest drivable one only when it reaches
    the cell against the eager composition (every unseen cell's bridge, then the flood):
    the same cells on random grids, and without a passable seed the largest component."""
    from drivable.classifiers.fused import bridged_ground_kernel, nearest_within

    rng = np.random.default_rng(12)
    bridged = 0
    for trial in range(40):
        h, w = (int(v) for v in rng.integers(3, 40, 2))
        ground = np.round(rng.normal(0, 0.05, (h, w)), 2)
        drivable = rng.random((h, w)) < rng.uniform(0.2, 0.8)
        unseen = ~drivable & (rng.random((h, w)) < 0.7)
        seed = np.zeros((h, w), bool)
        if trial % 4:  # a few seeds; else none: the largest component
            seed.flat[rng.integers(0, h * w, 3)] = True
        max_cells = float(rng.choice([1.0, 3.0, 6.0]))
        near = nearest_within(drivable, unseen & ~drivable, max_cells / 2 + 0.5)
        filled, passable = bridged_ground_kernel(ground, drivable, near)
        want = reachable_ground(filled, passable, seed, max_step=0.06) & drivable
        got = bridge_gaps(ground, drivable, unseen, seed, max_step=0.06, max_cells=max_cells)
        np.testing.assert_array_equal(got, want)
        bridged += (got & ~reachable_ground(ground, drivable, seed, max_step=0.06)).any()
    assert bridged >= 10  # the bridges joined regions in many of the grids


def test_cell_masks_judge_the_gaps_between_scan_lines_as_between_observed():
    """The cell masks decide a plane cell's gap between observed cells for that cell alone:
    the same as ``between_observed`` over the whole grid, on random grids and gaps."""
    from drivable.classifiers._fused_kernels import cell_verdict_masks
    from drivable.classifiers.fused import between_observed

    rng = np.random.default_rng(13)
    for _ in range(30):
        h, w = (int(v) for v in rng.integers(1, 30, 2))
        count = np.where(rng.random((h, w)) < rng.uniform(0.05, 0.6), 3.0, 0.0)
        pca = rng.integers(0, 3, (h, w)).astype(np.uint8)
        ground = np.where(rng.random((h, w)) < 0.9, 0.0, np.nan)
        gap = int(rng.integers(0, 6))
        none = np.zeros((h, w), bool)
        nan = np.full((h, w), np.nan)
        _, _, any_plane, _, _ = cell_verdict_masks(
            pca, nan, ground, none, nan, count, none, gap, 2.0, 0.2, 20.0, np.uint8(1), np.uint8(0)
        )
        want = (pca == 1) & np.isfinite(ground) & between_observed(count, gap)
        np.testing.assert_array_equal(any_plane, want)


def test_the_grid_stage_makes_the_variance_test_as_the_variance_stage_would():
    """The variance test made per cell while the grid stage finishes it, against the test
    made afterwards from the layers (classify_variance), and D_H against z_max - z_min,
    exactly: the fused method's variance labels do not depend on which made them."""
    from drivable.classifiers.variance import classify_variance, variance_labels
    from drivable.config import make_config
    from drivable.grid import grid_statistics
    from drivable.sim import build_scene, simulate_sweep

    config = make_config("tilting-laser")
    for scene in ("stairs", "cliff", "slotted_box"):
        sweep, _ = simulate_sweep(build_scene(scene, 4), seed=4)
        grid = grid_statistics(
            assemble(sweep).points, np.zeros(3), config.grid, variance=config.variance
        )
        st, v = grid.stats, config.variance
        np.testing.assert_array_equal(st.height_range, st.z_max - st.z_min)
        want = classify_variance(
            st.height_variance,
            st.z_max - st.z_min,
            st.count,
            variance_threshold=v.variance_threshold,
            height_diff_threshold=v.height_diff_threshold,
            min_points=config.grid.min_points,
        )
        np.testing.assert_array_equal(variance_labels(st.variance_cells), want)
        assert (want == Label.OBSTACLE).sum() > 10 and (want == Label.DRIVABLE).sum() > 100


def test_bounding_the_planes_over_a_cell_changes_no_reading():
    """The per-point pass skips comparing a reading plane by plane where it lies more than
    the tolerance outside the lowest and highest its cell's planes reach over the cell: the
    same labels as comparing every reading, on random planes and readings (some on cell
    edges), with the refinement alone and with every rule."""
    rng = np.random.default_rng(15)
    spec = GridSpec((-1.0, -2.0), 0.4, (9, 11))
    h, w = spec.shape
    lo = np.array([0.3, -0.2, 0.5])
    reach = rng.random((h, w)) < 0.5
    normal = np.column_stack(
        [rng.normal(0, 0.3, h * w), rng.normal(0, 0.3, h * w), np.ones(h * w)]
    ).reshape(h, w, 3)
    normal /= np.linalg.norm(normal, axis=2, keepdims=True)
    cx, cy = spec.centers()
    centroid = np.stack([cx - lo[0], cy - lo[1], rng.normal(0, 0.2, (h, w))], axis=2)
    n = 6000
    xy = rng.uniform([-1.0, -2.0], [-1.0 + 0.4 * w, -2.0 + 0.4 * h], (n, 2))
    xy[:300, 0] = -1.0 + 0.4 * rng.integers(0, w, 300)  # on the cells' edges
    points = np.column_stack([xy, lo[2] + rng.normal(0, 0.4, n)])
    row, col, inside = spec.cell_index(points[:, :2])
    cell = np.where(inside, row * w + col, -1).astype(np.int32)
    plain = PointPlanes(normal, centroid, reach, cell, max_cells=2.0)
    bounded = PointPlanes(normal, centroid, reach, cell, max_cells=2.0)
    bounded.corner = np.asarray(spec.origin) - lo[:2]
    bounded.resolution = spec.resolution
    labels = rng.integers(0, 3, n).astype(np.uint8)
    kw = dict(point_obstacle_height=0.05, ground_tolerance=0.08)
    want = refine_points(labels, points, lo, cell, plain, reach, **kw)
    got = refine_points(labels, points, lo, cell, bounded, reach, **kw)
    np.testing.assert_array_equal(got, want)
    assert (want != labels).sum() > 100
    cells = rng.integers(0, 4, (h, w)).astype(np.uint8)
    steep = rng.random((h, w)) < 0.3
    no = np.zeros(n, bool)
    args = (cells, points, lo, cell)
    rest = (reach, steep, no, no)
    want = point_verdicts(*args, plain, *rest, steep_foot_height=0.02, **kw)
    got = point_verdicts(*args, bounded, *rest, steep_foot_height=0.02, **kw)
    np.testing.assert_array_equal(got, want)

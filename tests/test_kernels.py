"""The compiled kernels and their numpy equivalents give the same answers."""

import numpy as np

from drivable import _kernels
from drivable.geometry import roll_tilt_mount
from drivable.grid import GridSpec, cell_stats, plane_fit
from drivable.sweep import Sweep, assemble


def _both(monkeypatch, fn):
    compiled = fn()
    monkeypatch.setattr(_kernels, "HAVE_NUMBA", False)
    plain = fn()
    monkeypatch.setattr(_kernels, "HAVE_NUMBA", True)
    return compiled, plain


def test_assemble_paths_agree(monkeypatch):
    rng = np.random.default_rng(0)
    ranges = rng.uniform(-0.5, 6.0, size=(30, 100)).astype(np.float32)
    ranges[3, 4], ranges[5, 6] = np.nan, np.inf
    sw = Sweep(ranges, -1.0, 0.02, roll_tilt_mount(), rng.uniform(-0.3, 0.6, (30, 2)),
               range_max=5.6)
    a, b = _both(monkeypatch, lambda: assemble(sw))
    np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_allclose(a.points, b.points, atol=1e-12)
    assert np.array_equal(np.sort(a.index), np.flatnonzero(sw.valid_mask()))


def test_cell_stats_paths_agree(monkeypatch):
    rng = np.random.default_rng(1)
    pts = rng.uniform([-1, -1, -0.5], [1, 1, 0.5], size=(3000, 3))
    spec = GridSpec((-1.0, -1.0), 0.25, (8, 8))
    a, b = _both(monkeypatch, lambda: cell_stats(pts, spec))
    np.testing.assert_allclose(a.moments, b.moments, atol=1e-9)
    np.testing.assert_allclose(a.sat, b.sat, atol=1e-9)
    np.testing.assert_array_equal(a.z_min, b.z_min)


def test_plane_fit_paths_agree(monkeypatch):
    rng = np.random.default_rng(2)
    m = rng.normal(size=(500, 3, 3))
    cov = m @ m.transpose(0, 2, 1)
    cov[:10] = np.diag([1.0, 0.0, 0.0])  # points on a line along x
    (ua, sa, na), (ub, sb, nb) = _both(monkeypatch, lambda: plane_fit(cov))
    np.testing.assert_allclose(ua, ub, atol=1e-10)
    np.testing.assert_allclose(sa, sb, atol=1e-8)
    np.testing.assert_allclose(na, nb, atol=1e-8)
    np.testing.assert_allclose(na[:10], [[0, 0, 1]] * 10, atol=1e-12)  # horizontal line: flat


def test_closest_ground_paths_agree(monkeypatch):
    from drivable.classify.fused import closest_ground_at_points

    rng = np.random.default_rng(3)
    h, w = 6, 7
    reach = rng.random((h, w)) < 0.6
    normal = np.zeros((h, w, 3))
    normal[..., 2] = 1.0
    normal[..., 0] = rng.normal(0, 0.1, (h, w))
    centroid = rng.normal(0, 0.2, (h, w, 3))
    n = 400
    cell = rng.integers(-1, h * w, n)
    x, y, z = rng.normal(size=(3, n))
    nearest = np.where(rng.random(n) < 0.3, np.nan, rng.normal(size=n))
    a, b = _both(monkeypatch, lambda: closest_ground_at_points(reach, normal, centroid, cell,
                                                               x, y, z, nearest))
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_pca_paths_agree(monkeypatch):
    from drivable.classify.pca import hierarchical_pca

    rng = np.random.default_rng(5)
    floor = np.column_stack([rng.uniform(0, 3.2, 8000), rng.uniform(0, 3.2, 8000),
                             rng.normal(0, 0.003, 8000)])
    posts = np.column_stack([rng.uniform(1.0, 1.4, 800), rng.uniform(2.0, 2.4, 800),
                             rng.uniform(0, 0.3, 800)])
    spec = GridSpec((0.0, 0.0), 0.1, (32, 32))
    st = cell_stats(np.vstack([floor, posts]), spec)
    rough = (st.z_max - st.z_min) > 0.06
    for extra in ({}, {"rough_cells": rough, "cell_min_points": 2}):
        kw = dict(unevenness_threshold=1e-4, max_slope_deg=20, macro_cells=16, min_points=5,
                  **extra)
        a, b = _both(monkeypatch, lambda: hierarchical_pca(st.sat, spec.shape, **kw))
        np.testing.assert_array_equal(a.labels, b.labels)
        np.testing.assert_allclose(a.unevenness, b.unevenness, atol=1e-12)
        np.testing.assert_allclose(a.normal, b.normal, atol=1e-9)
        np.testing.assert_allclose(a.centroid, b.centroid, atol=1e-12)


def test_flood_and_nearest_paths_agree(monkeypatch):
    from drivable.classify.fused import bridge_gaps, nearest_ground_at_points, reachable_ground

    rng = np.random.default_rng(6)
    h, w = 40, 50
    ground = np.round(rng.normal(0, 0.04, (h, w)), 3) + np.where(np.arange(w) > 30, 0.3, 0.0)
    drivable = rng.random((h, w)) < 0.7
    seed = np.zeros((h, w), bool)
    seed[20, 5] = True
    unseen = ~drivable & (rng.random((h, w)) < 0.8)
    for sd in (seed, np.zeros_like(seed)):  # with a seed, and the largest region without
        a, b = _both(monkeypatch, lambda: reachable_ground(ground, drivable, sd, max_step=0.06))
        np.testing.assert_array_equal(a, b)
    a, b = _both(monkeypatch, lambda: bridge_gaps(ground, drivable, unseen, seed, max_step=0.06,
                                                  max_cells=3.0))
    assert np.mean(a == b) > 0.99  # ties between equally near cells may fall either way
    # the nearest known cell: the same distance as scipy's exact transform (ties aside)
    from scipy import ndimage

    query = rng.random((h, w)) < 0.5
    near = _kernels.nearest_within(drivable, query, 2.5)
    dist = ndimage.distance_transform_edt(~drivable)
    rows, cols = np.divmod(np.arange(h * w), w)
    got = np.where(near >= 0, np.hypot(rows - near // w, cols - near % w), np.inf)
    want = np.where(dist.reshape(-1) <= 2.5, dist.reshape(-1), np.inf)
    q = query.reshape(-1)
    np.testing.assert_allclose(got[q], want[q])
    # and through nearest_ground_at_points, where every cell holds the same plane
    normal = np.zeros((h, w, 3))
    normal[..., 2] = 1.0
    centroid = np.zeros((h, w, 3))
    centroid[..., 2] = 0.25
    cell = rng.integers(-1, h * w, 3000)
    x, y = rng.normal(size=(2, 3000))
    a, b = _both(monkeypatch, lambda: nearest_ground_at_points(drivable, normal, centroid, cell,
                                                               x, y, 2.0))
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(a[~np.isnan(a)], 0.25)


def test_range_masks_paths_agree(monkeypatch):
    rng = np.random.default_rng(7)
    pts = rng.uniform(-80, 80, size=(5000, 3))
    a, b = _both(monkeypatch, lambda: _kernels.range_masks(pts, np.array([1.0, -2.0, 0.5]), 60.0, 2.5))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_allclose(a[2], b[2])
    assert _kernels.range_masks(pts, np.zeros(3), 0.1, 5.0)[2] is None

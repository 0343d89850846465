import numpy as np
import pytest

from drivable.classifiers.pca import plane_fit
from drivable.grid import GridSpec, cell_stats, grid_around, mean_and_covariance, region_moments


def test_region_covariance_matches_numpy():
    rng = np.random.default_rng(0)
    pts = rng.uniform([0, 0, -0.5], [2.0, 1.0, 0.5], size=(5000, 3))
    spec = GridSpec((0.0, 0.0), 0.1, (10, 20))
    st = cell_stats(pts, spec)
    # rectangle rows 2..7, cols 3..15
    m = region_moments(st.sat, np.array([2]), np.array([3]), np.array([7]), np.array([15]))
    mean, cov = mean_and_covariance(m)
    sel = (pts[:, 0] >= 0.3) & (pts[:, 0] < 1.5) & (pts[:, 1] >= 0.2) & (pts[:, 1] < 0.7)
    local = pts[sel] - st.local_origin
    assert m[0, 0] == sel.sum()
    np.testing.assert_allclose(mean[0], local.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(cov[0], np.cov(local.T, bias=True), atol=1e-12)


def test_far_from_origin_same_covariance():
    """10 km from the origin the shifting theorem would cancel; local moments do not."""
    rng = np.random.default_rng(1)
    pts = np.column_stack(
        [rng.uniform(0, 1, 2000), rng.uniform(0, 1, 2000), rng.normal(0, 0.003, 2000)]
    )
    far = pts + [1e4, -1e4, 50.0]
    out = []
    for p, origin in ((pts, (0.0, 0.0)), (far, (1e4, -1e4))):
        spec = GridSpec(origin, 0.5, (2, 2))
        st = cell_stats(p, spec, z_origin=float(p[:, 2].mean().round()))
        m = region_moments(st.sat, np.array([0]), np.array([0]), np.array([2]), np.array([2]))
        out.append(mean_and_covariance(m)[1][0])
    np.testing.assert_allclose(out[0], out[1], atol=1e-10)
    assert out[0][2, 2] == pytest.approx(np.var(pts[:, 2]), rel=1e-6)


def test_plane_fit_of_a_tilted_plane():
    # z = tan(15 deg) x: unevenness 0, slope 15 deg, normal (-sin, 0, cos)
    x, y = np.meshgrid(np.linspace(0, 1, 30), np.linspace(0, 1, 30))
    a = np.radians(15)
    pts = np.column_stack([x.ravel(), y.ravel(), np.tan(a) * x.ravel()])
    cov = np.cov(pts.T, bias=True)[None]
    u, slope, normal = plane_fit(cov)
    assert u[0] == pytest.approx(0, abs=1e-12)
    assert slope[0] == pytest.approx(15.0, abs=1e-9)
    np.testing.assert_allclose(normal[0], [-np.sin(a), 0, np.cos(a)], atol=1e-9)


def test_grid_around_and_cell_index():
    spec = grid_around((0.0, 0.0), 1.0, 0.1)
    assert spec.shape == (21, 21)
    row, col, inside = spec.cell_index(np.array([[0.05, 0.05], [-1.2, 0], [0.95, -0.95]]))
    assert inside.tolist() == [True, False, True]
    # row grows with y, column with x
    assert (row[0], col[0]) == (10, 10) and (row[2], col[2]) == (0, 19)

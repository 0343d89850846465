"""Grid statistics: points binned into square cells with per-cell moments and summed-area
tables of them, so any rectangle of cells has its mean and covariance in O(1) (thesis 3.4.1,
3.4.2; eqs. 3.11 and 3.14).

Numerics: the shifting theorem (eqs. 3.11, 3.14) cancels badly far from the origin, so all
moments are taken in float64 relative to a local origin (the grid's centre and the sensor's
height), never in the input frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernels
from ._kernels import cell_moments, summed_area

# moment layers: count, first moments, second moments (upper triangle of x x^T)
N, SX, SY, SZ, SXX, SXY, SXZ, SYY, SYZ, SZZ = range(10)
N_MOMENTS = 10


@dataclass(frozen=True)
class GridSpec:
    """``shape`` (rows, cols) cells of ``resolution`` metres; ``origin`` is the (x, y) of the
    lower-left corner of cell [0, 0]. Row index grows with y, column with x."""

    origin: tuple[float, float]
    resolution: float
    shape: tuple[int, int]

    @property
    def n_cells(self) -> int:
        return self.shape[0] * self.shape[1]

    def cell_index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row, column and inside-mask of points ``[N, 2]``."""
        col = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        inside = (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])
        return row, col, inside

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates ``(x [H, W], y [H, W])``."""
        xs = self.origin[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution
        return np.meshgrid(xs, ys, indexing="xy")


def grid_around(sensor_xy, max_range: float, resolution: float, extent=None) -> GridSpec:
    """A grid covering ``max_range`` around the sensor, aligned to whole cells. ``extent``
    ``(x_min, y_min, x_max, y_max)`` (where the points are) crops it, so that empty land
    costs no cells; the sensor's cell always stays in."""
    n_half = int(np.ceil(max_range / resolution))
    sx = np.floor(sensor_xy[0] / resolution)
    sy = np.floor(sensor_xy[1] / resolution)
    c0, c1 = sx - n_half, sx + n_half + 1  # cell columns [c0, c1)
    r0, r1 = sy - n_half, sy + n_half + 1
    if extent is not None:
        x_min, y_min, x_max, y_max = extent
        c0 = max(c0, min(sx, np.floor(x_min / resolution)))
        c1 = min(c1, max(sx + 1, np.floor(x_max / resolution) + 1))
        r0 = max(r0, min(sy, np.floor(y_min / resolution)))
        r1 = min(r1, max(sy + 1, np.floor(y_max / resolution) + 1))
    origin = (float(c0 * resolution), float(r0 * resolution))
    return GridSpec(origin, float(resolution), (int(r1 - r0), int(c1 - c0)))


@dataclass(frozen=True, eq=False)
class CellStats:
    """Per-cell moments ``[10, H, W]`` about ``local_origin`` (x, y, z), their summed-area
    tables ``[10, H + 1, W + 1]`` (so a rectangle's moments are four look-ups), per-cell ``z_min``/``z_max`` (NaN where empty), and each
    binned point's flat cell index ``cell [N]`` (-1 for points outside the grid)."""

    spec: GridSpec
    local_origin: np.ndarray
    moments: np.ndarray
    sat: np.ndarray
    z_min: np.ndarray
    z_max: np.ndarray
    cell: np.ndarray

    @property
    def count(self) -> np.ndarray:
        return self.moments[N]


def cell_stats(points: np.ndarray, spec: GridSpec, use: np.ndarray | None = None,
               z_origin: float = 0.0) -> CellStats:
    """Bin ``points [N, 3]`` (those where ``use``) into ``spec`` and accumulate moments."""
    h, w = spec.shape
    local_origin = np.array([spec.origin[0] + w * spec.resolution / 2,
                             spec.origin[1] + h * spec.resolution / 2, z_origin])
    use_mask = np.ones(points.shape[0], bool) if use is None else use
    compiled = _kernels.bin_and_accumulate(points, use_mask, spec.origin, spec.resolution,
                                           spec.shape, local_origin)
    if compiled is not None:
        cell, per_cell, z_min, z_max = compiled
    else:
        row, col, inside = spec.cell_index(points[:, :2])
        inside &= use_mask
        cell = np.where(inside, row * w + col, -1)
        p = points - local_origin
        per_cell, z_min, z_max = cell_moments(p[:, 0], p[:, 1], p[:, 2], cell, h * w)
    per_cell = per_cell.reshape(h, w, N_MOMENTS)
    empty = per_cell[:, :, N].reshape(-1) == 0
    z_min[empty] = np.nan
    z_max[empty] = np.nan
    # [10, H, W] views of layer-innermost arrays: the layout the kernels fill fastest
    moments = np.moveaxis(per_cell, -1, 0)
    sat = np.moveaxis(summed_area(per_cell), -1, 0)
    return CellStats(spec, local_origin, moments, sat,
                     z_min.reshape(h, w) + z_origin, z_max.reshape(h, w) + z_origin, cell)


def region_moments(sat: np.ndarray, r0, c0, r1, c1) -> np.ndarray:
    """Moments ``[10, R]`` of the cell rectangles ``[r0, r1) x [c0, c1)`` (arrays of R)."""
    return sat[:, r1, c1] - sat[:, r0, c1] - sat[:, r1, c0] + sat[:, r0, c0]


def mean_and_covariance(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean ``[R, 3]`` and covariance ``[R, 3, 3]`` from moments ``[10, R]`` by the shifting
    theorem, ``C = 1/n sum x x^T - 1/n^2 sum x sum x^T`` (eq. 3.14). NaN where n = 0."""
    n = m[N]
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = 1.0 / n
        mean = np.stack([m[SX], m[SY], m[SZ]], axis=1) * inv[:, None]
        cxx = m[SXX] * inv - mean[:, 0] ** 2
        cxy = m[SXY] * inv - mean[:, 0] * mean[:, 1]
        cxz = m[SXZ] * inv - mean[:, 0] * mean[:, 2]
        cyy = m[SYY] * inv - mean[:, 1] ** 2
        cyz = m[SYZ] * inv - mean[:, 1] * mean[:, 2]
        czz = m[SZZ] * inv - mean[:, 2] ** 2
    cov = np.stack([np.stack([cxx, cxy, cxz], -1), np.stack([cxy, cyy, cyz], -1),
                    np.stack([cxz, cyz, czz], -1)], -2)
    return mean, cov


def plane_fit(cov: np.ndarray, line_ratio: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigen-decomposition of covariances ``[R, 3, 3]`` (eq. 3.16) -> unevenness ``u [R]``,
    the eigenvalue whose eigenvector is most vertical (eq. 3.17), slope ``delta [R]`` in
    degrees of that normal (eq. 3.18), and the unit normal ``[R, 3]`` with n_z >= 0."""
    if _kernels.HAVE_NUMBA:
        return _kernels._plane_fit_numba(np.ascontiguousarray(cov, np.float64), line_ratio)
    r = cov.shape[0]
    u = np.full(r, np.nan)
    slope = np.full(r, np.nan)
    normal = np.full((r, 3), np.nan)
    ok = np.isfinite(cov).all(axis=(1, 2))
    if ok.any():
        vals, vecs = np.linalg.eigh(cov[ok])
        k = np.argmax(np.abs(vecs[:, 2, :]), axis=1)  # eigenvector most along z
        rows = np.arange(k.size)
        u[ok] = np.maximum(vals[rows, k], 0.0)
        nrm = vecs[rows, :, k]
        # points on a line (one ring or scan line crossing a region): the two small
        # eigenvalues are equal and their eigenvectors arbitrary; the normal is then the
        # direction perpendicular to the line that is most vertical
        line = vals[:, 1] <= line_ratio * vals[:, 2]
        if line.any():
            e = vecs[line, :, 2]
            n_line = np.array([0.0, 0.0, 1.0]) - e[:, 2:3] * e
            length = np.linalg.norm(n_line, axis=1, keepdims=True)
            good = length[:, 0] > 1e-9
            idx = np.flatnonzero(line)[good]
            nrm[idx] = n_line[good] / length[good]
            u_ok = u[ok]
            u_ok[idx] = np.maximum(vals[idx, 1], 0.0)
            u[ok] = u_ok
        nrm *= np.where(nrm[:, 2] < 0, -1.0, 1.0)[:, None]
        normal[ok] = nrm
        slope[ok] = np.degrees(np.arccos(np.clip(np.abs(nrm[:, 2]), 0.0, 1.0)))
    return u, slope, normal

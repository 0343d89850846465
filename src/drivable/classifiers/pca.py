"""Hierarchical PCA with adaptive cell size (thesis 3.4.2, [NDPP09]).

The thesis' ``recursivePCA(area)``: a region whose points are flat (unevenness ``u``, eq.
3.17, under the threshold) and not too steep (slope ``delta``, eq. 3.18) is one drivable
plane; otherwise it is split across its longest axis, down to single cells, which then are
obstacles. Every region's covariance comes from the summed-area tables in O(1) (eq. 3.14),
and the recursion runs compiled on an explicit stack, depth first
(:mod:`drivable.classifiers._pca_kernel`).

This module owns the PCA stage, the plane fit of a covariance (eqs. 3.16-3.18) and the
plane geometry the fused method looks up (heights of a plane at points).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .._threads import ranges, run_pieces
from .._workspace import scratch
from ..grid import count_table
from ..labels import Label
from ._pca_kernel import (
    ground_height_kernel,
    hierarchical_pca_kernel,
    plane_fit_kernel,
    plane_layers_kernel,
)
from .base import Features, Scan, point_labels_from_cells


@dataclass(frozen=True, eq=False)
class PCAResult:
    """Per cell: ``labels``, the unevenness ``u`` and slope (deg) of the region that decided
    it, that region's id (-1: none) and its plane ``z = a x + b y + c`` (``plane [H, W, 3]``,
    the grid's local frame); per region (by id), its normal and centroid (``planes [R, 6]``:
    n_x, n_y, n_z, c_x, c_y, c_z, local frame), kept once rather than painted into every
    cell. NaN where no plane was assigned."""

    labels: np.ndarray
    unevenness: np.ndarray
    slope_deg: np.ndarray
    region: np.ndarray
    plane: np.ndarray
    planes: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """Each cell's unit normal ``[H, W, 3]`` (its region's; NaN where none)."""
        return self._per_cell(slice(0, 3))

    @property
    def centroid(self) -> np.ndarray:
        """Each cell's region centroid ``[H, W, 3]`` (NaN where none)."""
        return self._per_cell(slice(3, 6))

    def _per_cell(self, columns: slice) -> np.ndarray:
        out = np.full((*self.region.shape, 3), np.nan)
        has = self.region >= 0
        out[has] = self.planes[self.region[has], columns]
        return out


@functools.lru_cache(maxsize=8)
def macro_regions(shape: tuple[int, int], macro_cells: int) -> np.ndarray:
    """The first macro-regions ``[R, 4]`` (r0, c0, r1, c1; half-open; int64, read-only)
    that tile the grid: the same for every scan of a sensor, so kept."""
    h, w = shape
    r0 = np.arange(0, h, macro_cells)
    c0 = np.arange(0, w, macro_cells)
    rr, cc = np.meshgrid(r0, c0, indexing="ij")
    out = np.stack(
        [
            rr.ravel(),
            cc.ravel(),
            np.minimum(rr.ravel() + macro_cells, h),
            np.minimum(cc.ravel() + macro_cells, w),
        ],
        axis=1,
    ).astype(np.int64)
    out.setflags(write=False)
    return out


def hierarchical_pca(
    sat: np.ndarray,
    shape: tuple[int, int],
    *,
    unevenness_threshold: float,
    max_slope_deg: float,
    macro_cells: int,
    min_points: int,
    cell_min_points: int = 3,
    rough_cells: np.ndarray | None = None,
    line_ratio: float = 1e-3,
) -> PCAResult:
    """Run the adaptive-cell PCA over a grid given its moment summed-area tables.

    Parameters
    ----------
    sat : ``[10, H + 1, W + 1]`` summed-area tables of the cell moments.
    shape : (H, W) cells.
    unevenness_threshold : ``u`` (eq. 3.17) under this, m^2, is flat.
    max_slope_deg : ``delta`` (eq. 3.18) under this is not too steep.
    macro_cells : edge of the first macro-regions, cells.
    min_points : fewer points in a region: no plane.
    cell_min_points : fewer points in a single cell: unknown, not obstacle.
    rough_cells : optional ``[H, W]`` mask of cells whose own height range is more than a
        step: a small obstacle (a bar) in a large flat region barely moves the region's
        covariance, so a region holding such a cell is split as if it were uneven.
    line_ratio : points on a line (second eigenvalue under this share of the largest) get
        the most vertical normal across the line.

    Returns
    -------
    PCAResult

    References
    ----------
    Thesis 3.4.2 (``recursivePCA``), eqs. 3.14-3.18.
    """
    h, w = shape
    rough = np.zeros((1, 1), np.int32)
    if rough_cells is not None:
        rough = count_table(rough_cells)
    sat_hwk = np.ascontiguousarray(sat.transpose(1, 2, 0), np.float64)  # layers innermost
    out = (
        np.zeros((h, w), np.uint8),  # labels
        np.full((h, w), np.nan),  # unevenness
        np.full((h, w), np.nan),  # slope
        np.full((h, w), -1, np.int64),  # region
        scratch("pca plane", (h, w, 3)),  # plane
    )
    out[4].fill(np.nan)
    regions0 = macro_regions((int(shape[0]), int(shape[1])), int(macro_cells))
    per_row = -(-w // macro_cells)  # macro-regions in a row of them
    bands = ranges(-(-h // macro_cells), 16)
    # each band's regions' normals and centroids (a region covers a cell at least)
    tables = [
        scratch(f"pca planes {j}", (min(m1 * macro_cells, h) * w - m0 * macro_cells * w, 6))
        for j, (m0, m1) in enumerate(bands)
    ]

    def rows_of_macro_regions(m0, m1, table):
        # the macro-regions of macro rows [m0, m1): a band of grid rows of its own
        return hierarchical_pca_kernel(
            sat_hwk,
            rough,
            regions0[m0 * per_row : m1 * per_row],
            float(unevenness_threshold),
            float(max_slope_deg),
            float(min_points),
            float(cell_min_points),
            float(line_ratio),
            *out,
            table,
        )

    made = run_pieces(
        lambda m0, m1: rows_of_macro_regions(m0, m1, tables[bands.index((m0, m1))]), bands
    )
    # one thread takes the macro-regions last to first (a stack), so a band's ids follow
    # those of every band after it: the same ids as one pass over all of them
    region = out[3]
    after = np.cumsum([0] + made[::-1])[:-1][::-1] if len(bands) > 1 else [0]
    for (m0, m1), offset in zip(bands, after):
        if offset:
            band = region[m0 * macro_cells : m1 * macro_cells]
            band[band >= 0] += offset
    # the ids run through the bands last to first: their tables in that order
    planes = (
        tables[0][: made[0]]
        if len(bands) == 1
        else np.concatenate([t[:n] for t, n in zip(tables[::-1], made[::-1])])
    )
    return PCAResult(*out, planes)


def plane_fit(cov: np.ndarray, line_ratio: float = 1e-3):
    """Planes of covariances ``[R, 3, 3]``.

    Returns
    -------
    u : ``[R]`` the eigenvalue whose eigenvector is most vertical (eq. 3.17), m^2.
    slope : ``[R]`` slope ``delta`` of that normal (eq. 3.18), degrees.
    normal : ``[R, 3]`` the unit normal with n_z >= 0.

    Points on a line (the two smaller eigenvalues under ``line_ratio`` of the largest: one
    scan line crossing a region) get the direction across the line that is most vertical.

    References
    ----------
    Thesis eqs. 3.16 (eigen-decomposition), 3.17, 3.18.
    """
    return plane_fit_kernel(np.ascontiguousarray(cov, np.float64), float(line_ratio))


def plane_coefficients(normal: np.ndarray, centroid: np.ndarray):
    """Planes as ``z = a x + b y + c`` per cell (three ``[H, W]`` arrays; NaN where none):
    three numbers to look up per point instead of two vectors."""
    if normal.ndim == 3:  # a grid of planes: one compiled pass
        out = tuple(np.empty(normal.shape[:2]) for _ in range(3))
        f64 = np.ascontiguousarray
        plane_layers_kernel(f64(normal, np.float64), f64(centroid, np.float64), *out)
        return out
    with np.errstate(invalid="ignore", divide="ignore"):
        a = -normal[..., 0] / normal[..., 2]
        b = -normal[..., 1] / normal[..., 2]
        c = centroid[..., 2] - a * centroid[..., 0] - b * centroid[..., 1]
    return a, b, c


@dataclass(frozen=True, eq=False)
class PCAFeatures:
    """The PCA stage's output for the methods: the per-cell result, the ground height of
    each drivable cell's plane at its centre (data frame; NaN elsewhere) and the layers."""

    result: PCAResult
    ground: np.ndarray
    layers: dict


def pca_features(grid, config) -> PCAFeatures:
    """The PCA stage on a :class:`~drivable.grid.GridState`: the slope limit is the robot's
    (``robot.max_slope_deg``), and a cell higher than ``pca.split_step_factor`` times the
    robot's step splits its region."""
    p, st = config.pca, grid.stats
    with np.errstate(invalid="ignore"):
        rough = st.height_range > p.split_step_factor * config.robot.max_step
    res = hierarchical_pca(
        st.sat,
        grid.spec.shape,
        unevenness_threshold=p.unevenness_threshold,
        max_slope_deg=config.robot.max_slope_deg,
        macro_cells=p.macro_cells,
        min_points=p.min_points,
        cell_min_points=config.grid.min_points,
        rough_cells=rough,
        line_ratio=p.line_ratio,
    )
    lo = st.local_origin
    spec = grid.spec
    ground = ground_height_kernel(
        res.region,
        res.planes,
        res.labels,
        float(spec.origin[0]),
        float(spec.origin[1]),
        float(spec.resolution),
        np.asarray(lo, np.float64),
    )
    return PCAFeatures(
        res,
        ground,
        {
            "unevenness": res.unevenness,
            "slope_deg": res.slope_deg,
            "ground_height": ground,
            "pca_region": res.region.astype(np.float64),
        },
    )


class PCAStage:
    """The hierarchical PCA stage (thesis 3.4.2), and the sensor's height from its ground
    where nobody gave it."""

    name = "pca"
    timed_as = "pca"

    def run(self, features: Features, scan: Scan) -> Features:
        from ..sensor_height import estimate_sensor_height

        config = scan.config
        pca = pca_features(features.grid, config)
        if features.height_estimate is not None:
            return features.with_(pca=pca)
        # nobody said: the data do
        estimate = estimate_sensor_height(
            features.grid, pca, features.sensor, radius=config.robot.height_search_radius
        )
        return features.with_(pca=pca, sensor_height=estimate.height, height_estimate=estimate)


class HierarchicalPCA:
    """``--method pca``: the thesis' recursive PCA alone (3.4.2)."""

    name = "pca"
    description = "hierarchical PCA with adaptive cells (thesis 3.4.2)"

    def stages(self, config) -> dict[str, dict]:
        return {"pca": {}}

    def decide(self, features, config):
        cells = features.pca.result.labels.copy()
        cells[features.grid.out_of_range] = Label.OUT_OF_RANGE
        return cells, point_labels_from_cells(cells, features)

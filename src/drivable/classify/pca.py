"""Hierarchical PCA with adaptive cell size (thesis 3.4.2, [NDPP09]).

The thesis' ``recursivePCA(area)``: a region whose points are flat (unevenness ``u``, eq.
3.17, under the threshold) and not too steep (slope ``delta``, eq. 3.18) is one drivable
plane; otherwise it is split across its longest axis, down to single cells, which then are
obstacles. Every region's covariance comes from the summed-area tables in O(1), and there is
no Python call per region: compiled (numba), the recursion runs on an explicit stack; in
numpy, breadth-first, a whole level of regions per array operation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._kernels import hierarchical_pca_kernel
from ..grid import N, mean_and_covariance, plane_fit, region_moments
from ..labels import Label


@dataclass(frozen=True, eq=False)
class PCAResult:
    """Per cell: ``labels``, the unevenness ``u`` and slope (deg) of the region that decided
    it, that region's id, and its plane (``normal [H, W, 3]`` and ``centroid [H, W, 3]`` in the
    grid's local frame). NaN where no plane was assigned."""

    labels: np.ndarray
    unevenness: np.ndarray
    slope_deg: np.ndarray
    region: np.ndarray
    normal: np.ndarray
    centroid: np.ndarray


def hierarchical_pca(sat: np.ndarray, shape: tuple[int, int], *, unevenness_threshold: float,
                     max_slope_deg: float, macro_cells: int, min_points: int,
                     cell_min_points: int = 3, rough_cells: np.ndarray | None = None) -> PCAResult:
    """Run the adaptive-cell PCA over a grid given its moment summed-area tables.

    ``rough_cells [H, W]`` (optional) marks cells whose own height range is more than a step:
    a small obstacle (a bar) in a large flat region barely moves the region's covariance, so
    a region holding such a cell is split as if it were uneven (``has_step``)."""
    h, w = shape
    rough_sat = None
    if rough_cells is not None:
        rough_sat = np.zeros((h + 1, w + 1))
        rough_sat[1:, 1:] = np.cumsum(np.cumsum(rough_cells.astype(np.float64), 0), 1)
    # the first macro-regions tile the grid
    r0 = np.arange(0, h, macro_cells)
    c0 = np.arange(0, w, macro_cells)
    R0, C0 = np.meshgrid(r0, c0, indexing="ij")
    regions = np.stack([R0.ravel(), C0.ravel(), np.minimum(R0.ravel() + macro_cells, h),
                        np.minimum(C0.ravel() + macro_cells, w)], axis=1)
    decided = []  # per level: (rectangles, label, u, slope, normal, centroid)
    # compiled: the thesis' recursion with an explicit stack; numpy: breadth-first, a whole
    # level of regions per array operation
    sat_hwk = np.moveaxis(sat, 0, -1)  # layer-innermost: contiguous for the kernel
    compiled = hierarchical_pca_kernel(sat_hwk, rough_sat, regions, unevenness_threshold,
                                       max_slope_deg, min_points, cell_min_points)
    if compiled is not None:
        return PCAResult(*compiled)
    while regions.size:
        m = region_moments(sat, regions[:, 0], regions[:, 1], regions[:, 2], regions[:, 3])
        n = m[N]
        mean, cov = mean_and_covariance(m)
        u, slope, nrm = plane_fit(cov)
        single = (regions[:, 2] - regions[:, 0] == 1) & (regions[:, 3] - regions[:, 1] == 1)
        has_points = n >= min_points
        is_flat = has_points & (u < unevenness_threshold)
        if rough_sat is not None:
            r0, c0, r1, c1 = regions.T
            has_step = (rough_sat[r1, c1] - rough_sat[r0, c1] - rough_sat[r1, c0]
                        + rough_sat[r0, c0]) > 0
            is_flat &= ~(has_step & ~single)
        is_steep = slope >= max_slope_deg
        plane = is_flat & ~is_steep
        obstacle = single & ~plane & (n >= cell_min_points)
        done = plane | single | ~has_points
        keep = plane | obstacle
        lab = np.where(plane, Label.DRIVABLE, Label.OBSTACLE).astype(np.uint8)
        decided.append((regions[keep], lab[keep], u[keep], slope[keep], nrm[keep], mean[keep]))
        split = regions[~done]
        if not split.size:
            break
        # split across the longest axis, in the middle (thesis: "mittig quer zur längsten Achse")
        rs = split[:, 2] - split[:, 0]
        cs = split[:, 3] - split[:, 1]
        by_rows = rs >= cs
        mid_r = split[:, 0] + rs // 2
        mid_c = split[:, 1] + cs // 2
        first = split.copy()
        second = split.copy()
        first[by_rows, 2] = mid_r[by_rows]
        second[by_rows, 0] = mid_r[by_rows]
        first[~by_rows, 3] = mid_c[~by_rows]
        second[~by_rows, 1] = mid_c[~by_rows]
        regions = np.concatenate([first, second])

    rects, lab, u, slope, nrm, mean = (np.concatenate(parts) for parts in zip(*decided))
    region_id = paint_rectangles(rects, shape)
    labels = np.full(shape, Label.UNKNOWN, np.uint8)
    has = region_id >= 0
    rid = region_id[has]
    labels[has] = lab[rid]
    unevenness = np.full(shape, np.nan)
    unevenness[has] = u[rid]
    slope_deg = np.full(shape, np.nan)
    slope_deg[has] = slope[rid]
    normal = np.full((h, w, 3), np.nan)
    normal[has] = nrm[rid]
    centroid = np.full((h, w, 3), np.nan)
    centroid[has] = mean[rid]
    return PCAResult(labels, unevenness, slope_deg, region_id, normal, centroid)


def paint_rectangles(rects: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Index of the disjoint rectangle ``[r0, r1) x [c0, c1)`` covering each cell, -1 for none:
    a 2-D difference array and two cumulative sums, no loop over rectangles."""
    h, w = shape
    diff = np.zeros((h + 1, w + 1), np.int64)
    val = np.arange(1, rects.shape[0] + 1)
    np.add.at(diff, (rects[:, 0], rects[:, 1]), val)
    np.add.at(diff, (rects[:, 0], rects[:, 3]), -val)
    np.add.at(diff, (rects[:, 2], rects[:, 1]), -val)
    np.add.at(diff, (rects[:, 2], rects[:, 3]), val)
    return np.cumsum(np.cumsum(diff, axis=0), axis=1)[:h, :w] - 1

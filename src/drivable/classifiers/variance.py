"""Height variance per grid cell (thesis 3.4.1): of the points ``p_i = (x_i, y_i, z_i)`` of a
cell (eqs. 3.10, 3.12), the height variance ``V_H`` (eq. 3.11, by the shifting theorem, with
a share of the highest and lowest points left out) and the max height difference ``D_H``
(eq. 3.13); obstacle where both exceed their thresholds; erosion of isolated obstacle cells.

This module owns the variance stage and ``--method variance``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..labels import Code, Label
from ._variance_kernel import erode_isolated_kernel, variance_test_kernel, verdict_labels_kernel
from .base import Features, Scan, point_labels_from_cells

# the labels of a cell's test (unknown, drivable, obstacle), made once: never written
_CODES = np.array([Code.UNKNOWN, Code.DRIVABLE, Code.OBSTACLE], np.uint8)


def trimmed_height_variance(
    z: np.ndarray, cell: np.ndarray, n_cells: int, *, trim_share: float
) -> np.ndarray:
    """``V_H`` per cell (eq. 3.11) of the cell's points (eq. 3.10) after dropping
    ``trim_share`` of the highest and of the lowest (thesis 3.4.1, against outliers).

    Parameters
    ----------
    z : ``[N]`` point heights, metres.
    cell : ``[N]`` each point's flat cell index (-1: unused).
    n_cells : cells of the grid.
    trim_share : share left out at each end, in [0, 0.5).

    Returns
    -------
    ``[n_cells]`` variance, m^2 (eq. 3.11); NaN where fewer than two points remain.
    """
    use = cell >= 0
    z, cell = z[use], cell[use]
    order = np.lexsort((z, cell))
    z_sorted, c_sorted = z[order], cell[order]
    count = np.bincount(c_sorted, minlength=n_cells)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    rank = np.arange(z_sorted.size) - start[c_sorted]
    n = count[c_sorted]
    drop = np.floor(trim_share * n).astype(np.int64)
    keep = (rank >= drop) & (rank < n - drop)
    zk, ck = z_sorted[keep], c_sorted[keep]
    # relative to each cell's mean: the shifting theorem then cancels nothing
    n_k = np.bincount(ck, minlength=n_cells).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(ck, weights=zk, minlength=n_cells) / n_k
        dz = zk - mean[ck]
        s1 = np.bincount(ck, weights=dz, minlength=n_cells)
        s2 = np.bincount(ck, weights=dz * dz, minlength=n_cells)
        v = (s2 - s1 * s1 / n_k) / (n_k - 1)  # eq. 3.11
    v[n_k < 2] = np.nan
    return v


def erode_isolated(obstacle: np.ndarray) -> np.ndarray:
    """An obstacle cell with no obstacle in its 8-neighbourhood becomes drivable."""
    return erode_isolated_kernel(np.ascontiguousarray(obstacle, np.bool_))


def classify_variance(
    v_h: np.ndarray,
    d_h: np.ndarray,
    count: np.ndarray,
    *,
    variance_threshold: float,
    height_diff_threshold: float,
    min_points: int,
    erode: bool = True,
) -> np.ndarray:
    """Cell labels ``[H, W]`` from ``V_H``, ``D_H`` and point counts (steps 5 and 6 of 3.4.1),
    in one compiled pass for the test and one for the labels and the erosion."""
    f64 = lambda a: np.ascontiguousarray(a, np.float64)  # noqa: E731
    test = np.array([min_points, variance_threshold, height_diff_threshold], np.float64)
    return variance_labels(variance_test_kernel(f64(v_h), f64(d_h), f64(count), test), erode)


def variance_labels(verdict: np.ndarray, erode: bool = True) -> np.ndarray:
    """Cell labels ``[H, W]`` from each cell's variance test (bit 0 known, bit 1 an
    obstacle; :attr:`~drivable.grid.CellStats.variance_cells`)."""
    return verdict_labels_kernel(np.ascontiguousarray(verdict, np.uint8), bool(erode), _CODES)


@dataclass(frozen=True, eq=False)
class VarianceFeatures:
    """The variance stage's output: cell ``labels`` of the thesis' test, ``D_H`` per cell
    (``height_range``) and the layers ``height_variance`` and ``height_range``."""

    labels: np.ndarray
    height_range: np.ndarray
    layers: dict


def variance_features(points: np.ndarray, grid, config, *, trimmed: bool) -> VarianceFeatures:
    """Thesis 3.4.1 on a :class:`~drivable.grid.GridState`: ``V_H`` (eq. 3.11; trimmed where
    ``trimmed``, else straight from the moments) and ``D_H`` (eq. 3.13) of each cell's points
    (eqs. 3.10, 3.12)."""
    st, spec, v = grid.stats, grid.spec, config.variance
    d_h = st.height_range  # eq. 3.13, the grid stage's
    thresholds = (config.grid.min_points, v.variance_threshold, v.height_diff_threshold)
    test = tuple(float(t) for t in thresholds)
    v_h = st.height_variance  # eq. 3.11 straight from the moments (the grid stage's)
    if not trimmed and st.variance_test == test:  # the grid stage made this test per cell
        labels = variance_labels(st.variance_cells, v.erode_isolated)
    else:
        if trimmed:
            v_h = trimmed_height_variance(
                points[:, 2], st.cell, spec.n_cells, trim_share=v.trim_share
            ).reshape(spec.shape)
        labels = classify_variance(
            v_h,
            d_h,
            st.count,
            variance_threshold=v.variance_threshold,
            height_diff_threshold=v.height_diff_threshold,
            min_points=config.grid.min_points,
            erode=v.erode_isolated,
        )
    return VarianceFeatures(labels, d_h, {"height_variance": v_h, "height_range": d_h})


class VarianceStage:
    """The height-variance stage (thesis 3.4.1): ``V_H`` and ``D_H`` per cell."""

    name = "variance"
    timed_as = "variance"

    def run(self, features: Features, scan: Scan, *, trimmed: bool = False) -> Features:
        return features.with_(
            variance=variance_features(features.points, features.grid, scan.config, trimmed=trimmed)
        )


class HeightVariance:
    """``--method variance``: the thesis' height-variance test alone (3.4.1)."""

    name = "variance"
    description = "height variance per cell (thesis 3.4.1)"

    def stages(self, config) -> dict[str, dict]:
        return {"variance": {"trimmed": True}}  # the thesis' V_H drops the highest and lowest

    def decide(self, features, config):
        cells = features.variance.labels.copy()
        cells[features.grid.out_of_range] = Label.OUT_OF_RANGE
        return cells, point_labels_from_cells(cells, features)

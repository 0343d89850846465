"""Terrain classifiers (thesis 3.4) and the fused default, as a registry of methods.

Every method has one signature: the features the stages computed (:class:`Features`) in,
cell labels ``[H, W]`` and per-point labels ``[N]`` out. A method names the stages it needs
(``variance``, ``pca``, ``depth``, ``drops``); the pipeline (:mod:`drivable.pipeline`) runs
those and nothing else. The stages and methods are pure functions on arrays; none opens a
file.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..grid import cell_values
from .depth_edges import DepthFeatures, DepthImageEdges
from .fused import Fused
from .pca import HierarchicalPCA, PCAFeatures
from .variance import HeightVariance, VarianceFeatures


@dataclass(frozen=True, eq=False)
class Features:
    """What the stages computed for one input: the points ``[N, 3]`` (data frame), the grid
    stage's :class:`~drivable.grid.GridState`, the sensor's position, the sensor's height
    above the ground it stands on (None: unknown), and each stage's output where it ran."""

    points: np.ndarray
    grid: object
    sensor: np.ndarray
    sensor_height: float | None
    variance: VarianceFeatures | None = None
    pca: PCAFeatures | None = None
    depth: DepthFeatures | None = None


class Method(Protocol):
    """A classification method: its ``name`` (the ``--method`` value), the stages it needs
    for a configuration, and its decision."""

    name: str
    description: str

    def stages(self, config) -> tuple[str, ...]: ...

    def decide(self, features: Features, config) -> tuple[np.ndarray, np.ndarray]: ...


def point_labels_from_cells(cells: np.ndarray, features: Features) -> np.ndarray:
    """Each point takes its cell's label; points outside the grid (or not used) are 0."""
    return cell_values(cells.astype(np.uint8, copy=False), features.grid.stats.cell, 0)


def edge_counts(features: Features, with_drops: bool = False) -> np.ndarray:
    """Per cell ``[H, W]``: points the depth stage marked, plus (``with_drops``) one for each
    cell a drop segment passes through."""
    spec, cell = features.grid.spec, features.grid.stats.cell
    if features.depth is None:
        return np.zeros(spec.shape, np.int64)
    marked = features.depth.obstacle & (cell >= 0)
    counts = np.bincount(cell[marked], minlength=spec.n_cells).reshape(spec.shape)
    drops = features.depth.drops
    if with_drops and drops is not None and len(drops):
        counts = counts + spec.cells_on_segments(drops)
    return counts


# the thesis' methods in its order (3.4.1-3.4.3), then the fused default
METHODS: dict[str, Method] = {
    m.name: m for m in (HeightVariance(), HierarchicalPCA(), DepthImageEdges(), Fused())
}
DEFAULT_METHOD = "fused"

__all__ = [
    "DEFAULT_METHOD",
    "Features",
    "METHODS",
    "Method",
    "edge_counts",
    "point_labels_from_cells",
]

"""What every stage and method shares: the features a scan's stages compute, the context they
read, the stage and method protocols, and the helpers that turn cell labels into point
labels. The stage modules (``variance``, ``pca``, ``depth_edges``, ``fused``) import from
here and from nothing above them, so :mod:`drivable.classifiers` can import them all.

A new classifier is a :class:`Method` in a module of its own (the stages it asks for, and its
decision), registered in :data:`drivable.classifiers.METHODS`; a new feature is a
:class:`Stage` registered in :data:`drivable.classifiers.STAGES`."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from ..grid import cell_values


@dataclass(frozen=True, eq=False)
class Features:
    """What the stages computed for one input: the points ``[N, 3]`` (data frame), the grid
    stage's :class:`~drivable.grid.GridState`, the sensor's position, the sensor's height
    above the ground it stands on (None: unknown) and where that came from
    (:class:`~drivable.sensor_height.HeightEstimate`), and each stage's output where it
    ran (keyed by the stage's name). ``path``: where a moving sensor stood along the way
    (``[P, 3]``, :func:`~drivable.grid.path_stops`), None for one that stood still.
    ``overhang [N]``: the readings above ``robot.height`` that the robot drives under (left
    out of the grid; None: none)."""

    points: np.ndarray
    grid: object
    sensor: np.ndarray
    sensor_height: float | None
    height_estimate: object | None = None
    path: np.ndarray | None = None
    overhang: np.ndarray | None = None
    variance: object | None = None
    pca: object | None = None
    depth: object | None = None

    def with_(self, **fields) -> Features:
        return replace(self, **fields)


@dataclass(frozen=True, eq=False)
class Scan:
    """What a stage may read besides the features: the input (a sweep or None for a cloud),
    the cloud that was assembled or given, a sweep's prefiltered ranges and per-scan
    transforms, and the configuration."""

    sweep: object | None
    cloud: object
    ranges: np.ndarray | None
    transforms: tuple | None
    config: object


class Stage(Protocol):
    """One feature stage (thesis 3.4: variance, PCA, the depth image; Fig. 4.8 its chain):
    its ``name`` (what methods ask for and the :class:`Features` field it fills), the name it
    is timed under, and the step itself.
    ``options`` are what the method asked of it (see :meth:`Method.stages`)."""

    name: str
    timed_as: str

    def run(self, features: Features, scan: Scan, **options) -> Features: ...


class Method(Protocol):
    """A classification method: its ``name`` (the ``--method`` value), the stages it needs
    for a configuration, each with its options (``{"variance": {"trimmed": True}}``), and its
    decision: cell labels ``[H, W]`` and per-point labels ``[N]``, and, where it has some,
    a dict of its own grid layers (``{"reached": ...}``) third."""

    name: str
    description: str

    def stages(self, config) -> dict[str, dict]: ...

    def decide(self, features: Features, config) -> tuple[np.ndarray, ...]: ...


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

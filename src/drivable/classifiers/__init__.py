"""Terrain classifiers (thesis 3.4) and the fused default, as registries of stages and
methods.

Every method has one signature: the features the stages computed (:class:`Features`) in,
cell labels ``[H, W]`` and per-point labels ``[N]`` out. A method names the stages it needs
and their options (:meth:`Method.stages`); the pipeline (:mod:`drivable.pipeline`) runs
those, in the order of :data:`STAGES`, and nothing else. The stages and methods are pure
functions on arrays; none opens a file. The protocols live in :mod:`.base`.
"""

from __future__ import annotations

from ..names import DEFAULT_METHOD, METHOD_NAMES
from .base import Features, Method, Scan, Stage, edge_counts, point_labels_from_cells
from .depth_edges import DepthImageEdges, DepthStage
from .fused import Fused
from .pca import HierarchicalPCA, PCAStage
from .variance import HeightVariance, VarianceStage

# the feature stages in the order they run (thesis 3.4.1-3.4.3: variance, PCA, depth image)
STAGES: dict[str, Stage] = {s.name: s for s in (VarianceStage(), PCAStage(), DepthStage())}

# the thesis' methods in its order (3.4.1-3.4.3), then the fused default
METHODS: dict[str, Method] = {
    m.name: m for m in (HeightVariance(), HierarchicalPCA(), DepthImageEdges(), Fused())
}
if tuple(METHODS) != METHOD_NAMES:  # the command line offers drivable.names' list
    raise ImportError(f"drivable.names.METHOD_NAMES {METHOD_NAMES} != {tuple(METHODS)}")

__all__ = [
    "DEFAULT_METHOD",
    "Features",
    "METHODS",
    "Method",
    "STAGES",
    "Scan",
    "Stage",
    "edge_counts",
    "point_labels_from_cells",
]

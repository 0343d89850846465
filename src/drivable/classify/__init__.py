"""Terrain classifiers (thesis 3.4) and the fused default. Pure functions on arrays; the
pipeline (:mod:`drivable.pipeline`) wires them to sweeps, clouds and files."""

METHODS = ("fused", "variance", "pca", "depth")

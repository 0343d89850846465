"""Graded costs a planner can use (issue #45): per cell, the largest height step to a
drivable neighbour (``step``, m) and a cost from the robot's limits (``cost``): 0 free, 1-99
graded, 100 lethal, -1 unknown.

The labels are the cost's thresholds: an obstacle cell costs 100 and nothing else does; a
drivable cell costs 0-99, graded by how near its slope and its step come to the robot's
``max_slope_deg`` and ``max_step`` (the larger share of the two); unknown and out-of-range
cells cost -1. Nothing here changes a label.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .labels import Label

COST_UNKNOWN = -1
COST_FREE = 0
COST_LETHAL = 100

# the eight neighbours of a cell, (row, column) offsets
_NEIGHBOURS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]


def step_layer(ground_height: np.ndarray, drivable: np.ndarray) -> np.ndarray:
    """``[H, W]`` m: the largest height difference between a cell's ground and a drivable
    8-neighbour's (NaN where the cell has no ground or no such neighbour).

    >>> g = np.array([[0.0, 0.02, np.nan], [0.0, 0.05, 0.05]])
    >>> step_layer(g, np.isfinite(g)).round(3).tolist()[0]
    [0.05, 0.03, nan]
    """
    g = np.asarray(ground_height, np.float64)
    h, w = g.shape
    pad = np.full((h + 2, w + 2), np.nan)
    pad[1:-1, 1:-1] = np.where(drivable, g, np.nan)  # only ground the robot stands on counts
    best = np.full((h, w), -np.inf)
    for dr, dc in _NEIGHBOURS:
        other = pad[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
        with np.errstate(invalid="ignore"):
            jump = np.abs(g - other)
        best = np.where(np.isfinite(jump), np.maximum(best, jump), best)
    return np.where(np.isfinite(best) & np.isfinite(g), best, np.nan)


def cost_layer(labels, slope_deg, step, robot, settings) -> np.ndarray:
    """``[H, W]`` cost (float32 of whole numbers): -1 unknown or out of range, 100 an
    obstacle, and for a drivable cell the share ``s`` of the robot's limits it uses,
    ``max(slope / max_slope_deg, step / max_step)`` (a missing factor counts 0): 0 where
    ``s <= settings.free_share``, else ``1 + 98 x ((s - free) / (1 - free)) ** exponent``,
    at most 99.

    >>> from drivable.config import CostConfig, RobotConfig
    >>> labels = np.array([[1, 1, 2, 0]], np.uint8)
    >>> cost_layer(labels, np.array([[0.5, 10.0, 40.0, np.nan]]), np.array([[0.0, 0.0, 0.0,
    ...     np.nan]]), RobotConfig(), CostConfig()).tolist()
    [[0.0, 45.0, 100.0, -1.0]]
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        shares = np.fmax(
            np.nan_to_num(np.asarray(slope_deg, np.float64) / robot.max_slope_deg, nan=0.0),
            np.nan_to_num(np.asarray(step, np.float64) / robot.max_step, nan=0.0),
        )
    free = float(settings.free_share)
    graded = np.clip((shares - free) / (1.0 - free), 0.0, 1.0) ** float(settings.exponent)
    cost = np.where(shares <= free, COST_FREE, np.minimum(1.0 + np.rint(98.0 * graded), 99.0))
    labels = np.asarray(labels)
    cost = np.where(labels == Label.DRIVABLE, cost, COST_UNKNOWN)
    return np.where(labels == Label.OBSTACLE, COST_LETHAL, cost).astype(np.float32)


def cost_layers(labels, layers: dict, config) -> dict:
    """``step`` and ``cost`` from a grid's ``ground_height`` and ``slope_deg`` layers (the
    PCA's), in one compiled pass (:func:`step_layer` and :func:`cost_layer` are its
    definition); none where the method made no ground."""
    if "ground_height" not in layers or "slope_deg" not in layers:
        return {}
    from ._cost_kernel import cost_kernel

    robot, settings = config.robot, config.cost
    step, cost = cost_kernel(
        np.ascontiguousarray(labels, np.uint8),
        np.ascontiguousarray(layers["ground_height"]),  # as the PCA made them: no copy
        np.ascontiguousarray(layers["slope_deg"]),
        np.uint8(Label.DRIVABLE),
        np.uint8(Label.OBSTACLE),
        float(robot.max_slope_deg),
        float(robot.max_step),
        float(settings.free_share),
        float(settings.exponent),
    )
    return {"step": step, "cost": cost}


class LayersWithCost(Mapping):
    """A grid's layers with ``step`` and ``cost`` made on first use: a caller who keeps only
    the labels (a LiDAR loop) pays nothing for them; the outputs and a planner ask for them."""

    def __init__(self, layers: dict, labels, config):
        self._layers, self._labels, self._config = layers, labels, config
        self._made: dict | None = None
        self._names = ("step", "cost") if {"ground_height", "slope_deg"} <= set(layers) else ()

    def _cost(self) -> dict:
        if self._made is None:
            self._made = cost_layers(self._labels, self._layers, self._config)
        return self._made

    def __getitem__(self, name):
        if name in self._names:
            return self._cost()[name]
        return self._layers[name]

    def __iter__(self):
        yield from self._layers
        yield from self._names

    def __len__(self) -> int:
        return len(self._layers) + len(self._names)

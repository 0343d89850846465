"""The sensor's height above the ground it stands on, found from the data when nobody gave
it: the dominant ground plane around the sensor, from the PCA's own planes.

The grid stage's PCA (thesis 3.4.2) has already fitted a plane to every flat region; the
drivable cells around the sensor vote, by *area* (cells, not points: a LiDAR puts many
points on a car roof next to it, few on the road far away), for the one plane most of them
lie on. A car roof, a table or a wall's foot on a ramp covers less area than the ground
around a robot. The confidence is the winning plane's share of those cells; a sensor that
sees no ground (a wall ahead) gives a low one, and the estimate is not used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._sensor_height_kernel import cell_triples, flat_cells_kernel, ground_plane_kernel
from .labels import Code

MIN_CONFIDENCE = 0.2  # the winning height's share of the flat area, to be trusted
MIN_CELLS = 8
VOTERS = 800  # ours: enough cells' votes to tell two planes apart, at most
# ours: RANSAC stops once the chance that it drew no triple of ground cells is under this
# (with a 90 % ground share, after 11 triples; with 50 %, 104; with 30 %, 505: ``trials`` caps it)
MISSED_GROUND = 1e-6
REFITS = 2  # ours: least squares again over the fit's own inliers, while they grow


@dataclass(frozen=True)
class HeightEstimate:
    """``height`` (m above the ground, None where not confident), the ``confidence`` (0-1),
    the flat cells it rests on, and where it came from (``given``, ``mount``, ``estimated``,
    ``none``)."""

    height: float | None
    confidence: float
    cells: int
    source: str

    def as_dict(self) -> dict:
        return {
            "value": self.height,
            "confidence": self.confidence,
            "cells": self.cells,
            "source": self.source,
        }


def estimate_sensor_height(
    grid,
    pca,
    sensor,
    *,
    radius: float,
    max_slope_deg: float = 25.0,
    tolerance: float = 0.1,
    trials: int = 300,
    seed: int = 0,
) -> HeightEstimate:
    """The sensor's height above the dominant ground plane around it.

    The drivable PCA cells within ``radius`` of the sensor, no steeper than
    ``max_slope_deg`` (eq. 3.18's delta), each give a point: its centre at its plane's
    height. Of the planes through three of them (drawn from ``seed``, as many as the ground
    share found so far needs, at most ``trials``: :data:`MISSED_GROUND`), the one that the
    most of :data:`VOTERS` cells, spread evenly over the circle, lie within ``tolerance`` of
    wins (RANSAC), then a least-squares fit to all the cells near it, refitted to its own
    while they grow (:data:`REFITS`). The sensor's height is its height above that plane,
    straight below it: so a sensor pitched or rolled by a few degrees still finds the
    ground it stands on.

    Parameters
    ----------
    grid : the :class:`~drivable.grid.GridState`.
    pca : the :class:`~drivable.classifiers.pca.PCAFeatures` (planes and their ground heights).
    sensor : (x, y, z) of the sensor, data frame.
    radius : metres around the sensor to look at.
    """
    res = pca.result
    spec = grid.spec
    xyz = flat_cells_kernel(  # only the square around the search circle is read
        res.labels,
        np.ascontiguousarray(pca.ground, np.float64),
        np.ascontiguousarray(res.slope_deg, np.float64),
        float(spec.origin[0]),
        float(spec.origin[1]),
        float(spec.resolution),
        float(sensor[0]),
        float(sensor[1]),
        float(radius),
        float(max_slope_deg),
        Code.DRIVABLE,
    )
    n = len(xyz)
    if n < MIN_CELLS:
        return HeightEstimate(None, 0.0, n, "none")
    picks = cell_triples(n, int(trials), int(seed))
    # the votes of at most VOTERS cells, every (n / VOTERS)-th in the grid's order: spread
    # over the circle as the area it votes for is
    voters = np.arange(n) if n <= VOTERS else np.arange(VOTERS) * n // VOTERS
    max_tan = float(np.tan(np.radians(max_slope_deg)))
    status, _, _, c, inliers, _ = ground_plane_kernel(
        xyz, picks, voters, max_tan, float(tolerance), MISSED_GROUND, REFITS
    )
    if status:
        return HeightEstimate(None, 0.0, n, "none")
    confidence = float(inliers / n)
    height = float(sensor[2] - c)  # the plane straight below the sensor
    if confidence < MIN_CONFIDENCE or height <= 0:
        return HeightEstimate(None, confidence, n, "none")
    return HeightEstimate(height, confidence, n, "estimated")

"""Range images of 3-D LiDAR scans: the rings form the rows (thesis 3.4.3 applied to LiDAR)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class RangeImage:
    """``ranges [R, C]`` (NaN where empty), ``points [R, C, 3]``, ``point_index [R, C]`` (the
    cloud point kept for each pixel, -1 where empty) and each point's ``pixel [N]`` (flat)."""

    ranges: np.ndarray
    points: np.ndarray
    point_index: np.ndarray
    pixel: np.ndarray


def estimate_rings(points: np.ndarray, n_rings: int = 64) -> np.ndarray:
    """Ring of each point. Spinning LiDARs store points ring by ring, each a full turn: where
    the azimuth wraps, a new ring starts. If the file is not ordered so, elevation angles are
    cut into ``n_rings`` equal bins."""
    az = np.arctan2(points[:, 1], points[:, 0])
    wraps = np.flatnonzero(np.abs(np.diff(az)) > np.pi)
    n = wraps.size + 1
    if 8 <= n <= 256 and points.shape[0] / n > 100:
        ring = np.zeros(points.shape[0], np.int64)
        ring[wraps + 1] = 1
        return np.cumsum(ring)
    elev = np.arctan2(points[:, 2], np.hypot(points[:, 0], points[:, 1]))
    lo, hi = np.percentile(elev, [0.5, 99.5])
    return np.clip(((elev - lo) / max(hi - lo, 1e-9) * n_rings).astype(np.int64), 0, n_rings - 1)


def build_range_image(points: np.ndarray, ring: np.ndarray, n_cols: int = 2048) -> RangeImage:
    """Pixels (ring ordered by elevation, azimuth bin); the nearest point wins a pixel."""
    ring = np.asarray(ring, np.int64)
    rings, ring_row = np.unique(ring, return_inverse=True)
    elev = np.arctan2(points[:, 2], np.hypot(points[:, 0], points[:, 1]))
    mean_elev = np.bincount(ring_row, weights=elev) / np.bincount(ring_row)
    rank = np.empty(rings.size, np.int64)
    rank[np.argsort(-mean_elev)] = np.arange(rings.size)  # top ring first
    row = rank[ring_row]
    az = np.arctan2(points[:, 1], points[:, 0])
    col = ((np.pi - az) / (2 * np.pi) * n_cols).astype(np.int64) % n_cols  # +x in the middle
    pixel = row * n_cols + col
    r = np.linalg.norm(points, axis=1)
    order = np.lexsort((r, pixel))
    first = np.ones(order.size, bool)
    first[1:] = pixel[order][1:] != pixel[order][:-1]
    keep = order[first]
    n_rows = rings.size
    point_index = np.full(n_rows * n_cols, -1, np.int64)
    point_index[pixel[keep]] = keep
    ranges = np.full(n_rows * n_cols, np.nan)
    ranges[pixel[keep]] = r[keep]
    img_pts = np.full((n_rows * n_cols, 3), np.nan)
    img_pts[pixel[keep]] = points[keep]
    return RangeImage(ranges.reshape(n_rows, n_cols), img_pts.reshape(n_rows, n_cols, 3),
                      point_index.reshape(n_rows, n_cols), pixel)

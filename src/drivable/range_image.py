"""Range images: the one input of the depth-image stage (thesis 3.4.3), for sweeps and for
3-D LiDAR scans alike.

A sweep's depth image is its ``[S, B]`` ranges, rows = scans in acquisition order. A LiDAR
scan's rows are its rings, top ring first, and its columns azimuth bins. Either way the
stage gets the same :class:`RangeImage`: ranges and validity per pixel, each pixel's 3-D
point and beam direction, each row's beam origin, and the cloud point behind each pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._range_image_kernel import scatter_points_kernel
from .geometry import beam_directions


@dataclass(frozen=True, eq=False)
class RangeImage:
    """A range image of ``R`` rows and ``C`` columns.

    Attributes
    ----------
    ranges : ``[R, C]`` metres (meaningful where ``valid``).
    valid : ``[R, C]`` pixels that hold a real echo.
    points : ``[R, C, 3]`` the pixel's 3-D point relative to the sensor (NaN where none).
    dirs : ``[R, C, 3]`` unit beam directions.
    origins : ``[R, 3]`` each row's beam origin relative to the sensor (``[R, C, 3]`` where
        every beam has its own: a sweep with one joint angle per beam).
    point_index : ``[R, C]`` index of the cloud point behind the pixel, -1 where none.
    spinning : a 360-degree scanner: every azimuth looks forward.
    range_max : the scanner's range, metres (where missing echoes are expected).
    """

    ranges: np.ndarray
    valid: np.ndarray
    points: np.ndarray
    dirs: np.ndarray
    origins: np.ndarray
    point_index: np.ndarray
    spinning: bool
    range_max: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.ranges.shape

    def per_point(self, marks: np.ndarray, n_points: int) -> np.ndarray:
        """Pixel marks ``[R, C]`` -> one bool per cloud point."""
        out = np.zeros(n_points, bool)
        idx = self.point_index[marks]
        out[idx[idx >= 0]] = True
        return out


def sweep_range_image(
    sweep, ranges: np.ndarray, cloud, rot: np.ndarray, trans: np.ndarray, sensor=None
) -> RangeImage:
    """The depth image of a sweep: ``ranges [S, B]`` (prefiltered), the assembled ``cloud``
    and the chain transforms as assembly used them (per scan ``[S, 3, 3]``, ``[S, 3]``, or
    per beam ``[S, B, 3, 3]``, ``[S, B, 3]``)."""
    s, b = sweep.shape
    sensor = np.zeros(3) if sensor is None else np.asarray(sensor, np.float64)
    valid = sweep.valid_mask(ranges)
    points, point_index = scatter_points_kernel(
        np.ascontiguousarray(cloud.index, np.int64),
        np.ascontiguousarray(cloud.points, np.float64),
        s * b,
        float(sensor[0]),
        float(sensor[1]),
        float(sensor[2]),
    )
    point_index = point_index.reshape(s, b)
    # ranges as measured (depth.raw_ranges) may hold an echo the prefilter dropped: no point
    valid &= point_index >= 0
    return RangeImage(
        ranges,
        valid,
        points.reshape(s, b, 3),
        beam_directions(rot, sweep.beam_angles),
        trans - sensor,
        point_index,
        spinning=False,
        range_max=float(sweep.range_max),
    )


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


def lidar_range_image(cloud, sensor, *, n_cols: int = 2048, n_rings: int = 64) -> RangeImage:
    """The range image of a LiDAR cloud: rings (the ``ring`` field, else estimated, see
    :func:`estimate_rings`) ordered by elevation form the rows, ``n_cols`` azimuth bins the
    columns (+x in the middle); the nearest point wins a pixel."""
    points = cloud.points - np.asarray(sensor, np.float64)
    ring = cloud.ring if cloud.ring is not None else estimate_rings(points, n_rings)
    ring = np.asarray(ring, np.int64)
    rings, ring_row = np.unique(ring, return_inverse=True)
    elev = np.arctan2(points[:, 2], np.hypot(points[:, 0], points[:, 1]))
    mean_elev = np.bincount(ring_row, weights=elev) / np.bincount(ring_row)
    rank = np.empty(rings.size, np.int64)
    rank[np.argsort(-mean_elev)] = np.arange(rings.size)  # top ring first
    row = rank[ring_row]
    az = np.arctan2(points[:, 1], points[:, 0])
    col = ((np.pi - az) / (2 * np.pi) * n_cols).astype(np.int64) % n_cols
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
    ranges = ranges.reshape(n_rows, n_cols)
    img_pts = img_pts.reshape(n_rows, n_cols, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        dirs = img_pts / ranges[..., None]
    return RangeImage(
        ranges,
        np.isfinite(ranges),
        img_pts,
        dirs,
        np.zeros((n_rows, 3)),
        point_index.reshape(n_rows, n_cols),
        spinning=True,
        range_max=np.inf,
    )

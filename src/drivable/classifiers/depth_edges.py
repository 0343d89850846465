"""Edges in the depth image (thesis 3.4.3), for cliffs and negative obstacles.

The chain of Fig. 4.8: 3x1 horizontal median, horizontal Sobel ``G_x``, suppression where
the mask touches an invalid reading, symmetric difference ``[+1 0 -1]`` with the same
suppression, threshold, thinning to one pixel per horizontal run, removal of isolated
pixels; for each edge pair the higher 3-D point is the obstacle. Only beams that look
forward and down count.

Beyond the thesis, :func:`drops_across_rows` finds a drop that runs parallel to the scan
lines (a cliff met head-on), which no row ever crosses: along each column, a ray that would
have met the ground of the previous row's point but returned nothing, or met it far lower.

This module owns the depth-image stage, on the one input of
:class:`~drivable.range_image.RangeImage` (sweeps and LiDAR scans alike), and ``--method
depth``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .._median_kernel import median_3x1_kernel
from ..labels import Label
from ._depth_kernels import drops_kernel
from .base import Features, Scan, edge_counts, point_labels_from_cells

SOBEL_X = np.array([[1.0, 0.0, -1.0], [2.0, 0.0, -2.0], [1.0, 0.0, -1.0]])
SYMMETRIC_DIFFERENCE = np.array([1.0, 0.0, -1.0])


def median_3x1(ranges: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Horizontal 3x1 median where the three readings are valid; others unchanged (edges as
    ``mode="nearest"``)."""
    return median_3x1_kernel(np.ascontiguousarray(ranges), np.ascontiguousarray(valid))


def sobel_x(image: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal Sobel response, set to 0 where the 3x3 mask holds an invalid reading.
    Returns the response and the mask of suppressed pixels.

    Examples
    --------
    >>> img = np.array([[1., 1, 1, 2, 2, 2]] * 3)
    >>> g, _ = sobel_x(img, np.ones_like(img, bool))
    >>> g[1].tolist()
    [0.0, 0.0, -4.0, -4.0, 0.0, 0.0]
    """
    g = ndimage.correlate(np.where(valid, image, 0.0), SOBEL_X, mode="nearest")
    suppressed = ndimage.minimum_filter(valid.astype(np.uint8), size=3, mode="nearest") == 0
    g[suppressed] = 0.0
    return g, suppressed


def symmetric_difference(g: np.ndarray, suppressed: np.ndarray) -> np.ndarray:
    """``[+1 0 -1]`` along rows; 0 where the 1x3 mask holds a suppressed Sobel pixel."""
    d = ndimage.correlate1d(g, SYMMETRIC_DIFFERENCE, axis=1, mode="nearest")
    touch = ndimage.maximum_filter(suppressed.astype(np.uint8), size=(1, 3), mode="nearest") > 0
    d[touch] = 0.0
    return d


def thin_runs(binary: np.ndarray, strength: np.ndarray) -> np.ndarray:
    """Keep, of each horizontal run of True pixels, the one of largest ``strength``."""
    s, b = binary.shape
    flat = binary.reshape(-1)
    prev = np.zeros_like(binary)
    prev[:, 1:] = binary[:, :-1]
    starts = (binary & ~prev).reshape(-1)
    run = np.cumsum(starts) - 1
    idx = np.flatnonzero(flat)
    if idx.size == 0:
        return np.zeros_like(binary)
    order = np.lexsort((-strength.reshape(-1)[idx], run[idx]))
    first = np.ones(order.size, bool)
    first[1:] = run[idx][order][1:] != run[idx][order][:-1]
    out = np.zeros(s * b, bool)
    out[idx[order][first]] = True
    return out.reshape(s, b)


def remove_isolated(binary: np.ndarray) -> np.ndarray:
    """Drop edge pixels with no other edge pixel in their 8-neighbourhood."""
    n = ndimage.convolve(binary.astype(np.int32), np.ones((3, 3), np.int32), mode="constant")
    return binary & (n > 1)


@dataclass(frozen=True, eq=False)
class DepthEdges:
    """The processing chain (Fig. 4.8) and its result: ``sobel``, ``second`` (the second
    difference), ``edges`` (thinned, isolated removed), ``obstacle`` (readings marked) and
    ``look`` (the beams that count), all ``[S, B]``."""

    filtered: np.ndarray
    sobel: np.ndarray
    second: np.ndarray
    edges: np.ndarray
    obstacle: np.ndarray
    look: np.ndarray


def depth_image_edges(
    ranges: np.ndarray,
    valid: np.ndarray,
    points: np.ndarray,
    look_mask: np.ndarray,
    *,
    threshold: float,
    relative_threshold: float = 0.0,
    median: bool = True,
    min_rise: float = 0.0,
) -> DepthEdges:
    """Thesis 3.4.3 on an ``[S, B]`` depth image. ``points [S, B, 3]`` are the readings' 3-D
    points (NaN where invalid); ``look_mask [S, B]`` marks the beams that count. An edge
    needs ``|second difference| > max(threshold, relative_threshold * range)``."""
    img = median_3x1(ranges, valid) if median else ranges
    g, suppressed = sobel_x(img, valid)
    d2 = symmetric_difference(g, suppressed)
    binary = (np.abs(d2) > np.maximum(threshold, relative_threshold * img)) & look_mask
    edges = remove_isolated(thin_runs(binary, np.abs(d2)))
    obstacle = mark_higher_points(img, points, edges, min_rise)
    return DepthEdges(img, g, d2, edges, obstacle & valid, look_mask)


def mark_higher_points(
    image: np.ndarray, points: np.ndarray, edges: np.ndarray, min_rise: float = 0.0
) -> np.ndarray:
    """For each edge pixel, of the readings it joins (the columns within the operators' reach,
    two on either side), the highest 3-D point is marked: the last floor point before a drop
    (not a point on the hole's wall below it), the wall rather than the floor. An edge whose
    readings all lie within ``min_rise`` of one height (m) marks nothing: a range that grows
    fast along a scan line that runs down the floor (a rolled laser's) is no drop and no
    wall; one that joins a reading with no echo always marks."""
    s_idx, b_idx = np.nonzero(edges)
    out = np.zeros(edges.shape, bool)
    if s_idx.size == 0:
        return out
    n_beams = image.shape[1]
    cols = np.clip(b_idx[:, None] + np.arange(-2, 3)[None, :], 0, n_beams - 1)
    z = points[s_idx[:, None], cols, 2]
    z = np.where(np.isfinite(z), z, -np.inf)
    # of equally high points, the one nearest the edge pixel
    best = np.argmax(z - 1e-9 * np.abs(np.arange(-2, 3))[None, :], axis=1)
    found = np.isfinite(z[np.arange(s_idx.size), best])
    if min_rise > 0:
        with np.errstate(invalid="ignore"):
            rise = z.max(axis=1) - z.min(axis=1)  # inf where a reading has no echo
        found &= rise > min_rise
    out[s_idx[found], cols[np.arange(s_idx.size), best][found]] = True
    return out


def drops_across_rows(
    points: np.ndarray,
    valid: np.ndarray,
    dirs: np.ndarray,
    origins: np.ndarray,
    look_mask: np.ndarray,
    *,
    max_step: float,
    range_max: float,
    max_range: float,
    max_gap: float = 0.5,
    echo_share: float = 0.9,
) -> tuple[np.ndarray, np.ndarray]:
    """Readings at the near side of a drop that runs along the scan lines.

    In each column the rays are ordered by how steeply they look down (so a dead-band pause
    of the servo, which repeats a row, only adds a pair with no evidence). For each ray and
    the next shallower one: if the shallower ray would have met the horizontal plane of the
    steeper ray's point within ``echo_share`` of the scanner's range but returned nothing, or
    returned a point lower by more than ``max_step`` and farther away, the steeper ray's point
    is the edge.
    Returns that mask ``[S, B]`` and the segments ``[K, 2, 2]`` (xy) from each such point to
    where the shallower ray crossed its height: the ground ends somewhere on them.
    """
    s, b = valid.shape
    if origins.ndim == 2:  # per-scan origins: every beam of a scan shares its scan's
        origins = np.broadcast_to(origins[:, None, :], (s, b, 3))
    f64 = lambda v: np.asarray(v, np.float64)  # noqa: E731
    return drops_kernel(
        f64(points),
        np.asarray(valid, np.bool_),
        f64(dirs),
        f64(origins),
        np.asarray(look_mask, np.bool_),
        float(max_step),
        float(range_max),
        float(max_range),
        float(max_gap),
        float(echo_share),
    )


@dataclass(frozen=True, eq=False)
class DepthFeatures:
    """The depth stage's output: per cloud point, marked obstacle (``obstacle [N]``); the
    chain of Fig. 4.8 on the image; the drop segments ``[K, 2, 2]`` (xy, data frame) where
    drops were searched, else None; and per cloud point, marked by the chain's edges alone
    (``edge_marks [N]``, the rest of ``obstacle`` are the drops' near ends)."""

    obstacle: np.ndarray
    chain: DepthEdges
    drops: np.ndarray | None
    edge_marks: np.ndarray | None = None


def look_mask(image, forward_only: bool) -> np.ndarray:
    """The beams that count: looking down, and (not for a spinning LiDAR) forward."""
    if not forward_only:
        return np.ones(image.shape, bool)
    with np.errstate(invalid="ignore"):
        down = image.dirs[..., 2] < 0
        return down if image.spinning else down & (image.dirs[..., 0] > 0)


def depth_features(
    image, n_points: int, config, *, drops: bool, sensor, skip=None
) -> DepthFeatures:
    """The depth-image stage on a :class:`~drivable.range_image.RangeImage`: thesis 3.4.3,
    plus (``drops``) the drops found across rows. ``config`` is the whole
    :class:`~drivable.config.Config`; ``sensor`` places the image in the data frame;
    ``skip [R, C]`` (where given): pixels that mark nothing (an overhang)."""
    d = config.depth
    look = look_mask(image, d.forward_only)
    if skip is not None:
        look = look & ~skip
    chain = depth_image_edges(
        np.where(image.valid, image.ranges, 0.0),
        image.valid,
        image.points,
        look,
        threshold=d.threshold,
        relative_threshold=d.relative_threshold,
        median=d.median_3x1,
        min_rise=d.edge_min_rise,
    )
    marks = chain.obstacle.copy()
    segments = None
    if drops:
        dropped, segments = drops_across_rows(
            image.points,
            image.valid,
            image.dirs,
            image.origins,
            look,
            max_step=config.robot.max_step,
            range_max=min(image.range_max, 1e3),
            max_range=config.grid.max_range,
            max_gap=d.drop_max_gap,
            echo_share=d.drop_echo_share,
        )
        marks |= dropped
        segments = segments + np.asarray(sensor, np.float64)[:2]
    edge_marks = image.per_point(chain.obstacle, n_points) if drops else None
    return DepthFeatures(image.per_point(marks, n_points), chain, segments, edge_marks)


class DepthStage:
    """The depth-image stage (thesis 3.4.3, Fig. 4.8): the range image of the sweep (or of
    the spinning LiDAR's cloud), its edges, and (``drops``) the drops across its rows."""

    name = "depth"
    timed_as = "depth_edges"

    def run(self, features: Features, scan: Scan, *, drops: bool = False) -> Features:
        from ..range_image import lidar_range_image, sweep_range_image

        config, cloud, sensor = scan.config, scan.cloud, features.sensor
        if scan.sweep is not None:
            ranges = scan.sweep.ranges if config.depth.raw_ranges else scan.ranges
            image = sweep_range_image(scan.sweep, ranges, cloud, *scan.transforms, sensor=sensor)
        else:
            image = lidar_range_image(
                cloud,
                sensor,
                n_cols=config.depth.range_image_columns,
                n_rings=config.depth.ring_bins,
            )
        skip = None
        if features.overhang is not None:  # an overhang the robot drives under marks nothing
            idx = image.point_index
            skip = (idx >= 0) & features.overhang[np.maximum(idx, 0)]
        depth = depth_features(image, len(cloud), config, drops=drops, sensor=sensor, skip=skip)
        return features.with_(depth=depth)


class DepthImageEdges:
    """``--method depth``: the thesis' edges in the depth image alone (3.4.3): cells with
    points are drivable unless an edge marks a point in them."""

    name = "depth"
    description = "edges in the depth image (thesis 3.4.3)"

    def stages(self, config) -> dict[str, dict]:
        return {"depth": {"drops": False}}

    def decide(self, features, config):
        st = features.grid.stats
        cells = np.where(st.count >= config.grid.min_points, Label.DRIVABLE, Label.UNKNOWN).astype(
            np.uint8
        )
        cells[edge_counts(features) > 0] = Label.OBSTACLE
        cells[features.grid.out_of_range] = Label.OUT_OF_RANGE
        labels = point_labels_from_cells(cells, features)
        labels[(st.cell >= 0) & features.depth.obstacle] = Label.OBSTACLE
        return cells, labels

"""The pipeline of DESIGN.md: prefilter -> assembly -> grid statistics -> classifiers ->
fusion -> labels per cell and per reading. It reads like the figure; each step is a pure
function of :mod:`drivable.classify` or :mod:`drivable.grid`."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .classify import METHODS
from .classify.depth_edges import DepthEdges, depth_image_edges, drops_across_rows
from .classify.fused import (closest_ground_at_points, fuse_cells, nearest_ground_at_points,
                             plane_coefficients, plane_height, refine_points)
from .classify.pca import hierarchical_pca
from .classify.variance import (classify_variance, moment_height_variance,
                                trimmed_height_variance)
from ._kernels import planes_at_points, range_masks
from .config import Config, make_config
from .errors import InputError
from .geometry import chain_transforms
from .grid import CellStats, GridSpec, cell_stats, grid_around
from .labels import Label
from .range_image import build_range_image, estimate_rings
from .sweep import Cloud, Sweep, assemble


@dataclass(frozen=True, eq=False)
class Grid:
    """Cell ``labels [H, W]`` (uint8), the grid geometry, and named feature layers
    (``count``, ``height_variance``, ``height_range``, ``unevenness``, ``slope_deg``,
    ``ground_height``; NaN where unknown)."""

    labels: np.ndarray
    spec: GridSpec
    layers: dict

    @property
    def origin(self):
        return self.spec.origin

    @property
    def resolution(self):
        return self.spec.resolution


@dataclass(frozen=True, eq=False)
class Result:
    """What :func:`classify` returns: ``point_labels [n_readings]`` (uint8, one per input
    reading in input order), the ``grid``, the ``cloud`` that was classified, the depth-image
    chain where there was one, the configuration used and seconds per stage."""

    point_labels: np.ndarray
    grid: Grid
    cloud: Cloud
    method: str
    config: Config
    seconds: dict
    sensor: np.ndarray
    depth: DepthEdges | None = None
    depth_image_shape: tuple | None = None

    def counts(self) -> dict:
        c = np.bincount(self.point_labels, minlength=4)
        return {Label(i).name.lower(): int(c[i]) for i in range(4)}


class _Timer:
    def __init__(self):
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str):
        t0 = time.perf_counter()
        yield
        self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - t0


def classify(data, method: str = "fused", profile: str | None = None,
             config: Config | None = None, *, sensor=None) -> Result:
    """Classify a sweep or a point cloud.

    ``data``: a :class:`~drivable.sweep.Sweep`, a :class:`~drivable.sweep.Cloud`, or an
    ``(N, 3)`` / ``(N, 4)`` array of x, y, z (metres) and optional intensity. ``method``:
    ``fused`` (default), ``variance``, ``pca`` or ``depth``. ``profile`` defaults to
    ``tilting-laser`` for a sweep and ``lidar`` for a cloud; ``config`` overrides it whole.
    ``sensor``: the sensor's (x, y, z) in the data's frame (default the origin).
    Returns a :class:`Result` with one label per reading (0 unknown, 1 drivable, 2 obstacle,
    3 out of range).
    """
    if method not in METHODS:
        raise InputError(method, f"unknown method (known: {', '.join(METHODS)})")
    timer = _Timer()
    is_sweep = isinstance(data, Sweep)
    if config is None:
        config = make_config(profile or ("tilting-laser" if is_sweep else "lidar"))
    sensor = np.zeros(3) if sensor is None else np.asarray(sensor, dtype=np.float64)

    # the pipeline of DESIGN.md, one verb a stage
    if is_sweep:
        with timer("prefilter"):
            ranges = _prefilter(data, config)
        with timer("assembly"):
            cloud = assemble(data, ranges)
    else:
        cloud, ranges = _as_cloud(data), None
    if len(cloud) == 0:
        raise InputError(getattr(data, "source", "input"), "no valid readings to classify")
    with timer("grid"):
        g = _grid_statistics(cloud.points, sensor, config.grid)
    need = {"variance": ("variance",), "pca": ("pca",), "depth": ("depth",),
            "fused": ("variance", "pca") + (("depth",) if config.fused.depth_edges else ())}[method]
    var = pca = None
    if "variance" in need:
        with timer("variance"):
            var = _height_variance(cloud.points, g, config, trimmed=method == "variance")
    if "pca" in need:
        with timer("pca"):
            pca = _hierarchical_pca(g, config)
    depth_obstacle, depth_chain, drops = np.zeros(len(cloud), bool), None, None
    if "depth" in need:
        with timer("depth_edges"):
            depth_obstacle, depth_chain, drops = _depth_obstacles(
                data if is_sweep else None, ranges, cloud, config, sensor, method)
    with timer("fusion"):
        cell_labels, labels_pts = _decide(method, cloud.points, g, var, pca, depth_obstacle,
                                          drops, config, sensor,
                                          data.mount.sensor_height if is_sweep else None)

    layers = {"count": g.stats.count, **(var.layers if var else {}), **(pca.layers if pca else {})}
    grid = Grid(cell_labels, g.spec, layers)
    return Result(cloud.per_reading(labels_pts, fill=Label.UNKNOWN), grid, cloud, method,
                  config, timer.seconds, sensor, depth=depth_chain,
                  depth_image_shape=data.shape if is_sweep else None)


def _prefilter(sweep: Sweep, config: Config) -> np.ndarray:
    """Thesis 3.4.1 step 1: a 3x3 median on the depth image, where error codes take part as
    the small values they are; an invalid reading stays invalid (it never becomes a point)."""
    if not config.prefilter.median_3x3:
        return sweep.ranges
    valid = sweep.valid_mask()
    raw = np.where(valid, sweep.ranges, 0.0).astype(np.float32)
    return np.where(valid, ndimage.median_filter(raw, size=3, mode="nearest"),
                    np.nan).astype(np.float32)


@dataclass(frozen=True, eq=False)
class _GridState:
    spec: GridSpec
    stats: CellStats
    in_range: np.ndarray      # [N] points within max_range of the sensor
    centres: tuple            # (x [H, W], y [H, W]) cell centres
    out_of_range: np.ndarray  # [H, W] cells wholly beyond max_range


def _grid_statistics(points: np.ndarray, sensor: np.ndarray, g) -> _GridState:
    in_range, use, extent = range_masks(points, sensor, g.max_range, g.min_range)
    spec = grid_around(sensor[:2], g.max_range, g.cell_size, extent)
    stats = cell_stats(points, spec, use, z_origin=float(sensor[2]))
    cx, cy = spec.centers()
    # out of range only where the whole cell is: points in range always get a verdict
    half = spec.resolution / 2
    gap_x = np.maximum(np.abs(cx - sensor[0]) - half, 0.0)
    gap_y = np.maximum(np.abs(cy - sensor[1]) - half, 0.0)
    return _GridState(spec, stats, in_range, (cx, cy), np.hypot(gap_x, gap_y) > g.max_range)


@dataclass(frozen=True, eq=False)
class _Variance:
    labels: np.ndarray
    height_range: np.ndarray
    layers: dict


def _height_variance(points, g: _GridState, config: Config, trimmed: bool) -> _Variance:
    """Thesis 3.4.1: V_H (eq. 3.11) and D_H (eq. 3.13) per cell. The fused method only asks
    whether a cell holds a step, so it takes the untrimmed V_H straight from the moments."""
    st, spec = g.stats, g.spec
    if trimmed:
        v_h = trimmed_height_variance(points[:, 2], st.cell, spec.n_cells,
                                      trim_share=config.variance.trim_share).reshape(spec.shape)
    else:
        v_h = moment_height_variance(st.moments)
    d_h = st.z_max - st.z_min  # eq. 3.13
    labels = classify_variance(v_h, d_h, st.count,
                               variance_threshold=config.variance.variance_threshold,
                               height_diff_threshold=config.variance.height_diff_threshold,
                               min_points=config.grid.min_points,
                               erode=config.variance.erode_isolated)
    return _Variance(labels, d_h, {"height_variance": v_h, "height_range": d_h})


@dataclass(frozen=True, eq=False)
class _PCA:
    result: object
    ground: np.ndarray  # [H, W] plane height at the cell centre, data frame; NaN if none
    layers: dict


def _hierarchical_pca(g: _GridState, config: Config) -> _PCA:
    p, st = config.pca, g.stats
    with np.errstate(invalid="ignore"):
        rough = (st.z_max - st.z_min) > p.max_cell_height_range
    res = hierarchical_pca(st.sat, g.spec.shape, unevenness_threshold=p.unevenness_threshold,
                           max_slope_deg=p.max_slope_deg, macro_cells=p.macro_cells,
                           min_points=p.min_points, cell_min_points=config.grid.min_points,
                           rough_cells=rough)
    lo = st.local_origin
    cx, cy = g.centres
    ground = plane_height(res.normal, res.centroid, cx - lo[0], cy - lo[1]) + lo[2]
    ground[res.labels != Label.DRIVABLE] = np.nan
    return _PCA(res, ground, {"unevenness": res.unevenness, "slope_deg": res.slope_deg,
                              "ground_height": ground,
                              "pca_region": res.region.astype(np.float64)})


def _decide(method, points, g: _GridState, var, pca, depth_obstacle, drops, config, sensor,
            mount_height):
    """Cell labels and per-point labels of ``method``."""
    spec, st = g.spec, g.stats
    cell_of_point = st.cell  # -1: outside the grid or not used
    ok = cell_of_point >= 0
    edge_count = np.bincount(cell_of_point[depth_obstacle & ok],
                             minlength=spec.n_cells).reshape(spec.shape)
    if method == "variance":
        cell_labels = var.labels.copy()
    elif method == "pca":
        cell_labels = pca.result.labels.copy()
    elif method == "depth":
        cell_labels = np.where(st.count >= config.grid.min_points, Label.DRIVABLE,
                               Label.UNKNOWN).astype(np.uint8)
        cell_labels[edge_count > 0] = Label.OBSTACLE
    else:
        if drops is not None and len(drops):
            edge_count += segment_cells(drops, spec)
        cell_labels, high, own, closest = _fuse(points, g, var, pca, edge_count, config,
                                                sensor, mount_height)
    cell_labels[g.out_of_range] = Label.OUT_OF_RANGE

    labels_pts = np.zeros(points.shape[0], np.uint8)
    labels_pts[ok] = cell_labels.reshape(-1)[cell_of_point[ok]]
    if method == "fused":
        refined = refine_points(labels_pts, points[:, 2], own, closest,
                                point_obstacle_height=config.fused.point_obstacle_height,
                                ground_tolerance=config.fused.ground_tolerance)
        labels_pts = np.where(ok, refined, labels_pts)
        labels_pts[high] = Label.OBSTACLE
    if method in ("depth", "fused"):
        labels_pts[ok & depth_obstacle] = Label.OBSTACLE
    labels_pts[~g.in_range] = Label.OUT_OF_RANGE
    return cell_labels, labels_pts


def _fuse(points, g: _GridState, var, pca, edge_count, config, sensor, mount_height):
    """The fused method's cells, and per point: standing high above the reachable ground,
    its own cell's plane height, and the closest reachable plane nearby."""
    r, spec, st = config.robot, g.spec, g.stats
    cx, cy = g.centres
    res, ground = pca.result, pca.ground
    height = r.sensor_height if r.sensor_height is not None else mount_height
    seed = np.hypot(cx - sensor[0], cy - sensor[1]) <= r.seed_radius
    if height is not None:  # only ground at the robot's own level seeds the flood
        with np.errstate(invalid="ignore"):
            seed &= np.abs(ground - (sensor[2] - height)) <= r.max_step
    cell_labels = fuse_cells(
        pca_labels=res.labels, pca_slope=res.slope_deg, ground=ground,
        variance_obstacle=var.labels == Label.OBSTACLE, d_h=var.height_range, count=st.count,
        edge_cells=edge_count > 0, seed=seed, min_points=config.grid.min_points,
        max_step=r.max_step, max_slope_deg=r.max_slope_deg,
        reachability=config.fused.reachability, bridge_cells=config.fused.bridge_gap_cells,
        fill_gap_cells=config.fused.fill_gap_cells)
    # points more than a step above the reachable ground nearby (a post top too small for a
    # plane, a box) make their cell an obstacle
    lo = st.local_origin
    px, py, pz = points[:, 0] - lo[0], points[:, 1] - lo[1], points[:, 2] - lo[2]
    reach = cell_labels == Label.DRIVABLE
    nearest = nearest_ground_at_points(reach, res.normal, res.centroid, st.cell, px, py,
                                       config.fused.ground_reference_cells)
    with np.errstate(invalid="ignore"):
        high = (st.cell >= 0) & (pz - nearest > r.max_step)
    cell_labels.reshape(-1)[np.bincount(st.cell[high], minlength=spec.n_cells) > 0] = Label.OBSTACLE
    own = planes_at_points(*plane_coefficients(res.normal, res.centroid), st.cell, px, py)
    reach = (cell_labels == Label.DRIVABLE) & ~g.out_of_range
    closest = closest_ground_at_points(reach, res.normal, res.centroid, st.cell, px, py, pz,
                                       nearest)
    return cell_labels, high, own + lo[2], closest + lo[2]


def segment_cells(segments: np.ndarray, spec: GridSpec) -> np.ndarray:
    """Cells ``[H, W]`` (counts) that segments ``[K, 2, 2]`` pass through, sampled every
    half cell."""
    length = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1)
    n = np.maximum(np.ceil(length / (spec.resolution / 2)).astype(int), 1) + 1
    k = np.repeat(np.arange(len(segments)), n)
    t = np.concatenate([np.linspace(0.0, 1.0, m) for m in n]) if len(n) else np.zeros(0)
    xy = segments[k, 0] + (segments[k, 1] - segments[k, 0]) * t[:, None]
    row, col, inside = spec.cell_index(xy)
    flat = np.unique(row[inside] * spec.shape[1] + col[inside])
    out = np.zeros(spec.n_cells, np.int64)
    out[flat] = 1
    return out.reshape(spec.shape)


def _as_cloud(data) -> Cloud:
    if isinstance(data, Cloud):
        return data
    arr = np.asarray(data)
    if arr.ndim != 2 or arr.shape[1] not in (3, 4) or not np.issubdtype(arr.dtype, np.number):
        raise InputError("input", f"expected an (N, 3) or (N, 4) array, got {arr.dtype} {arr.shape}")
    pts = arr[:, :3].astype(np.float64)
    if not np.isfinite(pts).all():
        bad = int((~np.isfinite(pts).all(axis=1)).sum())
        raise InputError("input", f"{bad} points have NaN or infinite coordinates")
    n = pts.shape[0]
    intensity = arr[:, 3].astype(np.float32) if arr.shape[1] == 4 else None
    return Cloud(pts, np.arange(n, dtype=np.int64), n, intensity=intensity)


def _depth_obstacles(sweep: Sweep | None, ranges, cloud: Cloud, config: Config, sensor,
                     method: str):
    """Per-point obstacle marks from the depth image: thesis 3.4.3, plus (fused) drops found
    across rows."""
    d = config.depth
    n_points = len(cloud)
    if sweep is not None:
        s, b = sweep.shape
        valid = sweep.valid_mask(ranges)
        img_pts = np.full((s * b, 3), np.nan)
        img_pts[cloud.index] = cloud.points
        img_pts = img_pts.reshape(s, b, 3)
        rot, trans = chain_transforms(sweep.mount, sweep.joints)
        phi = sweep.beam_angles
        dirs = np.cos(phi)[None, :, None] * rot[:, None, :, 0] + np.sin(phi)[None, :, None] * rot[:, None, :, 1]
        look = (dirs[..., 0] > 0) & (dirs[..., 2] < 0) if d.forward_only else np.ones((s, b), bool)
        chain = depth_image_edges(np.where(valid, ranges, 0.0), valid, img_pts, look,
                                  threshold=d.threshold,
                                  relative_threshold=d.relative_threshold, median=d.median_3x1)
        marks = chain.obstacle.copy()
        segments = None
        if method == "fused" and config.fused.drop_detection:
            drops, segments = drops_across_rows(img_pts, valid, dirs, trans, look,
                                                max_step=config.robot.max_step,
                                                range_max=min(sweep.range_max, 1e3),
                                                max_range=config.grid.max_range)
            marks |= drops
        flat = marks.reshape(-1)
        return flat[cloud.index], chain, segments
    ring = cloud.ring if cloud.ring is not None else estimate_rings(cloud.points - sensor)
    img = build_range_image(cloud.points - sensor, ring)
    valid = np.isfinite(img.ranges)
    look = img.points[..., 2] < 0 if d.forward_only else np.ones(valid.shape, bool)
    chain = depth_image_edges(np.where(valid, img.ranges, 0.0), valid, img.points, look,
                              threshold=d.threshold,
                                  relative_threshold=d.relative_threshold, median=d.median_3x1)
    marked = img.point_index[chain.obstacle]
    out = np.zeros(n_points, bool)
    out[marked[marked >= 0]] = True
    return out, chain, None

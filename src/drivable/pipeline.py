"""The one place that runs a classification: prefilter -> assembly -> cell statistics ->
features -> method -> labels. :func:`classify` reads like that figure; every step is a pure
function of :mod:`drivable.grid` or :mod:`drivable.classifiers`, and the method is looked up
in the registry :data:`drivable.classifiers.METHODS`."""

from __future__ import annotations

import functools
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from ._median_kernel import prefilter_kernel, prefilter_valid_kernel
from ._workspace import reusing
from .classifiers import DEFAULT_METHOD, METHODS, STAGES, Features, Scan
from .classifiers.depth_edges import DepthEdges
from .config import Config, make_config
from .cost import LayersWithCost
from .errors import InputError
from .grid import GridSpec, Path, grid_statistics, overhangs, path_stops
from .grid._binning import label_outside_kernel
from .labels import Code, Label
from .sensor_height import HeightEstimate
from .sweep import (
    ERROR_CODE_MAX,
    Sweep,
    assemble,
    leveling_rotation,
    placed_transforms,
    sweep_path,
    sweep_sensor,
)
from .types import MAX_COORDINATE, Cloud, coordinate_faults


@dataclass(frozen=True, eq=False)
class Grid:
    """Cell ``labels [H, W]`` (uint8), the grid geometry, and named feature layers
    (``count``, ``height_variance``, ``height_range``, ``unevenness``, ``slope_deg``,
    ``ground_height``, ``pca_region``; NaN where unknown; the fused method's ``reached``:
    1 where the robot can get from where it stood, 0 elsewhere; where there is ground,
    ``step`` and ``cost`` (:mod:`drivable.cost`), made when first read)."""

    labels: np.ndarray
    spec: GridSpec
    layers: Mapping

    @property
    def origin(self):
        return self.spec.origin

    @property
    def resolution(self):
        return self.spec.resolution


@dataclass(frozen=True, eq=False)
class Result:
    """What `classify` returns.

    Attributes
    ----------
    point_labels : ``[n_readings]`` uint8, one label per input reading in input order.
    grid : the cell labels and feature layers.
    cloud : the cloud that was classified.
    method, config : what was run.
    seconds : seconds per stage (read-only).
    sensor : the sensor's (x, y, z) in the data frame, and ``sensor_source``: ``given``, the
        ``origin``, or ``guessed`` (a georeferenced cloud whose origin lies far outside it).
    placed : the sweep carried poses: the cloud and the grid lie in the odometry frame.
    depth : the depth-image chain (Fig. 4.8), where the depth stage ran.
    depth_image_shape : ``(S, B)`` of a sweep's depth image.
    sensor_height : the sensor's height used and where it came from (given, the mount, or
        estimated from the data with a confidence; None where the method needs none).
    """

    point_labels: np.ndarray
    grid: Grid
    cloud: Cloud
    method: str
    config: Config
    seconds: MappingProxyType
    sensor: np.ndarray
    depth: DepthEdges | None = None
    depth_image_shape: tuple | None = None
    sensor_height: HeightEstimate | None = None
    sensor_source: str = "given"
    placed: bool = False  # in the odometry frame, each reading at its scan's pose

    def counts(self) -> dict:
        # four counts, not bincount: that would widen every uint8 label to 8 bytes first
        return {
            Label(i).name.lower(): int(np.count_nonzero(self.point_labels == i)) for i in range(4)
        }


class _Timer:
    """``with timer("grid"):`` adds the block's seconds to ``seconds["grid"]`` (a plain
    context manager: a generator-based one costs several times as much, five times a scan)."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._stage, self._t0 = "", 0.0

    def __call__(self, stage: str) -> _Timer:
        self._stage = stage
        return self

    def __enter__(self) -> None:
        self._t0 = time.perf_counter()

    def __exit__(self, *exc) -> None:
        elapsed = time.perf_counter() - self._t0
        self.seconds[self._stage] = self.seconds.get(self._stage, 0.0) + elapsed


def classify(
    data,
    *,
    method: str = DEFAULT_METHOD,
    profile: str | None = None,
    config: Config | None = None,
    sensor=None,
) -> Result:
    """Classify a sweep or a point cloud.

    Parameters
    ----------
    data : a :class:`~drivable.sweep.Sweep`, a :class:`~drivable.types.Cloud`, or an
        ``(N, 3)`` / ``(N, 4)`` array of x, y, z (metres) and optional intensity.
    method : a name in :data:`drivable.classifiers.METHODS`: ``fused`` (default),
        ``variance``, ``pca`` or ``depth``.
    profile : ``tilting-laser`` (default for a sweep) or ``lidar`` (default for a cloud).
    config : a whole :class:`~drivable.config.Config`, overriding ``profile``.
    sensor : the sensor's (x, y, z) in the data's frame (default the origin).

    Returns
    -------
    Result
        One label per reading (0 unknown, 1 drivable, 2 obstacle, 3 out of range), the
        grid with its layers, and seconds per stage.
    """
    # by name only, and checked: a Config passed as the profile once mapped nothing
    if profile is not None and not isinstance(profile, str):
        raise TypeError(f"profile must be a profile's name, got {type(profile).__name__}")
    if config is not None and not isinstance(config, Config):
        raise TypeError(f"config must be a drivable Config, got {type(config).__name__}")
    if method not in METHODS:
        raise InputError(method, f"unknown method (known: {', '.join(METHODS)})")
    with reusing():  # the scan's scratch arrays in this thread's buffers (none escape)
        return _classify(data, METHODS[method], method, profile, config, sensor)


def _classify(data, chosen, method, profile, config, sensor) -> Result:
    timer = _Timer()
    is_sweep = isinstance(data, Sweep)
    if config is None:
        config = make_config(profile or default_profile(data))
    sensor_source = "given"
    if sensor is None and config.sensor is not None:
        sensor = config.sensor
    if sensor is None and is_sweep and data.poses is not None:
        sensor = sweep_sensor(data)  # placed in odom: the laser where it stood mid-sweep
    if sensor is None:
        sensor, sensor_source = np.zeros(3), "origin"
    sensor = np.asarray(sensor, dtype=np.float64)

    given_cloud = ranges = transforms = None
    if is_sweep and config.gravity is not None:
        data = replace(data, gravity=np.asarray(config.gravity, np.float64))
    if is_sweep:
        with timer("prefilter"):
            ranges = prefilter(data, config)
        with timer("assembly"):
            # levelled against gravity where known; each scan at its pose where known
            transforms = placed_transforms(data)
            cloud = assemble(data, ranges, transforms)
    else:
        cloud = as_cloud(data)
        if config.gravity is not None:  # levelled: z up against gravity
            given_cloud, cloud = cloud, leveled_cloud(cloud, config.gravity, sensor)
    if len(cloud) == 0:
        raise InputError(cloud.source, "no valid readings to classify")
    if (
        sensor_source == "origin"
        and not is_sweep
        and far_outside(cloud.points, config.grid.max_range)
    ):
        sensor, sensor_source = guess_sensor(cloud.points), "guessed"
    path = _moving_path(data, cloud, config) if is_sweep else None
    height = config.robot.sensor_height
    height_info = HeightEstimate(height, 1.0, 0, "given") if height is not None else None
    if height is None and is_sweep and data.mount.sensor_height is not None:
        height = data.mount.sensor_height
        height_info = HeightEstimate(height, 1.0, 0, "mount")
    overhang = None
    with timer("grid"):
        grid_of = functools.partial(
            grid_statistics,
            cloud.points,
            sensor,
            config.grid,
            source=cloud.source,
            variance=config.variance,
            path=path,
        )
        grid = grid_of()
        if config.robot.height is not None and height is not None:
            # readings the robot drives under leave the cells' statistics (issue #45)
            level = (sensor[2] if path is None else path.of_point[:, 2]) - height
            overhang = overhangs(
                cloud.points, grid, level, config.robot.height, config.robot.max_step
            )
            if overhang.any():
                grid = grid_of(exclude=overhang)
            else:
                overhang = None
    features = Features(
        cloud.points,
        grid,
        sensor,
        height,
        height_estimate=height_info,
        path=None if path is None else path.stops,
        overhang=overhang,
    )
    scan = Scan(data if is_sweep else None, cloud, ranges, transforms, config)
    wanted = chosen.stages(config)
    for name, stage in STAGES.items():  # thesis 3.4: each stage the method asks for
        if name in wanted:
            with timer(stage.timed_as):
                features = stage.run(features, scan, **wanted[name])
    with timer("fusion"):
        decided = chosen.decide(features, config)
        cell_labels, labels = decided[0], decided[1]
        if overhang is not None:  # a table top: an obstacle reading over drivable cells
            labels[overhang] = Code.OBSTACLE
        label_outside_kernel(labels, grid.in_range, Code.OUT_OF_RANGE)

    layers = {"count": grid.stats.count}
    for name in STAGES:  # each stage that ran adds its named layers (the depth stage none)
        layers.update(getattr(getattr(features, name), "layers", None) or {})
    if len(decided) > 2:  # the method's own layers (the fused one's reached)
        layers.update(decided[2])
    # issue #45's step and cost, made when first asked for (no label depends on them)
    layers = LayersWithCost(layers, cell_labels, config)
    return Result(
        cloud.per_reading(labels, fill=Label.UNKNOWN),
        Grid(cell_labels, grid.spec, layers),
        cloud if given_cloud is None else given_cloud,
        method,
        config,
        MappingProxyType(dict(timer.seconds)),
        sensor,
        depth=features.depth.chain if features.depth else None,
        depth_image_shape=data.shape if is_sweep else None,
        sensor_height=features.height_estimate,
        sensor_source=sensor_source,
        placed=is_sweep and data.poses is not None,
    )


def _moving_path(sweep, cloud: Cloud, config) -> Path | None:
    """A sweep taken while the robot moved (its poses span more than a cell): where the laser
    stood at each point's scan, and the stops along the way; None for a standing one."""
    positions = sweep_path(sweep)
    if positions is None or cloud.index is None:
        return None
    span = np.ptp(positions[:, :2], axis=0)
    if float(np.hypot(*span)) <= config.grid.cell_size:
        return None
    scan_of = np.asarray(cloud.index, np.int64) // sweep.ranges.shape[1]
    return Path(positions[scan_of], path_stops(positions), config.pca.macro_cells)


def leveled_cloud(cloud: Cloud, gravity, sensor) -> Cloud:
    """The cloud turned about the sensor so that z points up against ``gravity`` (a
    georeferenced cloud keeps its place); the points in float64."""
    rot = leveling_rotation(gravity)
    turned = (np.asarray(cloud.points, np.float64) - sensor) @ rot.T + sensor
    return replace(cloud, points=turned)


def prefilter(sweep: Sweep, config: Config) -> np.ndarray:
    """Thesis 3.4.1 step 1: a 3x3 median on the depth image, over the valid readings of each
    window (``prefilter.error_codes_take_part``: error codes take part as the small values
    they are); an invalid reading stays invalid (it never becomes a point)."""
    if not config.prefilter.median_3x3:
        return sweep.ranges
    # valid as Sweep.valid_mask: finite, above the error codes, within [range_min, range_max]
    lo = max(ERROR_CODE_MAX, float(np.nextafter(sweep.range_min, -np.inf)))
    kernel = prefilter_kernel if config.prefilter.error_codes_take_part else prefilter_valid_kernel
    return kernel(np.ascontiguousarray(sweep.ranges, np.float32), lo, float(sweep.range_max))


def as_cloud(data) -> Cloud:
    """A :class:`~drivable.types.Cloud` from a cloud or an ``(N, 3)`` / ``(N, 4)`` array."""
    if isinstance(data, Cloud):
        if data.points.dtype == np.float64 and data.points.flags.c_contiguous:
            return data
        # once here, not in every stage that reads them
        return replace(data, points=np.ascontiguousarray(data.points, np.float64))
    arr = np.asarray(data)
    if arr.ndim != 2 or arr.shape[1] not in (3, 4) or arr.dtype.kind not in "biuf":
        raise InputError(
            "input", f"expected an (N, 3) or (N, 4) array, got {arr.dtype} {arr.shape}"
        )
    # float64 x, y, z as given are used as they are (the stages never write into them)
    pts = np.ascontiguousarray(arr[:, :3], np.float64)
    bad, _, beyond = coordinate_faults(pts)  # one pass, no N x 3 mask
    if bad:
        have = "points have" if bad > 1 else "point has"
        raise InputError("input", f"{bad} {have} NaN or infinite coordinates")
    if beyond is not None:
        raise InputError(
            "input",
            f"a coordinate of {beyond[1]:.3g} m at point {beyond[0]} (at most "
            f"{MAX_COORDINATE:g} m)",
        )
    intensity = arr[:, 3].astype(np.float32) if arr.shape[1] == 4 else None
    return Cloud(pts, None, pts.shape[0], intensity=intensity)


def default_profile(data) -> str:
    """The profile an input gets by default: ``tilting-laser`` for a sweep, else ``lidar``."""
    return "tilting-laser" if isinstance(data, Sweep) else "lidar"


def far_outside(points: np.ndarray, max_range: float) -> bool:
    """Whether the origin lies farther than ``max_range`` from every point's xy box (a
    georeferenced cloud: UTM-like coordinates, the sensor somewhere inside). A sample of a
    thousand points answers the usual case (points around the origin) at once; its first
    point, most often, alone."""
    if np.hypot(points[0, 0], points[0, 1]) <= max_range:  # the sample's first point
        return False
    sample = points[:: max(len(points) // 1000, 1), :2]
    if (np.hypot(sample[:, 0], sample[:, 1]) <= max_range).any():
        return False
    lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    gap = np.maximum(np.maximum(lo, -hi), 0.0)
    return bool(np.hypot(*gap) > max_range)


def guess_sensor(points: np.ndarray, cell: float = 1.0) -> np.ndarray:
    """Where a spinning sensor most likely stood: the densest ``cell``-metre square of the
    cloud (a LiDAR's points crowd around it), 1 m above the lowest tenth of that square's
    points. Relative coordinates are taken in float64 about the cloud's first point."""
    ref = points[0, :2]
    rel = points[:, :2] - ref
    ij = np.floor(rel / cell).astype(np.int64)
    keys, counts = np.unique(ij, axis=0, return_counts=True)
    best = keys[np.argmax(counts)]
    inside = (ij == best).all(axis=1)
    xy = ref + (best + 0.5) * cell
    z = float(np.percentile(points[inside, 2], 10)) + 1.0
    return np.array([xy[0], xy[1], z])

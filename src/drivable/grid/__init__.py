"""Grid statistics (thesis 3.4.1, 3.4.2): points binned into square cells with per-cell
moments, and summed-area tables of them, so that any rectangle of cells has its mean and
covariance in O(1) (eqs. 3.14, 3.15).

This module owns the grid's geometry (:class:`GridSpec`), the range limits of the grid
stage, and the moments. Numerics: the shifting theorem (eqs. 3.11, 3.14) cancels badly far
from the origin, so all moments are taken in float64 relative to a local origin (the grid's
centre and the sensor's height), never in the input frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._threads import per_point, ranges, run_pieces
from .._workspace import scratch
from ..errors import InputError
from ._binning import (
    bin_points_kernel,
    cell_index_kernel,
    cell_values_kernel,
    column_prefix_kernel,
    count_table_kernel,
    disc_kernel,
    finish_and_sum_kernel,
    finish_cells_kernel,
    occupied_kernel,
    out_of_range_kernel,
    range_masks_kernel,
    row_prefix_kernel,
    sum_points_kernel,
    summed_area_kernel,
    table_cells_kernel,
    zero_unseen_kernel,
)

# moment layers: count, first moments, second moments (upper triangle of x x^T)
N, SX, SY, SZ, SXX, SXY, SXZ, SYY, SYZ, SZZ = range(10)
N_MOMENTS = 10
# bytes the classification holds per cell at its peak (moments, tables, planes, layers):
# measured 258-266 B for fused on 4M and 16M cells (variance 182, pca 251), rounded up
BYTES_PER_CELL = 300
# and per point (the cloud, its cell indices, masks and labels): about 56 B a point measured
# on a 10M-point cloud with every picture, rounded up
BYTES_PER_POINT = 64
DEFAULT_MAX_CELLS = 4_000_000


@dataclass(frozen=True)
class GridSpec:
    """A square grid: ``shape`` (rows, cols) cells of ``resolution`` metres; ``origin`` is the
    (x, y) of the lower-left corner of cell [0, 0]. Row index grows with y, column with x."""

    origin: tuple[float, float]
    resolution: float
    shape: tuple[int, int]

    @property
    def n_cells(self) -> int:
        return self.shape[0] * self.shape[1]

    def cell_index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row, column and inside-mask of points ``xy [N, 2]`` (metres)."""
        xy = np.asarray(xy, np.float64)
        col = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        inside = (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])
        return row, col, inside

    def lookup(self, values: np.ndarray, xy: np.ndarray, fill=0) -> np.ndarray:
        """The cell value of ``values [H, W]`` under each point ``xy [..., 2]`` (``fill``
        outside the grid)."""
        flat = np.asarray(xy, np.float64).reshape(-1, 2)
        row, col, inside = self.cell_index(flat)
        out = np.full(flat.shape[0], fill, dtype=np.asarray(values).dtype)
        out[inside] = values[row[inside], col[inside]]
        return out.reshape(np.shape(xy)[:-1])

    def cells_on_segments(self, segments: np.ndarray) -> np.ndarray:
        """Cells ``[H, W]`` (0 or 1) that segments ``[K, 2, 2]`` (xy, metres) pass through,
        sampled every half cell."""
        xy = segment_samples(segments, self.resolution / 2)
        row, col, inside = self.cell_index(xy)
        out = np.zeros(self.n_cells, np.int64)
        out[np.unique(row[inside] * self.shape[1] + col[inside])] = 1
        return out.reshape(self.shape)

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates ``(x [H, W], y [H, W])``."""
        return np.meshgrid(*self.axis_centers(), indexing="xy")

    def axis_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """The columns' centre x ``[W]`` and the rows' centre y ``[H]``."""
        xs = self.origin[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution
        return xs, ys


def segment_samples(segments: np.ndarray, spacing: float, start: float = 0.0) -> np.ndarray:
    """Points ``[M, 2]`` along each segment ``[K, 2, 2]`` (xy) from the fraction ``start`` of
    it to its end, at most ``spacing`` apart, both ends included: for each segment the values
    ``np.linspace(start, 1, m)`` would give, made for all segments at once."""
    segments = np.asarray(segments, np.float64)
    if not len(segments):
        return np.zeros((0, 2))
    length = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1) * (1.0 - start)
    n = np.maximum(np.ceil(length / spacing).astype(np.int64), 1) + 1
    k = np.repeat(np.arange(len(segments)), n)
    j = np.arange(k.size) - np.repeat(np.cumsum(n) - n, n)
    # linspace's own arithmetic: j * (delta / (m - 1)) + start, the last value exactly 1
    t = j * ((1.0 - start) / (n[k] - 1)) + start
    t[np.cumsum(n) - 1] = 1.0
    return segments[k, 0] + (segments[k, 1] - segments[k, 0]) * t[:, None]


def grid_memory(shape, n_points: int = 0) -> float:
    """Bytes a classification on a grid of ``shape`` and ``n_points`` points takes at its
    peak, as measured (see :data:`BYTES_PER_CELL`)."""
    return float(shape[0]) * float(shape[1]) * BYTES_PER_CELL + n_points * BYTES_PER_POINT


def check_grid_size(
    shape, source: object = "grid", max_cells: int | None = None, n_points: int = 0
) -> None:
    """Refuse a grid too large to hold, before anything is allocated for it.

    Raises
    ------
    InputError
        "grid of H x W cells, X GB: raise cell_size or crop" when it has more than
        ``max_cells`` cells, or needs more memory than the budget
        (:func:`~drivable._memory.budget`).
    """
    from .._memory import check_memory

    h, w = int(shape[0]), int(shape[1])
    limit = DEFAULT_MAX_CELLS if max_cells is None else max_cells
    need = grid_memory((h, w), n_points)
    if h * w > limit:
        raise InputError(
            source,
            f"grid of {h} x {w} cells, {need / 1e9:.1f} GB (limit {limit} cells): raise "
            "cell_size or crop",
        )
    check_memory(need, source, f"a grid of {h} x {w} cells", "raise cell_size or crop")


def grid_around(sensor_xy, max_range: float, resolution: float, extent=None) -> GridSpec:
    """A grid covering ``max_range`` around the sensor, aligned to whole cells.

    Parameters
    ----------
    sensor_xy : (x, y) of the sensor, metres.
    max_range : metres; cells beyond it are not needed.
    resolution : cell edge, metres.
    extent : optional ``(x_min, y_min, x_max, y_max)`` of the points: crops the grid so
        that empty land costs no cells; the sensor's cell always stays in.
    """
    n_half = int(np.ceil(max_range / resolution))
    sx = np.floor(sensor_xy[0] / resolution)
    sy = np.floor(sensor_xy[1] / resolution)
    c0, c1 = sx - n_half, sx + n_half + 1  # cell columns [c0, c1)
    r0, r1 = sy - n_half, sy + n_half + 1
    if extent is not None:
        x_min, y_min, x_max, y_max = extent
        c0 = max(c0, min(sx, np.floor(x_min / resolution)))
        c1 = min(c1, max(sx + 1, np.floor(x_max / resolution) + 1))
        r0 = max(r0, min(sy, np.floor(y_min / resolution)))
        r1 = min(r1, max(sy + 1, np.floor(y_max / resolution) + 1))
    origin = (float(c0 * resolution), float(r0 * resolution))
    return GridSpec(origin, float(resolution), (int(r1 - r0), int(c1 - c0)))


def range_masks(points: np.ndarray, sensor, max_range: float, min_range: float):
    """One pass over the points: those within ``max_range`` (horizontal distance) of the
    sensor, those also beyond ``min_range`` (3-D distance), and the xy extent
    ``(x_min, y_min, x_max, y_max)`` of the latter (None if there are none)."""
    points = np.ascontiguousarray(points, np.float64)
    args = (float(sensor[0]), float(sensor[1]), float(sensor[2]), float(max_range))
    n = points.shape[0]
    in_range, use = np.empty(n, np.bool_), np.empty(n, np.bool_)
    parts = run_pieces(
        lambda s, e: range_masks_kernel(
            points[s:e], *args, float(min_range), in_range[s:e], use[s:e]
        ),
        ranges(n, 500_000),
    )
    lo_x, lo_y = min(p[0] for p in parts), min(p[1] for p in parts)
    hi_x, hi_y = max(p[2] for p in parts), max(p[3] for p in parts)
    ext = (lo_x, lo_y, hi_x, hi_y)
    return in_range, use, (ext if np.isfinite(ext[0]) else None)


def sum_in_place(table: np.ndarray) -> None:
    """The layers in ``table[1:, 1:]`` (``[H + 1, W + 1, K]`` float64, zero first row and
    column) turned into their summed-area tables, in place: no second table's memory."""
    h, w = table.shape[0] - 1, table.shape[1] - 1
    row_bands, column_bands = ranges(h, 256), ranges(w, 256)
    if len(row_bands) == 1 and len(column_bands) == 1:
        # one thread: both sums in one pass, each entry the same sum the two passes make
        summed_area_kernel(table)
        return
    # along the rows by bands of rows, then down the columns by bands of columns
    run_pieces(lambda r0, r1: row_prefix_kernel(table, r0, r1), row_bands)
    run_pieces(lambda c0, c1: column_prefix_kernel(table, c0, c1), column_bands)


@dataclass(frozen=True, eq=False)
class CellStats:
    """The summed-area tables ``[10, H + 1, W + 1]`` of the per-cell moments about
    ``local_origin`` (x, y, z; a rectangle's moments are four look-ups), per-cell
    ``z_min``/``z_max`` (NaN where empty), each point's flat cell index ``cell [N]`` (-1
    for points outside the grid or not used), the points per cell ``count [H, W]``, and
    each cell's untrimmed height variance ``height_variance [H, W]`` (eq. 3.11, from its
    moments before they were summed; NaN under two points), its height range
    ``height_range [H, W]`` (``D_H``, eq. 3.13: ``z_max - z_min``) and the thesis'
    variance test on those (``variance_cells [H, W]``: bit 0 at least ``min_points``,
    bit 1 also ``V_H`` and ``D_H`` over their thresholds; ``variance_test`` says which
    ``(min_points, V_H threshold, D_H threshold)``): made while each cell's numbers were
    at hand, so that the variance stage reads one byte a cell."""

    spec: GridSpec
    local_origin: np.ndarray
    sat: np.ndarray
    z_min: np.ndarray
    z_max: np.ndarray
    cell: np.ndarray
    count: np.ndarray
    height_variance: np.ndarray
    height_range: np.ndarray
    variance_cells: np.ndarray
    variance_test: tuple

    @property
    def moments(self) -> np.ndarray:
        """Per-cell moments ``[10, H, W]``, from the tables (to their rounding)."""
        s = self.sat
        return s[:, 1:, 1:] - s[:, :-1, 1:] - s[:, 1:, :-1] + s[:, :-1, :-1]


def cell_stats(
    points: np.ndarray,
    spec: GridSpec,
    use: np.ndarray | None = None,
    z_origin: float = 0.0,
    variance_test: tuple = (2, np.inf, np.inf),
) -> CellStats:
    """Bin ``points [N, 3]`` (those where ``use``) into ``spec`` and accumulate their moments
    (the sums of eqs. 3.11 and 3.14) in one compiled pass; ``variance_test``: ``(min_points,
    V_H threshold, D_H threshold)`` of the variance test made per cell on the way."""
    h, w = spec.shape
    local_origin = np.array(
        [
            spec.origin[0] + w * spec.resolution / 2,
            spec.origin[1] + h * spec.resolution / 2,
            z_origin,
        ]
    )
    use_mask = np.ones(points.shape[0], bool) if use is None else use
    points = np.ascontiguousarray(points, np.float64)
    use_mask = np.ascontiguousarray(use_mask, np.bool_)
    cell = np.empty(points.shape[0], np.int32)  # 4 B a point; grids stay below 2^31 cells
    # the moments go straight into the table that becomes their summed-area table
    table = scratch("moment tables", (h + 1, w + 1, N_MOMENTS))
    z_min, z_max = scratch("z_min", h * w), scratch("z_max", h * w)
    grid_args = (float(spec.origin[0]), float(spec.origin[1]), float(spec.resolution))
    test = np.array(variance_test, np.float64)
    bands = ranges(h, 8) if points.shape[0] >= 500_000 else [(0, h)]
    one_finish = len(ranges(h, 256)) == 1 and len(ranges(w, 256)) == 1
    if len(bands) == 1:
        # one thread: each point's cell (a cell's sums set to zero when first met: no
        # filling of the whole table), then the sums in the points' order
        seen = scratch("seen cells", h * w, np.bool_)
        seen.fill(False)
        tcell = scratch("table cells", points.shape[0], np.int32)
        flat = table.reshape(-1, N_MOMENTS)
        table_cells_kernel(
            points, use_mask, cell, tcell, seen, flat, z_min, z_max, *grid_args, h, w
        )
        sum_points_kernel(points, cell, tcell, local_origin, flat, z_min, z_max)
        if one_finish:  # each cell finished and summed in in one pass over the table
            finished = finish_and_sum_kernel(table, seen, z_min, z_max, float(z_origin), test)
        else:  # the threaded passes read every entry: the unseen ones as filling leaves them
            zero_unseen_kernel(table, seen, z_min, z_max)
            finished = finish_cells_kernel(table, z_min, z_max, float(z_origin), test)
            sum_in_place(table)
    else:
        table.fill(0.0)
        z_min.fill(np.inf)
        z_max.fill(-np.inf)
        per_point(cell_index_kernel, points.shape[0], (points, use_mask, cell), (*grid_args, h, w))
        # each band of grid rows sums its own cells, in the points' order
        sums = (points, cell, local_origin, table, z_min, z_max, *grid_args)
        run_pieces(lambda r0, r1: bin_points_kernel(*sums, r0 * w, r1 * w), bands)
        finished = finish_cells_kernel(table, z_min, z_max, float(z_origin), test)
        sum_in_place(table)
    return CellStats(
        spec,
        local_origin,
        table.transpose(2, 0, 1),  # [10, H + 1, W + 1] view: layers innermost, as kernels read
        z_min.reshape(h, w),
        z_max.reshape(h, w),
        cell,
        *finished,  # count, V_H, D_H, the variance test
        tuple(float(v) for v in variance_test),
    )


@dataclass(frozen=True, eq=False)
class GridState:
    """What the grid stage hands to the classifiers: the grid, its cell statistics, which
    points lie within ``max_range`` of the sensor, and the cells wholly beyond ``max_range``
    (out of range)."""

    spec: GridSpec
    stats: CellStats
    in_range: np.ndarray  # [N] points within max_range of the sensor
    out_of_range: np.ndarray  # [H, W] cells wholly beyond max_range

    @property
    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates ``(x [H, W], y [H, W])``."""
        return self.spec.centers()


def grid_statistics(
    points: np.ndarray,
    sensor: np.ndarray,
    config,
    source: object = "input",
    variance=None,
    *,
    path=None,
    exclude=None,
) -> GridState:
    """The grid stage: range masks, a grid around the sensor cropped to the data, and the
    cell statistics. ``config`` is a :class:`~drivable.config.GridConfig`; ``variance``
    (a :class:`~drivable.config.VarianceConfig`): its test is made per cell on the way.
    ``path``: a moving sensor's :class:`Path`: a point in range where it lies within
    ``max_range`` of a stop on the path, the grid round the whole path, a cell out of range
    only far from all of it. ``exclude [N]`` (where given): points left out of the cells'
    statistics (an overhang the robot drives under), the grid as without it."""
    if path is not None:
        return _path_grid_statistics(points, sensor, config, source, variance, path, exclude)
    in_range, use, extent = range_masks(points, sensor, config.max_range, config.min_range)
    if exclude is not None:
        use &= ~exclude
    spec = grid_around(sensor[:2], config.max_range, config.cell_size, extent)
    check_grid_size(spec.shape, source, config.max_cells, len(points))
    test = _variance_test(config, variance)
    stats = cell_stats(points, spec, use, z_origin=float(sensor[2]), variance_test=test)
    # out of range only where the whole cell is: points in range always get a verdict
    return GridState(spec, stats, in_range, cells_beyond(spec, sensor, config.max_range))


def overhangs(points, state: GridState, level, robot_height: float, max_step: float):
    """The readings ``[N]`` more than ``robot_height`` above the lowest reading of their cell
    where that one lies within ``max_step`` of ``level`` (the ground at the robot's level:
    a number, or one a point, a moving robot's): a table top or a door frame over ground
    the robot drives on, which it passes under. Over a cliff's lower floor, a pit or a
    platform above the robot's level the lowest reading is not on the robot's ground, and
    nothing overhangs."""
    cell = state.stats.cell
    inside = cell >= 0
    low = np.full(len(cell), np.nan)
    low[inside] = state.stats.z_min.reshape(-1)[cell[inside]]
    z = np.asarray(points, np.float64)[:, 2]
    with np.errstate(invalid="ignore"):
        on_ground = np.abs(low - level) <= max_step
        return inside & on_ground & (z - low > robot_height)


def _variance_test(config, variance) -> tuple:
    """The per-cell variance test the grid stage makes on the way (none: infinite limits)."""
    if variance is None:
        return (config.min_points, np.inf, np.inf)
    return (config.min_points, variance.variance_threshold, variance.height_diff_threshold)


@dataclass(frozen=True, eq=False)
class Path:
    """A moving sensor: where it stood at each point's scan (``of_point`` [N, 3]) and a few
    of those places, at least ``PATH_STEP`` apart (``stops`` [P, 3]), for the per-cell
    decisions along the path (range, seeds, the near field). ``align_cells``: the grid
    grows from the standing robot's by whole blocks of this many cells (the PCA's first
    regions), so that a region the standing grid has is split the same way."""

    of_point: np.ndarray
    stops: np.ndarray
    align_cells: int = 1


def _path_grid(sensor, config, middle, lo, hi, align: int) -> GridSpec:
    """The grid a standing robot at ``sensor`` would have (its data's extent ``middle``:
    lower and upper x, y), grown by whole blocks of ``align`` cells to cover ``lo`` ..
    ``hi``."""
    res = config.cell_size
    (x0, y0), (x1, y1) = middle
    base = grid_around(sensor[:2], config.max_range, res, (x0, y0, x1, y1))
    c0, r0 = int(round(base.origin[0] / res)), int(round(base.origin[1] / res))
    h, w = base.shape
    first = np.floor(np.asarray(lo) / res).astype(int)  # the data's first and last cells
    last = np.floor(np.asarray(hi) / res).astype(int)
    left = max(0, -(-(c0 - first[0]) // align))  # blocks to add, rounded up
    below = max(0, -(-(r0 - first[1]) // align))
    right = max(0, -(-(last[0] + 1 - (c0 + w)) // align))
    above = max(0, -(-(last[1] + 1 - (r0 + h)) // align))
    c0, r0 = c0 - left * align, r0 - below * align
    w, h = w + (left + right) * align, h + (below + above) * align
    return GridSpec((float(c0 * res), float(r0 * res)), float(res), (h, w))


PATH_STEP = 0.25  # m between the path's stops (ours: a quarter of seed_radius's 1 m)


def path_stops(positions: np.ndarray, step: float = PATH_STEP) -> np.ndarray:
    """Of positions ``[S, 3]`` along a path, the first, each one ``step`` from the last kept,
    and the last."""
    keep = [0]
    for k in range(1, len(positions)):
        if np.hypot(*(positions[k, :2] - positions[keep[-1], :2])) >= step:
            keep.append(k)
    if keep[-1] != len(positions) - 1:
        keep.append(len(positions) - 1)
    return positions[keep]


def _path_grid_statistics(
    points, sensor, config, source, variance, path: Path, exclude=None
) -> GridState:
    pts = np.asarray(points, np.float64)
    stops = path.stops
    # in range of somewhere on the path (a cell the robot passed near is seen densely by
    # some of its scans, whichever scan a reading came from); too near its own scan's laser
    # is too near
    nearest2 = np.full(len(pts), np.inf)
    for stop in stops:
        d2 = (pts[:, 0] - stop[0]) ** 2 + (pts[:, 1] - stop[1]) ** 2
        np.minimum(nearest2, d2, out=nearest2)
    in_range = nearest2 <= config.max_range**2
    use = in_range & (np.linalg.norm(pts - path.of_point, axis=1) >= config.min_range)
    use &= np.isfinite(pts).all(axis=1)
    lo = stops[:, :2].min(axis=0) - config.max_range
    hi = stops[:, :2].max(axis=0) + config.max_range
    if use.any():
        lo = np.maximum(lo, pts[use, :2].min(axis=0))
        hi = np.minimum(hi, pts[use, :2].max(axis=0))
    # the standing robot's grid at the path's middle: its data's extent, as range_masks'
    at_middle = use & ((pts[:, 0] - sensor[0]) ** 2 + (pts[:, 1] - sensor[1]) ** 2
                       <= config.max_range**2)  # fmt: skip
    middle = (lo, hi)
    if at_middle.any():
        middle = (pts[at_middle, :2].min(axis=0), pts[at_middle, :2].max(axis=0))
    spec = _path_grid(sensor, config, middle, lo, hi, path.align_cells)
    check_grid_size(spec.shape, source, config.max_cells, len(points))
    test = _variance_test(config, variance)
    if exclude is not None:  # the grid is the data's, overhangs in: only the sums leave them
        use &= ~exclude
    stats = cell_stats(pts, spec, use, z_origin=float(sensor[2]), variance_test=test)
    beyond = np.ones(spec.shape, bool)
    for stop in stops:
        beyond &= cells_beyond(spec, stop, config.max_range)
    return GridState(spec, stats, in_range, beyond)


def cells_beyond(spec: GridSpec, sensor, max_range: float) -> np.ndarray:
    """Cells ``[H, W]`` whose nearest point lies farther than ``max_range`` (horizontal)
    from the sensor."""
    h, w = spec.shape
    grid = (float(spec.origin[0]), float(spec.origin[1]), float(spec.resolution), h, w)
    return out_of_range_kernel(*grid, float(sensor[0]), float(sensor[1]), float(max_range))


def cells_within(spec: GridSpec, xy, radius: float) -> np.ndarray:
    """Cells ``[H, W]`` whose centre lies within ``radius`` of ``xy``, computed only in the
    square around it."""
    out = np.zeros(spec.shape, bool)
    h, w = spec.shape
    c0 = max(int(np.floor((xy[0] - radius - spec.origin[0]) / spec.resolution)) - 1, 0)
    c1 = min(int(np.ceil((xy[0] + radius - spec.origin[0]) / spec.resolution)) + 1, w)
    r0 = max(int(np.floor((xy[1] - radius - spec.origin[1]) / spec.resolution)) - 1, 0)
    r1 = min(int(np.ceil((xy[1] + radius - spec.origin[1]) / spec.resolution)) + 1, h)
    if r0 >= r1 or c0 >= c1:
        return out
    # the square's cells alone (a compiled pass: numpy's hypot costs 10 ns a cell)
    grid = (float(spec.origin[0]), float(spec.origin[1]), float(spec.resolution))
    disc_kernel(out, r0, r1, c0, c1, *grid, float(xy[0]), float(xy[1]), float(radius))
    return out


def occupied_cells(cell: np.ndarray, shape) -> np.ndarray:
    """Cells ``shape`` holding a point, from the points' flat cell indices (-1: none)."""
    out = np.zeros(shape, np.bool_)
    occupied_kernel(np.ascontiguousarray(cell), out.reshape(-1))
    return out


def cell_values(values: np.ndarray, cell: np.ndarray, fill=0) -> np.ndarray:
    """Each point's value of its cell (``values [H, W]``; ``fill`` where the flat cell index
    is -1), one compiled pass: no index array of the points' size."""
    flat = np.ascontiguousarray(values).reshape(-1)
    out = np.empty(cell.shape[0], flat.dtype)
    per_point(cell_values_kernel, cell.shape[0], (cell, out), (flat, flat.dtype.type(fill)))
    return out


def count_table(mask: np.ndarray) -> np.ndarray:
    """How many cells of a mask ``[H, W]`` are set in any rectangle: its summed-area table
    ``[H + 1, W + 1]`` (int32, zero first row and column), one compiled pass."""
    return count_table_kernel(np.ascontiguousarray(mask, np.bool_))


def region_moments(sat: np.ndarray, r0, c0, r1, c1) -> np.ndarray:
    """Moments ``[10, R]`` of the cell rectangles ``[r0, r1) x [c0, c1)`` (arrays of R):
    four look-ups in the summed-area tables."""
    return sat[:, r1, c1] - sat[:, r0, c1] - sat[:, r1, c0] + sat[:, r0, c0]


def mean_and_covariance(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean ``[R, 3]`` and covariance ``[R, 3, 3]`` from moments ``[10, R]`` by the shifting
    theorem, ``C = 1/n sum x x^T - 1/n^2 sum x sum x^T`` (eq. 3.14), whose entries are the
    ``Cov(X, Y)`` of eq. 3.15. NaN where n = 0."""
    n = m[N]
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = 1.0 / n
        mean = np.stack([m[SX], m[SY], m[SZ]], axis=1) * inv[:, None]
        cxx = m[SXX] * inv - mean[:, 0] ** 2
        cxy = m[SXY] * inv - mean[:, 0] * mean[:, 1]
        cxz = m[SXZ] * inv - mean[:, 0] * mean[:, 2]
        cyy = m[SYY] * inv - mean[:, 1] ** 2
        cyz = m[SYZ] * inv - mean[:, 1] * mean[:, 2]
        czz = m[SZZ] * inv - mean[:, 2] ** 2
    cov = np.stack(
        [
            np.stack([cxx, cxy, cxz], -1),
            np.stack([cxy, cyy, cyz], -1),
            np.stack([cxz, cyz, czz], -1),
        ],
        -2,
    )
    return mean, cov

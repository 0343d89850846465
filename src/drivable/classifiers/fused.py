"""The fused default (beyond the thesis): hierarchical PCA for the ground planes, the robot's
own limits (``max_step``, ``max_slope_deg``) for what it can reach, height variance for
steps inside a cell, depth-image edges and drops for cliffs, and a per-reading refinement
against the cell's ground plane and, at an edge or a drop, against where the edge lies (the
last ``fused.rim_width`` of ground before it is the obstacle).

This module owns the fused method's decisions: reachability, the gap rules, the cell
verdicts and the per-point refinement.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.spatial import cKDTree

from .._threads import per_point, ranges, run_pieces
from .._workspace import scratch
from ..grid import cell_values, cells_within, count_table, occupied_cells, segment_samples
from ..labels import Code
from ._fused_kernels import (
    any_within_kernel,
    between_observed_kernel,
    bridged_flood_kernel,
    bridged_ground_kernel,
    cell_verdict_labels,
    cell_verdict_masks,
    continued_ground_kernel,
    final_cells_kernel,
    flood_kernel,
    nearest_within_kernel,
    neighbour_masks_kernel,
    point_verdicts_kernel,
    points_above_kernel,
)
from .base import edge_counts
from .pca import plane_coefficients

# the label codes the cell and reading kernels take, in their order (made once: never written)
_CELL_CODES = np.array([Code.UNKNOWN, Code.DRIVABLE, Code.OBSTACLE], np.uint8)
_VERDICT_CODES = np.array([Code.DRIVABLE, Code.OBSTACLE, Code.UNKNOWN], np.uint8)
_NO_CELLS = np.zeros(0, np.uint8)  # no cell labels to mark


def reachable_ground(
    ground: np.ndarray, drivable: np.ndarray, seed: np.ndarray, *, max_step: float
) -> np.ndarray:
    """Cells reachable from ``seed`` cells through 4-neighbours of ``drivable`` cells whose
    ground heights differ by at most ``max_step`` (no seed: the largest such region)."""
    return flood_kernel(
        np.ascontiguousarray(ground, np.float64),
        np.ascontiguousarray(drivable),
        np.ascontiguousarray(seed),
        float(max_step),
    )


def nearest_within(known: np.ndarray, query: np.ndarray, max_cells: float, out=None):
    """Flat index ``[H * W]`` (int64) of the nearest ``known`` cell (Euclidean distance
    between cell centres at most ``max_cells``) for each ``query`` cell, -1 elsewhere. Of
    equally near cells the first in row-major scan order wins. ``out``: where to write it."""
    known, query = np.ascontiguousarray(known), np.ascontiguousarray(query)
    offsets = search_offsets(max_cells)
    out = np.empty(known.size, np.int64) if out is None else out
    out.fill(-1)
    counts = count_table(known)
    reach = max(int(np.floor(max_cells)), 0)  # the farthest step: (floor(max_cells), 0)
    # by bands of rows at once, each band writing its own rows
    run_pieces(
        lambda r0, r1: nearest_within_kernel(known, query, offsets, out, r0, r1, counts, reach),
        ranges(known.shape[0], 128),
    )
    return out


@functools.lru_cache(maxsize=16)
def search_offsets(max_cells: float) -> np.ndarray:
    """The cell steps ``(dr, dc)`` within ``max_cells`` of a cell, nearest first and, at one
    distance, in row-major order (the cell itself first): the order that makes the first
    known cell met the nearest one, ties to the first in scan order."""
    k = int(np.floor(max_cells))
    dr, dc = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
    dr, dc = dr.reshape(-1), dc.reshape(-1)
    d2 = dr * dr + dc * dc
    keep = d2 <= max_cells * max_cells
    order = np.lexsort((dc[keep], dr[keep], d2[keep]))  # by distance, then row, then column
    out = np.stack([dr[keep][order], dc[keep][order]], axis=1).astype(np.int64)
    out.setflags(write=False)
    return out


def bridge_gaps(
    ground: np.ndarray,
    drivable: np.ndarray,
    unseen: np.ndarray,
    seed: np.ndarray,
    *,
    max_step: float,
    max_cells: float,
) -> np.ndarray:
    """Reachable ground when the robot may also cross gaps of unseen cells (the sparse rings
    of a LiDAR far away), up to ``max_cells`` wide: each unseen cell takes the ground height
    of the nearest drivable cell, so two regions joined across a gap stay apart exactly when
    their heights differ by more than ``max_step``."""
    if max_cells <= 0:
        return reachable_ground(ground, drivable, seed, max_step=max_step)
    ground = np.ascontiguousarray(ground, np.float64)
    drivable, unseen = np.ascontiguousarray(drivable), np.ascontiguousarray(unseen)
    seed = np.ascontiguousarray(seed)
    # from the seeds, each unseen cell's nearest drivable one found only where the flood
    # reaches it (most of a LiDAR's grid is unseen land no flood comes near)
    searched = scratch("bridge searched", drivable.size, np.bool_)
    searched.fill(False)
    found, reach = bridged_flood_kernel(
        ground,
        drivable,
        unseen,
        seed,
        float(max_step),
        search_offsets(max_cells / 2 + 0.5),
        scratch("bridges", drivable.size, np.int64),
        searched,
    )
    if found:
        return reach
    # no seed: the largest component, which needs every unseen cell's bridge
    near = nearest_within(
        drivable,
        unseen & ~drivable,
        max_cells / 2 + 0.5,
        scratch("bridges", drivable.size, np.int64),
    )
    filled, passable = bridged_ground_kernel(ground, drivable, near)
    reach = reachable_ground(filled, passable, seed, max_step=max_step)
    return reach & drivable


class PointPlanes:
    """What the per-point passes look up, per cell: the planes ``z = a x + b y + c`` (eq.
    3.15's plane through the centroid, local frame; ``abc [H * W, 3]``, a cell's three side
    by side), each cell's region (``region [H * W]``, -1: none) and the regions' ``n_z``,
    and for each cell with points (``occupied``, the grid's ``count > 0``, or found from
    ``cell_of_point``) the nearest reachable cell (-1: none within reach). Made from each
    cell's ``normal`` and ``centroid`` ``[H, W, 3]``, or with :meth:`of_pca` from the PCA's
    own planes."""

    def __init__(self, normal, centroid, reach, cell_of_point, max_cells, occupied=None):
        plane = np.empty((*reach.shape, 3))
        a, b, c = plane_coefficients(normal, centroid)
        plane[..., 0], plane[..., 1], plane[..., 2] = a, b, c
        region = np.arange(reach.size)  # each cell a region of its own
        nz = np.ascontiguousarray(np.asarray(normal, np.float64)[..., 2]).reshape(-1)
        self._set(plane, region, nz, reach, cell_of_point, max_cells, occupied)

    @classmethod
    def of_pca(
        cls,
        pca_result,
        reach,
        cell_of_point,
        max_cells,
        occupied=None,
        spec=None,
        local_origin=None,
    ):
        """From a :class:`~drivable.classifiers.pca.PCAResult`: its planes as they are. With
        the grid (``spec`` and ``local_origin``), the per-point pass bounds each cell's
        planes over the cell first."""
        self = cls.__new__(cls)
        nz = np.ascontiguousarray(pca_result.planes[:, 2])
        self._set(
            pca_result.plane, pca_result.region, nz, reach, cell_of_point, max_cells, occupied
        )
        if spec is not None:
            # the lower-left corner of cell [0, 0] in the local frame, as the points are
            self.corner = np.asarray(spec.origin, np.float64) - np.asarray(local_origin)[:2]
            self.resolution = float(spec.resolution)
        return self

    def _set(self, plane, region, region_nz, reach, cell_of_point, max_cells, occupied):
        self.corner, self.resolution = None, None  # the grid, where known (of_pca)
        self.abc = np.ascontiguousarray(plane, np.float64).reshape(-1, 3)
        self.region = np.ascontiguousarray(region, np.int64).reshape(-1)
        self.region_nz = region_nz
        self.nearest = scratch("nearest reachable", reach.size, np.int64)
        # the cells holding a point: given (the grid's count > 0), or from the points
        self.occupied = (
            occupied_cells(cell_of_point, reach.shape)
            if occupied is None
            else np.ascontiguousarray(occupied, np.bool_)
        )
        if reach.any():
            nearest_within(reach, self.occupied, max_cells, out=self.nearest)
        else:
            self.nearest.fill(-1)


def points_above_ground(
    points, local_origin, cell_of_point, planes: PointPlanes, max_step, mark=None
):
    """Readings more than ``max_step`` above the plane of their cell's nearest reachable
    cell (:class:`PointPlanes`), in one pass over the points. ``mark``: ``(cells, code)``,
    the cell labels ``[H, W]`` whose cells holding such a reading are set to ``code`` in
    the same pass (in place; the same byte from every thread that writes it)."""
    pts, lo, cell = _per_point_arrays(points, local_origin, cell_of_point)
    out = np.empty(len(cell), np.bool_)
    cells, code = (_NO_CELLS, Code.OBSTACLE) if mark is None else mark
    shared = (lo, planes.abc, planes.nearest, float(max_step), cells.reshape(-1), code)
    per_point(_points_above, len(cell), (pts, cell, out), shared)
    return out


def _points_above(points, cell, out, lo, abc, nearest, max_step, cells, code):
    points_above_kernel(points, lo, cell, abc, nearest, max_step, out, cells, code)


def _per_point_arrays(points, local_origin, cell_of_point) -> tuple:
    # the arrays the per-point kernels take, as they take them
    return (
        np.ascontiguousarray(points, np.float64),
        np.asarray(local_origin, np.float64),
        np.ascontiguousarray(cell_of_point),
    )


def refine_points(
    labels: np.ndarray,
    points: np.ndarray,
    local_origin,
    cell_of_point: np.ndarray,
    planes: PointPlanes,
    reach: np.ndarray,
    *,
    point_obstacle_height: float,
    ground_tolerance: float,
) -> np.ndarray:
    """Per-reading refinement, in one pass: a reading in a drivable cell more than
    ``point_obstacle_height`` above its cell's plane is an obstacle; a reading in an obstacle
    (or unknown) cell within ``ground_tolerance`` of the closest plane among the reachable
    cells around it (a sidewalk point is judged against the sidewalk, not the road; where its
    own cell is reachable, against the nearest reachable plane) is drivable. Returns new
    labels; readings outside the grid keep theirs."""
    out = np.array(labels, np.uint8)  # the kernel writes each piece in place
    unread = np.zeros((1, 1), np.bool_)  # the masks the refinement alone never reads
    masks = (unread[0], unread[0], out[:1], unread)
    heights = (point_obstacle_height, ground_tolerance, 0.0)
    return _point_verdicts(
        out, points, local_origin, cell_of_point, planes, reach, masks, heights, False, False
    )


def _point_verdicts(out, points, local_origin, cell_of_point, planes, reach, masks, heights, *how):
    # point_verdicts_kernel over pieces of the points. masks: high, away, the cell labels,
    # steep; heights: lift, tolerance, foot lift; how: from_cells, judge_all
    codes = _VERDICT_CODES
    pts, lo, cell = _per_point_arrays(points, local_origin, cell_of_point)
    high, away, cell_labels, steep = (np.ascontiguousarray(m) for m in masks)
    reach = np.ascontiguousarray(reach)
    # which neighbours each occupied cell's readings compare with: once per cell, not per
    # reading (bits 0-8 the reachable planes around, 16-24 the steep ones)
    neighbours = scratch("neighbour masks", reach.size, np.uint32)
    judge_all = bool(how[1])
    # where the grid is known, also each cell's planes' heights bounded over the cell: a
    # reading far outside them is not compared plane by plane
    bounds, corner, res = np.zeros((0, 2)), np.zeros(2), 0.0
    if planes.corner is not None:
        bounds = scratch("plane bounds", (reach.size, 2))
        corner, res = planes.corner, planes.resolution
    neighbour_masks_kernel(
        planes.occupied.reshape(-1),
        reach,
        planes.region,
        planes.region_nz,
        steep,
        judge_all,
        neighbours,
        planes.nearest,
        planes.abc,
        corner,
        float(res),
        bounds,
    )
    shared = (lo, cell_labels, planes.abc, planes.nearest)
    shared += (reach, neighbours, bounds)
    shared += (*(float(h) for h in heights), codes, *(bool(f) for f in how))
    per_point(point_verdicts_kernel, len(cell), (pts, cell, high, away, out), shared)
    return out


def rim_marks(depth, points, cell_of_point, rim_width) -> np.ndarray:
    """Where the depth stage places edges, as xy points ``[M, 2]``: the readings its edges
    marked (the thesis' higher point of each pair, 3.4.3) and each drop segment from its
    middle on, sampled at most a tenth of ``rim_width`` apart. A drop's ground ends somewhere on its
    segment, from the last ground reading on; the middle on is where the edge likely is."""
    edge_marks = depth.obstacle if depth.edge_marks is None else depth.edge_marks
    marks = np.asarray(points[edge_marks & (cell_of_point >= 0)], np.float64)[:, :2]
    if depth.drops is None or not len(depth.drops):
        return marks
    return np.concatenate([marks, segment_samples(depth.drops, rim_width / 10, start=0.5)])


def ground_away_from_rim(
    points,
    local_origin,
    grid_spec,
    cell_of_point,
    planes,
    reach,
    rim_cells,
    depth,
    *,
    rim_width,
    tolerance,
    rims=None,
) -> np.ndarray:
    """The readings ``[N]`` of ``rim_cells`` (obstacles only for an edge or drop mark)
    farther than ``rim_width`` (xy) from every :func:`rim_marks` that lie on the reachable
    ground (within ``tolerance`` of the closest reachable plane around them): the floor
    before the rim. The obstacle at an edge or a drop is the last ``rim_width`` of ground
    before it, not the whole cell a mark falls in nor the stretch the missing returns
    would have covered. The chain's own marks stay obstacles. ``rims``: the marks where
    already made (else made here)."""
    away = np.zeros(cell_of_point.shape[0], bool)
    edge_marks = depth.obstacle if depth.edge_marks is None else depth.edge_marks
    cand = np.flatnonzero(cell_values(rim_cells, cell_of_point, False) & ~edge_marks)
    if cand.size == 0:
        return away
    marks = rim_marks(depth, points, cell_of_point, rim_width) if rims is None else rims
    if len(marks):
        dist, _ = cKDTree(marks).query(
            np.asarray(points[cand], np.float64)[:, :2], distance_upper_bound=rim_width
        )
        cand = cand[~np.isfinite(dist)]
    away[
        on_reachable_ground(points, cand, local_origin, cell_of_point, planes, reach, tolerance)
    ] = True
    return away


def on_reachable_ground(points, cand, local_origin, cell_of_point, planes, reach, tolerance):
    """Of the readings ``cand`` (indices), those within ``tolerance`` of the closest
    reachable plane around them (:func:`refine_points`' ground test alone)."""
    on_ground = refine_points(
        np.full(cand.size, Code.OBSTACLE, np.uint8),
        points[cand],
        local_origin,
        cell_of_point[cand],
        planes,
        reach,
        point_obstacle_height=np.inf,
        ground_tolerance=tolerance,
    )
    return cand[on_ground == Code.DRIVABLE]


def floor_beside_obstacles(
    points,
    local_origin,
    cell_of_point,
    planes,
    reach,
    cells,
    rim_cells,
    labels,
    marks,
    rims=None,
    steep=None,
    *,
    clearance,
    tolerance,
) -> np.ndarray:
    """The readings ``[N]`` labelled obstacle in obstacle ``cells`` (not ``rim_cells``, the
    cells that are obstacles for an edge or drop mark alone, which
    :func:`ground_away_from_rim` judges; not the depth chain's ``marks``) that lie within
    ``tolerance`` of the closest reachable plane around them and farther than ``clearance``
    (xy) from every other obstacle reading: the floor beside a box, a post or a wall that
    shares its cell. An obstacle's own readings near the floor (a wall's foot, a ramp
    side's lowest row) lie under or beside its higher ones, within the clearance, and stay
    obstacles (issue #43: a reading-level answer to a cell-level verdict). ``rims``
    (``[M, 2]`` xy, where given: :func:`rim_marks`) count as obstacle readings: the
    ground before a drop stays its rim. ``steep`` (``[H, W]``, where given): the cells whose
    plane is too steep to drive; a reading that lies nearer that plane of its own cell than
    the ground's tolerance is on the slope (a steep ramp's first centimetres), and stays."""
    out = np.zeros(cell_of_point.shape[0], bool)
    in_cell = cell_values((cells == Code.OBSTACLE) & ~rim_cells, cell_of_point, False)
    cand = np.flatnonzero(in_cell & (labels == Code.OBSTACLE) & ~marks)
    if cand.size == 0:
        return out
    floor = on_reachable_ground(points, cand, local_origin, cell_of_point, planes, reach, tolerance)
    if steep is not None and floor.size:
        k = cell_of_point[floor]
        # a steep cell all of whose readings lie on the ground is a slope (a steep ramp's
        # foot) only where its readings spread along its plane's fall line; else it is floor
        # whose plane is ill posed (two scan lines a centimetre apart). One with a reading
        # off the ground is a slope. A slope's readings on its own plane are on the slope
        off = cell_of_point >= 0
        off[floor] = False
        off_ground = np.bincount(cell_of_point[off], minlength=np.size(steep)) > 0
        steep_f = np.asarray(steep, np.bool_).reshape(-1)
        on_steep = steep_f[k] & off_ground[k]
        lone = np.unique(k[steep_f[k] & ~off_ground[k]])
        if lone.size:
            sloped = measured_slopes(points, cell_of_point, planes, lone, planes.resolution)
            on_steep |= np.isin(k, lone[sloped])
        if on_steep.any():
            p = np.asarray(points[floor], np.float64) - np.asarray(local_origin, np.float64)
            abc = planes.abc[k]
            own = np.abs(p[:, 2] - (abc[:, 0] * p[:, 0] + abc[:, 1] * p[:, 1] + abc[:, 2]))
            m = planes.nearest[k]  # the nearest reachable cell's plane: the ground here
            g = planes.abc[np.maximum(m, 0)]
            ground = np.abs(p[:, 2] - (g[:, 0] * p[:, 0] + g[:, 1] * p[:, 1] + g[:, 2]))
            ground[m < 0] = np.inf
            floor = floor[~(on_steep & (own < ground))]
    if floor.size == 0:
        return out
    others = (labels == Code.OBSTACLE) & (cell_of_point >= 0)
    others[floor] = False
    xy = np.asarray(points, np.float64)[:, :2]
    near = xy[others] if rims is None else np.concatenate([xy[others], rims])
    if len(near):
        floor = floor[~any_within(xy[floor], near, clearance)]
    out[floor] = True
    return out


def any_within(query: np.ndarray, points: np.ndarray, radius: float) -> np.ndarray:
    """Whether some of ``points`` xy ``[M, 2]`` lies within ``radius`` of each ``query``
    xy ``[Q, 2]`` (bool ``[Q]``): both binned in bins of ``radius`` over the queries' extent,
    one compiled pass (a k-d tree of a sweep's obstacle readings took 4 ms to build and
    query; this takes a tenth of it)."""
    query = np.ascontiguousarray(query, np.float64)
    out = np.zeros(len(query), np.bool_)
    if not len(query) or not len(points) or not radius > 0:
        return out
    lo = query.min(axis=0) - radius
    hi = query.max(axis=0) + radius
    points = np.asarray(points, np.float64)
    keep = np.all((points >= lo) & (points <= hi), axis=1)  # none farther can count
    points = np.ascontiguousarray(points[keep])
    step = float(radius)
    w, h = (np.floor((hi - lo) / step).astype(np.int64) + 1).tolist()
    col = np.floor((points[:, 0] - lo[0]) / step).astype(np.int64)
    row = np.floor((points[:, 1] - lo[1]) / step).astype(np.int64)
    bins = np.minimum(row, h - 1) * w + np.minimum(col, w - 1)
    order = np.argsort(bins, kind="stable")
    starts = np.zeros(w * h + 1, np.int64)
    np.cumsum(np.bincount(bins, minlength=w * h), out=starts[1:])
    any_within_kernel(query, points, order, starts, lo[0], lo[1], step, w, h, step, out)
    return out


FALL_LINE_SHARE = 0.5  # of a cell: how far a plane's readings must spread down its slope


def measured_slopes(points, cell_of_point, planes, cells, resolution) -> np.ndarray:
    """For each of ``cells`` (flat indices), whether its readings spread at least half a
    cell (``FALL_LINE_SHARE``) along its plane's fall line: only then was its slope
    measured. Readings in two scan lines a centimetre apart fit a plane of any slope across
    them (eq. 3.18's normal is the covariance's weakest axis, and across the lines the
    noise is as wide as the lines' spread); resolution None: every slope is measured."""
    if resolution is None:
        return np.ones(len(cells), bool)
    pick = np.flatnonzero(np.isin(cell_of_point, cells))
    order = pick[np.argsort(cell_of_point[pick], kind="stable")]
    starts = np.searchsorted(cell_of_point[order], cells)
    ends = np.searchsorted(cell_of_point[order], cells, side="right")
    xy = np.asarray(points, np.float64)[:, :2]
    out = np.zeros(len(cells), bool)
    for j, (k, a, b) in enumerate(zip(cells, starts, ends)):
        fall = planes.abc[k, :2]
        norm = float(np.hypot(*fall))
        if b - a < 2 or not norm > 0:
            continue
        along = xy[order[a:b]] @ (fall / norm)
        out[j] = np.ptp(along) >= FALL_LINE_SHARE * resolution
    return out


def on_steep_neighbour(points, local_origin, cell_of_point, planes, drivable, steep, *, lift):
    """Readings ``[N]`` of drivable cells beside a plane too steep to drive (``steep [H,
    W]``) that lie closer to that plane than to their own and more than ``lift`` above their
    own: the foot of a steep ramp, whose first centimetres rise less than a step but whose
    slope the robot cannot climb (eq. 3.18's slope, judged per reading). One pass: the
    steep-foot rule of :func:`point_verdicts` alone (cells of a label no rule changes)."""
    n = len(cell_of_point)
    beyond = np.full(np.shape(drivable), Code.OUT_OF_RANGE, np.uint8)
    no = np.zeros(n, np.bool_)
    labels = point_verdicts(
        beyond, points, local_origin, cell_of_point, planes, drivable, steep, no, no,
        point_obstacle_height=np.inf, ground_tolerance=0.0, steep_foot_height=lift,
    )  # fmt: skip
    return labels == Code.OBSTACLE


def point_verdicts(
    cells,
    points,
    local_origin,
    cell_of_point,
    planes: PointPlanes,
    reach,
    steep,
    high,
    away,
    *,
    point_obstacle_height: float,
    ground_tolerance: float,
    steep_foot_height: float,
) -> np.ndarray:
    """The fused method's label of each reading ``[N]`` in one pass: its cell's label
    (``cells [H, W]``; 0 outside the grid), then :func:`refine_points`, then drivable where
    ``away`` (:func:`ground_away_from_rim`), then an obstacle where ``high`` or at the foot
    of a ``steep`` plane (:func:`on_steep_neighbour` with ``reach``) — the same labels as
    those passes one after another."""
    masks = (high, away, np.asarray(cells, np.uint8).reshape(-1), np.asarray(steep, np.bool_))
    heights = (point_obstacle_height, ground_tolerance, steep_foot_height)
    out = np.empty(len(cell_of_point), np.uint8)
    return _point_verdicts(
        out, points, local_origin, cell_of_point, planes, reach, masks, heights, True, True
    )


def between_observed(count: np.ndarray, gap: int = 2) -> np.ndarray:
    """Cells with points, or with points on both sides (left and right, or below and above)
    within ``gap`` cells: the gaps between scan lines, not the unseen land beyond the last one
    (where a cliff may be). One compiled pass, each cell judged as the fused cell masks
    judge a plane cell."""
    return between_observed_kernel(np.ascontiguousarray(count, np.float64), int(max(gap, 0)))


def fuse_cells(
    *,
    pca_labels,
    pca_slope,
    ground,
    variance_obstacle,
    d_h,
    count,
    edge_cells,
    seed,
    min_points,
    max_step,
    max_slope_deg,
    reachability=True,
    bridge_cells: float = 0.0,
    fill_gap_cells: int = 2,
    blind=None,
    footprint=None,
    level=None,
    reached=None,
    gradient=None,
    resolution: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Cell labels of the fused method (before range limits), and the mask of the cells that
    are obstacles only because an edge or a drop marks them (a plane the robot could drive).

    A cell is drivable when its region is a PCA plane (``pca_labels``) no steeper than
    ``max_slope_deg`` (else it is ``steep``), it holds no ``step`` (a variance obstacle
    with a height range over ``max_step``) and no depth edge, and (``reachability``) the robot can
    reach it from a ``seed`` cell through neighbours whose ground differs by at most
    ``max_step``, across unseen gaps up to ``bridge_cells`` wide. Empty cells take their
    region's plane only between observed cells at most ``fill_gap_cells`` apart. ``blind``
    (where given): the unseen cells round the robot, which its scan cannot see (a nod's
    near field, :func:`blind_zone`): the robot stands there, so the reach crosses them,
    each at the ground of the nearest drivable cell (as :func:`bridge_gaps` crosses a gap,
    however wide): regions on either side join where their heights differ by at most
    ``max_step``. They stay unknown. ``footprint`` (a moving robot: :func:`path_footprint`):
    the ground height ``[H, W]`` under the path the robot drove, NaN elsewhere: the robot
    stood there, so its unseen cells are ground at that height, which the reach crosses and
    which seeds it. ``level`` (where given: a number, or ``[H, W]``): the height of the
    ground the robot stands on (or, moving, the nearest stop's): a drivable plane within
    ``max_step`` of it is drivable though the reach did not come to it (ground at the robot's
    level is never an obstacle only for that); ``reached`` (a bool ``[H, W]``, where given)
    receives the reach itself, so that a planner can tell the two apart. ``gradient``
    (where given, ``[H, W, 2]``: each cell's plane's dz/dx and dz/dy; with ``resolution``,
    m a cell): a blind cell takes its nearest drivable cell's plane continued to it, not
    that cell's height, so that a ramp whose foot the nod did not see still meets the
    floor there.
    """
    contiguous = np.ascontiguousarray
    steep, step, any_plane, drivable, crossable = cell_verdict_masks(
        contiguous(pca_labels),
        contiguous(pca_slope, np.float64),
        contiguous(ground, np.float64),
        contiguous(variance_obstacle, np.bool_),
        contiguous(d_h, np.float64),
        contiguous(count, np.float64),
        contiguous(edge_cells, np.bool_),
        # a PCA plane the robot may be on: a gap between scan lines keeps its region's plane
        # (between_observed, judged for the plane cells alone)
        int(max(fill_gap_cells, 0)),
        float(min_points),
        float(max_step),
        float(max_slope_deg),
        Code.DRIVABLE,
        Code.UNKNOWN,
    )
    if reachability:
        ground_r, drivable_r = ground, drivable
        if footprint is not None:  # the driven path's unseen cells: ground at its level
            driven = np.isfinite(footprint) & ~drivable & (count <= 0)
            if driven.any():
                ground_r = np.where(driven, footprint, ground)
                drivable_r = drivable | driven
                seed = seed | driven
        if blind is not None and (blind & ~drivable_r).any():
            depth = blind_depth_cells(blind)
            near = nearest_within(drivable_r, blind & ~drivable_r, depth)
            ground_r = np.ascontiguousarray(ground_r, np.float64)
            if gradient is None:
                ground_r, drivable_r = bridged_ground_kernel(
                    ground_r, np.ascontiguousarray(drivable_r), near
                )
            else:
                ground_r, drivable_r = continued_ground_kernel(
                    ground_r,
                    np.ascontiguousarray(gradient, np.float64),
                    np.ascontiguousarray(drivable_r),
                    near,
                    float(resolution),
                )
        # reachable from a seed, across unseen gaps up to bridge_cells wide
        reach = bridge_gaps(
            ground_r, drivable_r, crossable, seed, max_step=max_step, max_cells=bridge_cells
        )
        reach &= drivable
    else:
        reach = drivable
    if reached is not None:
        reached[...] = reach
    codes = _CELL_CODES
    # a plane steeper than the robot's limit, a step, an edge or an unreachable plane is an
    # obstacle (where observed); the cells that are obstacles only for an edge or drop mark
    # in them have their ground readings away from the marks judged one by one
    # (:func:`ground_away_from_rim`)
    # unreached, but flat ground at the robot's level: drivable (decided in the kernel's
    # pass, with the level one number or a cell's own)
    at_level = np.atleast_2d(np.nan if level is None else np.asarray(level, np.float64))
    return cell_verdict_labels(
        contiguous(pca_labels),
        contiguous(count, np.float64),
        contiguous(edge_cells, np.bool_),
        steep,
        step,
        any_plane,
        drivable,
        contiguous(reach, np.bool_),
        float(min_points),
        codes,
        contiguous(ground, np.float64),
        contiguous(at_level),
        float(max_step) if reachability else -1.0,
    )


BLIND_SECTORS = 72  # 5 deg each (ours): the near field's edge, direction by direction


def blind_zone(spec, count: np.ndarray, sensor_xy) -> np.ndarray:
    """The unseen cells round the sensor nearer than the first observed cell in their
    direction (5 deg sectors), and one cell more: the near field a nod does not see (the
    URG-04LX's lowest scan line meets the floor 0.7-1.2 m out, a straight line, farther to
    the sides), where the robot itself stands. A sector with no observed cell (behind the
    robot) reaches as far as the farthest sector that has one."""
    xs, ys = spec.axis_centers()
    dx, dy = xs[None, :] - sensor_xy[0], ys[:, None] - sensor_xy[1]
    dist = np.hypot(dx, dy)
    sector = ((np.arctan2(dy, dx) + np.pi) / (2 * np.pi) * BLIND_SECTORS).astype(np.int64)
    sector = np.minimum(sector, BLIND_SECTORS - 1)
    seen = count > 0
    if not seen.any():
        return np.zeros(spec.shape, bool)
    first = np.full(BLIND_SECTORS, np.inf)
    np.minimum.at(first, sector[seen], dist[seen])
    first[~np.isfinite(first)] = first[np.isfinite(first)].max()
    return ~seen & (dist <= first[sector] + spec.resolution)


def robot_level(spec, stops: np.ndarray, sensor_height: float | None):
    """The height of the ground the robot stands on: one number for a robot that stood, each
    cell's nearest stop's ``[H, W]`` for one that moved (its sensor ``sensor_height`` above
    it); None where the sensor's height is unknown."""
    if sensor_height is None:
        return None
    if len(stops) == 1:
        return float(stops[0, 2] - sensor_height)
    xs, ys = spec.axis_centers()
    best = np.full(spec.shape, np.inf)
    out = np.empty(spec.shape)
    for stop in stops:
        d2 = (xs[None, :] - stop[0]) ** 2 + (ys[:, None] - stop[1]) ** 2
        nearer = d2 < best
        best[nearer], out[nearer] = d2[nearer], stop[2] - sensor_height
    return out


def path_footprint(spec, stops: np.ndarray, sensor_height: float, radius: float) -> np.ndarray:
    """The ground under a moving robot's path ``[H, W]``: the cells within ``radius`` of a
    stop (and of the straight line to the next one, sampled a cell apart), at the height of
    the ground the robot stood on there (its sensor ``sensor_height`` above it); NaN
    elsewhere."""
    out = np.full(spec.shape, np.nan)
    step = spec.resolution
    for a, b in zip(stops, np.vstack([stops[1:], stops[-1:]])):
        n = max(int(np.ceil(np.hypot(*(b[:2] - a[:2])) / step)), 1)
        for t in np.linspace(0.0, 1.0, n + 1):
            at = a + t * (b - a)
            cells = cells_within(spec, at[:2], radius)
            out[cells & np.isnan(out)] = at[2] - sensor_height
    return out


def blind_depth_cells(blind: np.ndarray) -> float:
    """How far a blind cell may look for the ground it takes: the zone's own extent (its
    bounding box's longer side, cells), so that its middle reaches either side."""
    rows, cols = np.nonzero(blind)
    return float(max(np.ptp(rows), np.ptp(cols)) + 1) if rows.size else 0.0


class Fused:
    """``--method fused`` (the default): all three classifiers and the robot's own limits."""

    name = "fused"
    description = "all three and the robot's own limits (default)"

    def stages(self, config) -> dict[str, dict]:
        f = config.fused
        wanted = {"variance": {"trimmed": False}, "pca": {}}
        if f.depth_edges:
            wanted["depth"] = {"drops": f.drop_detection}
        return wanted

    def decide(self, features, config):
        r, g = config.robot, features.grid
        spec, st = g.spec, g.stats
        pca, var = features.pca, features.variance
        res, ground = pca.result, pca.ground
        sensor = features.sensor
        # a moving robot: every stop along its path seeds, and its near field is unseen
        stops = features.path if features.path is not None else sensor[None, :]
        seed = np.zeros(spec.shape, np.bool_)
        footprint = None
        blind = np.zeros(spec.shape, np.bool_) if config.fused.blind_zone else None
        for stop in stops:
            near_stop = cells_within(spec, stop[:2], r.seed_radius)
            if features.sensor_height is not None:  # only ground at the robot's level seeds
                near = np.flatnonzero(near_stop)  # a few cells: judged alone, not the grid
                with np.errstate(invalid="ignore"):
                    level = np.abs(ground.reshape(-1)[near] - (stop[2] - features.sensor_height))
                near_stop.reshape(-1)[near] = level <= r.max_step
            seed |= near_stop
            if blind is not None:
                blind |= blind_zone(spec, st.count, stop[:2])
        if features.path is not None and features.sensor_height is not None:
            footprint = path_footprint(spec, stops, features.sensor_height, r.footprint_radius)
        reached = np.zeros(spec.shape, np.bool_)
        edge_cells = (
            edge_counts(features, with_drops=False) > 0
            if features.depth is not None
            else np.zeros(spec.shape, np.bool_)  # no depth stage (the lidar profile): none
        )
        fuse = functools.partial(
            fuse_cells,
            pca_labels=res.labels,
            pca_slope=res.slope_deg,
            ground=ground,
            variance_obstacle=var.labels == Code.OBSTACLE,
            d_h=var.height_range,
            count=st.count,
            seed=seed,
            min_points=config.grid.min_points,
            max_step=r.max_step,
            max_slope_deg=r.max_slope_deg,
            reachability=config.fused.reachability,
            bridge_cells=config.fused.bridge_gap_cells,
            fill_gap_cells=config.fused.fill_gap_cells,
            blind=blind,
            footprint=footprint,
            level=robot_level(spec, stops, features.sensor_height),
            reached=reached,
            gradient=res.plane[..., :2],
            resolution=spec.resolution,
        )
        drops = None if features.depth is None else features.depth.drops
        if drops is not None and len(drops) and features.path is None:
            edge_cells = edge_cells | (spec.cells_on_segments(drops) > 0)
        elif drops is not None and len(drops):
            # a drop's segment marks the cells the ground ends in; for a moving robot, a cell
            # along it that the robot reaches without it is ground that did not end (the
            # floor in a post's shadow, seen from elsewhere along the path): marked only where
            # unreached. A standing robot sees no shadow from elsewhere: its segments stand
            # (refuted so, the random arenas' edge recall fell: 10th percentile 0.904 -> 0.874)
            fuse(edge_cells=edge_cells)
            edge_cells = edge_cells | ((spec.cells_on_segments(drops) > 0) & ~reached)
        cells, edge_only = fuse(edge_cells=edge_cells)
        # points more than a step above the reachable ground nearby (a post top too small
        # for a plane, a box) make their cell an obstacle
        lo, points = st.local_origin, features.points
        planes = PointPlanes.of_pca(
            res,
            cells == Code.DRIVABLE,
            st.cell,
            config.fused.ground_reference_cells,
            occupied=st.count > 0,  # the cells the points fell in, without a pass over them
            spec=spec,
            local_origin=st.local_origin,
        )
        # a high point is in the grid: its cell an obstacle (marked in the same pass)
        high = points_above_ground(
            points, lo, st.cell, planes, r.max_step, mark=(cells, Code.OBSTACLE)
        )
        # the reachable cells, the out-of-range ones marked, and the steep surfaces (a post's
        # side, a drop's wall: steeper than the robot's limit, not a step), in one pass
        reach, steep = final_cells_kernel(
            cells,
            np.ascontiguousarray(g.out_of_range),
            np.ascontiguousarray(res.slope_deg, np.float64),
            np.ascontiguousarray(st.count, np.float64),
            np.ascontiguousarray(var.height_range, np.float64),
            float(r.max_slope_deg),
            float(r.max_step),
            Code.DRIVABLE,
            Code.OUT_OF_RANGE,
        )
        away = np.zeros(st.cell.shape[0], bool)
        rims = None  # where the depth stage places edges: made once, read twice
        if features.depth is not None and config.fused.rim_width > 0:
            rims = rim_marks(features.depth, points, st.cell, config.fused.rim_width)
            away = ground_away_from_rim(
                points,
                lo,
                spec,
                st.cell,
                planes,
                reach,
                edge_only & (cells == Code.OBSTACLE),
                features.depth,
                rim_width=config.fused.rim_width,
                tolerance=config.fused.point_obstacle_height,
                rims=rims,
            )
        # each reading: its cell's label, refined against the planes, the ground away from
        # a rim drivable, the foot of a steep plane and the readings high above the ground
        # obstacles (refine_points, ground_away_from_rim, on_steep_neighbour in one pass)
        labels = point_verdicts(
            cells,
            points,
            lo,
            st.cell,
            planes,
            reach,
            steep,
            high,
            away,
            point_obstacle_height=config.fused.point_obstacle_height,
            ground_tolerance=config.fused.ground_tolerance,
            steep_foot_height=config.fused.steep_foot_height,
        )
        marks = np.zeros(st.cell.shape[0], bool)
        if features.depth is not None:
            marks = (st.cell >= 0) & features.depth.obstacle & ~away
            labels[marks] = Code.OBSTACLE
        if config.fused.floor_clearance > 0:
            # the floor beside an obstacle in the obstacle's own cell, reading by reading
            beside = floor_beside_obstacles(
                points,
                lo,
                st.cell,
                planes,
                reach,
                cells,
                edge_only,
                labels,
                marks,
                rims,
                res.slope_deg > r.max_slope_deg,
                clearance=config.fused.floor_clearance,
                tolerance=config.fused.floor_tolerance,
            )
            labels[beside] = Code.DRIVABLE
        # 1 where the robot can get (the reach), 0 elsewhere: a drivable cell with 0 is flat
        # ground at its level that it found no way to
        return cells, labels, {"reached": reached.astype(np.float32)}

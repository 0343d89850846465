"""The fused default (beyond the thesis): hierarchical PCA for the ground planes, the robot's
own limits (``max_step``, ``max_slope_deg``) for what it can reach, height variance for
steps inside a cell, depth-image edges and drops for cliffs, and a per-reading refinement
against the cell's ground plane.

This module owns the fused method's decisions: reachability, the gap rules, the cell
verdicts and the per-point refinement.
"""

from __future__ import annotations

import numpy as np

from ..labels import Label
from ._fused_kernels import (
    closest_ground_kernel,
    flood_kernel,
    nearest_within_kernel,
    planes_at_points_kernel,
)
from .pca import plane_coefficients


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


def nearest_within(known: np.ndarray, query: np.ndarray, max_cells: float) -> np.ndarray:
    """Flat index of the nearest ``known`` cell (Euclidean distance between cell centres at
    most ``max_cells``) for each ``query`` cell, -1 elsewhere. Of equally near cells the
    first in row-major scan order wins."""
    return nearest_within_kernel(
        np.ascontiguousarray(known), np.ascontiguousarray(query), float(max_cells)
    )


def planes_at_points(a, b, c, cell, x, y) -> np.ndarray:
    """``a[cell] x + b[cell] y + c[cell]`` per point (NaN where ``cell`` is -1)."""
    f64 = lambda v: np.ascontiguousarray(v, np.float64).reshape(-1)  # noqa: E731
    return planes_at_points_kernel(
        f64(a), f64(b), f64(c), np.ascontiguousarray(cell, np.int64), f64(x), f64(y)
    )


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
    near = nearest_within(drivable, unseen & ~drivable, max_cells / 2 + 0.5)
    bridge = (near >= 0).reshape(ground.shape) & ~drivable
    filled = np.where(
        drivable,
        ground,
        np.where(bridge, ground.reshape(-1)[np.maximum(near, 0)].reshape(ground.shape), np.nan),
    )
    reach = reachable_ground(filled, drivable | bridge, seed, max_step=max_step)
    return reach & drivable


def nearest_ground_at_points(
    reach: np.ndarray,
    normal: np.ndarray,
    centroid: np.ndarray,
    cell_of_point: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    max_cells: float,
) -> np.ndarray:
    """For each point, the height at its (x, y) of the plane of the nearest reachable cell
    (its own, where its cell is reachable), or NaN beyond ``max_cells`` or outside the grid."""
    out = np.full(x.shape, np.nan)
    if not reach.any():
        return out
    query = np.zeros(reach.size, bool)
    query[cell_of_point[cell_of_point >= 0]] = True
    nearest = nearest_within(reach, query.reshape(reach.shape), max_cells)
    a, b, c = plane_coefficients(normal, centroid)
    return planes_at_points(a, b, c, np.where(cell_of_point >= 0, nearest[cell_of_point], -1), x, y)


def closest_ground_at_points(
    reach: np.ndarray,
    normal: np.ndarray,
    centroid: np.ndarray,
    cell_of_point: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    nearest: np.ndarray,
) -> np.ndarray:
    """For each point of a cell that is not reachable, of the planes of the reachable cells
    among its cell's 8 neighbours (and of the nearest reachable cell, ``nearest``), the height
    closest to the point's z: a sidewalk point beside the road is judged against the
    sidewalk, not the road. Points of reachable cells keep ``nearest`` (their own plane)."""
    f64 = lambda v: np.ascontiguousarray(v, np.float64)  # noqa: E731
    return closest_ground_kernel(
        np.ascontiguousarray(reach),
        f64(normal),
        f64(centroid),
        np.ascontiguousarray(cell_of_point, np.int64),
        f64(x),
        f64(y),
        f64(z),
        np.array(nearest, np.float64),
    )


def between_observed(count: np.ndarray, gap: int = 2) -> np.ndarray:
    """Cells with points, or with points on both sides (left and right, or below and above)
    within ``gap`` cells: the gaps between scan lines, not the unseen land beyond the last one
    (where a cliff may be)."""
    seen = count > 0
    h, w = seen.shape
    gap = int(min(gap, max(h, w)))  # farther than the grid is no farther

    def any_shift(axis: int, direction: int) -> np.ndarray:
        out = np.zeros_like(seen)
        for k in range(1, gap + 1):
            if k >= seen.shape[axis]:
                break
            shifted = np.zeros_like(seen)
            if axis == 1 and direction > 0:
                shifted[:, :-k] = seen[:, k:]
            elif axis == 1:
                shifted[:, k:] = seen[:, :-k]
            elif direction > 0:
                shifted[:-k, :] = seen[k:, :]
            else:
                shifted[k:, :] = seen[:-k, :]
            out |= shifted
        return out

    return seen | (any_shift(1, 1) & any_shift(1, -1)) | (any_shift(0, 1) & any_shift(0, -1))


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
) -> np.ndarray:
    """Cell labels of the fused method (before range limits).

    A cell is drivable when its region is a PCA plane (``pca_labels``) no steeper than
    ``max_slope_deg`` (``is_steep``), it holds no step (``has_step``: variance obstacle with
    a height range over ``max_step``) and no depth edge, and (``reachability``) the robot can
    reach it from a ``seed`` cell through neighbours whose ground differs by at most
    ``max_step``, across unseen gaps up to ``bridge_cells`` wide. Empty cells take their
    region's plane only between observed cells at most ``fill_gap_cells`` apart.
    """
    labels = np.full(pca_labels.shape, Label.UNKNOWN, np.uint8)
    with np.errstate(invalid="ignore"):
        is_steep = pca_slope > max_slope_deg
        has_step = variance_obstacle & (d_h > max_step)
    # a PCA plane the robot may be on (a gap between scan lines keeps its region's plane) ...
    any_plane = (
        (pca_labels == Label.DRIVABLE)
        & np.isfinite(ground)
        & between_observed(count, fill_gap_cells)
    )
    # ... and one it can drive: a plane steeper than the robot's limit is an obstacle
    plane = any_plane & ~is_steep
    drivable = plane & ~has_step & ~edge_cells
    if reachability:
        unseen = (count == 0) & (pca_labels == Label.UNKNOWN)
        reach = bridge_gaps(
            ground,
            drivable,
            unseen | (count < min_points) & ~edge_cells,
            seed,
            max_step=max_step,
            max_cells=bridge_cells,
        )
        unreachable = drivable & ~reach
    else:
        reach, unreachable = drivable, np.zeros_like(drivable)
    labels[reach] = Label.DRIVABLE
    obstacle = (
        (pca_labels == Label.OBSTACLE)
        | (any_plane & is_steep)
        | has_step
        | edge_cells
        | unreachable
    )
    obstacle &= (count >= min_points) | (pca_labels != Label.UNKNOWN) | edge_cells
    labels[obstacle] = Label.OBSTACLE
    return labels


def refine_points(
    point_labels: np.ndarray,
    z: np.ndarray,
    ground_at_point: np.ndarray,
    nb_ground_at_point: np.ndarray,
    *,
    point_obstacle_height: float,
    ground_tolerance: float,
) -> np.ndarray:
    """Per-reading refinement: a reading in a drivable cell more than
    ``point_obstacle_height`` above its plane is an obstacle; a reading in an obstacle (or
    unknown) cell within ``ground_tolerance`` of the neighbours' plane is drivable."""
    out = point_labels.copy()
    with np.errstate(invalid="ignore"):
        above = (point_labels == Label.DRIVABLE) & (z - ground_at_point > point_obstacle_height)
        on_ground = ((point_labels == Label.OBSTACLE) | (point_labels == Label.UNKNOWN)) & (
            np.abs(z - nb_ground_at_point) <= ground_tolerance
        )
    out[above] = Label.OBSTACLE
    out[on_ground] = Label.DRIVABLE
    return out


class Fused:
    """``--method fused`` (the default): all three classifiers and the robot's own limits."""

    name = "fused"
    description = "all three and the robot's own limits (default)"

    def stages(self, config) -> tuple[str, ...]:
        f = config.fused
        return (
            ("variance", "pca")
            + (("depth",) if f.depth_edges else ())
            + (("drops",) if f.depth_edges and f.drop_detection else ())
        )

    def decide(self, features, config):
        from . import edge_counts, point_labels_from_cells

        r, g = config.robot, features.grid
        spec, st = g.spec, g.stats
        cx, cy = g.centres
        pca, var = features.pca, features.variance
        res, ground = pca.result, pca.ground
        sensor = features.sensor
        seed = np.hypot(cx - sensor[0], cy - sensor[1]) <= r.seed_radius
        if features.sensor_height is not None:  # only ground at the robot's level seeds
            with np.errstate(invalid="ignore"):
                seed &= np.abs(ground - (sensor[2] - features.sensor_height)) <= r.max_step
        cells = fuse_cells(
            pca_labels=res.labels,
            pca_slope=res.slope_deg,
            ground=ground,
            variance_obstacle=var.labels == Label.OBSTACLE,
            d_h=var.height_range,
            count=st.count,
            edge_cells=edge_counts(features, with_drops=True) > 0,
            seed=seed,
            min_points=config.grid.min_points,
            max_step=r.max_step,
            max_slope_deg=r.max_slope_deg,
            reachability=config.fused.reachability,
            bridge_cells=config.fused.bridge_gap_cells,
            fill_gap_cells=config.fused.fill_gap_cells,
        )
        # points more than a step above the reachable ground nearby (a post top too small
        # for a plane, a box) make their cell an obstacle
        lo = st.local_origin
        points = features.points
        px, py, pz = points[:, 0] - lo[0], points[:, 1] - lo[1], points[:, 2] - lo[2]
        reach = cells == Label.DRIVABLE
        nearest = nearest_ground_at_points(
            reach, res.normal, res.centroid, st.cell, px, py, config.fused.ground_reference_cells
        )
        with np.errstate(invalid="ignore"):
            high = (st.cell >= 0) & (pz - nearest > r.max_step)
        cells.reshape(-1)[np.bincount(st.cell[high], minlength=spec.n_cells) > 0] = Label.OBSTACLE
        own = planes_at_points(*plane_coefficients(res.normal, res.centroid), st.cell, px, py)
        reach = (cells == Label.DRIVABLE) & ~g.out_of_range
        closest = closest_ground_at_points(
            reach, res.normal, res.centroid, st.cell, px, py, pz, nearest
        )
        del px, py, pz, nearest  # three floats a point: free them before the labels
        cells[g.out_of_range] = Label.OUT_OF_RANGE
        labels = point_labels_from_cells(cells, features)
        ok = st.cell >= 0
        refined = refine_points(
            labels,
            points[:, 2],
            own + lo[2],
            closest + lo[2],
            point_obstacle_height=config.fused.point_obstacle_height,
            ground_tolerance=config.fused.ground_tolerance,
        )
        labels = np.where(ok, refined, labels)
        labels[high] = Label.OBSTACLE
        if features.depth is not None:
            labels[ok & features.depth.obstacle] = Label.OBSTACLE
        return cells, labels

"""The fused default (beyond the thesis): hierarchical PCA for the ground planes, the robot's
own limits (``max_step``, ``max_slope_deg``) for what it can reach, height variance for
steps inside a cell, depth-image edges and drops for cliffs, and a per-reading refinement
against the cell's ground plane."""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .._kernels import closest_ground_kernel, flood, nearest_within, planes_at_points
from ..labels import Label


def plane_height(normal: np.ndarray, centroid: np.ndarray, x: np.ndarray, y: np.ndarray):
    """Height of the plane through ``centroid`` with ``normal`` at (x, y) (all broadcast)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return centroid[..., 2] - (normal[..., 0] * (x - centroid[..., 0])
                                   + normal[..., 1] * (y - centroid[..., 1])) / normal[..., 2]


def reachable_ground(ground: np.ndarray, drivable: np.ndarray, seed: np.ndarray, *,
                     max_step: float) -> np.ndarray:
    """Cells reachable from ``seed`` cells through 4-neighbours of ``drivable`` cells whose
    ground heights differ by at most ``max_step`` (no seed: the largest such region)."""
    compiled = flood(ground, drivable, seed, max_step)
    if compiled is not None:
        return compiled
    h, w = ground.shape
    ids = np.arange(h * w).reshape(h, w)
    rows, cols = [], []
    for a, b, ga, gb in (
        (ids[:, :-1], ids[:, 1:], ground[:, :-1], ground[:, 1:]),
        (ids[:-1, :], ids[1:, :], ground[:-1, :], ground[1:, :]),
    ):
        da, db = drivable.reshape(-1)[a], drivable.reshape(-1)[b]
        with np.errstate(invalid="ignore"):
            ok = da & db & (np.abs(ga - gb) <= max_step)
        rows.append(a[ok]); cols.append(b[ok])
    r = np.concatenate(rows); c = np.concatenate(cols)
    graph = coo_matrix((np.ones(r.size, np.int8), (r, c)), shape=(h * w, h * w))
    _, comp = connected_components(graph, directed=False)
    seed_flat = (seed & drivable).reshape(-1)
    if not seed_flat.any():
        # no seed: the largest connected ground is the robot's
        sizes = np.bincount(comp[drivable.reshape(-1)])
        if sizes.size == 0:
            return np.zeros_like(drivable)
        keep = np.array([np.argmax(sizes)])
    else:
        keep = np.unique(comp[seed_flat])
    return (np.isin(comp, keep) & drivable.reshape(-1)).reshape(h, w)


def bridge_gaps(ground: np.ndarray, drivable: np.ndarray, unseen: np.ndarray, seed: np.ndarray,
                *, max_step: float, max_cells: float) -> np.ndarray:
    """Reachable ground when the robot may also cross gaps of unseen cells (the sparse rings
    of a LiDAR far away), up to ``max_cells`` wide: each unseen cell takes the ground height
    of the nearest drivable cell, so two regions joined across a gap stay apart exactly when
    their heights differ by more than ``max_step``. One distance transform, one labelling."""
    if max_cells <= 0:
        return reachable_ground(ground, drivable, seed, max_step=max_step)
    radius = max_cells / 2 + 0.5
    near = nearest_within(drivable, unseen & ~drivable, radius)
    if near is not None:
        bridge = (near >= 0).reshape(ground.shape) & ~drivable
        filled = np.where(drivable, ground,
                          np.where(bridge, ground.reshape(-1)[np.maximum(near, 0)].reshape(ground.shape),
                                   np.nan))
    else:
        dist, (ri, ci) = ndimage.distance_transform_edt(~drivable, return_indices=True)
        bridge = unseen & ~drivable & (dist <= radius)
        filled = np.where(drivable, ground, np.where(bridge, ground[ri, ci], np.nan))
    reach = reachable_ground(filled, drivable | bridge, seed, max_step=max_step)
    return reach & drivable


def plane_coefficients(normal: np.ndarray, centroid: np.ndarray):
    """Planes as ``z = a x + b y + c`` per cell (three ``[H, W]`` arrays; NaN where none):
    three numbers to look up per point instead of two vectors."""
    with np.errstate(invalid="ignore", divide="ignore"):
        a = -normal[..., 0] / normal[..., 2]
        b = -normal[..., 1] / normal[..., 2]
        c = centroid[..., 2] - a * centroid[..., 0] - b * centroid[..., 1]
    return a, b, c


def nearest_ground_at_points(reach: np.ndarray, normal: np.ndarray, centroid: np.ndarray,
                             cell_of_point: np.ndarray, x: np.ndarray, y: np.ndarray,
                             max_cells: float) -> np.ndarray:
    """For each point, the height at its (x, y) of the plane of the nearest reachable cell
    (its own, where its cell is reachable), or NaN beyond ``max_cells`` or outside the grid."""
    out = np.full(x.shape, np.nan)
    if not reach.any():
        return out
    query = np.zeros(reach.size, bool)
    query[cell_of_point[cell_of_point >= 0]] = True
    nearest = nearest_within(reach, query.reshape(reach.shape), max_cells)
    if nearest is None:
        dist, (ri, ci) = ndimage.distance_transform_edt(~reach, return_indices=True)
        nearest = np.where(dist <= max_cells, ri * reach.shape[1] + ci, -1).reshape(-1)
    a, b, c = plane_coefficients(normal, centroid)
    return planes_at_points(a, b, c, np.where(cell_of_point >= 0, nearest[cell_of_point], -1), x, y)


def closest_ground_at_points(reach: np.ndarray, normal: np.ndarray, centroid: np.ndarray,
                             cell_of_point: np.ndarray, x: np.ndarray, y: np.ndarray,
                             z: np.ndarray, nearest: np.ndarray) -> np.ndarray:
    """For each point of a cell that is not reachable, of the planes of the reachable cells
    among its cell's 8 neighbours (and of the nearest reachable cell, ``nearest``), the height
    closest to the point's z: a sidewalk point beside the road is judged against the
    sidewalk, not the road. Points of reachable cells keep ``nearest`` (their own plane)."""
    compiled = closest_ground_kernel(reach, normal, centroid, cell_of_point, x, y, z, nearest)
    if compiled is not None:
        return compiled
    h, w = reach.shape
    best = nearest.copy()
    ok = cell_of_point >= 0
    ok[ok] = ~reach.reshape(-1)[cell_of_point[ok]]
    r0, c0 = np.divmod(np.where(ok, cell_of_point, 0), w)
    flat_n, flat_c, flat_r = normal.reshape(-1, 3), centroid.reshape(-1, 3), reach.reshape(-1)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            rr, cc = r0 + dr, c0 + dc
            inside = ok & (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
            nb = np.where(inside, rr * w + cc, 0)
            use = inside & flat_r[nb]
            if not use.any():
                continue
            idx = np.flatnonzero(use)
            hgt = plane_height(flat_n[nb[idx]], flat_c[nb[idx]], x[idx], y[idx])
            with np.errstate(invalid="ignore"):
                closer = ~(np.abs(z[idx] - best[idx]) <= np.abs(z[idx] - hgt))
            best[idx[closer]] = hgt[closer]
    return best


def between_observed(count: np.ndarray, gap: int = 2) -> np.ndarray:
    """Cells with points, or with points on both sides (left and right, or below and above)
    within ``gap`` cells: the gaps between scan lines, not the unseen land beyond the last one
    (where a cliff may be)."""
    seen = count > 0

    def any_shift(axis: int, direction: int) -> np.ndarray:
        out = np.zeros_like(seen)
        for k in range(1, gap + 1):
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


def fill_from_nearest(values: np.ndarray, known: np.ndarray, max_cells: float) -> np.ndarray:
    """Each cell takes the value of the nearest ``known`` cell within ``max_cells`` (else NaN)."""
    if not known.any():
        return np.full(values.shape, np.nan)
    dist, (ri, ci) = ndimage.distance_transform_edt(~known, return_indices=True)
    return np.where(dist <= max_cells, values[ri, ci], np.nan)


def fuse_cells(*, pca_labels, pca_slope, ground, variance_obstacle, d_h, count, edge_cells,
               seed, min_points, max_step, max_slope_deg, reachability=True,
               bridge_cells: float = 0.0, fill_gap_cells: int = 2) -> np.ndarray:
    """Cell labels of the fused method (before range limits)."""
    labels = np.full(pca_labels.shape, Label.UNKNOWN, np.uint8)
    with np.errstate(invalid="ignore"):
        is_steep = pca_slope > max_slope_deg
        has_step = variance_obstacle & (d_h > max_step)
    plane = ((pca_labels == Label.DRIVABLE) & ~is_steep & np.isfinite(ground)
             & between_observed(count, fill_gap_cells))
    drivable = plane & ~has_step & ~edge_cells
    if reachability:
        unseen = (count == 0) & (pca_labels == Label.UNKNOWN)
        reach = bridge_gaps(ground, drivable, unseen | (count < min_points) & ~edge_cells,
                            seed, max_step=max_step, max_cells=bridge_cells)
        unreachable = drivable & ~reach
    else:
        reach, unreachable = drivable, np.zeros_like(drivable)
    labels[reach] = Label.DRIVABLE
    obstacle = ((pca_labels == Label.OBSTACLE) | (plane & is_steep) | has_step | edge_cells
                | unreachable)
    obstacle &= (count >= min_points) | (pca_labels != Label.UNKNOWN) | edge_cells
    labels[obstacle] = Label.OBSTACLE
    return labels


def refine_points(point_labels: np.ndarray, z: np.ndarray, ground_at_point: np.ndarray,
                  nb_ground_at_point: np.ndarray, *, point_obstacle_height: float,
                  ground_tolerance: float) -> np.ndarray:
    """Per-reading refinement: a reading in a drivable cell well above its plane is an
    obstacle; a reading in an obstacle cell on the neighbours' plane is drivable."""
    out = point_labels.copy()
    with np.errstate(invalid="ignore"):
        above = (point_labels == Label.DRIVABLE) & (z - ground_at_point > point_obstacle_height)
        on_ground = (((point_labels == Label.OBSTACLE) | (point_labels == Label.UNKNOWN))
                     & (np.abs(z - nb_ground_at_point) <= ground_tolerance))
    out[above] = Label.OBSTACLE
    out[on_ground] = Label.DRIVABLE
    return out

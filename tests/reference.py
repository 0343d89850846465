"""Reference implementations in plain numpy/scipy of the compiled kernels, for the tests
only. Each test states how exactly the kernel must agree with its reference."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from drivable.grid import N, mean_and_covariance, region_moments
from drivable.labels import Label


def assemble(ranges, beam_angles, rot, trans, limits):
    """Points and reading indices of the readings in ``(limits[0], limits[1]]``."""
    with np.errstate(invalid="ignore"):
        valid = (ranges > limits[0]) & (ranges <= limits[1]) & np.isfinite(ranges)
    n_beams = ranges.shape[1]
    index = np.flatnonzero(valid)
    scan, beam = np.divmod(index, n_beams)
    d = ranges.reshape(-1)[index].astype(np.float64)
    dc, ds = d * np.cos(beam_angles)[beam], d * np.sin(beam_angles)[beam]
    points = np.stack(
        [rot[scan, k, 0] * dc + rot[scan, k, 1] * ds + trans[scan, k] for k in range(3)], axis=1
    )
    return points, index


def cell_moments(points, spec, local_origin):
    """Per-cell count, sums and products (``[H, W, 10]``), z min/max, cell of each point."""
    row, col, inside = spec.cell_index(points[:, :2])
    cell = np.where(inside, row * spec.shape[1] + col, -1)
    p = points[inside] - local_origin
    idx = cell[inside]
    x, y, z = p.T
    weights = (None, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z)
    moments = np.stack([np.bincount(idx, weights=w, minlength=spec.n_cells) for w in weights], 1)
    z_min = np.full(spec.n_cells, np.inf)
    z_max = np.full(spec.n_cells, -np.inf)
    np.minimum.at(z_min, idx, z)
    np.maximum.at(z_max, idx, z)
    return moments.reshape(*spec.shape, 10), z_min, z_max, cell


def plane_fit(cov, line_ratio=1e-3):
    """LAPACK's eigh in place of the kernel's Jacobi (eqs. 3.16-3.18)."""
    r = cov.shape[0]
    u, slope, normal = np.full(r, np.nan), np.full(r, np.nan), np.full((r, 3), np.nan)
    ok = np.isfinite(cov).all(axis=(1, 2))
    vals, vecs = np.linalg.eigh(cov[ok])
    k = np.argmax(np.abs(vecs[:, 2, :]), axis=1)
    rows = np.arange(k.size)
    uu = np.maximum(vals[rows, k], 0.0)
    nrm = vecs[rows, :, k]
    line = vals[:, 1] <= line_ratio * vals[:, 2]
    e = vecs[:, :, 2]
    across = np.array([0.0, 0.0, 1.0]) - e[:, 2:3] * e
    length = np.linalg.norm(across, axis=1)
    use = line & (length > 1e-9)
    nrm[use] = across[use] / length[use, None]
    uu[use] = np.maximum(vals[use, 1], 0.0)
    nrm *= np.where(nrm[:, 2] < 0, -1.0, 1.0)[:, None]
    u[ok], normal[ok] = uu, nrm
    slope[ok] = np.degrees(np.arccos(np.clip(np.abs(nrm[:, 2]), 0.0, 1.0)))
    return u, slope, normal


def paint_rectangles(rects, shape):
    """Index of the disjoint rectangle covering each cell, -1 for none."""
    out = np.full(shape, -1, np.int64)
    for i, (r0, c0, r1, c1) in enumerate(rects):
        out[r0:r1, c0:c1] = i
    return out


def hierarchical_pca(
    sat,
    shape,
    *,
    unevenness_threshold,
    max_slope_deg,
    macro_cells,
    min_points,
    cell_min_points=3,
    rough_cells=None,
):
    """The thesis' recursivePCA breadth-first, a whole level of regions per array operation.
    Returns labels, unevenness, normal and centroid per cell."""
    from drivable.classifiers.pca import macro_regions

    h, w = shape
    rough_sat = None
    if rough_cells is not None:
        rough_sat = np.zeros((h + 1, w + 1))
        rough_sat[1:, 1:] = np.cumsum(np.cumsum(rough_cells.astype(np.float64), 0), 1)
    regions = macro_regions(shape, macro_cells)
    decided = []
    while regions.size:
        m = region_moments(sat, *regions.T)
        n = m[N]
        mean, cov = mean_and_covariance(m)
        u, slope, nrm = plane_fit(cov)
        single = (regions[:, 2] - regions[:, 0] == 1) & (regions[:, 3] - regions[:, 1] == 1)
        has_points = n >= min_points
        flat = has_points & (u < unevenness_threshold)
        if rough_sat is not None:
            r0, c0, r1, c1 = regions.T
            steps = rough_sat[r1, c1] - rough_sat[r0, c1] - rough_sat[r1, c0] + rough_sat[r0, c0]
            flat &= ~((steps > 0) & ~single)
        plane = flat & ~(slope >= max_slope_deg)
        obstacle = single & ~plane & (n >= cell_min_points)
        keep = plane | obstacle
        lab = np.where(plane, Label.DRIVABLE, Label.OBSTACLE).astype(np.uint8)
        decided.append((regions[keep], lab[keep], u[keep], nrm[keep], mean[keep]))
        split = regions[~(plane | single | ~has_points)]
        rs, cs = split[:, 2] - split[:, 0], split[:, 3] - split[:, 1]
        by_rows = rs >= cs
        first, second = split.copy(), split.copy()
        first[by_rows, 2] = second[by_rows, 0] = split[by_rows, 0] + rs[by_rows] // 2
        first[~by_rows, 3] = second[~by_rows, 1] = split[~by_rows, 1] + cs[~by_rows] // 2
        regions = np.concatenate([first, second])
    rects, lab, u, nrm, mean = (np.concatenate(p) for p in zip(*decided))
    rid = paint_rectangles(rects, shape)
    has = rid >= 0
    labels = np.zeros(shape, np.uint8)
    labels[has] = lab[rid[has]]
    unevenness = np.full(shape, np.nan)
    unevenness[has] = u[rid[has]]
    normal = np.full((h, w, 3), np.nan)
    normal[has] = nrm[rid[has]]
    centroid = np.full((h, w, 3), np.nan)
    centroid[has] = mean[rid[has]]
    return labels, unevenness, normal, centroid


def flood(ground, passable, seed, max_step):
    """Reachable cells by scipy's connected components of the step graph."""
    h, w = ground.shape
    ids = np.arange(h * w).reshape(h, w)
    rows, cols = [], []
    for a, b, ga, gb in (
        (ids[:, :-1], ids[:, 1:], ground[:, :-1], ground[:, 1:]),
        (ids[:-1, :], ids[1:, :], ground[:-1, :], ground[1:, :]),
    ):
        with np.errstate(invalid="ignore"):
            ok = passable.reshape(-1)[a] & passable.reshape(-1)[b] & (np.abs(ga - gb) <= max_step)
        rows.append(a[ok])
        cols.append(b[ok])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(r.size, np.int8), (r, c)), shape=(h * w, h * w))
    _, comp = connected_components(graph, directed=False)
    seeds = (seed & passable).reshape(-1)
    if seeds.any():
        keep = np.unique(comp[seeds])
    else:
        sizes = np.bincount(comp[passable.reshape(-1)])
        if sizes.size == 0:
            return np.zeros_like(passable)
        keep = [np.argmax(sizes)]
    return (np.isin(comp, keep) & passable.reshape(-1)).reshape(h, w)


def closest_ground(reach, normal, centroid, cell, x, y, z, nearest):
    """Of the reachable neighbour cells' planes (and ``nearest``), the height closest to z."""
    h, w = reach.shape
    best = nearest.copy()
    for i in range(cell.size):
        c = cell[i]
        if c < 0 or reach.reshape(-1)[c]:
            continue
        r0, c0 = divmod(c, w)
        for rr in range(max(r0 - 1, 0), min(r0 + 2, h)):
            for cc in range(max(c0 - 1, 0), min(c0 + 2, w)):
                if not reach[rr, cc] or normal[rr, cc, 2] == 0:
                    continue
                n, m = normal[rr, cc], centroid[rr, cc]
                # the plane as z = a x + b y + c (eq. 3.15 through the centroid)
                a, b = -n[0] / n[2], -n[1] / n[2]
                hgt = a * x[i] + b * y[i] + (m[2] - a * m[0] - b * m[1])
                if not abs(z[i] - best[i]) <= abs(z[i] - hgt):
                    best[i] = hgt
    return best


def steep_foot(drivable, steep, cell, own, plane_of_cell_at):
    """Readings of drivable cells whose height above their own plane (``own``) is positive
    and whose distance to the plane of a steep 8-neighbour is smaller (``lift`` applied by
    the caller); ``plane_of_cell_at(m, i)`` the height of cell m's plane at reading i."""
    h, w = drivable.shape
    out = np.zeros(cell.size, bool)
    for i in range(cell.size):
        c = cell[i]
        if c < 0 or not drivable.reshape(-1)[c]:
            continue
        r0, c0 = divmod(c, w)
        for rr in range(max(r0 - 1, 0), min(r0 + 2, h)):
            for cc in range(max(c0 - 1, 0), min(c0 + 2, w)):
                if steep[rr, cc] and abs(plane_of_cell_at(rr * w + cc, i)) < abs(own[i]):
                    out[i] = True
    return out


def range_masks(points, sensor, max_range, min_range):
    d = points - sensor
    d2 = d[:, 0] ** 2 + d[:, 1] ** 2
    in_range = d2 <= max_range**2
    use = in_range & (d2 + d[:, 2] ** 2 >= min_range**2)
    if not use.any():
        return in_range, use, None
    xs, ys = points[use, 0], points[use, 1]
    return in_range, use, (xs.min(), ys.min(), xs.max(), ys.max())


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
    """numpy reference of :func:`drivable.classifiers.depth_edges.drops_across_rows` (its
    docstring says what it finds), written with whole-array operations."""
    s, b = valid.shape
    order = np.argsort(-dirs[..., 2], axis=0, kind="stable")  # steepest (most negative) last
    cols = np.arange(b)[None, :]
    p = points[order, cols]
    v = valid[order, cols] & look_mask[order, cols]
    d = dirs[order, cols]
    # [S, B, 3]: per-scan origins [S, 3] indexed by [S, B], or per-beam ones reordered
    o = origins[order, cols] if origins.ndim == 3 else origins[order]
    near_p, near_v = p[1:], v[1:]  # steeper ray
    far_p, far_valid = p[:-1], valid[order, cols][:-1]
    far_d, far_o = d[:-1], o[:-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        t_expected = (near_p[..., 2] - far_o[..., 2]) / far_d[..., 2]
        expect_echo = (far_d[..., 2] < 0) & (t_expected > 0) & (t_expected < echo_share * range_max)
        missing = ~far_valid & expect_echo
        r_near = np.hypot(near_p[..., 0], near_p[..., 1])
        r_far = np.hypot(far_p[..., 0], far_p[..., 1])
        lower = far_valid & (far_p[..., 2] < near_p[..., 2] - max_step) & (r_far > r_near)
        in_range = r_near <= max_range
    edge_sorted = near_v & in_range & (missing | lower)
    out = np.zeros((s, b), bool)
    rows = order[1:]
    out[rows[edge_sorted], np.broadcast_to(cols, rows.shape)[edge_sorted]] = True
    # the ground ends somewhere between the last point on it and where the shallower ray
    # crossed its height: that stretch (at most max_gap long) is the edge's uncertainty
    start = near_p[edge_sorted][:, :2]
    end = far_o[edge_sorted][:, :2] + far_d[edge_sorted][:, :2] * t_expected[edge_sorted][:, None]
    step = end - start
    length = np.linalg.norm(step, axis=1, keepdims=True)
    step = np.where(length > max_gap, step * (max_gap / np.maximum(length, 1e-12)), step)
    segments = np.stack([start, start + np.nan_to_num(step)], axis=1)
    return out, segments


def between_observed(count, gap):
    """Seen cells, or cells with seen ones within ``gap`` on both sides of a row or column:
    shifted copies of the mask, or-ed."""
    seen = count > 0
    h, w = seen.shape

    def within(axis, sign):
        out = np.zeros_like(seen)
        for k in range(1, gap + 1):
            if k >= seen.shape[axis]:
                break
            shifted = np.zeros_like(seen)
            src = [slice(None), slice(None)]
            dst = [slice(None), slice(None)]
            src[axis], dst[axis] = (
                (slice(k, None), slice(None, -k))
                if sign > 0
                else (
                    slice(None, -k),
                    slice(k, None),
                )
            )
            shifted[tuple(dst)] = seen[tuple(src)]
            out |= shifted
        return out

    return seen | (within(1, 1) & within(1, -1)) | (within(0, 1) & within(0, -1))


def moment_variance(moments):
    """``V_H`` from the moments ``[10, H, W]`` by the shifting theorem, numpy."""
    n, sz, szz = moments[0], moments[3], moments[9]
    with np.errstate(invalid="ignore", divide="ignore"):
        v = (szz - sz * sz / n) / (n - 1)
    return np.where(n >= 2, np.maximum(v, 0.0), np.nan)


def plane_layers(normal, centroid):
    with np.errstate(invalid="ignore", divide="ignore"):
        a = -normal[..., 0] / normal[..., 2]
        b = -normal[..., 1] / normal[..., 2]
        c = centroid[..., 2] - a * centroid[..., 0] - b * centroid[..., 1]
    return a, b, c


def ground_heights(normal, centroid, labels, spec, lo):
    xs = spec.origin[0] + (np.arange(spec.shape[1]) + 0.5) * spec.resolution
    ys = spec.origin[1] + (np.arange(spec.shape[0]) + 0.5) * spec.resolution
    cx, cy = np.meshgrid(xs, ys, indexing="xy")
    x, y = cx - lo[0], cy - lo[1]
    with np.errstate(invalid="ignore", divide="ignore"):
        z = (
            centroid[..., 2]
            - (normal[..., 0] * (x - centroid[..., 0]) + normal[..., 1] * (y - centroid[..., 1]))
            / normal[..., 2]
        ) + lo[2]
    return np.where(labels == Label.DRIVABLE, z, np.nan)


def erode_isolated(obstacle):
    """Obstacle cells with an obstacle among their 8 neighbours: a 3 x 3 convolution."""
    from scipy import ndimage

    n = ndimage.convolve(obstacle.astype(np.int32), np.ones((3, 3), np.int32), mode="constant")
    return obstacle & (n - obstacle > 0)


def ground_plane(xyz, picks, voters, max_tan, tolerance, miss, refits):
    """RANSAC's ground plane by LAPACK (det, solve, lstsq), one row of ``picks`` after
    another: the most voted plane so far wins (of as many, the lowest), and its share ``w``
    of the voters stops the draws after ``log(miss) / log(1 - w^3)`` rows (Hartley and
    Zisserman's adaptive count); then least squares over its inliers, again over the fit's
    own up to ``refits`` times while they grow. Returns (status, coef, inliers, rows)."""
    design = np.column_stack([xyz[:, 0], xyz[:, 1], np.ones(len(xyz))])
    n_ok = n_planes = 0
    best, best_coef = -1, None
    needed, t = len(picks), 0
    while t < needed:
        row = picks[t]
        t += 1
        if len(set(row.tolist())) < 3:
            continue
        if not abs(np.linalg.det(design[row])) > 1e-9:
            continue
        n_ok += 1
        coef = np.linalg.solve(design[row], xyz[row, 2])
        if not np.hypot(coef[0], coef[1]) <= max_tan:
            continue
        n_planes += 1
        votes = int((np.abs(design[voters] @ coef - xyz[voters, 2]) < tolerance).sum())
        if votes > best or (votes == best and coef[2] < best_coef[2]):
            best, best_coef = votes, coef
            w3 = (votes / len(voters)) ** 3
            if w3 >= 1.0:
                needed = t
            elif w3 > 0.0:
                needed = min(needed, int(np.ceil(np.log(miss) / np.log(1.0 - w3))))
    if n_ok == 0:
        return 1, None, 0, t
    if n_planes == 0:
        return 2, None, 0, t
    coef, count = best_coef, -1
    for _ in range(refits + 1):
        inliers = np.abs(design @ coef - xyz[:, 2]) < tolerance
        if inliers.sum() <= count:
            break
        count = int(inliers.sum())
        coef, *_ = np.linalg.lstsq(design[inliers], xyz[inliers, 2], rcond=None)
    return 0, coef, count, t


def prefilter_valid(ranges, lo, hi):
    """The 3 x 3 median over each window's valid readings (finite, above ``lo``, at most
    ``hi``; ``mode="nearest"`` edges); of an even count the middle value nearer the reading;
    fewer than 5 valid: the reading is dropped (NaN), as invalid ones stay."""
    r = np.asarray(ranges, np.float64)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(r) & (r > lo) & (r <= hi)
    pad = np.pad(np.where(valid, r, np.nan), 1, mode="edge")
    s, b = r.shape
    win = np.stack([pad[i : i + s, j : j + b] for i in range(3) for j in range(3)])
    count = np.isfinite(win).sum(axis=0)
    ordered = np.sort(win, axis=0)  # NaN last
    low = np.take_along_axis(ordered, np.clip((count - 1) // 2, 0, 8)[None], 0)[0]
    high = np.take_along_axis(ordered, np.clip(count // 2, 0, 8)[None], 0)[0]
    med = np.where(np.abs(low - r) <= np.abs(high - r), low, high)
    return np.where(valid & (count >= 5), med, np.nan).astype(np.float32)

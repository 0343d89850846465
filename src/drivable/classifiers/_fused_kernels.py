"""Compiled kernels of the fused method (numba, cached on disk): the reachability flood,
the nearest known cell within a radius, and the per-point passes: points above the nearest
reachable ground, and the per-reading refinement against the own and the closest reachable
plane. The per-point passes take the points as they are and subtract the grid's local origin
inside, so that no N x 3 temporary is made."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def points_above_kernel(
    points, lo, cell, abc, nearest, max_step, out, cells, code
):  # pragma: no cover - compiled
    """Points more than ``max_step`` above the plane (``abc [H * W, 3]``: z = a x + b y + c)
    of the nearest reachable cell of their cell (``nearest[cell]``, -1: none), into ``out``;
    each such point's cell set to ``code`` in ``cells`` (flat; an empty one: none), in the
    same pass."""
    mark = cells.shape[0] > 0
    for i in range(cell.shape[0]):
        k = cell[i]
        out[i] = False
        if k < 0:
            continue
        m = nearest[k]
        if m < 0:
            continue
        px, py, pz = points[i, 0] - lo[0], points[i, 1] - lo[1], points[i, 2] - lo[2]
        high = pz - (abc[m, 0] * px + abc[m, 1] * py + abc[m, 2]) > max_step
        out[i] = high
        if high and mark:
            cells[k] = code
    return out


@njit(cache=True, nogil=True)
def final_cells_kernel(
    cells, out_of_range, slope, count, d_h, max_slope_deg, max_step, drivable, beyond
):  # pragma: no cover - compiled
    """In one pass over the cells: the reachable ones (``cells == drivable`` and in range),
    the out-of-range ones set to ``beyond`` in ``cells`` (in place), and the steep surfaces
    (a plane steeper than ``max_slope_deg`` in a cell with points whose height range is at
    most ``max_step``: a post's side, a drop's wall, not a step)."""
    h, w = cells.shape
    reach = np.empty((h, w), np.bool_)
    steep = np.empty((h, w), np.bool_)
    for r in range(h):
        for c in range(w):
            oor = out_of_range[r, c]
            reach[r, c] = cells[r, c] == drivable and not oor
            if oor:
                cells[r, c] = beyond
            # NaN compares false, as numpy's comparisons do
            steep[r, c] = slope[r, c] > max_slope_deg and count[r, c] > 0 and d_h[r, c] <= max_step
    return reach, steep


@njit(cache=True, nogil=True)
def neighbour_masks_kernel(
    occupied, reach, region, region_nz, steep, with_steep, out, nearest, abc, corner, res, bounds
):  # pragma: no cover - compiled
    """For each ``occupied`` cell (flat), which of its 3x3 neighbours (bit ``3 (dr + 1) +
    (dc + 1)``, the row-major order of the per-point loops) the per-point pass will read:
    bits 0-8, of a cell not in ``reach``, the reachable neighbours with a plane (``n_z`` of
    its region, ``region_nz[region]``, not 0; no region: NaN, which is not 0); bits 16-24,
    of a cell in ``reach`` and ``with_steep``, the ``steep`` neighbours. Computed once per
    occupied cell, so the pass over the points visits only those. Both masks are first laid
    into one grid with a border of zeros (bit 0 and bit 1 of a byte): then a cell's nine
    bits are nine reads, with no bounds to test. Where ``bounds [H * W, 2]`` is given (not
    empty), also each occupied cell's planes' lowest and highest height over the cell
    (:func:`_plane_bounds`; ``nearest``, the planes ``abc``, the corner of cell [0, 0] and
    the cell size ``res`` in the local frame)."""
    h, w = reach.shape
    with_bounds = bounds.shape[0] > 0
    marks = np.zeros((h + 2, w + 2), np.uint8)
    for r in range(h):
        for c in range(w):
            g = region[r * w + c]
            plane = reach[r, c] and (g < 0 or region_nz[g] != 0.0)
            marks[r + 1, c + 1] = plane | ((with_steep and steep[r, c]) << 1)
    for r in range(h):
        for c in range(w):
            k = r * w + c
            if not occupied[k]:
                continue
            if not reach[r, c]:
                out[k] = _nine_bits(marks, r, c, 0)
            elif with_steep:
                out[k] = _nine_bits(marks, r, c, 1) << 16
            else:
                out[k] = 0
            if with_bounds:
                _plane_bounds(k, r, c, out[k], nearest, abc, corner, res, w, bounds)
    return out


@njit(cache=True, nogil=True, inline="always")
def _nine_bits(marks, r, c, bit):  # pragma: no cover - compiled
    # bit ``bit`` of the 3x3 neighbours of cell (r, c) in a grid bordered by one zero cell,
    # in row-major order
    out = 0
    for dr in range(3):
        for dc in range(3):
            out |= ((np.uint32(marks[r + dr, c + dc]) >> bit) & 1) << (3 * dr + dc)
    return out


@njit(cache=True, nogil=True, inline="always")
def _plane_bounds(k, r, c, bits, nearest, abc, corner, res, w, out):  # pragma: no cover
    # the lowest and highest height (out[k]) that the planes the refinement compares cell
    # k's readings with reach over the cell: the nearest reachable cell's and those of the
    # reachable neighbours in bits 0-8; +inf, -inf where none has finite coefficients (such
    # a plane gives no finite height). A plane is linear: its extremes lie at the cell's
    # corners, corner + (c, r) res to one res more (local frame), widened by 1e-6 m for
    # the rounding of a reading's cell
    pad = 1e-6
    xa = corner[0] + c * res - pad
    xb = corner[0] + (c + 1) * res + pad
    ya = corner[1] + r * res - pad
    yb = corner[1] + (r + 1) * res + pad
    low, high = np.inf, -np.inf
    for j in range(10):  # the nearest reachable cell, then the nine neighbours
        if j == 0:
            q = nearest[k]
            if q < 0:
                continue
        else:
            if not (bits >> (j - 1)) & 1:
                continue
            q = k + ((j - 1) // 3 - 1) * w + ((j - 1) % 3 - 1)
        a, b, z0 = abc[q, 0], abc[q, 1], abc[q, 2]
        if not (np.isfinite(a) and np.isfinite(b) and np.isfinite(z0)):
            continue
        high = max(high, z0 + max(a * xa, a * xb) + max(b * ya, b * yb))
        low = min(low, z0 + min(a * xa, a * xb) + min(b * ya, b * yb))
    out[k, 0], out[k, 1] = low, high


@njit(cache=True, nogil=True)
def point_verdicts_kernel(
    points,
    cell,
    high,
    away,
    labels,
    lo,
    cell_labels,
    abc,
    nearest,
    reach,
    neighbours,
    bounds,
    lift,
    tol,
    foot_lift,
    codes,
    from_cells,
    judge_all,
):  # pragma: no cover - compiled
    """Per reading, in place into ``labels``: its label (``labels`` as given, or with
    ``from_cells`` its cell's, ``cell_labels`` flat; 0 outside the grid) refined — drivable
    more than ``lift`` above its own cell's plane -> obstacle; obstacle or unknown within
    ``tol`` of the closest reachable plane around it (starting from the nearest reachable
    cell's) -> drivable — and with ``judge_all`` then drivable where ``away``, and an
    obstacle where ``high`` or at a steep foot: a reading of a ``reach`` cell more than
    ``foot_lift`` above its own plane and closer to the plane of a steep 8-neighbour.
    ``neighbours``: per cell, the neighbours each rule reads (:func:`neighbour_masks_kernel`),
    in the rules' row-major order. ``abc [H * W, 3]``: each cell's plane z = a x + b y + c,
    side by side (one cache line a cell, not three). ``codes``: drivable, obstacle,
    unknown. ``bounds [H * W, 2]`` (or none): per cell, the lowest and highest those
    planes reach over the cell (:func:`_plane_bounds`): a reading farther than
    ``tol`` outside them cannot be ground, and is not compared plane by plane. One pass;
    the rules are written out here, not called: numba keeps them fast only in the loop
    itself."""
    drivable, obstacle, unknown = codes[0], codes[1], codes[2]
    w = reach.shape[1]
    # flat: a neighbour is k + w dr + dc, no integer division per reading (its bits are set
    # only where the neighbour lies in the grid)
    reach_f = reach.reshape(-1)
    has_bounds = bounds.shape[0] > 0
    outside = tol + 1e-6  # m: far beyond the rounding of a plane's height or of z - lo_z
    for i in range(cell.shape[0]):
        k = cell[i]
        if k < 0:
            if from_cells:
                labels[i] = 0
            continue
        px, py, pz = points[i, 0] - lo[0], points[i, 1] - lo[1], points[i, 2] - lo[2]
        z = points[i, 2]
        label = cell_labels[k] if from_cells else labels[i]
        bits = neighbours[k]
        if label == drivable:
            own = abc[k, 0] * px + abc[k, 1] * py + abc[k, 2]
            if z - (own + lo[2]) > lift:
                label = obstacle
        elif label in (obstacle, unknown) and not (
            has_bounds and (pz - bounds[k, 1] > outside or bounds[k, 0] - pz > outside)
        ):
            m = nearest[k]
            best = abc[m, 0] * px + abc[m, 1] * py + abc[m, 2] if m >= 0 else np.nan
            # a reachable cell's points keep their own plane (no bits 0-8); of the
            # reachable cells around, the plane height closest to the reading
            for j in range(9):
                if not (bits >> j) & 1:
                    continue
                q = k + (j // 3 - 1) * w + (j % 3 - 1)
                # its plane, eq. 3.15, as z = a x + b y + c
                hgt = abc[q, 0] * px + abc[q, 1] * py + abc[q, 2]
                if not (abs(pz - best) <= abs(pz - hgt)):  # NaN best: take hgt
                    best = hgt
            if abs(z - (best + lo[2])) <= tol:
                label = drivable
        if judge_all:
            if away[i]:
                label = drivable
            if high[i]:
                label = obstacle
            elif reach_f[k] and bits >> 16:  # at the foot of a steep plane?
                own = pz - (abc[k, 0] * px + abc[k, 1] * py + abc[k, 2])
                if own > foot_lift:
                    for j in range(9):
                        if not (bits >> (16 + j)) & 1:
                            continue
                        m = k + (j // 3 - 1) * w + (j % 3 - 1)
                        there = pz - (abc[m, 0] * px + abc[m, 1] * py + abc[m, 2])
                        if abs(there) < abs(own):
                            label = obstacle
        labels[i] = label


@njit(cache=True, nogil=True)
def flood_kernel(ground, passable, seed, max_step):  # pragma: no cover - compiled
    """Cells connected to a seed through 4-neighbours of passable cells whose heights
    differ by at most max_step; with no seed, the largest such component."""
    h, w = ground.shape
    label = np.full(h * w, -1, np.int32)  # a grid stays below 2^31 cells
    stack = np.empty(h * w, np.int32)
    n_labels = 0
    any_seed = False
    for i in range(h * w):
        if seed.flat[i] and passable.flat[i]:
            any_seed = True
            break
    # the size of each component, where the largest is wanted (no seed)
    sizes = np.zeros(1 if any_seed else h * w + 1, np.int64)
    # with seeds: one flood from all of them (label 0); else label every component
    if any_seed:
        top = 0
        for i in range(h * w):
            if seed.flat[i] and passable.flat[i]:
                label[i] = 0
                stack[top] = i
                top += 1
        n_labels = 1
    for start in range(h * w if not any_seed else 1):
        if not any_seed:
            if not passable.flat[start] or label[start] >= 0:
                continue
            label[start] = n_labels
            stack[0] = start
            top = 1
            n_labels += 1
        lab = label[stack[0]] if top > 0 else 0
        while top > 0:
            top -= 1
            i = stack[top]
            sizes[lab] += 1
            r = i // w
            c = i - r * w  # one division, not two
            gi = ground.flat[i]
            for k in range(4):
                rr = r + (1 if k == 0 else -1 if k == 1 else 0)
                cc = c + (1 if k == 2 else -1 if k == 3 else 0)
                if rr < 0 or rr >= h or cc < 0 or cc >= w:
                    continue
                j = rr * w + cc
                if label[j] >= 0 or not passable.flat[j]:
                    continue
                if abs(ground.flat[j] - gi) <= max_step:  # NaN never passes
                    label[j] = lab
                    stack[top] = j
                    top += 1
    out = np.zeros(h * w, np.bool_)
    if n_labels == 0:
        return out.reshape(h, w)
    keep = 0
    if not any_seed:
        for k in range(n_labels):
            if sizes[k] > sizes[keep]:
                keep = k
    for i in range(h * w):
        out[i] = label[i] == keep
    return out.reshape(h, w)


@njit(cache=True, nogil=True)
def bridged_flood_kernel(
    ground, drivable, unseen, seed, max_step, offsets, near, searched
):  # pragma: no cover - compiled
    """The flood of :func:`flood_kernel` from the seeds over the ground that
    :func:`bridged_ground_kernel` makes with the nearest drivable cell along ``offsets``
    (:func:`nearest_within_kernel`'s search) for each ``unseen`` cell that is not drivable;
    but each such cell's search made only when the flood reaches its side (``near``,
    ``searched``: flat scratch, the latter all False on entry), not for the whole grid.
    The same cells come out: a flood from seeds reaches the same set in any order. Returns
    whether a seed was passable (else nothing was flooded: the largest component is wanted,
    which needs every cell) and the reached drivable cells ``[H, W]``."""
    h, w = ground.shape
    n = h * w
    # the drivable cells with a border as wide as the search: no bounds to test in it
    pad = 0
    for j in range(offsets.shape[0]):
        pad = max(pad, abs(offsets[j, 0]), abs(offsets[j, 1]))
    wp = w + 2 * pad
    bordered = np.zeros((h + 2 * pad) * wp, np.bool_)
    for r in range(h):
        for c in range(w):
            bordered[(r + pad) * wp + c + pad] = drivable[r, c]
    steps = np.empty(offsets.shape[0], np.int64)  # the offsets in the bordered grid
    for j in range(offsets.shape[0]):
        steps[j] = offsets[j, 0] * wp + offsets[j, 1]
    # flat views: .flat[i] on a 2-D array costs an index computation a read
    ground, drivable, unseen, seed = (
        ground.reshape(-1),
        drivable.reshape(-1),
        unseen.reshape(-1),
        seed.reshape(-1),
    )
    reached = np.zeros(n, np.bool_)
    stack = np.empty(n, np.int32)  # a grid stays below 2^31 cells
    top = 0
    for i in range(n):
        if not seed[i]:
            continue
        if not drivable[i]:
            if not unseen[i]:
                continue
            if not searched[i]:
                _bridge_search(i, bordered, steps, offsets, near, searched, w, wp, pad)
            if near[i] < 0:
                continue
        reached[i] = True
        stack[top] = i
        top += 1
    out = np.zeros((h, w), np.bool_)
    if top == 0:
        return False, out
    while top > 0:
        top -= 1
        i = stack[top]
        r = i // w
        c = i - r * w  # one division, not two
        gi = ground[i] if drivable[i] else ground[near[i]]
        for k in range(4):
            rr = r + (1 if k == 0 else -1 if k == 1 else 0)
            cc = c + (1 if k == 2 else -1 if k == 3 else 0)
            if rr < 0 or rr >= h or cc < 0 or cc >= w:
                continue
            j = rr * w + cc
            if reached[j]:
                continue
            # passable only across a bridge, searched once, here: the test written out as
            # for the seeds above (as a function of its own the flood took 1.7 times as long)
            if not drivable[j]:
                if not unseen[j]:
                    continue
                if not searched[j]:
                    _bridge_search(j, bordered, steps, offsets, near, searched, w, wp, pad)
                if near[j] < 0:
                    continue
            gj = ground[j] if drivable[j] else ground[near[j]]
            if abs(gj - gi) <= max_step:  # NaN never passes
                reached[j] = True
                stack[top] = j
                top += 1
    out_f = out.reshape(-1)
    for i in range(n):
        out_f[i] = reached[i] and drivable[i]
    return True, out


@njit(cache=True, nogil=True, inline="always")
def _bridge_search(i, bordered, steps, offsets, near, searched, w, wp, pad):  # pragma: no cover
    # the first drivable cell along the offsets from cell i (flat), as nearest_within_kernel
    # finds it, into near[i] (-1: none)
    searched[i] = True
    near[i] = -1
    r = i // w
    c = i - r * w
    base = (r + pad) * wp + c + pad
    for j in range(steps.shape[0]):
        if bordered[base + steps[j]]:
            near[i] = (r + offsets[j, 0]) * w + c + offsets[j, 1]
            break


@njit(cache=True, nogil=True)
def nearest_within_kernel(known, query, offsets, out, r_start, r_stop, counts, reach):
    """For each query cell of rows ``[r_start, r_stop)``, the flat index of the first known
    cell along ``offsets`` ``[M, 2]`` (row, column steps sorted by distance, then row-major:
    the nearest, ties to the first in scan order), written into ``out`` (-1 where none): the
    search stops at the first hit. ``counts`` (the known cells' summed-area table) skips a
    cell with no known one in the square ``reach`` cells around it, which holds the disk."""
    h, w = known.shape
    for r in range(r_start, r_stop):
        ra, rb = max(r - reach, 0), min(r + reach + 1, h)
        for c in range(w):
            if not query[r, c]:
                continue
            ca, cb = max(c - reach, 0), min(c + reach + 1, w)
            if counts[rb, cb] - counts[ra, cb] - counts[rb, ca] + counts[ra, ca] == 0:
                continue
            for j in range(offsets.shape[0]):
                rr = r + offsets[j, 0]
                cc = c + offsets[j, 1]
                if rr < 0 or rr >= h or cc < 0 or cc >= w:
                    continue
                if known[rr, cc]:
                    out[r * w + c] = rr * w + cc
                    break
    return out


@njit(cache=True, nogil=True)
def between_observed_kernel(count, gap):  # pragma: no cover - compiled
    """Cells with points (``count > 0``), or with such a cell within ``gap`` cells on both
    sides along their row, or on both sides along their column
    (:func:`_between_observed_at`, cell by cell)."""
    h, w = count.shape
    out = np.empty((h, w), np.bool_)
    for r in range(h):
        for c in range(w):
            out[r, c] = _between_observed_at(count, r, c, gap)
    return out


@njit(cache=True, nogil=True, inline="always")
def _between_observed_at(count, r, c, gap):  # pragma: no cover - compiled
    # one cell has points, or a cell with points within gap on both sides along its row,
    # or on both sides along its column: the gaps between scan lines, not the land beyond
    h, w = count.shape
    if count[r, c] > 0:
        return True
    for step_r, step_c in ((0, 1), (1, 0)):
        before = after = False
        for d in range(1, gap + 1):
            rr, cc = r - d * step_r, c - d * step_c
            if rr < 0 or cc < 0:
                break
            if count[rr, cc] > 0:
                before = True
                break
        if not before:
            continue
        for d in range(1, gap + 1):
            rr, cc = r + d * step_r, c + d * step_c
            if rr >= h or cc >= w:
                break
            if count[rr, cc] > 0:
                after = True
                break
        if after:
            return True
    return False


@njit(cache=True, nogil=True)
def cell_verdict_masks(
    pca_labels,
    slope,
    ground,
    variance_obstacle,
    d_h,
    count,
    edge,
    fill_gap,
    min_points,
    max_step,
    max_slope_deg,
    drivable_code,
    unknown_code,
):  # pragma: no cover - compiled
    """The fused method's cell masks before reachability (see ``fuse_cells``): steep,
    step, any plane, a drivable plane, and the cells a bridge may cross. A plane cell
    counts only between observed cells (:func:`_between_observed_at`, ``fill_gap``), judged
    for the plane cells alone, not for the grid."""
    h, w = pca_labels.shape
    steep = np.zeros((h, w), np.bool_)
    step = np.zeros((h, w), np.bool_)
    any_plane = np.zeros((h, w), np.bool_)
    drivable = np.zeros((h, w), np.bool_)
    crossable = np.zeros((h, w), np.bool_)
    for r in range(h):
        for c in range(w):
            st = slope[r, c] > max_slope_deg  # NaN: False, as numpy
            n = count[r, c]
            if (
                n == 0
                and pca_labels[r, c] == unknown_code
                and not (edge[r, c] or variance_obstacle[r, c])
            ):
                # unseen land no region covers (most of a LiDAR's grid): crossable, and no
                # plane, step or drivable cell; the masks start as False
                steep[r, c] = st
                crossable[r, c] = True
                continue
            sp = variance_obstacle[r, c] and d_h[r, c] > max_step
            ap = (
                pca_labels[r, c] == drivable_code
                and np.isfinite(ground[r, c])
                and _between_observed_at(count, r, c, fill_gap)
            )
            steep[r, c], step[r, c], any_plane[r, c] = st, sp, ap
            drivable[r, c] = ap and not st and not sp and not edge[r, c]
            crossable[r, c] = (n == 0 and pca_labels[r, c] == unknown_code) or (
                n < min_points and not edge[r, c]
            )
    return steep, step, any_plane, drivable, crossable


@njit(cache=True, nogil=True)
def cell_verdict_labels(
    pca_labels,
    count,
    edge,
    steep,
    step,
    any_plane,
    drivable,
    reach,
    min_points,
    codes,
    ground,
    level,
    max_step,
):  # pragma: no cover - compiled
    """The fused method's cell labels once reachability is known, and the cells that are
    obstacles only for an edge or drop mark (see ``fuse_cells``). ``codes``: unknown,
    drivable, obstacle. ``level``: the ground the robot stands on, ``[1, 1]`` for one
    number or ``[H, W]`` (NaN: unknown); a drivable plane within ``max_step`` of it counts
    as reached (``max_step`` below 0: no such rule)."""
    unknown_code, drivable_code, obstacle_code = codes[0], codes[1], codes[2]
    h, w = pca_labels.shape
    labels = np.full((h, w), unknown_code, np.uint8)
    edge_only = np.zeros((h, w), np.bool_)
    one_level = level.shape[0] == 1 and level.shape[1] == 1
    for r in range(h):
        for c in range(w):
            reached = reach[r, c]
            if not reached and drivable[r, c] and max_step >= 0:
                lv = level[0, 0] if one_level else level[r, c]
                reached = abs(ground[r, c] - lv) <= max_step  # False where either is NaN
            if reached:
                labels[r, c] = drivable_code
            p = pca_labels[r, c]
            plane = any_plane[r, c] and not steep[r, c]
            edge_only[r, c] = plane and not step[r, c] and edge[r, c] and p != obstacle_code
            obstacle = (
                p == obstacle_code
                or (any_plane[r, c] and steep[r, c])
                or step[r, c]
                or edge[r, c]
                or (drivable[r, c] and not reached)
            )
            if obstacle and (count[r, c] >= min_points or p != unknown_code or edge[r, c]):
                labels[r, c] = obstacle_code
    return labels, edge_only


@njit(cache=True, nogil=True)
def continued_ground_kernel(ground, gradient, drivable, near, resolution):  # pragma: no cover
    """:func:`bridged_ground_kernel`, but each bridged cell at its nearest drivable cell's
    plane continued to its own centre (``gradient [H, W, 2]``: that plane's dz/dx, dz/dy;
    ``resolution``: m a cell): unseen ground continues the plane seen beside it, so a ramp
    whose foot lies unseen reaches the floor there."""
    h, w = ground.shape
    ground_f = ground.reshape(-1)
    filled = np.empty((h, w))
    passable = np.empty((h, w), np.bool_)
    for r in range(h):
        for c in range(w):
            k = r * w + c
            m = near[k]
            if drivable[r, c]:
                filled[r, c], passable[r, c] = ground[r, c], True
            elif m >= 0:
                mr = m // w
                mc = m - mr * w
                dz = gradient[mr, mc, 0] * (c - mc) + gradient[mr, mc, 1] * (r - mr)
                if not np.isfinite(dz):
                    dz = 0.0  # a cell with a height but no plane: level
                filled[r, c], passable[r, c] = ground_f[m] + dz * resolution, True
            else:
                filled[r, c], passable[r, c] = np.nan, False
    return filled, passable


@njit(cache=True, nogil=True)
def bridged_ground_kernel(ground, drivable, near):  # pragma: no cover - compiled
    """The ground ``[H, W]`` with each bridged cell (not drivable, a drivable cell ``near``
    it: flat index, -1 none) at its nearest drivable cell's height (NaN where neither), and
    the cells passable for the flood (drivable or bridged)."""
    h, w = ground.shape
    ground_f = ground.reshape(-1)
    filled = np.empty((h, w))
    passable = np.empty((h, w), np.bool_)
    for r in range(h):
        for c in range(w):
            k = r * w + c
            if drivable[r, c]:
                filled[r, c], passable[r, c] = ground[r, c], True
            elif near[k] >= 0:
                filled[r, c], passable[r, c] = ground_f[near[k]], True
            else:
                filled[r, c], passable[r, c] = np.nan, False
    return filled, passable


@njit(cache=True, nogil=True)
def any_within_kernel(query, points, order, starts, x0, y0, step, w, h, radius, out):
    """For each ``query`` xy ``[Q, 2]``, whether some of ``points`` xy ``[M, 2]`` lies within
    ``radius`` (into ``out [Q]``): the points binned in square bins of ``step`` >= ``radius``
    (bin ``r * w + c`` from ``(x0, y0)``; ``order`` the points by bin, ``starts [h w + 1]``
    where each bin's run begins), so only the 3 x 3 bins round a query are looked at."""
    r2 = radius * radius
    for i in range(query.shape[0]):
        qx, qy = query[i, 0], query[i, 1]
        c = int(np.floor((qx - x0) / step))
        r = int(np.floor((qy - y0) / step))
        found = False
        for rr in range(max(r - 1, 0), min(r + 2, h)):
            for cc in range(max(c - 1, 0), min(c + 2, w)):
                b = rr * w + cc
                for j in range(starts[b], starts[b + 1]):
                    p = order[j]
                    dx, dy = points[p, 0] - qx, points[p, 1] - qy
                    if dx * dx + dy * dy <= r2:
                        found = True
                        break
                if found:
                    break
            if found:
                break
        out[i] = found

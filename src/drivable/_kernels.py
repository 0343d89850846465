"""Compiled inner loops (numba, cached on disk so a user compiles once), each with a numpy
equivalent used where numba is not installed."""

from __future__ import annotations

import numpy as np

try:  # numba is a dependency, but keep working on a platform without its wheels
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False


def cell_moments(x, y, z, cell, n_cells):
    """Per cell the count, the sums of x, y, z and of their products (``[n_cells, 10]``), and
    the lowest and highest z; ``cell = -1`` skips a point. The numpy path of
    :func:`bin_and_accumulate`, which does this and the binning in one compiled pass."""
    use = cell >= 0
    idx, x, y, z = cell[use], x[use], y[use], z[use]
    weights = (None, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z)
    moments = np.empty((n_cells, 10))
    for k, wgt in enumerate(weights):
        moments[:, k] = np.bincount(idx, weights=wgt, minlength=n_cells)
    z_min = np.full(n_cells, np.inf)
    z_max = np.full(n_cells, -np.inf)
    np.minimum.at(z_min, idx, z)
    np.maximum.at(z_max, idx, z)
    return moments, z_min, z_max


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _summed_area_numba(layers):  # pragma: no cover - compiled
        h, w, k = layers.shape  # layer index innermost: contiguous
        sat = np.zeros((h + 1, w + 1, k))
        run = np.zeros(k)
        for r in range(h):
            run[:] = 0.0
            for c in range(w):
                for m in range(k):
                    run[m] += layers[r, c, m]
                    sat[r + 1, c + 1, m] = sat[r, c + 1, m] + run[m]
        return sat


def summed_area(layers: np.ndarray) -> np.ndarray:
    """Summed-area tables ``[H + 1, W + 1, K]`` of layers ``[H, W, K]``, with a zero first
    row and column."""
    if HAVE_NUMBA:
        return _summed_area_numba(np.ascontiguousarray(layers, np.float64))
    h, w, k = layers.shape
    sat = np.zeros((h + 1, w + 1, k))
    sat[1:, 1:] = np.cumsum(np.cumsum(layers, axis=0), axis=1)
    return sat


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _sym3_eigen(a, vals, vecs):  # pragma: no cover - compiled
        """Cyclic Jacobi on one symmetric 3x3 matrix (copied into ``a``): eigenvalues in
        ``vals`` (ascending) and eigenvectors in the columns of ``vecs``."""
        for i in range(3):
            for j in range(3):
                vecs[i, j] = 1.0 if i == j else 0.0
        for _sweep in range(12):
            off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
            scale = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
            if off <= 1e-30 * scale or off == 0.0:
                break
            for p, q in ((0, 1), (0, 2), (1, 2)):
                apq = a[p, q]
                if apq == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(3):  # A <- J^T A J
                    akp, akq = a[k, p], a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(3):
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(3):
                    vkp, vkq = vecs[k, p], vecs[k, q]
                    vecs[k, p] = c * vkp - s * vkq
                    vecs[k, q] = s * vkp + c * vkq
        for i in range(3):
            vals[i] = a[i, i]
        # sort ascending
        for i in range(2):
            for j in range(2 - i):
                if vals[j] > vals[j + 1]:
                    tmp = vals[j]
                    vals[j] = vals[j + 1]
                    vals[j + 1] = tmp
                    for k in range(3):
                        tv = vecs[k, j]
                        vecs[k, j] = vecs[k, j + 1]
                        vecs[k, j + 1] = tv

    @njit(cache=True, nogil=True)
    def _plane_of(a, vals, vecs, line_ratio):  # pragma: no cover - compiled
        """Unevenness (eq. 3.17), slope in degrees (eq. 3.18) and upward unit normal of one
        covariance (copied into ``a``, overwritten)."""
        _sym3_eigen(a, vals, vecs)
        k = 0
        best = -1.0
        for j in range(3):
            if abs(vecs[2, j]) > best:
                best = abs(vecs[2, j])
                k = j
        nx, ny, nz = vecs[0, k], vecs[1, k], vecs[2, k]
        uu = max(vals[k], 0.0)
        if vals[1] <= line_ratio * vals[2]:
            # points on a line: the normal is the most vertical direction across it
            ex, ey, ez = vecs[0, 2], vecs[1, 2], vecs[2, 2]
            mx, my, mz = -ez * ex, -ez * ey, 1.0 - ez * ez
            length = np.sqrt(mx * mx + my * my + mz * mz)
            if length > 1e-9:
                nx, ny, nz = mx / length, my / length, mz / length
                uu = max(vals[1], 0.0)
        if nz < 0:
            nx, ny, nz = -nx, -ny, -nz
        return uu, np.degrees(np.arccos(min(abs(nz), 1.0))), nx, ny, nz

    @njit(cache=True, nogil=True)
    def _plane_fit_numba(cov, line_ratio):  # pragma: no cover - compiled
        r = cov.shape[0]
        u = np.full(r, np.nan)
        slope = np.full(r, np.nan)
        normal = np.full((r, 3), np.nan)
        a = np.empty((3, 3))
        vals = np.empty(3)
        vecs = np.empty((3, 3))
        for i in range(r):
            finite = True
            for p in range(3):
                for q in range(3):
                    v = cov[i, p, q]
                    if not np.isfinite(v):
                        finite = False
                    a[p, q] = v
            if not finite:
                continue
            uu, sl, nx, ny, nz = _plane_of(a, vals, vecs, line_ratio)
            u[i] = uu
            slope[i] = sl
            normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz
        return u, slope, normal

if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _assemble_numba(ranges, r_lo, r_hi, cos_phi, sin_phi, rot, trans):  # pragma: no cover
        s_n, b_n = ranges.shape
        # valid: finite and in (r_lo, r_hi]
        valid = np.empty((s_n, b_n), np.bool_)
        n = 0
        for s in range(s_n):
            for b in range(b_n):
                r = ranges[s, b]
                ok = (r > r_lo) and (r <= r_hi) and np.isfinite(r)
                valid[s, b] = ok
                if ok:
                    n += 1
        points = np.empty((n, 3))
        index = np.empty(n, np.int64)
        k = 0
        for s in range(s_n):
            r00, r01 = rot[s, 0, 0], rot[s, 0, 1]
            r10, r11 = rot[s, 1, 0], rot[s, 1, 1]
            r20, r21 = rot[s, 2, 0], rot[s, 2, 1]
            t0, t1, t2 = trans[s, 0], trans[s, 1], trans[s, 2]
            for b in range(b_n):
                if not valid[s, b]:
                    continue
                d = np.float64(ranges[s, b])
                dc, ds = d * cos_phi[b], d * sin_phi[b]  # p_L of eq. 3.1
                points[k, 0] = r00 * dc + r01 * ds + t0
                points[k, 1] = r10 * dc + r11 * ds + t1
                points[k, 2] = r20 * dc + r21 * ds + t2
                index[k] = s * b_n + b
                k += 1
        return points, index


def assemble_kernel(ranges, r_lo, r_hi, beam_angles, rot, trans):
    """Points ``[N, 3]`` and reading indices ``[N]`` of the readings in ``(r_lo, r_hi]``, or
    None where numba is missing (the caller then uses numpy)."""
    if not HAVE_NUMBA:
        return None
    return _assemble_numba(np.ascontiguousarray(ranges), float(r_lo), float(r_hi),
                           np.cos(beam_angles), np.sin(beam_angles),
                           np.ascontiguousarray(rot, np.float64),
                           np.ascontiguousarray(trans, np.float64))


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _closest_ground_numba(reach, normal, centroid, cell, x, y, z, best):  # pragma: no cover
        h, w = reach.shape
        for i in range(cell.shape[0]):
            c = cell[i]
            if c < 0:
                continue
            r0, c0 = c // w, c % w
            if reach[r0, c0]:
                continue  # a reachable cell's points are judged against its own plane
            for dr in range(-1, 2):
                rr = r0 + dr
                if rr < 0 or rr >= h:
                    continue
                for dc in range(-1, 2):
                    cc = c0 + dc
                    if cc < 0 or cc >= w or not reach[rr, cc]:
                        continue
                    nz = normal[rr, cc, 2]
                    if nz == 0.0:
                        continue
                    hgt = centroid[rr, cc, 2] - (normal[rr, cc, 0] * (x[i] - centroid[rr, cc, 0])
                                                 + normal[rr, cc, 1] * (y[i] - centroid[rr, cc, 1])) / nz
                    b = best[i]
                    if not (abs(z[i] - b) <= abs(z[i] - hgt)):  # NaN best: take hgt
                        best[i] = hgt
        return best


def closest_ground_kernel(reach, normal, centroid, cell, x, y, z, nearest):
    """Compiled :func:`drivable.classify.fused.closest_ground_at_points`; None without numba."""
    if not HAVE_NUMBA:
        return None
    return _closest_ground_numba(np.ascontiguousarray(reach), np.ascontiguousarray(normal, np.float64),
                                 np.ascontiguousarray(centroid, np.float64),
                                 np.ascontiguousarray(cell, np.int64), np.ascontiguousarray(x, np.float64),
                                 np.ascontiguousarray(y, np.float64), np.ascontiguousarray(z, np.float64),
                                 np.array(nearest, np.float64))


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _bin_and_accumulate(points, use, x0, y0, res, h, w, origin):  # pragma: no cover
        n = points.shape[0]
        cell = np.empty(n, np.int64)
        moments = np.zeros((h * w, 10))
        z_min = np.full(h * w, np.inf)
        z_max = np.full(h * w, -np.inf)
        for i in range(n):
            col = int(np.floor((points[i, 0] - x0) / res))
            row = int(np.floor((points[i, 1] - y0) / res))
            if not use[i] or row < 0 or row >= h or col < 0 or col >= w:
                cell[i] = -1
                continue
            c = row * w + col
            cell[i] = c
            xi, yi, zi = points[i, 0] - origin[0], points[i, 1] - origin[1], points[i, 2] - origin[2]
            moments[c, 0] += 1.0
            moments[c, 1] += xi
            moments[c, 2] += yi
            moments[c, 3] += zi
            moments[c, 4] += xi * xi
            moments[c, 5] += xi * yi
            moments[c, 6] += xi * zi
            moments[c, 7] += yi * yi
            moments[c, 8] += yi * zi
            moments[c, 9] += zi * zi
            if zi < z_min[c]:
                z_min[c] = zi
            if zi > z_max[c]:
                z_max[c] = zi
        return cell, moments, z_min, z_max


def bin_and_accumulate(points, use, origin_xy, resolution, shape, local_origin):
    """One pass: each point's flat cell (-1 outside or unused) and the cell moments
    (``[n_cells, 10]``, about ``local_origin``) with z min and max; None without numba."""
    if not HAVE_NUMBA:
        return None
    return _bin_and_accumulate(np.ascontiguousarray(points, np.float64),
                               np.ascontiguousarray(use, np.bool_), float(origin_xy[0]),
                               float(origin_xy[1]), float(resolution), int(shape[0]),
                               int(shape[1]), np.asarray(local_origin, np.float64))


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _planes_at_points_numba(a, b, c, cell, x, y):  # pragma: no cover - compiled
        out = np.full(cell.shape[0], np.nan)
        for i in range(cell.shape[0]):
            k = cell[i]
            if k >= 0:
                out[i] = a[k] * x[i] + b[k] * y[i] + c[k]
        return out


def planes_at_points(a, b, c, cell, x, y):
    """``a[cell] x + b[cell] y + c[cell]`` per point (NaN where ``cell`` is -1)."""
    if HAVE_NUMBA:
        return _planes_at_points_numba(np.ascontiguousarray(a, np.float64).reshape(-1),
                                       np.ascontiguousarray(b, np.float64).reshape(-1),
                                       np.ascontiguousarray(c, np.float64).reshape(-1),
                                       np.ascontiguousarray(cell, np.int64),
                                       np.ascontiguousarray(x, np.float64),
                                       np.ascontiguousarray(y, np.float64))
    out = np.full(cell.shape[0], np.nan)
    ok = cell >= 0
    k = cell[ok]
    out[ok] = a.reshape(-1)[k] * x[ok] + b.reshape(-1)[k] * y[ok] + c.reshape(-1)[k]
    return out


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _flood_numba(ground, passable, seed, max_step):  # pragma: no cover - compiled
        """Cells connected to a seed through 4-neighbours of passable cells whose heights
        differ by at most max_step; with no seed, the largest such component."""
        h, w = ground.shape
        label = np.full(h * w, -1, np.int64)
        stack = np.empty(h * w, np.int64)
        sizes = np.zeros(h * w + 1, np.int64)
        n_labels = 0
        any_seed = False
        for i in range(h * w):
            if seed.flat[i] and passable.flat[i]:
                any_seed = True
                break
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
                r, c = i // w, i % w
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
    def _nearest_within_numba(known, query, max_r):  # pragma: no cover - compiled
        """For each query cell, the flat index of the nearest known cell (Euclidean distance
        between cell centres at most max_r), or -1."""
        h, w = known.shape
        out = np.full(h * w, -1, np.int64)
        k = int(np.floor(max_r))
        r2max = max_r * max_r
        for r in range(h):
            for c in range(w):
                if not query[r, c]:
                    continue
                if known[r, c]:
                    out[r * w + c] = r * w + c
                    continue
                best = r2max + 1.0
                for dr in range(-k, k + 1):
                    rr = r + dr
                    if rr < 0 or rr >= h:
                        continue
                    for dc in range(-k, k + 1):
                        cc = c + dc
                        if cc < 0 or cc >= w or not known[rr, cc]:
                            continue
                        d2 = dr * dr + dc * dc
                        if d2 <= r2max and d2 < best:
                            best = d2
                            out[r * w + c] = rr * w + cc
        return out


def flood(ground, passable, seed, max_step):
    """Compiled flood of :func:`drivable.classify.fused.reachable_ground`; None without numba."""
    if not HAVE_NUMBA:
        return None
    return _flood_numba(np.ascontiguousarray(ground, np.float64), np.ascontiguousarray(passable),
                        np.ascontiguousarray(seed), float(max_step))


def nearest_within(known, query, max_r):
    """Flat index of the nearest ``known`` cell within ``max_r`` cells for each ``query``
    cell (-1 elsewhere); None without numba."""
    if not HAVE_NUMBA:
        return None
    return _nearest_within_numba(np.ascontiguousarray(known), np.ascontiguousarray(query),
                                 float(max_r))


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _range_masks_numba(points, sx, sy, sz, max_range, min_range):  # pragma: no cover
        n = points.shape[0]
        in_range = np.empty(n, np.bool_)
        use = np.empty(n, np.bool_)
        lo_x, lo_y, hi_x, hi_y = np.inf, np.inf, -np.inf, -np.inf
        r2max, r2min = max_range * max_range, min_range * min_range
        for i in range(n):
            dx, dy, dz = points[i, 0] - sx, points[i, 1] - sy, points[i, 2] - sz
            d2 = dx * dx + dy * dy
            inside = d2 <= r2max
            in_range[i] = inside
            u = inside and (d2 + dz * dz >= r2min)
            use[i] = u
            if u:
                lo_x = min(lo_x, points[i, 0])
                hi_x = max(hi_x, points[i, 0])
                lo_y = min(lo_y, points[i, 1])
                hi_y = max(hi_y, points[i, 1])
        return in_range, use, lo_x, lo_y, hi_x, hi_y


def range_masks(points, sensor, max_range, min_range):
    """Points within ``max_range`` (xy) of the sensor, those also beyond ``min_range`` (3-D),
    and the xy extent of the latter (None if there are none); one pass."""
    if HAVE_NUMBA:
        in_range, use, *ext = _range_masks_numba(np.ascontiguousarray(points, np.float64),
                                                 float(sensor[0]), float(sensor[1]),
                                                 float(sensor[2]), float(max_range),
                                                 float(min_range))
        return in_range, use, (tuple(ext) if np.isfinite(ext[0]) else None)
    dx, dy, dz = (points[:, k] - sensor[k] for k in range(3))
    d2 = dx * dx + dy * dy
    in_range = d2 <= max_range**2
    use = in_range & (d2 + dz * dz >= min_range**2)
    if not use.any():
        return in_range, use, None
    xs, ys = points[use, 0], points[use, 1]
    return in_range, use, (xs.min(), ys.min(), xs.max(), ys.max())


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _hierarchical_pca_numba(sat, rough_sat, regions0, unevenness_threshold, max_slope_deg,
                                min_points, cell_min_points, line_ratio):  # pragma: no cover
        """The thesis' recursivePCA with an explicit stack (see classify/pca.py)."""
        h, w = sat.shape[0] - 1, sat.shape[1] - 1
        labels = np.zeros((h, w), np.uint8)
        unevenness = np.full((h, w), np.nan)
        slope_deg = np.full((h, w), np.nan)
        region = np.full((h, w), -1, np.int64)
        normal = np.full((h, w, 3), np.nan)
        centroid = np.full((h, w, 3), np.nan)
        stack = np.empty((4 * h * w + regions0.shape[0] + 4, 4), np.int64)
        top = 0
        for i in range(regions0.shape[0]):
            stack[top] = regions0[i]
            top += 1
        m = np.empty(10)
        a = np.empty((3, 3))
        vals = np.empty(3)
        vecs = np.empty((3, 3))
        next_id = 0
        has_rough = rough_sat.shape[0] > 1
        while top > 0:
            top -= 1
            r0, c0, r1, c1 = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
            for k in range(10):
                m[k] = sat[r1, c1, k] - sat[r0, c1, k] - sat[r1, c0, k] + sat[r0, c0, k]
            n = m[0]
            single = (r1 - r0 == 1) and (c1 - c0 == 1)
            if n <= 0:
                continue  # no points: unknown
            has_points = n >= min_points
            mx, my, mz = m[1] / n, m[2] / n, m[3] / n
            a[0, 0] = m[4] / n - mx * mx
            a[0, 1] = a[1, 0] = m[5] / n - mx * my
            a[0, 2] = a[2, 0] = m[6] / n - mx * mz
            a[1, 1] = m[7] / n - my * my
            a[1, 2] = a[2, 1] = m[8] / n - my * mz
            a[2, 2] = m[9] / n - mz * mz
            uu, sl, nx, ny, nz = _plane_of(a, vals, vecs, line_ratio)
            flat = has_points and uu < unevenness_threshold
            if has_rough and not single:
                steps = (rough_sat[r1, c1] - rough_sat[r0, c1] - rough_sat[r1, c0]
                         + rough_sat[r0, c0])
                if steps > 0:
                    flat = False
            plane = flat and not (sl >= max_slope_deg)
            obstacle = single and not plane and n >= cell_min_points
            if plane or obstacle:
                lab = np.uint8(1) if plane else np.uint8(2)
                for rr in range(r0, r1):
                    for cc in range(c0, c1):
                        labels[rr, cc] = lab
                        unevenness[rr, cc] = uu
                        slope_deg[rr, cc] = sl
                        region[rr, cc] = next_id
                        normal[rr, cc, 0], normal[rr, cc, 1], normal[rr, cc, 2] = nx, ny, nz
                        centroid[rr, cc, 0], centroid[rr, cc, 1], centroid[rr, cc, 2] = mx, my, mz
                next_id += 1
                continue
            if single or not has_points:
                continue  # a cell that is neither; or too few points to split further
            rs, cs = r1 - r0, c1 - c0
            if rs >= cs:  # split across the longest axis, in the middle
                mid = r0 + rs // 2
                stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = r0, c0, mid, c1
                stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = mid, c0, r1, c1
            else:
                mid = c0 + cs // 2
                stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = r0, c0, r1, mid
                stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = r0, mid, r1, c1
            top += 2
        return labels, unevenness, slope_deg, region, normal, centroid


def hierarchical_pca_kernel(sat_hwk, rough_sat, regions, unevenness_threshold, max_slope_deg,
                            min_points, cell_min_points, line_ratio=1e-3):
    """Compiled :func:`drivable.classify.pca.hierarchical_pca`; None without numba."""
    if not HAVE_NUMBA:
        return None
    rough = np.zeros((1, 1)) if rough_sat is None else np.ascontiguousarray(rough_sat, np.float64)
    return _hierarchical_pca_numba(np.ascontiguousarray(sat_hwk, np.float64), rough,
                                   np.ascontiguousarray(regions, np.int64),
                                   float(unevenness_threshold), float(max_slope_deg),
                                   float(min_points), float(cell_min_points), float(line_ratio))

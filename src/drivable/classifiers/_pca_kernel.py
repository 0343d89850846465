"""Compiled kernels of the hierarchical PCA (numba, cached on disk): the eigen-decomposition
of a 3x3 covariance (eq. 3.16), the plane it gives (unevenness eq. 3.17, slope eq. 3.18),
and the thesis' ``recursivePCA`` over the summed-area tables with an explicit stack."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def sym3_eigen(a, vals, vecs):  # pragma: no cover - compiled
    """One symmetric 3x3 matrix (copied into ``a``, overwritten): eigenvalues in ``vals``
    (ascending) and unit eigenvectors in the columns of ``vecs``. In closed form where the
    eigenvalues lie apart (the trigonometric solution of the characteristic cubic; the
    outer eigenvectors as the largest cross product of two rows of ``a - lambda I``, the
    middle one across them: half the time of Jacobi, the same to 1e-12); by cyclic Jacobi
    (:func:`jacobi_eigen`) where two nearly coincide and the closed form's directions would
    be ill-conditioned."""
    a00, a01, a02 = a[0, 0], a[0, 1], a[0, 2]
    a11, a12, a22 = a[1, 1], a[1, 2], a[2, 2]
    off = a01 * a01 + a02 * a02 + a12 * a12
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off
    if off == 0.0 or not p2 > 0.0 or not np.isfinite(p2):
        jacobi_eigen(a, vals, vecs)
        return
    p = np.sqrt(p2 / 6.0)
    det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
    det += a02 * (a01 * a12 - b11 * a02)
    r = min(max(det / (2.0 * p * p * p), -1.0), 1.0)
    phi = np.arccos(r) / 3.0
    hi = q + 2.0 * p * np.cos(phi)
    lo = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    mid = 3.0 * q - lo - hi
    spread = hi - lo
    if not (mid - lo > 1e-4 * spread and hi - mid > 1e-4 * spread):
        jacobi_eigen(a, vals, vecs)
        return
    for col in (0, 2):
        lam = lo if col == 0 else hi
        # rows of a - lam I; an eigenvector is across any two of them
        x0, y0, z0 = a00 - lam, a01, a02
        x1, y1, z1 = a01, a11 - lam, a12
        x2, y2, z2 = a02, a12, a22 - lam
        cx, cy, cz = y0 * z1 - z0 * y1, z0 * x1 - x0 * z1, x0 * y1 - y0 * x1
        d = cx * cx + cy * cy + cz * cz
        ex, ey, ez = y0 * z2 - z0 * y2, z0 * x2 - x0 * z2, x0 * y2 - y0 * x2
        e = ex * ex + ey * ey + ez * ez
        if e > d:
            cx, cy, cz, d = ex, ey, ez, e
        ex, ey, ez = y1 * z2 - z1 * y2, z1 * x2 - x1 * z2, x1 * y2 - y1 * x2
        e = ex * ex + ey * ey + ez * ez
        if e > d:
            cx, cy, cz, d = ex, ey, ez, e
        if not d > 0.0:
            jacobi_eigen(a, vals, vecs)
            return
        s = 1.0 / np.sqrt(d)
        vecs[0, col], vecs[1, col], vecs[2, col] = cx * s, cy * s, cz * s
    vecs[0, 1] = vecs[1, 2] * vecs[2, 0] - vecs[2, 2] * vecs[1, 0]
    vecs[1, 1] = vecs[2, 2] * vecs[0, 0] - vecs[0, 2] * vecs[2, 0]
    vecs[2, 1] = vecs[0, 2] * vecs[1, 0] - vecs[1, 2] * vecs[0, 0]
    vals[0], vals[1], vals[2] = lo, mid, hi


@njit(cache=True, nogil=True)
def jacobi_eigen(a, vals, vecs):  # pragma: no cover - compiled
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
def plane_of(a, vals, vecs, line_ratio):  # pragma: no cover - compiled
    """Unevenness (eq. 3.17), slope in degrees (eq. 3.18) and upward unit normal of one
    covariance (copied into ``a``, overwritten)."""
    sym3_eigen(a, vals, vecs)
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
def plane_fit_kernel(cov, line_ratio):  # pragma: no cover - compiled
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
        uu, sl, nx, ny, nz = plane_of(a, vals, vecs, line_ratio)
        u[i] = uu
        slope[i] = sl
        normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz
    return u, slope, normal


@njit(cache=True, nogil=True)
def hierarchical_pca_kernel(
    sat,
    rough_sat,
    regions0,
    unevenness_threshold,
    max_slope_deg,
    min_points,
    cell_min_points,
    line_ratio,
    labels,
    unevenness,
    slope_deg,
    region,
    plane_abc,
    planes,
):  # pragma: no cover
    """The thesis' ``recursivePCA`` with an explicit stack (see :mod:`drivable.classifiers.pca`)
    over the first regions ``regions0``, writing the cells they cover in the output arrays
    (labels ... region, and each region's plane ``z = a x + b y + c`` into ``plane_abc [H,
    W, 3]`` as :func:`plane_layers_kernel` makes it from the normal and centroid: no pass
    over the grid for it), and each region's normal and centroid once, into its row of
    ``planes [cells, 6]``; region ids count from 0. Returns how many regions it made."""
    # depth first, a split leaves one half waiting per level: the stack never holds more
    # than the first regions and one region per halving (under 128 for any int64 size)
    stack = np.empty((regions0.shape[0] + 128, 4), np.int64)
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
        rough = False
        if has_rough and not single:
            steps = rough_sat[r1, c1] - rough_sat[r0, c1] - rough_sat[r1, c0] + rough_sat[r0, c0]
            rough = steps > 0
        if not single and (rough or not has_points):
            # no plane here whatever the eigenvalues say: split (or leave) without them
            if has_points:
                _push_halves(stack, top, r0, c0, r1, c1)
                top += 2
            continue
        if single and not has_points and n < cell_min_points:
            continue  # neither a plane nor an obstacle: unknown
        mx, my, mz = m[1] / n, m[2] / n, m[3] / n
        a[0, 0] = m[4] / n - mx * mx
        a[0, 1] = a[1, 0] = m[5] / n - mx * my
        a[0, 2] = a[2, 0] = m[6] / n - mx * mz
        a[1, 1] = m[7] / n - my * my
        a[1, 2] = a[2, 1] = m[8] / n - my * mz
        a[2, 2] = m[9] / n - mz * mz
        if not single and _surely_uneven(a, unevenness_threshold):
            _push_halves(stack, top, r0, c0, r1, c1)  # no plane: split, no eigenvalues
            top += 2
            continue
        uu, sl, nx, ny, nz = plane_of(a, vals, vecs, line_ratio)
        # a single cell is judged by its own points, however few (the thesis'
        # recursivePCA: "compute u from the points"; three make an exact plane, whose slope
        # still counts); a region needs min_points
        flat = (has_points or single) and uu < unevenness_threshold
        plane = flat and not (sl >= max_slope_deg)
        obstacle = single and not plane and n >= cell_min_points
        if plane or obstacle:
            lab = np.uint8(1) if plane else np.uint8(2)
            pa = -nx / nz if nz != 0.0 else _div0(-nx)
            pb = -ny / nz if nz != 0.0 else _div0(-ny)
            pc = mz - pa * mx - pb * my
            for rr in range(r0, r1):
                for cc in range(c0, c1):
                    labels[rr, cc] = lab
                    unevenness[rr, cc] = uu
                    slope_deg[rr, cc] = sl
                    region[rr, cc] = next_id
                    plane_abc[rr, cc, 0], plane_abc[rr, cc, 1], plane_abc[rr, cc, 2] = pa, pb, pc
            planes[next_id, 0], planes[next_id, 1], planes[next_id, 2] = nx, ny, nz
            planes[next_id, 3], planes[next_id, 4], planes[next_id, 5] = mx, my, mz
            next_id += 1
            continue
        if single or not has_points:
            continue  # a cell that is neither; or too few points to split further
        _push_halves(stack, top, r0, c0, r1, c1)
        top += 2
    return next_id


@njit(cache=True, nogil=True, inline="always")
def _surely_uneven(a, threshold):  # pragma: no cover - compiled
    # whether every eigenvalue of the covariance a lies far above the threshold, so that
    # u (eq. 3.17, one of them) does whatever the eigen-solver's rounding: the smallest is
    # det / (product of the other two), and that product is at most (trace / 2)^2. The
    # margin (twice the threshold, and 1e-9 of the trace against det's own rounding)
    # leaves every close case to the eigen-decomposition
    tr = a[0, 0] + a[1, 1] + a[2, 2]
    det = a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[1, 2])
    det -= a[0, 1] * (a[0, 1] * a[2, 2] - a[1, 2] * a[0, 2])
    det += a[0, 2] * (a[0, 1] * a[1, 2] - a[1, 1] * a[0, 2])
    return tr > 0.0 and 4.0 * det > (2.0 * threshold + 1e-9 * tr) * tr * tr


@njit(cache=True, nogil=True)
def _push_halves(stack, top, r0, c0, r1, c1):  # pragma: no cover - compiled
    # the region split across its longest axis, in the middle: two entries on the stack
    rs, cs = r1 - r0, c1 - c0
    if rs >= cs:
        mid = r0 + rs // 2
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = r0, c0, mid, c1
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = mid, c0, r1, c1
    else:
        mid = c0 + cs // 2
        stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = r0, c0, r1, mid
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = r0, mid, r1, c1


@njit(cache=True, nogil=True)
def plane_layers_kernel(normal, centroid, a, b, c):  # pragma: no cover - compiled
    """Each cell's plane ``z = a x + b y + c`` (into three ``[H, W]`` arrays, NaN where
    none) from its normal and centroid: ``a = -n_x / n_z``, ``b = -n_y / n_z``,
    ``c = c_z - a c_x - b c_y``, as numpy would compute them."""
    h, w = normal.shape[0], normal.shape[1]
    for r in range(h):
        for k in range(w):
            nz = normal[r, k, 2]
            ar = -normal[r, k, 0] / nz if nz != 0.0 else _div0(-normal[r, k, 0])
            br = -normal[r, k, 1] / nz if nz != 0.0 else _div0(-normal[r, k, 1])
            a[r, k], b[r, k] = ar, br
            c[r, k] = centroid[r, k, 2] - ar * centroid[r, k, 0] - br * centroid[r, k, 1]
    return a, b, c


@njit(cache=True, nogil=True)
def _div0(x):  # pragma: no cover - compiled
    # x / 0.0 as numpy gives it: +-inf, NaN for 0 / 0 or NaN / 0
    if x > 0:
        return np.inf
    if x < 0:
        return -np.inf
    return np.nan


@njit(cache=True, nogil=True)
def ground_height_kernel(region, planes, labels, x0, y0, res, lo):  # pragma: no cover
    """The height of each drivable cell's plane (``labels`` 1; its region's normal and
    centroid in ``planes [R, 6]``) at its centre, data frame; NaN elsewhere: ``c_z - (n_x
    (x - c_x) + n_y (y - c_y)) / n_z + lo_z`` with the centre ``x = x0 + (col + 0.5) res -
    lo_x`` (and y), as the numpy composition computes it."""
    h, w = labels.shape
    out = np.full((h, w), np.nan)
    for r in range(h):
        y = (y0 + (r + 0.5) * res) - lo[1]
        for k in range(w):
            if labels[r, k] != 1:
                continue
            p = planes[region[r, k]]
            x = (x0 + (k + 0.5) * res) - lo[0]
            nz = p[2]
            num = p[0] * (x - p[3]) + p[1] * (y - p[4])
            out[r, k] = (p[5] - (num / nz if nz != 0.0 else _div0(num))) + lo[2]
    return out

"""Compiled kernel of sweep assembly (numba, cached on disk): every valid reading through
eq. 3.1 and its scan's joint-chain transform (eqs. 3.2-3.4), in one pass."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def assemble_kernel(ranges, r_lo, r_hi, cos_phi, sin_phi, rot, trans):  # pragma: no cover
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


@njit(cache=True, nogil=True)
def assemble_beams_kernel(ranges, r_lo, r_hi, cos_phi, sin_phi, rot, trans):  # pragma: no cover
    """As :func:`assemble_kernel`, with one transform per beam (``rot [S, B, 3, 3]``,
    ``trans [S, B, 3]``): the scanner turned while the servo moved."""
    s_n, b_n = ranges.shape
    n = 0
    for s in range(s_n):
        for b in range(b_n):
            r = ranges[s, b]
            if (r > r_lo) and (r <= r_hi) and np.isfinite(r):
                n += 1
    points = np.empty((n, 3))
    index = np.empty(n, np.int64)
    k = 0
    for s in range(s_n):
        for b in range(b_n):
            r = ranges[s, b]
            if not ((r > r_lo) and (r <= r_hi) and np.isfinite(r)):
                continue
            d = np.float64(r)
            dc, ds = d * cos_phi[b], d * sin_phi[b]  # p_L of eq. 3.1
            for i in range(3):
                points[k, i] = rot[s, b, i, 0] * dc + rot[s, b, i, 1] * ds + trans[s, b, i]
            index[k] = s * b_n + b
            k += 1
    return points, index


@njit(cache=True, nogil=True)
def beam_directions_kernel(rot, cos_phi, sin_phi):  # pragma: no cover - compiled
    """``cos phi R[:, 0] + sin phi R[:, 1]`` per scan and beam (eq. 3.1's direction)."""
    s_n, b_n = rot.shape[0], cos_phi.shape[0]
    out = np.empty((s_n, b_n, 3))
    for s in range(s_n):
        for b in range(b_n):
            for i in range(3):
                out[s, b, i] = cos_phi[b] * rot[s, i, 0] + sin_phi[b] * rot[s, i, 1]
    return out


@njit(cache=True, nogil=True)
def chain_transforms_kernel(joints, axes, offsets):  # pragma: no cover - compiled
    """Rotation ``[N, 3, 3]`` and translation ``[N, 3]`` of the joint chain for each row of
    ``joints [N, J]`` (radians): each joint ``T(c) R(theta) T(-c)``, outermost first
    (eqs. 3.2-3.4), ``axes [J]`` 0/1/2 for x/y/z, ``offsets [J, 3]`` the joints' ``c``. A
    bag's sweep has a joint angle a beam: tens of thousands of 3x3 products, which numpy
    makes one small array at a time."""
    n, n_joints = joints.shape
    rot = np.empty((n, 3, 3))
    trans = np.empty((n, 3))
    ri = np.empty((3, 3))
    r = np.empty((3, 3))
    t = np.empty(3)
    for row in range(n):
        for a in range(3):
            t[a] = 0.0
            for b in range(3):
                r[a, b] = 1.0 if a == b else 0.0
        for i in range(n_joints):
            c, s = np.cos(joints[row, i]), np.sin(joints[row, i])
            ax = axes[i]
            p = 1 if ax == 0 else (2 if ax == 1 else 0)  # the plane it turns: (p, q)
            q = 2 if ax == 0 else (0 if ax == 1 else 1)
            for a in range(3):
                for b in range(3):
                    ri[a, b] = 0.0
            ri[ax, ax] = 1.0
            ri[p, p] = c
            ri[q, q] = c
            ri[p, q] = -s
            ri[q, p] = s
            # t_i = c - R_i c; then [R|t] [R_i|t_i] = [R R_i | R t_i + t]
            ti0 = offsets[i, 0] - (
                ri[0, 0] * offsets[i, 0] + ri[0, 1] * offsets[i, 1] + ri[0, 2] * offsets[i, 2]
            )
            ti1 = offsets[i, 1] - (
                ri[1, 0] * offsets[i, 0] + ri[1, 1] * offsets[i, 1] + ri[1, 2] * offsets[i, 2]
            )
            ti2 = offsets[i, 2] - (
                ri[2, 0] * offsets[i, 0] + ri[2, 1] * offsets[i, 1] + ri[2, 2] * offsets[i, 2]
            )
            for a in range(3):
                t[a] = r[a, 0] * ti0 + r[a, 1] * ti1 + r[a, 2] * ti2 + t[a]
            for a in range(3):
                x0, x1, x2 = r[a, 0], r[a, 1], r[a, 2]
                for b in range(3):
                    r[a, b] = x0 * ri[0, b] + x1 * ri[1, b] + x2 * ri[2, b]
        for a in range(3):
            trans[row, a] = t[a]
            for b in range(3):
                rot[row, a, b] = r[a, b]
    return rot, trans

"""Compiled kernels of the fused method (numba, cached on disk): the reachability flood,
the nearest known cell within a radius, plane heights at points, and the closest reachable
plane among a point's neighbour cells."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def closest_ground_kernel(reach, normal, centroid, cell, x, y, z, best):  # pragma: no cover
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
                hgt = (
                    centroid[rr, cc, 2]
                    - (
                        normal[rr, cc, 0] * (x[i] - centroid[rr, cc, 0])
                        + normal[rr, cc, 1] * (y[i] - centroid[rr, cc, 1])
                    )
                    / nz
                )
                b = best[i]
                if not (abs(z[i] - b) <= abs(z[i] - hgt)):  # NaN best: take hgt
                    best[i] = hgt
    return best


@njit(cache=True, nogil=True)
def planes_at_points_kernel(a, b, c, cell, x, y):  # pragma: no cover - compiled
    out = np.full(cell.shape[0], np.nan)
    for i in range(cell.shape[0]):
        k = cell[i]
        if k >= 0:
            out[i] = a[k] * x[i] + b[k] * y[i] + c[k]
    return out


@njit(cache=True, nogil=True)
def flood_kernel(ground, passable, seed, max_step):  # pragma: no cover - compiled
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
def nearest_within_kernel(known, query, max_r):  # pragma: no cover - compiled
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

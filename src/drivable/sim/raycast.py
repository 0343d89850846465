"""Exact ray casting against oriented boxes (slab method), vectorised over rays."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .scene import Box


def cast(
    origins: np.ndarray,
    dirs: np.ndarray,
    boxes: list[Box],
    candidates: Callable[[int, Box], np.ndarray | None] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First hit of each ray ``origins[i] + t dirs[i]`` (``t > 0``) among ``boxes``.

    ``candidates(k, box)`` may return the indices of the rays that can hit box ``k`` (a broad
    phase); None means all rays. Returns ``t [N]`` (inf where nothing is hit), ``box [N]``
    (int, -1 for none) and the world ``normal [N, 3]`` of the face that was hit.
    """
    n = origins.shape[0]
    t_best = np.full(n, np.inf)
    box_best = np.full(n, -1, dtype=np.int64)
    normal_best = np.zeros((n, 3))
    for k, box in enumerate(boxes):
        idx = None if candidates is None else candidates(k, box)
        if idx is not None and idx.size == 0:
            continue
        o = origins if idx is None else origins[idx]
        d = dirs if idx is None else dirs[idx]
        # into the box frame: columns of box.rotation are its axes in the world
        o_l = (o - box.center) @ box.rotation
        d_l = d @ box.rotation
        d_l = np.where(np.abs(d_l) < 1e-300, 1e-300, d_l)
        inv = 1.0 / d_l
        t1 = (-box.half - o_l) * inv
        t2 = (box.half - o_l) * inv
        t_near = np.minimum(t1, t2)
        t_far = np.maximum(t1, t2)
        axis = np.argmax(t_near, axis=1)
        t_in = t_near[np.arange(t_near.shape[0]), axis]
        t_out = t_far.min(axis=1)
        rows = np.arange(t_near.shape[0])
        t_cur = t_best if idx is None else t_best[idx]
        hit = (t_in <= t_out) & (t_in > 1e-9) & (t_in < t_cur)
        if not hit.any():
            continue
        sel = rows[hit]
        target = sel if idx is None else idx[sel]
        t_best[target] = t_in[sel]
        box_best[target] = k
        sign = -np.sign(d_l[sel, axis[sel]])
        normal_best[target] = box.rotation[:, axis[sel]].T * sign[:, None]
    return t_best, box_best, normal_best

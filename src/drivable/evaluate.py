"""Scores of predictions against truth: per reading and per cliff edge."""

from __future__ import annotations

import numpy as np

from .labels import Label


def binary_scores(pred: np.ndarray, truth: np.ndarray) -> dict:
    """Precision, recall, F1 and IoU of boolean ``pred`` against boolean ``truth``."""
    tp = int(np.sum(pred & truth))
    fp = int(np.sum(pred & ~truth))
    fn = int(np.sum(~pred & truth))
    precision = tp / (tp + fp) if tp + fp else float("nan")
    recall = tp / (tp + fn) if tp + fn else float("nan")
    f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else float("nan")
    iou = tp / (tp + fp + fn) if tp + fp + fn else float("nan")
    return {"precision": precision, "recall": recall, "f1": f1, "iou": iou,
            "tp": tp, "fp": fp, "fn": fn}


def reading_scores(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None) -> dict:
    """Per-reading scores against simulator truth (0 = left out, 1 drivable, 2 obstacle).

    Readings whose truth is 0 are left out. ``obstacle`` and ``drivable`` hold P/R/F1/IoU of
    that class; ``false_obstacle_rate`` is the share of drivable readings called obstacle;
    ``coverage`` the share of labelled readings not left unknown (or out of range)."""
    pred = np.asarray(pred).reshape(-1)
    truth = np.asarray(truth).reshape(-1)
    ev = truth > 0
    if mask is not None:
        ev &= np.asarray(mask).reshape(-1)
    p, t = pred[ev], truth[ev]
    drivable = t == Label.DRIVABLE
    out = {
        "readings": int(ev.sum()),
        "obstacle": binary_scores(p == Label.OBSTACLE, t == Label.OBSTACLE),
        "drivable": binary_scores(p == Label.DRIVABLE, drivable),
        "false_obstacle_rate": float(np.sum(drivable & (p == Label.OBSTACLE)) / max(drivable.sum(), 1)),
        "coverage": float(np.mean((p == Label.DRIVABLE) | (p == Label.OBSTACLE))) if p.size else 0.0,
    }
    return out


def cliff_edge_recall(cell_labels: np.ndarray, origin, resolution: float, edges: np.ndarray,
                      normals: np.ndarray, *, sensor_xy=(0.0, 0.0), max_range: float = 3.5,
                      piece: float = 0.10, reach: float = 0.15) -> tuple[float, int]:
    """Share of the ``piece``-long parts of the cliff edges (within ``max_range``) that have an
    obstacle cell within ``reach`` on their near side. Returns (recall, pieces)."""
    found = total = 0
    h, w = cell_labels.shape
    for (a, b), n in zip(np.asarray(edges, float), np.asarray(normals, float)):
        length = float(np.linalg.norm(b - a))
        k = max(int(np.floor(length / piece)), 1)
        centres = a + (b - a) * ((np.arange(k) + 0.5) / k)[:, None]
        keep = np.hypot(centres[:, 0] - sensor_xy[0], centres[:, 1] - sensor_xy[1]) <= max_range
        along = (b - a) / length
        for c in centres[keep]:
            # sample the near-side strip: piece wide, reach deep
            s = np.linspace(-piece / 2, piece / 2, 5)
            t = np.linspace(0.0, reach, 7)
            pts = c + s[:, None, None] * along + t[None, :, None] * n
            pts = pts.reshape(-1, 2)
            col = np.floor((pts[:, 0] - origin[0]) / resolution).astype(int)
            row = np.floor((pts[:, 1] - origin[1]) / resolution).astype(int)
            ok = (row >= 0) & (row < h) & (col >= 0) & (col < w)
            total += 1
            if np.any(cell_labels[row[ok], col[ok]] == Label.OBSTACLE):
                found += 1
    return (found / total if total else float("nan")), total


# SemanticKITTI (ECOSYSTEM.md section 5): ground classes of the Patchwork evaluations
KITTI_GROUND = (40, 44, 48, 49, 60, 72)  # road, parking, sidewalk, other-ground, lane-marking, terrain
KITTI_VEGETATION = 70
KITTI_UNLABELED, KITTI_OUTLIER = 0, 1
PATCHWORK_VEGETATION_Z = -1.73 * 3 / 4  # -1.2975 m


def read_kitti_labels(path) -> np.ndarray:
    """Semantic ids (low 16 bits) of a SemanticKITTI ``.label`` file."""
    from pathlib import Path

    from .errors import InputError

    path = Path(path)
    size = path.stat().st_size if path.exists() else -1
    if size < 0:
        raise InputError(path, "no such file")
    if size % 4:
        raise InputError(path, f"size {size} B is not a multiple of 4 B (uint32 labels)")
    return (np.fromfile(path, dtype="<u4") & 0xFFFF).astype(np.int64)


def kitti_ground_scores(pred_ground: np.ndarray, semantic: np.ndarray, z: np.ndarray | None = None,
                        protocol: str = "patchwork++") -> dict:
    """Ground precision, recall and F1 (in %) of one frame as the peers compute them.

    ``patchwork++`` (url-kaist/patchwork-plusplus): ground = road, parking, sidewalk,
    other-ground, lane-marking, terrain; vegetation, unlabeled and outlier points are dropped
    from the estimate. ``patchwork`` (LimHyungTae/patchwork): the same plus vegetation below
    z = -1.2975 m as ground; unlabeled and outlier points dropped from the estimate."""
    pred_ground = np.asarray(pred_ground, bool)
    gt = np.isin(semantic, KITTI_GROUND)
    ignore = np.isin(semantic, (KITTI_UNLABELED, KITTI_OUTLIER))
    if protocol == "patchwork++":
        ignore = ignore | (semantic == KITTI_VEGETATION)
    elif protocol == "patchwork":
        if z is None:
            raise ValueError("the patchwork protocol needs z")
        gt = gt | ((semantic == KITTI_VEGETATION) & (z < PATCHWORK_VEGETATION_Z))
    else:
        raise ValueError(f"unknown protocol {protocol!r} (patchwork, patchwork++)")
    tp = int(np.sum(pred_ground & gt))
    est = int(np.sum(pred_ground & ~ignore))
    n_gt = int(gt.sum())
    p = 100.0 * tp / est if est else float("nan")
    r = 100.0 * tp / n_gt if n_gt else float("nan")
    f1 = 2 * p * r / (p + r) if p + r > 0 else float("nan")
    return {"precision": p, "recall": r, "f1": f1, "tp": tp, "estimated": est, "ground": n_gt}

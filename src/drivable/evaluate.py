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
                      piece: float = 0.10, reach: float = 0.15,
                      observed_only: bool = False) -> tuple[float, int]:
    """Share of the ``piece``-long parts of the cliff edges (within ``max_range``) that have an
    obstacle cell within ``reach`` on their near side. Returns (recall, pieces).
    ``observed_only``: count only pieces whose near-side strip holds a cell that is not
    unknown (a piece in a shadow, never seen, cannot be found by any method)."""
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
            strip = cell_labels[row[ok], col[ok]]
            if observed_only and np.all(strip == Label.UNKNOWN):
                continue
            total += 1
            if np.any(strip == Label.OBSTACLE):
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
    union = est + n_gt - tp
    iou = 100.0 * tp / union if union else float("nan")
    return {"precision": p, "recall": r, "f1": f1, "iou": iou, "tp": tp, "estimated": est,
            "ground": n_gt}


SWEEP_BANDS = ((0.0, 1.0), (1.0, 2.0), (2.0, 3.5))
LIDAR_BANDS = ((0.0, 10.0), (10.0, 20.0), (20.0, 40.0), (40.0, np.inf))


def _band_name(lo: float, hi: float) -> str:
    return f"{lo:g}-{hi:g} m" if np.isfinite(hi) else f"{lo:g}+ m"


def evaluate_sim(pred: np.ndarray, truth, grid: dict | None = None, max_range: float = 3.5) -> dict:
    """Scores of per-reading ``pred`` against a simulator :class:`~drivable.sim.Truth`, overall
    (within ``max_range``), per distance band, and the cliff-edge recall where ``grid``
    (``labels``, ``origin``, ``resolution``) is given."""
    pts = truth.points.reshape(-1, 3)
    dist = np.hypot(pts[:, 0], pts[:, 1])
    out = {"kind": "simulator", "scene": truth.scene,
           "overall": reading_scores(pred, truth.labels, dist <= max_range), "bands": {}}
    for lo, hi in SWEEP_BANDS:
        out["bands"][_band_name(lo, hi)] = reading_scores(pred, truth.labels, (dist >= lo) & (dist < hi))
    if grid is not None:
        rec, pieces = cliff_edge_recall(grid["labels"], grid["origin"], float(grid["resolution"]),
                                        truth.cliff_edges, truth.cliff_normals, max_range=max_range)
        out["cliff_edge_recall"] = rec
        out["cliff_edge_pieces"] = pieces
    return out


def evaluate_kitti(pred: np.ndarray, semantic: np.ndarray, points: np.ndarray | None = None,
                   protocol: str = "patchwork++") -> dict:
    """One SemanticKITTI frame: ground (= our drivable) scores in % by ``protocol``, obstacle
    scores (labelled non-ground points, ignored classes left out), coverage, and per distance
    band where ``points`` are given."""
    pred = np.asarray(pred).reshape(-1)
    if pred.size != semantic.size:
        raise ValueError(f"{pred.size} predictions for {semantic.size} labels")
    z = None if points is None else points[:, 2]
    if protocol == "patchwork" and z is None:
        raise ValueError("the patchwork protocol needs the points (for the vegetation height)")
    ground = pred == Label.DRIVABLE
    out = {"kind": "semantickitti", "protocol": protocol,
           "ground": kitti_ground_scores(ground, semantic, z, protocol)}
    ignore = np.isin(semantic, (KITTI_UNLABELED, KITTI_OUTLIER))
    if protocol == "patchwork++":
        ignore |= semantic == KITTI_VEGETATION
        gt_ground = np.isin(semantic, KITTI_GROUND)
    else:
        gt_ground = np.isin(semantic, KITTI_GROUND) | ((semantic == KITTI_VEGETATION)
                                                      & (z < PATCHWORK_VEGETATION_Z))
    keep = ~ignore
    ob = binary_scores((pred == Label.OBSTACLE)[keep], (~gt_ground)[keep])
    out["obstacle"] = {k: (100.0 * v if k in ("precision", "recall", "f1", "iou") else v)
                       for k, v in ob.items()}
    out["coverage"] = 100.0 * float(np.mean(np.isin(pred[keep], (Label.DRIVABLE, Label.OBSTACLE))))
    if points is not None:
        dist = np.hypot(points[:, 0], points[:, 1])
        out["bands"] = {}
        for lo, hi in LIDAR_BANDS:
            sel = (dist >= lo) & (dist < hi)
            out["bands"][_band_name(lo, hi)] = kitti_ground_scores(ground[sel], semantic[sel],
                                                                   None if z is None else z[sel],
                                                                   protocol)
    return out


def mean_over_frames(frames: dict) -> dict:
    """Per-frame scores -> means per sequence, then over sequences (as the Patchwork
    evaluation scripts compute them). ``frames`` maps (sequence, frame) to
    :func:`evaluate_kitti` results."""
    keys = ("precision", "recall", "f1", "iou")
    seqs: dict = {}
    for (seq, _), res in frames.items():
        seqs.setdefault(seq, []).append(res)
    per_seq = {seq: {k: float(np.nanmean([r["ground"][k] for r in rs])) for k in keys}
               for seq, rs in seqs.items()}
    return {"sequences": per_seq,
            "mean": {k: float(np.nanmean([v[k] for v in per_seq.values()])) for k in keys},
            "n_frames": len(frames)}

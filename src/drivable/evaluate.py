"""Scores of predictions against truth: per reading, per cliff edge, per distance band, and
SemanticKITTI ground as the Patchwork evaluations compute it; and finding the prediction,
the truth and the scan behind each frame on disk."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError
from .grid import GridSpec
from .io.npz import read_npy, read_npz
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
    return {
        "precision": precision,
        "recall": recall,
        "f1": f1,
        "iou": iou,
        "tp": tp,
        "fp": fp,
        "fn": fn,
    }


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
        "false_obstacle_rate": float(
            np.sum(drivable & (p == Label.OBSTACLE)) / max(drivable.sum(), 1)
        ),
        "coverage": float(np.mean((p == Label.DRIVABLE) | (p == Label.OBSTACLE)))
        if p.size
        else 0.0,
    }
    return out


def cliff_edge_recall(
    cell_labels: np.ndarray,
    origin,
    resolution: float,
    edges: np.ndarray,
    normals: np.ndarray,
    *,
    sensor_xy=(0.0, 0.0),
    max_range: float = 3.5,
    piece: float = 0.10,
    reach: float = 0.15,
    observed_only: bool = False,
) -> tuple[float, int]:
    """Share of the ``piece``-long parts of the cliff edges (within ``max_range``) that have an
    obstacle cell within ``reach`` on their near side. Returns (recall, pieces).
    ``observed_only``: count only pieces whose near-side strip holds a cell that is not
    unknown (a piece in a shadow, never seen, cannot be found by any method)."""
    found = total = 0
    spec = GridSpec((float(origin[0]), float(origin[1])), float(resolution), cell_labels.shape)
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
            row, col, ok = spec.cell_index(pts.reshape(-1, 2))
            strip = cell_labels[row[ok], col[ok]]
            if observed_only and np.all(strip == Label.UNKNOWN):
                continue
            total += 1
            if np.any(strip == Label.OBSTACLE):
                found += 1
    return (found / total if total else float("nan")), total


# SemanticKITTI: ground classes of the Patchwork evaluations
KITTI_GROUND = (
    40,
    44,
    48,
    49,
    60,
    72,
)  # road, parking, sidewalk, other-ground, lane-marking, terrain
KITTI_VEGETATION = 70
KITTI_UNLABELED, KITTI_OUTLIER = 0, 1
PATCHWORK_VEGETATION_Z = -1.73 * 3 / 4  # -1.2975 m


def read_kitti_labels(path) -> np.ndarray:
    """Semantic ids (low 16 bits) of a SemanticKITTI ``.label`` file."""
    path = Path(path)
    size = path.stat().st_size if path.exists() else -1
    if size < 0:
        raise InputError(path, "no such file")
    if size % 4:
        raise InputError(path, f"size {size} B is not a multiple of 4 B (uint32 labels)")
    return (np.fromfile(path, dtype="<u4") & 0xFFFF).astype(np.int64)


def kitti_ground_truth(semantic: np.ndarray, z: np.ndarray | None, protocol: str):
    """True ground and the points left out, per point, by the peers' rules.

    ``patchwork++`` (url-kaist/patchwork-plusplus): ground = road, parking, sidewalk,
    other-ground, lane-marking, terrain; vegetation, unlabeled and outlier points are left
    out. ``patchwork`` (LimHyungTae/patchwork): the same plus vegetation below z = -1.2975 m
    as ground; unlabeled and outlier points left out."""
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
    return gt, ignore


def kitti_ground_scores(
    pred_ground: np.ndarray,
    semantic: np.ndarray,
    z: np.ndarray | None = None,
    protocol: str = "patchwork++",
) -> dict:
    """Ground precision, recall and F1 (in %) of one frame as the peers compute them (see
    :func:`kitti_ground_truth`): left-out points do not count as estimated ground."""
    pred_ground = np.asarray(pred_ground, bool)
    gt, ignore = kitti_ground_truth(semantic, z, protocol)
    tp = int(np.sum(pred_ground & gt))
    est = int(np.sum(pred_ground & ~ignore))
    n_gt = int(gt.sum())
    p = 100.0 * tp / est if est else float("nan")
    r = 100.0 * tp / n_gt if n_gt else float("nan")
    f1 = 2 * p * r / (p + r) if p + r > 0 else float("nan")
    union = est + n_gt - tp
    iou = 100.0 * tp / union if union else float("nan")
    return {
        "precision": p,
        "recall": r,
        "f1": f1,
        "iou": iou,
        "tp": tp,
        "estimated": est,
        "ground": n_gt,
    }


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
    out = {
        "kind": "simulator",
        "scene": truth.scene,
        "overall": reading_scores(pred, truth.labels, dist <= max_range),
        "bands": {},
    }
    for lo, hi in SWEEP_BANDS:
        out["bands"][_band_name(lo, hi)] = reading_scores(
            pred, truth.labels, (dist >= lo) & (dist < hi)
        )
    if grid is not None:
        rec, pieces = cliff_edge_recall(
            grid["labels"],
            grid["origin"],
            float(grid["resolution"]),
            truth.cliff_edges,
            truth.cliff_normals,
            max_range=max_range,
        )
        out["cliff_edge_recall"] = rec
        out["cliff_edge_pieces"] = pieces
    return out


def evaluate_kitti(
    pred: np.ndarray,
    semantic: np.ndarray,
    points: np.ndarray | None = None,
    protocol: str = "patchwork++",
) -> dict:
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
    out = {
        "kind": "semantickitti",
        "protocol": protocol,
        "ground": kitti_ground_scores(ground, semantic, z, protocol),
    }
    gt_ground, ignore = kitti_ground_truth(semantic, z, protocol)
    keep = ~ignore
    ob = binary_scores((pred == Label.OBSTACLE)[keep], (~gt_ground)[keep])
    out["obstacle"] = {
        k: (100.0 * v if k in ("precision", "recall", "f1", "iou") else v) for k, v in ob.items()
    }
    seen = np.isin(pred[keep], (Label.DRIVABLE, Label.OBSTACLE))
    out["coverage"] = 100.0 * float(seen.mean()) if seen.size else float("nan")
    if points is not None:
        dist = np.hypot(points[:, 0], points[:, 1])
        out["bands"] = {}
        for lo, hi in LIDAR_BANDS:
            sel = (dist >= lo) & (dist < hi)
            out["bands"][_band_name(lo, hi)] = kitti_ground_scores(
                ground[sel], semantic[sel], None if z is None else z[sel], protocol
            )
    return out


def mean_over_frames(frames: dict) -> dict:
    """Per-frame scores -> means per sequence, then over sequences (as the Patchwork
    evaluation scripts compute them). ``frames`` maps (sequence, frame) to
    :func:`evaluate_kitti` results."""
    keys = ("precision", "recall", "f1", "iou")
    seqs: dict = {}

    for (seq, _), res in frames.items():
        seqs.setdefault(seq, []).append(res)
    per_seq = {
        seq: {k: _nanmean([r["ground"][k] for r in rs]) for k in keys} for seq, rs in seqs.items()
    }
    return {
        "sequences": per_seq,
        "mean": {k: _nanmean([v[k] for v in per_seq.values()]) for k in keys},
        "n_frames": len(frames),
    }


# ----------------------------------------------------------------------------- files

PROTOCOLS = ("patchwork++", "patchwork")


def check_labels(labels: np.ndarray, source) -> np.ndarray:
    """Per-reading predictions must be a 1-D integer array of the labels 0-3."""
    if labels.ndim != 1 or labels.dtype.kind not in "iu":
        raise InputError(
            source, f"labels must be a 1-D integer array, got {labels.dtype} {labels.shape}"
        )
    if labels.size and (labels.min() < 0 or labels.max() > max(Label)):
        bad = labels[(labels < 0) | (labels > max(Label))]
        raise InputError(
            source,
            f"{bad.size} labels are not 0-3 (e.g. {int(bad[0])}): "
            "0 unknown, 1 drivable, 2 obstacle, 3 out of range",
        )
    return labels


def load_prediction(pred: Path, stem: str | None = None):
    """Per-reading labels from a ``point_labels.npy`` or a ``classify`` folder (or, for many
    frames, ``PRED/STEM/point_labels.npy`` or ``PRED/STEM.npy``), the folder's grid (labels,
    origin, resolution) where it has one, and the folder."""
    pred = Path(pred)
    if stem is not None:
        for cand in (
            pred / stem / "point_labels.npy",
            pred / f"{stem}.npy",
            pred / stem / f"{stem}.npy",
        ):
            if cand.is_file():
                pred = cand if cand.name != "point_labels.npy" else cand.parent
                break
        else:
            raise InputError(
                pred,
                f"no prediction for frame {stem} (looked for {stem}/"
                f"point_labels.npy and {stem}.npy)",
            )
    folder = pred if pred.is_dir() else None
    path = pred / "point_labels.npy" if folder else pred
    if not path.is_file():
        raise InputError(path, "no such prediction file")
    labels = check_labels(read_npy(path), path)
    grid = None
    if folder is not None and (folder / "grid.npz").is_file():
        z = read_npz(folder / "grid.npz")
        try:
            grid = {
                "labels": np.asarray(z["labels"]),
                "origin": np.asarray(z["origin"], float),
                "resolution": float(z["resolution"]),
            }
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(folder / "grid.npz", f"not a drivable grid ({exc})") from None
        if grid["labels"].ndim != 2 or grid["origin"].shape != (2,):
            raise InputError(folder / "grid.npz", "not a drivable grid (labels H x W, origin x, y)")
    return labels, grid, folder


def read_summary(folder: Path) -> dict | None:
    """A prediction folder's ``summary.json``, None where there is none."""
    path = folder / "summary.json"
    if not path.is_file():
        return None
    try:
        from .io.text import loads_json

        data = loads_json(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise InputError(path, f"not a drivable summary ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise InputError(path, "not a drivable summary (not a JSON object)")
    return data


def scan_points_for(label_path: Path, folder: Path | None, cloud: Path | None):
    """The scan's points, for distance bands: ``cloud`` (a file, or a folder with STEM.bin),
    the input named in the prediction's ``summary.json``, or the ``.bin`` beside the label
    (or, in the SemanticKITTI layout, ``../velodyne/STEM.bin``). None if none is there."""
    from .io import read_cloud

    stem = label_path.stem
    cands = []
    if cloud is not None:
        cands += [cloud] if cloud.is_file() else [cloud / f"{stem}.bin"]
    summary = read_summary(folder) if folder is not None else None
    if summary and isinstance(summary.get("input"), str):
        cands.append(Path(summary["input"]))
    cands += [label_path.with_suffix(".bin"), label_path.parent.parent / "velodyne" / f"{stem}.bin"]
    for c in cands:
        if c.is_file() and c.suffix.lower() == ".bin":
            return read_cloud(c).points
    return None


def evaluate_frame(lab: Path, pred: Path, many: bool, cloud: Path | None, protocol: str):
    """One SemanticKITTI frame: ``((sequence, frame), scores)``."""
    semantic = read_kitti_labels(lab)
    lp, _, folder = load_prediction(pred, lab.stem if many else None)
    if lp.size != semantic.size:
        raise InputError(lab, f"{semantic.size} labels but {lp.size} predictions")
    given = None if cloud is None else cloud if cloud.is_file() else cloud / f"{lab.stem}.bin"
    if given is not None and given.is_file():
        from .io import read_cloud

        pts = read_cloud(given).points
        if len(pts) != lp.size:  # given, and not this frame's scan: no band would be right
            raise InputError(given, f"{len(pts)} points, but {lab.name} labels {lp.size}")
    else:
        pts = scan_points_for(lab, folder, None)
    if pts is not None and len(pts) != lp.size:
        pts = None  # one found beside it that is not this frame's scan
    if protocol == "patchwork" and pts is None:
        raise InputError(lab, "the patchwork protocol needs the scan: give --cloud")
    seq = lab.parent.parent.name if lab.parent.name == "labels" else "all"
    return (seq, lab.stem), evaluate_kitti(lp, semantic, pts, protocol)


def evaluate_paths(
    pred: Path,
    truth: Path,
    protocol: str = "patchwork++",
    cloud: Path | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
) -> dict:
    """Scores of a prediction (file or folder) against a simulator truth, a SemanticKITTI
    ``.label`` or a folder of them (means per frame, then per sequence)."""
    from .sim import read_truth

    pred, truth = Path(pred), Path(truth)
    if protocol not in PROTOCOLS:
        raise InputError(protocol, f"protocol must be one of {', '.join(PROTOCOLS)}")
    if truth.is_dir():
        labels = sorted(truth.rglob("*.label"))
        if not labels:
            raise InputError(truth, "folder holds no .label files")
    elif truth.suffix == ".npz":
        tr = read_truth(truth)
        labels_pred, grid, folder = load_prediction(pred)
        if labels_pred.size != tr.labels.size:
            raise InputError(
                pred, f"{labels_pred.size} predictions for {tr.labels.size} readings of the truth"
            )
        if folder is None and pred.name == "point_labels.npy":  # a classify folder's own file
            folder = pred.parent
        summary = read_summary(folder) if folder is not None else None
        made_from = summary.get("readings_sha256") if summary else None
        if tr.readings_sha256 and isinstance(made_from, str) and made_from != tr.readings_sha256:
            raise InputError(
                pred,
                f"classified from another sweep than {truth.name}'s (its readings differ: "
                "another scene, seed or file)",
            )
        return evaluate_sim(labels_pred, tr, grid)
    elif truth.suffix == ".label":
        labels = [truth]
    elif not truth.exists():
        raise InputError(truth, "no such file")
    else:
        raise InputError(truth, "truth must be a .truth.npz, a .label or a folder of them")
    many = len(labels) > 1
    if workers is None and scheduler is None:
        results = [evaluate_frame(lab, pred, many, cloud, protocol) for lab in labels]
    else:  # thousands of frames: one task a frame, each sending back only its scores
        from .cluster import dask_client

        client, cluster = dask_client(workers, scheduler)
        try:
            results = client.gather(
                client.map(
                    evaluate_frame,
                    labels,
                    pred=pred,
                    many=many,
                    cloud=cloud,
                    protocol=protocol,
                    pure=False,
                )
            )
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    frames = dict(results)
    return {
        "kind": "semantickitti",
        "protocol": protocol,
        "frames": {f"{s}/{f}": r for (s, f), r in frames.items()},
        **mean_over_frames(frames),
    }


def _nanmean(values) -> float:
    """The mean of the finite values; NaN (no warning) where there are none: a frame with no
    ground in it has no ground F1."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def cell_f1(labels: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Drivable and obstacle F1 of a map's cells against the truth's cells (of the same
    grid), over the cells the truth labels."""
    ev = truth > 0
    scores = []
    for cls in (Label.DRIVABLE, Label.OBSTACLE):
        tp = np.sum(ev & (labels == cls) & (truth == cls))
        fp = np.sum(ev & (labels == cls) & (truth != cls))
        fn = np.sum(ev & (labels != cls) & (truth == cls))
        scores.append(float(2 * tp / max(2 * tp + fp + fn, 1)))
    return scores[0], scores[1]

import json
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from drivable.bench import bench_clouds, clouds_markdown
from drivable.cli import app
from drivable.evaluate import (
    binary_scores,
    evaluate_kitti,
    kitti_ground_scores,
    mean_over_frames,
    reading_scores,
)
from drivable.labels import Label

runner = CliRunner()


def test_binary_scores_by_hand():
    pred = np.array([1, 1, 1, 0, 0, 1, 0, 0], bool)
    truth = np.array([1, 1, 0, 1, 0, 1, 1, 0], bool)
    s = binary_scores(pred, truth)  # tp 3, fp 1, fn 2
    assert (s["tp"], s["fp"], s["fn"]) == (3, 1, 2)
    assert s["precision"] == pytest.approx(3 / 4) and s["recall"] == pytest.approx(3 / 5)
    assert s["f1"] == pytest.approx(6 / 9) and s["iou"] == pytest.approx(3 / 6)


def _kitti_case():
    # semantic ids: 40 road, 72 terrain (ground); 70 vegetation; 10 car; 0 unlabeled
    semantic = np.array([40, 40, 40, 72, 70, 70, 10, 10, 0, 0])
    z = np.array([-1.7, -1.7, -1.7, -1.6, -1.5, -0.5, -1.0, -0.5, -1.7, -1.7])
    ground_pred = np.array([1, 1, 0, 1, 1, 0, 1, 0, 1, 0], bool)
    return semantic, z, ground_pred


def test_kitti_protocols_by_hand():
    semantic, z, g = _kitti_case()
    # Patchwork++: GT ground = 4 (road x3, terrain); estimate drops vegetation and unlabeled:
    # estimated = {0, 1, 3, 6} -> 4, tp = 3 -> P 75, R 75
    s = kitti_ground_scores(g, semantic, z, "patchwork++")
    assert (s["tp"], s["estimated"], s["ground"]) == (3, 4, 4)
    assert s["precision"] == pytest.approx(75.0) and s["recall"] == pytest.approx(75.0)
    assert s["f1"] == pytest.approx(75.0) and s["iou"] == pytest.approx(60.0)
    # Patchwork: vegetation below -1.2975 m is ground (index 4): GT 5; estimated drops only
    # unlabeled: {0, 1, 3, 4, 6} -> 5, tp 4 -> P 80, R 80
    s = kitti_ground_scores(g, semantic, z, "patchwork")
    assert (s["tp"], s["estimated"], s["ground"]) == (4, 5, 5)
    assert s["precision"] == pytest.approx(80.0) and s["recall"] == pytest.approx(80.0)


def test_perfect_and_all_unknown_predictions():
    truth = np.array([1, 1, 2, 2, 0, 1], np.uint8)
    perfect = reading_scores(truth, truth)
    assert perfect["obstacle"]["f1"] == 1.0 and perfect["drivable"]["f1"] == 1.0
    assert perfect["coverage"] == 1.0
    unknown = reading_scores(np.zeros(6, np.uint8), truth)
    assert unknown["coverage"] == 0.0
    semantic, z, _ = _kitti_case()
    pred = np.where(np.isin(semantic, (40, 72)), Label.DRIVABLE, Label.OBSTACLE).astype(np.uint8)
    res = evaluate_kitti(pred, semantic, np.column_stack([z, z, z]), "patchwork++")
    assert res["ground"]["f1"] == pytest.approx(100.0)
    assert res["obstacle"]["f1"] == pytest.approx(100.0)


def test_means_per_frame_then_sequence():
    frames = {
        ("00", "a"): {"ground": {"precision": 90, "recall": 90, "f1": 90, "iou": 80}},
        ("00", "b"): {"ground": {"precision": 100, "recall": 100, "f1": 100, "iou": 100}},
        ("01", "c"): {"ground": {"precision": 80, "recall": 80, "f1": 80, "iou": 60}},
    }
    m = mean_over_frames(frames)
    assert m["sequences"]["00"]["f1"] == pytest.approx(95.0)
    assert m["mean"]["f1"] == pytest.approx(87.5)  # (95 + 80) / 2, not (90 + 100 + 80) / 3


def _scan(tmp_path):
    rng = np.random.default_rng(0)
    n = 4000
    pts = np.column_stack(
        [rng.uniform(-20, 20, n), rng.uniform(-20, 20, n), rng.normal(-1.73, 0.02, n), np.zeros(n)]
    ).astype("<f4")
    pts[:300, :2] = rng.uniform(5, 7, (300, 2))
    pts[:300, 2] = rng.uniform(-1.6, 0.0, 300)
    (tmp_path / "000000.bin").write_bytes(pts.tobytes())
    semantic = np.full(n, 40, "<u4")
    semantic[:300] = 10
    (tmp_path / "000000.label").write_bytes(semantic.tobytes())
    return pts


def test_bench_without_patchwork_times_ours(tmp_path, monkeypatch):
    _scan(tmp_path)
    monkeypatch.setitem(sys.modules, "pypatchworkpp", None)  # import fails as if not installed
    res = bench_clouds([tmp_path], runs=2)
    assert not res["peer_installed"]
    entry = res["scans"]["000000.bin"]["methods"]
    assert list(entry) == ["drivable fused"]
    ours = entry["drivable fused"]
    n = res["scans"]["000000.bin"]["points"]
    assert ours["points_per_s"] == pytest.approx(n / ours["ms_median"] * 1000)
    assert entry["drivable fused"]["f1_patchwork++"]["f1"] > 90
    assert "Patchwork++ is not installed" in clouds_markdown(res)


def test_evaluate_command_on_kitti_and_sim(tmp_path):
    _scan(tmp_path)
    out = tmp_path / "pred"
    res = runner.invoke(
        app, ["classify", str(tmp_path / "000000.bin"), "--out", str(out), "--no-pictures"]
    )
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app,
        ["evaluate", str(out), str(tmp_path / "000000.label"), "--json", str(tmp_path / "k.json")],
    )
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "k.json").read_text())
    assert data["mean"]["f1"] > 90 and "bands" in data["frames"]["all/000000"]
    # the simulator's truth, through demo's outputs
    demo = tmp_path / "demo"
    assert runner.invoke(app, ["demo", "--out", str(demo)]).exit_code == 0
    res = runner.invoke(
        app,
        ["evaluate", str(demo), str(demo / "arena.truth.npz"), "--json", str(tmp_path / "s.json")],
    )
    assert res.exit_code == 0, res.output
    sim = json.loads((tmp_path / "s.json").read_text())
    # the obstacle F1 counted by hand from the files: readings within 3.5 m with a truth
    with np.load(demo / "arena.truth.npz") as t:
        truth, hits = t["labels"].reshape(-1), t["points"].reshape(-1, 3)
    pred = np.load(demo / "point_labels.npy")
    keep = (truth > 0) & (np.hypot(hits[:, 0], hits[:, 1]) <= 3.5)
    tp = np.sum(keep & (pred == 2) & (truth == 2))
    fp = np.sum(keep & (pred == 2) & (truth != 2))
    fn = np.sum(keep & (pred != 2) & (truth == 2))
    assert sim["overall"]["readings"] == keep.sum()
    assert sim["overall"]["obstacle"]["f1"] == pytest.approx(2 * tp / (2 * tp + fp + fn))
    # a prediction of the wrong length is an error, not a score
    np.save(tmp_path / "short.npy", np.zeros(5, np.uint8))
    res = runner.invoke(
        app, ["evaluate", str(tmp_path / "short.npy"), str(demo / "arena.truth.npz")]
    )
    assert res.exit_code == 2

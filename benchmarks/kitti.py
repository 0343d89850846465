"""Ground segmentation on SemanticKITTI scans: drivable's fused method against Patchwork++,
side by side in one process, on the same scans.

    python benchmarks/kitti.py DATA_DIR [--runs 10] [--json out.json]

DATA_DIR holds NNNNNN.bin and NNNNNN.label (e.g. shared/data/real/semantickitti_squeezesegv3).
Ground = our "drivable" label; scores by the Patchwork++ protocol (and Patchwork's).
Patchwork++ comes from the optional extra: pip install 'drivable[bench]'.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

from _common import machine, markdown_table, today
from drivable.evaluate import kitti_ground_scores, read_kitti_labels
from drivable.io import read_cloud
from drivable.labels import Label
from drivable.pipeline import classify


def load_peer():
    try:
        import pypatchworkpp
    except ImportError:
        return None
    params = pypatchworkpp.Parameters()
    params.verbose = False
    return pypatchworkpp.patchworkpp(params)


def ours(points4: np.ndarray) -> np.ndarray:
    return classify(points4[:, :3]).point_labels == Label.DRIVABLE


def peer_ground(peer, points4: np.ndarray) -> np.ndarray:
    peer.estimateGround(points4)
    mask = np.zeros(points4.shape[0], bool)
    mask[np.asarray(peer.getGroundIndices(), dtype=np.int64)] = True
    return mask


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if not args.data.is_dir():
        print(f"skipped: {args.data} is not there (real data is not shipped; see README)")
        return 0
    scans = sorted(args.data.glob("*.bin"))
    scans = [s for s in scans if s.with_suffix(".label").exists()]
    if not scans:
        print(f"skipped: no .bin with .label in {args.data}")
        return 0
    peer = load_peer()
    if peer is None:
        print("Patchwork++ is not installed (pip install 'drivable[bench]'): timing ours only")
    rows, out = [], {"machine": machine(), "date": today(), "scans": {}}
    for scan in scans:
        cloud = read_cloud(scan)
        pts4 = np.column_stack([cloud.points, cloud.intensity]).astype(np.float32)
        sem = read_kitti_labels(scan.with_suffix(".label"))
        z = cloud.points[:, 2]
        methods = {"drivable fused": lambda: ours(pts4.astype(np.float64))}
        if peer is not None:
            methods["Patchwork++"] = lambda: peer_ground(peer, pts4)
        masks, times = {}, {k: [] for k in methods}
        for k, fn in methods.items():  # warm-up
            masks[k] = fn()
        for _ in range(args.runs):  # alternate, so both see the same machine state
            for k, fn in methods.items():
                t0 = time.perf_counter()
                fn()
                times[k].append(time.perf_counter() - t0)
        tracemalloc.start()
        ours(pts4.astype(np.float64))
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        res = {}
        for k in methods:
            s = kitti_ground_scores(masks[k], sem, z, "patchwork++")
            s_pw = kitti_ground_scores(masks[k], sem, z, "patchwork")
            t = np.array(times[k]) * 1000
            res[k] = {"patchwork++": s, "patchwork": s_pw, "ms_median": float(np.median(t)),
                      "ms_iqr": float(np.subtract(*np.percentile(t, [75, 25])))}
            rows.append([scan.stem, k, f"{s['precision']:.2f}", f"{s['recall']:.2f}",
                         f"{s['f1']:.2f}", f"{s_pw['f1']:.2f}",
                         f"{np.median(t):.1f} ± {res[k]['ms_iqr']:.1f}",
                         f"{len(cloud) / np.median(t) * 1000 / 1e6:.2f}"])
        res["drivable fused"]["peak_python_mib"] = peak
        if peer is not None:
            res["ratio_ours_over_peer"] = res["drivable fused"]["ms_median"] / res["Patchwork++"]["ms_median"]
        out["scans"][scan.stem] = res
    print(f"SemanticKITTI ground, {len(scans)} scans, {args.runs} runs each after a warm-up, "
          f"{today()}, {machine()}")
    print(f"command: python benchmarks/kitti.py {args.data} --runs {args.runs}\n")
    print(markdown_table(["scan", "method", "P %", "R %", "F1 % (PW++)", "F1 % (PW)",
                          "ms (median ± IQR)", "Mpts/s"], rows))
    for k in ("drivable fused", "Patchwork++"):
        f1 = [out["scans"][s][k]["patchwork++"]["f1"] for s in out["scans"] if k in out["scans"][s]]
        if f1:
            print(f"\nmean F1 (Patchwork++ protocol), {k}: {np.mean(f1):.2f}")
    if peer is not None:
        ratios = [out["scans"][s]["ratio_ours_over_peer"] for s in out["scans"]]
        print(f"time ours / Patchwork++: median {np.median(ratios):.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

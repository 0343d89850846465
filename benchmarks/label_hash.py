"""One hash of every label the classifiers give: the simulator's scenes (all methods, two
seeds), a 2-million-point simulated LiDAR cloud, and the clouds of a data folder (KITTI
``.bin``, ``.pcd``, ``.npy``). A refactoring that changes no decision leaves every hash as it
was.

    python benchmarks/label_hash.py [DATA ...] [--json out.json] [--against old.json]

``--against`` compares with a saved run and exits 1 on any difference.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

import drivable
from drivable.classifiers import METHODS
from drivable.sim import SCENES, build_scene, simulate_sweep
from drivable.sim.lidar import simulate_lidar, street

SEEDS = (0, 1)
CLOUD_SUFFIXES = (".bin", ".pcd", ".npy", ".ply", ".las")


def _digest(result) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(result.point_labels).tobytes())
    h.update(np.ascontiguousarray(result.grid.labels).tobytes())
    return h.hexdigest()[:16]


def scene_hashes() -> dict:
    out = {}
    for name in SCENES:
        for seed in SEEDS:
            sweep, _ = simulate_sweep(build_scene(name, seed=seed), seed=seed)
            for method in METHODS:
                out[f"scene/{name}/{seed}/{method}"] = _digest(
                    drivable.classify(sweep, method=method)
                )
    return out


def big_cloud_hash() -> dict:
    # 64 rings x 32768 azimuths of a street: about 2 M points
    rng = np.random.default_rng(7)
    points, _, _ = simulate_lidar(street(rng, 1.73), 1.73, rings=64, azimuths=32768, seed=7)
    res = drivable.classify(points)
    return {f"cloud/street-{len(points)}/fused": _digest(res)}


def data_hashes(folders: list[Path]) -> dict:
    out = {}
    for folder in folders:
        files = sorted(p for p in folder.rglob("*") if p.suffix in CLOUD_SUFFIXES)
        for path in files:
            cloud = drivable.read_cloud(path)
            for method in ("fused", "variance"):
                key = f"data/{path.parent.name}/{path.name}/{method}"
                out[key] = _digest(drivable.classify(cloud, method=method))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, nargs="*", help="folders of clouds")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--against", type=Path, default=None)
    args = ap.parse_args()
    hashes = {**scene_hashes(), **big_cloud_hash(), **data_hashes(args.data)}
    for key, value in hashes.items():
        print(f"{value}  {key}")
    if args.json:
        args.json.write_text(json.dumps(hashes, indent=1) + "\n")
    if args.against:
        old = json.loads(args.against.read_text())
        changed = [k for k in sorted(set(old) | set(hashes)) if old.get(k) != hashes.get(k)]
        for key in changed:
            print(f"changed: {key}: {old.get(key)} -> {hashes.get(key)}", file=sys.stderr)
        print(f"{len(hashes)} hashes, {len(changed)} changed", file=sys.stderr)
        return 1 if changed else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())

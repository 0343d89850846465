"""Speed of the fused method on LiDAR scans, side by side with Patchwork++ in one process,
one thread: the default path (the sensor's height found from the data), the told path (the
height given, as Patchwork++ is given its own) and the peer, alternating; then how the time
grows with the number of points and with the grid's extent (a log-log picture), and the
peak RSS of a 10-million-point cloud.

    python benchmarks/speed.py [DATA[:HEIGHT] ...] [--runs 10] [--rounds 3]
        [--scaling] [--plot docs/speed_scaling.png] [--rss] [--json out.json]

DATA: a folder of KITTI ``.bin`` scans or a cloud file; HEIGHT (m) is the sensor's height
both sides are told (default 1.723, Patchwork++'s own and KITTI's; the shared 128-beam PCD's
repository configures 1.5, and its ground lies at z = 0: give it as ``FILE:1.5:ground``, its
points lowered by 1.5 m into the sensor's frame). A simulated nuScenes-like 32-beam scan (an
HDL-32E's rings, -30.67 to +10.67 deg, 1084 azimuths, 1.84 m up, in the simulator's street) is
always added.
Patchwork++ comes from ``pip install 'drivable[bench]'``; without it ours are timed alone.

Every ratio is the median over ``--rounds`` rounds (each round: the median of ``--runs``
calls of each, the three in a new seeded order every time), with the lowest and highest
round beside it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from drivable import classify, set_threads
from drivable.bench import (
    PEER,
    load_peer,
    machine,
    markdown_table,
    synthetic_ground_cloud,
    today,
)
from drivable.config import make_config
from drivable.io import CLOUD_SUFFIXES, read_cloud
from drivable.sim.lidar import simulate_lidar, street

KITTI_HEIGHT = 1.723  # Patchwork++'s default sensor_height (KITTI's Velodyne)
NUSCENES_HEIGHT = 1.84  # nuScenes' LIDAR_TOP above the ground, about (its calibration)
HDL32_ELEVATION = (-30.67, 10.67)  # deg, the HDL-32E's lowest and highest ring (datasheet)
HDL32_AZIMUTHS = 1084  # columns of a turn at 20 Hz (nuScenes' ~34k points a scan)
STAGES = ("grid", "variance", "pca", "fusion")
SCALING_POINTS = (10_000, 30_000, 100_000, 300_000, 1_000_000, 3_000_000, 10_000_000)
SCALING_EXTENTS = (10.0, 20.0, 40.0, 80.0, 160.0)  # half-widths, m, of 1 M points


def inputs(specs: list[str]) -> list[dict]:
    """The scans to time: each DATA[:HEIGHT[:ground]] (a folder's clouds one by one), then
    the simulated 32-beam scan. ``:ground``: the cloud's origin lies on the ground under the
    sensor (the 128-beam PCD: its ground at z = 0), so its points are moved into the frame
    of a sensor HEIGHT up, where both methods look for the ground at -HEIGHT."""
    out = []
    for spec in specs:
        path, _, told = spec.partition(":")
        height, _, frame = told.partition(":")
        if frame not in ("", "ground"):
            raise SystemExit(f"speed.py: {spec}: after the height only ':ground' is known")
        height = float(height) if height else KITTI_HEIGHT
        p = Path(path)
        files = sorted(q for q in p.iterdir() if q.suffix in CLOUD_SUFFIXES) if p.is_dir() else [p]
        for f in files:
            cloud = read_cloud(f)
            points = np.array(cloud.points, np.float64)
            if frame == "ground":
                points[:, 2] -= height
            out.append(
                {
                    "name": f"{f.parent.name}/{f.name}",
                    "points": points,
                    "intensity": cloud.intensity,
                    "height": height,
                }
            )
    rng = np.random.default_rng(32)
    pts, _, _ = simulate_lidar(
        street(rng, NUSCENES_HEIGHT),
        NUSCENES_HEIGHT,
        rings=32,
        azimuths=HDL32_AZIMUTHS,
        elevation_deg=HDL32_ELEVATION,
        max_range=70.0,
        seed=32,
    )
    out.append(
        {"name": "simulated 32-beam (nuScenes-like)", "points": pts, "intensity": None,
         "height": NUSCENES_HEIGHT}
    )  # fmt: skip
    return out


def compare(scan: dict, runs: int, rounds: int) -> dict:
    """The default path, the told path and Patchwork++, alternating, ``rounds`` times."""
    pts = scan["points"]
    inten = scan["intensity"] if scan["intensity"] is not None else np.zeros(len(pts))
    pts4 = np.column_stack([pts, inten]).astype(np.float32)
    default = make_config("lidar")
    told = make_config("lidar", {"robot": {"sensor_height": scan["height"]}})
    peer = load_peer(scan["height"])
    fns = {
        "default": lambda: classify(pts, config=default),
        "told": lambda: classify(pts, config=told),
    }
    if peer is not None:
        fns[PEER] = lambda: peer(pts4)
    for fn in fns.values():  # warm-up: compiled kernels loaded, buffers sized
        fn()
    per_round, stages = [], {k: {s: [] for s in STAGES} for k in ("default", "told")}
    # a new order each call round (seeded): in a fixed one, the path after Patchwork++ would
    # always find the caches cold and the one after the other path warm
    order = np.random.default_rng(0)
    names = list(fns)
    for _ in range(rounds):
        times = {k: [] for k in fns}
        for _ in range(runs):
            for k in order.permutation(names):
                fn = fns[k]
                t0 = time.perf_counter()
                r = fn()
                times[k].append(time.perf_counter() - t0)
                if k in stages:
                    for s in STAGES:
                        stages[k][s].append(r.seconds.get(s, 0.0))
        per_round.append({k: 1000 * float(np.median(v)) for k, v in times.items()})
    out = {"points": len(pts), "height": scan["height"], "rounds": per_round}
    out["ms"] = {k: float(np.median([r[k] for r in per_round])) for k in fns}
    out["stages_ms"] = {
        k: {s: 1000 * float(np.median(v)) for s, v in st.items()} for k, st in stages.items()
    }
    ratio_pairs = [("default", "told")]
    if peer is not None:
        ratio_pairs += [("told", PEER), ("default", PEER)]
    out["ratios"] = {}
    for a, b in ratio_pairs:
        each = [r[a] / r[b] for r in per_round]
        out["ratios"][f"{a}/{b}"] = {
            "median": float(np.median(each)),
            "min": float(min(each)),
            "max": float(max(each)),
        }
    est = classify(pts, config=default).sensor_height
    out["estimated_height"] = est.height
    return out


def comparison_markdown(results: dict) -> str:
    def ratio(r, key):
        if key not in r["ratios"]:
            return "-"
        q = r["ratios"][key]
        return f"{q['median']:.2f} ({q['min']:.2f}–{q['max']:.2f})"

    rows = []
    for name, r in results.items():
        rows.append(
            [
                name,
                f"{r['points']:,}",
                f"{r['ms']['default']:.1f}",
                f"{r['ms']['told']:.1f}",
                f"{r['ms'][PEER]:.1f}" if PEER in r["ms"] else "-",
                ratio(r, "default/told"),
                ratio(r, f"told/{PEER}"),
                ratio(r, f"default/{PEER}"),
            ]
        )
    head = ["scan", "points", "default ms", "told ms", f"{PEER} ms", "default / told"]
    head += [f"told / {PEER}", f"default / {PEER}"]
    text = markdown_table(head, rows)
    stage_rows = []
    for name, r in results.items():
        for path in ("default", "told"):
            st = r["stages_ms"][path]
            stage_rows.append([name, path, *(f"{st[s]:.1f}" for s in STAGES)])
    return (
        text
        + "\n\nper stage (ms, median of every call):\n\n"
        + markdown_table(["scan", "path", *STAGES], stage_rows)
    )


def timed_stages(points: np.ndarray, config, runs: int) -> dict:
    """Median ms per stage and in all of ``runs`` calls after a warm-up, and the occupied
    cells."""
    r = classify(points, config=config)
    per = {s: [] for s in (*STAGES, "total")}
    for _ in range(runs):
        t0 = time.perf_counter()
        r = classify(points, config=config)
        per["total"].append(time.perf_counter() - t0)
        for s in STAGES:
            per[s].append(r.seconds.get(s, 0.0))
    out = {s: 1000 * float(np.median(v)) for s, v in per.items()}
    out["occupied_cells"] = int(np.count_nonzero(r.grid.layers["count"]))
    out["cells"] = int(r.grid.labels.size)
    out["points"] = len(points)
    return out


def scaling(runs: int) -> dict:
    """Time per stage against the number of points (a square of 70 m half-width, 0.4 m
    cells) and against the grid's extent (1 M points over squares of 10-160 m half-width,
    the range limit raised to hold them), the default path."""
    by_points = []
    for n in SCALING_POINTS:
        pts = synthetic_ground_cloud(n)
        by_points.append(
            timed_stages(pts, make_config("lidar"), max(2, runs // (1 + n // 1_000_000)))
        )
        print(f"  {n:>10,} points: {by_points[-1]['total']:.1f} ms", file=sys.stderr)
    by_extent = []
    for half in SCALING_EXTENTS:
        pts = synthetic_ground_cloud(1_000_000, half)
        config = make_config("lidar", {"grid": {"max_range": half * 1.5}})
        by_extent.append(timed_stages(pts, config, max(2, runs // 3)))
        by_extent[-1]["half_extent_m"] = half
        print(f"  half-width {half:>5.0f} m: {by_extent[-1]['total']:.1f} ms", file=sys.stderr)
    return {"by_points": by_points, "by_extent": by_extent}


def growth(rows: list[dict], x_key: str, lo: float) -> dict:
    """The log-log slope of each stage's time against ``x_key`` over the rows with ``x`` of
    at least ``lo`` (where the fixed costs no longer hide the growth): 1 is linear."""
    use = [r for r in rows if r[x_key] >= lo]
    x = np.log([r[x_key] for r in use])
    return {s: float(np.polyfit(x, np.log([r[s] for r in use]), 1)[0]) for s in (*STAGES, "total")}


def scaling_markdown(sc: dict) -> str:
    rows = [
        [
            f"{r['points']:,}",
            f"{r['occupied_cells']:,}",
            *(f"{r[s]:.1f}" for s in (*STAGES, "total")),
        ]
        for r in sc["by_points"]
    ]
    text = markdown_table(["points", "occupied cells", *STAGES, "total ms"], rows)
    rows = [
        [f"{r['half_extent_m']:.0f}", f"{r['occupied_cells']:,}", f"{r['cells']:,}",
         *(f"{r[s]:.1f}" for s in (*STAGES, "total"))]
        for r in sc["by_extent"]
    ]  # fmt: skip
    text += "\n\n1,000,000 points over a wider square each time:\n\n" + markdown_table(
        ["half-width m", "occupied cells", "grid cells", *STAGES, "total ms"], rows
    )
    gp = growth(sc["by_points"], "points", 300_000)
    ge = growth(sc["by_extent"], "occupied_cells", 10_000)
    text += "\n\nlog-log slope (1 = linear), from 300k points / 10k occupied cells up:\n\n"
    text += markdown_table(
        ["against", *STAGES, "total"],
        [
            ["points", *(f"{gp[s]:.2f}" for s in (*STAGES, "total"))],
            ["occupied cells", *(f"{ge[s]:.2f}" for s in (*STAGES, "total"))],
        ],
    )
    return text


def plot(sc: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for ax, rows, key, label in (
        (axes[0], sc["by_points"], "points", "points in the scan"),
        (axes[1], sc["by_extent"], "occupied_cells", "occupied cells (1 M points, wider squares)"),
    ):
        x = np.array([r[key] for r in rows], float)
        for s, style in zip((*STAGES, "total"), ("-o", "-s", "-^", "-v", "-D")):
            ax.loglog(x, [max(r[s], 1e-3) for r in rows], style, label=s, ms=4,
                      lw=2.2 if s == "total" else 1.2)  # fmt: skip
        ref = np.array([x[0], x[-1]])
        total0 = rows[-1]["total"] * ref / x[-1]
        ax.loglog(ref, total0, "k:", lw=1, label="linear")
        ax.set_xlabel(label)
        ax.set_ylabel("ms, one thread")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_title("time against points (70 m square, 0.4 m cells)")
    axes[1].set_title("time against the grid's occupied cells")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"drivable fused, default path: {today()}, {machine()}", fontsize=9)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="*", help="DATA[:HEIGHT]")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scaling", action="store_true")
    ap.add_argument("--plot", type=Path, default=None)
    ap.add_argument("--rss", action="store_true", help="peak RSS of a 10 M-point cloud")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    for spec in args.data:
        if not Path(spec.partition(":")[0]).exists():
            print(f"skipped {spec}: not found (real data is not shipped with drivable)")
    specs = [s for s in args.data if Path(s.partition(":")[0]).exists()]
    set_threads(1)  # Patchwork++ runs on one thread: so do we, here
    results = {scan["name"]: compare(scan, args.runs, args.rounds) for scan in inputs(specs)}
    command = " ".join(["python benchmarks/speed.py", *args.data])
    print(
        f"One thread, {args.runs} calls of each a round in a new order each time, "
        f"{args.rounds} rounds, {today()}, {machine()}\n"
        f"command: {command} --runs {args.runs} --rounds {args.rounds}\n"
    )
    print(comparison_markdown(results))
    out = {"date": today(), "machine": machine(), "scans": results}
    if args.scaling:
        sc = scaling(args.runs)
        out["scaling"] = sc
        print("\nscaling (default path, one thread, ms, median):\n")
        print(scaling_markdown(sc))
        if args.plot:
            plot(sc, args.plot)
            print(f"\nthe log-log picture: {args.plot.name}")
    set_threads(None)
    if args.rss:
        sys.path.insert(0, str(Path(__file__).parent))
        from stages import cli_rss

        print("\n" + cli_rss(synthetic_ground_cloud(10_000_000).astype(np.float32)))
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

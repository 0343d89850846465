"""Benchmarks: our methods and, where installed, Patchwork++ on the same scans in the same
process, alternating, after a warm-up; per-stage times on sweeps; and the thesis' comparison
(4.3.4) of which method finds which obstacle type, measured on the simulator's scenes."""

from __future__ import annotations

import datetime
import os
import platform
import time
import tracemalloc
from pathlib import Path

import numpy as np

from .classifiers import METHODS
from .errors import InputError
from .evaluate import cliff_edge_recall, kitti_ground_scores, read_kitti_labels, reading_scores
from .io import CLOUD_SUFFIXES, read_cloud
from .labels import Label
from .names import DEFAULT_METHOD
from .pipeline import classify

PEER = "Patchwork++"


def machine() -> str:
    """Cores, CPU model and Python version of this machine."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}, Python {platform.python_version()}"


def today() -> str:
    return datetime.date.today().isoformat()


def markdown_table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def load_peer(sensor_height: float | None = None):
    """Patchwork++ (``pip install 'drivable[bench]'``) as a function points -> ground mask,
    or None where it is not installed. ``sensor_height`` (m): its parameter of that name
    (default its own, 1.723 m, KITTI's)."""
    try:
        import pypatchworkpp
    except ImportError:
        return None
    params = pypatchworkpp.Parameters()
    params.verbose = False
    if sensor_height is not None:
        params.sensor_height = float(sensor_height)
    peer = pypatchworkpp.patchworkpp(params)

    def ground(points4: np.ndarray) -> np.ndarray:
        peer.estimateGround(np.ascontiguousarray(points4, np.float32))
        mask = np.zeros(points4.shape[0], bool)
        mask[np.asarray(peer.getGroundIndices(), dtype=np.int64)] = True
        return mask

    return ground


def synthetic_ground_cloud(n: int, half_extent: float = 70.0, seed: int = 0) -> np.ndarray:
    """``n`` points ``[n, 3]`` of a flat ground 1.73 m below the sensor (3 cm noise) over a
    square of ``half_extent`` metres about it, 5 % of them on 60 boxes of 2 x 2 m standing
    on it (up to 2 m high): a cloud of any size for speed and memory, seeded."""
    rng = np.random.default_rng(seed)
    h = float(half_extent)
    pts = np.column_stack(
        [rng.uniform(-h, h, n), rng.uniform(-h, h, n), rng.normal(-1.73, 0.03, n)]
    )
    box = rng.random(n) < 0.05
    centres = rng.uniform(-h * 6 / 7, h * 6 / 7, size=(60, 2))  # 60 m of 70
    which = rng.integers(0, 60, box.sum())
    pts[box, :2] = centres[which] + rng.uniform(-1, 1, (box.sum(), 2))
    pts[box, 2] = rng.uniform(-1.7, 0.3, box.sum())
    return pts


def time_alternating(methods: dict, runs: int) -> dict:
    """Each function once as a warm-up, then ``runs`` rounds calling them in turn, so all see
    the same state of a shared, noisy machine. Returns seconds per call per method."""
    for fn in methods.values():
        fn()
    times = {k: [] for k in methods}
    for _ in range(runs):
        for k, fn in methods.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return times


def peak_mib(fn) -> float:
    """Peak memory that Python's allocator traced while ``fn`` ran, MiB (its scratch arrays
    included: the buffers kept from earlier calls are dropped first)."""
    from ._workspace import release

    release()
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def _cloud_files(data: list[Path]) -> list[Path]:
    files = []
    for p in data:
        if p.is_dir():
            files += sorted(q for q in p.iterdir() if q.suffix.lower() in CLOUD_SUFFIXES)
        elif p.suffix.lower() in CLOUD_SUFFIXES:
            files.append(p)
    return files


def bench_clouds(
    data: list[Path],
    runs: int = 10,
    methods=("fused",),
    peer: bool = True,
    sensor_height: float | None = None,
) -> dict:
    """Time (and, where a ``.label`` lies beside a scan, score) our methods and Patchwork++ on
    each cloud; ``sensor_height`` (m) goes to ours, as Patchwork++ gets its own. Returns a
    JSON-able dict with per-scan rows and a summary."""
    from ._threads import set_threads
    from .config import make_config

    peer_fn = load_peer() if peer else None
    config = make_config("lidar", {"robot": {"sensor_height": sensor_height}})
    set_threads(1)  # Patchwork++ runs on one thread: so do we, here
    try:
        return _bench_clouds(data, runs, methods, peer_fn, config, sensor_height)
    finally:
        set_threads(None)


def _bench_clouds(data, runs, methods, peer_fn, config, sensor_height) -> dict:
    out = {
        "date": today(),
        "machine": machine(),
        "runs": runs,
        "peer_installed": peer_fn is not None,
        "sensor_height": sensor_height,
        "scans": {},
    }
    for path in _cloud_files(data):
        cloud = read_cloud(path)
        pts = cloud.points
        intensity = cloud.intensity if cloud.intensity is not None else np.zeros(len(cloud))
        pts4 = np.column_stack([pts, intensity]).astype(np.float32)
        label_path = path.with_suffix(".label")
        semantic = read_kitti_labels(label_path) if label_path.exists() else None
        fns = {}
        for m in methods:
            fns[f"drivable {m}"] = lambda m=m, pts=pts: (
                classify(pts, method=m, config=config).point_labels
            )
        if peer_fn is not None:
            fns[PEER] = lambda pts4=pts4: peer_fn(pts4)
        times = time_alternating(fns, runs)
        entry = {"points": len(cloud), "methods": {}}
        for name, fn in fns.items():
            result = fn()
            ground = result if name == PEER else result == Label.DRIVABLE
            t = np.array(times[name]) * 1000
            row = {
                "ms_median": float(np.median(t)),
                "ms_iqr": float(np.subtract(*np.percentile(t, [75, 25]))),
                "points_per_s": float(len(cloud) / np.median(t) * 1000),
            }
            if semantic is not None:
                row["f1_patchwork++"] = kitti_ground_scores(
                    ground, semantic, pts[:, 2], "patchwork++"
                )
                row["f1_patchwork"] = kitti_ground_scores(ground, semantic, pts[:, 2], "patchwork")
            entry["methods"][name] = row
        entry["methods"][f"drivable {methods[0]}"]["peak_mib"] = peak_mib(
            lambda pts=pts: classify(pts, method=methods[0], config=config)
        )
        if peer_fn is not None:
            entry["ratio_ours_over_peer"] = (
                entry["methods"][f"drivable {methods[0]}"]["ms_median"]
                / entry["methods"][PEER]["ms_median"]
            )
        out["scans"][path.name] = entry
    return out


def thread_speedup(data, runs: int = 10, config=None) -> dict:
    """``classify(data)`` timed with one thread and with all cores, alternating (``runs``
    each, after a warm-up): the medians in ms and their ratio."""
    from ._threads import available_cores, set_threads

    cores = available_cores()
    times: dict[int, list] = {1: [], cores: []}
    try:
        for n in times:
            set_threads(n)
            classify(data, config=config)
        for _ in range(runs):
            for n in times:
                set_threads(n)
                t0 = time.perf_counter()
                classify(data, config=config)
                times[n].append(time.perf_counter() - t0)
    finally:
        set_threads(None)
    one, all_ = (1000 * float(np.median(times[n])) for n in (1, cores))
    return {"cores": cores, "ms_one_thread": one, "ms_all_cores": all_, "speedup": one / all_}


def clouds_markdown(res: dict) -> str:
    rows = []
    for scan, entry in res["scans"].items():
        for name, r in entry["methods"].items():
            f1 = r.get("f1_patchwork++")
            f1pw = r.get("f1_patchwork")
            rows.append(
                [
                    scan,
                    name,
                    "-" if f1 is None else f"{f1['precision']:.2f}",
                    "-" if f1 is None else f"{f1['recall']:.2f}",
                    "-" if f1 is None else f"{f1['f1']:.2f}",
                    "-" if f1pw is None else f"{f1pw['f1']:.2f}",
                    f"{r['ms_median']:.1f} ± {r['ms_iqr']:.1f}",
                    f"{r['points_per_s'] / 1e6:.2f}",
                    f"{r['peak_mib']:.0f}" if "peak_mib" in r else "-",
                ]
            )
    text = markdown_table(
        [
            "scan",
            "method",
            "P %",
            "R %",
            "F1 % (PW++)",
            "F1 % (PW)",
            "ms (median ± IQR)",
            "Mpts/s",
            "peak MiB",
        ],
        rows,
    )
    ours = [e["methods"] for e in res["scans"].values()]
    lines = [text, ""]
    for name in ours[0] if ours else {}:
        f1 = [m[name]["f1_patchwork++"]["f1"] for m in ours if "f1_patchwork++" in m[name]]
        if f1:
            lines.append(f"mean ground F1 (Patchwork++ protocol), {name}: {np.mean(f1):.2f}")
    ratios = [
        e["ratio_ours_over_peer"] for e in res["scans"].values() if "ratio_ours_over_peer" in e
    ]
    if ratios:
        lines.append(f"time ours / {PEER}: median {np.median(ratios):.2f}")
    if not res["peer_installed"]:
        lines.append(f"{PEER} is not installed (pip install 'drivable[bench]'): ours timed alone")
    return "\n".join(lines)


def bench_sweep_stages(sweep, runs: int = 10, method: str = "fused") -> dict:
    """Median milliseconds per pipeline stage of ``method`` on one sweep."""
    classify(sweep, method=method)
    per: dict[str, list] = {}
    total = []
    for _ in range(runs):
        t0 = time.perf_counter()
        r = classify(sweep, method=method)
        total.append(time.perf_counter() - t0)
        for k, v in r.seconds.items():
            per.setdefault(k, []).append(v)
    out = {k: 1000 * float(np.median(v)) for k, v in per.items()}
    out["total"] = 1000 * float(np.median(total))
    # the outputs of `classify`: files, then pictures
    import tempfile

    from .outputs import write_pictures, write_result

    with tempfile.TemporaryDirectory() as tmp:  # a scratch folder the benchmark deletes
        t0 = time.perf_counter()
        write_result(r, Path(tmp), source="bench", pictures=False)
        out["outputs (files)"] = 1000 * (time.perf_counter() - t0)
        t0 = time.perf_counter()
        write_pictures(r, Path(tmp))
        out["outputs (pictures)"] = 1000 * (time.perf_counter() - t0)
    return out


THESIS_SCENES = [
    "stepfield",
    "bar",
    "box",
    "wall",
    "floor",
    "ramp15",
    "ramp30",
    "slotted",
    "slotted_box",
    "cliff",
    "cliff_angled",
    "hole",
    "stairs",
    "incline",
    "arena",
]


def thesis_comparison(seeds: int = 5, scenes=THESIS_SCENES, max_range: float = 3.5) -> dict:
    """Per scene and method, means over ``seeds``: obstacle F1 per reading (ambiguous truth
    left out), false obstacles as a share of drivable readings, cliff-edge recall (of all
    pieces, and of the pieces whose near side was seen at all)."""
    from .sim import build_scene, simulate_sweep

    results: dict = {}
    for scene in scenes:
        per = {m: [] for m in METHODS}
        for seed in range(1, seeds + 1):
            sweep, truth = simulate_sweep(build_scene(scene, seed), seed=seed)
            near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= max_range
            for m in METHODS:
                r = classify(sweep, method=m)
                sc = reading_scores(r.point_labels, truth.labels, near)
                edge_args = (
                    r.grid.labels,
                    r.grid.origin,
                    r.grid.resolution,
                    truth.cliff_edges,
                    truth.cliff_normals,
                )
                rec, pieces = cliff_edge_recall(*edge_args, max_range=max_range)
                seen, n_seen = cliff_edge_recall(
                    *edge_args, max_range=max_range, observed_only=True
                )
                per[m].append(
                    (
                        sc["obstacle"]["f1"],
                        sc["false_obstacle_rate"],
                        rec if pieces else np.nan,
                        seen if n_seen else np.nan,
                    )
                )
        with np.errstate(invalid="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                results[scene] = {
                    m: dict(
                        zip(
                            (
                                "obstacle_f1",
                                "false_obstacle_rate",
                                "cliff_edge_recall",
                                "cliff_edge_recall_seen",
                            ),
                            np.nanmean(np.array(v, float), axis=0).tolist(),
                        )
                    )
                    for m, v in per.items()
                }
    return results


TILTS = ((0.0, 0.0), (0.0, 10.0), (0.0, -10.0), (10.0, 0.0), (-10.0, 0.0))


def tilted_robot(seeds: int = 5, scene: str = "arena", tilts=TILTS, max_range=3.5) -> list:
    """The fused method with the robot standing tilted (roll, pitch in degrees) in
    ``scene``: levelled by the gravity its IMU recorded, and in its own frame (no gravity).
    Per tilt, means over ``seeds`` of obstacle F1 and false obstacles (% of drivable)."""
    import dataclasses

    from .sim import build_scene, simulate_sweep

    rows = []
    for tilt in tilts:
        per = {True: [], False: []}
        for seed in range(1, seeds + 1):
            tilted = dataclasses.replace(build_scene(scene, seed), robot_tilt=tilt)
            sweep, truth = simulate_sweep(tilted, seed=seed)
            near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= max_range
            for levelled in (True, False):
                sw = sweep if levelled else dataclasses.replace(sweep, gravity=None)
                sc = reading_scores(classify(sw).point_labels, truth.labels, near)
                per[levelled].append((sc["obstacle"]["f1"], 100 * sc["false_obstacle_rate"]))
        rows.append({"tilt": tilt, **{k: np.mean(v, axis=0).tolist() for k, v in per.items()}})
    return rows


def tilted_markdown(rows: list) -> str:
    def name(tilt):
        roll, pitch = tilt
        if not roll and not pitch:
            return "level"
        return f"roll {roll:+.0f} deg" if roll else f"pitch {pitch:+.0f} deg"

    return markdown_table(
        ["robot", "levelled by gravity: F1 / FP %", "own frame: F1 / FP %"],
        [
            [name(r["tilt"])] + [f"{r[k][0]:.3f} / {r[k][1]:.2f}" for k in (True, False)]
            for r in rows
        ],
    )


def thesis_markdown(res: dict) -> str:
    rows = []
    for scene, per in res.items():
        row = [scene]
        for m in METHODS:
            v = per[m]
            cliff = (
                "-"
                if np.isnan(v["cliff_edge_recall"])
                else (f"{v['cliff_edge_recall']:.2f} ({v['cliff_edge_recall_seen']:.2f})")
            )
            row.append(f"{v['obstacle_f1']:.3f} / {100 * v['false_obstacle_rate']:.2f} / {cliff}")
        rows.append(row)
    return markdown_table(["scene"] + [f"{m} F1 / FP % / cliff (seen)" for m in METHODS], rows)


def run(
    data: list[Path],
    *,
    runs: int = 10,
    methods: tuple[str, ...] = ("fused",),
    sensor_height: float | None = None,
) -> tuple[str, dict]:
    """``drivable bench DATA...``: clouds (and folders of them) against the peer, sweeps per
    stage. Returns the markdown text and the JSON-able results."""
    from .sweep import read_sweep

    for m in methods:
        if m not in METHODS:
            raise InputError(m, f"unknown method (known: {', '.join(METHODS)})")
    for p in data:
        if not p.exists():
            raise InputError(p, "no such file or folder")
    sweeps = [p for p in data if p.suffix == ".npz"]
    clouds = [p for p in data if p.suffix != ".npz"]
    res: dict = {}
    parts = []
    if clouds:
        res["clouds"] = bench_clouds(
            clouds, runs=runs, methods=tuple(methods), sensor_height=sensor_height
        )
        if not res["clouds"]["scans"]:
            raise InputError(clouds[0], "no point clouds found")
        parts.append(clouds_markdown(res["clouds"]))
    for sp in sweeps:
        sweep = read_sweep(sp)
        if sweep.joints is None:
            raise InputError(sp, "sweep has 'pwm' but no 'joints': calibrate it first")
        stages = {m: bench_sweep_stages(sweep, runs, m) for m in methods}
        res.setdefault("sweeps", {})[sp.name] = stages
        all_stages = list(dict.fromkeys(k for st in stages.values() for k in st))
        parts.append(
            f"{sp.name}: ms per stage\n\n"
            + markdown_table(
                ["stage", *methods],
                [
                    [k] + [f"{stages[m].get(k, float('nan')):.2f}" for m in methods]
                    for k in all_stages
                ],
            )
        )
    header = f"{today()}, {machine()}"
    return f"Benchmark, {runs} runs after a warm-up, {header}\n\n" + "\n\n".join(parts), res


def run_scenes(seeds: int = 5) -> tuple[str, dict]:
    """``drivable bench --scenes``: the thesis' comparison table and its results."""
    res = thesis_comparison(seeds)
    return f"Simulated scenes, {seeds} seeds, {today()}, {machine()}\n\n" + thesis_markdown(
        res
    ), res


# ---------------------------------------------------------------------------- random arenas
# targets of issue #30, on the report seeds 1000-1099 (tuning only on seeds 0-49)
def _f1_met(v) -> bool:
    return bool(np.median(v) >= 0.98 and np.percentile(v, 10) >= 0.95)


def _false_met(v) -> bool:
    return bool(np.median(v) <= 0.5 and np.percentile(v, 90) <= 1.0)


def _edge_met(v) -> bool:
    return bool(np.median(v) >= 0.97)


RANDOM_TARGETS = {
    "obstacle_f1": ("median >= 0.98, 10th percentile >= 0.95", _f1_met),
    "false_obstacle_pct": ("median <= 0.5 %, 90th percentile <= 1 %", _false_met),
    "edge_recall_seen": ("median >= 0.97", _edge_met),
    "coverage": ("reported", lambda v: True),
}


def random_arenas(seeds, method: str = DEFAULT_METHOD, max_range: float = 3.5) -> list[dict]:
    """Per random arena (:mod:`drivable.sim.random_arena`): obstacle F1 per reading (None
    where it holds no obstacle), false obstacles (% of drivable readings), the edge recall
    of the pieces whose near side was seen (None where it has no edge), coverage, within
    ``max_range`` of the laser."""
    from .sim.random_arena import simulate_random

    rows = []
    for seed in seeds:
        sweep, truth, arena = simulate_random(seed)
        r = classify(sweep, method=method)
        near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= max_range
        sc = reading_scores(r.point_labels, truth.labels, near)
        grid = (r.grid.labels, r.grid.origin, r.grid.resolution)
        seen, pieces = cliff_edge_recall(
            *grid, truth.cliff_edges, truth.cliff_normals, max_range=max_range, observed_only=True
        )
        has_obstacle = bool(np.any(truth.labels[near] == 2))
        rows.append(
            {
                "seed": seed,
                "arena": arena.describe(),
                "obstacle_f1": sc["obstacle"]["f1"] if has_obstacle else None,
                "false_obstacle_pct": 100.0 * sc["false_obstacle_rate"],
                "edge_recall_seen": seen if pieces else None,
                "coverage": sc["coverage"],
            }
        )
    return rows


def random_markdown(rows: list[dict]) -> str:
    """The distribution over the arenas: median, 10th and 90th percentile, the worst and its
    seed, and the target where there is one."""
    table = []
    for key, (target, met) in RANDOM_TARGETS.items():
        got = [(r[key], r["seed"]) for r in rows if r[key] is not None]
        if not got:
            continue
        v = np.array([g[0] for g in got], float)
        low_is_bad = key != "false_obstacle_pct"
        worst = min(got) if low_is_bad else max(got)
        fmt = "{:.2f}" if key == "false_obstacle_pct" else "{:.3f}"
        table.append(
            [
                key.replace("_", " ") + (" (%)" if key == "false_obstacle_pct" else ""),
                len(v),
                fmt.format(np.median(v)),
                fmt.format(np.percentile(v, 10)),
                fmt.format(np.percentile(v, 90)),
                f"{fmt.format(worst[0])} (seed {worst[1]})",
                target + ("" if target == "reported" else (": met" if met(v) else ": missed")),
            ]
        )
    head = ["measure", "arenas", "median", "10th pct", "90th pct", "worst", "target"]
    return markdown_table(head, table)


def run_random(count: int, first_seed: int = 1000, method: str = DEFAULT_METHOD):
    """``drivable bench --random N``: the distribution over N random arenas from
    ``first_seed``, and the worst arenas named."""
    rows = random_arenas(range(first_seed, first_seed + count), method)
    worst = sorted(
        (r for r in rows if r["obstacle_f1"] is not None), key=lambda r: r["obstacle_f1"]
    )[:5]
    lines = [
        f"Random arenas, seeds {first_seed}-{first_seed + count - 1}, {method}, {today()}, "
        f"{machine()}",
        "",
        random_markdown(rows),
        "",
        "Worst obstacle F1: "
        + "; ".join(f"seed {r['seed']} ({r['arena']}) {r['obstacle_f1']:.3f}" for r in worst),
    ]
    return "\n".join(lines), {"rows": rows}

"""A nodding laser on a moving robot (issue #26): the course scene driven along its lane,
each 2 s nod (20 scans, 0.1 s apart) taken while the robot moves; the sweeps fused into one
log-odds map; the map's cell F1 (drivable and obstacle, mean) against the world's truth.

- standing: the robot stops for each nod, at the pose of its middle scan;
- driving with the per-scan poses (exact odometry, or wheel odometry with 1 % of distance
  and 0.5 deg per metre of drift): every reading at the pose of its own scan;
- driving without them (the behaviour before): the whole sweep at the newest pose, its end;
- driving, each nod taken from near to far, as drivable's laser scanner takes a nod while the
  odometry says the robot drives forward (the rows without "far to near"); a standing robot
  and the "far to near" rows take it from far to near, the plan's own order.

Also the floor's height spread (std of the floor readings' z, m) within a sweep.

    python benchmarks/driving.py [--seeds 0,1,2] [--speeds 0.3,0.6] [--markdown]
    python benchmarks/driving.py --directions --seeds 3,4,5 --speeds 0.1,0.3,0.6 --markdown
    python benchmarks/driving.py --long-nod --seeds 3,4 --speeds 0.1,0.3,0.6 --markdown
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np

from drivable.bench import machine, markdown_table, today
from drivable.evaluate import cell_f1
from drivable.grid import GridSpec
from drivable.hardware import scan_plan
from drivable.maps import LogOddsMap
from drivable.pipeline import classify
from drivable.sim import build_scene, simulate_sweep
from drivable.sim.datasets import DRIVE_TRUTH_CELLS, DRIVE_TRUTH_ORIGIN
from drivable.sim.scanner import drive_along, wheel_odometry
from drivable.sim.truth import CELL, world_cell_truth

SCANS, SCAN_S = 20, 0.1  # a 2 s nod: the example
LENGTH = 8.0  # metres of the lane driven


def floor_spread(result, truth) -> float:
    """The std of z of the readings that hit the floor (by the truth's surface)."""
    floor = [k for k, name in enumerate(truth.surface_names) if name == "floor"]
    hit = np.isin(truth.surface, floor).reshape(-1)
    cloud = result.cloud
    z = np.full(cloud.n_readings, np.nan)
    z[cloud.index] = cloud.points[:, 2]
    z = z[hit]
    return float(np.nanstd(z))


def _hit_cells(truth, pose, spec) -> np.ndarray:
    """The world cells the sweep's readings truly hit (the truth's points are in the laser's
    frame at the middle scan, the robot at ``pose`` then; the course's robot stands level)."""
    pts = truth.points.reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    x, y, yaw = pose
    c, s_ = np.cos(yaw), np.sin(yaw)
    wx = x + c * pts[:, 0] - s_ * pts[:, 1]
    wy = y + s_ * pts[:, 0] + c * pts[:, 1]
    col = np.floor((wx - spec.origin[0]) / spec.resolution).astype(int)
    row = np.floor((wy - spec.origin[1]) / spec.resolution).astype(int)
    inside = (row >= 0) & (row < spec.shape[0]) & (col >= 0) & (col < spec.shape[1])
    out = np.zeros(spec.shape, bool)
    out[row[inside], col[inside]] = True
    return out


def drive(
    scene, speed: float, seed: int, mode: str, both_ways: bool = False, nod: str | None = None
) -> dict:
    """One drive in ``mode`` (standing, exact, noisy, or none: driving without per-scan
    poses): the map's cell F1s, the readings' obstacle F1 and false obstacles within 3.5 m of
    the laser (against each reading's truth), and the floor's height spread. ``nod`` (where
    given) fixes the way each nod runs: far-to-near, near-to-far or both (in turn)."""
    from drivable.evaluate import reading_scores

    way = nod
    sweep_s = SCANS * SCAN_S
    n_sweeps = max(int(LENGTH / (speed * sweep_s)), 1)
    spec = GridSpec(DRIVE_TRUTH_ORIGIN, CELL, (DRIVE_TRUTH_CELLS, DRIVE_TRUTH_CELLS))
    world = LogOddsMap(spec)
    rng = np.random.default_rng(seed + 100)
    times = np.arange(n_sweeps * SCANS) * SCAN_S
    true = drive_along((0.0, 0.0, 0.0), speed, times)
    believed = wheel_odometry(true, rng) if mode == "noisy" else true
    # driving forward, drivable's laser scanner takes the nod from near to far (modules.py);
    # a ROS robot's own nodding laser (both ways) nods as it nods
    nod = scan_plan("nod", SCANS)
    both_ways = both_ways or way == "both"
    if way is None and mode not in ("standing", "exact_far") and not both_ways:
        nod = nod[::-1]
    if way == "near-to-far":
        nod = nod[::-1]
    spreads, reading_f1, false_obstacles = [], [], []
    seen = np.zeros(spec.shape, bool)  # cells a reading truly hit: what any drive could know
    for k in range(n_sweeps):
        rows = slice(k * SCANS, (k + 1) * SCANS)
        mid = k * SCANS + SCANS // 2
        # --both-ways: the laser nods down and back up without pause (a ROS robot's nodding
        # laser); else every sweep the same way, as drivable's directed scans take them
        plan = nod[::-1] if both_ways and k % 2 else nod
        if mode == "standing":
            sweep, truth = simulate_sweep(scene, plan=plan, seed=seed + k, robot_pose=true[mid])
        else:
            sweep, truth = simulate_sweep(
                scene, plan=plan, seed=seed + k, robot_pose=true[rows], odometry=believed[rows]
            )
        if mode == "none":  # the sweep at its end's pose, as before
            sweep = dataclasses.replace(sweep, poses=None)
        result = classify(sweep)
        spreads.append(floor_spread(result, truth))
        seen |= _hit_cells(truth, true[mid], spec)
        near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
        scores = reading_scores(result.point_labels, truth.labels, near)
        reading_f1.append(scores["obstacle"]["f1"])
        false_obstacles.append(scores["false_obstacle_rate"])
        if sweep.poses is not None:
            world.update(result.grid.labels, result.grid.spec, (0.0, 0.0, 0.0))  # in odom
        else:
            at = true[mid] if mode == "standing" else believed[rows][-1]
            world.update(result.grid.labels, result.grid.spec, tuple(at))
    truth_cells = world_cell_truth(scene, np.array(DRIVE_TRUTH_ORIGIN), DRIVE_TRUTH_CELLS)
    drivable, obstacle = cell_f1(world.labels(), truth_cells)
    seen_drivable, seen_obstacle = cell_f1(world.labels(), np.where(seen, truth_cells, 0))
    return {
        "map_drivable_f1": drivable,
        "map_obstacle_f1": obstacle,
        "seen_drivable_f1": seen_drivable,
        "seen_obstacle_f1": seen_obstacle,
        "reading_obstacle_f1": float(np.mean(reading_f1)),
        "false_obstacle_rate": float(np.mean(false_obstacles)),
        "floor_spread_m": float(np.mean(spreads)),
    }


def run(seeds, speeds, both_ways: bool = False) -> list[dict]:
    rows = []
    for speed in speeds:
        modes = ("standing", "exact", "noisy", "none") + (() if both_ways else ("exact_far",))
        for mode in modes:
            runs = [
                drive(build_scene("course", seed), speed, seed, mode, both_ways) for seed in seeds
            ]
            means = {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}
            rows.append({"speed": speed, "mode": mode, **means})
    return rows


WAYS = ("far-to-near", "near-to-far", "both")


def run_directions(seeds, speeds) -> list[dict]:
    """Issue #43's table: each nod far to near, near to far and both ways, at each speed,
    with exact per-scan poses, beside the robot standing for each nod."""
    rows = []
    for speed in speeds:
        for way in ("standing", *WAYS):
            mode = "standing" if way == "standing" else "exact"
            runs = [
                drive(build_scene("course", s), speed, s, mode, nod=None if way == "standing"
                      else way)
                for s in seeds
            ]  # fmt: skip
            means = {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}
            rows.append({"speed": speed, "nod": way, **means})
    return rows


def long_nod(seeds, speeds) -> list[dict]:
    """Issue #43's own case: one long nod, -10 to 45 deg in 0.5 deg steps (111 scans, 10 a
    second; the tilt on the wide servo, which reaches -10 deg), taken while the robot drives
    along the course's lane (1.1 m at 0.1 m/s, 6.6 m at 0.6 m/s), each way, against the same
    nod taken standing at the drive's middle pose: every reading's obstacle F1, false
    obstacles and coverage against its truth."""
    from drivable.evaluate import reading_scores
    from drivable.hardware import ROLL_SERVO, WIDE_SERVO

    servos = (ROLL_SERVO, WIDE_SERVO)  # the thesis' tilt servo reaches -1.4 deg, not -10
    tilt = np.arange(-10.0, 45.01, 0.5)
    ways = {"far-to-near": tilt, "near-to-far": tilt[::-1]}
    rows = []
    for speed in speeds:
        for way in ("standing", *ways):
            runs = []
            for seed in seeds:
                t = ways.get(way, tilt)
                plan = np.column_stack([np.zeros_like(t), t])
                poses = drive_along((0.0, 0.0, 0.0), speed, np.arange(len(t)) * 0.1)
                at = poses[len(t) // 2] if way == "standing" else poses
                sweep, truth = simulate_sweep(
                    build_scene("course", seed), plan=plan, seed=seed, robot_pose=at,
                    servos=servos,
                )  # fmt: skip
                s = reading_scores(classify(sweep).point_labels, truth.labels)
                runs.append(
                    {
                        "reading_obstacle_f1": s["obstacle"]["f1"],
                        "false_obstacle_rate": s["false_obstacle_rate"],
                        "coverage": s["coverage"],
                    }
                )
            means = {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}
            rows.append({"speed": speed, "nod": way, **means})
    return rows


def markdown_long_nod(rows: list[dict], seeds) -> str:
    table = [
        [
            f"{r['speed']:g} m/s",
            r["nod"],
            f"{r['reading_obstacle_f1']:.3f}",
            f"{100 * r['false_obstacle_rate']:.2f}",
            f"{r['coverage']:.3f}",
        ]
        for r in rows
    ]
    head = (
        "course scene, one nod -10 to 45 deg in 0.5 deg steps (111 scans, 11.1 s; the tilt "
        "on the wide servo), exact "
        f"per-scan poses, seeds {','.join(map(str, seeds))}, {today()}, {machine()}\n\n"
    )
    header = ["speed", "nod", "obstacle F1, readings", "false obstacles, %", "coverage"]
    return head + markdown_table(header, table)


def markdown_directions(rows: list[dict], seeds) -> str:
    table = [
        [
            f"{r['speed']:g} m/s",
            r["nod"],
            f"{r['reading_obstacle_f1']:.3f}",
            f"{100 * r['false_obstacle_rate']:.2f}",
            f"{r['map_drivable_f1']:.3f} / {r['map_obstacle_f1']:.3f}",
        ]
        for r in rows
    ]
    head = (
        f"course scene, {LENGTH:g} m of its lane, nods of {SCANS} scans ({SCANS * SCAN_S:g} s), "
        f"exact per-scan poses, seeds {','.join(map(str, seeds))}, {today()}, {machine()}\n\n"
    )
    header = ["speed", "nod", "obstacle F1, readings", "false obstacles, %"]
    return head + markdown_table([*header, "map F1 drivable / obstacle"], table)


NAMES = {
    "standing": "standing for each nod",
    "exact": "driving, per-scan poses, exact odometry",
    "noisy": "driving, per-scan poses, wheel odometry (1 %, 0.5 deg/m)",
    "none": "driving, the whole sweep at its end's pose (before)",
    "exact_far": "driving, per-scan poses, exact odometry, each nod far to near (before)",
}


def markdown(rows: list[dict], seeds, both_ways: bool = False) -> str:
    table = [
        [
            f"{r['speed']:g} m/s",
            NAMES[r["mode"]],
            f"{r['reading_obstacle_f1']:.3f}",
            f"{r['map_drivable_f1']:.3f} / {r['map_obstacle_f1']:.3f}",
            f"{r['seen_drivable_f1']:.3f} / {r['seen_obstacle_f1']:.3f}",
            f"{100 * r['floor_spread_m']:.1f}",
        ]
        for r in rows
    ]
    head = (
        f"course scene, {LENGTH:g} m of its lane, nods of {SCANS} scans ({SCANS * SCAN_S:g} s"
        f"{', down and back up' if both_ways else ', each the same way'}), "
        f"seeds {','.join(map(str, seeds))}, {today()}, {machine()}\n\n"
    )
    header = ["speed", "drive", "obstacle F1, readings", "map F1 drivable / obstacle"]
    header += ["the same, seen cells"]
    return head + markdown_table([*header, "floor spread (cm)"], table)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--speeds", default="0.3,0.6")
    ap.add_argument("--json", default=None)
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument(
        "--both-ways", action="store_true", help="nods down and back up (default: one way)"
    )
    ap.add_argument(
        "--directions",
        action="store_true",
        help="the nod far to near, near to far and both ways at each speed, and standing",
    )
    ap.add_argument(
        "--long-nod", action="store_true", help="issue #43's one long nod while driving"
    )
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    speeds = [float(s) for s in args.speeds.split(",")]
    if args.long_nod:
        rows = long_nod(seeds, speeds)
        print(markdown_long_nod(rows, seeds) if args.markdown else json.dumps(rows, indent=1))
        return 0
    if args.directions:
        rows = run_directions(seeds, speeds)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(rows, fh, indent=1)
        print(markdown_directions(rows, seeds) if args.markdown else json.dumps(rows, indent=1))
        return 0
    rows = run(seeds, speeds, args.both_ways)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    print(markdown(rows, seeds, args.both_ways) if args.markdown else json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

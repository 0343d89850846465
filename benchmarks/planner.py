"""A shortest path on the graded cost (``grid.npz``'s ``cost``, issue #45 item 5): does a
planner that reads the grades take a gentle ramp over a steep one when both reach the same
platform?

    python benchmarks/planner.py [--seeds 3,4,5] [--json out.json]

The scene: two ramps side by side ending 2.0 m ahead of the robot, both rising 14 cm onto
one platform 2.0-2.6 m ahead: a gentle one (6 degrees, 1.3 m long, left, y 0.15 to 0.85 m)
and a steep one (18 degrees, 0.45 m, right, y -0.85 to -0.15 m), each under the robot's 20
degree limit and so drivable; between them the platform's edge is a drop. The goal is on
the platform, 0.1 m to the right of its middle: the way over the steep ramp is the shorter
one. One nod from the robot at the origin, classified with the defaults. (The slopes and
the goal were set on seeds 0-2, so that the two ways differ in length by little; the
report is on seeds 3-5.)

The planner is A* over the cells' 8-neighbours, a small one of our own here (not in the
package): a lethal cell (100) is not entered, an unknown one (-1: the near field the nod
does not see, the robot's own place) costs as a free one (nav2's ``allow_unknown``); a
move costs its length times ``1 + cost / 100 * WEIGHT``. ``WEIGHT`` = 3 (ours: nav2's
NavFn and Smac weigh cost much as this, a cell at cost 100 three times dearer than a free
one, before lethal). Beside it the same A* on the trinary map (cost 0 wherever drivable,
as ``map.pgm`` alone says): it takes the shorter way. Per seed: which ramp each path
climbs, its length and the cost it met.

And the table (the simulator's ``table`` scene: its top 0.72 m up, 1.4-2.2 m ahead, on four
4 cm legs), seen by a nod from -10 to 45 degrees on the wide servo so that the top's
underside is seen: the goal 2.6 m ahead, behind the table. With the robot's height (0.5 m,
``robot.height``) the cells under the table are ground and the path goes under it; counting
every reading (``robot.height`` none), around it.
"""

from __future__ import annotations

import argparse
import heapq
import json

import numpy as np

from drivable import classify
from drivable.bench import machine, today
from drivable.sim import simulate_sweep
from drivable.sim.scene import GROUND, Box, Scene
from drivable.sim.scenes import _floor, _walls, ramp

RISE = 0.14  # m: both ramps reach the platform's top
GENTLE, STEEP = 6.0, 18.0  # deg
TOP_X = 2.0  # m: where both ramps meet the platform
PLATFORM = (2.0, 2.6)  # m along x
GENTLE_Y, STEEP_Y = (0.15, 0.85), (-0.85, -0.15)
GOAL = (2.3, -0.1)  # on the platform, a little to the steep ramp's side
WEIGHT = 3.0


def two_ramps() -> Scene:
    boxes = [_floor(), *_walls()]
    for slope, (y0, y1), name in ((GENTLE, GENTLE_Y, "gentle"), (STEEP, STEEP_Y, "steep")):
        length = RISE / np.sin(np.radians(slope))
        x0 = TOP_X - length * np.cos(np.radians(slope))
        boxes += ramp(x0, y0, y1, slope, length, platform=0.0, name=name)
    boxes.append(
        Box.aligned(
            (PLATFORM[0], STEEP_Y[0], 0.0), (PLATFORM[1], GENTLE_Y[1], RISE), GROUND, "platform"
        )  # fmt: skip
    )
    return Scene("two_ramps", "a gentle and a steep ramp onto one platform", boxes)


def cell_of(grid, xy) -> tuple[int, int]:
    col = int(np.floor((xy[0] - grid.origin[0]) / grid.resolution))
    row = int(np.floor((xy[1] - grid.origin[1]) / grid.resolution))
    return row, col


def astar(cost: np.ndarray, start, goal, weight: float):
    """The cheapest 8-connected path from ``start`` to ``goal`` (row, col) over ``cost``
    (100 lethal, -1 unknown: as free); the path's cells, or None."""
    h, w = cost.shape
    step = np.where(cost < 0, 0.0, cost) / 100.0 * weight + 1.0
    best = np.full((h, w), np.inf)
    came = {}
    best[start] = 0.0
    heap = [(0.0, 0.0, start)]

    def guess(rc):  # the straight line at the free cost: never more than the truth
        return float(np.hypot(rc[0] - goal[0], rc[1] - goal[1]))

    while heap:
        _, g, rc = heapq.heappop(heap)
        if rc == goal:
            path = [rc]
            while rc in came:
                rc = came[rc]
                path.append(rc)
            return path[::-1]
        if g > best[rc]:
            continue
        r, c = rc
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr or dc) and 0 <= rr < h and 0 <= cc < w and cost[rr, cc] != 100:
                    d = np.hypot(dr, dc) * (step[r, c] + step[rr, cc]) / 2
                    if g + d < best[rr, cc]:
                        best[rr, cc] = g + d
                        came[(rr, cc)] = rc
                        heapq.heappush(heap, (g + d + guess((rr, cc)), g + d, (rr, cc)))
    return None


def ramp_taken(grid, path) -> str:
    """Which ramp's cells (by their centres' y, before the platform) the path crosses."""
    ys = [grid.origin[1] + (r + 0.5) * grid.resolution for r, _ in path]
    xs = [grid.origin[0] + (c + 0.5) * grid.resolution for _, c in path]
    on = [y for x, y in zip(xs, ys) if 1.0 <= x < TOP_X]
    if not on:
        return "none"
    side = float(np.median(on))
    return "gentle" if side > 0 else "steep"


def run(seed: int) -> dict:
    sweep, _ = simulate_sweep(two_ramps(), seed=seed)
    grid = classify(sweep).grid
    cost = np.asarray(grid.layers["cost"], np.float64)
    start, goal = cell_of(grid, (0.0, 0.0)), cell_of(grid, GOAL)
    out = {"seed": seed, "goal_cost": float(cost[goal])}
    trinary = np.where(cost == 100, 100.0, np.where(cost < 0, -1.0, 0.0))
    for name, grades in (("graded", cost), ("trinary", trinary)):
        path = astar(grades, start, goal, WEIGHT)
        if path is None:
            out[name] = {"ramp": "no path"}
            continue
        cells = np.array(path)
        steps = np.hypot(*np.diff(cells, axis=0).T).sum() * grid.resolution
        met = cost[cells[:, 0], cells[:, 1]]
        out[name] = {
            "ramp": ramp_taken(grid, path),
            "length_m": float(steps),
            "max_cost": float(met.max()),
            "mean_cost": float(met[met >= 0].mean()),
        }
    return out


def table_run(seed: int) -> dict:
    from drivable.config import make_config
    from drivable.hardware import ROLL_SERVO, WIDE_SERVO
    from drivable.sim import build_scene

    tilt = np.arange(-10.0, 45.01, 0.5)
    plan = np.column_stack([np.zeros_like(tilt), tilt])
    sweep, _ = simulate_sweep(
        build_scene("table", seed), plan=plan, seed=seed, servos=(ROLL_SERVO, WIDE_SERVO)
    )
    out = {"seed": seed}
    for name, height in (("robot 0.5 m", 0.5), ("every reading", None)):
        config = make_config("tilting-laser", {"robot": {"height": height}})
        grid = classify(sweep, config=config).grid
        cost = np.asarray(grid.layers["cost"], np.float64)
        h, w = cost.shape
        cx = grid.origin[0] + (np.arange(w) + 0.5) * grid.resolution
        cy = grid.origin[1] + (np.arange(h) + 0.5) * grid.resolution
        gx, gy = np.meshgrid(cx, cy)
        # under the top, 10 cm in from its edges (the legs stand in its corners); the legs
        under_top = (gx > 1.5) & (gx < 2.1) & (np.abs(gy) < 0.4) & (cost >= 0)
        leg_cells = np.zeros_like(under_top)
        for x in (1.42, 2.18):
            for y in (-0.48, 0.48):
                leg_cells[cell_of(grid, (x, y))] = True
        free = float(np.mean(cost[under_top] < 100)) if under_top.any() else float("nan")
        legs = float(np.mean(cost[leg_cells] == 100))
        path = astar(cost, cell_of(grid, (0.0, 0.0)), cell_of(grid, (2.6, 0.0)), WEIGHT)
        if path is None:
            out[name] = {"under": None, "free_under": free, "legs_lethal": legs}
            continue
        xy = [(grid.origin[0] + (c + 0.5) * grid.resolution,
               grid.origin[1] + (r + 0.5) * grid.resolution) for r, c in path]  # fmt: skip
        under = any(1.45 <= x <= 2.15 and abs(y) <= 0.45 for x, y in xy)
        cells = np.array(path)
        length = np.hypot(*np.diff(cells, axis=0).T).sum() * grid.resolution
        out[name] = {
            "under": bool(under),
            "length_m": float(length),
            "free_under": free,
            "legs_lethal": legs,
        }
    return out


def markdown(rows: list[dict]) -> str:
    out = [
        "| seed | graded: ramp | length | highest cost met | trinary: ramp | length |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        g, t = r["graded"], r["trinary"]
        out.append(
            f"| {r['seed']} | {g['ramp']} | {g.get('length_m', float('nan')):.2f} m "
            f"| {g.get('max_cost', float('nan')):.0f} | {t['ramp']} "
            f"| {t.get('length_m', float('nan')):.2f} m |"
        )
    return "\n".join(out)


def table_markdown(rows: list[dict]) -> str:
    out = [
        "| seed | robot 0.5 m tall: path | length | under the top not lethal | legs lethal "
        "| every reading counts: path | length | under the top not lethal |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def way(r):
        return "no path" if r.get("under") is None else ("under" if r["under"] else "around")

    for r in rows:
        a, b = r["robot 0.5 m"], r["every reading"]
        out.append(
            f"| {r['seed']} | {way(a)} | {a.get('length_m', float('nan')):.2f} m "
            f"| {100 * a['free_under']:.0f} % | {100 * a['legs_lethal']:.0f} % | {way(b)} "
            f"| {b.get('length_m', float('nan')):.2f} m | {100 * b['free_under']:.0f} % |"
        )
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="3,4,5")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = [run(int(s)) for s in args.seeds.split(",")]
    tables = [table_run(int(s)) for s in args.seeds.split(",")]
    print(f"A* on the graded cost and on the trinary map, seeds {args.seeds}, {today()}, "
          f"{machine()}")  # fmt: skip
    print(f"command: python benchmarks/planner.py --seeds {args.seeds}\n")
    print(markdown(rows))
    print("\nThe table: the goal behind it, 2.6 m ahead (A* as above):\n")
    print(table_markdown(tables))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"ramps": rows, "table": tables}, fh, indent=2)


if __name__ == "__main__":
    main()

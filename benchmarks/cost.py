"""The graded cost (``grid.npz``'s ``cost``, issue #45) where a planner meets it: along
simulated ramps of 5 to 35 degrees, on the flat floor before them, and on the stepfield.

    python benchmarks/cost.py [--seeds 0,1,2] [--slopes 5,10,15,20,25,30,35] [--json out.json]

Each ramp is the simulator's ramp scene with its slope changed (1 m long, 1.2 m ahead, 1.2 m
wide, onto a platform). Per ramp, over the cells whose centre lies on the ramp's top face
(5 cm in from its edges), the median cost, and the share of those cells that are lethal
(100) or unknown; on the floor 0.4-1.0 m ahead, the median cost. The robot model is the
thesis robot's (``max_slope_deg`` 20, ``max_step`` 0.1 m; the ``[cost]`` section's defaults:
``free_share`` 0.1, ``exponent`` 1): a ramp under 20 degrees should grade, one over it be
lethal. On the stepfield: the cost of the drivable cells among the posts.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from drivable import classify
from drivable.bench import machine, today
from drivable.labels import Label
from drivable.sim import simulate_sweep
from drivable.sim.scene import Scene
from drivable.sim.scenes import _floor, _walls, build_scene, ramp, ramp_edges

X0, Y0, Y1, LENGTH = 1.2, -0.6, 0.6, 1.0  # the ramp scenes' own geometry (sim/scenes.py)
INSET = 0.05  # m: cells this far inside the top face's edges


def ramp_scene(slope: float) -> Scene:
    return Scene(
        f"ramp{slope:g}",
        f"a {slope:g} deg ramp 1.2 m ahead onto a platform",
        [_floor(), *_walls(), *ramp(X0, Y0, Y1, slope, LENGTH)],
        *ramp_edges(X0, Y0, Y1, slope, LENGTH),
    )


def cells_between(grid, x0, x1, y0, y1) -> np.ndarray:
    h, w = grid.labels.shape
    xs = grid.origin[0] + (np.arange(w) + 0.5) * grid.resolution
    ys = grid.origin[1] + (np.arange(h) + 0.5) * grid.resolution
    gx, gy = np.meshgrid(xs, ys)
    return (gx >= x0) & (gx <= x1) & (gy >= y0) & (gy <= y1)


def ramp_row(slope: float, seeds: list[int]) -> dict:
    run = LENGTH * np.cos(np.radians(slope))
    on_ramp, before = [], []
    for seed in seeds:
        sweep, _ = simulate_sweep(ramp_scene(slope), seed=seed)
        grid = classify(sweep).grid
        cost = np.asarray(grid.layers["cost"])
        ramp_cells = cells_between(grid, X0 + INSET, X0 + run - INSET, Y0 + INSET, Y1 - INSET)
        on_ramp.append(cost[ramp_cells])
        before.append(cost[cells_between(grid, 0.4, 1.0, -0.5, 0.5)])
    ramp_cost, floor_cost = np.concatenate(on_ramp), np.concatenate(before)
    known = ramp_cost >= 0
    return {
        "slope_deg": slope,
        "cells": int(ramp_cost.size),
        "median": float(np.median(ramp_cost[known & (ramp_cost < 100)]))
        if np.any(known & (ramp_cost < 100))
        else None,
        "lethal_share": float(np.mean(ramp_cost == 100)),
        "unknown_share": float(np.mean(~known)),
        "floor_median": float(np.median(floor_cost[floor_cost >= 0])),
    }


def stepfield_row(seeds: list[int]) -> dict:
    costs, lethal, cells = [], 0, 0
    for seed in seeds:
        grid = classify(simulate_sweep(build_scene("stepfield", seed), seed=seed)[0]).grid
        cost = np.asarray(grid.layers["cost"])
        # the stepfield: 8 x 8 posts of 10 cm from 1.2 m ahead (sim/scenes.py)
        field = cells_between(grid, 1.2, 2.0, -0.4, 0.4)
        drivable = field & (grid.labels == Label.DRIVABLE)
        costs.append(cost[drivable])
        lethal += int(np.sum(field & (cost == 100)))
        cells += int(np.sum(field & (cost >= 0)))
    c = np.concatenate(costs)
    return {
        "drivable_cells": int(c.size),
        "median": float(np.median(c)) if c.size else None,
        "p90": float(np.percentile(c, 90)) if c.size else None,
        "graded_share": float(np.mean((c > 0) & (c < 100))) if c.size else None,
        "lethal_share": lethal / cells if cells else None,
    }


def markdown(rows: list[dict], field: dict) -> str:
    out = [
        "| ramp | cells on it | median cost | lethal | unknown | floor before it |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        median = "–" if r["median"] is None else f"{r['median']:.0f}"
        out.append(
            f"| {r['slope_deg']:g}° | {r['cells']} | {median} | {100 * r['lethal_share']:.0f} % "
            f"| {100 * r['unknown_share']:.0f} % | {r['floor_median']:.0f} |"
        )
    out.append(
        f"\nStepfield (the 8 x 8 posts, 5-30 cm): {field['drivable_cells']} drivable cells among "
        f"the posts, cost median {field['median']:.0f}, 90th percentile {field['p90']:.0f}, "
        f"{100 * field['graded_share']:.0f} % of them graded (1-99); "
        f"{100 * field['lethal_share']:.0f} % of the field's known cells lethal."
    )
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--slopes", default="5,10,15,20,25,30,35")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    slopes = [float(s) for s in args.slopes.split(",")]
    rows = [ramp_row(s, seeds) for s in slopes]
    field = stepfield_row(seeds)
    print(
        f"The graded cost on simulated ramps and the stepfield, seeds {args.seeds}, {today()}, "
        f"{machine()}"
    )
    print(f"command: python benchmarks/cost.py --seeds {args.seeds} --slopes {args.slopes}\n")
    print(markdown(rows, field))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"ramps": rows, "stepfield": field}, fh, indent=2)


if __name__ == "__main__":
    main()

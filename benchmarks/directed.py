"""A directed nod (the default: 86 scans, tilt 0 -> 44 deg, our choice; the thesis' Fig. 4.1
shows a nod but gives neither) against the simulated sensor
head: the SCIP driver and the board's driver over ptys, the servos' own settle times (the
turn at their speed, then their settling), the laser's 0.1 s turn per scan. The wall time is
set against what the devices themselves need, the servo model's settle times plus one turn
of the laser per scan; the rest is the drivers' and the planner's overhead (target: under
5 %).

    python benchmarks/directed.py [--runs 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from drivable.bench import machine, markdown_table, today
from drivable.devices.directed import directed_sweep
from drivable.devices.scip import Urg
from drivable.devices.servo import DrivableBoard, roll_tilt_joints
from drivable.hardware import TILT_SERVO, scan_plan
from drivable.sim.rig import simulated_rig

TARGET = 0.05
TURN_S = 0.1  # the URG-04LX: 600 rpm


def one_run(seed: int) -> tuple[float, float, int]:
    with simulated_rig("stepfield", seed=seed, scan_period=TURN_S) as rig:
        urg = Urg.open(rig.laser.path)
        board = DrivableBoard.open(rig.board.path)
        try:
            urg.start()
            joints = roll_tilt_joints(board)
            plan = scan_plan("nod")
            t0 = time.perf_counter()
            sweep, commands = directed_sweep(urg, joints, plan, mount=rig.mount)
            wall = time.perf_counter() - t0
        finally:
            urg.close()
            board.close()
    tilt = np.array([TILT_SERVO.angle_deg(p) for p in commands.pwm[:, 1]])
    full = (TILT_SERVO.pwm_max - TILT_SERVO.pwm_min) / TILT_SERVO.ticks_per_degree
    # the first move (both joints at once) from wherever they were: the longest turn, which
    # the driver must assume; then each tilt step's own settle time, and a turn a scan
    need = float(TILT_SERVO.settle_time(full)) + float(TILT_SERVO.settle_time(np.diff(tilt)).sum())
    need += sweep.shape[0] * TURN_S
    return wall, need, sweep.shape[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2)
    args = ap.parse_args()
    rows = []
    for run in range(args.runs):
        wall, need, scans = one_run(run)
        over = wall / need - 1.0
        rows.append(
            [
                str(run + 1),
                str(scans),
                f"{need:.2f}",
                f"{wall:.2f}",
                f"{100 * over:.1f} %",
                "yes" if over < TARGET else "no",
            ]
        )
    print(f"Directed 86-scan nod, simulated head, {today()}, {machine()}")
    print(f"command: python benchmarks/directed.py --runs {args.runs}\n")
    print(
        markdown_table(
            ["run", "scans", "devices need (s)", "wall (s)", "overhead", "under 5 %"], rows
        )
    )


if __name__ == "__main__":
    main()

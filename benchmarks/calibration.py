"""Servo calibration accuracy on simulated logs: ticks per degree, offset and dead band against
the simulator's true servo, clean and with 10 % of the PWM values spoiled; and the
repeatability series of thesis 4.2.3.

    python benchmarks/calibration.py [--seeds 2]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from drivable.bench import machine, markdown_table, today
from drivable.calibration import calibrate, read_calibration_log, repeatability
from drivable.io._atomic import write_npz_atomic
from drivable.sim.scanner import simulate_calibration, simulate_repeatability


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    rows = []
    for axis in ("tilt", "roll"):
        for spoil in (0.0, 0.1):
            for seed in range(1, args.seeds + 1):
                log = simulate_calibration(axis, spoil_share=spoil, seed=seed)
                write_npz_atomic(tmp / "log.npz", log)
                r = calibrate(read_calibration_log(tmp / "log.npz"))
                m, b = float(log["true_ticks_per_degree"]), float(log["true_offset_ticks"])
                rows.append(
                    [
                        axis,
                        f"{100 * spoil:.0f} %",
                        seed,
                        f"{r['ticks_per_degree']:.3f}",
                        f"{100 * (r['ticks_per_degree'] / m - 1):+.2f} %",
                        f"{(r['offset_ticks'] - b) / m:+.3f}",
                        f"{r['residual_deg']:.3f}",
                        f"{r['deadband_ticks']:.0f} (true {log['true_deadband_ticks']:.1f})",
                    ]
                )
    print(f"Calibration on simulated logs, {today()}, {machine()}")
    print(f"command: python benchmarks/calibration.py --seeds {args.seeds}\n")
    print(
        markdown_table(
            [
                "axis",
                "spoiled",
                "seed",
                "ticks/deg",
                "error",
                "offset error (deg)",
                "residual (deg)",
                "dead band (ticks)",
            ],
            rows,
        )
    )
    write_npz_atomic(tmp / "rep.npz", simulate_repeatability(seed=2))
    rep = repeatability(read_calibration_log(tmp / "rep.npz"))
    thesis = {"still": 0.0918, "from 35 deg": 0.1470, "from random 45 +- 5 deg": 0.2497}
    print()
    print(
        markdown_table(
            ["series (200 scans at 45 deg)", "std (deg)", "thesis (deg)"],
            [[r["series"], f"{r['std_deg']:.4f}", thesis.get(r["series"], "")] for r in rep],
        )
    )


if __name__ == "__main__":
    main()

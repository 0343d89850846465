"""Servo calibration accuracy on simulated logs: coarse steps (15 ticks) and the thesis'
protocol (every PWM value 3475-4375), one direction and up and back down, 8 % of the
commands with an object in front of the laser: ticks per degree, offset, dead band and
hysteresis against the simulator's true servo; and the repeatability series of thesis 4.2.3,
one scan per command and five. Writes the thesis protocol's pictures (Figs. 4.3, 4.4) into
docs/.

    python benchmarks/calibration.py [--seeds 2] [--pictures DIR]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from drivable.bench import machine, markdown_table, today
from drivable.calibration import (
    calibrate,
    direction_of_motion,
    fit_line,
    read_calibration_log,
    repeatability,
    write_calibration_pictures,
)
from drivable.io._atomic import write_npz_atomic
from drivable.sim.scanner import simulate_calibration, simulate_repeatability

HERE = Path(__file__).resolve().parent
CASES = [("coarse", 15, False), ("coarse", 15, True), ("thesis", 1, False), ("thesis", 1, True)]


def true_hysteresis(log: dict, result: dict) -> float | None:
    """Up minus down offset of the lines through the true servo angles, on the samples the
    calibration fitted."""
    sel = result["_plot"]["fit"]
    true = log["true_angles_deg"].mean(axis=1)[sel]
    pwm = log["pwm"][sel].astype(float)
    f = fit_line(true, pwm, direction_of_motion(log["pwm"])[sel])
    return None if not f["both_directions"] else f["b_up"] - f["b_down"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--pictures", type=Path, default=HERE.parent / "docs")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    rows = []
    for protocol, step, both in CASES:
        for seed in range(1, args.seeds + 1):
            log = simulate_calibration(
                "tilt", protocol=protocol, step=step, both=both, spoil_share=0.08, seed=seed
            )
            write_npz_atomic(tmp / "log.npz", log)
            r = calibrate(read_calibration_log(tmp / "log.npz"))
            m, b = float(log["true_ticks_per_degree"]), float(log["true_offset_ticks"])
            band = r["deadband_ticks"]
            hyst, true_h = r["hysteresis_ticks"], true_hysteresis(log, r)
            rows.append(
                [
                    f"{protocol} ({step} tick{'s' if step > 1 else ''})",
                    "up and down" if both else "up",
                    seed,
                    log["pwm"].size,
                    f"{100 * (r['ticks_per_degree'] / m - 1):+.2f} %",
                    f"{(r['offset_ticks'] - b) / m:+.3f}",
                    f"{r['residual_deg']:.3f}",
                    "not observable"
                    if band is None
                    else f"{band:.0f} (true {log['true_deadband_ticks']:.1f})",
                    "-" if hyst is None else f"{hyst:.1f} (true {true_h:.1f})",
                ]
            )
            if args.pictures is not None and protocol == "thesis" and both and seed == 1:
                pics = write_calibration_pictures(r, tmp, "calibration")
                for p in pics:
                    shutil.copy(p, args.pictures / p.name)
    print(f"Calibration on simulated logs, {today()}, {machine()}")
    print(f"command: python benchmarks/calibration.py --seeds {args.seeds}\n")
    print(
        markdown_table(
            [
                "log",
                "directions",
                "seed",
                "commands",
                "ticks/deg error",
                "offset error (deg)",
                "residual (deg)",
                "dead band (ticks)",
                "hysteresis (ticks)",
            ],
            rows,
        )
    )
    thesis = {"still": 0.0918, "from 35 deg": 0.1470, "from random 45 +- 5 deg": 0.2497}
    series = {}
    for m in (1, 5):
        write_npz_atomic(tmp / "rep.npz", simulate_repeatability(seed=2, scans_per_command=m))
        for r in repeatability(read_calibration_log(tmp / "rep.npz")):
            series.setdefault(r["series"], {})[m] = r["std_deg"]
    print()
    print(
        markdown_table(
            [
                "series (200 commands at 45 deg)",
                "std, 1 scan a command (deg)",
                "std, 5 scans averaged (deg)",
                "thesis (deg)",
            ],
            [
                [name, f"{v[1]:.4f}", f"{v[5]:.4f}", thesis.get(name, "")]
                for name, v in series.items()
            ],
        )
    )
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()

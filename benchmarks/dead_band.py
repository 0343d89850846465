"""The dead band read from the stairs (thesis 4.2.2, Fig. 4.4) on random simulated servos:
the thesis' protocol (every PWM value 3475-4375, up and back down, 3 scans a command), each
servo with a dead band of 4-12 ticks and a per-scan angle noise (jitter) of 0.03-0.12 deg
drawn at random. Reports the error of the reported dead band against the stair the servo
really makes (ceil of its dead band: it moves once a one-tick sweep has gone that far).

    python benchmarks/dead_band.py [--servos 20] [--first-seed 1000]

Tuned on seeds 0-19; the README reports seeds 1000-1019.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np

from drivable.bench import machine, today
from drivable.calibration import calibrate, read_calibration_log
from drivable.hardware import TILT_SERVO
from drivable.io._atomic import write_npz_atomic
from drivable.sim.scanner import simulate_calibration


def one(seed: int, tmp: Path) -> dict:
    rng = np.random.default_rng(seed)
    band = float(rng.uniform(4.0, 12.0))
    noise = float(rng.uniform(0.03, 0.12))
    servo = TILT_SERVO.model_copy(update={"deadband_ticks": band, "jitter_std_deg": noise})
    log = simulate_calibration("tilt", protocol="thesis", servo=servo, seed=seed)
    write_npz_atomic(tmp / "log.npz", log)
    r = calibrate(read_calibration_log(tmp / "log.npz"))
    stair = math.ceil(band)  # a one-tick sweep moves the servo every ceil(band) ticks
    got = r["deadband_ticks"]
    return {"seed": seed, "band": band, "stair": stair, "noise": noise, "got": got,
            "error": None if got is None else got - stair}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--servos", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1000)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    rows = [one(s, tmp) for s in range(args.first_seed, args.first_seed + args.servos)]
    print(f"Dead band of {args.servos} random simulated servos, {today()}, {machine()}")
    print(f"command: python benchmarks/dead_band.py --first-seed {args.first_seed}\n")
    print("| seed | dead band (ticks) | stair | noise (deg) | reported | error |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        got = "none" if r["got"] is None else f"{r['got']:.1f}"
        err = "-" if r["error"] is None else f"{r['error']:+.1f}"
        print(
            f"| {r['seed']} | {r['band']:.2f} | {r['stair']} | {r['noise']:.3f} | {got} | {err} |"
        )
    errors = np.array([abs(r["error"]) for r in rows if r["error"] is not None])
    within = int((errors <= 1.0).sum())
    print(f"\nwithin +-1 tick: {within} of {len(rows)}; worst {errors.max():.1f} ticks"
          if errors.size else "no dead band reported")  # fmt: skip


if __name__ == "__main__":
    main()

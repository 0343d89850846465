"""Assembly speed: readings per second, and the ratio to numpy.copyto of the output array
(the memory-bandwidth floor), for a thesis-style nod (111 x 683) and a long sweep
(2000 x 1081), all readings valid.

    python benchmarks/assembly.py [--runs 20]
"""

from __future__ import annotations

import argparse

import numpy as np

from drivable.bench import machine, markdown_table, time_alternating, today
from drivable.geometry import roll_tilt_mount
from drivable.sweep import Sweep, assemble


def sweep_of(scans: int, beams: int) -> Sweep:
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.1, 5.0, size=(scans, beams)).astype(np.float32)
    joints = np.column_stack([np.zeros(scans), np.linspace(0.0, 0.8, scans)])
    return Sweep(ranges, -2.0862, 0.00614, roll_tilt_mount(), joints)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    args = ap.parse_args()
    rows = []
    for scans, beams in ((111, 683), (2000, 1081)):
        sw = sweep_of(scans, beams)
        n = scans * beams
        out = np.empty((n, 3))
        src = np.ones((n, 3))
        times = time_alternating(
            {
                "assemble": lambda sw=sw: assemble(sw),
                "copyto": lambda out=out, src=src: np.copyto(out, src),
            },
            args.runs,
        )
        t_asm, t_copy = (float(np.median(times[k])) for k in ("assemble", "copyto"))
        rows.append(
            [
                f"{scans} x {beams}",
                f"{n:,}",
                f"{1000 * t_asm:.2f}",
                f"{n / t_asm / 1e6:.1f}",
                f"{1000 * t_copy:.3f}",
                f"{t_asm / t_copy:.1f}",
            ]
        )
    print(f"Assembly, median of {args.runs} runs, {today()}, {machine()}")
    print(f"command: python benchmarks/assembly.py --runs {args.runs}\n")
    print(
        markdown_table(
            ["sweep", "readings", "assemble ms", "M readings/s", "copyto ms", "ratio to copyto"],
            rows,
        )
    )


if __name__ == "__main__":
    main()

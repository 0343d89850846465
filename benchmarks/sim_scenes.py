"""Per-method accuracy on the simulator's scenes (several seeds): the thesis' comparison
(4.3.4) as measured data.

    python benchmarks/sim_scenes.py [--seeds 5] [--json out.json]

Per reading within 3.5 m of the sensor, readings whose truth is ambiguous left out: obstacle
F1, false obstacles as a share of drivable readings, and the share of 10 cm cliff-edge pieces
with an obstacle cell within 15 cm on the near side.
"""

from __future__ import annotations

import argparse
import json

from drivable.bench import (
    machine,
    thesis_comparison,
    thesis_markdown,
    tilted_markdown,
    tilted_robot,
    today,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    res = thesis_comparison(args.seeds)
    print(f"Simulated scenes, {args.seeds} seeds each, {today()}, {machine()}")
    print(f"command: python benchmarks/sim_scenes.py --seeds {args.seeds}\n")
    print(thesis_markdown(res))
    print(
        "\nThe fused method in the arena with the robot standing tilted, its sweep levelled by "
        "the IMU's gravity and in the robot's own frame (obstacle F1 / false obstacles %):\n"
    )
    tilted = tilted_robot(args.seeds)
    print(tilted_markdown(tilted))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"scenes": res, "tilted": tilted}, fh, indent=2, default=str)


if __name__ == "__main__":
    main()

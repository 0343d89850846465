"""The fused method on random arenas (drivable simulate random): the distribution over the
report seeds 1000-1099, and over the tuning seeds 0-49 (the only ones any setting was
chosen on), against the targets of the README.

    python benchmarks/random_arenas.py [--count 100]
"""

from __future__ import annotations

import argparse

from drivable.bench import machine, random_arenas, random_markdown, today


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=100)
    args = ap.parse_args()
    print(f"Random arenas, fused, {today()}, {machine()}")
    print(f"command: python benchmarks/random_arenas.py --count {args.count}\n")
    report = random_arenas(range(1000, 1000 + args.count))
    print(f"**Report seeds 1000-{999 + args.count}:**\n")
    print(random_markdown(report))
    worst = sorted((r for r in report if r["obstacle_f1"] is not None),
                   key=lambda r: r["obstacle_f1"])[:5]  # fmt: skip
    print("\nWorst obstacle F1: " + "; ".join(
        f"seed {r['seed']} ({r['arena']}) {r['obstacle_f1']:.3f}" for r in worst))  # fmt: skip
    print("\n**Tuning seeds 0-49:**\n")
    print(random_markdown(random_arenas(range(50))))


if __name__ == "__main__":
    main()

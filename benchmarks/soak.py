"""Soak test of the live robot: ``drivable run --simulate`` for a long time against a sensor
head with random faults (every kind of ``--faults``), as a robot meets them over a day.

Reports the sweeps offered (directed scans that came back), mapped and lost, the requests
that failed and were asked again, the scans taken again, the reconnects, the longest time
from the laser coming back to its next scan, the longest gap between two scans, and the
resident memory after the first sweep and at the end.

    python benchmarks/soak.py --minutes 30
    python benchmarks/soak.py --minutes 2 --faults drop=0.05,close=20:3 --json soak.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

# every fault kind, at rates well above what a working robot sees, so that 30 minutes hold
# many of each: our choice, not a measurement of any hardware
DEFAULT_FAULTS = "drop=0.02,delay=0.02:1.5,damage=0.02,busy=0.02,close=120:4,reset=90,seed=7"


def soak(minutes: float, faults: str, scene: str, laser_turn: float) -> dict:
    from runtime import rss_mib  # benchmarks/runtime.py, beside this script

    from drivable.runtime import RobotSpec, build_robot
    from drivable.sim.faults import parse_faults
    from drivable.sweep import read_sweep

    spec = parse_faults(faults)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        lines: list[str] = []
        robot = build_robot(
            RobotSpec(out, simulate=scene, laser_turn=laser_turn, faults=spec), lines.append
        )
        memory = {"first sweep": None}

        def watch():
            while memory["first sweep"] is None and not done.is_set():
                if robot.map.sweeps >= 1:
                    memory["first sweep"] = rss_mib()
                time.sleep(0.5)

        done = threading.Event()
        threading.Thread(target=watch, daemon=True).start()
        t0 = time.monotonic()
        mapped = robot.run(None, timeout=minutes * 60)
        wall = time.monotonic() - t0
        done.set()
        end_rss = rss_mib()
        stamps = np.concatenate(
            [read_sweep(p).stamps for p in sorted(out.glob("sweep_*.npz"))] or [np.zeros(0)]
        )
        stamps.sort()
        laser = robot.dispatcher.modules[0]
        good = np.array(laser.scan_times)  # every scan that came back whole, mapped or not
        recoveries = []
        schedule = robot.rig.schedule
        for _, up in schedule.outages if schedule is not None else []:
            after = good[good > up]
            if after.size:
                recoveries.append(float(after.min() - up))
        return {
            "minutes": wall / 60,
            "faults": faults,
            "injected": dict(spec.injected),
            "sweeps offered": robot.outputs.received,
            "sweeps mapped": mapped,
            "sweeps lost": robot.outputs.received - mapped,
            "sweep files written": robot.outputs.written,
            "requests failed and asked again": robot.health.failed,
            "why they failed": robot.health.reasons,
            "scans taken again": laser.scan_retries,
            "late replies used": getattr(laser.urg, "late", 0),
            "reconnects": laser.reconnects,
            "board resets found": laser.resets,
            "longest recovery: laser back to its next good scan (s)": max(recoveries, default=None),
            "median recovery (s)": float(np.median(recoveries)) if recoveries else None,
            "longest gap between good scans (s)": float(np.diff(good).max())
            if good.size > 1
            else None,
            "longest gap between mapped scans (s)": float(np.diff(stamps).max())
            if stamps.size > 1
            else None,
            "RSS after the first sweep (MiB)": memory["first sweep"],
            "RSS at the end (MiB)": end_rss,
            "stopped by": robot.stopped_by,
            "module failures": list(robot.dispatcher.failures),
            "saved": robot.saved,
        }


def markdown(res: dict) -> str:
    """The README's table: a caption line (the date and machine), then the measures."""
    from drivable.bench import machine, markdown_table, today

    def fmt(v):
        if isinstance(v, float):
            return f"{v:.2f}"
        if isinstance(v, dict):
            return ", ".join(f"{k} {n}" for k, n in v.items()) or "none"
        return "none" if v is None or v == [] else str(v)

    rows = [[k, fmt(v)] for k, v in res.items() if k not in ("faults", "saved", "date", "machine")]
    caption = f"Soak test, {res.get('date') or today()}, {res.get('machine') or machine()}"
    return (
        f"{caption}\ncommand: python benchmarks/soak.py --minutes {res['minutes']:.0f} "
        f"--faults {res['faults']}\n\n" + markdown_table(["measure", "value"], rows)
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--faults", default=DEFAULT_FAULTS)
    ap.add_argument("--scene", default="stepfield")
    ap.add_argument("--laser-turn", type=float, default=0.1, help="s (the URG-04LX: 0.1)")
    ap.add_argument("--json", type=Path, help="also write the numbers here")
    ap.add_argument("--markdown", action="store_true", help="print the README's table")
    ap.add_argument("--from-json", type=Path, help="no run: the table of an earlier --json")
    args = ap.parse_args(argv)
    if args.from_json:
        print(markdown(json.loads(args.from_json.read_text())))
        return 0
    res = soak(args.minutes, args.faults, args.scene, args.laser_turn)
    if args.markdown:
        print(markdown(res))
    else:
        for k, v in res.items():
            print(f"{k:50s} {v}")
    if args.json:
        from drivable.bench import machine, today

        args.json.write_text(json.dumps({**res, "date": today(), "machine": machine()}, indent=2))
    return 0 if res["saved"] and not res["module failures"] else 1


if __name__ == "__main__":
    sys.exit(main())

"""A real tilting 2-D scanner: the TurboSLAM RPLIDAR on a hobby servo (ROS 2 bag, derived
arrays in shared/data/real/turboslam_tilting_rplidar). Its scans are resampled to fixed beams,
each gets the servo angle interpolated at its bag time, each half-nod becomes one sweep, and
the sweeps are assembled and classified; the script prints how flat the floor comes out.

    python benchmarks/turboslam.py DATA_DIR [--out DIR]

Geometry, as the data's own tilt node has it (not verified by us): 90 deg = horizontal,
tilt = -(deg - 90) about the servo's y axis, the laser 0.04 m above the servo axis.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from drivable.bench import machine, markdown_table, today
from drivable.geometry import Joint, Mount
from drivable.io._atomic import atomic_output_dir
from drivable.outputs import write_result
from drivable.pipeline import classify
from drivable.sweep import Sweep, assemble

BEAMS = 512


def sweeps_from(data: dict, latency: float = 0.0) -> list[Sweep]:
    """Half-nod sweeps; each scan's servo angle is taken ``latency`` seconds before the scan
    reached the bag (a scan is stamped when it has been sent, after it was measured)."""
    offsets = data["scan_offsets"]
    t_scan = data["scan_bag_time_ns"].astype(np.float64) - latency * 1e9
    t_servo = data["servo_bag_time_ns"].astype(np.float64)
    servo = data["servo_angle_deg"].astype(np.float64)
    deg = np.interp(t_scan, t_servo, servo)  # servo angle at each scan's arrival
    inc = 2 * np.pi / BEAMS
    ranges = np.full((offsets.size - 1, BEAMS), np.nan, np.float32)
    for k in range(offsets.size - 1):  # one scan of a few hundred readings at a time
        r = data["ranges_flat"][offsets[k] : offsets[k + 1]]
        if r.size == 0:
            continue
        phi = data["scan_angle_min"][k] + data["scan_angle_increment"][k] * np.arange(r.size)
        b = np.round(phi / inc).astype(int) % BEAMS
        ranges[k, b] = r
    mount = Mount((Joint("tilt", "y", (0.0, 0.0, -0.04)),), None, "turboslam")
    # half-nods: runs of scans while the servo moves one way
    direction = np.sign(np.diff(deg, prepend=deg[0]))
    direction[direction == 0] = 1
    cuts = np.flatnonzero(np.diff(direction) != 0) + 1
    out = []
    for seg in np.split(np.arange(deg.size), cuts):
        if seg.size < 10 or np.ptp(deg[seg]) < 20:
            continue
        joints = np.radians(-(deg[seg] - 90.0))[:, None]
        out.append(
            Sweep(
                ranges[seg],
                0.0,
                inc,
                mount,
                joints,
                range_min=0.05,
                range_max=14.0,
                source=f"turboslam scans {seg[0]}-{seg[-1]}",
            )
        )
    return out


def floor_stats(points: np.ndarray) -> tuple[float, float, float]:
    """Height of the dominant horizontal surface below the laser (the densest 2 cm z bin
    among points within 3 m and below the laser), the spread of the points within 5 cm of
    it, and the share of those points."""
    near = (np.hypot(points[:, 0], points[:, 1]) < 3.0) & (points[:, 2] < 0)
    z = points[near, 2]
    hist, edges = np.histogram(z, bins=np.arange(-1.0, 0.0, 0.02))
    peak = edges[np.argmax(hist)] + 0.01
    on = np.abs(z - peak) < 0.05
    return float(np.median(z[on])), float(np.std(z[on])), float(on.mean())


def estimate_latency(data: dict) -> tuple[float, dict]:
    """The latency for which all half-nods, up- and down-going, put the floor at one height
    (least standard deviation of their floor heights): the servo angle and the scans are
    not synchronised in this bag."""
    spread = {}
    for latency in np.arange(0.0, 0.401, 0.025):
        sweeps = sweeps_from(data, latency)
        heights = np.array([floor_stats(assemble(s).points)[0] for s in sweeps])
        spread[round(float(latency), 3)] = float(np.std(heights))
    best = min(spread, key=spread.get)
    return best, spread


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    npz = args.data / "lidarServo_derived.npz"
    if not npz.is_file():
        print(f"skipped: {npz} is not there (real data is not shipped with drivable)")
        return 0
    with np.load(npz) as z:
        data = {k: z[k] for k in z.files}
    latency, gaps = estimate_latency(data)
    sweeps = sweeps_from(data, latency)
    rows = []
    for i, sw in enumerate(sweeps):
        cloud = assemble(sw)
        h, spread, share = floor_stats(cloud.points)
        res = classify(sw)
        c = res.counts()
        rows.append(
            [
                i,
                sw.source.split("scans ")[1],
                sw.shape[0],
                len(cloud),
                f"{h:.3f}",
                f"{1000 * spread:.1f}",
                f"{100 * share:.0f}",
                c["drivable"],
                c["obstacle"],
            ]
        )
        if args.out is not None and i < 3:
            with atomic_output_dir(args.out / f"sweep_{i:02d}") as tmp:
                write_result(res, tmp, source=sw.source)
    print(f"TurboSLAM tilting RPLIDAR, {len(sweeps)} half-nods, {today()}, {machine()}")
    print(f"command: python benchmarks/turboslam.py {args.data}\n")
    print(
        f"scan latency estimated {latency:.3f} s: the half-nods' floor heights then spread by "
        f"{100 * gaps[latency]:.1f} cm (std; with the bag's times as they are: "
        f"{100 * gaps[0.0]:.1f} cm)\n"
    )
    print(
        markdown_table(
            [
                "sweep",
                "scans",
                "rows",
                "points",
                "floor z (m)",
                "floor spread (mm)",
                "near points on it %",
                "drivable",
                "obstacle",
            ],
            rows,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

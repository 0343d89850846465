"""A real tilting 2-D scanner: the TurboSLAM RPLIDAR on a hobby servo, read from its ROS 2 bag
(``shared/data/real/turboslam_tilting_rplidar/lidarServo``) with the rig file
``benchmarks/turboslam.toml``: one joint angle per beam, each half-nod one sweep, the scan
latency estimated from the floor. Prints how flat and how consistent the floor comes out
(there are no labels) and how fast the bag goes through, against its own duration.

    python benchmarks/turboslam.py DATA_DIR [--pictures DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from drivable.bag.calibrate import CARRY_OVER, self_calibrate
from drivable.bag.reader import bag_info
from drivable.bag.rig import read_rig
from drivable.bag.sweeps import floor_height, sweeps_from_bag
from drivable.bench import machine, markdown_table, today
from drivable.pipeline import classify
from drivable.sweep import assemble

HERE = Path(__file__).resolve().parent


def floor_near(points: np.ndarray, within: float = 1.5) -> tuple[float, float]:
    """The floor's height and spread (std, of the points within 5 cm of it) within
    ``within`` metres of the laser."""
    near = np.hypot(points[:, 0], points[:, 1]) < within
    h, spread, _ = floor_height(points[near])
    return h, spread


def single_scan_noise(sweeps) -> float:
    """The laser's own noise on the floor: within each scan, the floor points within 1.5 m
    on either side of the laser about a straight line across them; the median std (m)."""
    out = []
    for sw in sweeps:
        cloud = assemble(sw)
        row = cloud.index // sw.shape[1]
        for k in np.unique(row):
            pts = cloud.points[row == k]
            h, _, _ = floor_height(pts)
            near = (np.hypot(pts[:, 0], pts[:, 1]) < 1.5) & (np.abs(pts[:, 2] - h) < 0.05)
            for side in (pts[near & (pts[:, 0] > 0)], pts[near & (pts[:, 0] < 0)]):
                if len(side) >= 15:
                    a = np.column_stack([side[:, 1], np.ones(len(side))])
                    coef, *_ = np.linalg.lstsq(a, side[:, 2], rcond=None)
                    out.append(np.std(side[:, 2] - a @ coef))
    return float(np.median(out)) if out else float("nan")


def run(bag: Path, rig, latency):
    rig = rig.model_copy(update={"timing": rig.timing.model_copy(update={"latency": latency})})
    return sweeps_from_bag(bag, rig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--pictures", type=Path, default=HERE.parent / "docs")
    args = ap.parse_args()
    bag = args.data / "lidarServo"
    if not (bag / "metadata.yaml").is_file():
        print(f"skipped: {bag} is not there (real data is not shipped with drivable)")
        return 0
    rig = read_rig(HERE / "turboslam.toml")
    duration = bag_info(bag)["duration_s"]
    raw, _ = run(bag, rig, 0.0)
    t0 = time.perf_counter()
    latency_only, report = run(bag, rig, "auto")
    t_import = time.perf_counter() - t0
    t0 = time.perf_counter()
    fitted, cal = self_calibrate(bag, rig)
    t_calibrate = time.perf_counter() - t0
    sweeps, report = sweeps_from_bag(bag, fitted)
    t0 = time.perf_counter()
    results = [classify(s) for s in sweeps]
    t_classify = time.perf_counter() - t0

    def heights(sws):
        return np.array([floor_near(assemble(s).points)[0] for s in sws])

    rows = []
    for i, (sw, res) in enumerate(zip(sweeps, results)):
        h, spread = floor_near(assemble(sw).points)
        c = res.counts()
        first, last = report.half_nods[i]
        rows.append(
            [
                i,
                f"{first}-{last}",
                sw.shape[0],
                len(res.cloud),
                f"{h:.3f}",
                f"{1000 * spread:.1f}",
                c["drivable"],
                c["obstacle"],
            ]
        )
    spreads = [float(r[5]) for r in rows]
    if args.pictures is not None:
        from drivable import viz

        best = int(np.argmax([r.counts()["drivable"] for r in results]))
        res = results[best]
        viz.write_classes_png(
            args.pictures / "turboslam_classes.png",
            res.grid.labels,
            res.grid.origin,
            res.grid.resolution,
            points=res.cloud.points,
            point_labels=res.point_labels[res.cloud.index],
            title=f"TurboSLAM bag, half-nod {best}: fused",
        )
    print(f"TurboSLAM tilting RPLIDAR bag, {len(sweeps)} half-nods, {today()}, {machine()}")
    print(f"command: python benchmarks/turboslam.py {args.data}\n")
    print(
        f"- {report.scans} scans ({report.empty_scans} empty, {report.scans_without_joint} "
        f"without a servo angle before and after, dropped), {report.beams} beams a scan, "
        "one servo angle per beam"
    )
    j = [x for x in fitted.joints if x.name == cal.joint][0]
    lo_iv, hi_iv = cal.latency_interval
    z_lo, z_hi = cal.zero_interval_deg
    if cal.held_out is not None:
        ratio = cal.held_out.heights_std_mm / cal.after.heights_std_mm
        print(
            f"- held out first (the fit on one half of the bag, measured on the other, both "
            f"ways): the half-nods' floor heights spread by {cal.held_out.heights_std_mm:.1f} "
            f"mm (target at most 10 mm), {ratio:.2f} x the {cal.after.heights_std_mm:.1f} mm "
            f"on the whole bag the fit saw (target at most {CARRY_OVER:g} x); "
            f"{cal.held_out_unfitted.heights_std_mm:.1f} mm on the same halves with the rig as "
            f"it is; the floor spread per half-nod {cal.held_out.spread_median_mm:.1f} mm "
            f"(median), {cal.after.spread_median_mm:.1f} mm seen"
        )
    print(
        f"- self-calibration (`drivable bag calibrate`): scan latency {cal.latency:.3f} s "
        f"({lo_iv:.3f}-{hi_iv:.3f}); the servo's zero {j.zero:.2f} deg instead of "
        f"{rig.joints[0].zero:g} ({z_lo:+.2f} to {z_hi:+.2f}); "
        + (
            f"the axis offset's height kept: {cal.dz_kept_because}"
            if cal.dz_kept_because
            else f"the axis offset's height {1000 * cal.offset_dz:+.0f} mm "
            f"({1000 * cal.offset_interval[0]:+.0f} to {1000 * cal.offset_interval[1]:+.0f})"
        )
    )
    print(
        f"- the half-nods' floor heights (within 1.5 m) spread by "
        f"{1000 * np.std(heights(raw)):.1f} mm (std) at the bag's times as they are, "
        f"{1000 * np.std(heights(latency_only)):.1f} mm with the latency fitted, "
        f"{1000 * np.std(heights(sweeps)):.1f} mm self-calibrated (target 5 mm)"
    )
    print(
        f"- floor spread per half-nod within 1.5 m, self-calibrated: {min(spreads):.1f}-"
        f"{max(spreads):.1f} mm (std; target at most 10 mm; the laser's own noise on the floor "
        f"within a single scan is {1000 * single_scan_noise(sweeps):.0f} mm)"
    )
    print(
        f"- import {t_import:.2f} s (the latency search included) + classify "
        f"{t_classify:.2f} s for a {duration:.1f} s bag: "
        f"{duration / (t_import + t_classify):.0f} times faster than the bag's own duration "
        f"(target 20); the self-calibration takes {t_calibrate:.1f} s, once\n"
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
                "drivable",
                "obstacle",
            ],
            rows,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

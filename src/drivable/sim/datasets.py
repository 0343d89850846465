"""Simulated datasets written to disk: calibration logs and a drive through the course with
its poses and world truth (the inputs of ``drivable calibrate`` and ``drivable map``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..hardware import ROBOT_SENSOR_HEIGHT
from ..io._atomic import atomic_output_dir, write_json_atomic, write_npz_atomic
from ..sweep import write_sweep
from .scanner import drive_poses, simulate_calibration, simulate_drive, simulate_repeatability
from .scenes import build_scene
from .truth import CELL, world_cell_truth, write_truth

# the world truth of the course: 11 m x 11 m of 10 cm cells from (-1, -3)
DRIVE_TRUTH_ORIGIN = (-1.0, -3.0)
DRIVE_TRUTH_CELLS = 110


KINDS = ("fit", "coarse", "thesis", "repeatability")


def calibration_log(
    axis: str = "tilt",
    kind: str = "fit",
    *,
    seed: int = 0,
    spoil: float = 0.0,
    one_way: bool = False,
    step: int = 15,
    scans_per_command: int = 1,
) -> dict:
    """A simulated calibration log as the arrays of its ``.npz``.

    ``kind``: ``fit`` (a PWM sweep up and back down, then a slow one), ``coarse`` (steps of
    ``step`` ticks over the range), ``thesis`` (every PWM value 3475-4375, thesis 4.2), each
    up and back down unless ``one_way``; or ``repeatability`` (thesis 4.2.3, with
    ``scans_per_command`` scans at each command)."""
    if kind == "repeatability":
        return simulate_repeatability(axis, seed=seed, scans_per_command=scans_per_command)
    protocol = {"fit": "default", "coarse": "coarse", "thesis": "thesis"}[kind]
    return simulate_calibration(
        axis, protocol=protocol, both=not one_way, step=step, seed=seed, spoil_share=spoil
    )


def write_calibration_log(path: Path, log: dict) -> Path:
    return write_npz_atomic(path, log)


def sweep_files(folder: Path) -> list[Path]:
    """The sweeps of a drive folder in pose order (not their ``.truth.npz``)."""
    return sorted(p for p in Path(folder).glob("sweep_*.npz") if not p.name.endswith(".truth.npz"))


NODS = ("far-to-near", "near-to-far", "both")  # the ways a moving robot's nod may run


def write_drive_dataset(
    out: Path,
    *,
    seed: int = 0,
    sensor_height: float = ROBOT_SENSOR_HEIGHT,
    speed: float | None = None,
    scans: int = 20,
    length: float = 8.0,
    odometry: str = "exact",
    nod: str = "far-to-near",
) -> int:
    """A drive through the ``course`` scene: ``sweep_NNN.npz`` with their truth, ``poses.txt``
    (x y yaw, one row a sweep) and ``world_truth.npz`` (cell labels in the scene's frame).
    Returns the number of sweeps.

    Without ``speed``: the robot stands for each sweep at the poses of
    :func:`~drivable.sim.scanner.drive_poses`. With it (m/s): the robot drives ``length``
    metres along the lane while it nods (``scans`` a sweep, 0.1 s apart), each sweep with
    the poses of its scans (``odometry``: ``exact``, or ``wheel``: 1 % of distance and 0.5
    deg per metre of drift), and ``poses.txt`` the pose at each sweep's end. ``nod``: each
    sweep ``far-to-near`` (the nod plan's order: its tilt rising), ``near-to-far``, or
    ``both`` (down and back up in turn, as a ROS robot's continuous nod)."""
    from ..hardware import scan_plan
    from ..trajectory import yaw_of
    from .scanner import drive_along, simulate_sweep, wheel_odometry

    scene = build_scene("course", seed)
    if speed is None:
        poses = drive_poses()
        runs = simulate_drive(scene, poses, seed=seed, sensor_height=sensor_height)
    else:
        if nod not in NODS:
            raise InputError("--nod", f"{nod!r}: one of {', '.join(NODS)}")
        plan = scan_plan("nod", scans)
        plans = {"far-to-near": (plan, plan), "near-to-far": (plan[::-1], plan[::-1])}
        plans["both"] = (plan, plan[::-1])
        n = max(int(length / (speed * scans * 0.1)), 1)
        true = drive_along((0.0, 0.0, 0.0), speed, np.arange(n * scans) * 0.1)
        believed = (
            wheel_odometry(true, np.random.default_rng(seed + 100)) if odometry == "wheel" else true
        )
        runs = [
            simulate_sweep(
                scene,
                plan=plans[nod][k % 2],
                seed=seed + k,
                sensor_height=sensor_height,
                robot_pose=true[k * scans : (k + 1) * scans],
                odometry=believed[k * scans : (k + 1) * scans],
            )
            for k in range(n)
        ]
        ends = np.array([sweep.poses[-1] for sweep, _ in runs])
        poses = np.column_stack([ends[:, 0], ends[:, 1], yaw_of(ends)])
    origin = np.array(DRIVE_TRUTH_ORIGIN)
    with atomic_output_dir(out, kind="simulated drive") as tmp:
        for i, (sweep, truth) in enumerate(runs):
            write_sweep(tmp / f"sweep_{i:03d}.npz", sweep)
            write_truth(tmp / f"sweep_{i:03d}.truth.npz", truth, sweep)
        np.savetxt(tmp / "poses.txt", poses, fmt="%.6f", header="x y yaw (m, m, rad)")
        write_npz_atomic(
            tmp / "world_truth.npz",
            {
                "cell_labels": world_cell_truth(scene, origin, DRIVE_TRUTH_CELLS),
                "origin": origin,
                "resolution": np.float64(CELL),
            },
        )
        summary = {"kind": "simulated drive", "seed": seed, "sweeps": len(runs)}
        if speed is not None:
            summary |= {"speed_m_s": speed, "scans": scans, "odometry": odometry}
        write_json_atomic(tmp / "summary.json", summary)
    return len(runs)

"""Shared helpers of the tests (not a test module): sweep files with one thing wrong, and
the command line run in this process as a user runs it."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np

from drivable.geometry import roll_tilt_mount

# Cyclone DDS held to the loopback interface, multicast off, the one peer 127.0.0.1: no
# test's DDS traffic leaves the machine
LOOPBACK = (
    '<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface name="lo" '
    'multicast="false"/></Interfaces><AllowMulticast>false</AllowMulticast></General>'
    "<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer "
    'Address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>'
)


def sweep_arrays(**over):
    """The arrays of a small valid sweep file, with ``over`` replacing (None: removing) keys."""
    mount = roll_tilt_mount()
    data = {
        "ranges": np.full((4, 10), 1.5, np.float32),
        "angle_min": np.float64(-0.5),
        "angle_increment": np.float64(0.1),
        "joints": np.zeros((4, 2)),
        "mount": np.array(mount.to_json()),
    }
    data.update(over)
    return {k: v for k, v in data.items() if v is not None}


def write_sweep_arrays(tmp_path, name="s.npz", **over):
    p = tmp_path / name
    np.savez(p, **sweep_arrays(**over))
    return p


# case: (the arrays that differ from a valid sweep, words the error must say)
BAD_SWEEPS = {
    "missing key": (dict(angle_min=None), "missing key 'angle_min'"),
    "no joints": (dict(joints=None), "missing key 'joints'"),
    "dtype": (dict(ranges=np.ones((4, 10), np.int32)), "'ranges' must be float32"),
    "shape": (dict(ranges=np.ones(10, np.float32)), "'ranges' must be 2-D"),
    "scan count": (dict(joints=np.zeros((3, 2))), "'ranges' has 4 scans but 'joints' has 3"),
    "joint count": (dict(joints=np.zeros((4, 3))), "mount names 2 joints but 'joints' has 3"),
    "mount json": (dict(mount=np.array("{not json")), "mount is not valid JSON"),
    "mount axis": (
        dict(
            mount=np.array(
                json.dumps({"joints": [{"name": "a", "axis": "w", "offset": [0, 0, 0]}] * 2})
            )
        ),
        "axis 'w'",
    ),
    "nan joint": (
        dict(joints=np.array([[0, 0], [np.nan, 0], [0, 0], [0, 0]], float)),
        "joint angle not finite (scan 1, joint 0",
    ),
    "inf joint": (
        dict(joints=np.array([[0, 0], [0, 0], [0, np.inf], [0, 0]], float)),
        "joint angle not finite (scan 2, joint 1",
    ),
    "zero increment": (dict(angle_increment=np.float64(0.0)), "'angle_increment' must be finite"),
    "nan increment": (dict(angle_increment=np.float64(np.nan)), "'angle_increment' must be finite"),
    "empty": (dict(ranges=np.zeros((0, 10), np.float32), joints=np.zeros((0, 2))), "empty sweep"),
    "joints dtype": (dict(joints=np.zeros((4, 2), np.int64)), "'joints' must be float64"),
}


def write_good_inputs(d):
    """Good files to spoil, in the folder ``d``: a sweep with its truth (``sweep.npz``,
    ``sweep.truth.npz``), a calibration log and a repeatability log (``log.npz``,
    ``rep.npz``), and one cloud as ``cloud.pcd``, ``cloud.ply`` and ``cloud.npy``."""
    from drivable.io import write_cloud
    from drivable.sim import build_scene, simulate_sweep, write_truth
    from drivable.sim.scanner import simulate_calibration, simulate_repeatability
    from drivable.sweep import write_sweep

    sweep, truth = simulate_sweep(build_scene("floor"), seed=1)
    write_sweep(d / "sweep.npz", sweep)
    write_truth(d / "sweep.truth.npz", truth)
    np.savez_compressed(d / "log.npz", **simulate_calibration("tilt", seed=1))
    np.savez_compressed(d / "rep.npz", **simulate_repeatability(seed=1))
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-5, 5, (2000, 2)), rng.normal(-1.7, 0.01, 2000)])
    write_cloud(d / "cloud.pcd", pts)
    write_cloud(d / "cloud.ply", pts)
    np.save(d / "cloud.npy", pts)
    return d


def offline_occupancy(sweep, stamps, gravity=None) -> np.ndarray:
    """nav2's occupancy values (0-99 drivable by its cost, 100 occupied, -1 unknown) of the
    map the offline pipeline makes of ``sweep`` as it travels over ROS 2 (float32 angles and
    ranges, the LaserScan's range limits 0.02-5.6 m), at the origin."""
    from drivable.labels import Label
    from drivable.maps import fuse_results
    from drivable.pipeline import classify
    from drivable.sweep import Sweep

    sent = Sweep(
        ranges=sweep.ranges.astype(np.float32),
        angle_min=float(np.float32(sweep.angle_min)),
        angle_increment=float(np.float32(sweep.angle_increment)),
        mount=sweep.mount,
        joints=sweep.joints,
        range_min=float(np.float32(0.02)),
        range_max=float(np.float32(5.6)),
        stamps=stamps,
        gravity=gravity,
    )
    world = fuse_results([classify(sent)], np.zeros((1, 3)), 0.1)
    expect = np.full(world.shape, -1, np.int8)
    labels = world.labels()
    # a drivable cell carries its graded cost (issue #45): 0 on the flat, more on a slope
    graded = np.rint(np.clip(np.nan_to_num(world.cost()), 0, 99)).astype(np.int8)
    expect[labels == Label.DRIVABLE] = graded[labels == Label.DRIVABLE]
    expect[labels == Label.OBSTACLE] = 100
    return expect, world


def run_cli(*args) -> tuple[int, str, str]:
    """``drivable ARGS`` through the console script's own entry point, in this process:
    exit code, stdout and stderr."""
    from drivable.cli import main

    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    return code, out.getvalue(), err.getvalue()


def one_error_line(stderr: str) -> str:
    """The stderr of a refused command: exactly one non-empty line, starting with error:."""
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), lines[0]
    return lines[0]


__all__ = [
    "BAD_SWEEPS",
    "LOOPBACK",
    "robot_beside_a_peer",
    "json",
    "offline_occupancy",
    "one_error_line",
    "run_cli",
    "sweep_arrays",
    "write_good_inputs",
    "write_sweep_arrays",
]


def needs(*modules: str, reason: str):
    """A skip marker for a test that needs optional modules (a whole module that needs one
    calls ``pytest.importorskip`` at its top instead)."""
    import importlib.util

    import pytest

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    return pytest.mark.skipif(bool(missing), reason=f"{', '.join(missing)}: {reason}")


def robot_beside_a_peer(run_args, peer_args, env, *, timeout=300):
    """``drivable run RUN_ARGS`` in a process of its own, and ``python PEER_ARGS`` beside it
    until the peer ends; then the robot is stopped as Ctrl-C stops it. Returns the peer's
    completed process, the robot's exit code and its stderr."""
    import signal
    import subprocess
    import sys

    robot = subprocess.Popen(
        [sys.executable, "-m", "drivable", "run", *map(str, run_args)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        peer = subprocess.run(
            [sys.executable, *map(str, peer_args)],
            env=env, capture_output=True, text=True, timeout=timeout,
        )  # fmt: skip
    finally:
        robot.send_signal(signal.SIGINT)
        _, err = robot.communicate(timeout=120)
    return peer, robot.returncode, err

"""Fuzzing every reader with hypothesis, from valid seed files: the only outcomes allowed are
a result or :class:`~drivable.errors.InputError`, and a file of K bytes never makes a reader
allocate more than a small multiple of K plus a constant.

A bounded run is part of the tests (``ci`` profile: a few dozen examples a reader, well
under two minutes in all). Longer: ``HYPOTHESIS_PROFILE=long python -m pytest
tests/test_fuzz.py`` (2,000 examples a reader), or set ``DRIVABLE_FUZZ_EXAMPLES=N``.
"""

from __future__ import annotations

import os
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import sweep_arrays
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivable.calibration import read_calibration, read_calibration_log
from drivable.config import load_config
from drivable.errors import InputError
from drivable.io import read_cloud, write_cloud
from drivable.maps import read_poses
from drivable.sim import read_truth
from drivable.sweep import read_sweep

_examples = int(os.environ.get("DRIVABLE_FUZZ_EXAMPLES", "0"))
settings.register_profile(
    "ci",
    max_examples=_examples or 40,
    deadline=None,
    derandomize=True,
    suppress_health_check=list(HealthCheck),
)
settings.register_profile(
    "long", max_examples=_examples or 2000, deadline=None, suppress_health_check=list(HealthCheck)
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

MEMORY_FACTOR = 64  # bytes a reader may hold per byte of its file ...
MEMORY_CONSTANT = 32 << 20  # ... plus this


def _seed_files(folder: Path) -> dict[str, Path]:
    """Small valid files, one per reader and format."""
    from drivable.sim import build_scene, simulate_sweep, write_truth
    from drivable.sim.scanner import simulate_calibration

    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-3, 3, (60, 2)), rng.normal(-1, 0.01, 60)])
    seeds = {}
    for ext in (".npy", ".ply", ".pcd"):
        seeds[f"cloud{ext}"] = write_cloud(folder / f"cloud{ext}", pts)
    kitti = folder / "cloud.bin"
    np.column_stack([pts, np.ones(60)]).astype("<f4").tofile(kitti)
    seeds["cloud.bin"] = kitti
    ascii_ply = folder / "ascii.ply"
    ascii_ply.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
        "property float y\nproperty float z\nproperty uchar ring\nend_header\n"
        "1 2 3 0\n4 5 6 1\n7 8 9 2\n"
    )
    seeds["ascii.ply"] = ascii_ply
    ascii_pcd = folder / "ascii.pcd"
    ascii_pcd.write_text(
        "VERSION .7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\n"
        "COUNT 1 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\n"
        "DATA ascii\n1 2 3 4\n5 6 7 8\n9 1 2 3\n"
    )
    seeds["ascii.pcd"] = ascii_pcd
    structured = folder / "structured.npy"
    np.save(structured, np.zeros(5, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("ring", "u2")]))
    seeds["structured.npy"] = structured
    try:
        import laspy

        las = laspy.LasData(laspy.LasHeader(point_format=3, version="1.2"))
        las.x, las.y, las.z = pts[:20, 0], pts[:20, 1], pts[:20, 2]
        las.write(folder / "cloud.las")
        seeds["cloud.las"] = folder / "cloud.las"
    except ImportError:  # pragma: no cover - laspy is in the test extra
        pass
    sweep = folder / "sweep.npz"
    np.savez(sweep, **sweep_arrays(stamps=np.arange(4.0)))
    seeds["sweep.npz"] = sweep
    compressed = folder / "compressed.npz"
    np.savez_compressed(compressed, **sweep_arrays())
    seeds["compressed.npz"] = compressed
    log = simulate_calibration("tilt", n_pwm=6, repeats=1, slow_ticks=0, seed=0)
    log["ranges"] = log["ranges"][..., 300:380]
    np.savez_compressed(folder / "log.npz", **log)
    seeds["log.npz"] = folder / "log.npz"
    _, truth = simulate_sweep(
        build_scene("floor"), plan=np.array([[0.0, 20.0], [0.0, 30.0]]), seed=0
    )
    seeds["t.truth.npz"] = write_truth(folder / "t.truth.npz", truth)
    for name, text in (
        ("c.toml", "profile = 'lidar'\n[robot]\nmax_step = 0.2\n"),
        ("c.yaml", "robot:\n  max_step: 0.2\ngrid: {cell_size: 0.2}\n"),
        ("c.json", '{"robot": {"max_step": 0.2}}'),
        ("poses.txt", "# x y yaw\n0 0 0\n1.5 -2 0.3\n"),
        ("calib.json", '{"ticks_per_degree": 17.4, "offset_ticks": 3500, "deadband_ticks": 8}'),
    ):
        (folder / name).write_text(text)
        seeds[name] = folder / name
    return seeds


READERS = {
    "cloud.npy": read_cloud,
    "cloud.ply": read_cloud,
    "cloud.pcd": read_cloud,
    "cloud.bin": read_cloud,
    "ascii.ply": read_cloud,
    "ascii.pcd": read_cloud,
    "structured.npy": read_cloud,
    "cloud.las": read_cloud,
    "sweep.npz": read_sweep,
    "compressed.npz": read_sweep,
    "log.npz": read_calibration_log,
    "t.truth.npz": read_truth,
    "c.toml": load_config,
    "c.yaml": load_config,
    "c.json": load_config,
    "poses.txt": read_poses,
    "calib.json": read_calibration,
}


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return _seed_files(tmp_path_factory.mktemp("seeds"))


def test_every_seed_reads(seeds):
    """The seeds are valid: the fuzzer starts from files the readers accept."""
    assert set(READERS) <= set(seeds), set(READERS) - set(seeds)
    for name, reader in READERS.items():
        reader(seeds[name])


# one mutation: overwrite a run of bytes, flip a bit, cut the file, insert or repeat bytes
mutation = st.one_of(
    st.tuples(st.just("overwrite"), st.floats(0, 1), st.binary(min_size=1, max_size=16)),
    st.tuples(st.just("flip"), st.floats(0, 1), st.integers(0, 7)),
    st.tuples(st.just("cut"), st.floats(0, 1), st.just(b"")),
    st.tuples(st.just("insert"), st.floats(0, 1), st.binary(min_size=1, max_size=64)),
    st.tuples(
        st.just("digits"),
        st.floats(0, 1),
        st.sampled_from([b"99999999999", b"-1", b"nan", b"1e308", b"0", b"abc", b"\xff\xfe"]),
    ),
)


def _mutate(data: bytes, steps) -> bytes:
    buf = bytearray(data)
    for kind, where, arg in steps:
        i = min(int(where * len(buf)), max(len(buf) - 1, 0))
        if kind == "overwrite":
            buf[i : i + len(arg)] = arg
        elif kind == "flip":
            if buf:
                buf[i] ^= 1 << arg
        elif kind == "cut":
            del buf[i:]
        else:
            buf[i:i] = arg
    return bytes(buf)


def _read_bounded(reader, path: Path) -> None:
    size = path.stat().st_size
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a reader warns nobody: it answers or refuses
            try:
                reader(path)
            except InputError as exc:
                assert "\n" not in str(exc) and str(path) in str(exc), str(exc)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= MEMORY_FACTOR * size + MEMORY_CONSTANT, (peak, size)


@pytest.mark.parametrize("name", sorted(READERS))
def test_fuzz_reader(seeds, tmp_path_factory, name):
    reader, seed = READERS[name], seeds[name]
    data = seed.read_bytes()
    folder = tmp_path_factory.mktemp("fuzz")
    target = folder / seed.name

    @given(st.lists(mutation, min_size=1, max_size=4))
    def run(steps):
        target.write_bytes(_mutate(data, steps))
        _read_bounded(reader, target)

    run()

"""Batches on a real Dask cluster on 127.0.0.1: the same labels as one at a time, a rerun
that skips what is done, a corrupt input that fails alone, a killed worker whose tasks are
done again, and an external scheduler and worker started as separate processes."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import run_cli

pytest.importorskip("distributed")

from drivable.batch import run_batch
from drivable.hardware import scan_plan
from drivable.pipeline import classify
from drivable.sim import build_scene, simulate_sweep
from drivable.sweep import write_sweep

pytestmark = pytest.mark.slow  # a live robot or a cluster: the quick loop skips it

N_SWEEPS = N_CLOUDS = 20


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """20 simulated sweeps (short nods) and 20 synthetic LiDAR clouds."""
    d = tmp_path_factory.mktemp("data")
    plan = scan_plan("nod", 24)  # short nods: the batch, not the classifier, is tested
    scenes = ["floor", "stepfield", "bar", "box", "cliff"]
    for i in range(N_SWEEPS):
        sweep, _ = simulate_sweep(build_scene(scenes[i % 5], i), plan=plan, seed=i)
        write_sweep(d / f"sweep_{i:02d}.npz", sweep)
    rng = np.random.default_rng(0)
    for i in range(N_CLOUDS):
        ground = np.column_stack([rng.uniform(-20, 20, (3000, 2)), rng.normal(-1.7, 0.02, 3000)])
        box = np.column_stack([rng.uniform(5, 7, (300, 2)), rng.uniform(-1.7, 0.0, 300)])
        np.save(d / f"cloud_{i:02d}.npy", np.vstack([ground, box]))
    return d


def _labels(folder):
    return {p.name: np.load(p / "point_labels.npy") for p in sorted(folder.iterdir()) if p.is_dir()}


def test_local_cluster_same_labels_rerun_skips_corrupt_fails_alone(dataset, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = run_cli(
        "classify", dataset, "--out", out, "--workers", "2", "--pictures", "none"
    )
    assert code == 0, err
    assert "40 classified, 0 skipped" in stdout
    index = json.loads((out / "index.json").read_text())
    assert len(index) == 40 and all(e["status"] == "done" for e in index.values())
    got = _labels(out)
    from drivable.inputs import load_input

    for path in sorted(dataset.iterdir()):  # byte for byte what one-at-a-time runs give
        serial = classify(load_input(path)[0]).point_labels
        assert serial.tobytes() == got[path.stem].tobytes(), path.name
    code, stdout, _ = run_cli("classify", dataset, "--out", out, "--workers", "2")
    assert code == 0 and "0 classified, 40 skipped" in stdout
    # the rerun's index keeps what the run that made each folder measured (the cluster
    # tutorial's seconds and counts; a rerun had dropped them)
    again = json.loads((out / "index.json").read_text())
    for key, entry in again.items():
        assert entry["status"] == "skipped (complete)"
        assert entry["seconds"] == index[key]["seconds"] and entry["counts"] == index[key]["counts"]
    bad = tmp_path / "bad"
    bad.mkdir()
    for p in sorted(dataset.iterdir())[:39]:
        (bad / p.name).write_bytes(p.read_bytes())
    (bad / "cloud_99.npy").write_bytes(b"\x93NUMPY garbage")
    code, stdout, err = run_cli(
        "classify", bad, "--out", tmp_path / "bad_out", "--workers", "2", "--pictures", "none"
    )
    assert code == 2 and "39 classified" in stdout and "1 of 40 inputs failed" in err
    entry = json.loads((tmp_path / "bad_out" / "index.json").read_text())[str(bad / "cloud_99.npy")]
    assert entry["status"] == "failed" and "cloud_99.npy" in entry["error"]


def test_a_killed_worker_costs_only_its_tasks(dataset, tmp_path):
    """Kill one of two worker processes while the batch runs: every input is still done,
    once, with the labels of an undisturbed run, and no temporary folder is left."""
    from distributed import Client, LocalCluster

    files = sorted(dataset.iterdir())
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
    )
    try:
        client = Client(cluster)
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_soon(done, total):
            if done == 3 and not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        index = run_batch(
            files,
            tmp_path / "out",
            pictures="none",
            scheduler=cluster.scheduler_address,
            progress=kill_soon,
        )
        client.close()
    finally:
        cluster.close()
    assert killed and all(e["status"] == "done" for e in index.values()), index
    assert not list((tmp_path / "out").glob(".*.tmp"))
    reference = run_batch(files[:6], tmp_path / "ref", pictures="none", workers=1)
    assert reference and all(e["status"] == "done" for e in reference.values())
    got, want = _labels(tmp_path / "out"), _labels(tmp_path / "ref")
    for name, labels in want.items():
        assert labels.tobytes() == got[name].tobytes()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_and_worker_processes(dataset, tmp_path):
    port = _free_port()
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    scheduler = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--dashboard-address",
            ":0",
            "--no-show",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    worker = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_worker",
            f"tcp://127.0.0.1:{port}",
            "--nworkers",
            "1",
            "--nthreads",
            "1",
            "--host",
            "127.0.0.1",
            "--no-dashboard",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    try:
        from distributed import Client

        deadline = time.time() + 60
        while True:
            try:
                with Client(f"tcp://127.0.0.1:{port}", timeout=5) as c:
                    c.wait_for_workers(1, timeout=30)
                break
            except (OSError, TimeoutError):
                if time.time() > deadline:
                    raise
                time.sleep(0.5)
        files = sorted(dataset.iterdir())[::8]
        code, stdout, err = run_cli(
            "classify",
            *files,
            "--out",
            tmp_path / "ext",
            "--scheduler",
            f"tcp://127.0.0.1:{port}",
            "--pictures",
            "none",
        )
        assert code == 0, err
        assert f"{len(files)} classified" in stdout
        for f in files[:2]:
            want = classify(np.load(f)).point_labels if f.suffix == ".npy" else None
            if want is not None:
                got = np.load(tmp_path / "ext" / f.stem / "point_labels.npy")
                assert got.tobytes() == want.tobytes()
    finally:
        for proc in (worker, scheduler):
            proc.terminate()
        for proc in (worker, scheduler):
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()


def test_evaluate_many_frames_on_the_cluster(tmp_path):
    """SemanticKITTI-layout frames (labels/, velodyne/) scored frame by frame on 2 workers:
    the same per-frame and per-sequence means as in one process."""
    rng = np.random.default_rng(3)
    seq = tmp_path / "sequences" / "00"
    (seq / "labels").mkdir(parents=True)
    (seq / "velodyne").mkdir()
    pred = tmp_path / "pred"
    for k in range(6):
        ground = np.column_stack([rng.uniform(-20, 20, (2000, 2)), rng.normal(-1.7, 0.02, 2000)])
        box = np.column_stack([rng.uniform(5, 7, (200, 2)), rng.uniform(-1.7, 0.0, 200)])
        pts = np.vstack([ground, box]).astype(np.float32)
        np.column_stack([pts, np.zeros(len(pts), np.float32)]).tofile(
            seq / "velodyne" / f"{k:06d}.bin"
        )
        np.concatenate([np.full(2000, 40, "<u4"), np.full(200, 10, "<u4")]).tofile(
            seq / "labels" / f"{k:06d}.label"
        )
        (pred / f"{k:06d}").mkdir(parents=True)
        np.save(
            pred / f"{k:06d}" / "point_labels.npy", classify(pts.astype(np.float64)).point_labels
        )
    code, _, err = run_cli("evaluate", pred, seq / "labels", "--json", tmp_path / "one.json")
    assert code == 0, err
    code, _, err = run_cli(
        "evaluate", pred, seq / "labels", "--json", tmp_path / "dask.json", "--workers", "2"
    )
    assert code == 0, err
    one = json.loads((tmp_path / "one.json").read_text())
    many = json.loads((tmp_path / "dask.json").read_text())
    assert one == many and one["n_frames"] == 6 and one["mean"]["f1"] > 90


def test_output_names_stay_inside_out_and_never_repeat():
    """Known answers: repeated stems take their folder, then their suffix, then a number;
    no name holds a separator, starts with a dot or is the index's own."""
    from drivable.batch import output_names

    assert output_names([Path("/tmp/x/good/c.bin"), Path("/tmp/x/good/c.npy")]) == [
        "c_bin",
        "c_npy",
    ]
    assert output_names([Path("a/scan.bin"), Path("a/scan.pcd"), Path("b/scan.bin")]) == [
        "a_scan_bin",
        "a_scan_pcd",
        "b_scan",
    ]
    assert output_names([Path("a/../b/x.bin"), Path("b/y.bin")]) == ["x", "y"]
    assert output_names([Path("/x.bin"), Path("/a/x.bin")]) == ["x", "a_x"]
    names = output_names(
        [Path("a_b/scan.bin"), Path("a/b_scan.bin"), Path("a/b/scan.bin"), Path(".hidden.npy")]
    )
    assert len(set(names)) == 4 and names[3] == "_hidden"
    assert output_names([Path("index.json.npy")]) != ["index.json"]


def test_a_batch_of_absolute_paths_with_one_stem_writes_each_inside_out(dataset, tmp_path):
    """Two clouds named c (c.bin, c.npy) given by absolute paths, a third by a path with
    '..' and a fourth with the same stem in another folder: four folders inside --out, each
    made from its own input, and nothing written anywhere else (the old names joined the
    paths' parts, '/' among them, and put both c's in one folder at the filesystem root)."""
    src = np.load(sorted(dataset.glob("cloud_*.npy"))[0])
    good, other = tmp_path / "good", tmp_path / "other"
    good.mkdir()
    other.mkdir()
    np.save(good / "c.npy", src)
    xyzi = np.column_stack([src[:100], np.zeros(100)]).astype(np.float32)
    xyzi.tofile(good / "c.bin")  # another cloud (KITTI's x, y, z, intensity): 100 points
    np.save(other / "c.npy", src[:500])
    inputs = [good / "c.bin", good / "c.npy", other / ".." / "good" / "c.npy", other / "c.npy"]
    before = set(tmp_path.iterdir())
    out = tmp_path / "wk"
    code, stdout, err = run_cli(
        "classify", *inputs, "--out", out, "--workers", "1", "--pictures", "none"
    )
    assert code == 0, err
    assert set(tmp_path.iterdir()) - before == {out}
    index = json.loads((out / "index.json").read_text())
    assert list(index) == [str(p) for p in [inputs[0], inputs[1], inputs[3]]]  # one input twice
    folders = [e["output"] for e in index.values()]
    assert len(set(folders)) == 3 and all("/" not in f for f in folders)
    sizes = {100, len(src), 500}
    for path, entry in index.items():
        summary = json.loads((out / entry["output"] / "summary.json").read_text())
        assert Path(summary["input"]).resolve() == Path(path).resolve()
        n = len(np.load(out / entry["output"] / "point_labels.npy"))
        assert n in sizes
        sizes.remove(n)
    code, stdout, _ = run_cli("classify", *inputs, "--out", out, "--workers", "1")
    assert code == 0 and "0 classified, 3 skipped" in stdout


def test_a_name_that_is_not_utf8_fails_nothing_in_a_batch(tmp_path):
    """One input named with a byte that is not UTF-8 broke the Dask connection and every
    input failed; its path crosses as bytes now, and both are classified."""
    folder = tmp_path / "in"
    folder.mkdir()
    sweep, _ = simulate_sweep(build_scene("floor", 1), plan=scan_plan("nod", 24), seed=1)
    write_sweep(folder / "a.npz", sweep)
    odd = os.fsdecode(b"b\xff.npz")
    (folder / odd).write_bytes((folder / "a.npz").read_bytes())
    out = tmp_path / "out"
    code, stdout, err = run_cli("classify", folder, "--out", out, "--workers", "1")
    assert code == 0, err
    assert "2 classified" in stdout and "0 failed" in stdout
    index = json.loads((out / "index.json").read_text())
    assert [e["status"] for e in index.values()] == ["done", "done"]
    assert (out / os.fsdecode(b"b\xff") / "classes.png").is_file()  # its picture's title too
    assert np.array_equal(
        np.load(out / "a" / "point_labels.npy"),
        np.load(out / os.fsdecode(b"b\xff") / "point_labels.npy"),
    )


def test_a_rig_over_a_folder_of_sweeps_classifies_the_sweeps(tmp_path):
    """--rig opened every input as a bag: a simulate-drive folder failed on each of its
    sweeps (and on world_truth.npz, which a folder's expansion now leaves out with the
    other truth files)."""
    drive = tmp_path / "drive"
    code, _, err = run_cli("simulate", "drive", "--out", drive)
    assert code == 0, err
    rig = tmp_path / "rig.toml"
    rig.write_text('scan_topic = "/scan"\n')
    out = tmp_path / "out"
    code, stdout, err = run_cli(
        "classify", drive, "--out", out, "--workers", "1", "--rig", rig, "--pictures", "none"
    )
    assert code == 0, err
    index = json.loads((out / "index.json").read_text())
    assert sorted(Path(k).name for k in index) == [f"sweep_{i:03d}.npz" for i in range(6)]
    assert all(e["status"] == "done" for e in index.values())

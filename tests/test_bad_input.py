"""Every malformed input and absurd option a careless user tried: exit code 2, one line on
stderr that names the file (or option) and the problem, and nothing left behind."""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import (
    needs,
    one_error_line,
    run_cli,
    sweep_arrays,
    write_good_inputs,
    write_sweep_arrays,
)

from drivable.io._atomic import MARKER, atomic_output_dir


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """Good files to spoil: a sweep (with truth), a calibration log, a cloud."""
    return write_good_inputs(tmp_path_factory.mktemp("good"))


def _listing(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def _refused(tmp_path, *args, says: str, names: object | None = None) -> str:
    """Run ``drivable ARGS``: exit 2, one error line holding ``says`` and the name of
    ``names``, and no new file or folder under tmp_path."""
    before = _listing(tmp_path)
    code, _, err = run_cli(*args)
    assert code == 2, err
    line = one_error_line(err)
    assert says in line, line
    if names is not None:
        assert str(names) in line, line
    assert _listing(tmp_path) == before, _listing(tmp_path) - before
    return line


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


# ----------------------------------------------------------------------------- data loss


@pytest.mark.slow
def test_folder_with_a_foreign_file_is_refused_and_kept(tmp_path, inputs):
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "summary.json").write_text("{}")
    (proj / "thesis.tex").write_text("x")
    _refused(
        tmp_path,
        "classify",
        inputs / "sweep.npz",
        "--out",
        proj,
        says="holds files drivable did not write (summary.json, thesis.tex)",
        names=proj,
    )
    assert (proj / "thesis.tex").read_text() == "x"


def test_classify_never_replaces_a_simulated_drive(tmp_path, inputs):
    drive = tmp_path / "drive"
    assert run_cli("simulate", "drive", "--out", drive)[0] == 0
    sweeps = sorted(p.name for p in drive.iterdir())
    _refused(
        tmp_path,
        "classify",
        inputs / "sweep.npz",
        "--out",
        drive,
        says="holds a drivable simulated drive output",
        names=drive,
    )
    assert sorted(p.name for p in drive.iterdir()) == sweeps


def test_our_folder_is_replaced_but_not_with_a_foreign_file_added(tmp_path, inputs):
    out = tmp_path / "out"
    assert run_cli("classify", inputs / "sweep.npz", "--out", out, "--no-pictures")[0] == 0
    marker = json.loads((out / MARKER).read_text())
    assert marker["kind"] == "classify" and "point_labels.npy" in marker["files"]
    assert run_cli("classify", inputs / "sweep.npz", "--out", out, "--no-pictures")[0] == 0
    (out / "notes.txt").write_text("mine")
    _refused(
        tmp_path,
        "classify",
        inputs / "sweep.npz",
        "--out",
        out,
        says="holds files drivable did not write (notes.txt)",
    )


def test_sigterm_removes_the_temporary_folder(tmp_path):
    """A SIGTERM while the demo writes its outputs leaves neither the folder nor its
    temporary twin."""
    out = tmp_path / "demo"
    proc = subprocess.Popen(
        [sys.executable, "-m", "drivable", "demo", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmp_path.glob(".demo.*")):
        time.sleep(0.005)
    assert list(tmp_path.glob(".demo.*")), "the demo never started writing"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []


def test_sigterm_handler_unwinds_an_output_folder(tmp_path):
    from drivable.cli import _terminate

    old = signal.signal(signal.SIGTERM, _terminate)
    try:
        with pytest.raises(SystemExit) as exc, atomic_output_dir(tmp_path / "o") as tmp:
            (tmp / "big.bin").write_bytes(b"\0" * 1000)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
        assert exc.value.code == 128 + signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, old)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_outputs_follow_the_umask(tmp_path, inputs, umask):
    old = os.umask(umask)
    try:
        out = tmp_path / "out"
        assert run_cli("classify", inputs / "sweep.npz", "--out", out, "--no-pictures")[0] == 0
        cal = tmp_path / "cal" / "c.json"
        assert run_cli("calibrate", "fit", inputs / "log.npz", "--out", cal)[0] == 0
    finally:
        os.umask(old)
    assert (out.stat().st_mode & 0o777) == 0o777 & ~umask
    for f in [*out.iterdir(), cal, cal.with_name("c_fit.png")]:
        assert (f.stat().st_mode & 0o777) == 0o666 & ~umask, f


# ----------------------------------------------------------------------------- damaged files


def _damage_member(src: Path, dst: Path, member: str = "ranges.npy") -> Path:
    """A complete zip whose member's deflate stream is spoiled in the middle."""
    raw = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as zf:
        info = zf.getinfo(member)
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    mid = start + info.compress_size // 2
    raw[mid : mid + 64] = bytes(64)
    dst.write_bytes(bytes(raw))
    return dst


@pytest.mark.parametrize(
    "command", ["classify", "assemble", "bench", "map", "evaluate", "calibrate"]
)
def test_damaged_compressed_npz_is_one_line_everywhere(tmp_path, inputs, command):
    if command == "calibrate":
        bad = _damage_member(inputs / "log.npz", tmp_path / "log.npz")
        args = ["calibrate", "fit", bad, "--out", tmp_path / "c.json"]
    elif command == "evaluate":
        out = tmp_path / "pred"
        assert run_cli("classify", inputs / "sweep.npz", "--out", out, "--no-pictures")[0] == 0
        bad = _damage_member(inputs / "sweep.truth.npz", tmp_path / "t.truth.npz", "labels.npy")
        args = ["evaluate", out, bad]
    else:
        sweep = sweep_arrays(
            ranges=np.random.default_rng(0).uniform(0.1, 3, (40, 300)).astype(np.float32),
            joints=np.zeros((40, 2)),
        )
        bad = tmp_path / "s.npz"
        np.savez_compressed(bad, **sweep)
        _damage_member(bad, bad)
        poses = tmp_path / "poses.txt"
        poses.write_text("0 0 0\n")
        args = {
            "classify": ["classify", bad, "--out", tmp_path / "o"],
            "assemble": ["assemble", bad, "--out", tmp_path / "c.ply"],
            "bench": ["bench", bad, "--runs", "1"],
            "map": ["map", bad, "--poses", poses, "--out", tmp_path / "m"],
        }[command]
    _refused(tmp_path, *args, says="damaged", names=bad)


def _npy_with_header(path: Path, header: str, body: bytes = b"") -> Path:
    h = header.encode("latin1")
    h += b" " * (-(len(h) + 11) % 64) + b"\n"
    path.write_bytes(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h + body)
    return path


def test_bad_npy_headers(tmp_path):
    p = _npy_with_header(
        tmp_path / "tok.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (3,"
    )
    _refused(
        tmp_path, "classify", p, "--out", tmp_path / "o", says="not a valid .npy header", names=p
    )
    p = _npy_with_header(
        tmp_path / "huge.npy",
        "{'descr': '<f8', 'fortran_order': False, 'shape': (400000000000, 3), }",
    )
    _refused(
        tmp_path,
        "classify",
        p,
        "--out",
        tmp_path / "o",
        says="header declares shape (400000000000, 3)",
        names=p,
    )
    p = tmp_path / "obj.npy"
    np.save(p, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    line = _refused(
        tmp_path, "classify", p, "--out", tmp_path / "o", says="Python objects", names=p
    )
    assert "allow_pickle" not in line
    p = tmp_path / "rnd.npz"
    p.write_bytes(np.random.default_rng(1).bytes(3000))
    line = _refused(tmp_path, "classify", p, "--out", tmp_path / "o", says="not an .npz", names=p)
    assert "allow_pickle" not in line


PLY_CASES = {
    "count not a number": (
        b"ply\nformat ascii 1.0\nelement vertex abc\nproperty float x\nend_header\n",
        "count 'abc' is not a whole number",
    ),
    "no newline after end_header": (
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x"
        b"\nproperty float y\nproperty float z\nend_header",
        "not followed by a line end",
    ),
    "bare property": (
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty\nend_header\n1 2 3\n",
        "is not 'property TYPE NAME'",
    ),
    "negative binary count": (
        b"ply\nformat binary_little_endian 1.0\nelement vertex -120\n"
        b"property float x\nproperty float y\nproperty float z\n"
        b"end_header\n" + bytes(12),
        "negative count (-120)",
    ),
    "negative ascii count": (
        b"ply\nformat ascii 1.0\nelement vertex -5\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n1 2 3\n",
        "negative count (-5)",
    ),
    "more lines than declared": (
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n1 2 3\n4 5 6\n",
        "declares 1 vertices but has 2 lines",
    ),
}


@pytest.mark.parametrize("case", sorted(PLY_CASES))
def test_bad_ply(tmp_path, case):
    data, says = PLY_CASES[case]
    p = tmp_path / "c.ply"
    p.write_bytes(data)
    _refused(tmp_path, "classify", p, "--out", tmp_path / "o", says=says, names=p)


def test_bad_ply_in_a_view_folder(tmp_path, inputs):
    out = tmp_path / "out"
    assert run_cli("classify", inputs / "cloud.npy", "--out", out, "--no-pictures")[0] == 0
    (out / "points.ply").write_bytes(PLY_CASES["count not a number"][0])
    _refused(tmp_path, "view", out, "--port", "0", says="is not a whole number")


PCD_HEAD = (
    "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT {count}\nWIDTH {n}\n"
    "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {kind}\n"
)


def test_lying_pcd_headers(tmp_path, inputs):
    good = (inputs / "cloud.pcd").read_bytes()
    half = tmp_path / "half.pcd"
    half.write_bytes(good[: len(good) // 2])
    _refused(
        tmp_path,
        "classify",
        half,
        "--out",
        tmp_path / "o",
        says="declares 2000 points (24000 B) but its body holds",
        names=half,
    )
    many = tmp_path / "many.pcd"
    many.write_bytes(
        PCD_HEAD.format(count="1 1 1", n=99999999, kind="binary").encode() + bytes(12 * 100)
    )
    _refused(
        tmp_path,
        "classify",
        many,
        "--out",
        tmp_path / "o",
        says="declares 99999999 points",
        names=many,
    )
    asc = tmp_path / "asc.pcd"
    asc.write_text(PCD_HEAD.format(count="1 1 1", n=400000000, kind="ascii") + "1 2 3\n")
    _refused(
        tmp_path,
        "classify",
        asc,
        "--out",
        tmp_path / "o",
        says="declares 400000000 points but has 1 data lines",
        names=asc,
    )
    bomb = tmp_path / "bomb.pcd"
    bomb.write_text(PCD_HEAD.format(count="1 199999999999 1", n=1, kind="binary"))
    _refused(
        tmp_path, "classify", bomb, "--out", tmp_path / "o", says="declares 1 points", names=bomb
    )
    empty = tmp_path / "empty.pcd"
    empty.write_bytes(b"")
    _refused(tmp_path, "classify", empty, "--out", tmp_path / "o", says="empty file", names=empty)
    odd = tmp_path / "type.pcd"
    odd.write_text(
        PCD_HEAD.format(count="1 1 1", n=1, kind="ascii").replace("TYPE F F F", "TYPE F Q F")
        + "1 2 3\n"
    )
    _refused(tmp_path, "classify", odd, "--out", tmp_path / "o", says="TYPE Q", names=odd)


@needs("laspy", reason="the test extra installs it")
def test_las_claiming_billions_of_points(tmp_path):
    import laspy

    las = laspy.LasData(laspy.LasHeader(point_format=3, version="1.2"))
    las.x = las.y = las.z = np.arange(5.0)
    p = tmp_path / "big.las"
    las.write(p)
    raw = bytearray(p.read_bytes())
    raw[107:111] = struct.pack("<I", 2_900_000_000)  # the legacy point count
    p.write_bytes(bytes(raw))
    _refused(
        tmp_path, "classify", p, "--out", tmp_path / "o", says="declares 2900000000 points", names=p
    )


# ----------------------------------------------------------------------------- wrong types


def test_wrong_types_inside_files(tmp_path, inputs):
    rec = np.zeros(10, dtype=[("x", "U4"), ("y", "f4"), ("z", "f4")])
    p = tmp_path / "s.npy"
    np.save(p, rec)
    _refused(
        tmp_path,
        "classify",
        p,
        "--out",
        tmp_path / "o",
        says="field 'x' must be scalar numbers",
        names=p,
    )
    rec = np.zeros(10, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("ring", "U2")])
    np.save(p, rec)
    _refused(tmp_path, "classify", p, "--out", tmp_path / "o", says="field 'ring'", names=p)
    bad = write_sweep_arrays(tmp_path, stamps=np.array(["a", "b", "c", "d"]))
    _refused(
        tmp_path,
        "classify",
        bad,
        "--out",
        tmp_path / "o",
        says="'stamps' must be numbers",
        names=bad,
    )
    deep = write_sweep_arrays(
        tmp_path, name="deep.npz", mount=np.array("[" * 100000 + "]" * 100000)
    )
    _refused(
        tmp_path,
        "classify",
        deep,
        "--out",
        tmp_path / "o",
        says="mount is not valid JSON",
        names=deep,
    )


@pytest.mark.parametrize(
    "key,value,says",
    [
        ("angle_increment", np.array("0.01"), "'angle_increment' must be a number"),
        ("angle_min", np.array([0.1, 0.2]), "'angle_min' must be a scalar"),
        ("axis_height", np.array("tall"), "'axis_height' must be a number"),
        ("ranges", np.array([["a", "b"]]), "'ranges' must be numbers"),
    ],
)
def test_bad_calibration_logs(tmp_path, inputs, key, value, says):
    with np.load(inputs / "log.npz") as z:
        data = dict(z)
    data[key] = value
    p = tmp_path / "log.npz"
    np.savez(p, **data)
    _refused(tmp_path, "calibrate", "fit", p, "--out", tmp_path / "c.json", says=says, names=p)


def test_bad_calibration_files_and_text_files(tmp_path, inputs):
    sweep = sweep_arrays(joints=None, pwm=np.full((4, 2), 3900, np.int64))
    s = tmp_path / "pwm.npz"
    np.savez(s, **sweep)
    cal = tmp_path / "cal.json"
    cal.write_text("[1, 2]")
    _refused(
        tmp_path,
        "classify",
        s,
        "--out",
        tmp_path / "o",
        "--calibration",
        cal,
        "--calibration",
        cal,
        says="must be a JSON object",
        names=cal,
    )
    folder = tmp_path / "caldir"
    folder.mkdir()
    _refused(
        tmp_path,
        "assemble",
        s,
        "--out",
        tmp_path / "c.ply",
        "--calibration",
        folder,
        "--calibration",
        folder,
        says="is a folder",
        names=folder,
    )
    latin = tmp_path / "cfg.toml"
    latin.write_bytes("[robot]\nmax_step = 0.1 # \xe9tape\n".encode("latin1"))
    _refused(
        tmp_path,
        "classify",
        inputs / "sweep.npz",
        "--out",
        tmp_path / "o",
        "--config",
        latin,
        says="not UTF-8",
        names=latin,
    )
    poses = tmp_path / "poses.txt"
    poses.write_bytes("0 0 0 # d\xe9part\n".encode("latin1"))
    _refused(
        tmp_path,
        "map",
        inputs / "sweep.npz",
        "--poses",
        poses,
        "--out",
        tmp_path / "m",
        says="not UTF-8",
        names=poses,
    )


def test_corrupt_prediction_folders(tmp_path, inputs):
    out = tmp_path / "pred"
    assert run_cli("classify", inputs / "sweep.npz", "--out", out, "--no-pictures")[0] == 0
    (out / "grid.npz").write_bytes(b"junk")
    _refused(
        tmp_path,
        "evaluate",
        out,
        inputs / "sweep.truth.npz",
        says="not an .npz",
        names=out / "grid.npz",
    )
    kitti = tmp_path / "k"
    assert run_cli("classify", inputs / "cloud.npy", "--out", kitti, "--no-pictures")[0] == 0
    label = tmp_path / "cloud.label"
    np.zeros(2000, "<u4").tofile(label)
    (kitti / "summary.json").write_text("{not json")
    _refused(
        tmp_path,
        "evaluate",
        kitti,
        label,
        says="not a drivable summary",
        names=kitti / "summary.json",
    )


# ----------------------------------------------------------------------------- commands


def test_commands_given_the_wrong_thing(tmp_path, inputs):
    _refused(
        tmp_path,
        "calibrate",
        "fit",
        inputs / "rep.npz",
        "--out",
        tmp_path / "c.json",
        says="this is a repeatability log",
        names=inputs / "rep.npz",
    )
    d = tmp_path / "exists"
    d.mkdir()
    _refused(
        tmp_path, "calibrate", "fit", inputs / "log.npz", "--out", d, says="is a folder", names=d
    )
    dply = tmp_path / "dir.ply"
    dply.mkdir()
    _refused(
        tmp_path, "assemble", inputs / "sweep.npz", "--out", dply, says="is a folder", names=dply
    )
    dnpz = tmp_path / "dir.npz"
    dnpz.mkdir()
    _refused(
        tmp_path, "simulate", "scene", "stepfield", "--out", dnpz, says="is a folder", names=dnpz
    )
    pred = tmp_path / "pred"
    assert run_cli("classify", inputs / "sweep.npz", "--out", pred, "--no-pictures")[0] == 0
    _refused(
        tmp_path,
        "evaluate",
        pred,
        inputs / "sweep.truth.npz",
        "--json",
        d,
        says="is a folder",
        names=d,
    )
    _refused(
        tmp_path,
        "evaluate",
        pred,
        inputs / "sweep.truth.npz",
        "--json",
        tmp_path / "missing" / "x.json",
        says="does not exist",
        names="missing",
    )
    f = tmp_path / "file.txt"
    f.write_text("x")
    _refused(
        tmp_path,
        "bench",
        inputs / "cloud.npy",
        "--runs",
        "1",
        "--out",
        f,
        says="is not a folder",
        names=f,
    )
    _refused(
        tmp_path,
        "classify",
        d,
        "--out",
        tmp_path / "o",
        says="folder holds no sweep or point-cloud file",
        names=d,
    )
    code, _, _ = run_cli(
        "calibrate", "repeatability", inputs / "rep.npz", "--out", tmp_path / "new" / "r.json"
    )
    assert code == 0 and json.loads((tmp_path / "new" / "r.json").read_text())[0]["scans"] == 200


def test_constant_pwm_log(tmp_path, inputs):
    with np.load(inputs / "log.npz") as z:
        data = dict(z)
    data["pwm"] = np.full_like(data["pwm"], 4000)
    p = tmp_path / "flat.npz"
    np.savez(p, **data)
    _refused(
        tmp_path,
        "calibrate",
        "fit",
        p,
        "--out",
        tmp_path / "c.json",
        says="PWM never changes: nothing to fit",
        names=p,
    )


@pytest.mark.parametrize(
    "args,says",
    [
        (["bench", "x.npy", "--runs", "0"], "--runs"),
        (["bench", "x.npy", "--runs", "-3"], "--runs"),
        (["bench", "--scenes", "--seeds", "0"], "--seeds"),
        (["demo", "--seed", "-1"], "--seed"),
        (["simulate", "scene", "stepfield", "--seed", "-1", "--out", "s.npz"], "--seed"),
        (["simulate", "calibration", "--spoil", "2", "--out", "l.npz"], "--spoil"),
        (["simulate", "calibration", "--spoil", "-1", "--out", "l.npz"], "--spoil"),
        (["simulate", "calibration", "--spoil", "nan", "--out", "l.npz"], "--spoil"),
        (["view", ".", "--port", "99999"], "--port"),
        (["view", ".", "--port", "-1"], "--port"),
        (["map", "s.npz", "--poses", "p.txt", "--out", "m", "--resolution", "0"], "--resolution"),
        (["map", "s.npz", "--poses", "p.txt", "--out", "m", "--resolution", "-1"], "--resolution"),
        (["map", "s.npz", "--poses", "p.txt", "--out", "m", "--resolution", "nan"], "--resolution"),
        (["classify", "s.npz", "--out", "o", "--sensor-height", "nan"], "--sensor-height"),
        (["classify", "s.npz", "--out", "o", "--sensor-height", "inf"], "--sensor-height"),
        (["classify", "s.npz", "--out", "o", "--sensor-height", "-1"], "--sensor-height"),
        (["classify", "s.npz", "--out", "o", "--sensor-height", "0"], "--sensor-height"),
        (["classify", "s.npz", "--out", "o", "--sensor-height", "1000"], "--sensor-height"),
        (["classify", "s.npz", "--out", "o", "--profile", "foo"], "'foo' is not one of"),
        (["classify", "s.npz", "--out", "o", "--method", "magic"], "'magic' is not one of"),
    ],
)
def test_options_out_of_range(tmp_path, args, says):
    os.chdir(tmp_path)
    line = _refused(tmp_path, *args, says=says)
    assert "Usage" not in line


@pytest.mark.parametrize(
    "setting,says",
    [
        ("[grid]\ncell_size = 1e-9\n", "grid.cell_size"),
        ("[grid]\ncell_size = inf\n", "grid.cell_size"),
        ("[grid]\ncell_size = nan\n", "grid.cell_size"),
        ("profile = [1]\n", "unknown profile [1]"),
        ("[fused]\nfill_gap_cells = 1000000000\n", "fused.fill_gap_cells"),
        ("[fused]\nbridge_gap_cells = 1e12\n", "fused.bridge_gap_cells"),
        ("[robot]\nsensor_height = nan\n", "robot.sensor_height"),
        ("[pca]\nmax_slope_deg = 35\n", "pca.max_slope_deg is now robot.max_slope_deg"),
    ],
)
def test_config_values_out_of_range(tmp_path, inputs, setting, says):
    cfg = tmp_path / "c.toml"
    cfg.write_text(setting)
    line = _refused(
        tmp_path,
        "classify",
        inputs / "sweep.npz",
        "--out",
        tmp_path / "o",
        "--config",
        cfg,
        says=says,
        names=cfg,
    )
    assert "http" not in line


@pytest.mark.parametrize(
    "option,value,says",
    [
        ("--gravity", "0,0", "not X,Y,Z"),
        ("--gravity", "0,0,-9.8,1", "not X,Y,Z"),
        ("--gravity", "0,0,nan", "not X,Y,Z"),
        ("--gravity", "0,0,0", "zero vector"),
        ("--sensor", "1,2", "not X,Y,Z"),
        ("--sensor", "1,2,x", "not X,Y,Z"),
    ],
)
def test_vector_options_need_three_numbers(tmp_path, inputs, option, value, says):
    out = tmp_path / "o"
    line = _refused(
        tmp_path, "classify", inputs / "cloud.npy", "--out", out, option, value, says=says
    )
    assert option in line and not out.exists()


@pytest.mark.parametrize("value,says", [("x", "not a whole number"), ("0", "under 1")])
def test_a_bad_thread_count_is_one_line(tmp_path, monkeypatch, value, says):
    monkeypatch.setenv("DRIVABLE_THREADS", value)
    line = _refused(tmp_path, "demo", "--out", tmp_path / "d", says=says)
    assert "DRIVABLE_THREADS" in line
    monkeypatch.delenv("DRIVABLE_THREADS")
    _refused(tmp_path, "--threads", "0", "demo", "--out", tmp_path / "d", says="--threads")


def test_a_grid_too_large_is_refused_before_allocating(tmp_path, inputs):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[grid]\ncell_size = 0.005\nmax_range = 60\nmax_cells = 100000\n")
    _refused(
        tmp_path,
        "classify",
        inputs / "cloud.npy",
        "--out",
        tmp_path / "o",
        "--config",
        cfg,
        says="cells",
        names=inputs / "cloud.npy",
    )
    poses = tmp_path / "poses.txt"
    poses.write_text("0 0 0\n1e7 0 0\n")
    line = _refused(
        tmp_path,
        "map",
        inputs / "sweep.npz",
        inputs / "sweep.npz",
        "--poses",
        poses,
        "--out",
        tmp_path / "m",
        says="raise cell_size or crop",
        names=poses,
    )
    assert "GB" in line


# ----------------------------------------------------------------------------- the printer


def test_paths_with_brackets_are_printed_as_they_are(tmp_path):
    os.chdir(tmp_path)
    _refused(tmp_path, "classify", "a[/]b.npz", "--out", "o", says="a[/]b.npz: no such file")
    _refused(tmp_path, "classify", "scan[red].npz", "--out", "o", says="scan[red].npz")
    bad = write_sweep_arrays(tmp_path, ranges=np.ones(10, np.float32))
    _refused(tmp_path, "classify", bad, "--out", "o", says="must be 2-D [scans, beams], got")


def test_help_shows_extras_in_brackets():
    code, out, _ = run_cli("bench", "--help")
    assert code == 0 and "drivable[bench]" in out
    code, out, _ = run_cli("map", "--help")
    assert code == 0 and "fused" in out and "variance" in out


def test_zero_point_cloud_and_random_bin_name_the_file(tmp_path):
    p = tmp_path / "empty.npy"
    np.save(p, np.zeros((0, 3)))
    _refused(tmp_path, "classify", p, "--out", tmp_path / "o", says="no valid readings", names=p)
    b = tmp_path / "rnd.bin"
    b.write_bytes(np.random.default_rng(2).bytes(16 * 1000))
    _refused(tmp_path, "classify", b, "--out", tmp_path / "o", says="NaN or infinite", names=b)


# ----------------------------------------------------------------------------- silently wrong


def test_outputs_are_strict_json(tmp_path, inputs):
    out = tmp_path / "out"
    assert run_cli("classify", inputs / "sweep.npz", "--out", out, "--no-pictures")[0] == 0

    def no_constants(name):
        raise AssertionError(f"non-JSON constant {name}")

    for name in ("summary.json", "config.json"):
        json.loads((out / name).read_text(), parse_constant=no_constants)
    ev = tmp_path / "ev.json"
    assert run_cli("evaluate", out, inputs / "sweep.truth.npz", "--json", ev)[0] == 0
    # the floor scene has no cliff: its cliff-edge recall is null, not NaN
    scores = json.loads(ev.read_text(), parse_constant=no_constants)
    assert scores["cliff_edge_pieces"] == 0 and scores["cliff_edge_recall"] is None


@pytest.mark.parametrize("value", [200, -5])
def test_evaluate_refuses_labels_that_are_not_labels(tmp_path, inputs, value):
    out = tmp_path / "pred"
    assert run_cli("classify", inputs / "sweep.npz", "--out", out, "--no-pictures")[0] == 0
    labels = np.load(out / "point_labels.npy").astype(np.int16)
    labels[3] = value
    p = tmp_path / "labels.npy"
    np.save(p, labels)
    _refused(tmp_path, "evaluate", p, inputs / "sweep.truth.npz", says="are not 0-3", names=p)


# ----------------------------------------------------------------------------- help, outputs


def test_map_help_example_works_with_truth_files_in_the_glob(tmp_path):
    drive = tmp_path / "drive"
    assert run_cli("simulate", "drive", "--out", drive)[0] == 0
    files = sorted(drive.glob("sweep_*.npz"))  # what the shell makes of drive/sweep_*.npz
    assert any(f.name.endswith(".truth.npz") for f in files)
    code, out, err = run_cli("map", *files, "--poses", drive / "poses.txt", "--out", tmp_path / "m")
    assert code == 0, err
    assert "6 sweeps fused" in out


def test_outputs_line_lists_what_was_written(tmp_path, inputs):
    code, out, _ = run_cli(
        "classify", inputs / "sweep.npz", "--out", tmp_path / "o", "--no-pictures"
    )
    assert code == 0
    line = " ".join(out.split()[-8:])
    assert line.endswith("config.json, summary.json"), line
    for name in ("points.ply", "config.json", "point_labels.npy"):
        assert name in out


def test_an_existing_file_with_a_pattern_in_its_name_is_itself(tmp_path):
    """#48 §9: a single existing file named "[glob].npy" or "x*.npy" was run as a batch (into
    OUT/[glob]/). An existing path is itself: classified as one input into --out."""
    from helpers import run_cli

    from drivable.inputs import is_batch

    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(-5, 5, (2000, 2)), np.zeros(2000)].astype(np.float32)
    for name in ("[glob].npy", "x*.npy"):
        path = tmp_path / name
        np.save(path, pts)
        assert not is_batch([path])
        out = tmp_path / f"out-{name[0]}"
        code, _, err = run_cli("classify", path, "--out", out, "--pictures", "none")
        assert code == 0, err
        assert (out / "point_labels.npy").is_file()  # the single-input layout, no subfolder
    assert is_batch([tmp_path / "*.npy"])  # a pattern that names no file is still one


def test_a_label_file_renamed_bin_is_one_line(tmp_path):
    """#48 §10: a SemanticKITTI .label renamed .bin (its size divides by 16) was classified,
    every reading unknown, exit 0. Its uint32 labels read as floats are subnormal numbers."""
    from helpers import one_error_line, run_cli

    rng = np.random.default_rng(0)
    classes = rng.choice([40, 44, 48, 50, 70, 72], 4000).astype(np.uint32)
    instances = (rng.integers(0, 3, 4000).astype(np.uint32)) << 16
    fake = tmp_path / "000000.bin"
    (classes | instances).astype("<u4").tofile(fake)
    code, _, err = run_cli("classify", fake, "--out", tmp_path / "o", "--pictures", "none")
    assert code == 2 and "a SemanticKITTI .label" in one_error_line(err)
    assert not (tmp_path / "o").exists()
    real = tmp_path / "cloud.bin"  # a real scan's floats are not
    pts = np.c_[rng.uniform(-20, 20, (4000, 2)), rng.uniform(-2, 0, 4000), rng.random(4000)]
    pts.astype("<f4").tofile(real)
    code, _, err = run_cli("classify", real, "--out", tmp_path / "r", "--pictures", "none")
    assert code == 0, err


def test_a_long_out_name_a_bom_and_a_device_link(tmp_path):
    """#48 §10: a legal 255-character --out name was refused (the temporary name beside it
    was longer); a config with a UTF-8 byte-order mark gave "Invalid statement"; a link to
    /dev/zero was reported as "no such file"."""
    from helpers import one_error_line, run_cli

    rng = np.random.default_rng(1)
    cloud = tmp_path / "c.npy"
    np.save(cloud, np.c_[rng.uniform(-5, 5, (3000, 2)), np.zeros(3000)].astype(np.float32))
    out = tmp_path / ("a" * 255)
    code, _, err = run_cli("classify", cloud, "--out", out, "--pictures", "none")
    assert code == 0, err
    assert (out / "point_labels.npy").is_file()
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf[grid]\ncell_size = 0.2\n")
    code, _, err = run_cli("classify", cloud, "--config", bom, "--out", tmp_path / "b",
                           "--pictures", "none")  # fmt: skip
    assert code == 0, err
    assert json.loads((tmp_path / "b" / "config.json").read_text())["grid"]["cell_size"] == 0.2
    link = tmp_path / "zero.bin"
    link.symlink_to("/dev/zero")
    code, _, err = run_cli("classify", link, "--out", tmp_path / "z")
    assert code == 2 and "not a regular file" in one_error_line(err)

"""CONTRIBUTING's recipes followed as written, in a temporary module (issue #47, 4): a new
input format is read, classified and written through the command line."""

from __future__ import annotations

import numpy as np
from helpers import one_error_line, run_cli

from drivable import io
from drivable.errors import InputError


def _xyz_read(path):
    """The recipe's reader: a text file of 'x y z' lines -> {'points': [N, 3]}."""
    try:
        points = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise InputError(path, f"not an x y z text file ({exc})") from None
    if points.shape[1] != 3:
        raise InputError(path, f"want 3 numbers a line, got {points.shape[1]}")
    return {"points": points}


def _xyz_write(path, points, *, labels=None, intensity=None):
    np.savetxt(path, np.asarray(points, np.float64), fmt="%.6f")


def test_a_new_input_format_as_the_recipe_says(tmp_path, monkeypatch):
    """Steps 1 and 2 of 'A new input format': a reader and a writer, the extension in READERS
    and WRITERS; classify, a folder's expansion and write_cloud then take it, and its
    reader's InputError is the command's one line."""
    monkeypatch.setitem(io.READERS, ".xyz", _xyz_read)
    monkeypatch.setitem(io.WRITERS, ".xyz", _xyz_write)
    monkeypatch.setattr(io, "CLOUD_SUFFIXES", tuple(io.READERS))  # as io/__init__ makes it
    rng = np.random.default_rng(3)
    floor = np.column_stack([rng.uniform(-6, 6, (4000, 2)), rng.normal(-1.7, 0.01, 4000)])
    wall = np.column_stack(
        [np.full(600, 4.0), rng.uniform(-1, 1, 600), rng.uniform(-1.7, 0.3, 600)]
    )
    cloud = tmp_path / "scan.xyz"
    io.write_cloud(cloud, np.vstack([floor, wall]))
    assert io.read_cloud(cloud).points.shape == (4600, 3)
    out = tmp_path / "o"
    code, _, err = run_cli("classify", cloud, "--out", out, "--pictures", "none")
    assert code == 0, err
    labels = np.load(out / "point_labels.npy")
    assert labels.size == 4600
    assert np.mean(labels[:4000] == 1) > 0.9 and np.mean(labels[4000:] == 2) > 0.9
    # a folder of them is a batch's inputs, as any cloud's (the workers, other processes,
    # would have the format from its module; here the folder's expansion is checked)
    from drivable.inputs import expand_inputs

    (tmp_path / "many").mkdir()
    for k in range(2):
        io.write_cloud(tmp_path / "many" / f"s{k}.xyz", floor)
    assert [p.name for p in expand_inputs([tmp_path / "many"])] == ["s0.xyz", "s1.xyz"]
    (tmp_path / "bad.xyz").write_text("1 2\n3 4\n")
    code, _, err = run_cli("classify", tmp_path / "bad.xyz", "--out", tmp_path / "x")
    assert code == 2 and "want 3 numbers a line" in one_error_line(err)

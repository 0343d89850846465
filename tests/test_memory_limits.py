"""Memory a command may take where the machine's free memory is not the limit (issue #48, 2),
the depth picture of a very wide sweep, and the interrupts a compiled kernel's loading
swallows or wraps (issue #48, 6)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import one_error_line, run_cli, write_good_inputs
from PIL import Image

from drivable import _memory, jobs, viz


@pytest.fixture
def good(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    return {"sweep": write_good_inputs(folder) / "sweep.npz"}


def test_the_budget_is_what_ulimit_v_leaves():
    """Under RLIMIT_AS the budget is the address space left less a tenth, not the machine's
    free memory: a grid it accepted ended in a MemoryError traceback."""
    script = (
        "import resource\n"
        "from drivable import _memory\n"
        "free = _memory.budget()\n"
        "used = _memory._address_space_left()\n"
        "assert used is None, used\n"
        "with open('/proc/self/status') as fh:\n"
        "    vm = next(int(x.split()[1]) * 1024 for x in fh if x.startswith('VmSize:'))\n"
        "cap = vm + 300 * 2**20\n"
        "resource.setrlimit(resource.RLIMIT_AS, (cap, resource.RLIM_INFINITY))\n"
        "left = _memory._address_space_left()\n"
        "print(free, left, _memory.budget())\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    free, left, budget = map(int, done.stdout.split())
    assert 250 * 2**20 < left <= 300 * 2**20  # the cap less what the process already maps
    assert budget == max(left - left // 10, _memory.MIN_BUDGET) < free


@pytest.mark.parametrize("version", ["v2", "v1"])
def test_the_budget_is_what_the_cgroup_leaves(tmp_path, monkeypatch, version):
    """A cgroup's limit (memory.max; v1's memory.limit_in_bytes) less its usage, less a
    tenth: 2 GiB limit, 0.5 GiB used -> 1.35 GiB."""
    if version == "v2":
        (tmp_path / "proc").write_text("0::/robot.slice/drivable\n")
        folder = tmp_path / "cg" / "robot.slice" / "drivable"
        folder.mkdir(parents=True)
        (folder / "memory.max").write_text(f"{2 * 2**30}\n")
        (folder / "memory.current").write_text(f"{2**29}\n")
    else:
        (tmp_path / "proc").write_text("5:cpu:/\n4:memory:/job/7\n0::/\n")
        folder = tmp_path / "cg" / "memory" / "job" / "7"
        folder.mkdir(parents=True)
        (folder / "memory.limit_in_bytes").write_text(f"{2 * 2**30}\n")
        (folder / "memory.usage_in_bytes").write_text(f"{2**29}\n")
    monkeypatch.setattr(_memory, "PROC_CGROUP", str(tmp_path / "proc"))
    monkeypatch.setattr(_memory, "CGROUP_ROOT", str(tmp_path / "cg"))
    monkeypatch.setattr(
        _memory, "_meminfo", lambda: {"MemTotal": 64 * 2**30, "MemAvailable": 60 * 2**30}
    )
    left = 2 * 2**30 - 2**29
    assert _memory._cgroup_left() == left
    assert _memory.budget() == left - left // 10
    # 'max' is no limit: the machine's free memory less its margin again
    (folder / ("memory.max" if version == "v2" else "memory.limit_in_bytes")).write_text(
        "max\n" if version == "v2" else f"{2**63 - 4096}\n"
    )
    assert _memory._cgroup_left() is None
    assert _memory.budget() == 60 * 2**30 - 64 * 2**30 // 10


def test_a_memory_error_past_the_estimate_is_one_line_and_writes_nothing(
    good, tmp_path, monkeypatch
):
    """An allocation that fails where the estimate could not see the limit (a MemoryError
    from numpy or a compiled kernel) is one line and exit 2, and the output is not made."""

    def exhausted(*args, **kwargs):
        raise MemoryError("Allocation failed (probably too large).")

    monkeypatch.setattr(jobs, "classify_input", exhausted)
    out = tmp_path / "o"
    code, _, err = run_cli("classify", good["sweep"], "--out", out)
    assert code == 2
    assert "out of memory" in one_error_line(err)
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".o.")]


def test_an_interrupt_wrapped_by_a_compiled_kernel_is_the_interrupt(good, tmp_path, monkeypatch):
    """Ctrl-C while numba loads a kernel surfaced as 'SystemError: CPUDispatcher(...)
    returned a result with an exception set', exit 1; it is the interrupt: 130 (143 for
    SIGTERM), no traceback, nothing written."""

    def wrapped(signum):
        def loading(*args, **kwargs):
            try:
                if signum == signal.SIGINT:
                    raise KeyboardInterrupt
                raise SystemExit(128 + signum)
            except BaseException as exc:
                raise SystemError("CPUDispatcher(<function k>) returned a result") from exc

        return loading

    for signum, expected in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        monkeypatch.setattr(jobs, "classify_input", wrapped(signum))
        out = tmp_path / f"o{signum}"
        code, _, err = run_cli("classify", good["sweep"], "--out", out)
        assert code == expected
        assert "Traceback" not in err and "SystemError" not in err
        assert not out.exists()
    # a SystemError of another cause is still a bug, shown as one
    monkeypatch.setattr(
        jobs, "classify_input", lambda *a, **k: (_ for _ in ()).throw(SystemError("x"))
    )
    with pytest.raises(SystemError):
        run_cli("classify", good["sweep"], "--out", tmp_path / "o3")


def test_an_interrupt_swallowed_on_its_way_still_ends_the_run_as_interrupted(
    good, tmp_path, monkeypatch
):
    """Ctrl-C that a kernel's loading swallowed let the run go on and end with exit 0; the
    run still ends (its outputs whole) but says it was interrupted: 130."""
    real = jobs.classify_input

    def swallowing(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # the handler runs between bytecodes
                pass
        except KeyboardInterrupt:
            pass  # what numba's loader did
        return real(*args, **kwargs)

    monkeypatch.setattr(jobs, "classify_input", swallowing)
    out = tmp_path / "o"
    code, _, err = run_cli("classify", good["sweep"], "--out", out)
    assert code == 130
    assert err.strip().splitlines()[-1] == "interrupted"
    assert (out / "grid.npz").is_file()  # the run itself finished
    # the next command in the same process starts with no stop pending
    monkeypatch.setattr(jobs, "classify_input", real)
    code, _, err = run_cli("classify", good["sweep"], "--out", tmp_path / "o2")
    assert code == 0, err


class _Chain(SimpleNamespace):
    pass


def test_the_depth_picture_of_a_very_wide_sweep_is_drawn_in_blocks(tmp_path):
    """1 scan x 5,000,000 beams drew a 5,000,020 x 736 picture (24 GB at its peak); an
    image wider or taller than DEPTH_PNG_MAX_SIDE is drawn in blocks, the marks kept (a block
    marked where any reading is) and the edges by their largest value."""
    beams = 100_000
    depth = np.full((2, beams), 3.0, np.float32)
    sobel = np.zeros((2, beams), np.float32)
    sobel[1, 61_234] = 5.0  # one edge reading
    marks = np.zeros((2, beams), bool)
    marks[0, 77_777] = True  # one marked reading
    chain = _Chain(filtered=depth, sobel=sobel, second=sobel.copy())
    path = viz.write_depth_png(tmp_path / "depth.png", chain, marks)
    img = np.asarray(Image.open(path).convert("RGB"))
    k = -(-beams // viz.DEPTH_PNG_MAX_SIDE)  # 25 readings a block
    assert img.shape[1] == beams // k + 20
    red = np.argwhere((img[..., 0] == 220) & (img[..., 1] == 30) & (img[..., 2] == 30))
    assert red.size and set(red[:, 1] - 10) <= {77_777 // k, 77_777 // k + 1}
    # the edge's block is the brightest column of the Sobel panel
    panel_top = 24 + (img.shape[0] - 24) // 4 + 18 - 4  # the second panel, 2 x 80 rows
    sobel_row = img[panel_top + 120, 10:-10, 0]  # scan 1's rows
    assert int(np.argmax(sobel_row)) == 61_234 // k
    assert sobel_row.max() > 200 and np.sort(sobel_row)[-2] < 50

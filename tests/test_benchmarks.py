"""The speed benchmark runs as a user runs it (no data: the simulated 32-beam scan alone),
and prints its table; no time is asserted (speed belongs to benchmarks/, not to tests)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_speed_benchmark_prints_its_table(tmp_path):
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "speed.py"), "--runs", "1", "--rounds", "1",
         "--json", str(tmp_path / "speed.json")],
        capture_output=True, text=True, check=True, timeout=600,
    ).stdout  # fmt: skip
    assert "| simulated 32-beam (nuScenes-like) | 32,772 |" in out
    assert "default / told" in out and "| told | " in out
    import json

    scan = json.loads((tmp_path / "speed.json").read_text())["scans"]
    row = scan["simulated 32-beam (nuScenes-like)"]
    assert row["points"] == 32772 and set(row["stages_ms"]) == {"default", "told"}
    # the height found from the simulated street: the simulator's 1.84 m within 5 cm
    assert abs(row["estimated_height"] - 1.84) < 0.05

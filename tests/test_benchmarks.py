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


def test_cost_benchmark_grades_a_gentle_ramp_and_blocks_a_steep_one(tmp_path):
    """benchmarks/cost.py as a user runs it, on two ramps of seed 0: the 15 deg one (under
    the thesis robot's 20) is graded, most of it between free and lethal; the 30 deg one is
    mostly lethal; the flat floor before both costs 0."""
    import json

    subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "cost.py"), "--seeds", "0", "--slopes",
         "15,30", "--json", str(tmp_path / "cost.json")],
        capture_output=True, text=True, check=True, timeout=600,
    )  # fmt: skip
    rows = {r["slope_deg"]: r for r in json.loads((tmp_path / "cost.json").read_text())["ramps"]}
    gentle, steep = rows[15.0], rows[30.0]
    assert 30 <= gentle["median"] <= 99 and gentle["lethal_share"] < 0.5
    assert steep["lethal_share"] > 0.5
    assert gentle["floor_median"] == 0 and steep["floor_median"] == 0


def test_a_planner_on_the_graded_cost_takes_the_gentle_ramp(tmp_path):
    """benchmarks/planner.py as a user runs it, seed 5: A* on the graded cost climbs the 6
    deg ramp to the platform; on the trinary map, blind to the grades, it takes the 18 deg
    one, a shorter way by a few centimetres; to a goal behind the table it drives under it
    (robot.height 0.5 m), around it where every reading counts. A hand-built grid checks the
    A* itself: a wall with one gap is gone round through the gap, a cell of cost 100 is never
    entered."""
    import json

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import numpy as np
    from planner import astar

    subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "planner.py"), "--seeds", "5", "--json",
         str(tmp_path / "planner.json")],
        capture_output=True, text=True, check=True, timeout=600,
    )  # fmt: skip
    got = json.loads((tmp_path / "planner.json").read_text())
    (row,), (table,) = got["ramps"], got["table"]
    # the table 0.72 m up: a robot of 0.5 m goes under it, one that counts every reading round
    assert table["robot 0.5 m"]["under"] is True and table["every reading"]["under"] is False
    assert row["graded"]["ramp"] == "gentle" and row["graded"]["max_cost"] < 50
    assert row["trinary"]["ramp"] == "steep"
    assert row["trinary"]["length_m"] < row["graded"]["length_m"]
    cost = np.zeros((5, 7))
    cost[:, 3] = 100
    cost[4, 3] = 0  # the one gap, at the bottom row
    path = astar(cost, (0, 0), (0, 6), 3.0)
    assert (4, 3) in path and all(cost[r, c] < 100 for r, c in path)
    cost[4, 3] = 100  # the gap closed: no way
    assert astar(cost, (0, 0), (0, 6), 3.0) is None

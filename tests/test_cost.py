"""Graded costs (issue #45, item 1): the step and cost layers, by hand and on simulated
scenes whose truth is known; the labels are the cost's thresholds and do not move."""

from __future__ import annotations

import numpy as np
import pytest

from drivable import classify
from drivable.config import Config, CostConfig, RobotConfig
from drivable.cost import cost_layer, step_layer
from drivable.labels import Label
from drivable.sim import build_scene, simulate_sweep


def test_step_by_hand():
    """The largest jump to a drivable neighbour; an obstacle neighbour's ground is no step
    the robot takes; a cell without ground has none."""
    g = np.array([[0.00, 0.00, 0.00], [0.00, 0.04, 0.30], [np.nan, 0.00, 0.00]])
    drivable = np.isfinite(g)
    drivable[1, 2] = False  # a box top: an obstacle
    step = step_layer(g, drivable)
    assert step[1, 1] == pytest.approx(0.04)  # to the floor around, not to the box top
    assert step[0, 0] == pytest.approx(0.04) and step[2, 2] == pytest.approx(0.04)
    assert step[1, 2] == pytest.approx(0.30)  # the box top against the floor beside it
    assert np.isnan(step[2, 0])


def test_cost_by_hand():
    """0 free under a tenth of the limits, graded linearly to 99, 100 lethal, -1 unknown."""
    robot = RobotConfig(max_step=0.06, max_slope_deg=20.0)
    labels = np.array([[1, 1, 1, 1, 2, 0, 3]], np.uint8)
    slope = np.array([[1.0, 11.0, 20.0, 0.0, 5.0, np.nan, 0.0]])
    step = np.array([[0.0, 0.0, 0.0, 0.033, 0.0, np.nan, 0.0]])
    cost = cost_layer(labels, slope, step, robot, CostConfig())
    # 11 deg: share 0.55, (0.55 - 0.1) / 0.9 = 0.5 -> 1 + 49; 0.033 m: share 0.55 too
    assert cost.tolist() == [[0.0, 50.0, 99.0, 50.0, 100.0, -1.0, -1.0]]
    # 14.5 deg: share 0.725, (0.725 - 0.1) / 0.9 = 0.694; squared 0.482 -> 1 + 47
    convex = cost_layer(labels[:, :1], np.array([[14.5]]), np.zeros((1, 1)), robot,
                        CostConfig(exponent=2.0))  # fmt: skip
    assert convex[0, 0] == 48  # gentle slopes cheaper on a convex curve (linear: 1 + 68)


@pytest.mark.parametrize("scene", ["ramp15", "stepfield", "arena"])
def test_the_labels_are_the_costs_thresholds(scene):
    """Cost 100 exactly where the label is obstacle, 0-99 where drivable, -1 elsewhere."""
    sweep, _ = simulate_sweep(build_scene(scene, 1), seed=1)
    grid = classify(sweep).grid
    cost, labels = grid.layers["cost"], grid.labels
    assert np.array_equal(cost == 100, labels == Label.OBSTACLE)
    assert np.all((cost[labels == Label.DRIVABLE] >= 0) & (cost[labels == Label.DRIVABLE] < 100))
    assert np.all(cost[(labels == Label.UNKNOWN) | (labels == Label.OUT_OF_RANGE)] == -1)
    assert np.array_equal(cost, np.rint(cost))


def test_a_ramp_costs_more_than_the_floor_before_it():
    """The 15 deg ramp (the robot's limit 20 deg: share 0.75) costs about 1 + 98 x 0.72 = 72
    on its drivable cells; the flat floor before it costs (nearly) nothing."""
    sweep, truth = simulate_sweep(build_scene("ramp15", 1), seed=1)
    grid = classify(sweep).grid
    slope, cost = grid.layers["slope_deg"], grid.layers["cost"]
    drivable = grid.labels == Label.DRIVABLE
    on_ramp = drivable & (np.abs(slope - 15.0) < 2.0)
    flat = drivable & (slope < 1.0)
    assert on_ramp.sum() > 20 and flat.sum() > 100
    assert 55 <= np.median(cost[on_ramp]) <= 85
    assert np.median(cost[flat]) == 0


def test_the_cost_settings_change_no_label():
    sweep, _ = simulate_sweep(build_scene("stepfield", 2), seed=2)
    plain = classify(sweep)
    other = classify(sweep, config=Config.model_validate({"cost": {"free_share": 0.5,
                                                                    "exponent": 3.0}}))  # fmt: skip
    assert np.array_equal(plain.point_labels, other.point_labels)
    assert np.array_equal(plain.grid.labels, other.grid.labels)
    assert not np.array_equal(plain.grid.layers["cost"], other.grid.layers["cost"])


def test_the_compiled_pass_is_the_numpy_definition():
    """cost_layers' kernel against step_layer and cost_layer, on a scene's grid."""
    from drivable.cost import cost_layers

    sweep, _ = simulate_sweep(build_scene("arena", 3), seed=3)
    result = classify(sweep)
    grid, config = result.grid, result.config
    got = cost_layers(grid.labels, grid.layers, config)
    step = step_layer(grid.layers["ground_height"], grid.labels == Label.DRIVABLE)
    np.testing.assert_allclose(got["step"], step, rtol=1e-6, atol=1e-7)
    want = cost_layer(grid.labels, grid.layers["slope_deg"], step, config.robot, config.cost)
    assert np.mean(got["cost"] == want) > 0.999  # float32 steps may round one cell apart
    assert np.array_equal(got["cost"] == 100, want == 100)


def _nav2_raw_load(yaml_path):
    """nav2_map_server's loadMapFromFile in raw mode, written from map_io.cpp: each pixel's
    lightness (0-1) to ``occ_percent = round(shade * 255)``, kept where 0-100, else -1 (the
    image's top row the map's last); negate has no part in raw mode."""
    import yaml
    from PIL import Image

    meta = yaml.safe_load(yaml_path.read_text())
    assert meta["mode"] == "raw"
    shade = np.asarray(Image.open(yaml_path.parent / meta["image"]).convert("L")) / 255.0
    percent = np.round(shade * 255)
    cells = np.where((percent >= 0) & (percent <= 100), percent, -1).astype(np.int8)
    return cells[::-1], meta


def test_the_cost_map_loads_in_nav2s_raw_mode_cell_for_cell(tmp_path):
    """cost.yaml + cost.pgm beside map.yaml: what nav2's map_server makes of them in raw mode
    is grid.npz's cost, graded values and unknown included (issue #45, item 4)."""
    from helpers import run_cli

    sweep = tmp_path / "ramp.npz"
    assert run_cli("simulate", "scene", "ramp15", "--seed", 1, "--out", sweep)[0] == 0
    out = tmp_path / "o"
    code, stdout, err = run_cli("classify", sweep, "--out", out, "--pictures", "none")
    assert code == 0, err
    assert "cost.yaml + cost.pgm" in " ".join(stdout.split())
    loaded, meta = _nav2_raw_load(out / "cost.yaml")
    grid = np.load(out / "grid.npz")
    cost = grid["cost"]
    assert loaded.shape == cost.shape
    assert np.array_equal(loaded, cost.astype(np.int8))
    assert meta["origin"] == pytest.approx([*grid["origin"], 0.0])
    assert meta["resolution"] == pytest.approx(float(grid["resolution"]))
    graded = (loaded > 0) & (loaded < 100)
    assert graded.sum() > 20 and (loaded == -1).any() and (loaded == 100).any()
    assert np.array_equal(loaded == 100, grid["labels"] == Label.OBSTACLE)
    # the trinary map beside it is unchanged: free where the cost is under 100 on ground
    from drivable.maps import read_nav2_map

    trinary, _ = read_nav2_map(out / "map.yaml")
    assert np.array_equal(trinary == 0, grid["labels"] == Label.DRIVABLE)


def test_the_fused_map_keeps_the_newest_graded_cost_of_each_drivable_cell():
    """A hand-built 3 x 3 grid fused at the origin: a cell seen drivable at cost 42 keeps 42,
    then the 10 a later sweep saw; one seen obstacle is 100 whatever its cost said; one never
    seen is -1; a method that grades nothing leaves 0 (issue #45: /map carries the cost)."""
    from drivable.grid import GridSpec
    from drivable.maps import LogOddsMap
    from drivable.wire import occupancy_values

    spec = GridSpec((-0.15, -0.15), 0.1, (3, 3))
    world = LogOddsMap(GridSpec((-0.15, -0.15), 0.1, (3, 4)))
    labels = np.full((3, 3), Label.DRIVABLE, np.uint8)
    labels[0, 0] = Label.OBSTACLE
    cost = np.zeros((3, 3), np.float32)
    cost[1, 1], cost[0, 0] = 42.0, 100.0
    for _ in range(2):  # two sweeps: the log-odds past the thresholds
        world.update(labels, spec, (0.0, 0.0, 0.0), cost)
    got = world.cost()
    assert got[1, 1] == 42.0 and got[0, 0] == 100.0 and got[2, 2] == 0.0
    assert (got[:, 3] == -1).all()  # the column no sweep saw
    cost[1, 1] = 10.0
    world.update(labels, spec, (0.0, 0.0, 0.0), cost)
    assert world.cost()[1, 1] == 10.0
    world.update(labels, spec, (0.0, 0.0, 0.0))  # no graded cost: the last one stays
    assert world.cost()[1, 1] == 10.0
    values = occupancy_values(world.labels(), world.cost())
    assert values[1, 1] == 10 and values[0, 0] == 100 and values[0, 3] == -1
    assert values.dtype == np.int8

"""Random arenas (``drivable simulate random``): the grammar draws what it says it draws,
the same seed gives the same arena, and the fused method's reach crosses the robot's own
blind near field (a region cut off from the rest by an inner wall stays drivable)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from helpers import run_cli

from drivable.sim.random_arena import FLOORS, THINGS, random_arena, simulate_random

THING = re.compile(rf"^({'|'.join(THINGS)})_\d")  # a thing's boxes: kind_k...


def test_the_same_seed_gives_the_same_arena_and_the_grammar_draws_every_kind():
    a, b = random_arena(5), random_arena(5)
    assert a.describe() == b.describe()
    assert all(np.array_equal(x.center, y.center) for x, y in zip(a.scene.boxes, b.scene.boxes))
    arenas = [random_arena(s) for s in range(60)]
    assert {x.floor for x in arenas} == set(FLOORS)
    assert {t for x in arenas for t in x.things} == set(THINGS)
    heights = [x.sensor_height for x in arenas]
    assert min(heights) >= 0.3 and max(heights) <= 0.8
    bands = [x.servos[1].deadband_ticks for x in arenas]
    assert min(bands) >= 5.0 and max(bands) <= 10.0


def test_things_keep_clear_of_the_robot_and_of_a_drop():
    for seed in range(80):
        arena = random_arena(seed)
        for box in arena.scene.boxes:
            if not THING.match(box.name):
                continue
            # nothing on the robot: its footprint at least 0.9 m from the origin, less its size
            assert np.hypot(*box.center[:2]) > 0.4, (seed, box.name)
        if arena.floor == "drop" and len(arena.scene.cliff_edges):
            a, n = arena.scene.cliff_edges[0][0], -arena.scene.cliff_normals[0]
            d = float(np.dot(a, n))
            for box in arena.scene.boxes:
                if THING.match(box.name):
                    assert float(np.dot(box.center[:2], n)) < d, (seed, box.name)


def test_simulate_random_writes_the_sweep_and_its_truth(tmp_path):
    code, out, err = run_cli(
        "simulate", "random", "--seed", "1001", "--out", str(tmp_path / "a.npz")
    )
    assert code == 0, err
    assert (tmp_path / "a.npz").exists() and (tmp_path / "a.truth.npz").exists()
    sweep, truth, arena = simulate_random(1001)
    assert sweep.mount.sensor_height == pytest.approx(arena.sensor_height)
    assert (truth.labels == 1).sum() > 1000  # floor, labelled drivable


def test_the_reach_crosses_the_robots_blind_near_field():
    """Random arena 22 (a tuning seed, where this was found): a drop 1.4-2.8 m ahead and an
    inner wall 1.1 m ahead cut the floor in view in two, the parts joined only through the
    near field that the nod never sees. The robot stands there, so both parts are
    reachable: drivable, not an unreachable obstacle (12.8 % of the floor was, before). Since
    issue #43 the cut-off part is drivable either way (flat ground at the robot's level),
    and the blind zone shows in ``reached``: without it the far part is not reached."""
    from drivable.config import make_config
    from drivable.evaluate import reading_scores
    from drivable.pipeline import classify

    sweep, truth, arena = simulate_random(22)
    assert arena.floor == "drop" and arena.things == ("wall",)
    near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= 3.5
    rates, reached = {}, {}
    for blind in (True, False):
        config = make_config("tilting-laser")
        config = config.model_copy(
            update={"fused": config.fused.model_copy(update={"blind_zone": blind})}
        )
        r = classify(sweep, config=config)
        rates[blind] = reading_scores(r.point_labels, truth.labels, near)["false_obstacle_rate"]
        drivable = r.grid.labels == 1
        reached[blind] = float(r.grid.layers["reached"][drivable].mean())
    assert rates[True] < 0.02 and rates[False] < 0.02, rates
    # the floor the robot reaches: nearly all with the blind zone, a part less without it
    assert reached[True] > 0.95 and reached[False] < reached[True] - 0.05, reached

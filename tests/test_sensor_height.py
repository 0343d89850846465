"""The sensor's height found from the data: a simulated spinning LiDAR over a street at
known heights from a small robot's to a truck's, a car roof and a bench beside it; a sensor
that sees only a wall."""

import json

import numpy as np
import pytest
from helpers import run_cli

from drivable.config import make_config
from drivable.evaluate import binary_scores
from drivable.pipeline import classify
from drivable.sim.lidar import simulate_lidar, street
from drivable.types import Cloud


def _scan(height, seed=1):
    pts, ring, truth = simulate_lidar(
        street(np.random.default_rng(seed), height), height, seed=seed
    )
    return Cloud(pts, np.arange(len(pts)), len(pts), ring=ring), truth


@pytest.mark.parametrize("height", [0.3, 1.0, 1.73, 2.5])
def test_height_found_and_ground_f1_as_if_given(height):
    cloud, truth = _scan(height)
    found = classify(cloud)
    assert found.sensor_height.source == "estimated"
    assert found.sensor_height.height == pytest.approx(height, abs=0.05)
    # the car's roof (1.5 m) and the bench (0.75 m) beside the sensor do not win
    given = classify(cloud, config=make_config("lidar", {"robot": {"sensor_height": height}}))
    assert given.sensor_height.source == "given"
    f1 = [100 * binary_scores(r.point_labels == 1, truth == 1)["f1"] for r in (found, given)]
    assert abs(f1[0] - f1[1]) <= 0.2


def test_a_wall_gives_no_confident_height(tmp_path):
    y, z = np.meshgrid(np.linspace(-5, 5, 200), np.linspace(-1, 3, 100))
    wall = np.column_stack([np.full(y.size, 4.0), y.ravel(), z.ravel()])
    res = classify(wall)
    assert res.sensor_height.height is None and res.sensor_height.source == "none"
    p = tmp_path / "wall.npy"
    np.save(p, wall)
    code, _, err = run_cli("classify", p, "--out", tmp_path / "o", "--no-pictures")
    assert code == 0 and "no confident sensor height" in err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["sensor_height"]["value"] is None


def test_summary_says_where_the_height_came_from(tmp_path):
    cloud, _ = _scan(1.73)
    p = tmp_path / "scan.npy"
    np.save(p, cloud.points)
    code, out, err = run_cli("classify", p, "--out", tmp_path / "a", "--no-pictures")
    assert code == 0, err
    est = json.loads((tmp_path / "a" / "summary.json").read_text())["sensor_height"]
    assert est["source"] == "estimated" and est["value"] == pytest.approx(1.73, abs=0.05)
    assert "estimated from the data" in out
    code, _, err = run_cli(
        "classify", p, "--out", tmp_path / "b", "--no-pictures", "--sensor-height", "1.73"
    )
    given = json.loads((tmp_path / "b" / "summary.json").read_text())["sensor_height"]
    assert given == {"value": 1.73, "confidence": 1.0, "cells": 0, "source": "given"}

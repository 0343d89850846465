"""Configuration: profiles, files in TOML, YAML and JSON, and one home for the robot's limits."""

import numpy as np
import pytest

from drivable.config import PROFILES, load_config, make_config
from drivable.errors import InputError
from drivable.labels import Label
from drivable.pipeline import classify
from drivable.sim import build_scene, simulate_sweep


@pytest.mark.parametrize(
    "name,text",
    [
        ("c.toml", "profile = 'lidar'\n[robot]\nmax_step = 0.2\n[grid]\ncell_size = 0.25\n"),
        ("c.yaml", "profile: lidar\nrobot:\n  max_step: 0.2  # m\ngrid: {cell_size: 0.25}\n"),
        ("c.json", '{"profile": "lidar", "robot": {"max_step": 0.2}, "grid": {"cell_size": 0.25}}'),
    ],
)
def test_config_files_in_three_formats(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    cfg = load_config(p)
    assert cfg.profile == "lidar" and cfg.robot.max_step == 0.2 and cfg.grid.cell_size == 0.25
    # the rest comes from the lidar profile, not from the defaults
    assert cfg.grid.max_range == PROFILES["lidar"]["grid"]["max_range"]
    # --profile wins over the file's profile key
    assert load_config(p, "tilting-laser").grid.max_range == 3.5


def test_unknown_keys_and_profiles_are_refused(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[robot]\nmax_stepp = 0.2\n")
    with pytest.raises(InputError, match="robot.max_stepp"):
        load_config(p)
    with pytest.raises(InputError, match="unknown profile 'indoor'"):
        make_config("indoor")


def test_pca_limits_follow_the_robot():
    """Raising the robot's slope limit to 35 deg opens a 30 deg ramp to both the PCA and the
    fused method: there is one slope setting, not two."""
    sweep, truth = simulate_sweep(build_scene("ramp30", 1), seed=1)
    top = truth.surface == truth.surface_names.index("ramp")
    steep_ok = make_config("tilting-laser", {"robot": {"max_slope_deg": 35.0}})
    for method, share in (("pca", 0.9), ("fused", 0.75)):
        blocked = classify(sweep, method=method).point_labels.reshape(truth.labels.shape)[top]
        assert np.mean(blocked == Label.DRIVABLE) < 0.2, method
        opened = classify(sweep, method=method, config=steep_ok).point_labels.reshape(
            truth.labels.shape
        )
        assert np.mean(opened[top] == Label.DRIVABLE) > share, method


def test_lidar_split_step_is_a_multiple_of_the_robots_step():
    cfg = make_config("lidar")
    assert cfg.pca.split_step_factor * cfg.robot.max_step == pytest.approx(0.3)
    assert make_config("tilting-laser").pca.split_step_factor == 1.0


def test_a_yaml_config_of_nested_aliases_is_one_line_at_once(tmp_path):
    """Issue #48, 2: 355 bytes of nested YAML aliases expand nine-fold a level (69 s and
    4 GB before its error); an alias is refused as it is read, and a wrong value's repr in
    the error is bounded, never the whole input."""
    import time

    from drivable.config import load_config
    from drivable.errors import InputError

    bomb = tmp_path / "bomb.yaml"
    levels = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    for prev, name in zip("abcdefg", "bcdefgh"):
        levels.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
    levels.append("grid: {cell_size: [*h,*h,*h,*h,*h,*h,*h,*h,*h]}")
    bomb.write_text("\n".join(levels) + "\n")
    t0 = time.monotonic()
    with pytest.raises(InputError, match="a YAML alias"):
        load_config(bomb)
    assert time.monotonic() - t0 < 10.0
    wide = tmp_path / "wide.yaml"
    wide.write_text("grid:\n  cell_size: [" + ",".join(["1"] * 100_000) + "]\n")
    with pytest.raises(InputError) as exc:
        load_config(wide)
    assert len(str(exc.value)) < 200

import json

import numpy as np
import pytest

from drivable.errors import InputError
from drivable.geometry import roll_tilt_mount
from drivable.sweep import Sweep, read_sweep, write_sweep


def _arrays(**over):
    mount = roll_tilt_mount()
    data = {
        "ranges": np.full((4, 10), 1.5, np.float32),
        "angle_min": np.float64(-0.5),
        "angle_increment": np.float64(0.1),
        "joints": np.zeros((4, 2)),
        "mount": np.array(mount.to_json()),
    }
    data.update(over)
    return {k: v for k, v in data.items() if v is not None}


def _write(tmp_path, **over):
    p = tmp_path / "s.npz"
    np.savez(p, **_arrays(**over))
    return p


def test_round_trip(tmp_path):
    mount = roll_tilt_mount(0.05, 0.03, sensor_height=0.4)
    rng = np.random.default_rng(1)
    sw = Sweep(
        rng.uniform(0, 5, (6, 20)).astype(np.float32),
        -1.2,
        0.01,
        mount,
        rng.uniform(-0.5, 0.5, (6, 2)),
        pwm=rng.integers(3475, 4375, (6, 2)),
        range_min=0.02,
        range_max=5.6,
        stamps=np.arange(6) * 0.1,
    )
    back = read_sweep(write_sweep(tmp_path / "a.npz", sw))
    np.testing.assert_array_equal(back.ranges, sw.ranges)
    np.testing.assert_array_equal(back.joints, sw.joints)
    np.testing.assert_array_equal(back.pwm, sw.pwm)
    np.testing.assert_array_equal(back.stamps, sw.stamps)
    assert back.mount == mount and back.mount.sensor_height == 0.4
    assert (back.angle_min, back.angle_increment, back.range_max) == (-1.2, 0.01, 5.6)


def test_pwm_instead_of_joints(tmp_path):
    p = _write(tmp_path, joints=None, pwm=np.full((4, 2), 3900, np.int64))
    sw = read_sweep(p)
    assert sw.joints is None and sw.pwm.shape == (4, 2)


BAD_CASES = {
    "missing key": (dict(angle_min=None), "missing key 'angle_min'"),
    "no joints": (dict(joints=None), "missing key 'joints'"),
    "dtype": (dict(ranges=np.ones((4, 10), np.int32)), "'ranges' must be float32"),
    "shape": (dict(ranges=np.ones(10, np.float32)), "'ranges' must be 2-D"),
    "scan count": (dict(joints=np.zeros((3, 2))), "'ranges' has 4 scans but 'joints' has 3"),
    "joint count": (dict(joints=np.zeros((4, 3))), "mount names 2 joints but 'joints' has 3"),
    "mount json": (dict(mount=np.array("{not json")), "mount is not valid JSON"),
    "mount axis": (
        dict(
            mount=np.array(
                json.dumps({"joints": [{"name": "a", "axis": "w", "offset": [0, 0, 0]}] * 2})
            )
        ),
        "axis 'w'",
    ),
    "nan joint": (
        dict(joints=np.array([[0, 0], [np.nan, 0], [0, 0], [0, 0]], float)),
        "joint angle not finite (scan 1, joint 0",
    ),
    "inf joint": (
        dict(joints=np.array([[0, 0], [0, 0], [0, np.inf], [0, 0]], float)),
        "joint angle not finite (scan 2, joint 1",
    ),
    "zero increment": (dict(angle_increment=np.float64(0.0)), "'angle_increment' must be finite"),
    "nan increment": (dict(angle_increment=np.float64(np.nan)), "'angle_increment' must be finite"),
    "empty": (dict(ranges=np.zeros((0, 10), np.float32), joints=np.zeros((0, 2))), "empty sweep"),
    "joints dtype": (dict(joints=np.zeros((4, 2), np.int64)), "'joints' must be float64"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_malformed_files(tmp_path, case):
    over, message = BAD_CASES[case]
    p = _write(tmp_path, **over)
    with pytest.raises(InputError) as err:
        read_sweep(p)
    text = str(err.value)
    assert str(p) in text and message in text and "\n" not in text


def test_truncated_and_non_zip(tmp_path):
    good = _write(tmp_path)
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[:200])
    junk = tmp_path / "junk.npz"
    junk.write_text("hello")
    for p in (cut, junk):
        with pytest.raises(InputError, match="not an .npz .zip. file or truncated"):
            read_sweep(p)
    with pytest.raises(InputError, match="no such file"):
        read_sweep(tmp_path / "missing.npz")


def test_valid_mask_rules():
    ranges = np.array([[np.nan, np.inf, -np.inf, 0.0, 0.02, 0.021, 3.0, 6.0]], np.float32)
    sw = Sweep(ranges, 0.0, 0.1, roll_tilt_mount(), np.zeros((1, 2)), range_max=5.6)
    assert sw.valid_mask().tolist() == [[False] * 5 + [True, True, False]]

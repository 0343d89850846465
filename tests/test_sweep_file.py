import numpy as np
import pytest
from helpers import BAD_SWEEPS
from helpers import write_sweep_arrays as _write

from drivable.errors import InputError
from drivable.geometry import roll_tilt_mount
from drivable.sweep import Sweep, read_sweep, write_sweep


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


@pytest.mark.parametrize("case", sorted(BAD_SWEEPS))
def test_malformed_files(tmp_path, case):
    over, message = BAD_SWEEPS[case]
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


def test_a_member_no_sweep_has_is_never_read(tmp_path):
    """Issue #48, 2: an extra member of a sweep's .npz (here one that is no array at all,
    stored and claiming 4 GiB) is not decompressed or read: the sweep reads as it is."""
    import zipfile

    from drivable.sim.scanner import simulate_sweep
    from drivable.sim.scenes import build_scene
    from drivable.sweep import read_sweep, write_sweep

    sweep, _ = simulate_sweep(build_scene("floor", 0), plan="nod", seed=0)
    path = write_sweep(tmp_path / "s.npz", sweep)
    with zipfile.ZipFile(path, "a") as z:
        z.writestr("junk.npy", b"not an array, and never read" * 10)
    back = read_sweep(path)
    assert back.shape == sweep.shape
    np.testing.assert_array_equal(back.ranges, sweep.ranges)

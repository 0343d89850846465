"""PointCloud2 as LiDAR drivers write it, read back: every layout a driver uses gives the
points it was built from, and a message that does not add up is refused with its reason."""

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivable.cloud_msg import CloudRejected, decode_cloud

F32, F64, U16, U8 = 7, 8, 4, 2


def _field(name, offset, datatype):
    return SimpleNamespace(name=name, offset=offset, datatype=datatype, count=1)


def _message(records: np.ndarray, fields, *, height=1, big=False, pad=0):
    """A PointCloud2 of the structured ``records`` [height * width]: rows padded by ``pad``
    bytes each."""
    width = records.size // height
    step = records.dtype.itemsize
    rows = records.reshape(height, width).view(np.uint8).reshape(height, width * step)
    data = np.concatenate([rows, np.zeros((height, pad), np.uint8)], axis=1).tobytes()
    return SimpleNamespace(
        height=height, width=width, fields=fields, is_bigendian=big,
        point_step=step, row_step=width * step + pad, data=data,
    )  # fmt: skip


def test_float32_xyz_with_intensity_and_ring_as_an_ouster_writes_them():
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-50, 50, (1000, 3)).astype(np.float32)
    layout = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("_", "V4"), ("intensity", "<f4")]
    layout += [("t", "<u4"), ("ring", "<u2"), ("__", "V10")]
    rec = np.zeros(1000, layout)
    rec["x"], rec["y"], rec["z"] = xyz.T
    rec["intensity"] = np.arange(1000)
    rec["ring"] = np.arange(1000) % 64
    fields = [_field("x", 0, F32), _field("y", 4, F32), _field("z", 8, F32)]
    fields += [_field("intensity", 16, F32), _field("t", 20, 6), _field("ring", 24, U16)]
    cloud = decode_cloud(_message(rec, fields))
    assert cloud.points.dtype == np.float64 and np.array_equal(cloud.points, xyz.astype(float))
    assert cloud.ring.tolist() == (np.arange(1000) % 64).tolist()
    assert cloud.intensity[999] == 999 and cloud.index is None and cloud.n_readings == 1000


def test_organised_big_endian_float64_with_padded_rows_and_nan_points():
    """4 rows of 5, x y z float64 big-endian at offsets 8, 16, 24 (after a time stamp), each
    row padded by 7 bytes; NaN points (no return) are left out, the rest keep their place."""
    xyz = np.arange(60, dtype=np.float64).reshape(20, 3)
    xyz[[3, 11]] = np.nan
    rec = np.zeros(20, [("t", ">f8"), ("x", ">f8"), ("y", ">f8"), ("z", ">f8")])
    rec["x"], rec["y"], rec["z"] = xyz.T
    fields = [_field("t", 0, F64), _field("x", 8, F64), _field("y", 16, F64), _field("z", 24, F64)]
    cloud = decode_cloud(_message(rec, fields, height=4, big=True, pad=7))
    kept = [i for i in range(20) if i not in (3, 11)]
    assert cloud.index.tolist() == kept and cloud.n_readings == 20
    assert np.array_equal(cloud.points, xyz[kept])


@pytest.mark.parametrize(
    "change, says",
    [
        (lambda m: setattr(m, "fields", m.fields[1:]), "no 'x' field"),
        (lambda m: setattr(m, "point_step", 8), "past point_step 8"),
        (lambda m: setattr(m, "data", m.data[:-1]), "the header says"),
        (lambda m: setattr(m, "row_step", 11), "row_step 11 under"),
        (lambda m: m.fields[0].__setattr__("datatype", 2), "'x' is u1"),
        (lambda m: m.fields[1].__setattr__("datatype", 9), "datatype 9"),
    ],
    ids=["no x", "point_step", "short data", "row_step", "x as uint8", "unknown datatype"],
)
def test_a_message_that_does_not_add_up_is_refused(change, says):
    rec = np.zeros(10, [("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    m = _message(rec, [_field("x", 0, F32), _field("y", 4, F32), _field("z", 8, F32)])
    change(m)
    with pytest.raises(CloudRejected, match=says):
        decode_cloud(m)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    height=st.integers(0, 4),
    width=st.integers(0, 6),
    step=st.integers(0, 40),
    row_extra=st.integers(-8, 8),
    offsets=st.lists(st.integers(-4, 44), min_size=3, max_size=3),
    types=st.lists(st.integers(0, 10), min_size=3, max_size=3),
    length=st.integers(0, 1200),
    big=st.booleans(),
)
def test_any_header_is_read_or_refused_never_a_crash(
    height, width, step, row_extra, offsets, types, length, big
):
    msg = SimpleNamespace(
        height=height, width=width, point_step=step, row_step=width * step + row_extra,
        is_bigendian=big, data=bytes(range(256)) * (length // 256 + 1),
        fields=[_field(a, o, d) for a, o, d in zip("xyz", offsets, types)],
    )  # fmt: skip
    msg.data = msg.data[:length]
    try:
        cloud = decode_cloud(msg)
    except CloudRejected:
        return
    assert cloud.n_readings == height * width and np.isfinite(cloud.points).all()

import numpy as np
import pytest
from helpers import needs

from drivable.errors import InputError
from drivable.io import read_cloud, write_cloud


@pytest.fixture
def points():
    rng = np.random.default_rng(5)
    return rng.uniform(-50, 50, size=(1000, 3)).astype(np.float32).astype(np.float64)


@pytest.mark.parametrize("suffix", [".npy", ".ply", ".pcd"])
def test_round_trip(tmp_path, points, suffix):
    p = write_cloud(tmp_path / f"c{suffix}", points, intensity=np.arange(1000, dtype=np.float32))
    cloud = read_cloud(p)
    np.testing.assert_array_equal(cloud.points, points)
    np.testing.assert_array_equal(cloud.intensity, np.arange(1000))
    assert cloud.index is None and cloud.n_readings == 1000  # the points are the readings
    # row by row, as the stages read them (a PCD's fields come as columns): no stage copies
    assert cloud.points.dtype == np.float64 and cloud.points.flags.c_contiguous


def test_kitti_bin(tmp_path, points):
    rec = np.hstack([points, np.full((1000, 1), 0.5)]).astype("<f4")
    p = tmp_path / "000000.bin"
    rec.tofile(p)
    cloud = read_cloud(p)
    np.testing.assert_array_equal(cloud.points, points)
    assert np.all(cloud.intensity == 0.5)


def test_ascii_ply(tmp_path):
    p = tmp_path / "a.ply"
    p.write_text(
        "ply\nformat ascii 1.0\ncomment hi\nelement vertex 2\nproperty float x\n"
        "property float y\nproperty float z\nproperty uchar ring\nend_header\n"
        "1 2 3 4\n-1.5 0 2 7\n"
    )
    cloud = read_cloud(p)
    np.testing.assert_array_equal(cloud.points, [[1, 2, 3], [-1.5, 0, 2]])
    assert cloud.ring.tolist() == [4, 7]


def test_bad_files(tmp_path, points):
    p = tmp_path / "x.bin"
    p.write_bytes(b"\0" * 17)
    with pytest.raises(InputError, match="not a multiple of 16 B"):
        read_cloud(p)
    p = tmp_path / "nan.npy"
    bad = points.copy()
    bad[7, 1] = np.nan
    np.save(p, bad)
    with pytest.raises(
        InputError, match="1 point has NaN or infinite coordinates .first at index 7"
    ):
        read_cloud(p)
    p = tmp_path / "five.npy"
    np.save(p, np.zeros((3, 5)))
    with pytest.raises(InputError, match="N x 3 or N x 4"):
        read_cloud(p)
    p = tmp_path / "nofields.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float a\nend_header\n1\n")
    with pytest.raises(InputError, match="no x, y, z"):
        read_cloud(p)
    p = tmp_path / "short.ply"
    write_cloud(p, points)
    p.write_bytes(p.read_bytes()[:-10])
    with pytest.raises(
        InputError, match="PLY declares 1000 vertices .12000 B. but its body holds 11990 B"
    ):
        read_cloud(p)
    p = tmp_path / "junk.pcd"
    p.write_text("not a pcd")
    with pytest.raises(InputError, match="not a PCD file"):
        read_cloud(p)
    with pytest.raises(InputError, match="unknown point-cloud extension"):
        read_cloud(tmp_path / "a.xyz")


@needs("laspy", reason="the test extra installs it")
def test_las_file(tmp_path, points):
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.zeros(3)
    las = laspy.LasData(header)
    las.x, las.y, las.z = points[:, 0], points[:, 1], points[:, 2]
    las.intensity = np.arange(len(points), dtype=np.uint16)
    p = tmp_path / "a.las"
    las.write(p)
    cloud = read_cloud(p)
    np.testing.assert_allclose(cloud.points, points, atol=1e-3)
    assert cloud.intensity[5] == 5


def test_structured_npy_with_ring_and_intensity(tmp_path):
    rec = np.zeros(
        4,
        dtype=[
            ("x", "f4"),
            ("y", "f4"),
            ("z", "f8"),
            ("intensity", "u1"),
            ("ring", "u2"),
            ("t", "f8"),
        ],
    )
    rec["x"], rec["y"], rec["z"] = [1, 2, 3, 4], [5, 6, 7, 8], [-1, -1, -2, -2]
    rec["intensity"], rec["ring"] = [10, 20, 30, 40], [0, 0, 1, 1]
    p = tmp_path / "s.npy"
    np.save(p, rec)
    cloud = read_cloud(p)
    np.testing.assert_array_equal(cloud.points, [[1, 5, -1], [2, 6, -1], [3, 7, -2], [4, 8, -2]])
    assert cloud.ring.tolist() == [0, 0, 1, 1] and cloud.intensity.tolist() == [10, 20, 30, 40]
    assert cloud.source == str(p)


def test_ply_written_in_chunks_is_the_same_file(tmp_path, monkeypatch):
    """The PLY writer goes a chunk of points at a time; the file is byte for byte the one a
    single chunk writes."""
    from drivable.io import ply

    rng = np.random.default_rng(5)
    pts = rng.normal(size=(1000, 3))
    labels = rng.integers(0, 4, 1000).astype(np.uint8)
    ply.write(tmp_path / "one.ply", pts, labels=labels)
    monkeypatch.setattr(ply, "CHUNK_POINTS", 7)
    ply.write(tmp_path / "many.ply", pts, labels=labels)
    assert (tmp_path / "one.ply").read_bytes() == (tmp_path / "many.ply").read_bytes()
    assert ply.needs_double(np.array([[0.0, -2e6, 1.0]])) and not ply.needs_double(pts)

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from drivable.cli import app
from drivable.evaluate import cell_f1
from drivable.grid import GridSpec
from drivable.labels import LABEL_COLOURS, Label
from drivable.maps import (
    FREE,
    L_FREE,
    L_OCCUPIED,
    OCCUPIED,
    LogOddsMap,
    read_nav2_map,
    read_poses,
    write_nav2_map,
)
from drivable.viz import cell_pixel, write_classes_png

runner = CliRunner()


def test_nav2_round_trip_of_a_hand_built_grid(tmp_path):
    labels = np.array(
        [[1, 1, 2, 0, 3], [1, 2, 2, 1, 1], [0, 0, 1, 1, 2], [3, 1, 1, 1, 1]], np.uint8
    )  # 4 rows (y) x 5 columns (x)
    yaml, pgm = write_nav2_map(tmp_path, labels, (-1.0, 2.0), 0.25)
    text = yaml.read_text()
    assert "free_thresh: 0.196" in text and "origin: [-1.000000, 2.000000, 0.0]" in text
    grid, meta = read_nav2_map(yaml)
    expected = np.select([labels == 1, labels == 2], [0, 100], -1).astype(np.int8)
    np.testing.assert_array_equal(grid, expected)  # cell for cell, unknown not free
    assert meta["resolution"] == 0.25 and meta["origin"] == [-1.0, 2.0, 0.0]


def test_single_obstacle_at_plus_x_plus_y_in_pgm_and_png(tmp_path):
    labels = np.full((20, 30), Label.DRIVABLE, np.uint8)
    origin, res = (-1.5, -1.0), 0.1
    # obstacle at x = +1.05, y = +0.55 -> column 25, row 15
    row, col = int((0.55 - origin[1]) / res), int((1.05 - origin[0]) / res)
    labels[row, col] = Label.OBSTACLE
    write_nav2_map(tmp_path, labels, origin, res)
    img = np.array(Image.open(tmp_path / "map.pgm"))
    # image rows are flipped: the top row is the highest y
    assert img[20 - 1 - row, col] == OCCUPIED
    assert np.sum(img == OCCUPIED) == 1 and np.sum(img == FREE) == 20 * 30 - 1
    png = write_classes_png(tmp_path / "classes.png", labels, origin, res, sensor_xy=(-1.2, -0.8))
    rgb = np.array(Image.open(png).convert("RGB"))
    x, y = cell_pixel(labels.shape, row, col)
    assert tuple(rgb[y, x]) == LABEL_COLOURS[Label.OBSTACLE]
    # up and right of the image is +y and +x
    x0, y0 = cell_pixel(labels.shape, 0, 0)
    assert x > x0 and y < y0


def test_classes_png_colours_at_known_cells(tmp_path):
    labels = np.zeros((12, 16), np.uint8)
    labels[:, 4:8] = Label.DRIVABLE
    labels[:, 8:12] = Label.OBSTACLE
    labels[:, 12:] = Label.OUT_OF_RANGE
    png = write_classes_png(tmp_path / "c.png", labels, (0.0, 0.0), 0.1, sensor_xy=(5.0, 5.0))
    rgb = np.array(Image.open(png).convert("RGB"))
    for r, c in ((2, 1), (5, 5), (9, 9), (6, 14)):
        x, y = cell_pixel(labels.shape, r, c)
        assert tuple(rgb[y, x]) == LABEL_COLOURS[Label(labels[r, c])], (r, c)


def test_readings_are_painted_darker_on_their_pixel_and_only_in_the_map(tmp_path):
    labels = np.full((12, 16), Label.DRIVABLE, np.uint8)
    # a reading at the centre of cell (3, 5) (an obstacle reading), one at (8, 10), the
    # later one on the same pixel as an earlier one wins; one far outside the map
    points = np.array([[0.55, 0.35, 0.0], [1.05, 0.85, 0.0], [1.05, 0.85, 0.0], [90.0, 9.0, 0]])
    point_labels = np.array([Label.OBSTACLE, Label.UNKNOWN, Label.DRIVABLE, Label.OBSTACLE])
    png = write_classes_png(
        tmp_path / "c.png", labels, (0.0, 0.0), 0.1, points=points, point_labels=point_labels
    )
    rgb = np.array(Image.open(png).convert("RGB")).astype(int)
    plain = np.array(
        Image.open(write_classes_png(tmp_path / "p.png", labels, (0.0, 0.0), 0.1)).convert("RGB")
    ).astype(int)
    changed = np.argwhere((rgb != plain).any(axis=2))
    assert len(changed) == 2  # one pixel a reading inside the map, nothing for the far one
    for (r, c), lab in (((3, 5), Label.OBSTACLE), ((8, 10), Label.DRIVABLE)):
        x, y = cell_pixel(labels.shape, r, c)
        assert [y, x] in changed.tolist()
        assert tuple(rgb[y, x]) == tuple(int(v * 0.6) for v in LABEL_COLOURS[lab])


def test_log_odds_of_two_disagreeing_sweeps():
    m = LogOddsMap(GridSpec((0.0, 0.0), 1.0, (1, 2)))
    obstacle = np.array([[Label.OBSTACLE, Label.OBSTACLE]], np.uint8)
    free = np.array([[Label.DRIVABLE, Label.UNKNOWN]], np.uint8)
    m.update(obstacle, GridSpec((0.0, 0.0), 1.0, (1, 2)), (0.0, 0.0, 0.0))
    m.update(free, GridSpec((0.0, 0.0), 1.0, (1, 2)), (0.0, 0.0, 0.0))
    p = m.probability
    assert p[0, 0] == pytest.approx(1 / (1 + np.exp(-(L_OCCUPIED + L_FREE))))  # 0.5
    assert p[0, 1] == pytest.approx(0.7)  # one obstacle vote: log(0.7 / 0.3)
    assert m.labels().tolist() == [[Label.UNKNOWN, Label.OBSTACLE]]


def test_update_places_cells_by_pose():
    m = LogOddsMap(GridSpec((0.0, 0.0), 1.0, (3, 3)))
    local = np.zeros((1, 1), np.uint8)
    local[0, 0] = Label.OBSTACLE
    # the robot at (2, 1) facing +y: its cell [0, 0] (x in [0, 1), y in [0, 1) ahead-left)
    m.update(local, GridSpec((0.0, -1.0), 1.0, (1, 1)), (2.0, 1.0, np.pi / 2))
    # robot frame x in [0, 1), y in [-1, 0) -> world x in [2, 3), y in [1, 2)
    assert np.argwhere(m.labels() == Label.OBSTACLE).tolist() == [[1, 2]]


def test_poses_file_formats(tmp_path):
    p = tmp_path / "poses.txt"
    p.write_text("# x y yaw\n0 0 0\n1.5 -2 0.3\n")
    np.testing.assert_allclose(read_poses(p), [[0, 0, 0], [1.5, -2, 0.3]])
    c, s = np.cos(0.4), np.sin(0.4)
    p.write_text(f"{c} {-s} 0 3.0 {s} {c} 0 4.0 0 0 1 0\n")
    np.testing.assert_allclose(read_poses(p), [[3.0, 4.0, 0.4]])


def _cell_f1(labels, truth):
    return float(np.mean(cell_f1(labels, truth)))


def test_fused_drive_beats_every_single_sweep(tmp_path):
    drive, mapped = tmp_path / "drive", tmp_path / "map"
    assert runner.invoke(app, ["simulate", "drive", "--out", str(drive)]).exit_code == 0
    sweeps = sorted(str(p) for p in drive.glob("sweep_???.npz"))
    poses = str(drive / "poses.txt")
    res = runner.invoke(app, ["map", *sweeps, "--poses", poses, "--out", str(mapped)])
    assert res.exit_code == 0, res.output
    with np.load(drive / "world_truth.npz") as z:
        truth, t_origin = z["cell_labels"], z["origin"]
    with np.load(mapped / "grid.npz") as z:
        labels, origin = z["labels"], z["origin"]

    def on_truth(lab, org):
        # the map's cells in the truth grid (same resolution, aligned origins)
        out = np.zeros(truth.shape, np.uint8)
        dr, dc = np.round((np.asarray(org) - t_origin)[::-1] / 0.1).astype(int)
        h, w = lab.shape
        r0, c0 = max(dr, 0), max(dc, 0)
        r1, c1 = min(dr + h, truth.shape[0]), min(dc + w, truth.shape[1])
        out[r0:r1, c0:c1] = lab[r0 - dr : r1 - dr, c0 - dc : c1 - dc]
        return out

    fused = _cell_f1(on_truth(labels, origin), truth)
    singles = []
    pose_arr = read_poses(poses)
    for i, s in enumerate(sweeps):
        one = tmp_path / f"one{i}"
        assert (
            runner.invoke(
                app, ["map", s, "--poses", str(_one_pose(tmp_path, pose_arr[i])), "--out", str(one)]
            ).exit_code
            == 0
        )
        with np.load(one / "grid.npz") as z:
            singles.append(_cell_f1(on_truth(z["labels"], z["origin"]), truth))
    assert fused > max(singles) + 0.05
    grid, _ = read_nav2_map(mapped / "map.yaml")
    assert grid.shape == labels.shape


def _one_pose(tmp_path, pose):
    p = tmp_path / "pose.txt"
    p.write_text(" ".join(str(v) for v in pose) + "\n")
    return p


def test_log_odds_map_rolls_by_whole_cells_and_forgets_what_wrapped():
    """A 10 x 10 map of 1 m cells from (0, 0): within reach/2 of the centre nothing moves;
    3.2 m east and 2 m north of it, the map moves 3 cells east and 2 north, each kept cell
    keeps its world place, and the cells that came in are unknown."""
    from drivable.maps import LogOddsMap

    m = LogOddsMap(GridSpec((0.0, 0.0), 1.0, (10, 10)))
    m.logodds[:] = np.arange(100, dtype=float).reshape(10, 10)  # row = y, column = x
    m.observed[:] = 1
    m.roll_to((6.0, 6.0), reach=4.0)  # 1 m from the centre (5, 5): stays
    assert m.origin == (0.0, 0.0) and m.logodds[0, 0] == 0.0
    m.roll_to((8.2, 7.0), reach=4.0)
    assert m.origin == (3.0, 2.0)
    # the cell at world (5.5, 4.5) was row 4, column 5 (value 45): now row 2, column 2
    assert m.logodds[2, 2] == 45.0
    assert np.all(m.logodds[:, -3:] == 0) and np.all(m.logodds[-2:, :] == 0)
    assert np.all(m.observed[:, -3:] == 0) and m.observed[0, 0] == 1


def test_a_walking_persons_cells_clear_within_three_sweeps_of_the_floor_seen_there():
    """Issue #45 (3): a person stands in a cell for two sweeps, walks on, and the floor is
    seen there from then on: the cell is drivable again by the third sweep that sees the
    floor (log-odds 2 x 0.85 up, then 3 x 0.85 down: P = 0.30 < 0.35), and a cell seen once,
    long ago, fades to unknown in labels(now, fade_s) while the map itself keeps it."""
    from drivable.grid import GridSpec
    from drivable.maps import LogOddsMap

    spec = GridSpec((-0.5, -0.5), 0.1, (10, 10))
    world = LogOddsMap(GridSpec((-0.5, -0.5), 0.1, (10, 10)))
    person = np.full(spec.shape, Label.DRIVABLE, np.uint8)
    person[5, 5] = Label.OBSTACLE
    floor = np.full(spec.shape, Label.DRIVABLE, np.uint8)
    for t in (0.0, 1.0):
        world.update(person, spec, (0.0, 0.0, 0.0), stamp=t)
    assert world.labels()[5, 5] == Label.OBSTACLE
    seen = []
    for t in (2.0, 3.0, 4.0):
        world.update(floor, spec, (0.0, 0.0, 0.0), stamp=t)
        seen.append(int(world.labels()[5, 5]))
    assert seen[-1] == Label.DRIVABLE and seen[0] != Label.DRIVABLE
    world.last_seen[0, 0] = -100.0  # a cell last seen long ago
    assert world.labels()[0, 0] == Label.DRIVABLE
    assert world.labels(now=4.0, fade_s=30.0)[0, 0] == Label.UNKNOWN
    assert world.labels(now=4.0, fade_s=30.0)[5, 5] == Label.DRIVABLE


def test_the_local_grids_fading_follows_map_decay_s():
    # the robot file's [map] decay_s reaches the ROS 2 publisher, and set_fade (a ROS 2
    # parameter set while running) changes it; 0 is never
    from pathlib import Path

    from drivable.runtime.config import RobotFile, robot_spec
    from drivable.runtime.ros2_modules import LOCAL_FADE_S, Ros2PublisherModule

    spec = robot_spec(RobotFile.model_validate({"map": {"decay_s": 12.5}}), Path("."))
    assert spec.map_decay_s == 12.5 and LOCAL_FADE_S == 30.0
    module = Ros2PublisherModule(link=None, fade_s=spec.map_decay_s)
    assert module.fade_s == 12.5
    module.set_fade(0.0)
    assert module.fade_s is None

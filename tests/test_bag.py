"""Bags in and out: a simulated bag (true latency and mount known) back to its sweep, reading
for reading; the latency found from the floor; results read back by two independent
readers (rosbags and mcap + mcap-ros2-support); bad bags and rigs as one line."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from helpers import one_error_line, run_cli

pytest.importorskip("rosbags")

from drivable.bag.rig import read_rig
from drivable.bag.simulate import write_simulated_bag
from drivable.bag.sweeps import sweeps_from_bag
from drivable.evaluate import reading_scores
from drivable.labels import Label
from drivable.pipeline import classify
from drivable.sim import read_truth
from drivable.sweep import read_sweep

LATENCY = 0.15


@pytest.fixture(scope="module")
def simbag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "stepfield"
    write_simulated_bag(path, "stepfield", seed=2, latency=LATENCY)
    return path


def test_simulated_bag_gives_back_its_sweep(simbag):
    rig = read_rig(simbag / "rig.toml")
    sweeps, report = sweeps_from_bag(simbag, rig)
    original = read_sweep(simbag / "sweep.npz")
    assert report.scans == original.shape[0] and report.empty_scans == 0
    assert report.scans_without_joint == 0 and len(sweeps) == 2  # up, then back down
    for sweep, (first, last) in zip(sweeps, report.half_nods):
        rows = slice(first, last + 1)
        np.testing.assert_array_equal(sweep.ranges, original.ranges[rows])
        assert sweep.joints.shape == (last - first + 1, original.shape[1], 2)  # one per beam
        np.testing.assert_allclose(
            sweep.joints,
            np.broadcast_to(original.joints[rows, None, :], sweep.joints.shape),
            atol=1e-12,
        )
        assert sweep.angle_min == pytest.approx(original.angle_min, abs=1e-6)
        assert sweep.angle_increment == pytest.approx(original.angle_increment, rel=1e-6)
    assert sum(s.shape[0] for s in sweeps) == original.shape[0]


@pytest.mark.slow
def test_latency_found_from_the_floor(simbag):
    rig = read_rig(simbag / "rig.toml")
    auto = rig.model_copy(update={"timing": rig.timing.model_copy(update={"latency": "auto"})})
    _, report = sweeps_from_bag(simbag, auto)
    period = json.loads((simbag / "simulation.json").read_text())["scan_period"]
    assert report.latency_estimated
    assert abs(report.latency - LATENCY) <= period / 10, report.latency
    # at the bag's times as they are, the two half-nods disagree about the floor
    assert report.latency_table[0.0] > 5 * report.latency_table[round(report.latency, 5)]


def test_bag_sweeps_classify_like_the_simulated_sweep(simbag):
    rig = read_rig(simbag / "rig.toml")
    sweeps, report = sweeps_from_bag(simbag, rig)
    truth = read_truth(simbag / "sweep.truth.npz")
    first, last = report.half_nods[0]
    labels = truth.labels[first : last + 1]
    pts = truth.points[first : last + 1]
    near = np.hypot(pts[..., 0], pts[..., 1]) <= 3.5
    sc = reading_scores(classify(sweeps[0]).point_labels, labels, near)
    assert sc["obstacle"]["f1"] > 0.97 and sc["false_obstacle_rate"] < 0.01


def test_classify_bag_writes_results_two_readers_agree(simbag, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = run_cli(
        "classify", simbag, "--rig", simbag / "rig.toml", "--out", out, "--no-pictures"
    )
    assert code == 0, err
    assert {p.name for p in out.iterdir()} >= {
        "sweep_000",
        "sweep_001",
        "map",
        "results",
        "rig.json",
        "summary.json",
    }
    expected = [np.load(out / f"sweep_{i:03d}" / "point_labels.npy") for i in range(2)]
    # rosbags
    from rosbags.highlevel import AnyReader

    clouds, maps = [], []
    with AnyReader([out / "results"]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/drivable/points":
                clouds.append(msg)
            elif conn.topic == "/map":
                maps.append(msg)
        durability = {
            c.topic: c.ext.offered_qos_profiles[0].durability.name for c in reader.connections
        }
    assert durability["/map"] == "TRANSIENT_LOCAL" and durability["/tf_static"] == "TRANSIENT_LOCAL"
    assert len(clouds) == 2 and len(maps) == 1
    for msg, labels in zip(clouds, expected):
        rec = np.frombuffer(
            bytes(msg.data), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "u1")]
        )
        assert msg.point_step == 13 and [f.name for f in msg.fields] == ["x", "y", "z", "label"]
        np.testing.assert_array_equal(
            np.bincount(rec["label"], minlength=4)[1:], np.bincount(labels, minlength=4)[1:]
        )
    # mcap + mcap-ros2-support, on the MCAP file itself
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    mcap_file = out / "results" / "results.mcap"
    with open(mcap_file, "rb") as fh:
        decoded = [
            (ch.topic, msg)
            for _, ch, _, msg in make_reader(
                fh, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages()
        ]
    fused = [m for t, m in decoded if t == "/map"][0]
    with np.load(out / "map" / "grid.npz") as g:
        grid, cost = g["labels"], g["cost"]
    values = np.asarray(fused.data, np.int8).reshape(fused.info.height, fused.info.width)
    np.testing.assert_array_equal(values == 100, grid == Label.OBSTACLE)
    # drivable cells carry their graded cost (issue #45), as the map folder's grid.npz has it
    drivable = grid == Label.DRIVABLE
    np.testing.assert_array_equal((values >= 0) & (values < 100), drivable)
    np.testing.assert_array_equal(values[drivable], cost[drivable].astype(np.int8))
    np.testing.assert_array_equal(values == -1, ~drivable & (grid != Label.OBSTACLE))
    np.testing.assert_array_equal(values == -1, grid == Label.UNKNOWN)
    assert sum(1 for t, _ in decoded if t == "/drivable/points") == 2


def test_bag_info_and_sweeps_commands(simbag, tmp_path):
    code, out, err = run_cli("bag", "info", simbag)
    assert code == 0, err
    assert "/scan" in out and "sensor_msgs/msg/Laser" in out and "joint angles" in out
    code, out, err = run_cli(
        "bag", "sweeps", simbag, "--rig", simbag / "rig.toml", "--out", tmp_path / "sw"
    )
    assert code == 0, err
    used = json.loads((tmp_path / "sw" / "rig.json").read_text())
    assert used["timing"]["latency_used"] == LATENCY
    back = read_sweep(tmp_path / "sw" / "sweep_001.npz")
    assert back.joints.ndim == 3 and back.stamps is not None


def test_bad_bags_and_rigs(simbag, tmp_path):
    def refused(*args, says):
        code, _, err = run_cli(*args)
        assert code == 2, err
        line = one_error_line(err)
        assert says in line, line
        return line

    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag at all")
    refused("bag", "info", junk, says="cannot open the bag")
    cut = tmp_path / "cut"
    shutil.copytree(simbag, cut)
    store = cut / "stepfield.mcap"
    store.write_bytes(store.read_bytes()[: store.stat().st_size // 3])
    refused("classify", cut, "--rig", cut / "rig.toml", "--out", tmp_path / "o", says=str(cut))
    rig = tmp_path / "rig.toml"
    rig.write_text(
        (simbag / "rig.toml").read_text().replace('scan_topic = "/scan"', 'scan_topic = "/laser"')
    )
    refused("bag", "sweeps", simbag, "--rig", rig, "--out", tmp_path / "s", says="no topic /laser")
    rig.write_text((simbag / "rig.toml").read_text().replace('unit = "rad"', 'unit = "grad"'))
    refused("bag", "sweeps", simbag, "--rig", rig, "--out", tmp_path / "s", says="joints.0.unit")
    rig.write_text((simbag / "rig.toml").read_text().replace("latency = 0.15", "latency = 1e9"))
    refused("bag", "sweeps", simbag, "--rig", rig, "--out", tmp_path / "s", says="timing.latency")
    refused("classify", simbag, "--out", tmp_path / "o", says="needs --rig")
    # rigs checked as sweeps are: ordered ranges, each joint once (bag sweeps wrote sweeps
    # that classify refused)
    good = (simbag / "rig.toml").read_text()
    rig.write_text(good + "\n[sweeps]\nrange_min = 5.0\nrange_max = 4.0\n")
    refused("bag", "sweeps", simbag, "--rig", rig, "--out", tmp_path / "s", says="range_min 5")
    joint = good[good.index("[[joints]]") :].split("\n[", 1)[0]
    rig.write_text(good + "\n" + joint + "\n")
    refused("bag", "sweeps", simbag, "--rig", rig, "--out", tmp_path / "s", says="two joints")
    assert not (tmp_path / "o").exists() and not (tmp_path / "s").exists()


def _bag_with_joint_values(path, values, header_times=None, storage="sqlite3"):
    """A small ROS 2 bag: 30 scans of 5 beams at 10 Hz and a tilt JointState per scan."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from drivable.bag.results import qos, ros_time, typestore

    ts = typestore()
    types = ts.types
    header = types["std_msgs/msg/Header"]
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    with Writer(path, version=8, storage_plugin=plugin) as bag:
        sc = bag.add_connection(
            "/scan", "sensor_msgs/msg/LaserScan", typestore=ts, offered_qos_profiles=[qos()]
        )
        jc = bag.add_connection(
            "/joints", "sensor_msgs/msg/JointState", typestore=ts, offered_qos_profiles=[qos()]
        )
        for k, value in enumerate(values):
            t = 10.0 + 0.1 * k
            th = t if header_times is None else header_times[k]
            js = types["sensor_msgs/msg/JointState"](
                header=header(stamp=ros_time(ts, th), frame_id=""),
                name=["tilt"],
                position=np.array([value]),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            bag.write(jc, int(t * 1e9), ts.serialize_cdr(js, "sensor_msgs/msg/JointState"))
            scan = types["sensor_msgs/msg/LaserScan"](
                header=header(stamp=ros_time(ts, th), frame_id="laser"),
                angle_min=-0.2,
                angle_max=0.2,
                angle_increment=0.1,
                time_increment=0.0,
                scan_time=0.0,
                range_min=0.02,
                range_max=5.0,
                ranges=np.full(5, 1.0, np.float32),
                intensities=np.zeros(0, np.float32),
            )
            bag.write(
                sc, int((t + 0.01) * 1e9), ts.serialize_cdr(scan, "sensor_msgs/msg/LaserScan")
            )
    rig = path.parent / f"{path.name}.toml"
    rig.write_text(
        'scan_topic = "/scan"\n[[joints]]\nname = "tilt"\naxis = "y"\n'
        'topic = "/joints"\nfield = "tilt"\n[timing]\nstamp = "receive"\n'
        "latency = 0.01\n[sweeps]\nmin_scans = 5\nmin_span_deg = 1\n"
    )
    return rig


def test_sqlite3_bag_and_derived_beam_times(tmp_path):
    """A sqlite3 bag with time_increment and scan_time 0: the beams' times come from the
    scan rate, and a scan past the last joint sample is dropped, not extrapolated."""
    angles = np.radians(np.concatenate([np.linspace(0, 20, 15), np.linspace(20, 0, 15)[1:]]))
    rig = _bag_with_joint_values(tmp_path / "b", angles)
    sweeps, report = sweeps_from_bag(tmp_path / "b", read_rig(rig))
    assert len(sweeps) == 2 and report.scans == 29
    assert report.scans_without_joint == 1  # the last scan outlasts the last joint sample
    # derived: 0.1 s a scan over 5 beams; each beam's angle interpolated at its own time
    first = sweeps[0]
    step = angles[1] - angles[0]
    np.testing.assert_allclose(np.diff(first.joints[0, :, 0]), step * 0.02 / 0.1, atol=1e-12)


def test_nan_angles_and_stamps_that_go_back(tmp_path):
    angles = np.radians(np.linspace(0, 20, 12))
    bad = angles.copy()
    bad[4] = np.nan
    rig = _bag_with_joint_values(tmp_path / "nan", bad)
    code, _, err = run_cli("bag", "sweeps", tmp_path / "nan", "--rig", rig, "--out", tmp_path / "o")
    assert code == 2 and "topic /joints: angle nan in message 4" in one_error_line(err)
    back = list(10.0 + 0.1 * np.arange(12))
    back[6] = 9.0
    rig = _bag_with_joint_values(tmp_path / "back", angles, header_times=back)
    rig.write_text(rig.read_text().replace('stamp = "receive"', 'stamp = "header"'))
    code, _, err = run_cli(
        "bag", "sweeps", tmp_path / "back", "--rig", rig, "--out", tmp_path / "o"
    )
    assert code == 2 and "stamps go back in time at message 6" in one_error_line(err)
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_self_calibration_finds_the_zero_and_the_latency(simbag, tmp_path):
    """The simulated bag's rig with the tilt zero 1 deg off and the latency unknown: the
    fitted rig has the zero back within 0.1 deg and the latency within a scan period / 10,
    and the two half-nods then agree on the floor."""
    text = (simbag / "rig.toml").read_text()
    wrong = text.replace(
        'field = "tilt"\nunit = "rad"',
        f'field = "tilt"\nunit = "rad"\nzero = {float(np.radians(1.0))!r}',
    ).replace("latency = 0.15", 'latency = "auto"')
    assert wrong != text
    rig = tmp_path / "wrong.toml"
    rig.write_text(wrong)
    fitted = tmp_path / "fitted.toml"
    code, out, err = run_cli("bag", "calibrate", simbag, "--rig", rig, "--out", fitted)
    assert code == 0, err
    back = read_rig(fitted)
    tilt = [j for j in back.joints if j.name == "tilt"][0]
    assert abs(np.degrees(tilt.zero)) < 0.1, tilt.zero
    period = json.loads((simbag / "simulation.json").read_text())["scan_period"]
    assert abs(back.timing.latency - LATENCY) <= period / 10
    assert "floor heights std, after" in out
    # the report describes the sweeps that the fitted rig makes: bag sweeps with it, measured
    # as the report measures (the floor within 1.5 m, per half-nod), says the same
    from drivable.bag.calibrate import self_calibrate
    from drivable.bag.pipeline import write_bag_sweeps
    from drivable.bag.sweeps import floor_height
    from drivable.sweep import assemble

    _, report = self_calibrate(simbag, read_rig(rig))
    sweeps, _ = write_bag_sweeps(simbag, back, tmp_path / "sweeps")
    heights = []
    for sweep in sweeps:
        pts = assemble(sweep).points
        heights.append(floor_height(pts[np.hypot(pts[:, 0], pts[:, 1]) < 1.5])[0])
    assert 1000 * np.std(heights) == pytest.approx(report.after.heights_std_mm, abs=0.2)


def _zero_off(rig_text: str, degrees: float) -> str:
    out = rig_text.replace(
        'field = "tilt"\nunit = "rad"',
        f'field = "tilt"\nunit = "rad"\nzero = {float(np.radians(degrees))!r}',
    )
    assert out != rig_text
    return out


@pytest.mark.slow
def test_self_calibration_holds_out_half_the_log_and_carries_over(tmp_path):
    """Two nods (four half-nods) with the tilt zero 1 deg off and the latency unknown: the
    held-out check runs (each half fitted, the other measured), the zero and the latency come
    back, and the floor held out spreads at most 1.5 x what the log itself shows; the axis
    height, which a flat floor cannot tell apart, is kept as the rig says."""
    bag = tmp_path / "two_nods"
    write_simulated_bag(bag, "stepfield", seed=3, latency=LATENCY, nods=2)
    rig = tmp_path / "wrong.toml"
    rig.write_text(
        _zero_off((bag / "rig.toml").read_text(), 1.0).replace("latency = 0.15", 'latency = "auto"')
    )
    fitted = tmp_path / "fitted.toml"
    code, out, err = run_cli("bag", "calibrate", bag, "--rig", rig, "--out", fitted)
    assert code == 0, err
    assert "the fit carries over" in out and "floor heights std, held out" in out
    back = read_rig(fitted)
    tilt = [j for j in back.joints if j.name == "tilt"][0]
    assert abs(np.degrees(tilt.zero)) < 0.15, np.degrees(tilt.zero)
    assert abs(back.timing.latency - LATENCY) <= 0.1 / 10
    assert tilt.offset == read_rig(rig).joints[-1].offset  # the axis height kept
    from drivable.bag.calibrate import CARRY_OVER, self_calibrate

    _, report = self_calibrate(bag, read_rig(rig))
    assert report.held_out is not None and report.carries_over
    assert report.held_out.heights_std_mm <= CARRY_OVER * report.after.heights_std_mm
    assert report.held_out.objective < report.held_out_unfitted.objective


@pytest.mark.slow
def test_self_calibration_refuses_a_fit_that_does_not_carry_over(tmp_path):
    """A latency that grows from 0 to 0.3 s over the log (a buffer filling), the rig
    holding its mean: each half's latency is wrong for the other half, worse than the rig's.
    The command refuses in one line, exit 2, and writes nothing."""
    bag = tmp_path / "drifting"
    write_simulated_bag(bag, "stepfield", seed=3, latency=LATENCY, nods=2, latency_drift=0.3)
    rig = tmp_path / "rig.toml"
    rig.write_text(_zero_off((bag / "rig.toml").read_text(), 1.0))
    fitted = tmp_path / "fitted.toml"
    code, _, err = run_cli("bag", "calibrate", bag, "--rig", rig, "--out", fitted)
    line = one_error_line(err)
    assert code == 2 and "does not carry over to the half of the log it did not see" in line
    assert "nothing written" in line and not fitted.exists()


def test_floor_height_does_not_follow_the_lowest_point():
    """The floor's bins are whole 2 cm, not counted from the lowest point: one stray point
    below the floor, moved over 3 cm, moves neither the floor's height nor its spread (a
    floor with a step 5.5 cm above it, whose points the window could catch)."""
    from drivable.bag.sweeps import floor_height

    rng = np.random.default_rng(4)
    n = 4000
    xy = rng.uniform(-1.5, 1.5, (n, 2))
    z = np.where(
        rng.random(n) < 0.75,
        -0.50 + 0.006 * rng.standard_normal(n),
        -0.445 + 0.006 * rng.standard_normal(n),
    )
    found = np.array(
        [
            floor_height(np.vstack([np.column_stack([xy, z]), [[0.5, 0.5, low]]]))[:2]
            for low in np.linspace(-2.0, -2.03, 16)
        ]
    )
    assert np.ptp(found[:, 0]) < 1e-4 and np.ptp(found[:, 1]) < 1e-4
    assert found[0, 0] == pytest.approx(-0.50, abs=0.002)


def test_ros1_bag(tmp_path):
    """A ROS 1 .bag (rosbags' own writer, the Noetic type store): the same sweeps."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    types = ts.types
    path = tmp_path / "nod.bag"
    angles = np.radians(np.concatenate([np.linspace(0, 20, 12), np.linspace(20, 0, 12)[1:]]))
    with Writer(path) as bag:
        sc = bag.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        jc = bag.add_connection("/tilt", "std_msgs/msg/Float64", typestore=ts)
        for k, a in enumerate(angles):
            t = 5.0 + 0.1 * k
            stamp = types["builtin_interfaces/msg/Time"](
                sec=int(t), nanosec=int(round(t % 1 * 1e9))
            )
            bag.write(
                jc,
                int(t * 1e9),
                ts.serialize_ros1(types["std_msgs/msg/Float64"](data=a), "std_msgs/msg/Float64"),
            )
            scan = types["sensor_msgs/msg/LaserScan"](
                header=types["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="laser"),
                angle_min=-0.3,
                angle_max=0.3,
                angle_increment=0.1,
                time_increment=1e-4,
                scan_time=0.1,
                range_min=0.02,
                range_max=5.0,
                ranges=np.linspace(1.0, 2.0, 7).astype(np.float32),
                intensities=np.zeros(0, np.float32),
            )
            bag.write(sc, int(t * 1e9), ts.serialize_ros1(scan, "sensor_msgs/msg/LaserScan"))
    rig = tmp_path / "rig.toml"
    rig.write_text(
        'scan_topic = "/scan"\n[[joints]]\nname = "tilt"\naxis = "y"\ntopic = "/tilt"\n'
        "[sweeps]\nmin_scans = 5\nmin_span_deg = 1\n"
    )
    code, out, err = run_cli("bag", "info", path)
    assert code == 0 and "/tilt" in out, err
    sweeps, report = sweeps_from_bag(path, read_rig(rig))
    assert len(sweeps) == 2 and sweeps[0].shape[1] == 7
    np.testing.assert_allclose(sweeps[0].ranges[0], np.linspace(1.0, 2.0, 7), rtol=1e-6)
    # beam 0 of scan 3 at the sample's own time: exactly the recorded angle
    first = report.half_nods[0][0]
    np.testing.assert_allclose(sweeps[0].joints[3 - first, 0, 0], angles[3], atol=1e-12)


def test_imu_levels_a_pitched_robot_and_odometry_places_the_map(tmp_path):
    """A robot standing pitched by 25 deg, recorded with its IMU and its odometry pose: the
    sweeps carry gravity and are levelled (the floor drivable, not a 25 deg slope), and the
    fused map and /tf put the robot where the odometry says."""
    bag = tmp_path / "pitched"
    pose = (2.0, -1.0, 0.5)
    write_simulated_bag(bag, "floor", seed=3, latency=0.0, pitch_deg=-25.0, pose=pose, imu=True)
    rig = read_rig(bag / "rig.toml")
    assert [j.name for j in rig.joints] == ["roll", "tilt"]  # the robot knows no body joint
    sweeps, report = sweeps_from_bag(bag, rig)
    meta = json.loads((bag / "simulation.json").read_text())
    np.testing.assert_allclose(sweeps[0].gravity, meta["gravity"], atol=1e-9)
    np.testing.assert_allclose(report.poses, [pose, pose], atol=1e-9)
    truth = read_truth(bag / "sweep.truth.npz")
    first, last = report.half_nods[0]
    near = np.hypot(truth.points[..., 0], truth.points[..., 1])[first : last + 1] <= 3.5
    labels = truth.labels[first : last + 1]
    level = reading_scores(classify(sweeps[0]).point_labels, labels, near)
    from dataclasses import replace

    tilted = reading_scores(classify(replace(sweeps[0], gravity=None)).point_labels, labels, near)
    assert level["drivable"]["f1"] > 0.99 and tilted["drivable"]["recall"] < 0.3
    out = tmp_path / "out"
    code, _, err = run_cli(
        "classify", bag, "--rig", bag / "rig.toml", "--out", out, "--no-pictures"
    )
    assert code == 0, err
    from drivable.grid import GridSpec

    with np.load(out / "map" / "grid.npz") as g:
        spec = GridSpec(tuple(g["origin"]), float(g["resolution"]), g["labels"].shape)
        ahead = [(2.0, 0.0), (2.5, 0.5), (3.0, -0.5)]  # robot frame: floor it sees
        c, sn = np.cos(pose[2]), np.sin(pose[2])
        world = [(pose[0] + c * u - sn * v, pose[1] + sn * u + c * v) for u, v in ahead]
        under = spec.lookup(g["labels"], np.array(world))
        behind = spec.lookup(g["labels"], np.array([(pose[0] - 2 * c, pose[1] - 2 * sn)]))
    assert under.tolist() == [Label.DRIVABLE] * 3  # the floor ahead, where the pose puts it
    assert behind.tolist() == [Label.UNKNOWN]  # behind the robot: never seen
    from rosbags.highlevel import AnyReader

    with AnyReader([out / "results"]) as reader:
        moves = [
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages()
            if c.topic == "/tf"
        ]
    t = moves[0].transforms[0]
    assert (t.header.frame_id, t.child_frame_id) == ("odom", "base_link")
    assert (t.transform.translation.x, t.transform.translation.y) == pose[:2]
    assert 2 * np.arctan2(t.transform.rotation.z, t.transform.rotation.w) == pytest.approx(0.5)


def test_truncated_db3_and_joints_outside_the_scans(tmp_path):
    angles = np.radians(np.linspace(0, 20, 12))
    rig = _bag_with_joint_values(tmp_path / "b", angles)
    db3 = next((tmp_path / "b").glob("*.db3"))
    data = db3.read_bytes()
    db3.write_bytes(data[: len(data) // 2])
    code, _, err = run_cli("bag", "sweeps", tmp_path / "b", "--rig", rig, "--out", tmp_path / "o")
    assert code == 2 and str(tmp_path / "b") in one_error_line(err)
    # a joint topic whose samples all come after the scans: nothing to interpolate from
    late = _bag_with_joint_values(tmp_path / "late", angles)
    late.write_text(late.read_text().replace("latency = 0.01", "latency = 3.0"))
    code, _, err = run_cli(
        "bag", "sweeps", tmp_path / "late", "--rig", late, "--out", tmp_path / "o"
    )
    assert code == 2 and "no scan lies within the joint topics' time span" in one_error_line(err)
    assert not (tmp_path / "o").exists()

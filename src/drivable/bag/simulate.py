"""Simulated bags as known answers: a nod up and back down over a simulated scene, written
as a ROS 2 bag (``sensor_msgs/LaserScan`` + ``sensor_msgs/JointState`` + ``tf_static``, and
optionally ``sensor_msgs/Imu`` and ``nav_msgs/Odometry``) with the scans reaching the bag
``latency`` seconds after they were taken. The true latency, the mount and a matching rig
file lie beside the bag's storage, with the sweep itself.

``pitch_deg`` pitches the robot (standing on a slope): the simulator casts the rays through
an extra outer joint at that fixed angle, which the robot does not know of; its rig is the
plain roll-tilt mount, and the IMU measures gravity in the pitched body frame.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry import Joint, Mount, axis_rotation, roll_tilt_mount
from ..hardware import ROBOT_SENSOR_HEIGHT, ROLL_SERVO, TILT_SERVO
from ..sim import build_scene, simulate_sweep, write_truth
from ..sweep import Sweep, write_sweep
from . import require_rosbags
from .results import qos, ros_time, typestore

SCAN_PERIOD = 0.1  # s, the URG-04LX at 600 rpm
BEAM_TIME = 1e-6  # s per beam: the servo stands still while a scan is taken
GRAVITY = 9.80665
IDEAL = {
    "deadband_ticks": 0.0,
    "settle_bias_deg": 0.0,
    "settle_std_deg": 0.0,
    "jitter_std_deg": 0.0,
}


def nod_plan(n_up: int = 86, lo: float = 0.0, hi: float = 44.0, nods: int = 1) -> np.ndarray:
    """Tilt ``lo`` -> ``hi`` and back (deg), roll 0, ``nods`` times: two half-nods each."""
    up = np.linspace(lo, hi, n_up)
    one = np.concatenate([up, up[::-1][1:]])
    tilt = np.concatenate([one] + [one[1:]] * (nods - 1))
    return np.stack([np.zeros(tilt.size), tilt], axis=1)


def _rig_text(mount: Mount, height: float, latency: float, imu: bool, odometry: bool) -> str:
    lines = [
        "# the rig of a bag written by `drivable simulate scene SCENE --bag`",
        'scan_topic = "/scan"',
        f"sensor_height = {height!r}",
        'name = "simulated"',
    ]
    if imu:
        lines.append('imu_topic = "/imu"')
    if odometry:
        lines.append('odometry_topic = "/odom"')
    for j in mount.joints:
        lines += [
            "",
            "[[joints]]",
            f'name = "{j.name}"',
            f'axis = "{j.axis}"',
            f"offset = [{', '.join(repr(float(v)) for v in j.offset)}]",
            'topic = "/joint_states"',
            f'field = "{j.name}"',
            'unit = "rad"',
        ]
    lines += ["", "[timing]", 'stamp = "receive"', f"latency = {latency!r}"]
    return "\n".join(lines) + "\n"


def write_simulated_bag(
    out: Path,
    scene: str,
    *,
    seed: int = 0,
    latency: float = 0.05,
    sensor_height: float = ROBOT_SENSOR_HEIGHT,
    storage: str = "mcap",
    pitch_deg: float = 0.0,
    pose=None,
    imu: bool = False,
    nods: int = 1,
    latency_drift: float = 0.0,
) -> dict:
    """Write the bag folder ``out``; returns what it holds (the truth of the simulation).

    ``pose`` ``(x, y, yaw)``: the robot's odometry pose (published on ``/odom``); ``imu``:
    publish the accelerometer (``/imu``), gravity in the laser-at-rest frame. ``nods``:
    how many times the laser nods up and back down. ``latency_drift`` (s): the latency grows
    by this much from the first scan to the last (a buffer that fills), ``latency`` its mean;
    the rig file says the mean."""
    require_rosbags(out)
    import shutil
    import tempfile

    from ..io._atomic import cannot_write

    out = Path(out)
    if out.exists():
        raise InputError(out, "exists; a bag is written into a new folder")
    # written whole beside it, then renamed: a full disk leaves no truncated bag behind
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        prefix = f".{out.name[:200]}."  # room for the random part in a 255-character name
        staging = Path(tempfile.mkdtemp(prefix=prefix, suffix=".tmp", dir=out.parent))
    except OSError as exc:
        raise cannot_write(out, exc) from None
    try:
        meta = _write_bag_folder(
            staging / out.name, scene, seed=seed, latency=latency,
            sensor_height=sensor_height, storage=storage, pitch_deg=pitch_deg, pose=pose,
            imu=imu, nods=nods, latency_drift=latency_drift,
        )  # fmt: skip
        os.replace(staging / out.name, out)
    except OSError as exc:
        raise cannot_write(out, exc) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return meta


def _write_bag_folder(
    out: Path, scene: str, *, seed, latency, sensor_height, storage, pitch_deg, pose, imu, nods,
    latency_drift,
) -> dict:  # fmt: skip
    """:func:`write_simulated_bag`'s folder, written at ``out`` (a new path)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    plan = nod_plan(nods=nods)
    servos = [ROLL_SERVO.model_copy(update=IDEAL), TILT_SERVO.model_copy(update=IDEAL)]
    mount = roll_tilt_mount(sensor_height=sensor_height)
    world_mount = mount
    if pitch_deg:
        body = TILT_SERVO.model_copy(update={**IDEAL, "offset_ticks": 4000.0})
        servos.insert(0, body)
        world_mount = Mount(
            (Joint("body", "y", (0.0, 0.0, 0.0)), *mount.joints), sensor_height, "pitched"
        )
        plan = np.column_stack([np.full(plan.shape[0], pitch_deg), plan])
    seen, truth = simulate_sweep(
        build_scene(scene, seed),
        plan=plan,
        mount=world_mount,
        servos=tuple(servos),
        seed=seed,
        sensor_height=sensor_height,
    )
    true_joints = truth.true_joints[:, -2:]  # what the robot's own joints read: roll, tilt
    body_angle = float(truth.true_joints[0, 0]) if pitch_deg else 0.0
    # gravity in the robot's frame: the world's down seen from the pitched body, R^T (0, 0, -1)
    down = axis_rotation("y", body_angle).T @ np.array([0.0, 0.0, -1.0])
    sweep = Sweep(
        seen.ranges,
        seen.angle_min,
        seen.angle_increment,
        mount,
        true_joints,
        range_min=seen.range_min,
        range_max=seen.range_max,
        stamps=seen.stamps,
        source=seen.source,
        gravity=down if pitch_deg else None,
    )
    ts = typestore()
    types = ts.types
    n_scans, n_beams = sweep.shape
    stamps = np.arange(n_scans) * SCAN_PERIOD + 100.0  # s since the bag's clock started
    names = [j.name for j in mount.joints]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    header = types["std_msgs/msg/Header"]
    vec = types["geometry_msgs/msg/Vector3"]
    quat = types["geometry_msgs/msg/Quaternion"]
    events = []
    with Writer(out, version=8, storage_plugin=plugin) as bag:

        def topic(name, msgtype, latched=False):
            return bag.add_connection(
                name, msgtype, typestore=ts, offered_qos_profiles=[qos(latched=latched)]
            )

        scan_c = topic("/scan", "sensor_msgs/msg/LaserScan")
        joint_c = topic("/joint_states", "sensor_msgs/msg/JointState")
        tf_c = topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
        imu_c = topic("/imu", "sensor_msgs/msg/Imu") if imu else None
        odom_c = topic("/odom", "nav_msgs/msg/Odometry") if pose is not None else None
        tf = types["geometry_msgs/msg/TransformStamped"](
            header=header(stamp=ros_time(ts, stamps[0]), frame_id="base_link"),
            child_frame_id="laser",
            transform=types["geometry_msgs/msg/Transform"](
                translation=vec(x=0.0, y=0.0, z=sensor_height),
                rotation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        )
        events.append(
            (
                stamps[0],
                0,
                tf_c,
                ts.serialize_cdr(
                    types["tf2_msgs/msg/TFMessage"](transforms=[tf]), "tf2_msgs/msg/TFMessage"
                ),
            )
        )
        late = latency + latency_drift * (np.linspace(0.0, 1.0, n_scans) - 0.5)
        for k in range(n_scans):
            t = stamps[k]
            msg = types["sensor_msgs/msg/LaserScan"](
                header=header(stamp=ros_time(ts, t), frame_id="laser"),
                angle_min=float(sweep.angle_min),
                angle_max=float(sweep.angle_min + sweep.angle_increment * (n_beams - 1)),
                angle_increment=float(sweep.angle_increment),
                time_increment=BEAM_TIME,
                scan_time=SCAN_PERIOD,
                range_min=float(sweep.range_min),
                range_max=float(sweep.range_max),
                ranges=np.asarray(sweep.ranges[k], np.float32),
                intensities=np.zeros(0, np.float32),
            )
            events.append(
                (t + late[k], 1, scan_c, ts.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
            )
            # the servo holds still while the scan is taken: a sample at its first and last beam
            for tj in (t, t + BEAM_TIME * (n_beams - 1)):
                js = types["sensor_msgs/msg/JointState"](
                    header=header(stamp=ros_time(ts, tj), frame_id=""),
                    name=names,
                    position=np.asarray(true_joints[k], np.float64),
                    velocity=np.zeros(0),
                    effort=np.zeros(0),
                )
                events.append((tj, 0, joint_c, ts.serialize_cdr(js, "sensor_msgs/msg/JointState")))
            if imu:
                acc = -GRAVITY * down  # at rest an accelerometer reads +g upward
                m = types["sensor_msgs/msg/Imu"](
                    header=header(stamp=ros_time(ts, t), frame_id="laser"),
                    orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
                    orientation_covariance=np.full(9, -1.0),
                    angular_velocity=vec(x=0.0, y=0.0, z=0.0),
                    angular_velocity_covariance=np.zeros(9),
                    linear_acceleration=vec(x=float(acc[0]), y=float(acc[1]), z=float(acc[2])),
                    linear_acceleration_covariance=np.zeros(9),
                )
                events.append((t, 0, imu_c, ts.serialize_cdr(m, "sensor_msgs/msg/Imu")))
            if pose is not None:
                x, y, yaw = pose
                cov = np.zeros(36)
                point = types["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0)
                p = types["geometry_msgs/msg/Pose"](
                    position=point,
                    orientation=quat(
                        x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2))
                    ),
                )
                twist = types["geometry_msgs/msg/Twist"](
                    linear=vec(x=0.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)
                )
                m = types["nav_msgs/msg/Odometry"](
                    header=header(stamp=ros_time(ts, t), frame_id="odom"),
                    child_frame_id="base_link",
                    pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=cov),
                    twist=types["geometry_msgs/msg/TwistWithCovariance"](
                        twist=twist, covariance=cov
                    ),
                )
                events.append((t, 0, odom_c, ts.serialize_cdr(m, "nav_msgs/msg/Odometry")))
        for t, _, conn, raw in sorted(events, key=lambda e: (e[0], e[1])):
            bag.write(conn, int(round(t * 1e9)), raw)
    (out / "rig.toml").write_text(_rig_text(mount, sensor_height, latency, imu, pose is not None))
    write_sweep(out / "sweep.npz", sweep)
    write_truth(out / "sweep.truth.npz", truth)
    meta = {
        "scene": scene,
        "seed": seed,
        "latency": latency,
        "latency_drift": latency_drift,
        "nods": nods,
        "sensor_height": sensor_height,
        "scan_period": SCAN_PERIOD,
        "beam_time": BEAM_TIME,
        "scans": n_scans,
        "pitch_deg": pitch_deg,
        "pose": None if pose is None else list(pose),
        "gravity": down.tolist(),
        "mount": json.loads(sweep.mount.to_json()),
    }
    (out / "simulation.json").write_text(json.dumps(meta, indent=2) + "\n")
    return meta

"""Simulated bags as known answers: a nod up and back down over a simulated scene, written
as a ROS 2 bag (``sensor_msgs/LaserScan`` + ``sensor_msgs/JointState`` + ``tf_static``) with
the scans reaching the bag ``latency`` seconds after they were taken. The true latency, the
mount and a matching rig file lie beside the bag's storage, with the sweep itself."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..sim import build_scene, simulate_sweep, write_truth
from ..sim.servo import ROLL_SERVO, TILT_SERVO
from ..sweep import write_sweep
from . import require_rosbags
from .results import qos, ros_time, typestore

SCAN_PERIOD = 0.1  # s, the URG-04LX at 600 rpm
BEAM_TIME = 1e-6  # s per beam: the servo stands still while a scan is taken
RIG_TEMPLATE = """# the rig of a bag written by `drivable simulate scene SCENE --bag`
scan_topic = "/scan"
sensor_height = {height}
name = "roll-tilt"

[[joints]]
name = "roll"
axis = "x"
offset = [0.0, 0.0, {roll}]
topic = "/joint_states"
field = "roll"
unit = "rad"

[[joints]]
name = "tilt"
axis = "y"
offset = [0.0, 0.0, {tilt}]
topic = "/joint_states"
field = "tilt"
unit = "rad"

[timing]
stamp = "receive"
latency = {latency}
"""


def nod_plan(n_up: int = 86, lo: float = 0.0, hi: float = 44.0) -> np.ndarray:
    """Tilt ``lo`` -> ``hi`` and back (deg), roll 0: two half-nods."""
    up = np.linspace(lo, hi, n_up)
    tilt = np.concatenate([up, up[::-1][1:]])
    return np.stack([np.zeros(tilt.size), tilt], axis=1)


def write_simulated_bag(
    out: Path,
    scene: str,
    *,
    seed: int = 0,
    latency: float = 0.05,
    sensor_height: float = 0.45,
    storage: str = "mcap",
) -> dict:
    """Write the bag folder ``out``; returns what it holds (the truth of the simulation)."""
    require_rosbags(out)
    from rosbags.rosbag2 import StoragePlugin, Writer

    out = Path(out)
    if out.exists():
        raise InputError(out, "exists; a bag is written into a new folder")
    ideal = {
        "deadband_ticks": 0.0,
        "settle_bias_deg": 0.0,
        "settle_std_deg": 0.0,
        "jitter_std_deg": 0.0,
    }
    servos = (ROLL_SERVO.model_copy(update=ideal), TILT_SERVO.model_copy(update=ideal))
    sweep, truth = simulate_sweep(
        build_scene(scene, seed),
        plan=nod_plan(),
        servos=servos,
        seed=seed,
        sensor_height=sensor_height,
    )
    ts = typestore()
    types = ts.types
    n_scans, n_beams = sweep.shape
    stamps = np.arange(n_scans) * SCAN_PERIOD + 100.0  # s since the bag's clock started
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(out, version=8, storage_plugin=plugin) as bag:
        scan_c = bag.add_connection(
            "/scan", "sensor_msgs/msg/LaserScan", typestore=ts, offered_qos_profiles=[qos()]
        )
        joint_c = bag.add_connection(
            "/joint_states",
            "sensor_msgs/msg/JointState",
            typestore=ts,
            offered_qos_profiles=[qos()],
        )
        tf_c = bag.add_connection(
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            typestore=ts,
            offered_qos_profiles=[qos(latched=True)],
        )
        header = types["std_msgs/msg/Header"]
        transform = _static_tf(ts, stamps[0], sensor_height)
        bag.write(tf_c, int(stamps[0] * 1e9), ts.serialize_cdr(transform, "tf2_msgs/msg/TFMessage"))
        events = []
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
                (t + latency, 1, scan_c, ts.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
            )
            # the servo holds still while the scan is taken: a sample at its first and last beam
            for tj in (t, t + BEAM_TIME * (n_beams - 1)):
                js = types["sensor_msgs/msg/JointState"](
                    header=header(stamp=ros_time(ts, tj), frame_id=""),
                    name=["roll", "tilt"],
                    position=np.asarray(truth.true_joints[k], np.float64),
                    velocity=np.zeros(0),
                    effort=np.zeros(0),
                )
                events.append((tj, 0, joint_c, ts.serialize_cdr(js, "sensor_msgs/msg/JointState")))
        for t, _, conn, raw in sorted(events, key=lambda e: (e[0], e[1])):
            bag.write(conn, int(round(t * 1e9)), raw)
    offsets = {j.name: j.offset[2] for j in sweep.mount.joints}
    (out / "rig.toml").write_text(
        RIG_TEMPLATE.format(
            height=sensor_height, roll=offsets["roll"], tilt=offsets["tilt"], latency=latency
        )
    )
    write_sweep(out / "sweep.npz", sweep.with_joints(truth.true_joints))
    write_truth(out / "sweep.truth.npz", truth)
    meta = {
        "scene": scene,
        "seed": seed,
        "latency": latency,
        "sensor_height": sensor_height,
        "scan_period": SCAN_PERIOD,
        "beam_time": BEAM_TIME,
        "scans": n_scans,
        "mount": json.loads(sweep.mount.to_json()),
    }
    (out / "simulation.json").write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def _static_tf(ts, t: float, height: float):
    types = ts.types
    header = types["std_msgs/msg/Header"]
    vec = types["geometry_msgs/msg/Vector3"]
    quat = types["geometry_msgs/msg/Quaternion"]
    tf = types["geometry_msgs/msg/TransformStamped"](
        header=header(stamp=ros_time(ts, t), frame_id="base_link"),
        child_frame_id="laser",
        transform=types["geometry_msgs/msg/Transform"](
            translation=vec(x=0.0, y=0.0, z=height), rotation=quat(x=0.0, y=0.0, z=0.0, w=1.0)
        ),
    )
    return types["tf2_msgs/msg/TFMessage"](transforms=[tf])

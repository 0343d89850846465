"""Every robot-file key as a ROS 2 parameter of drivable's node, under the file's own name
(``scan.plan``, ``laser.port``, ``robot.sensor_height``, ``ros2.cloud``; issue #44), declared
from the same :class:`~drivable.runtime.config.RobotFile` models that document the file:
their description, range and where the default comes from, at the value the run uses
(the robot file's, or ``drivable run``'s options).

They describe the robot, which is built before its first sweep, so they are read-only
while it runs: ``ros2 param set`` is refused with the reason. ``-p scan.plan:=roll`` and
``--params-file`` set them at start: drivable reads them before it opens its devices
(:func:`start_parameters`), checked by the models; a value they refuse is one line. The
keys that say what the run is (``laser.simulate``, ``ros2.node``, ``ros2.subscribe``,
``ros2.publish``) and where it writes (``output.dir``, ``foxglove.record``,
``foxglove.replace``) are shown, and cannot be set so: the folder is checked and locked
before the node exists. A key with no value (``laser.port`` of a simulated head,
``scan.scans`` left to the plan) is declared with its type and no value. The lists
(``servo.calibration``, ``laser.drive``, ``laser.robot_tilt``) and ``classify.config`` (a
file the settings were read from: they are the ``classify.SECTION.KEY`` parameters, see
:mod:`~drivable.runtime.ros2_params`) are not parameters."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

from pydantic import ValidationError

from ..config import validation_message
from ..errors import InputError
from .config import RobotFile
from .ros2_params import _bounds
from .spec import RobotSpec, Ros2Names

# file key -> the RobotSpec field it sets (robot_spec's mapping, one to one)
SPEC_FIELDS = {
    "laser.port": "laser_port",
    "laser.simulate": "simulate",
    "laser.baudrate": "baudrate",
    "laser.timeout": "timeout",
    "laser.turn_s": "laser_turn",
    "laser.seed": "seed",
    "laser.device_timeout": "device_timeout",
    "odometry.port": "odometry_port",
    "servo.roll": "roll_servo",
    "scan.plan": "plan",
    "scan.scans": "scans",
    "scan.levelling": "levelling",
    "scan.nod": "nod",
    "attitude.source": "attitude",
    "robot.sensor_height": "sensor_height",
    "classify.method": "method",
    "map.resolution": "resolution",
    "map.decay_s": "map_decay_s",
    "output.dir": "out",
    "output.sweeps": "sweeps",
    "output.save_every": "save_every",
    "output.keep_sweeps": "keep_sweeps",
    "ros2.publish": "dds",
    "ros2.subscribe": "ros2_in",
    "ros2.node": "ros2_node",
    "view.port": "view_port",
    "foxglove.port": "foxglove_port",
    "foxglove.record": "record",
    "foxglove.replace": "replace_record",
}
# 0 in the file is None in the spec: until stopped, every sweep file kept
ZERO_IS_NONE = ("output.sweeps", "output.keep_sweeps")
# what the run is and where it writes: shown, not set (see the module's text)
FIXED = (
    "laser.simulate",
    "ros2.publish",
    "ros2.subscribe",
    "ros2.node",
    "output.dir",
    "foxglove.record",
    "foxglove.replace",
)
NOT_PARAMETERS = ("classify.config", "classify.profile")
# what the running robot takes from a set while it runs (the map's update)
LIVE = ("map.decay_s",)


def _scalar_type(annotation):
    """bool, int, float or str for a field of one of those (or of one or None, or a
    Literal of strings); None for the rest (lists, tuples)."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)] or [annotation]
    if typing.get_origin(annotation) is typing.Literal:
        return str
    if len(args) != 1:
        return None
    (kind,) = args
    if typing.get_origin(kind) is typing.Literal:
        return str
    return kind if kind in (bool, int, float, str) else None


def spec_values(spec: RobotSpec) -> dict:
    """The robot-file keys' values a run with ``spec`` has (None: no value)."""
    out = {}
    for key, name in SPEC_FIELDS.items():
        value = getattr(spec, name)
        if key in ZERO_IS_NONE and value is None:
            value = 0
        out[key] = str(value) if isinstance(value, Path) else value
    port = spec.servo_port
    kind = "drivable"
    if port is not None and port.endswith(":maestro"):
        port, kind = port[: -len(":maestro")], "maestro"
    out["servo.port"], out["servo.kind"] = port, kind
    for f in dataclasses.fields(Ros2Names):
        out[f"ros2.{f.name}"] = getattr(spec.ros2, f.name)
    return out


def robot_parameter_table(spec: RobotSpec) -> list[tuple]:
    """``(name, type, value, description, (lo, hi))`` for each robot-file key that is a
    parameter, in the file's order; ``value`` None where the key has none."""
    values = spec_values(spec)
    rows = []
    for section, sf in RobotFile.model_fields.items():
        model = sf.annotation
        for key, f in model.model_fields.items():
            name = f"{section}.{key}"
            kind = _scalar_type(f.annotation)
            if name in NOT_PARAMETERS or kind is None or name not in values:
                continue
            value = values[name]
            if value is not None and not isinstance(value, kind):
                value = kind(value)
            extra = f.json_schema_extra or {}
            text = f.description or key
            if name in FIXED:
                text += " (what the run is: shown, not set)"
            elif name in LIVE:
                text += " (ros2 param set applies it while running)"
            else:
                text += " (set at start by -p or --params-file, fixed while running)"
            if extra.get("provenance"):
                text += f" (default: {extra['provenance']})"
            rows.append((name, kind, value, text, _bounds(f)))
    return rows


def with_robot_parameters(spec: RobotSpec, changes: dict) -> RobotSpec:
    """``spec`` with the robot-file keys ``changes`` (``{"scan.plan": "roll"}``) over it,
    each checked by its section's model; ValueError with the model's one-line reason, or
    naming a key that cannot be set so."""
    values = spec_values(spec)
    sections: dict[str, dict] = {}
    for name, value in changes.items():
        section, _, key = name.partition(".")
        if name in FIXED:
            raise ValueError(f"{name}: says what the run is; give it in the robot file or option")
        if name not in values or name in NOT_PARAMETERS:
            raise ValueError(f"{name}: not a robot-file setting")
        sections.setdefault(section, {})[key] = value
    update = {}
    for section, keys in sections.items():
        model = RobotFile.model_fields[section].annotation
        try:
            checked = model.model_validate(keys)
        except ValidationError as exc:
            raise ValueError(f"[{section}] {validation_message(exc)}") from None
        for key in keys:
            name, value = f"{section}.{key}", getattr(checked, key)
            if name in ZERO_IS_NONE and value == 0:
                value = None
            if section == "ros2":
                update.setdefault("ros2", []).append((key, value))
            elif section == "servo" and key in ("port", "kind"):
                update[f"servo.{key}"] = value
            else:
                update[SPEC_FIELDS[name]] = value
    names = update.pop("ros2", None)
    if names is not None:
        try:
            update["ros2"] = spec.ros2.with_names([(k, v) for k, v in names if v is not None])
        except ValueError as exc:
            raise ValueError(f"[ros2] {exc}") from None
    port = update.pop("servo.port", values["servo.port"])
    kind = update.pop("servo.kind", values["servo.kind"])
    if "servo.port" in changes or "servo.kind" in changes:
        suffix = ":maestro" if kind == "maestro" else ""
        update["servo_port"] = None if port is None else port + suffix
    return dataclasses.replace(spec, **update)


def declare(node, rows, live=()) -> dict:
    """Declare ``rows`` (:func:`robot_parameter_table`) on ``node``, read-only but for
    ``live``; returns each one's value after ``-p`` and ``--params-file`` (None: still
    none)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.parameter import Parameter

    types = {bool: Parameter.Type.BOOL, int: Parameter.Type.INTEGER}
    types |= {float: Parameter.Type.DOUBLE, str: Parameter.Type.STRING}
    got = {}
    for name, kind, value, text, (lo, hi) in rows:
        descriptor = ParameterDescriptor(description=text, read_only=name not in live)
        if kind is float and lo is not None and hi is not None:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
            ]
        elif kind is int and lo is not None and hi is not None:
            descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        elif lo is not None or hi is not None:
            descriptor.additional_constraints = f"from {lo} to {hi}"
        try:
            declared = node.declare_parameter(
                name, types[kind] if value is None else value, descriptor
            )
        except Exception as exc:  # an override of the wrong type, or out of its range
            raise InputError("--ros-args", f"parameter {name}: {exc}") from None
        got[name] = declared.value
    return got


def start_parameters(spec: RobotSpec, say=None) -> RobotSpec:
    """``spec`` with what ``-p`` and ``--params-file`` (``spec.ros_args``) set of the
    robot-file keys, read by a node of its own context before the robot is built (the
    devices open with the values given); ``spec`` itself where it is no ROS 2 node or
    rclpy does not import. A key that cannot be set so, or a value its model refuses: one
    line (InputError). An override for this node that names no parameter of drivable's (a
    misspelt ``scan.scan``) is said in one line through ``say``: a params file for several
    nodes may hold others' too, so it is not refused."""
    if not spec.ros2_node or not spec.ros_args:
        return spec
    from .ros2_node import NODE_NAME, rclpy_available

    if not rclpy_available():
        return spec
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    rows = robot_parameter_table(spec)
    context = rclpy.Context()
    try:
        rclpy.init(
            args=["drivable", *spec.ros_args],
            context=context,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        node = Node(NODE_NAME, context=context, start_parameter_services=False, enable_rosout=False)
    except Exception as exc:  # a bad --ros-args, an RMW that does not load
        context.try_shutdown()
        raise InputError("--ros-args", f"ROS 2 did not start ({exc})") from None
    try:
        got = declare(node, rows)
        given = set(getattr(node, "_parameter_overrides", {}))  # rclpy keeps them so
    finally:
        node.destroy_node()
        context.try_shutdown()
    unknown = sorted(given - set(got) - _classifier_names(spec) - {"use_sim_time"})
    unknown = [n for n in unknown if not n.startswith("qos_overrides.")]
    if unknown and say is not None:
        say(f"--ros-args: not drivable's parameters, ignored: {', '.join(unknown)}")
    changes = {name: got[name] for name, _, value, _, _ in rows if got[name] != value}
    if not changes:
        return spec
    try:
        return with_robot_parameters(spec, changes)
    except ValueError as exc:
        raise InputError("--ros-args", str(exc)) from None


def _classifier_names(spec: RobotSpec) -> set:
    # the classify.SECTION.KEY parameters the node declares beside the robot file's keys
    from ..config import make_config
    from .ros2_params import parameter_table

    return {row[0] for row in parameter_table(spec.config or make_config("tilting-laser"))}


class RobotParameters:
    """The robot-file keys on ``node`` at ``spec``'s values (which :func:`start_parameters`
    already took from ``-p`` and ``--params-file``): read-only, but for those of ``live``
    (``{"map.decay_s": setter}``), whose accepted ``ros2 param set`` calls the setter with
    the model's value; a refused one gets the model's one-line reason."""

    def __init__(self, node, spec: RobotSpec, live: dict | None = None):
        self.spec, self.live = spec, dict(live or {})
        declare(node, robot_parameter_table(spec), tuple(self.live))
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, parameters):
        from rcl_interfaces.msg import SetParametersResult

        changes = {p.name: p.value for p in parameters if p.name in self.live}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            spec = with_robot_parameters(self.spec, changes)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.spec = spec
        for name in changes:
            self.live[name](getattr(spec, SPEC_FIELDS[name]))
        return SetParametersResult(successful=True)


def params_yaml_rows(spec: RobotSpec) -> list[tuple[str, object, str]]:
    """``(name, value, description)`` of the robot-file keys with a value, for a params
    file (those with none are left out: a params file cannot say "none")."""
    return [(n, v, t) for n, _, v, t, _ in robot_parameter_table(spec) if v is not None]

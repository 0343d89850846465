"""The classifier's settings as ROS 2 parameters of drivable's node: every key of
:class:`~drivable.config.Config`'s sections as ``classify.<section>.<key>``
(``classify.robot.max_step``, ``classify.grid.cell_size``, ...), declared with the model's
description, its unit, its range and where its default comes from, at the value the run
starts with. ``-p classify.robot.max_step:=0.08`` and ``--params-file`` set them at start;
``ros2 param set /drivable classify.robot.max_step 0.08`` while it runs, from the next
sweep or cloud on. A value the model refuses is refused with its one-line reason as the
parameter service's answer, and nothing changes.

A key whose value is "none" (``robot.sensor_height`` unless given, the lidar profile's
``robot.height``) is declared with its type and no value: ``-p`` or a set gives it one. The
top-level ``sensor`` and ``gravity`` (three numbers or none) are not parameters: they stay
the robot file's and the command line's."""

from __future__ import annotations

import threading

from pydantic import BaseModel, ValidationError

from ..config import PROFILE_PROVENANCE, Config, validation_message
from ..errors import InputError

PREFIX = "classify"


def _bounds(field) -> tuple[float | None, float | None]:
    lo = hi = None
    for m in field.metadata:
        for attr in ("ge", "gt"):
            if getattr(m, attr, None) is not None:
                lo = getattr(m, attr)
        for attr in ("le", "lt"):
            if getattr(m, attr, None) is not None:
                hi = getattr(m, attr)
    return lo, hi


def parameter_table(config: Config) -> list[tuple[str, object, str, tuple]]:
    """``(name, value, description, (lo, hi))`` for each parameter the settings make: the
    sections' scalar keys (bool, int, float, str; ``value`` None where a key that may be
    none is), in the models' order."""
    from ..config import make_config
    from .robot_params import _scalar_type

    own = make_config(config.profile)  # the profile's values, before any file's
    rows = []
    for section in Config.model_fields:
        model = getattr(config, section)
        if not isinstance(model, BaseModel):
            continue  # profile, sensor, gravity: not a section
        for key, f in type(model).model_fields.items():
            value = getattr(model, key)
            if _scalar_type(f.annotation) is None:
                continue
            extra = f.json_schema_extra or {}
            text = f.description or key
            if value != getattr(getattr(own, section), key):
                text += " (set by the robot's settings, not the profile's)"
            elif value != f.default:
                text += f" (the {config.profile} profile: {PROFILE_PROVENANCE[config.profile]})"
            elif extra.get("provenance"):
                text += f" (source: {extra['provenance']})"
            rows.append((f"{PREFIX}.{section}.{key}", value, text, _bounds(f)))
    return rows


def with_parameters(config: Config, changes: dict) -> Config:
    """``config`` with ``changes`` (``{"classify.robot.max_step": 0.08}``) checked by the
    model; ValueError with the model's one-line reason where it refuses them."""
    data = config.model_dump()
    for name, value in changes.items():
        parts = name.split(".")
        if len(parts) != 3 or parts[0] != PREFIX or parts[1] not in data:
            raise ValueError(f"{name}: not a drivable setting")
        section = data[parts[1]]
        if not isinstance(section, dict) or parts[2] not in section:
            raise ValueError(f"{name}: not a drivable setting")
        section[parts[2]] = value
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise ValueError(validation_message(exc)) from None


class ConfigParameters:
    """The parameters on ``node``, bound to ``target`` (an object whose ``config`` attribute
    the classifier reads at each sweep): declared at ``config``'s values (``-p`` and
    ``--params-file`` over them), and each accepted change put into ``target.config``."""

    def __init__(self, node, config: Config, target):
        from rcl_interfaces.msg import (
            FloatingPointRange,
            IntegerRange,
            ParameterDescriptor,
        )

        self.node, self.target = node, target
        self.lock = threading.Lock()
        table = parameter_table(config)
        declared = {}
        for name, value, text, (lo, hi) in table:
            descriptor = ParameterDescriptor(description=text)
            if isinstance(value, float) and lo is not None and hi is not None:
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
                ]
            elif isinstance(value, int) and not isinstance(value, bool):
                if lo is not None and hi is not None:
                    descriptor.integer_range = [
                        IntegerRange(from_value=int(lo), to_value=int(hi), step=0)
                    ]
            elif lo is not None or hi is not None:
                descriptor.additional_constraints = f"from {lo} to {hi}"
            if value is None:  # typed, no value yet: -p or a set gives it one
                from rclpy.parameter import Parameter

                kinds = {float: Parameter.Type.DOUBLE, int: Parameter.Type.INTEGER}
                kinds |= {bool: Parameter.Type.BOOL, str: Parameter.Type.STRING}
                value = kinds[_kind_of(config, name)]
            try:
                declared[name] = node.declare_parameter(name, value, descriptor).value
            except Exception as exc:  # an override of the wrong type, or out of its range
                raise InputError("--ros-args", f"parameter {name}: {exc}") from None
        changed = {k: v for k, v in declared.items() if v != getattr_path(config, k)}
        try:
            self.config = with_parameters(config, changed) if changed else config
        except ValueError as exc:
            raise InputError("--ros-args", str(exc)) from None
        target.config = self.config
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, parameters):
        from rcl_interfaces.msg import SetParametersResult

        # classify.SECTION.KEY alone: the robot file's own keys (classify.method among
        # them) are read-only parameters of robot_params
        changes = {
            p.name: p.value
            for p in parameters
            if p.name.startswith(PREFIX + ".") and p.name.count(".") == 2
        }
        if not changes:
            return SetParametersResult(successful=True)
        with self.lock:
            try:
                config = with_parameters(self.config, changes)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.config = config
            self.target.config = config  # the next sweep is classified with it
        return SetParametersResult(successful=True)


def _kind_of(config: Config, name: str):
    from .robot_params import _scalar_type

    _, section, key = name.split(".")
    return _scalar_type(type(getattr(config, section)).model_fields[key].annotation)


def getattr_path(config: Config, name: str):
    _, section, key = name.split(".")
    return getattr(getattr(config, section), key)


def params_yaml(config: Config, node: str = "/drivable", spec=None) -> str:
    """A ROS 2 params file (``--params-file``) holding every parameter of
    :func:`parameter_table` at ``config``'s values, for the node ``node`` (its full name,
    as ``-r __node:=`` and ``-r __ns:=`` make it); with ``spec`` (a
    :class:`~drivable.runtime.spec.RobotSpec`) also its robot-file keys that have a value
    (:mod:`~drivable.runtime.robot_params`)."""
    import json

    tree: dict = {}
    for name, value, text, _ in parameter_table(config):
        if value is None:  # a params file cannot say "none"
            continue
        _, section, key = name.split(".")
        tree.setdefault(section, []).append((key, value, text))
    robot: dict = {}
    if spec is not None:
        from .robot_params import FIXED, params_yaml_rows

        for name, value, text in params_yaml_rows(spec):
            if name not in FIXED:  # what the run is: not set from a params file
                section, key = name.split(".")
                robot.setdefault(section, []).append((key, value, text))

    def scalar(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return repr(v)  # keeps the decimal point: a double, not an integer
        return json.dumps(v) if isinstance(v, str) else str(v)

    lines = [f"{node}:", "  ros__parameters:"]
    for section, rows in robot.items():
        if section == PREFIX:  # the robot file's [classify] beside the classifier's sections
            continue
        lines.append(f"    {section}:")
        lines += [f"      {key}: {scalar(value)}  # {text}" for key, value, text in rows]
    lines.append(f"    {PREFIX}:")
    own = robot.get(PREFIX, [])  # classify.method: the robot file's [classify]
    lines += [f"      {key}: {scalar(value)}  # {text}" for key, value, text in own]
    for section, rows in tree.items():
        lines.append(f"      {section}:")
        lines += [f"        {key}: {scalar(value)}  # {text}" for key, value, text in rows]
    return "\n".join(lines) + "\n"

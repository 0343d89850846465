"""The rig file: how a bag's topics become sweeps (TOML, checked by pydantic).

::

    scan_topic = "/scan"            # sensor_msgs/LaserScan
    [[joints]]                      # outermost first: the mount chain of the sweep format
    name = "tilt"
    axis = "y"
    offset = [0.0, 0.0, -0.04]      # the joint's axis in the laser frame at rest, metres
    topic = "/lidar_servo_angle"    # std_msgs Int32/Float32/Float64, or sensor_msgs/JointState
    field = "data"                  # for JointState: the joint's name
    unit = "deg"                    # "deg" or "rad"
    scale = -1.0                    # joint angle = scale * (value - zero)
    zero = 90.0
    [timing]
    stamp = "receive"               # "receive" (bag time) or "header" (message stamps)
    latency = "auto"                # seconds the scan lags its stamp, or "auto"
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from ..config import Model, read_toml_model, sourced
from ..geometry import Joint, Mount


@sourced(
    {
        "offset": "ours: the axis through the laser (give the mount's)",
        "field": "ours: std_msgs' data field",
        "unit": "ours: ROS' radians (REP 103)",
        "scale": "ours: the angle as recorded",
        "zero": "ours: the angle as recorded",
    }
)
class RigJoint(Model):
    name: str
    axis: Literal["x", "y", "z"]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    topic: str
    field: str = Field("data", description="'data' for std_msgs; the joint's name in a JointState")
    unit: Literal["deg", "rad"] = "rad"
    scale: float = 1.0
    zero: float = 0.0

    def angle(self, value):
        """The joint angle in radians of a recorded value: ``scale * (value - zero)``."""
        a = self.scale * (value - self.zero)
        return a * (math.pi / 180.0) if self.unit == "deg" else a


@sourced(
    {
        "stamp": "ours: the bag's receive time (every bag has it)",
        "latency": "ours: none ('auto' estimates it from the floor)",
    }
)
class RigTiming(Model):
    stamp: Literal["receive", "header"] = "receive"
    latency: float | Literal["auto"] = Field(0.0, description="seconds the scan lags its stamp")

    @field_validator("latency")
    @classmethod
    def _bounded(cls, v):
        if v != "auto" and not -5.0 <= v <= 5.0:
            raise ValueError("must be 'auto' or seconds within [-5, 5]")
        return v


@sourced(
    {
        "min_scans": "ours: chosen on the TurboSLAM bag (its half-nods have 18-40 scans)",
        "min_span_deg": "ours: chosen on the TurboSLAM bag",
        "range_max": "ours: the scans' own range_max",
        "range_min": "ours: the scans' own range_min",
    }
)
class RigSweeps(Model):
    min_scans: int = Field(10, ge=2, description="shorter half-nods are dropped")
    min_span_deg: float = Field(
        10.0, ge=0, le=360, description="half-nods that move the joint less are dropped"
    )
    range_max: float | None = Field(
        None, gt=0, description="readings beyond are invalid (default the scans' own range_max)"
    )
    range_min: float | None = Field(None, ge=0, description="readings nearer are invalid")

    @model_validator(mode="after")
    def _ordered(self):
        lo, hi = self.range_min, self.range_max
        if lo is not None and hi is not None and lo >= hi:
            raise ValueError(f"range_min {lo:g} must be below range_max {hi:g}")
        return self


@sourced(
    {
        "timing": "ours: RigTiming's defaults",
        "sweeps": "ours: RigSweeps' defaults",
        "sensor_height": "ours: none: from the floor, where found",
        "odometry_topic": "ours: none unless given",
        "imu_topic": "ours: none unless given",
        "name": "ours: a plain name",
    }
)
class Rig(Model):
    """How a bag's topics become sweeps."""

    scan_topic: str
    joints: list[RigJoint] = Field(min_length=1)
    timing: RigTiming = RigTiming()
    sweeps: RigSweeps = RigSweeps()
    sensor_height: float | None = Field(
        None, gt=0, le=100, description="laser above the floor at rest, m"
    )
    odometry_topic: str | None = Field(
        None,
        description="nav_msgs/Odometry: the robot's pose for each sweep (else it stands still)",
    )
    imu_topic: str | None = Field(
        None,
        description="sensor_msgs/Imu: gravity for each sweep, so that slopes are judged against "
        "it (the IMU's axes are those of the laser at rest)",
    )
    name: str = "rig"

    @model_validator(mode="after")
    def _distinct_joints(self):
        names = [j.name for j in self.joints]
        sources = [(j.topic, j.field) for j in self.joints]
        for k, j in enumerate(self.joints):
            if names.count(j.name) > 1:
                raise ValueError(f"two joints named {j.name!r} (each joint once)")
            first = sources.index((j.topic, j.field))
            if first < k:
                raise ValueError(
                    f"joints {names[first]!r} and {j.name!r} read the same topic {j.topic!r} "
                    f"field {j.field!r}"
                )
            if j.scale == 0:
                raise ValueError(f"joint {j.name!r}: scale 0 gives no angle")
        return self

    def mount(self) -> Mount:
        return Mount(
            tuple(Joint(j.name, j.axis, tuple(j.offset)) for j in self.joints),
            self.sensor_height,
            self.name,
        )


def read_rig(path: str | Path) -> Rig:
    """A rig file (TOML), checked; :class:`InputError` names the file and the setting."""
    return read_toml_model(Path(path), Rig, "rig")


def rig_dict(rig: Rig, latency: float) -> dict:
    """The rig as written beside the sweeps, with the latency actually used."""
    out = rig.model_dump()
    out["timing"]["latency_used"] = latency
    return out

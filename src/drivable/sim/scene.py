"""Scene primitives: oriented boxes with a truth role, and cliff edges as segments.

World frame of a scene: floor top at z = 0, the robot at the origin looking along +x.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry import axis_rotation

# What the robot can do with a surface (the truth of thesis 3.4's scenarios):
GROUND = "ground"  # top drivable (floor, reachable platform); sides obstacle
RAMP = "ramp"  # top drivable when not steeper than max_slope; sides obstacle
OBSTACLE = "obstacle"  # every face an obstacle (posts, bars, walls, boxes)
LOWER = "lower"  # ground below a drop the robot cannot reach: truth left out
GAP_FLOOR = "gap_floor"  # what the laser sees through the gaps of a slotted floor: left out
PIT = "pit"  # bottom and walls of a hole: obstacle
SLAT = "slat"  # a plank of a slotted floor: top drivable, sides inside the gaps left out
# above the robot's height (a table top): every face an obstacle, but the floor under it
# stays drivable truth: the robot passes under it (issue #45)
OVERHEAD = "overhead"
ROLES = (GROUND, RAMP, OBSTACLE, LOWER, GAP_FLOOR, PIT, SLAT, OVERHEAD)


@dataclass(frozen=True, eq=False)
class Box:
    """An oriented box: ``center`` (m), ``half`` extents (m) along its own axes, and
    ``rotation`` whose columns are those axes in the world."""

    center: np.ndarray
    half: np.ndarray
    rotation: np.ndarray
    role: str
    name: str

    @classmethod
    def aligned(cls, lo, hi, role: str, name: str, yaw: float = 0.0) -> Box:
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return cls((lo + hi) / 2, (hi - lo) / 2, axis_rotation("z", yaw), role, name)

    @property
    def radius(self) -> float:
        return float(np.linalg.norm(self.half))

    @property
    def top_slope_deg(self) -> float:
        """Slope of the face whose normal is most vertical."""
        return float(np.degrees(np.arccos(np.abs(self.rotation[2]).max())))

    def footprint_distance(self, xy: np.ndarray) -> np.ndarray:
        """xy distance from points ``[N, 2]`` to the box's footprint (0 inside). Exact for
        boxes turned about z only (all obstacles); for a pitched box (a ramp) the footprint is
        the xy bounding rectangle of its corners above the floor."""
        if abs(self.rotation[2, 2]) > 1 - 1e-12:
            local = (xy - self.center[:2]) @ self.rotation[:2, :2]
            excess = np.maximum(np.abs(local) - self.half[:2], 0.0)
            return np.hypot(excess[:, 0], excess[:, 1])
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        corners = self.center + (signs * self.half) @ self.rotation.T
        above = corners[corners[:, 2] >= -1e-9]
        lo, hi = above[:, :2].min(axis=0), above[:, :2].max(axis=0)
        excess = np.maximum(np.maximum(lo - xy, xy - hi), 0.0)
        return np.hypot(excess[:, 0], excess[:, 1])


@dataclass(frozen=True, eq=False)
class Scene:
    """A named, seeded arena: boxes and the cliff edges (segments ``[E, 2, 2]`` in world xy,
    with ``cliff_normals [E, 2]`` pointing to the near, drivable side), and how the robot
    stands: ``robot_tilt`` (roll, pitch) in degrees, pitch positive nose up, as on an
    incline (then its sweeps record gravity, as from an IMU)."""

    name: str
    description: str
    boxes: list[Box]
    cliff_edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    cliff_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    seed: int = 0
    robot_tilt: tuple[float, float] = (0.0, 0.0)

    def robot_rotation(self, yaw: float) -> np.ndarray:
        """The robot's axes in the world ``[3, 3]`` (columns), heading ``yaw`` (rad)."""
        roll, pitch = np.radians(self.robot_tilt)
        # pitch positive nose up: a negative turn about y lifts +x
        return axis_rotation("z", yaw) @ axis_rotation("y", -pitch) @ axis_rotation("x", roll)

    def __post_init__(self):
        for b in self.boxes:
            if b.role not in ROLES:
                raise ValueError(f"box {b.name}: unknown role {b.role!r}")

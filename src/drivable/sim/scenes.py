"""Named, seeded RoboCup-Rescue-like scenes built from boxes (thesis 3.4, Figs. 3.4, 3.6, 4.7).

Every scene has the robot at the origin looking along +x, the floor top at z = 0, and walls
so that the laser sees a closed arena. Sizes in metres.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..geometry import axis_rotation
from .scene import GAP_FLOOR, GROUND, LOWER, OBSTACLE, OVERHEAD, PIT, RAMP, SLAT, Box, Scene

FLOOR_THICKNESS = 0.05


def _floor(x0=-1.0, x1=5.0, y0=-4.0, y1=4.0, z=0.0, role=GROUND, name="floor") -> Box:
    return Box.aligned((x0, y0, z - FLOOR_THICKNESS), (x1, y1, z), role, name)


def _walls(x0=-1.0, x1=5.0, y0=-4.0, y1=4.0, height=0.8, z0=-1.0) -> list[Box]:
    t = 0.05
    return [
        Box.aligned((x1, y0, z0), (x1 + t, y1, height), OBSTACLE, "wall_front"),
        Box.aligned((x0 - t, y0, z0), (x0, y1, height), OBSTACLE, "wall_back"),
        Box.aligned((x0, y1, z0), (x1, y1 + t, height), OBSTACLE, "wall_left"),
        Box.aligned((x0, y0 - t, z0), (x1, y0, height), OBSTACLE, "wall_right"),
    ]


def stepfield(
    rng: np.random.Generator,
    x0: float,
    y0: float,
    nx: int = 8,
    ny: int = 8,
    post: float = 0.10,
    h_lo: float = 0.05,
    h_hi: float = 0.30,
) -> list[Box]:
    """Square posts of random heights side by side, as in thesis Fig. 3.4."""
    heights = rng.uniform(h_lo, h_hi, size=(nx, ny))
    return [
        Box.aligned(
            (x0 + i * post, y0 + j * post, 0.0),
            (x0 + (i + 1) * post, y0 + (j + 1) * post, heights[i, j]),
            OBSTACLE,
            f"post_{i}_{j}",
        )
        for i in range(nx)
        for j in range(ny)
    ]


def ramp(
    x0: float,
    y0: float,
    y1: float,
    slope_deg: float,
    length: float,
    platform: float = 0.6,
    name: str = "ramp",
) -> list[Box]:
    """A pitched slab from the floor at x0 up along +x, and the platform it leads onto.
    Their open sides are drops: see :func:`ramp_edges`."""
    a = np.radians(slope_deg)
    rise = length * np.sin(a)
    run = length * np.cos(a)
    # thick enough that its underside stays below the floor: a solid ramp, not a plank
    t = length * np.tan(a) + 0.02
    # slab centre: top face passes through (x0, 0) and (x0 + run, rise)
    rot = axis_rotation("y", -a)  # pitch up toward +x
    top_mid = np.array([x0 + run / 2, (y0 + y1) / 2, rise / 2])
    centre = top_mid - rot[:, 2] * t / 2
    slab = Box(centre, np.array([length / 2, (y1 - y0) / 2, t / 2]), rot, RAMP, name)
    boxes = [slab]
    if platform > 0:
        boxes.append(
            Box.aligned(
                (x0 + run, y0, 0.0),
                (x0 + run + platform, y1, rise),
                GROUND if slope_deg <= 45 else OBSTACLE,
                f"{name}_platform",
            )
        )
    return boxes


def ramp_edges(
    x0: float, y0: float, y1: float, slope_deg: float, length: float, platform: float = 0.6
) -> tuple[np.ndarray, np.ndarray]:
    """Drop edges of a ramp and its platform (sides and far end), with near-side normals."""
    a = np.radians(slope_deg)
    x_top = x0 + length * np.cos(a)
    x_end = x_top + platform
    # only where the drop exceeds a step: from a tenth of the ramp on
    x_from = x0 + 0.3 * length * np.cos(a)
    edges = np.array(
        [[[x_from, y0], [x_end, y0]], [[x_from, y1], [x_end, y1]], [[x_end, y0], [x_end, y1]]]
    )
    normals = np.array([[0.0, 1.0], [0.0, -1.0], [-1.0, 0.0]])
    return edges, normals


def _scene_floor(rng):
    return Scene("floor", "an empty, flat floor inside four walls", [_floor(), *_walls()])


def _scene_stepfield(rng):
    return Scene(
        "stepfield",
        "an 8 x 8 stepfield of 10 cm posts, 5-30 cm high, 1.2 m ahead",
        [_floor(), *_walls(), *stepfield(rng, 1.2, -0.4)],
    )


def _scene_ramp(slope):
    def build(rng):
        return Scene(
            f"ramp{slope}",
            f"a {slope} deg ramp 1.2 m ahead onto a platform",
            [_floor(), *_walls(), *ramp(1.2, -0.6, 0.6, slope, 1.0)],
            *ramp_edges(1.2, -0.6, 0.6, slope, 1.0),
        )

    return build


def _scene_bar(rng):
    bar = Box.aligned((1.5, -1.0, 0.0), (1.55, 1.0, 0.08), OBSTACLE, "bar")
    return Scene(
        "bar",
        "an 8 cm high, 5 cm wide bar screwed to the floor 1.5 m ahead (a bar as in thesis "
        "Fig. 4.7; its size ours: the thesis gives none)",
        [_floor(), *_walls(), bar],
    )


def _scene_box(rng):
    box = Box.aligned((1.5, -0.3, 0.0), (1.9, 0.3, 0.30), OBSTACLE, "box", yaw=0.3)
    return Scene(
        "box", "a 40 x 60 x 30 cm box 1.5 m ahead, turned 17 deg", [_floor(), *_walls(), box]
    )


def _scene_wall(rng):
    wall = Box.aligned((1.8, -1.5, 0.0), (1.85, 0.2, 0.8), OBSTACLE, "inner_wall")
    return Scene("wall", "an inner wall 1.8 m ahead, open on the left", [_floor(), *_walls(), wall])


def _scene_cliff(rng):
    edge_x = 2.0
    boxes = [
        _floor(x1=edge_x),
        _floor(x0=edge_x, z=-0.6, role=LOWER, name="lower_floor"),
        *_walls(z0=-1.0),
    ]
    edges = np.array([[[edge_x, -4.0], [edge_x, 4.0]]])
    return Scene(
        "cliff",
        "the floor ends 2 m ahead and drops 60 cm (a cliff as in thesis Fig. 3.6; its depth ours)",
        boxes,
        edges,
        np.array([[-1.0, 0.0]]),
    )


def _scene_cliff_angled(rng):
    """A drop met at an angle: the edge's normal turned 35 deg from the view direction."""
    yaw = np.radians(35.0)
    n, t = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
    d = 1.8  # m from the robot to the edge line, along its normal
    rot = axis_rotation("z", yaw)
    # the upper floor in the edge's own frame: 10 m behind the edge line, 16 m along it
    centre = np.array([*((d - 5.0) * n), -FLOOR_THICKNESS / 2])
    upper = Box(centre, np.array([5.0, 8.0, FLOOR_THICKNESS / 2]), rot, GROUND, "floor")
    boxes = [upper, _floor(z=-0.6, role=LOWER, name="lower_floor"), *_walls(z0=-1.0)]
    # the edge line, 24 m of it, clipped (to 6 mm) to the arena x in [-1, 5], y in [-4, 4]
    a, b = d * n - 12.0 * t, d * n + 12.0 * t
    ts = np.linspace(0.0, 1.0, 4001)
    line = a[None, :] + ts[:, None] * (b - a)[None, :]
    inside = (line[:, 0] >= -1) & (line[:, 0] <= 5) & (np.abs(line[:, 1]) <= 4)
    seg = line[inside][[0, -1]]
    return Scene(
        "cliff_angled",
        "the floor ends 1.8 m ahead at 35 deg to the view and drops 60 cm",
        boxes,
        seg[None, :, :],
        -n[None, :],
    )


def _scene_hole(rng):
    hx0, hx1, hy0, hy1 = 1.5, 2.1, -0.4, 0.4
    boxes = [
        _floor(x1=hx0, name="floor_near"),
        _floor(x0=hx1, name="floor_far"),
        _floor(x0=hx0, x1=hx1, y1=hy0, name="floor_right"),
        _floor(x0=hx0, x1=hx1, y0=hy1, name="floor_left"),
        Box.aligned((hx0, hy0, -0.55), (hx1, hy1, -0.5), PIT, "hole_bottom"),
        *_walls(),
    ]
    edges = np.array(
        [
            [[hx0, hy0], [hx0, hy1]],
            [[hx1, hy0], [hx1, hy1]],
            [[hx0, hy0], [hx1, hy0]],
            [[hx0, hy1], [hx1, hy1]],
        ]
    )
    normals = np.array([[-1.0, 0], [1.0, 0], [0, -1.0], [0, 1.0]])
    return Scene("hole", "a 60 x 80 cm hole, 50 cm deep, 1.5 m ahead", boxes, edges, normals)


def _scene_stairs(rng):
    edge_x, step_run, step_rise = 1.8, 0.28, 0.18
    boxes = [_floor(x1=edge_x), *_walls(z0=-1.5)]
    for k in range(1, 6):
        x0 = edge_x + (k - 1) * step_run
        x1 = 5.0 if k == 5 else x0 + step_run
        boxes.append(
            Box.aligned(
                (x0, -4.0, -k * step_rise - FLOOR_THICKNESS),
                (x1, 4.0, -k * step_rise),
                LOWER,
                f"step_{k}",
            )
        )
    edges = np.array([[[edge_x, -4.0], [edge_x, 4.0]]])
    return Scene(
        "stairs",
        "descending stairs 1.8 m ahead: 18 cm steps, 28 cm deep",
        boxes,
        edges,
        np.array([[-1.0, 0.0]]),
    )


def _scene_slotted(rng):
    boxes = [
        Box.aligned((-1.0, -4.0, -0.35), (5.0, 4.0, -0.30), GAP_FLOOR, "under_floor"),
        _floor(x1=1.0, name="floor_near"),
        *_walls(z0=-1.0),
    ]
    x, k = 1.0, 0
    while x < 5.0:
        plank = 0.20
        boxes.append(
            Box.aligned(
                (x + 0.02, -4.0, -FLOOR_THICKNESS),
                (min(x + 0.02 + plank, 5.0), 4.0, 0.0),
                SLAT,
                f"plank_{k}",
            )
        )
        x += 0.02 + plank
        k += 1
    return Scene("slotted", "a floor of 20 cm planks with 2 cm gaps from 1 m on, drivable", boxes)


def _scene_slotted_box(rng):
    """The slotted floor with a 30 cm box standing on its planks."""
    scene = _scene_slotted(rng)
    box = Box.aligned((1.8, -0.35, 0.0), (2.2, 0.25, 0.30), OBSTACLE, "box", yaw=0.25)
    return Scene(
        "slotted_box",
        "a slotted floor of 20 cm planks with a 40 x 60 x 30 cm box on it 1.8 m ahead",
        [*scene.boxes, box],
    )


def _scene_incline(rng):
    """The robot stands on a 10 deg incline, nose up; a 25 deg ramp rises from it ahead. In
    the robot's own frame the incline is level and the ramp 15 deg, drivable: only gravity
    (its IMU, recorded in the sweep) tells that the ramp is too steep."""
    a = np.radians(10.0)
    rot = axis_rotation("y", -a)
    # a solid incline through the robot's feet at the origin, 12 m along its slope
    half = np.array([6.0, 4.5, 0.5])
    incline = Box(-rot[:, 2] * half[2], half, rot, GROUND, "incline")
    x0 = 1.4  # the ramp's foot, along x
    z0 = x0 * np.tan(a)
    steep = []
    for b in ramp(x0, -0.6, 0.6, 25.0, 1.0, platform=0.5):
        # the platform's underside reaches down into the incline
        lo_z = -0.5 if b.name.endswith("_platform") else 0.0
        centre = b.center + np.array([0.0, 0.0, z0 + lo_z / 2])
        half_b = b.half + np.array([0.0, 0.0, -lo_z / 2])
        steep.append(Box(centre, half_b, b.rotation, b.role, b.name))
    return Scene(
        "incline",
        "the robot on a 10 deg incline (its IMU records gravity), a 25 deg ramp 1.4 m ahead",
        [incline, *steep, *_walls(z0=-2.0, height=2.0)],
        robot_tilt=(0.0, 10.0),
    )


def _scene_arena(rng):
    """The default arena: a stepfield, a ramp, a bar and a cliff, the obstacles the thesis
    names (3.4, Figs. 3.4, 3.6, 4.7); their sizes (15 deg, 8 x 5 cm, 60 cm) are ours."""
    edge_x = 3.0
    boxes = [
        _floor(x1=edge_x, name="floor"),
        _floor(x0=edge_x, z=-0.6, role=LOWER, name="lower_floor"),
        *_walls(z0=-1.0),
        *stepfield(rng, 1.3, 0.5, nx=6, ny=6),
        *ramp(1.1, -1.6, -0.8, 15.0, 1.0, platform=0.5),
        Box.aligned((1.4, -0.5, 0.0), (1.45, 0.3, 0.08), OBSTACLE, "bar"),
    ]
    r_edges, r_normals = ramp_edges(1.1, -1.6, -0.8, 15.0, 1.0, platform=0.5)
    edges = np.concatenate([[[[edge_x, -4.0], [edge_x, 4.0]]], r_edges])
    normals = np.concatenate([[[-1.0, 0.0]], r_normals])
    return Scene(
        "arena",
        "the default: a stepfield, a 15 deg ramp, a bar and a cliff 3 m ahead",
        boxes,
        edges,
        normals,
    )


def _scene_course(rng):
    """A 10 m course for a drive: a clear lane along y = 0 between obstacles."""
    x0, x1, y0, y1 = -1.0, 10.0, -3.0, 3.0
    boxes = [
        _floor(x0, x1, y0, y1),
        *_walls(x0, x1, y0, y1),
        *stepfield(rng, 2.0, 0.8, nx=5, ny=5),
        Box.aligned((3.5, -1.6, 0.0), (3.55, -0.6, 0.08), OBSTACLE, "bar"),
        Box.aligned((5.0, 0.7, 0.0), (5.5, 1.3, 0.30), OBSTACLE, "box", yaw=0.2),
        *ramp(6.0, -1.8, -1.0, 15.0, 1.0, platform=0.5),
        Box.aligned((7.8, 0.8, 0.0), (8.4, 0.85, 0.6), OBSTACLE, "inner_wall"),
    ]
    edges, normals = ramp_edges(6.0, -1.8, -1.0, 15.0, 1.0, platform=0.5)
    return Scene(
        "course",
        "a 10 m course with a stepfield, a bar, a box, a ramp and a wall "
        "beside a clear lane, for `simulate drive`",
        boxes,
        edges,
        normals,
    )


def _scene_table(rng):
    """Issue #45's table: its top's underside 0.72 m up (3 cm thick), 1.4-2.2 m ahead and
    1 m wide, on four 4 cm legs. A robot lower than 0.72 m drives under it; the legs block."""
    x0, x1, y0, y1, under = 1.4, 2.2, -0.5, 0.5, 0.72
    legs = [
        Box.aligned(
            (x - 0.02, y - 0.02, 0.0), (x + 0.02, y + 0.02, under), OBSTACLE, f"leg_{k}"
        )  # fmt: skip
        for k, (x, y) in enumerate(
            [
                (x0 + 0.02, y0 + 0.02),
                (x0 + 0.02, y1 - 0.02),
                (x1 - 0.02, y0 + 0.02),
                (x1 - 0.02, y1 - 0.02),
            ]  # fmt: skip
        )
    ]
    top = Box.aligned((x0, y0, under), (x1, y1, under + 0.03), OVERHEAD, "table_top")
    return Scene(
        "table",
        "a table 1.4 m ahead, its top 0.72 m up on four 4 cm legs",
        [_floor(), *_walls(), top, *legs],
    )


SCENES: dict[str, Callable[[np.random.Generator], Scene]] = {
    "arena": _scene_arena,
    "floor": _scene_floor,
    "stepfield": _scene_stepfield,
    "ramp15": _scene_ramp(15),
    "ramp30": _scene_ramp(30),
    "bar": _scene_bar,
    "box": _scene_box,
    "wall": _scene_wall,
    "cliff": _scene_cliff,
    "hole": _scene_hole,
    "stairs": _scene_stairs,
    "slotted": _scene_slotted,
    "slotted_box": _scene_slotted_box,
    "cliff_angled": _scene_cliff_angled,
    "incline": _scene_incline,
    "course": _scene_course,
    "table": _scene_table,
}


def build_scene(name: str, seed: int = 0) -> Scene:
    if name not in SCENES:
        raise KeyError(name)
    return dataclasses.replace(SCENES[name](np.random.default_rng(seed)), seed=seed)

"""Random arenas from a grammar (``drivable simulate random --seed N``): a benchmark that a
rule cannot be fitted to, as the twelve named scenes can.

An arena is the named scenes' 6 x 8 m walled floor with

- one floor: plain, a band of slotted planks, a hole, a drop, or descending stairs (the
  hole, the drop and the stairs at any angle to the view);
- one to three things on it, each drawn from: a box, a bar, posts, a stepfield, a ramp of
  5-35 deg onto a platform (at any angle), an inner wall; sizes, placements and turns drawn
  at random, never overlapping, never on the robot, on the near side of a drop;
- the robot's laser at 0.3-0.8 m, its servos' jitter and dead band, and the laser's noise
  drawn around the thesis' hardware.

Every piece comes with its truth, per reading and per cliff edge, as the named scenes' do.
The ranges are ours, chosen to cover what a RoboCup Rescue arena holds (thesis 3.4); none
was tuned on the results.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import axis_rotation
from ..hardware import HOKUYO_URG04LX, ROLL_SERVO, TILT_SERVO, LaserModel, ServoModel
from .scene import GAP_FLOOR, GROUND, LOWER, OBSTACLE, PIT, SLAT, Box, Scene
from .scenes import FLOOR_THICKNESS, _floor, _walls, ramp, ramp_edges, stepfield

FLOORS = ("plain", "slotted", "hole", "drop", "stairs")
FLOOR_ODDS = (0.4, 0.15, 0.15, 0.15, 0.15)
THINGS = ("box", "bar", "posts", "stepfield", "ramp", "wall")
ARENA = (-1.0, 5.0, -4.0, 4.0)  # x0, x1, y0, y1 of the walls (the named scenes')


@dataclass(frozen=True)
class RandomArena:
    """A drawn arena: the scene, the hardware it is scanned with, and what was drawn."""

    scene: Scene
    sensor_height: float
    servos: tuple[ServoModel, ServoModel]
    laser: LaserModel
    floor: str
    things: tuple[str, ...]

    def describe(self) -> str:
        return (
            f"{self.floor} floor with {', '.join(self.things) or 'nothing'}; laser at "
            f"{self.sensor_height:.2f} m"
        )


def _turned(boxes, edges, normals, yaw: float, pivot):
    """Boxes, edges and normals turned by ``yaw`` about z through ``pivot`` (xy)."""
    rot = axis_rotation("z", yaw)
    pivot3 = np.array([pivot[0], pivot[1], 0.0])
    out = [
        Box(pivot3 + rot @ (b.center - pivot3), b.half, rot @ b.rotation, b.role, b.name)
        for b in boxes
    ]
    r2 = rot[:2, :2]
    p2 = np.asarray(pivot, float)
    edges = (np.asarray(edges, float).reshape(-1, 2) - p2) @ r2.T + p2
    return out, edges.reshape(-1, 2, 2), np.asarray(normals, float).reshape(-1, 2) @ r2.T


def _clip_to_arena(a, b) -> np.ndarray | None:
    """The part of segment a-b inside the walls (sampled to 6 mm), or None."""
    x0, x1, y0, y1 = ARENA
    ts = np.linspace(0.0, 1.0, 4001)
    line = a[None, :] + ts[:, None] * (b - a)[None, :]
    inside = (line[:, 0] >= x0) & (line[:, 0] <= x1) & (line[:, 1] >= y0) & (line[:, 1] <= y1)
    return line[inside][[0, -1]] if inside.sum() >= 2 else None


class _Floor:
    """A floor and the part of the arena that things may stand on (``allowed(xy, r)``)."""

    def __init__(self, boxes, edges=(), normals=(), allowed=None):
        self.boxes = list(boxes)
        self.edges = np.asarray(edges, float).reshape(-1, 2, 2)
        self.normals = np.asarray(normals, float).reshape(-1, 2)
        self.allowed = allowed or (lambda xy, r: True)


def _plain(rng) -> _Floor:
    return _Floor([_floor()])


def _slotted(rng) -> _Floor:
    a = float(rng.uniform(1.0, 2.0))
    b = min(a + float(rng.uniform(1.5, 3.0)), 5.0)
    plank, gap = float(rng.uniform(0.15, 0.25)), float(rng.uniform(0.015, 0.03))
    boxes = [
        Box.aligned((-1.0, -4.0, -0.35), (5.0, 4.0, -0.30), GAP_FLOOR, "under_floor"),
        _floor(x1=a, name="floor_near"),
    ]
    x, k = a, 0
    while x + gap < b:
        lo, hi = (x + gap, -4.0, -FLOOR_THICKNESS), (min(x + gap + plank, b), 4.0, 0.0)
        boxes.append(Box.aligned(lo, hi, SLAT, f"plank_{k}"))
        x += gap + plank
        k += 1
    if b < 5.0:
        boxes.append(_floor(x0=x, name="floor_far"))
    return _Floor(boxes)


def _hole(rng) -> _Floor:
    """A rectangular hole at any angle: four floor pieces round it in its own frame."""
    length, width = rng.uniform(0.4, 0.9, 2)
    depth = float(rng.uniform(0.3, 0.6))
    cx, cy = float(rng.uniform(1.5, 3.2)), float(rng.uniform(-1.2, 1.2))
    yaw = float(rng.uniform(-np.pi / 2, np.pi / 2))
    big = 9.0
    lu, lv = length / 2, width / 2
    local = [
        Box.aligned((-big, -big, -FLOOR_THICKNESS), (-lu, big, 0.0), GROUND, "floor_near"),
        Box.aligned((lu, -big, -FLOOR_THICKNESS), (big, big, 0.0), GROUND, "floor_far"),
        Box.aligned((-lu, lv, -FLOOR_THICKNESS), (lu, big, 0.0), GROUND, "floor_left"),
        Box.aligned((-lu, -big, -FLOOR_THICKNESS), (lu, -lv, 0.0), GROUND, "floor_right"),
        Box.aligned((-lu, -lv, -depth - 0.05), (lu, lv, -depth), PIT, "hole_bottom"),
        # its walls, under the floor's slabs: no ray leaves the hole under the floor
        Box.aligned((-lu - 0.05, -lv, -depth), (-lu, lv, -FLOOR_THICKNESS), PIT, "hole_wall_0"),
        Box.aligned((lu, -lv, -depth), (lu + 0.05, lv, -FLOOR_THICKNESS), PIT, "hole_wall_1"),
        Box.aligned((-lu, -lv - 0.05, -depth), (lu, -lv, -FLOOR_THICKNESS), PIT, "hole_wall_2"),
        Box.aligned((-lu, lv, -depth), (lu, lv + 0.05, -FLOOR_THICKNESS), PIT, "hole_wall_3"),
    ]
    corners = np.array([[-lu, -lv], [lu, -lv], [lu, lv], [-lu, lv]])
    edges = np.array([[corners[i], corners[(i + 1) % 4]] for i in range(4)])
    normals = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    boxes, edges, normals = _turned(local, edges, normals, yaw, (0.0, 0.0))
    shift = np.array([cx, cy, 0.0])
    boxes = [Box(b.center + shift, b.half, b.rotation, b.role, b.name) for b in boxes]
    edges = edges + shift[:2]
    reach = float(np.hypot(lu, lv))

    def allowed(xy, r):
        return np.hypot(xy[0] - cx, xy[1] - cy) > reach + r + 0.3

    return _Floor(boxes, edges, normals, allowed)


def _edge_line(rng, lo: float, hi: float):
    """A drop's edge: its distance along its normal and the normal's turn from the view."""
    d = float(rng.uniform(lo, hi))
    yaw = float(rng.uniform(-np.radians(45), np.radians(45)))
    n = np.array([np.cos(yaw), np.sin(yaw)])
    t = np.array([-n[1], n[0]])
    return d, yaw, n, t


def _near_side(n, d: float):
    """Things stand on the near side of a drop's edge, 0.4 m clear of it."""
    return lambda xy, r: float(np.dot(xy, n)) < d - r - 0.4


def _drop(rng) -> _Floor:
    d, yaw, n, t = _edge_line(rng, 2.0, 3.5)
    depth = float(rng.uniform(0.2, 0.8))
    rot = axis_rotation("z", yaw)
    centre = np.array([*((d - 6.0) * n), -FLOOR_THICKNESS / 2])
    upper = Box(centre, np.array([6.0, 9.0, FLOOR_THICKNESS / 2]), rot, GROUND, "floor")
    lower = _floor(z=-depth, role=LOWER, name="lower_floor")
    seg = _clip_to_arena(d * n - 12.0 * t, d * n + 12.0 * t)
    edges = [] if seg is None else [seg]
    return _Floor([upper, lower], edges, [-n] if edges else [], _near_side(n, d))


def _stairs(rng) -> _Floor:
    d, yaw, n, t = _edge_line(rng, 1.8, 3.0)
    rise, run = float(rng.uniform(0.12, 0.22)), float(rng.uniform(0.25, 0.35))
    local = [Box.aligned((-9.0, -9.0, -FLOOR_THICKNESS), (0.0, 9.0, 0.0), GROUND, "floor")]
    for k in range(1, 6):
        x0 = (k - 1) * run
        x1 = 9.0 if k == 5 else x0 + run
        lo, hi = (x0, -9.0, -k * rise - FLOOR_THICKNESS), (x1, 9.0, -k * rise)
        local.append(Box.aligned(lo, hi, LOWER, f"step_{k}"))
    boxes, _, _ = _turned(local, np.zeros((0, 2, 2)), np.zeros((0, 2)), yaw, (0.0, 0.0))
    shift = np.array([*(d * n), 0.0])
    boxes = [Box(b.center + shift, b.half, b.rotation, b.role, b.name) for b in boxes]
    seg = _clip_to_arena(d * n - 12.0 * t, d * n + 12.0 * t)
    edges = [] if seg is None else [seg]
    return _Floor(boxes, edges, [-n] if edges else [], _near_side(n, d))


FLOOR_MAKERS = {"plain": _plain, "slotted": _slotted, "hole": _hole, "drop": _drop}
FLOOR_MAKERS["stairs"] = _stairs


def _thing(kind: str, rng, k: int):
    """A thing at the origin, its boxes, edges and normals, and its footprint's radius."""
    name = f"{kind}_{k}"
    no_edges = (np.zeros((0, 2, 2)), np.zeros((0, 2)))
    if kind == "box":
        sx, sy = rng.uniform(0.2, 0.6, 2)
        h = float(rng.uniform(0.1, 0.5))
        box = Box.aligned((-sx / 2, -sy / 2, 0.0), (sx / 2, sy / 2, h), OBSTACLE, name)
        return [box], *no_edges, float(np.hypot(sx, sy) / 2)
    if kind == "bar":
        length = float(rng.uniform(0.5, 2.0))
        # at least 8 cm: a bar under the robot's step (6 cm) is none to it, and the truth
        # (every face of an obstacle) would say otherwise
        w, h = float(rng.uniform(0.03, 0.08)), float(rng.uniform(0.08, 0.15))
        bar = Box.aligned((-w / 2, -length / 2, 0.0), (w / 2, length / 2, h), OBSTACLE, name)
        return [bar], *no_edges, length / 2
    if kind == "posts":
        boxes = []
        for j in range(int(rng.integers(1, 5))):
            s, h = float(rng.uniform(0.05, 0.15)), float(rng.uniform(0.2, 0.8))
            px, py = rng.uniform(-0.4, 0.4, 2)
            lo, hi = (px - s / 2, py - s / 2, 0.0), (px + s / 2, py + s / 2, h)
            boxes.append(Box.aligned(lo, hi, OBSTACLE, f"{name}_{j}"))
        return boxes, *no_edges, 0.7
    if kind == "stepfield":
        nx, ny = (int(v) for v in rng.integers(3, 8, 2))
        boxes = stepfield(rng, -0.05 * nx, -0.05 * ny, nx=nx, ny=ny)
        boxes = [Box(b.center, b.half, b.rotation, b.role, f"{name}_{b.name}") for b in boxes]
        return boxes, *no_edges, float(np.hypot(nx, ny) * 0.05)
    if kind == "ramp":
        slope = float(rng.uniform(5.0, 35.0))
        length, width = float(rng.uniform(0.8, 1.5)), float(rng.uniform(0.8, 1.5))
        platform = float(rng.uniform(0.3, 0.6))
        run = length * np.cos(np.radians(slope))
        x0 = -(run + platform) / 2
        boxes = ramp(x0, -width / 2, width / 2, slope, length, platform=platform, name=name)
        edges, normals = ramp_edges(x0, -width / 2, width / 2, slope, length, platform=platform)
        return boxes, edges, normals, float(np.hypot(run + platform, width) / 2)
    if kind == "wall":
        length = float(rng.uniform(0.5, 2.0))
        wall = Box.aligned((-0.025, -length / 2, 0.0), (0.025, length / 2, 0.8), OBSTACLE, name)
        return [wall], *no_edges, length / 2
    raise ValueError(kind)


def random_arena(seed: int) -> RandomArena:
    """The arena of ``seed`` (the same seed, the same arena)."""
    rng = np.random.default_rng([7919, seed])
    floor_kind = FLOORS[int(rng.choice(len(FLOORS), p=FLOOR_ODDS))]
    floor = FLOOR_MAKERS[floor_kind](rng)
    boxes = [*floor.boxes, *_walls(z0=-1.5)]
    edges, normals = [floor.edges], [floor.normals]
    placed: list[tuple[np.ndarray, float]] = []
    things = []
    for k in range(int(rng.integers(1, 4))):
        kind = THINGS[int(rng.integers(len(THINGS)))]
        parts, t_edges, t_normals, radius = _thing(kind, rng, k)
        for _ in range(60):  # a place clear of the robot, the others and the floor's holes
            xy = np.array([rng.uniform(1.0, 4.2), rng.uniform(-2.6, 2.6)])
            clear = np.hypot(*xy) > radius + 0.9 and all(
                np.hypot(*(xy - c)) > radius + r + 0.3 for c, r in placed
            )
            if clear and floor.allowed(xy, radius):
                break
        else:
            continue
        # a ramp faces the robot, within 50 deg; anything else at any turn
        turn = np.radians(50) if kind == "ramp" else np.pi
        yaw = float(rng.uniform(-turn, turn))
        parts, t_edges, t_normals = _turned(parts, t_edges, t_normals, yaw, (0.0, 0.0))
        shift = np.array([xy[0], xy[1], 0.0])
        boxes += [Box(b.center + shift, b.half, b.rotation, b.role, b.name) for b in parts]
        edges.append(t_edges + xy)
        normals.append(t_normals)
        placed.append((xy, radius))
        things.append(kind)
    scene = Scene(
        f"random{seed}",
        f"random arena {seed}",
        boxes,
        np.concatenate(edges).reshape(-1, 2, 2),
        np.concatenate(normals).reshape(-1, 2),
        seed=seed,
    )
    height = float(rng.uniform(0.3, 0.8))
    servos = tuple(
        s.model_copy(
            update={
                "jitter_std_deg": s.jitter_std_deg * float(rng.uniform(0.5, 1.5)),
                "deadband_ticks": float(rng.uniform(5.0, 10.0)),
            }
        )
        for s in (ROLL_SERVO, TILT_SERVO)
    )
    scale = float(rng.uniform(0.7, 1.5))
    noise = {k: getattr(HOKUYO_URG04LX, k) * scale for k in ("noise_near", "noise_rel")}
    laser = HOKUYO_URG04LX.model_copy(update=noise)
    return RandomArena(scene, height, servos, laser, floor_kind, tuple(things))


def simulate_random(seed: int, plan="nod"):
    """The sweep of arena ``seed`` and its truth, scanned with the arena's own hardware."""
    from .scanner import simulate_sweep

    arena = random_arena(seed)
    sweep, truth = simulate_sweep(
        arena.scene,
        plan=plan,
        sensor_height=arena.sensor_height,
        laser=arena.laser,
        servos=arena.servos,
        seed=seed,
    )
    return sweep, truth, arena

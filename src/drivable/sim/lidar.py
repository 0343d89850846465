"""A simulated spinning 3-D LiDAR (rings of beams at fixed elevations, turning a full circle)
over a scene of boxes, with ground truth per point: the known answers of the LiDAR path,
such as a sensor at any height above the ground."""

from __future__ import annotations

import numpy as np

from .raycast import cast
from .scene import GROUND, OBSTACLE, Box


def street(rng: np.random.Generator, sensor_height: float) -> list[Box]:
    """A flat street 120 m across with a car beside the sensor (its roof a flat surface near
    it), a table-high bench, walls of houses and a few posts."""
    boxes = [Box.aligned((-60, -60, -1.0), (60, 60, 0.0), GROUND, "ground")]
    boxes.append(Box.aligned((2.0, 2.0, 0.0), (6.5, 3.8, 1.5), OBSTACLE, "car"))
    boxes.append(Box.aligned((-5.0, -3.0, 0.0), (-3.5, -2.2, 0.75), OBSTACLE, "bench"))
    boxes.append(Box.aligned((-40, 9.0, 0.0), (40, 10.0, 6.0), OBSTACLE, "houses left"))
    boxes.append(Box.aligned((-40, -11.0, 0.0), (40, -10.0, 6.0), OBSTACLE, "houses right"))
    for k, (x, y) in enumerate(rng.uniform([-30, -8], [30, 8], (6, 2))):
        boxes.append(
            Box.aligned((x - 0.15, y - 0.15, 0.0), (x + 0.15, y + 0.15, 3.0), OBSTACLE, f"post {k}")
        )
    return boxes


def simulate_lidar(
    boxes: list[Box],
    sensor_height: float,
    *,
    rings: int = 32,
    azimuths: int = 1024,
    elevation_deg=(-25.0, 5.0),
    max_range: float = 80.0,
    noise: float = 0.02,
    seed: int = 0,
):
    """One turn of a spinning LiDAR ``sensor_height`` above the floor (whose top is z = 0 in
    the scene): returns points ``[N, 3]`` in the sensor's frame (the ground at z =
    -sensor_height), their ring ``[N]`` and truth ``[N]`` (1 ground, 2 obstacle), stored ring
    by ring as spinning LiDARs store them."""
    rng = np.random.default_rng(seed)
    elev = np.radians(np.linspace(*elevation_deg, rings))
    az = np.linspace(np.pi, -np.pi, azimuths, endpoint=False)
    e, a = np.meshgrid(elev, az, indexing="ij")
    dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    origin = np.array([0.0, 0.0, sensor_height])
    t, box, _ = cast(np.broadcast_to(origin, dirs.shape), dirs, boxes)
    hit = np.isfinite(t) & (t <= max_range)
    t = np.where(hit, t + rng.normal(0.0, noise, t.shape), 0.0)
    points = dirs * t[:, None]
    roles = np.array([b.role for b in boxes])
    truth = np.where(roles[np.maximum(box, 0)] == GROUND, 1, 2).astype(np.uint8)
    ring = np.repeat(np.arange(rings), azimuths)
    return points[hit], ring[hit], truth[hit]

"""Ground truth of a simulated sweep: per reading, per grid cell, and the cliff edges.

Truth labels use the label values of :class:`drivable.labels.Label`: 1 drivable, 2 obstacle,
and 0 where truth is left out (invalid reading, mixed pixel or outlier, within 10 cm of an
obstacle's footprint, inside a floor gap, ground below a drop the robot cannot reach).
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io._atomic import write_npz_atomic
from ..io.npz import read_npz
from ..labels import Label
from ..names import THESIS_CELL
from .raycast import cast
from .scene import GROUND, LOWER, OBSTACLE, OVERHEAD, PIT, RAMP, SLAT, Scene

AMBIGUOUS_BAND = 0.10  # m around obstacle footprints where truth is left out
EDGE_BAND = 0.10  # m of floor before a drop that count as its edge (obstacle)
CELL = THESIS_CELL  # m, the truth grid's cell (thesis 3.4.1)
CELL_SAMPLES = 4  # per cell and axis
TRUTH_EXTENT = 4.0  # m around the sensor


@dataclass(frozen=True, eq=False)
class Truth:
    """``labels [S, B]`` uint8 and ``points [S, B, 3]`` float32 (cloud frame, NaN where no
    valid reading), ``surface [S, B]`` (box index, -1 none), ``true_joints [S, J]`` (rad), the
    cell grid ``cell_labels [H, W]`` with ``cell_origin`` (x, y of the lower-left corner of
    cell [0, 0], cloud frame) and ``cell_resolution``, and ``cliff_edges [E, 2, 2]`` with
    ``cliff_normals [E, 2]`` (pointing to the near side), in cloud-frame xy."""

    labels: np.ndarray
    points: np.ndarray
    surface: np.ndarray
    true_joints: np.ndarray
    cell_labels: np.ndarray
    cell_origin: np.ndarray
    cell_resolution: float
    cliff_edges: np.ndarray
    cliff_normals: np.ndarray
    surface_names: list
    surface_roles: list
    scene: str
    seed: int
    sensor_height: float
    max_slope_deg: float
    readings_sha256: str | None = None  # the sweep's (drivable.sweep.readings_digest)


def _surface_labels(scene: Scene, box: np.ndarray, normal: np.ndarray, max_slope_deg: float):
    """Label of each hit from the role of its box and the face it hit."""
    roles = np.array([b.role for b in scene.boxes] + ["none"])
    role = roles[box]  # box == -1 picks "none"
    is_top = normal[:, 2] > np.cos(np.radians(60.0))
    flat_enough = normal[:, 2] >= np.cos(np.radians(max_slope_deg)) - 1e-9
    out = np.zeros(box.shape[0], np.uint8)
    ground_top = ((role == GROUND) | (role == RAMP) | (role == SLAT)) & is_top
    out[ground_top & flat_enough] = Label.DRIVABLE
    out[ground_top & ~flat_enough] = Label.OBSTACLE
    out[((role == GROUND) | (role == RAMP)) & ~is_top] = Label.OBSTACLE
    out[(role == OBSTACLE) | (role == PIT) | (role == OVERHEAD)] = Label.OBSTACLE
    out[(role == LOWER) & ~is_top] = Label.OBSTACLE
    # LOWER tops and GAP_FLOOR stay 0: left out
    return out, (role == GROUND) | (role == RAMP) | (role == SLAT)


def _near_obstacle(
    scene: Scene, xy: np.ndarray, band: float, exclude: np.ndarray | None = None
) -> np.ndarray:
    """Points within ``band`` (xy) of the footprint of an obstacle or of a ramp (whose sides
    are obstacles); ``exclude [N]`` names each point's own box, which does not count."""
    near = np.zeros(xy.shape[0], bool)
    for k, b in enumerate(scene.boxes):
        if b.role not in (OBSTACLE, RAMP):
            continue
        reach = np.hypot(*b.half[:2]) + band  # cheap circle test before the exact distance
        cand = np.flatnonzero(
            (np.abs(xy[:, 0] - b.center[0]) <= reach) & (np.abs(xy[:, 1] - b.center[1]) <= reach)
        )
        if exclude is not None:
            cand = cand[exclude[cand] != k]
        if cand.size:
            near[cand[b.footprint_distance(xy[cand]) <= band]] = True
    return near


def _ramp_of(scene: Scene, own: np.ndarray) -> np.ndarray:
    """For hits on a ramp or its platform, the ramp box's index (so neither counts as near)."""
    names = [b.name for b in scene.boxes]
    out = own.copy()
    for k, b in enumerate(scene.boxes):
        if b.name.endswith("_platform") and b.name[: -len("_platform")] in names:
            out[own == k] = names.index(b.name[: -len("_platform")])
    return out


def _near_edge(scene: Scene, xy: np.ndarray, band: float) -> np.ndarray:
    """Points on the near side of a cliff edge, within ``band`` of it."""
    near = np.zeros(xy.shape[0], bool)
    for (a, b), n in zip(scene.cliff_edges, scene.cliff_normals):
        seg = b - a
        length = np.linalg.norm(seg)
        along = (xy - a) @ (seg / length)
        across = (xy - a) @ n
        near |= (along >= -band) & (along <= length + band) & (across >= -1e-6) & (across <= band)
    return near


def label_hits(
    scene: Scene, hits: np.ndarray, box: np.ndarray, normal: np.ndarray, max_slope_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Truth label per ray hit (world points ``[N, 3]``, NaN where none), and the mask of
    drivable hits left out for lying within the band around an obstacle."""
    labels, on_ground = _surface_labels(scene, box, normal, max_slope_deg)
    ok = np.isfinite(hits[:, 0])
    labels[~ok] = 0
    drivable = np.flatnonzero(labels == Label.DRIVABLE)
    xy = hits[drivable, :2]
    near = np.zeros(labels.shape, bool)
    own = box[drivable]
    # a ramp's own top is no ambiguity, nor the platform it leads onto
    ramp_parts = np.array(
        [b.role == RAMP or b.name.endswith("_platform") for b in scene.boxes] + [False]
    )
    near[drivable] = _near_obstacle(
        scene, xy, AMBIGUOUS_BAND, exclude=np.where(ramp_parts[own], _ramp_of(scene, own), own)
    )
    edge = np.zeros(labels.shape, bool)
    edge[drivable] = _near_edge(scene, xy, EDGE_BAND)
    labels[near] = 0
    labels[edge & on_ground & ~near] = Label.OBSTACLE
    return labels, near


def cell_truth(
    scene: Scene,
    sensor: np.ndarray,
    world_rot: np.ndarray,
    max_slope_deg: float,
    extent: float = TRUTH_EXTENT,
    cell: float = CELL,
    samples: int = CELL_SAMPLES,
    origin=None,
    n: int | None = None,
):
    """Truth per grid cell in the cloud frame (cells aligned with the robot's axes): vertical
    rays at ``samples x samples`` points per cell find the top surface (under an overhead
    box: the robot passes beneath it). A cell is obstacle if any sample is, drivable if at
    least half are and none is near an obstacle, else 0. ``origin`` and ``n`` (square grid
    of n x n cells) override the grid around the sensor."""
    if any(b.role == OVERHEAD for b in scene.boxes):
        scene = dataclasses.replace(scene, boxes=[b for b in scene.boxes if b.role != OVERHEAD])
    if n is None:
        n = int(round(2 * extent / cell))
    origin = np.array([-extent, -extent]) if origin is None else np.asarray(origin, float)
    offs = (np.arange(samples) + 0.5) / samples * cell
    cx = origin[0] + np.arange(n)[:, None] * cell + offs[None, :]  # [n, samples]
    gx = cx.reshape(-1)
    xx, yy = np.meshgrid(gx, gx, indexing="xy")  # row = y, column = x
    local = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)
    world = local @ world_rot.T + np.array([sensor[0], sensor[1], 0.0])
    origins = world + np.array([0, 0, 5.0])
    dirs = np.broadcast_to(np.array([0, 0, -1.0]), origins.shape)

    spacing = cell / samples
    m = n * samples  # the sample lattice is m x m, row = y, column = x, in the cloud frame
    base = np.array([sensor[0], sensor[1]])

    def candidates(k, box):
        # a vertical ray can hit a box only inside its xy bounding circle: the lattice rows
        # and columns of that circle's square, by index arithmetic
        r = np.hypot(*box.half[:2]) if box.rotation[2, 2] > 0.999 else box.radius
        c_local = (box.center[:2] - base) @ world_rot[:2, :2]
        lo = np.floor((c_local - r - origin - offs[0]) / spacing).astype(int)
        hi = np.ceil((c_local + r - origin - offs[0]) / spacing).astype(int) + 1
        lo, hi = np.clip(lo, 0, m), np.clip(hi, 0, m)
        if np.any(hi <= lo):
            return np.zeros(0, np.int64)
        rows = np.arange(lo[1], hi[1])
        cols = np.arange(lo[0], hi[0])
        return (rows[:, None] * m + cols[None, :]).reshape(-1)

    t, box, normal = cast(origins, dirs, scene.boxes, candidates)
    hits = origins + dirs * np.where(np.isfinite(t), t, np.nan)[:, None]
    lab, near = label_hits(scene, hits, box, normal, max_slope_deg)
    lab = lab.reshape(n, samples, n, samples)  # [row, sy, col, sx]
    near = near.reshape(n, samples, n, samples)
    obstacle = (lab == Label.OBSTACLE).any(axis=(1, 3))
    drivable = (lab == Label.DRIVABLE).sum(axis=(1, 3)) * 2 >= samples * samples
    cells = np.zeros((n, n), np.uint8)
    cells[drivable & ~near.any(axis=(1, 3))] = Label.DRIVABLE
    cells[obstacle] = Label.OBSTACLE
    return cells, origin, cell


def world_cell_truth(
    scene: Scene, origin, n: int, max_slope_deg: float = 20.0, cell: float = CELL
) -> np.ndarray:
    """Truth cells ``[n, n]`` of the scene's own frame, lower-left corner at ``origin``."""
    cells, _, _ = cell_truth(
        scene, np.zeros(3), np.eye(3), max_slope_deg, cell=cell, origin=origin, n=n
    )
    return cells


# ----------------------------------------------------------------------------- files


def truth_path_for(sweep_path: str | os.PathLike) -> Path:
    """``arena.npz`` -> ``arena.truth.npz``: the truth is written beside the sweep."""
    p = Path(sweep_path)
    return p.with_name(p.stem + ".truth.npz")


def write_truth(path: str | os.PathLike, truth: Truth, sweep=None) -> Path:
    """The truth file; with its ``sweep``, the digest of the sweep's readings in it."""
    from ..sweep import readings_digest

    meta = {
        "scene": truth.scene,
        "seed": truth.seed,
        "sensor_height": truth.sensor_height,
        "max_slope_deg": truth.max_slope_deg,
        "surface_names": truth.surface_names,
        "surface_roles": truth.surface_roles,
    }
    digest = readings_digest(sweep.ranges) if sweep is not None else truth.readings_sha256
    if digest is not None:
        meta["readings_sha256"] = digest
    write_npz_atomic(
        Path(path),
        {
            "labels": truth.labels,
            "points": truth.points,
            "surface": truth.surface.astype(np.int32),
            "true_joints": truth.true_joints,
            "cell_labels": truth.cell_labels,
            "cell_origin": truth.cell_origin,
            "cell_resolution": np.float64(truth.cell_resolution),
            "cliff_edges": truth.cliff_edges,
            "cliff_normals": truth.cliff_normals,
            "meta": np.array(json.dumps(meta)),
        },
    )
    return Path(path)


def _check_truth_arrays(d: dict, path) -> None:
    """The truth's arrays as drivable writes them: one label and one point (x y z) per
    reading, cliff edges and normals finite numbers (one line otherwise)."""
    labels, points = np.asarray(d["labels"]), np.asarray(d["points"])
    if points.ndim != 3 or points.shape[-1] != 3 or points.dtype.kind not in "fiu":
        raise InputError(
            path, f"'points' must be [S, B, 3] numbers (x y z a reading), got {points.shape}"
        )
    if labels.shape != points.shape[:-1]:
        raise InputError(
            path, f"'labels' must be one a reading {points.shape[:-1]}, got {labels.shape}"
        )
    for key in ("cliff_edges", "cliff_normals"):
        a = np.asarray(d[key])
        if a.size and a.dtype.kind not in "fiu":
            raise InputError(path, f"'{key}' must be numbers (metres), got {a.dtype}")
        if a.size and not np.isfinite(a).all():
            raise InputError(path, f"'{key}' holds a NaN or an infinity")


def read_truth(path: str | os.PathLike) -> Truth:
    path = Path(path)
    d = read_npz(path)
    missing = [
        k for k in ("meta", "labels", "points", "cliff_edges", "cliff_normals") if k not in d
    ]
    if missing:
        raise InputError(path, f"not a drivable truth file (no '{missing[0]}')")
    _check_truth_arrays(d, path)
    try:
        meta = json.loads(str(d["meta"]))
        return Truth(
            d["labels"],
            d["points"],
            d["surface"],
            d["true_joints"],
            d["cell_labels"],
            d["cell_origin"],
            float(d["cell_resolution"]),
            d["cliff_edges"],
            d["cliff_normals"],
            meta["surface_names"],
            meta["surface_roles"],
            meta["scene"],
            int(meta["seed"]),
            float(meta["sensor_height"]),
            float(meta["max_slope_deg"]),
            meta.get("readings_sha256") if isinstance(meta.get("readings_sha256"), str) else None,
        )
    except (KeyError, ValueError, json.JSONDecodeError) as exc:
        raise InputError(path, f"not a drivable truth file ({type(exc).__name__}: {exc})") from None

"""Grid files: the nav2 / ROS map_server map (``map.yaml`` + ``map.pgm``) and ``grid.npz``.

nav2 (``nav2_map_server`` ``loadMapFromFile``): ``occ = 1 - value / 255``; ``occ >
occupied_thresh`` is occupied (100), ``occ < free_thresh`` free (0), anything else unknown
(-1). Written in trinary mode: free 254, occupied 0, unknown 205, image rows flipped so the
map's origin is the lower-left pixel. ``free_thresh`` is 0.196, as ROS 1 wrote it: with nav2's
default 0.25, grey 205 (occ 0.196) would load as free (ECOSYSTEM.md section 2).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import InputError
from .labels import Label

FREE, OCCUPIED, UNKNOWN = 254, 0, 205
FREE_THRESH = 0.196
OCCUPIED_THRESH = 0.65


def labels_to_pgm_values(labels: np.ndarray) -> np.ndarray:
    """Grid labels (row = y) -> PGM grey values in image order (top row = highest y)."""
    values = np.full(labels.shape, UNKNOWN, np.uint8)
    values[labels == Label.DRIVABLE] = FREE
    values[labels == Label.OBSTACLE] = OCCUPIED
    return values[::-1]


def write_nav2_map(directory: str | os.PathLike, labels: np.ndarray, origin, resolution: float,
                   name: str = "map") -> tuple[Path, Path]:
    """Write ``NAME.pgm`` (binary P5) and ``NAME.yaml`` into ``directory``."""
    directory = Path(directory)
    img = labels_to_pgm_values(labels)
    h, w = img.shape
    pgm = directory / f"{name}.pgm"
    with open(pgm, "wb") as fh:
        fh.write(f"P5\n# drivable\n{w} {h}\n255\n".encode("ascii"))
        fh.write(img.tobytes())
    yaml = directory / f"{name}.yaml"
    yaml.write_text(
        f"image: {pgm.name}\n"
        "mode: trinary\n"
        f"resolution: {float(resolution):.6f}\n"
        f"origin: [{float(origin[0]):.6f}, {float(origin[1]):.6f}, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {OCCUPIED_THRESH}\n"
        f"free_thresh: {FREE_THRESH}\n"
    )
    return yaml, pgm


def _read_pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    tokens, pos = [], 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while end < len(data) and not data[end:end + 1].isspace():
            end += 1
        tokens.append(data[pos:end].decode("ascii"))
        pos = end
    magic, w, h, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    if magic != "P5" or maxval != 255:
        raise InputError(path, f"only 8-bit binary PGM (P5) is read, got {magic} max {maxval}")
    body = data[pos + 1: pos + 1 + w * h]
    if len(body) != w * h:
        raise InputError(path, "PGM is truncated")
    return np.frombuffer(body, np.uint8).reshape(h, w)


def read_nav2_map(yaml_path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Load a map as nav2's ``loadMapFromFile`` does (trinary mode): an int8 occupancy grid
    ``[H, W]`` with row 0 at the origin (lowest y): 0 free, 100 occupied, -1 unknown."""
    yaml_path = Path(yaml_path)
    meta: dict = {}
    for line in yaml_path.read_text().splitlines():
        if ":" in line and not line.lstrip().startswith("#"):
            key, value = line.split(":", 1)
            meta[key.strip()] = value.strip()
    img = _read_pgm(yaml_path.parent / meta["image"])
    negate = meta.get("negate", "0") in ("1", "true", "True")
    occ = img.astype(np.float64) / 255.0
    if not negate:
        occ = 1.0 - occ
    grid = np.full(img.shape, -1, np.int8)
    grid[occ > float(meta["occupied_thresh"])] = 100
    grid[occ < float(meta["free_thresh"])] = 0
    origin = [float(v) for v in meta["origin"].strip("[]").split(",")]
    return grid[::-1].copy(), {"resolution": float(meta["resolution"]), "origin": origin}


def write_grid_npz(path: str | os.PathLike, labels: np.ndarray, origin, resolution: float,
                   layers: dict) -> Path:
    """``grid.npz``: ``labels`` (H x W uint8), ``origin`` (x, y of the lower-left corner of
    cell [0, 0]), ``resolution`` and the feature layers (NaN where unknown)."""
    arrays = {"labels": np.asarray(labels, np.uint8), "origin": np.asarray(origin, np.float64),
              "resolution": np.float64(resolution)}
    for k, v in layers.items():
        arrays[k] = np.asarray(v, np.float32)
    np.savez_compressed(path, **arrays)
    return Path(path)


# ----------------------------------------------------------------------------- many sweeps


def read_poses(path: str | os.PathLike) -> np.ndarray:
    """Robot poses, one line per sweep: ``x y yaw`` (metres, radians) or KITTI-style 12
    numbers (a 3 x 4 ``[R | t]`` row-major; x, y from t, yaw from R). Returns ``[K, 3]``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such poses file")
    poses = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            v = [float(x) for x in line.replace(",", " ").split()]
        except ValueError:
            raise InputError(path, f"line {n} is not numbers") from None
        if len(v) == 3:
            poses.append(v)
        elif len(v) == 12:
            poses.append([v[3], v[7], float(np.arctan2(v[4], v[0]))])
        else:
            raise InputError(path, f"line {n} has {len(v)} numbers; want 3 (x y yaw) or 12 (3x4)")
        if not np.all(np.isfinite(poses[-1])):
            raise InputError(path, f"line {n} is not finite")
    if not poses:
        raise InputError(path, "no poses")
    return np.array(poses)


# log-odds of one observation (the probabilistic step after Stanley's height test, thesis 2.4.1)
L_OCCUPIED = float(np.log(0.7 / 0.3))
L_FREE = float(np.log(0.3 / 0.7))
L_CLAMP = 4.0


class LogOddsMap:
    """A world grid of log-odds of "obstacle", fused from labelled grids at robot poses, so
    that one noisy sweep does not block a cell for good."""

    def __init__(self, origin, resolution: float, shape, *, l_occupied=L_OCCUPIED,
                 l_free=L_FREE, clamp=L_CLAMP):
        self.origin = (float(origin[0]), float(origin[1]))
        self.resolution = float(resolution)
        self.shape = tuple(int(v) for v in shape)
        self.logodds = np.zeros(self.shape)
        self.observed = np.zeros(self.shape, np.int32)
        self.l_occupied, self.l_free, self.clamp = l_occupied, l_free, clamp

    @classmethod
    def covering(cls, poses: np.ndarray, reach: float, resolution: float, **kw) -> "LogOddsMap":
        lo = np.floor((poses[:, :2].min(axis=0) - reach) / resolution) * resolution
        hi = np.ceil((poses[:, :2].max(axis=0) + reach) / resolution) * resolution
        shape = np.round((hi - lo) / resolution).astype(int)[::-1]
        return cls(lo, resolution, shape, **kw)

    def centres(self):
        xs = self.origin[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution
        return np.meshgrid(xs, ys, indexing="xy")

    def update(self, labels: np.ndarray, origin, resolution: float, pose) -> None:
        """Add one grid of labels (in the robot's frame at ``pose`` = x, y, yaw): each world
        cell looks up the label under its centre; obstacle adds ``l_occupied``, drivable
        ``l_free``, unknown and out of range nothing."""
        x, y, yaw = pose
        wx, wy = self.centres()
        c, s = np.cos(yaw), np.sin(yaw)
        lx = c * (wx - x) + s * (wy - y)  # world -> robot frame
        ly = -s * (wx - x) + c * (wy - y)
        col = np.floor((lx - origin[0]) / resolution).astype(np.int64)
        row = np.floor((ly - origin[1]) / resolution).astype(np.int64)
        h, w = labels.shape
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        lab = np.zeros(self.shape, np.uint8)
        lab[inside] = labels[row[inside], col[inside]]
        occ = lab == Label.OBSTACLE
        free = lab == Label.DRIVABLE
        self.logodds[occ] += self.l_occupied
        self.logodds[free] += self.l_free
        np.clip(self.logodds, -self.clamp, self.clamp, out=self.logodds)
        self.observed += occ | free

    @property
    def probability(self) -> np.ndarray:
        """P(obstacle) per cell, ``1 / (1 + exp(-L))``."""
        return 1.0 / (1.0 + np.exp(-self.logodds))

    def labels(self, occupied: float = 0.65, free: float = 0.35) -> np.ndarray:
        p = self.probability
        out = np.full(self.shape, Label.UNKNOWN, np.uint8)
        seen = self.observed > 0
        out[seen & (p > occupied)] = Label.OBSTACLE
        out[seen & (p < free)] = Label.DRIVABLE
        return out

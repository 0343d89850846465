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

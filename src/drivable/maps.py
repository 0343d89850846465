"""Maps: the nav2 / ROS map_server map (``map.yaml`` + ``map.pgm``), ``grid.npz``, robot
poses, and the log-odds map that fuses many sweeps.

nav2 (``nav2_map_server`` ``loadMapFromFile``): ``occ = 1 - value / 255``; ``occ >
occupied_thresh`` is occupied (100), ``occ < free_thresh`` free (0), anything else unknown
(-1). Written in trinary mode: free 254, occupied 0, unknown 205, image rows flipped so the
map's origin is the lower-left pixel. ``free_thresh`` is 0.196, as ROS 1 wrote it: with nav2's
default 0.25, grey 205 (occ 0.196) would load as free.

The graded cost (``grid.npz``'s ``cost``) goes beside it as ``cost.yaml`` + ``cost.pgm`` in
nav2's raw mode, the one that keeps every value: ``map_cell = round(lightness * 255)`` where
that lies in 0-100, unknown (-1) otherwise; nav2's saver writes unknown as 255, and so do we.
(``map.yaml`` stays trinary, the format every map_server loads alike; scale mode would round
each cost through two thresholds and needs a PNG's alpha for unknown.)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import InputError
from .geometry import axis_rotation
from .grid import GridSpec, check_grid_size
from .io.text import read_text_file
from .labels import Label
from .types import MAX_COORDINATE

FREE, OCCUPIED, UNKNOWN = 254, 0, 205
FREE_THRESH = 0.196
OCCUPIED_THRESH = 0.65


def labels_to_pgm_values(labels: np.ndarray) -> np.ndarray:
    """Grid labels (row = y) -> PGM grey values in image order (top row = highest y)."""
    values = np.full(labels.shape, UNKNOWN, np.uint8)
    values[labels == Label.DRIVABLE] = FREE
    values[labels == Label.OBSTACLE] = OCCUPIED
    return values[::-1]


def write_nav2_map(
    directory: str | os.PathLike, labels: np.ndarray, origin, resolution: float, name: str = "map"
) -> tuple[Path, Path]:
    """Write ``NAME.pgm`` (binary P5, through Pillow) and ``NAME.yaml`` into ``directory``."""

    return _write_map_files(
        directory, name, labels_to_pgm_values(labels), origin, resolution, "trinary"
    )


def _write_map_files(directory, name: str, image: np.ndarray, origin, resolution, mode: str):
    """``NAME.pgm`` (``image``, grey values in image order) and ``NAME.yaml`` in ``mode``."""
    from PIL import Image

    directory = Path(directory)
    pgm = directory / f"{name}.pgm"
    Image.fromarray(image, mode="L").save(pgm, format="PPM")
    yaml_path = directory / f"{name}.yaml"
    yaml_path.write_text(
        f"image: {pgm.name}\n"
        f"mode: {mode}\n"
        f"resolution: {float(resolution):.6f}\n"
        f"origin: [{float(origin[0]):.6f}, {float(origin[1]):.6f}, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {OCCUPIED_THRESH}\n"
        f"free_thresh: {FREE_THRESH}\n"
    )
    return yaml_path, pgm


RAW_UNKNOWN = 255  # nav2's saver in raw mode: a cell outside 0-100 is written white


def write_cost_map(
    directory: str | os.PathLike, cost: np.ndarray, origin, resolution: float, name: str = "cost"
) -> tuple[Path, Path]:
    """``NAME.pgm`` and ``NAME.yaml`` in nav2's raw mode: each pixel the cell's cost (0 free,
    1-99 graded, 100 lethal), 255 unknown, rows flipped as in ``map.pgm``."""
    cost = np.asarray(cost)
    values = np.full(cost.shape, RAW_UNKNOWN, np.uint8)
    known = np.isfinite(cost) & (cost >= 0) & (cost <= 100)
    values[known] = np.rint(cost[known]).astype(np.uint8)
    return _write_map_files(directory, name, values[::-1], origin, resolution, "raw")


def read_nav2_map(yaml_path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Load a map as nav2's ``loadMapFromFile`` does, in the YAML's mode (trinary, or raw):
    an int8 occupancy grid ``[H, W]`` with row 0 at the origin (lowest y): 0 free, 100
    occupied (raw: 0-100 as written), -1 unknown."""
    import yaml
    from PIL import Image, UnidentifiedImageError

    yaml_path = Path(yaml_path)
    try:
        meta = yaml.safe_load(yaml_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(yaml_path, "no such map file") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(yaml_path, f"not a map YAML ({type(exc).__name__})") from None
    try:
        image = yaml_path.parent / meta["image"]
        resolution = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"]]
        occupied, free = float(meta["occupied_thresh"]), float(meta["free_thresh"])
        negate = bool(meta.get("negate", 0))
        mode = str(meta.get("mode", "trinary"))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(yaml_path, f"map YAML lacks a valid {exc}") from None
    try:
        with Image.open(image) as im:
            img = np.asarray(im.convert("L"))
    except (FileNotFoundError, UnidentifiedImageError, OSError) as exc:
        raise InputError(image, f"cannot read the map image ({type(exc).__name__})") from None
    if mode == "raw":  # occ_percent = round(shade * 255), kept where 0-100 (no negate)
        percent = np.rint(img.astype(np.float64) / 255.0 * 255.0)
        grid = np.where((percent >= 0) & (percent <= 100), percent, -1).astype(np.int8)
        return grid[::-1].copy(), {"resolution": resolution, "origin": origin}
    if mode != "trinary":
        raise InputError(yaml_path, f"map mode {mode!r} is not read here (trinary or raw)")
    occ = img.astype(np.float64) / 255.0
    if not negate:
        occ = 1.0 - occ
    grid = np.full(img.shape, -1, np.int8)
    grid[occ > occupied] = 100
    grid[occ < free] = 0
    return grid[::-1].copy(), {"resolution": resolution, "origin": origin}


def write_grid_npz(
    path: str | os.PathLike, labels: np.ndarray, origin, resolution: float, layers: dict
) -> Path:
    """``grid.npz``: ``labels`` (H x W uint8), ``origin`` (x, y of the lower-left corner of
    cell [0, 0]), ``resolution`` and the feature layers (NaN where unknown)."""
    arrays = {
        "labels": np.asarray(labels, np.uint8),
        "origin": np.asarray(origin, np.float64),
        "resolution": np.float64(resolution),
    }
    for k, v in layers.items():
        arrays[k] = np.asarray(v, np.float32)
    np.savez_compressed(path, **arrays)
    return Path(path)


# ----------------------------------------------------------------------------- many sweeps


ROTATION_TOLERANCE = 1e-3  # of R^T R against I: KITTI's poses print 6 significant digits


def read_poses(path: str | os.PathLike) -> np.ndarray:
    """Robot poses, one line per sweep: ``x y yaw`` (metres, radians) or KITTI-style 12
    numbers (a 3 x 4 ``[R | t]`` row-major; x, y from t, yaw from R). Returns ``[K, 3]``."""
    path = Path(path)
    text = read_text_file(path, "poses")
    poses = []
    for n, line in enumerate(text.splitlines(), 1):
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
            rotation = np.array(v).reshape(3, 4)[:, :3]
            # a rotation: orthonormal (KITTI prints about 6 digits) and not a reflection
            if not np.all(np.isfinite(rotation)) or (
                np.abs(rotation.T @ rotation - np.eye(3)).max() > ROTATION_TOLERANCE
                or np.linalg.det(rotation) <= 0
            ):
                raise InputError(
                    path, f"line {n}: its 3 x 3 part is not a rotation (not orthonormal, det +1)"
                )
            poses.append([v[3], v[7], float(np.arctan2(v[4], v[0]))])
        else:
            raise InputError(path, f"line {n} has {len(v)} numbers; want 3 (x y yaw) or 12 (3x4)")
        if not np.all(np.isfinite(poses[-1])):
            raise InputError(path, f"line {n} is not finite")
        if max(abs(poses[-1][0]), abs(poses[-1][1])) > MAX_COORDINATE:
            raise InputError(path, f"line {n}: a position beyond {MAX_COORDINATE:g} m")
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

    def __init__(self, spec: GridSpec, *, l_occupied=L_OCCUPIED, l_free=L_FREE, clamp=L_CLAMP):
        self.spec = spec
        self.logodds = np.zeros(spec.shape)
        self.observed = np.zeros(spec.shape, np.int32)
        # the graded cost (1-99) a cell had when last seen drivable, NaN where none was
        self.graded = np.full(spec.shape, np.nan, np.float32)
        # when each cell was last seen (the sweeps' stamps, s), -inf never: what fades
        self.last_seen = np.full(spec.shape, -np.inf)
        self.l_occupied, self.l_free, self.clamp = l_occupied, l_free, clamp

    @property
    def origin(self):
        return self.spec.origin

    @property
    def resolution(self):
        return self.spec.resolution

    @property
    def shape(self):
        return self.spec.shape

    @classmethod
    def covering(
        cls, poses: np.ndarray, reach: float, resolution: float, source="poses", **kw
    ) -> LogOddsMap:
        """A map covering every pose's surroundings within ``reach`` metres; refused before
        allocating when it would be too large (:func:`~drivable.grid.check_grid_size`)."""
        lo = np.floor((poses[:, :2].min(axis=0) - reach) / resolution) * resolution
        hi = np.ceil((poses[:, :2].max(axis=0) + reach) / resolution) * resolution
        shape = tuple(int(v) for v in np.round((hi - lo) / resolution).astype(np.int64)[::-1])
        check_grid_size(shape, source)
        return cls(GridSpec((float(lo[0]), float(lo[1])), float(resolution), shape), **kw)

    def roll_to(self, pose, reach: float) -> None:
        """Keep the map centred near ``pose`` (x, y, ...): once the robot is more than
        ``reach / 2`` from the centre on an axis, the map moves by whole cells so that it is
        centred on the robot; what comes in at the far side is unknown."""
        ox, oy = self.origin
        h, w = self.shape
        res = self.resolution
        centre = np.array([ox + w * res / 2, oy + h * res / 2])
        shift = np.asarray(pose[:2], float) - centre
        if np.all(np.abs(shift) <= reach / 2):
            return
        cells = np.round(shift / res).astype(int)  # (x, y)
        for arr, empty in (
            (self.logodds, 0),
            (self.observed, 0),
            (self.graded, np.nan),
            (self.last_seen, -np.inf),
        ):
            rolled = np.roll(arr, (-cells[1], -cells[0]), axis=(0, 1))
            # what wrapped round is new ground: unknown
            if cells[1] > 0:
                rolled[-cells[1] :, :] = empty
            elif cells[1] < 0:
                rolled[: -cells[1], :] = empty
            if cells[0] > 0:
                rolled[:, -cells[0] :] = empty
            elif cells[0] < 0:
                rolled[:, : -cells[0]] = empty
            arr[...] = rolled
        self.spec = GridSpec((ox + cells[0] * res, oy + cells[1] * res), res, self.shape)

    def update(self, labels: np.ndarray, spec: GridSpec, pose, cost=None, stamp=None) -> None:
        """Add one grid of labels (``spec`` in the robot's frame at ``pose`` = x, y, yaw):
        each world cell looks up the label under its centre; obstacle adds ``l_occupied``,
        drivable ``l_free``, unknown and out of range nothing. ``cost`` (the grid's graded
        cost, same shape): a cell seen drivable keeps the newest one. ``stamp`` (s): when,
        for :meth:`labels`' fading."""
        x, y, yaw = pose
        wx, wy = self.spec.centers()
        # world -> robot frame: row vectors times the robot's yaw rotation is R^T p
        rot = axis_rotation("z", yaw)[:2, :2]
        local = np.stack([wx - x, wy - y], axis=-1) @ rot
        lab = spec.lookup(labels, local, fill=Label.UNKNOWN)
        occ = lab == Label.OBSTACLE
        free = lab == Label.DRIVABLE
        self.logodds[occ] += self.l_occupied
        self.logodds[free] += self.l_free
        np.clip(self.logodds, -self.clamp, self.clamp, out=self.logodds)
        self.observed += occ | free
        if stamp is not None:
            self.last_seen[occ | free] = float(stamp)
        if cost is not None:
            seen = spec.lookup(np.asarray(cost, np.float32), local, fill=np.nan)
            self.graded[free] = np.where(np.isfinite(seen[free]), seen[free], np.nan)

    @property
    def probability(self) -> np.ndarray:
        """P(obstacle) per cell, ``1 / (1 + exp(-L))``."""
        return 1.0 / (1.0 + np.exp(-self.logodds))

    def cost(self, labels: np.ndarray | None = None) -> np.ndarray:
        """The map's cost (float32, as ``grid.npz``'s): 100 an obstacle, -1 unknown, a
        drivable cell the graded cost it had when last seen drivable (0 where none came).
        ``labels``: :meth:`labels` where the caller has them already."""
        labels = self.labels() if labels is None else labels
        out = np.full(self.shape, -1.0, np.float32)
        out[labels == Label.OBSTACLE] = 100.0
        drivable = labels == Label.DRIVABLE
        out[drivable] = np.where(np.isfinite(self.graded[drivable]), self.graded[drivable], 0.0)
        return out

    def clear_footprint(self, xy, radius: float, stamp=None) -> None:
        """The robot stood at ``xy`` (odometry frame): the cells whose centres lie within
        ``radius`` of it are drivable ground, whatever was seen there before (a box or a
        person since moved away); their evidence set to the clamp's free end."""
        wx, wy = self.spec.centers()
        under = np.hypot(wx - float(xy[0]), wy - float(xy[1])) <= radius
        self.logodds[under] = -self.clamp
        self.observed[under] = np.maximum(self.observed[under], 1)
        if stamp is not None:
            self.last_seen[under] = float(stamp)

    def labels(
        self,
        occupied: float = 0.65,
        free: float = 0.35,
        *,
        now: float | None = None,
        fade_s: float | None = None,
    ) -> np.ndarray:
        """Cell labels from the evidence; with ``now`` and ``fade_s``, a cell not seen for
        more than ``fade_s`` seconds is unknown again (a local grid's evidence fades)."""
        p = self.probability
        out = np.full(self.shape, Label.UNKNOWN, np.uint8)
        seen = self.observed > 0
        if now is not None and fade_s is not None:
            seen &= self.last_seen >= float(now) - float(fade_s)
        out[seen & (p > occupied)] = Label.OBSTACLE
        out[seen & (p < free)] = Label.DRIVABLE
        return out


def grid_pose(result, pose) -> tuple[float, float, float]:
    """The pose to fuse a result's grid at: the robot's ``(x, y, yaw)`` for a grid in its own
    frame, the odometry frame's origin for a placed sweep's (its readings at their poses)."""
    return (0.0, 0.0, 0.0) if getattr(result, "placed", False) else tuple(map(float, pose))


def fuse_results(results: list, poses: np.ndarray, resolution: float, source="poses") -> LogOddsMap:
    """One log-odds map from classification results (:class:`~drivable.pipeline.Result`) at
    their poses (a sweep's poses where it carried them), covering each one's range (half a
    metre more, for the cells' corners)."""
    reach = max(r.config.grid.max_range for r in results) + 0.5
    world = LogOddsMap.covering(poses, reach, resolution, source=source)
    for result, pose in zip(results, poses):  # a placed sweep's grid lies in odom already
        world.update(
            result.grid.labels, result.grid.spec, grid_pose(result, pose), cost_of(result.grid)
        )
        # the robot stood at each pose: its footprint is ground
        world.clear_footprint(pose[:2], result.config.robot.footprint_radius)
    return world


def cost_of(grid):
    """A grid's graded cost where its method made one (``None`` otherwise)."""
    return getattr(grid, "layers", {}).get("cost")


def write_map_folder(
    directory: Path, world: LogOddsMap, poses: np.ndarray, *, title: str = ""
) -> dict:
    """A fused map's outputs: the nav2 map, its cost (``cost.yaml`` + ``cost.pgm``, nav2's raw
    mode), ``grid.npz`` (labels, log-odds, probability, observations, cost) and
    ``classes.png``; returns the cell counts."""
    from .viz import write_classes_png

    labels = world.labels()
    cost = world.cost(labels)
    write_nav2_map(directory, labels, world.origin, world.resolution)
    write_cost_map(directory, cost, world.origin, world.resolution)
    write_grid_npz(
        directory / "grid.npz",
        labels,
        world.origin,
        world.resolution,
        {
            "logodds": world.logodds,
            "probability": world.probability,
            "observations": world.observed,
            "cost": cost,
        },
    )
    write_classes_png(
        directory / "classes.png",
        labels,
        world.origin,
        world.resolution,
        sensor_xy=poses[-1, :2],
        heading=poses[-1, 2],
        title=title,
    )
    counts = np.bincount(labels.reshape(-1), minlength=4)
    return {"unknown": int(counts[0]), "drivable": int(counts[1]), "obstacle": int(counts[2])}

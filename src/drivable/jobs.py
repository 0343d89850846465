"""The jobs every caller runs the same way (the command line, a batch's workers, the bag
pipeline): load -> configure -> classify -> write. Each job takes paths and plain settings,
and writes its output folder whole or not at all."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import InputError
from .names import THESIS_CELL


@dataclass(frozen=True)
class Settings:
    """What a user sets over a profile: a config file, the profile's name, and the
    overrides of :meth:`~drivable.config.Config.with_overrides` (None: not set)."""

    config: Path | None = None
    profile: str | None = None
    sensor_height: float | None = None
    sensor: tuple[float, float, float] | None = None
    gravity: tuple[float, float, float] | None = None

    def resolve(self, default_profile: str):
        """The :class:`~drivable.config.Config`: the file over the profile (the input's
        default where none is named), the overrides on top."""
        from .config import load_config

        cfg = load_config(self.config, self.profile, default_profile=default_profile)
        return cfg.with_overrides(
            sensor_height=self.sensor_height, sensor=self.sensor, gravity=self.gravity
        )

    def as_dict(self) -> dict:
        """Plain values, to send to a batch's workers."""
        return {
            "config": None if self.config is None else str(self.config),
            "profile": self.profile,
            "sensor_height": self.sensor_height,
            "sensor": self.sensor,
            "gravity": self.gravity,
        }

    @classmethod
    def from_dict(cls, values: dict) -> Settings:
        config = values.get("config")
        return cls(
            config=None if config is None else Path(config),
            profile=values.get("profile"),
            sensor_height=values.get("sensor_height"),
            sensor=values.get("sensor"),
            gravity=values.get("gravity"),
        )


def classify_input(
    path: Path,
    out: Path,
    *,
    method: str = "fused",
    settings: Settings = Settings(),
    calibrations=None,
    pictures: str = "all",
    on_data=None,
):
    """``drivable classify`` of one sweep or cloud: its output folder (see
    :func:`~drivable.outputs.write_result`). ``on_data(data, small_steps)`` is told what was
    loaded (for warnings) before the classification. Returns the summary and the result."""
    from .inputs import load_input
    from .io._atomic import atomic_output_dir
    from .outputs import write_result
    from .pipeline import classify, default_profile
    from .sweep import Sweep, readings_digest

    data, small_steps = load_input(path, calibrations)
    if on_data is not None:
        on_data(data, small_steps)
    result = classify(data, method=method, config=settings.resolve(default_profile(data)))
    # a sweep's readings, in a digest the simulator's truth holds too (evaluate checks it)
    extra = {"readings_sha256": readings_digest(data.ranges)} if isinstance(data, Sweep) else None
    with atomic_output_dir(out) as tmp:
        summary = write_result(result, tmp, source=str(path), pictures=pictures, extra=extra)
    return summary, result


def map_inputs(
    inputs: list[Path],
    poses: Path,
    out: Path,
    *,
    method: str = "fused",
    resolution: float = THESIS_CELL,
    calibrations=None,
    on_data=None,
):
    """``drivable map``: each sweep or cloud classified, fused with log-odds at its pose
    (one row of ``poses`` each) into ``out`` (the nav2 map, ``grid.npz``, ``classes.png``,
    ``summary.json``). Returns the world map and its cell counts."""
    from .inputs import load_input
    from .io._atomic import atomic_output_dir, write_json_atomic
    from .maps import fuse_results, read_poses, write_map_folder
    from .pipeline import classify

    pose_arr = read_poses(poses)
    if len(pose_arr) != len(inputs):
        raise InputError(poses, f"{len(pose_arr)} poses for {len(inputs)} sweeps")
    results = []
    for path in inputs:
        data, small_steps = load_input(path, calibrations)
        if on_data is not None:
            on_data(path, data, small_steps)
        results.append(classify(data, method=method))
    world = fuse_results(results, pose_arr, resolution, source=poses)
    with atomic_output_dir(out, kind="map") as tmp:
        counts = write_map_folder(tmp, world, pose_arr, title=f"{len(inputs)} sweeps fused")
        summary = {
            "sweeps": [str(p) for p in inputs],
            "poses": pose_arr,
            "method": method,
            "resolution": resolution,
            "cell_labels": counts,
        }
        write_json_atomic(tmp / "summary.json", summary)
    return world, counts

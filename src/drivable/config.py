"""Typed configuration: one model per stage, in physical units, with the thesis' defaults.

Two profiles: ``tilting-laser`` (indoor sweeps of an actuated 2-D laser, thesis defaults) and
``lidar`` (outdoor 3-D LiDAR at car height). Every value can be overridden from a TOML, YAML
or JSON file whose tables mirror these models (``[grid]``, ``[variance]``, ...).

The robot model (:class:`RobotConfig`) is the one home of the physical limits: the PCA's
slope limit is ``robot.max_slope_deg`` and its step test a multiple of ``robot.max_step``.
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from .errors import InputError
from .io.text import MAX_NUMBER_CHARS, loads_json, read_text_file
from .names import PROFILE_NAMES, THESIS_CELL
from .types import MAX_COORDINATE


class Model(BaseModel):
    """The one base of drivable's settings (classifier, robot file, rig file): unknown keys
    refused, values checked on assignment too, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


PROVENANCE_KINDS = ("thesis §", "datasheet: ", "ours: ")
TUNED = (
    "ours: chosen on the simulator's named scenes (the thesis gives no value); checked, all "
    "together, on the random arenas 1000-1099"
)


def sourced(provenance: dict[str, str]):
    """A class decorator: each field's default says where it comes from (the JSON schema's
    ``provenance``): ``thesis §x.y`` (the section that gives it), ``datasheet: ...`` or
    ``ours: ...`` (what it was chosen or tuned on). A field with a default left out, or a
    source of another kind, is refused when the class is made."""

    def attach(cls):
        # a field the user must give has no default to source
        defaults = {n for n, f in cls.model_fields.items() if not f.is_required()}
        missing = defaults - set(provenance)
        unknown = set(provenance) - set(cls.model_fields)
        if missing or unknown:
            raise TypeError(f"{cls.__name__}: no provenance for {missing or unknown}")
        for name, source in provenance.items():
            if not source.startswith(PROVENANCE_KINDS):
                raise TypeError(f"{cls.__name__}.{name}: provenance {source!r} of no kind")
            field = cls.model_fields[name]
            extra = dict(field.json_schema_extra or {})
            extra["provenance"] = source
            field.json_schema_extra = extra
        cls.model_rebuild(force=True)
        return cls

    return attach


@sourced(
    {
        "cell_size": "thesis §3.4.1 (cells of 10 x 10 cm)",
        "min_points": TUNED,
        "max_range": "ours: where the simulated URG-04LX's nod samples the floor densely; "
        "the thesis gives no range",
        "min_range": "ours: the robot's own body (not tuned)",
        "max_cells": "ours: a memory guard (300 B a cell, measured in tests/test_data_safety.py)",
    }
)
class GridConfig(Model):
    cell_size: float = Field(
        THESIS_CELL, ge=0.005, le=100.0, description="cell edge, m (thesis 3.4.1: 10 x 10 cm)"
    )
    min_points: int = Field(3, ge=1, le=1_000_000, description="fewer points in a cell -> unknown")
    max_range: float = Field(
        3.5, gt=0, le=10_000.0, description="cells farther from the sensor -> out of range, m"
    )
    min_range: float = Field(0.05, ge=0, description="points closer to the sensor are ignored, m")
    max_cells: int = Field(
        4_000_000,
        ge=1,
        le=100_000_000,
        description="larger grids are refused before anything is allocated (about 300 B per cell)",
    )


@sourced(
    {
        "median_3x3": "thesis §3.4.1 (a 3x3 median of the depth image)",
        "error_codes_take_part": "ours: the thesis does not say; taking part as 0, they pull "
        "the last row before no echo (a nod's far edge, a cliff's) toward the next one, a "
        "phantom point up to 10 cm above the floor; left out on the random arenas' tuning "
        "seeds 0-49 (obstacle F1 10th percentile 0.945 -> 0.949), checked on 1000-1099",
    }
)
class PrefilterConfig(Model):
    median_3x3: bool = Field(
        True, description="3x3 median on the depth image (thesis 3.4.1 step 1)"
    )
    error_codes_take_part: bool = Field(
        False,
        description="the median's window counts error codes and no-echo readings as 0; "
        "false: over the valid readings only (at least 5 of the 9, else the reading is "
        "dropped)",
    )


@sourced(
    {
        "trim_share": "ours: the thesis trims a share of the highest and lowest points "
        "(§3.4.1) but gives none; 0.1 chosen on the simulator's scenes",
        "variance_threshold": TUNED,
        "height_diff_threshold": TUNED,
        "erode_isolated": TUNED,
    }
)
class VarianceConfig(Model):
    trim_share: float = Field(
        0.1,
        ge=0,
        lt=0.5,
        description="share of highest and of lowest points left out of V_H (thesis 3.4.1)",
    )
    variance_threshold: float = Field(4e-4, gt=0, description="V_H above this (m^2) ...")
    height_diff_threshold: float = Field(
        0.05, gt=0, description="... and D_H above this (m) -> obstacle"
    )
    erode_isolated: bool = Field(
        True,
        description="obstacle cells with no obstacle neighbour (8-neighbourhood) become drivable",
    )


@sourced(
    {
        "unevenness_threshold": TUNED,
        "macro_cells": TUNED,
        "min_points": "ours: three points make a plane, five leave one to spare (not tuned)",
        "split_step_factor": TUNED,
        "line_ratio": TUNED,
    }
)
class PCAConfig(Model):
    unevenness_threshold: float = Field(
        1.5e-4, gt=0, description="u (eq. 3.17) under this, m^2, is flat"
    )
    macro_cells: int = Field(
        16, ge=1, le=4096, description="edge of the first macro-regions, cells"
    )
    min_points: int = Field(5, ge=3, description="fewer points in a region -> no plane")
    split_step_factor: float = Field(
        1.0,
        gt=0,
        le=100,
        description="a region holding a cell "
        "whose height range exceeds this times robot.max_step is "
        "split further (a bar barely moves a big region's "
        "covariance)",
    )
    line_ratio: float = Field(
        1e-3,
        gt=0,
        lt=1,
        description="points on a line: the second "
        "eigenvalue under this share of the largest; the normal is then "
        "the most vertical direction across the line",
    )

    @model_validator(mode="before")
    @classmethod
    def _moved_to_robot(cls, data):
        # the slope and step limits are the robot's (one setting, not two)
        if isinstance(data, dict):
            for old, new in (
                ("max_slope_deg", "robot.max_slope_deg"),
                ("max_cell_height_range", "robot.max_step (times pca.split_step_factor)"),
            ):
                if old in data:
                    raise ValueError(f"pca.{old} is now {new}")
        return data


@sourced(
    {
        "median_3x1": "thesis §3.4.3 (a horizontal 3x1 median first)",
        "edge_min_rise": "ours: chosen on the random arenas' tuning seeds 0-49 (0.02-0.06 m "
        "alike, 0.04 the best mean F1); checked on the report seeds 1000-1099 and the named "
        "scenes",
        "raw_ranges": "ours: the prefiltered image, chosen on the random arenas' tuning seeds "
        "0-49 (true: thesis §3.4.3's chain on the measured ranges, its own 3x1 median only)",
        "threshold": TUNED,
        "relative_threshold": "ours: above the URG-04LX's range noise (1 % of the range, its "
        "datasheet)",
        "forward_only": "ours: a nodding laser looks ahead; behind lies the robot",
        "drop_max_gap": TUNED,
        "drop_echo_share": TUNED,
        "range_image_columns": "ours: about the azimuth steps of a 64-beam LiDAR's turn "
        "(KITTI's HDL-64: about 2000)",
        "ring_bins": "ours: the beams of KITTI's HDL-64",
    }
)
class DepthEdgeConfig(Model):
    median_3x1: bool = Field(True, description="horizontal 3x1 median first (thesis 3.4.3)")
    edge_min_rise: float = Field(
        0.04,
        ge=0,
        le=10,
        description="an edge whose readings all lie within this of one height marks "
        "nothing, m (0: every edge marks, as the thesis)",
    )
    raw_ranges: bool = Field(
        False,
        description="edges on the ranges as measured, not after the prefilter's 3x3 median",
    )
    threshold: float = Field(
        0.5,
        gt=0,
        description="|second difference of Sobel G_x| above this (m, Sobel-scaled) is an edge ...",
    )
    relative_threshold: float = Field(
        0.15,
        ge=0,
        description="... and above this share of the "
        "range, so that range noise (1 % of it) makes no edges",
    )
    forward_only: bool = Field(True, description="only beams that look forward and down")
    drop_max_gap: float = Field(
        0.5,
        gt=0,
        le=100,
        description="a drop's edge lies within this far beyond the last point on the ground, m",
    )
    drop_echo_share: float = Field(
        0.9,
        gt=0,
        le=1,
        description="a missing echo counts as a "
        "drop only where the ground would lie within this share "
        "of the scanner's range",
    )
    range_image_columns: int = Field(
        2048, ge=16, le=65536, description="azimuth bins of a LiDAR range image"
    )
    ring_bins: int = Field(
        64,
        ge=2,
        le=1024,
        description="elevation bins for a LiDAR cloud "
        "whose rings cannot be told from the point order",
    )


@sourced(
    {
        "free_share": "ours: a cell using at most a tenth of the robot's slope and step limits "
        "costs nothing, so that range noise on a flat floor (1-2 deg of slope) stays free",
        "exponent": "ours: linear, as issue #45 asks by default",
    }
)
class CostConfig(Model):
    """The graded cost of a drivable cell (drivable.cost): the share ``s`` of the robot's
    limits it uses, ``max(slope / robot.max_slope_deg, step / robot.max_step)``; lethal (100)
    is the obstacle label, so these settings change no label."""

    free_share: float = Field(
        0.1, ge=0, lt=1, description="a share of the limits at or under this costs 0"
    )
    exponent: float = Field(
        1.0,
        gt=0,
        le=10,
        description="the curve from free to 99: 1 linear, above 1 gentle slopes cheaper",
    )


@sourced(
    {
        "max_step": "ours: the simulated robot's climb (the thesis gives none for Robbie)",
        "max_slope_deg": "ours: the simulator's drivable slope, whose truth it defines (the "
        "thesis gives none)",
        "seed_radius": TUNED,
        "footprint_radius": "ours: half the width of the simulated robot (the thesis' Robbie "
        "gives none); the ground a moving robot drove over, under its path",
        "height_search_radius": "ours: LiDAR scans' ground lies within 20 m (not tuned)",
        "sensor_height": "ours: none (given by the user, a sweep's mount, or found in the data)",
        "height": "ours: the thesis gives no robot height; 0.5 m, a robot with its laser at "
        "0.45 m on top (the simulator's); checked on random arenas 0-49 (4 of 50 changed, "
        "each for the better) and 1000-1099",
    }
)
class RobotConfig(Model):
    max_step: float = Field(0.06, gt=0, le=10, description="highest step the robot climbs, m")
    max_slope_deg: float = Field(
        20.0,
        gt=0,
        le=90,
        description="steepest slope it drives, deg (also the PCA's limit on delta, eq. 3.18)",
    )
    seed_radius: float = Field(
        1.0, gt=0, description="cells this close to the sensor seed the reachable ground, m"
    )
    footprint_radius: float = Field(
        0.25,
        gt=0,
        le=100,
        description="a moving robot's path: the ground this close to it is where the robot "
        "drove (at its level), m",
    )
    height_search_radius: float = Field(
        20.0,
        gt=0,
        le=1000,
        description="where no sensor_height is given, the ground is "
        "looked for within this far of the sensor, m",
    )
    sensor_height: float | None = Field(
        None,
        gt=0,
        le=100,
        description="sensor above the "
        "ground the robot stands on, m; seeds only ground at "
        "that height (None: a sweep's mount says, else any)",
    )
    height: float | None = Field(
        0.5,
        gt=0,
        le=100,
        description="the robot's own height, m: a reading more than this above the lowest "
        "one of its cell, where that lies on the ground at the robot's level, is an overhang "
        "it drives under (a table top, a door frame): an obstacle reading that does not "
        "block the cell (None: every reading counts; needs the sensor's height)",
    )


@sourced(
    {
        "point_obstacle_height": TUNED,
        "ground_tolerance": TUNED,
        "ground_reference_cells": TUNED,
        "fill_gap_cells": TUNED,
        "bridge_gap_cells": TUNED,
        "rim_width": "ours: chosen on random arenas 0-49 (false obstacles at drops: 90th "
        "percentile 1.24 % at 0.10 m, 0.83 % at 0.05 m), checked on 1000-1099",
        "steep_foot_height": "ours: about the URG-04LX's range noise (its datasheet: 10 mm)",
        "floor_clearance": "ours: chosen on the course seeds 0-2 and random arenas 0-49 "
        "(issue #43: false obstacles beside obstacles), checked on 1000-1099 and seeds 3-5",
        "floor_tolerance": "ours: twice the URG-04LX's range noise (its datasheet: 10 mm)",
        "depth_edges": "ours: the fused method uses every stage of the thesis (§3.4.3)",
        "drop_detection": TUNED,
        "reachability": TUNED,
        "blind_zone": "ours: the robot stands in its scan's near field (chosen on random "
        "arenas 0-49, checked on 1000-1099)",
    }
)
class FusedConfig(Model):
    point_obstacle_height: float = Field(
        0.05, gt=0, description="a point this far above its drivable cell's plane is an obstacle, m"
    )
    ground_tolerance: float = Field(
        0.0,
        ge=0,
        description="a point of an obstacle cell this "
        "close to the neighbours' plane is drivable, m",
    )
    ground_reference_cells: float = Field(
        5.0,
        gt=0,
        le=1000,
        description="how far the reachable ground reaches to judge a point's height, cells",
    )
    fill_gap_cells: int = Field(
        2,
        ge=0,
        le=1000,
        description="an empty cell takes its "
        "region's plane only between observed cells at most this far "
        "apart, cells",
    )
    bridge_gap_cells: float = Field(
        0.0,
        ge=0,
        le=1000,
        description="reachable ground reaches "
        "across unseen gaps this wide, cells (0: only through "
        "neighbours)",
    )
    rim_width: float = Field(
        0.05,
        ge=0,
        le=100,
        description="at a drop or depth edge, the ground readings within this of a marked "
        "reading are the obstacle, the rest of the marked cell's ground drivable (0: the "
        "whole cell), m",
    )
    steep_foot_height: float = Field(
        0.01,
        gt=0,
        le=10,
        description="a reading of a drivable cell this far above its plane that lies closer "
        "to a neighbouring plane too steep to drive is on that slope (a ramp's foot; about "
        "the laser's range noise), m",
    )
    floor_clearance: float = Field(
        0.05,
        ge=0,
        le=10,
        description="a reading of an obstacle cell within floor_tolerance of the reachable "
        "ground and farther than this (xy) from every obstacle reading is drivable: the "
        "floor beside an obstacle in the obstacle's cell (0: off), m",
    )
    floor_tolerance: float = Field(
        0.02,
        gt=0,
        le=10,
        description="how close to the reachable ground a reading must lie to be the floor "
        "beside an obstacle (floor_clearance), m",
    )
    depth_edges: bool = Field(True, description="use the depth-image edges (thesis 3.4.3)")
    drop_detection: bool = Field(True, description="find drops across depth-image rows too")
    reachability: bool = Field(
        True, description="ground not reachable from the robot within max_step is an obstacle"
    )
    blind_zone: bool = Field(
        True,
        description="the unseen cells round the robot pass at its ground level: ground "
        "beyond them is reached across them",
    )


@sourced(
    {
        "profile": "ours: the tilting laser of the thesis by default",
        "sensor": "ours: the origin (a sweep's frame has the laser there)",
        "gravity": "ours: a sweep's own, else the frame's -z",
        "grid": "ours: see GridConfig",
        "prefilter": "ours: see PrefilterConfig",
        "variance": "ours: see VarianceConfig",
        "pca": "ours: see PCAConfig",
        "depth": "ours: see DepthEdgeConfig",
        "robot": "ours: see RobotConfig",
        "fused": "ours: see FusedConfig",
        "cost": "ours: see CostConfig",
    }
)
class Config(Model):
    profile: Literal[PROFILE_NAMES] = "tilting-laser"
    sensor: tuple[float, float, float] | None = Field(
        None,
        description="the sensor's x, y, z in the data's frame, m (None: the origin, or for a "
        "cloud whose origin lies far outside it, a guess: its densest spot)",
    )

    @field_validator("sensor")
    @classmethod
    def _sensor_within_reach(cls, v):
        if v is not None and max(abs(c) for c in v) > MAX_COORDINATE:
            raise ValueError(f"each coordinate at most {MAX_COORDINATE:g} m")
        return v

    gravity: tuple[float, float, float] | None = Field(
        None,
        description="the direction of gravity in the data's frame (an IMU at rest: minus its "
        "acceleration; any length): the data are levelled against it, so that slopes and "
        "heights are judged against gravity (None: a sweep's own, else the frame's -z)",
    )
    grid: GridConfig = GridConfig()
    prefilter: PrefilterConfig = PrefilterConfig()
    variance: VarianceConfig = VarianceConfig()
    pca: PCAConfig = PCAConfig()
    depth: DepthEdgeConfig = DepthEdgeConfig()
    robot: RobotConfig = RobotConfig()
    fused: FusedConfig = FusedConfig()
    cost: CostConfig = CostConfig()

    @model_validator(mode="after")
    def _gravity_has_a_direction(self):
        if self.gravity is not None and sum(v * v for v in self.gravity) < 1e-12:
            raise ValueError("gravity is the zero vector")
        return self

    def with_overrides(
        self, *, sensor_height: float | None = None, sensor=None, gravity=None
    ) -> Config:
        """This configuration with what a command line or a robot file sets on top of it:
        the sensor's height above the ground (m), its position and the direction of gravity
        (each None: left as it is). Checked like the file's own values."""
        update: dict = {}
        if sensor_height is not None:
            update["robot"] = self.robot.model_copy(update={"sensor_height": sensor_height})
        if sensor is not None:
            update["sensor"] = tuple(float(v) for v in sensor)
        if gravity is not None:
            update["gravity"] = tuple(float(v) for v in gravity)
        if not update:
            return self
        try:
            return Config.model_validate({**self.model_dump(), **_dumped(update)})
        except ValidationError as exc:
            raise InputError("settings", validation_message(exc)) from None


# where each profile's values over the defaults come from
PROFILE_PROVENANCE = {
    "tilting-laser": "the defaults (see each field)",
    "lidar": "ours: chosen on the three SemanticKITTI scans (000000-000002) of the real data "
    "and on simulated streets; no other labelled LiDAR scan was at hand",
}

PROFILES: dict[str, dict] = {
    "tilting-laser": {},
    "lidar": {
        "grid": {"cell_size": 0.4, "max_range": 60.0, "min_range": 2.5, "min_points": 2},
        "prefilter": {"median_3x3": False},
        "variance": {"variance_threshold": 0.01, "height_diff_threshold": 0.3},
        # a 0.4 m cell on a kerb or a slope spans more height than the robot's step
        "pca": {
            "unevenness_threshold": 0.004,
            "macro_cells": 8,
            "min_points": 4,
            "split_step_factor": 1.2,
        },
        "depth": {"threshold": 1.0, "relative_threshold": 0.1},
        # no height: a car's or a robot's differs, and every reading counts as before
        "robot": {"max_step": 0.25, "max_slope_deg": 20.0, "seed_radius": 10.0, "height": None},
        "fused": {
            "point_obstacle_height": 0.25,
            "ground_tolerance": 0.10,
            # a spinning LiDAR's range noise at tens of metres is several centimetres
            "steep_foot_height": 0.05,
            # its ground_tolerance already judges each reading of an obstacle cell
            "floor_clearance": 0.0,
            "bridge_gap_cells": 6.0,
            "fill_gap_cells": 5,
            "depth_edges": False,
            "drop_detection": False,
            "reachability": True,
            # its seeds lie within 10 m of the sensor: the near field changes no label on the
            # KITTI scans, and its search over the 0.4 m grid cost a fifth of a scan's time
            "blind_zone": False,
        },
    },
}

if tuple(PROFILES) != PROFILE_NAMES:  # the command line offers drivable.names' list
    raise ImportError(f"drivable.names.PROFILE_NAMES {PROFILE_NAMES} != {tuple(PROFILES)}")


def _dumped(update: dict) -> dict:
    return {k: v.model_dump() if isinstance(v, BaseModel) else v for k, v in update.items()}


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def make_config(
    profile: str = "tilting-laser", overrides: dict | None = None, source: object = "config"
) -> Config:
    """The profile's configuration with ``overrides`` (nested dict) applied."""
    if not isinstance(profile, str) or profile not in PROFILES:
        raise InputError(source, f"unknown profile {profile!r} (known: {', '.join(PROFILES)})")
    data = _merge(Config().model_dump(), PROFILES[profile])
    data["profile"] = profile
    if overrides:
        data = _merge(data, overrides)
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise InputError(source, validation_message(exc)) from None


def _bounded_float(text: str) -> float:
    if len(text) > MAX_NUMBER_CHARS:
        raise ValueError(f"a number of {len(text)} characters")
    return float(text)


def read_toml_model(path, model: type[BaseModel], kind: str):
    """A hand-written TOML file read and checked as ``model`` (a rig, a robot): a missing or
    unreadable file, bad TOML, or a wrong key, type or value is one :class:`InputError`
    naming the file."""
    text = read_text_file(path, kind)
    try:
        data = tomllib.loads(text, parse_float=_bounded_float)
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: a 4300-digit int
        raise InputError(path, f"{kind} file is not TOML ({_first_line(exc)})") from None
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise InputError(path, validation_message(exc)) from None


def validation_message(exc: ValidationError) -> str:
    """One line from pydantic's error: where, what, and the allowed range."""
    first = exc.errors()[0]
    where = ".".join(str(p) for p in first["loc"])
    msg = first["msg"].removeprefix("Value error, ")
    shown = first.get("input") is not None and not isinstance(first["input"], dict)
    if shown and first["type"] not in ("extra_forbidden", "missing"):
        import reprlib

        bounded = reprlib.Repr()
        bounded.maxlevel, bounded.maxlist, bounded.maxstring, bounded.maxother = 2, 4, 40, 40
        msg += f", got {bounded.repr(first['input'])}"[:80]  # never the whole input
    return f"invalid setting {where}: {msg}" if where else f"invalid settings: {msg}"


def load_config(
    path: str | os.PathLike | None,
    profile: str | None = None,
    default_profile: str = "tilting-laser",
) -> Config:
    """Read a TOML, YAML or JSON config file over a profile. A ``profile`` key in the file
    picks the profile unless ``profile`` is given."""
    overrides: dict = {}
    if path is not None:
        path = Path(path)
        text = read_text_file(path, "config")
        try:
            if path.suffix.lower() in (".yaml", ".yml"):
                overrides = _yaml_without_aliases(text) or {}
            elif path.suffix.lower() == ".json":
                overrides = loads_json(text)
            else:
                overrides = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, json.JSONDecodeError, ValueError, RecursionError) as exc:
            raise InputError(path, f"cannot parse config ({_first_line(exc)})") from None
        except Exception as exc:  # yaml.YAMLError
            raise InputError(path, f"cannot parse config ({_first_line(exc)})") from None
        if not isinstance(overrides, dict):
            raise InputError(path, "config must be a table of settings")
    if profile is not None and profile not in PROFILES:
        raise InputError("--profile", f"unknown profile {profile!r} (known: {', '.join(PROFILES)})")
    chosen = profile or overrides.pop("profile", None) or default_profile
    overrides.pop("profile", None)
    return make_config(chosen, overrides, source=path or "config")


def _yaml_without_aliases(text: str):
    """YAML as ``safe_load`` reads it, but an alias (``*name``) is refused: settings need
    none, and nested aliases expand nine-fold a level (355 bytes took 69 s and 4 GB to
    check before)."""
    import yaml

    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(event, yaml.AliasEvent):
            line = event.start_mark.line + 1 if event.start_mark else "?"
            raise ValueError(f"line {line}: a YAML alias (*{event.anchor}): write the value out")
    return yaml.safe_load(text)


def _first_line(exc: BaseException) -> str:
    # YAML errors repeat the file name and span lines; keep what says where and what
    text = " ".join(str(exc).replace('in "<unicode string>", ', "").split())
    return text[:160] or type(exc).__name__

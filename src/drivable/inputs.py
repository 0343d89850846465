"""What an input path is and how it is loaded: a sweep ``.npz``, a point-cloud file, a bag,
a folder of inputs or a glob. Every command and job asks here, so that a path means the same
everywhere."""

from __future__ import annotations

import glob
from pathlib import Path

from .errors import InputError

PATTERN_CHARS = "*?["


def is_bag(path: Path) -> bool:
    """A ROS 1 ``.bag`` file or a ROS 2 bag folder (one with ``metadata.yaml``)."""
    path = Path(path)
    return path.suffix == ".bag" or (path.is_dir() and (path / "metadata.yaml").is_file())


def opens_as_bag(path: Path, rig) -> bool:
    """Whether ``path`` is classified as a bag: one by its form (:func:`is_bag`), or, with a
    rig, any input that is not a sweep ``.npz`` or a cloud file (a bag's storage file):
    ``--rig`` over a batch opened its sweeps as bags too."""
    from .io import CLOUD_SUFFIXES

    if is_bag(path):
        return True
    suffix = Path(path).suffix.lower()
    return rig is not None and suffix != ".npz" and suffix not in CLOUD_SUFFIXES


def is_truth_file(path: Path) -> bool:
    """A simulator's truth beside its sweeps (``NAME.truth.npz``, a drive's
    ``world_truth.npz``): left out when a folder or a glob is expanded."""
    name = Path(path).name
    return name.endswith(".truth.npz") or name == "world_truth.npz"


def is_pattern(path: Path) -> bool:
    """A glob that names no existing file as it stands."""
    return any(ch in str(path) for ch in PATTERN_CHARS) and not Path(path).exists()


def is_batch(paths: list[Path]) -> bool:
    """Whether the inputs make a batch: several, or a folder of inputs, or a glob."""
    # an existing path is itself, whatever its name holds ("[glob].bin", "x*.bin")
    return len(paths) > 1 or any(
        (Path(p).is_dir() and not is_bag(p)) or is_pattern(Path(p)) for p in paths
    )


def expand_inputs(items: list[Path]) -> list[Path]:
    """Files, folders (the sweeps and clouds in them, sorted; truth files left out, see
    :func:`is_truth_file`), globs
    and bags, in the order given, each once."""
    from .io import CLOUD_SUFFIXES

    suffixes = {".npz", *CLOUD_SUFFIXES}
    out: list[Path] = []
    for item in items:
        text = str(item)
        if any(ch in text for ch in PATTERN_CHARS) and not item.exists():
            matches = [Path(p) for p in sorted(glob.glob(text))]
            if not matches:
                raise InputError(item, "no such file (nor any that matches it as a pattern)")
            out += [p for p in matches if not is_truth_file(p)]
        elif item.is_dir() and not is_bag(item):
            found = sorted(
                p
                for p in item.iterdir()
                if p.is_file() and p.suffix.lower() in suffixes and not is_truth_file(p)
            )
            if not found:
                raise InputError(item, "folder holds no sweep or point-cloud file")
            out += found
        elif item.exists():
            out.append(item)
        else:
            raise InputError(item, "no such file or folder")
    seen, unique = set(), []
    for p in out:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def load_input(path, calibrations=None):
    """A sweep ``.npz`` (with joint angles: its own, or its pwm through ``calibrations``, one
    file per joint) or a point-cloud file. Returns the data and, for a calibrated sweep, the
    joints whose scan plan steps by less than their dead band."""
    from .calibration import load_calibrated_sweep
    from .io import CLOUD_SUFFIXES, read_cloud

    path = Path(path)
    if path.is_dir():
        raise InputError(path, "is a folder; give a sweep .npz or a point-cloud file")
    if path.suffix.lower() == ".npz":
        return load_calibrated_sweep(path, calibrations)
    if path.suffix.lower() in CLOUD_SUFFIXES:
        return read_cloud(path), []
    raise InputError(
        path,
        f"unknown input type '{path.suffix}' (a sweep .npz or a cloud: "
        f"{', '.join(CLOUD_SUFFIXES)})",
    )


def load_sweep(path, calibrations=None):
    """A sweep ``.npz`` only (what ``assemble`` and ``map`` take), as :func:`load_input`."""
    path = Path(path)
    if path.suffix.lower() != ".npz" and not path.is_dir():
        raise InputError(path, "not a sweep .npz (assemble turns a sweep into a cloud)")
    return load_input(path, calibrations)

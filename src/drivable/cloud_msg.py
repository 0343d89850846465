"""``sensor_msgs/PointCloud2`` read as any LiDAR driver writes it: organised (``height`` rows)
or not, x, y, z as float32 or float64 at any offsets, any other fields beside them
(intensity, ring, time), either byte order, rows padded (``row_step`` over ``width *
point_step``). What does not add up is refused with the reason, never half read.

The message is anything with the PointCloud2 fields (a Cyclone DDS sample, a rosbags
message): ``height``, ``width``, ``fields`` (each with ``name``, ``offset``, ``datatype``,
``count``), ``is_bigendian``, ``point_step``, ``row_step``, ``data`` (bytes or uint8 array).
"""

from __future__ import annotations

import numpy as np

from .types import MAX_COORDINATE, Cloud
from .wire import POINT_FIELD_TYPES

# sensor_msgs/PointField datatype -> numpy kind
KINDS = {code: kind for kind, code in POINT_FIELD_TYPES.items()}
# at most this many points a cloud (a 128-beam LiDAR gives about 260 k a turn)
MAX_POINTS = 20_000_000


class CloudRejected(ValueError):
    """A cloud that cannot be read as it says: the message says why, in a few words."""


def decode_cloud(msg, source: str = "cloud") -> Cloud:
    """The cloud's finite points ``[N, 3]`` (float64; NaN points of an organised cloud left
    out, ``index`` the kept points' places in the message), its ``ring`` where the message
    has one (integer), and its ``intensity``."""
    height, width = int(msg.height), int(msg.width)
    step, row_step = int(msg.point_step), int(msg.row_step)
    fields = {}
    for f in msg.fields:
        kind = KINDS.get(int(f.datatype))
        if kind is None:
            raise CloudRejected(f"field '{f.name}' has datatype {f.datatype}, not one of 1-8")
        fields[str(f.name)] = (int(f.offset), kind, max(int(f.count), 1))
    for axis in "xyz":
        if axis not in fields:
            raise CloudRejected(f"no '{axis}' field (fields: {', '.join(fields) or 'none'})")
        if fields[axis][1] not in ("f4", "f8"):
            raise CloudRejected(f"'{axis}' is {fields[axis][1]}, not float32 or float64")
    n = height * width
    if n > MAX_POINTS:
        raise CloudRejected(f"{height} x {width} points, over {MAX_POINTS}")
    for name, (offset, kind, count) in fields.items():
        end = offset + np.dtype(kind).itemsize * count
        if offset < 0 or end > step:
            raise CloudRejected(f"field '{name}' ends at byte {end}, past point_step {step}")
    if n and row_step < width * step:
        raise CloudRejected(f"row_step {row_step} under width x point_step ({width * step})")
    data = msg.data
    buffer = data if isinstance(data, (bytes, bytearray, memoryview)) else np.asarray(data)
    size = len(buffer) if not isinstance(buffer, np.ndarray) else buffer.nbytes
    need = (height - 1) * row_step + width * step if n else 0
    if size < need:
        raise CloudRejected(f"data holds {size} bytes, the header says {need}")
    order = ">" if msg.is_bigendian else "<"
    wanted = [name for name in ("x", "y", "z", "ring", "intensity") if name in fields]
    # one view of the message as records of point_step bytes, rows row_step apart: each
    # field read where it lies, with no copy until the cast
    layout = np.dtype(
        {
            "names": wanted,
            "formats": [order + fields[name][1] for name in wanted],
            "offsets": [fields[name][0] for name in wanted],
            "itemsize": step,
        }
    )
    records = (
        np.ndarray((height, width), layout, buffer, 0, (row_step, step))
        if n
        else np.zeros((0, 0), layout)
    )

    def column(name: str) -> np.ndarray:
        return records[name].reshape(n)

    points = np.empty((n, 3), np.float64)
    for k, axis in enumerate("xyz"):
        points[:, k] = column(axis)
    keep = None
    # min and max are NaN or infinite exactly where some coordinate is: a dense cloud
    # (the usual) needs no N x 3 mask
    if n and not (np.isfinite(points.min()) and np.isfinite(points.max())):
        keep = np.flatnonzero(np.isfinite(points).all(axis=1))  # no return: no point
        points = points[keep]
    if len(points) and max(-points.min(), points.max()) > MAX_COORDINATE:
        raise CloudRejected(f"a coordinate beyond {MAX_COORDINATE:g} m")
    ring = intensity = None
    if "ring" in fields and fields["ring"][1][0] in "iu":
        ring = column("ring").astype(np.int64)
        ring = ring if keep is None else ring[keep]
    if "intensity" in fields:
        intensity = column("intensity").astype(np.float32)
        intensity = intensity if keep is None else intensity[keep]
    return Cloud(points, keep, n, ring=ring, intensity=intensity, source=source)

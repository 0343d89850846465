"""The layouts drivable's results take on the wire, written once for every writer: ROS 2 over
DDS (:mod:`drivable.runtime.ros2`), MCAP bags (:mod:`drivable.bag.results`) and the Foxglove
view (:mod:`drivable.runtime.foxglove_view`).

- A labelled cloud: x, y, z float32 and a uint8 label, 13 bytes a point, little-endian
  (``sensor_msgs/PointCloud2`` with ``point_step`` 13).
- An occupancy grid: nav2's values, 0 free, 100 occupied, -1 unknown (``nav_msgs/
  OccupancyGrid``, as ``map_server`` gives them).
- The Foxglove view's cloud and grid: the label with its colour (RGBA) beside it.
"""

from __future__ import annotations

import numpy as np

from .labels import Label

# sensor_msgs/PointField datatypes (the message's constants)
POINT_FIELD_TYPES = {"i1": 1, "u1": 2, "i2": 3, "u2": 4, "i4": 5, "u4": 6, "f4": 7, "f8": 8}

LABELLED_POINT = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "u1")])
POINT_STEP = LABELLED_POINT.itemsize  # 13
XYZ_POINT = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4")])

# the Foxglove view: a point with its colour, a grid cell with its colour
_RGBA = [("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1")]
FOXGLOVE_POINT = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), *_RGBA, ("label", "u1")])
FOXGLOVE_CELL = np.dtype([*_RGBA, ("label", "u1")])

# nav2's occupancy values (nav_msgs/OccupancyGrid)
FREE, OCCUPIED, UNKNOWN = 0, 100, -1


def fields_of(dtype: np.dtype) -> list[tuple[str, int, str]]:
    """Each field of a layout as ``(name, byte offset, kind)``, kind as numpy spells it
    without the byte order (``f4``, ``u1``).

    >>> fields_of(LABELLED_POINT)
    [('x', 0, 'f4'), ('y', 4, 'f4'), ('z', 8, 'f4'), ('label', 12, 'u1')]
    """
    return [(name, off, dt.str[1:]) for name, (dt, off) in dtype.fields.items()]


def pack_points(points: np.ndarray, labels: np.ndarray | None = None) -> np.ndarray:
    """``points [N, 3]`` (and ``labels [N]``) as records of :data:`LABELLED_POINT` (or
    :data:`XYZ_POINT` without labels)."""
    xyz = np.ascontiguousarray(points, "<f4")
    if labels is None:
        return xyz.view(XYZ_POINT).reshape(len(xyz))
    # the 12 bytes of x y z as one element a record: 0.4 ms for 120k points, where field by
    # field into 13-byte records took 1.2 ms
    rec = np.empty(len(xyz), [("xyz", "V12"), ("label", "u1")])
    rec["xyz"] = xyz.view("V12").reshape(len(xyz))
    rec["label"] = labels
    return rec.view(LABELLED_POINT)


def pack_coloured(layout: np.dtype, labels: np.ndarray, colours: np.ndarray, points=None):
    """Records of a Foxglove layout: each label with its colour (``colours [4, 4]`` RGBA by
    label) and, for :data:`FOXGLOVE_POINT`, the point."""
    rec = np.empty(labels.shape, layout)
    rgba = colours[labels]
    for k, (name, _) in enumerate(_RGBA):
        rec[name] = rgba[..., k]
    rec["label"] = labels
    if points is not None:
        rec["x"], rec["y"], rec["z"] = points[:, 0], points[:, 1], points[:, 2]
    return rec


def occupancy_values(labels: np.ndarray, cost: np.ndarray | None = None) -> np.ndarray:
    """Cell labels -> nav2's occupancy values (int8): drivable 0 (or, with ``cost``, its
    graded cost 0-99), obstacle 100, else -1.

    >>> occupancy_values(np.array([0, 1, 2, 3], np.uint8)).tolist()
    [-1, 0, 100, -1]
    >>> occupancy_values(np.array([1, 1, 2], np.uint8), np.array([0.0, 42.0, 100.0])).tolist()
    [0, 42, 100]
    """
    out = np.full(labels.shape, UNKNOWN, np.int8)
    drivable = labels == Label.DRIVABLE
    out[drivable] = FREE
    if cost is not None:
        graded = np.clip(np.nan_to_num(np.asarray(cost, np.float64), nan=0.0), 0.0, 99.0)
        out[drivable] = np.rint(graded[drivable]).astype(np.int8)
    out[labels == Label.OBSTACLE] = OCCUPIED
    return out

"""The live view: the labelled cloud, the map and the robot's pose on a Foxglove WebSocket
server on this machine (``pip install 'drivable[live]'``; the Foxglove app connects to
``ws://127.0.0.1:PORT``), and the same channels recorded to an MCAP file where asked.

Channels: ``/drivable/points`` (PointCloud: x y z float32, the label's colour as red green
blue alpha uint8, and the label), ``/drivable/map`` (Grid: one uint8 label a cell, its colour
beside) and ``/tf`` (FrameTransforms ``odom`` -> ``base_link`` -> ``drivable_laser``, the
cloud's frame: the laser's centre at rest).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..labels import LABEL_COLOURS
from ..wire import FOXGLOVE_CELL, FOXGLOVE_POINT, fields_of, pack_coloured
from .bus import Module
from .messages import LabelledCloud, OccupancyGrid
from .ros2 import CLOUD_FRAME

_COLOUR = np.zeros((256, 4), np.uint8)
for _label, _rgb in LABEL_COLOURS.items():
    _COLOUR[int(_label)] = (*_rgb, 255)


def _stamp(fm, seconds: float):
    sec = math.floor(seconds)
    return fm.Timestamp(sec=int(sec), nsec=int((seconds - sec) * 1e9))


def _identity(fm):
    return fm.Pose(
        position=fm.Vector3(x=0.0, y=0.0, z=0.0),
        orientation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
    )


def _transform(fm, stamp: float, parent: str, child: str, x, y, z, yaw: float = 0.0):
    """``child`` in ``parent``: translated by (x, y, z), turned by ``yaw`` about z."""
    return fm.FrameTransform(
        timestamp=_stamp(fm, stamp),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=fm.Vector3(x=float(x), y=float(y), z=float(z)),
        rotation=fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
    )


def _fields(fm, layout) -> list:
    nt = fm.PackedElementFieldNumericType
    kinds = {"f4": nt.Float32, "u1": nt.Uint8}
    return [
        fm.PackedElementField(name=name, offset=off, type=kinds[kind])
        for name, off, kind in fields_of(layout)
    ]


def point_cloud(fm, points: np.ndarray, labels: np.ndarray, stamp: float):
    """A Foxglove PointCloud: 12 bytes of x y z, 4 of colour, 1 of label (17 a point)."""
    rec = pack_coloured(FOXGLOVE_POINT, labels, _COLOUR, points)
    fields = _fields(fm, FOXGLOVE_POINT)
    return fm.PointCloud(
        timestamp=_stamp(fm, stamp),
        frame_id=CLOUD_FRAME,
        pose=_identity(fm),
        point_stride=rec.dtype.itemsize,
        fields=fields,
        data=rec.tobytes(),
    )


def grid(fm, labels: np.ndarray, origin, resolution: float, stamp: float):
    """A Foxglove Grid from the map's corner, row-major from it: the label, then its colour."""
    h, w = labels.shape
    rec = pack_coloured(FOXGLOVE_CELL, labels, _COLOUR)
    fields = _fields(fm, FOXGLOVE_CELL)
    pose = fm.Pose(
        position=fm.Vector3(x=float(origin[0]), y=float(origin[1]), z=0.0),
        orientation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
    )
    return fm.Grid(
        timestamp=_stamp(fm, stamp),
        frame_id="odom",
        pose=pose,
        column_count=w,
        cell_size=fm.Vector2(x=float(resolution), y=float(resolution)),
        row_stride=w * FOXGLOVE_CELL.itemsize,
        cell_stride=FOXGLOVE_CELL.itemsize,
        fields=fields,
        data=rec.tobytes(),
    )


class FoxgloveModule(Module):
    """Serves the channels on ``127.0.0.1:port`` (0: a free port, in :attr:`port` once
    started) and records them to ``mcap`` where given."""

    subscriptions = (LabelledCloud, OccupancyGrid)

    def __init__(self, port: int = 8765, *, host: str = "127.0.0.1", mcap=None, replace=False):
        super().__init__("foxglove")
        try:
            import foxglove
            import foxglove.channels as fc
        except ImportError:
            raise InputError(
                "--foxglove", "the live view needs foxglove-sdk: pip install 'drivable[live]'"
            ) from None

        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name="drivable", host=host, port=port, context=self.context
            )
        except Exception as exc:  # the port taken, most often
            raise InputError(f"{host}:{port}", f"the live view cannot listen ({exc})") from None
        self.port = self.server.port
        self.recording, self.record_to = None, None
        if mcap:
            mcap = Path(mcap)
            if mcap.exists() and not replace:
                self.server.stop()
                raise InputError(mcap, "exists; give another path, or replace it (--replace)")
            # recorded beside, renamed over the old one when it ends: never half of each
            self.record_to = mcap
            self.record_tmp = mcap.parent / f".{mcap.name}.{os.getpid()}.tmp"
            self.recording = foxglove.open_mcap(
                self.record_tmp, allow_overwrite=True, context=self.context
            )
        self.cloud = fc.PointCloudChannel("/drivable/points", context=self.context)
        self.map = fc.GridChannel("/drivable/map", context=self.context)
        self.tf = fc.FrameTransformChannel("/tf", context=self.context)

    def handle(self, message) -> None:
        import foxglove.messages as fm

        now = time.time()
        if isinstance(message, OccupancyGrid):
            self.map.log(grid(fm, message.labels, message.origin, message.resolution, now))
            return
        cloud = message.result.cloud
        labels = cloud.per_point(message.result.point_labels)
        self.cloud.log(point_cloud(fm, cloud.points, labels, now))
        x, y, yaw = message.pose
        if message.sensor_height is not None:
            up = message.sensor_height  # the cloud frame: the laser's centre at rest
            self.tf.log(_transform(fm, now, "base_link", CLOUD_FRAME, 0.0, 0.0, up))
        self.tf.log(_transform(fm, now, "odom", "base_link", x, y, 0.0, yaw))

    def on_stop(self) -> None:
        if self.recording is not None:
            self.recording.close()
            os.replace(self.record_tmp, self.record_to)
        self.server.stop()

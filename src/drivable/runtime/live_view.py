"""The robot's live view in a browser (thesis Fig. 4.10: the current 2-D scan over the map):
``drivable run ... --view`` serves ``drivable view``'s page on 127.0.0.1 and pushes to it over
a websocket, on the same port (``pip install 'drivable[live]'``: websockets):

- ``map``: the fused map as it grows (header: ``shape``, ``origin``, ``resolution``,
  ``sweeps``, ``z``; payload one uint8 label a cell, row by row from the map's corner);
- ``cloud``: the newest sweep's labelled cloud in the odometry frame (header: ``sweep``,
  ``count``; payload ``count`` x, y, z float32, then ``count`` uint8 labels), at most
  :data:`MAX_POINTS` points (every k-th beyond);
- ``scan``: the current 2-D scan's readings in the odometry frame (float32 x, y, z) and the
  robot's ``pose`` (x, y, yaw).

Each message is 4 bytes little-endian (the JSON header's length), the header, the payload.
The module never waits on a browser: it keeps the newest of each kind, and each client's own
thread sends what it has not had yet, dropping what a slow client missed; one that goes away
costs the robot nothing.
"""

from __future__ import annotations

import json
import logging
import struct
import threading
from importlib import resources

import numpy as np

from ..errors import InputError
from .bus import Module
from .messages import JointState, LabelledCloud, LaserScan, OccupancyGrid

MAX_POINTS = 200_000  # a browser draws this many at ease; a sweep of the nod has ~50 000
PAGES = {"/": "index.html", "/index.html": "index.html", "/viewer.js": "viewer.js"}


_QUIET = logging.getLogger("drivable.live_view")
_QUIET.addHandler(logging.NullHandler())
_QUIET.propagate = False


def pack(kind: str, header: dict, payload: bytes = b"") -> bytes:
    """One message of the live view: header length, JSON header (with ``kind``), payload."""
    text = json.dumps({"kind": kind, **header}).encode()
    return struct.pack("<I", len(text)) + text + payload


def unpack(message: bytes) -> tuple[dict, bytes]:
    (n,) = struct.unpack_from("<I", message)
    return json.loads(message[4 : 4 + n]), message[4 + n :]


def _placed(points: np.ndarray, pose, lift: float) -> np.ndarray:
    """Points of the robot's frame (lifted by ``lift`` to the ground's zero) at ``pose``
    (x, y, yaw) in the odometry frame."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # R(yaw)^T, rows of points
    return points @ turn + np.array([x, y, lift])


def _odom_points(message: LabelledCloud, base_height: float) -> tuple[np.ndarray, np.ndarray]:
    """The result's points and labels in the odometry frame, z from the ground: a placed
    sweep's are there already; a standing one's are turned and moved to its pose and lifted
    by the laser's height."""
    result = message.result
    cloud = result.cloud
    points = np.asarray(cloud.points, np.float64)
    labels = cloud.per_point(result.point_labels)
    if not getattr(result, "placed", False):
        points = _placed(points, message.pose, base_height)
    if len(points) > MAX_POINTS:
        keep = slice(None, None, -(-len(points) // MAX_POINTS))
        points, labels = points[keep], labels[keep]
    return points.astype(np.float32), np.asarray(labels, np.uint8)


class LiveViewModule(Module):
    """Serves the page and the websocket on ``host:port`` (0: a free port, in :attr:`port`);
    ``mount`` places the current scan (its joints, then the robot's newest pose)."""

    subscriptions = (LabelledCloud, OccupancyGrid, LaserScan, JointState)

    def __init__(self, port: int = 8000, *, mount=None, host: str = "127.0.0.1"):
        super().__init__("live view")
        try:
            from websockets.sync.server import serve
        except ImportError:
            raise InputError(
                "--view", "the live view needs websockets: pip install 'drivable[live]'"
            ) from None
        self.mount = mount
        self.pose = (0.0, 0.0, 0.0)
        self.base_height = 0.0 if mount is None else float(mount.sensor_height or 0.0)
        self.newest: dict[str, tuple[int, bytes]] = {}  # kind -> (version, message)
        self.version = 0
        self.changed = threading.Condition()
        self.clients = 0
        self.sent = 0  # messages sent to all clients, in all
        self._scan: LaserScan | None = None
        try:
            self.server = serve(
                self._client,
                host,
                port,
                process_request=self._page,
                compression=None,
                logger=_QUIET,  # a browser that goes away mid-handshake is not an error
                open_timeout=10,
            )
        except OSError as exc:  # the port taken, most often
            raise InputError(f"{host}:{port}", f"the live view cannot listen ({exc})") from None
        self.host, self.port = host, self.server.socket.getsockname()[1]
        threading.Thread(target=self.server.serve_forever, name="live view", daemon=True).start()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    # ------------------------------------------------------------------ the robot's side
    def _keep(self, kind: str, message: bytes) -> None:
        with self.changed:
            self.version += 1
            self.newest[kind] = (self.version, message)
            self.changed.notify_all()

    def handle(self, message) -> None:
        if isinstance(message, OccupancyGrid):
            labels = np.ascontiguousarray(message.labels, np.uint8)
            header = {
                "shape": list(labels.shape),
                "origin": [float(v) for v in message.origin],
                "resolution": float(message.resolution),
                "sweeps": int(message.sweeps),
                "z": 0.0,
            }
            self._keep("map", pack("map", header, labels.tobytes()))
        elif isinstance(message, LabelledCloud):
            self.pose = tuple(float(v) for v in message.pose)
            height = message.sensor_height
            points, labels = _odom_points(message, self.base_height if height is None else height)
            header = {"sweep": int(message.request_id), "count": len(labels)}
            self._keep("cloud", pack("cloud", header, points.tobytes() + labels.tobytes()))
        elif isinstance(message, LaserScan):
            self._scan = message
        elif isinstance(message, JointState) and self._pairs(message):
            self._keep("scan", self._scan_message(self._scan, message.positions_rad))

    def _pairs(self, joints: JointState) -> bool:
        """The joints of the newest scan (they share its stamp), and a mount to place it."""
        scan = self._scan
        return scan is not None and self.mount is not None and abs(joints.stamp - scan.stamp) < 1e-6

    def _scan_message(self, scan: LaserScan, joints_rad) -> bytes:
        from ..geometry import beam_directions, chain_transforms

        ranges = np.asarray(scan.ranges, np.float64)
        angles = scan.angle_min + scan.angle_increment * np.arange(ranges.size)
        rot, trans = chain_transforms(self.mount, np.asarray(joints_rad, float)[None, :])
        dirs = beam_directions(rot, angles)[0]
        ok = np.isfinite(ranges) & (ranges > 0.02)
        world = _placed(trans[0] + dirs[ok] * ranges[ok, None], self.pose, self.base_height)
        header = {"pose": [float(v) for v in self.pose]}
        return pack("scan", header, world.astype(np.float32).tobytes())

    def on_stop(self) -> None:
        with self.changed:
            self.newest["stop"] = (self.version + 1, b"")
            self.changed.notify_all()
        self.server.shutdown()

    # ------------------------------------------------------------------ a browser's side
    def _page(self, connection, request):
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        from ..view import own_host

        # against DNS rebinding: only this server's own names are answered
        if not own_host(request.headers.get_all("Host"), self.port):
            return Response(421, "Misdirected Request", Headers([("Content-Length", "0")]), b"")
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            # a browser sends its page's origin: only this server's own pages may watch the
            # robot (a tool that is no browser sends none)
            origins = request.headers.get_all("Origin")
            own = (f"http://127.0.0.1:{self.port}", f"http://localhost:{self.port}")
            if len(origins) > 1 or (origins and origins[0] not in own):
                return Response(403, "Forbidden", Headers([("Content-Length", "0")]), b"")
            return None  # the websocket's handshake goes on
        if path == "/data/mode":
            body, kind = b"live", "text/plain"
        elif path in PAGES:
            body = resources.files("drivable.web").joinpath(PAGES[path]).read_bytes()
            kind = "text/html" if path != "/viewer.js" else "text/javascript"
        else:
            return Response(404, "Not Found", Headers([("Content-Length", "0")]), b"")
        headers = Headers(
            [
                ("Content-Type", kind),
                ("Content-Length", str(len(body))),
                ("Cache-Control", "no-store"),
            ]
        )
        return Response(200, "OK", headers, body)

    def _client(self, connection) -> None:
        """One browser: everything newest at once, then each change as it comes."""
        from websockets.exceptions import ConnectionClosed

        had: dict[str, int] = {}
        with self.changed:
            self.clients += 1
        try:
            while True:
                with self.changed:
                    self.changed.wait_for(
                        lambda: any(had.get(k) != v for k, (v, _) in self.newest.items()), 1.0
                    )
                    due = [(k, v, m) for k, (v, m) in self.newest.items() if had.get(k) != v]
                if any(k == "stop" for k, _, _ in due):
                    return
                for kind, version, message in sorted(due, key=lambda d: d[1]):
                    connection.send(message)
                    had[kind] = version
                    self.sent += 1
        except ConnectionClosed:
            return
        finally:
            with self.changed:
                self.clients -= 1

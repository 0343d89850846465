"""``drivable view DIR``: the labelled cloud and the grid of a ``classify`` folder in 3-D, in a
browser, served on localhost from files that ship with the package (three.js bundled; no
CDN, no network)."""

from __future__ import annotations

import json
import threading
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import InputError
from .labels import Label

STATIC = ("index.html", "viewer.js")


def view_data(directory: Path) -> dict[str, bytes]:
    """The page's data from a ``classify`` folder: ``points.bin`` (float32 x, y, z),
    ``labels.bin`` (uint8 per point), ``grid.json`` and ``summary.json``."""
    directory = Path(directory)
    for name in ("points.ply", "grid.npz", "summary.json"):
        if not (directory / name).is_file():
            raise InputError(
                directory,
                f"no {name}: not a drivable classify folder (written by drivable classify or demo)",
            )
    from .io import ply

    fields = ply.read(directory / "points.ply")
    # georeferenced: drawn relative to the grid's origin, where float32 (what the browser
    # draws) holds centimetres
    shift = np.zeros(3)
    if ply.needs_double(fields["points"]):
        with np.load(directory / "grid.npz") as z:
            shift = np.append(np.asarray(z["origin"], np.float64), 0.0)
    points = np.asarray(fields["points"] - shift, np.float32)
    labels = np.asarray(fields.get("label", np.zeros(len(points))), np.uint8)
    with np.load(directory / "grid.npz") as z:
        grid_labels, origin, res = z["labels"], z["origin"], float(z["resolution"])
    ground = points[labels == Label.DRIVABLE, 2]
    z_ground = float(np.median(ground)) if ground.size else float(np.median(points[:, 2]))
    grid = {
        "labels": grid_labels.reshape(-1).astype(int).tolist(),
        "shape": list(grid_labels.shape),
        "origin": [float(origin[0] - shift[0]), float(origin[1] - shift[1])],
        "resolution": res,
        "z": z_ground,
    }
    return {
        "points.bin": points.tobytes(),
        "labels.bin": labels.tobytes(),
        "grid.json": json.dumps(grid).encode(),
        "summary.json": (directory / "summary.json").read_bytes(),
    }


class _Handler(SimpleHTTPRequestHandler):
    def __init__(self, *args, data: dict, **kw):
        self._data = data
        super().__init__(*args, **kw)

    def do_GET(self):
        path = self.path.split("?", 1)[0].lstrip("/") or "index.html"
        if path.startswith("data/") and path[5:] in self._data:
            body = self._data[path[5:]]
            ctype = "application/json" if path.endswith(".json") else "application/octet-stream"
        elif path in STATIC:
            body = resources.files("drivable.web").joinpath(path).read_bytes()
            ctype = "text/html" if path.endswith(".html") else "text/javascript"
        else:
            self.send_error(404)
            return
        self.send_response(200)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):  # quiet: the CLI prints the address once
        pass


def serve(directory: Path, port: int = 0, host: str = "127.0.0.1") -> ThreadingHTTPServer:
    """A server for the view of ``directory`` on localhost (``port`` 0: a free one). Call
    ``serve_forever()`` on it, or run it in a thread."""
    server = ThreadingHTTPServer((host, port), partial(_Handler, data=view_data(directory)))
    return server


def serve_in_thread(directory: Path, port: int = 0) -> tuple[ThreadingHTTPServer, str]:
    server = serve(directory, port)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    host, port = server.server_address[:2]
    return server, f"http://{host}:{port}/"

"""``drivable view DIR``: the labelled cloud and the grid of a ``classify`` folder in 3-D, in a
browser, served on localhost from files that ship with the package (three.js bundled; no
CDN, no network)."""

from __future__ import annotations

import contextlib
import json
import threading
from functools import partial
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import InputError
from .labels import Label

STATIC = ("index.html", "viewer.js")


# the browser holds about 5 bytes a cell (its texture and the labels) and WebGL textures
# are at most 16384 texels a side on common GPUs: larger grids are refused, not drawn
MAX_SIDE = 16384
MAX_CELLS = 25_000_000


def _npz_header(path: Path, key: str) -> tuple[tuple[int, ...], np.dtype]:
    """The shape and dtype of ``key`` in an ``.npz``, read from its header without
    decompressing the array."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf, zf.open(f"{key}.npy") as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
            else:
                shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
    except KeyError:
        raise InputError(path, f"has no '{key}' array: not a drivable grid.npz") from None
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise InputError(path, f"is not a readable .npz ({type(exc).__name__})") from None
    return tuple(int(n) for n in shape), np.dtype(dtype)


def _grid_of(path: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """``grid.npz``'s labels, origin and resolution, each checked before it is loaded."""
    shape, dtype = _npz_header(path, "labels")
    if len(shape) != 2 or dtype.kind not in "ui":
        raise InputError(path, f"'labels' must be a 2-D integer array, got {dtype} {shape}")
    h, w = shape
    if h > MAX_SIDE or w > MAX_SIDE or h * w > MAX_CELLS:
        raise InputError(
            path,
            f"grid of {h} x {w} cells is too large to draw (at most {MAX_SIDE} a side and "
            f"{MAX_CELLS} cells)",
        )
    from ._memory import check_memory

    check_memory(h * w * (dtype.itemsize + 2), path, f"the view of {h} x {w} cells", "crop it")
    for key in ("origin", "resolution"):
        key_shape, key_dtype = _npz_header(path, key)
        if key_dtype.kind not in "uif" or int(np.prod(key_shape)) != (2 if key == "origin" else 1):
            raise InputError(
                path, f"'{key}' must be {'two numbers' if key == 'origin' else 'a number'}"
            )
    from .io.npz import read_npz

    z = read_npz(path, keys=("labels", "origin", "resolution"))  # what it holds, checked
    labels, origin, res = (
        z["labels"],
        np.asarray(z["origin"], float).reshape(2),
        z["resolution"],
    )
    res = float(np.asarray(res).reshape(()))
    if not (np.isfinite(res) and res > 0) or not np.isfinite(origin).all():
        raise InputError(path, "'resolution' must be a positive number and 'origin' finite")
    return labels, origin, res


def view_data(directory: Path) -> dict[str, bytes]:
    """The page's data from a ``classify`` folder: ``points.bin`` (float32 x, y, z),
    ``labels.bin`` (uint8 per point), ``grid_labels.bin`` (uint8 per cell, row by row),
    ``grid.json`` (its shape, origin, resolution) and ``summary.json``. Everything is
    checked, and its size bounded, before it is loaded."""
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(directory, "is not a folder (give a drivable classify or demo folder)")
    for name in ("points.ply", "grid.npz", "summary.json"):
        if not (directory / name).is_file():
            raise InputError(
                directory,
                f"no {name}: not a drivable classify folder (written by drivable classify or demo)",
            )
    grid_labels, origin, res = _grid_of(directory / "grid.npz")
    from ._memory import check_memory
    from .io import ply

    ply_bytes = (directory / "points.ply").stat().st_size
    check_memory(4 * ply_bytes, directory / "points.ply", "the view's cloud", "classify a crop")
    summary_bytes = (directory / "summary.json").read_bytes()
    try:
        from .io.text import loads_json

        summary = loads_json(summary_bytes[:10_000_000].decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        summary = None
    if not isinstance(summary, dict):
        raise InputError(directory / "summary.json", "is not a drivable summary (a JSON object)")
    fields = ply.read(directory / "points.ply")
    # georeferenced: drawn relative to the grid's origin, where float32 (what the browser
    # draws) holds centimetres
    shift = np.zeros(3)
    if ply.needs_double(fields["points"]):
        shift = np.append(origin, 0.0)
    points = np.asarray(fields["points"] - shift, np.float32)
    labels = np.asarray(fields.get("label", np.zeros(len(points))), np.uint8)
    ground = points[labels == Label.DRIVABLE, 2]
    z_ground = float(np.median(ground)) if ground.size else float(np.median(points[:, 2]))
    grid = {
        "shape": list(grid_labels.shape),
        "origin": [float(origin[0] - shift[0]), float(origin[1] - shift[1])],
        "resolution": res,
        "z": z_ground if np.isfinite(z_ground) else 0.0,
    }
    return {
        "points.bin": points.tobytes(),
        "labels.bin": labels.tobytes(),
        "grid_labels.bin": np.clip(grid_labels, 0, 255).astype(np.uint8).tobytes(),
        "grid.json": json.dumps(grid).encode(),
        "summary.json": summary_bytes,
    }


def own_host(values: list[str], port: int) -> bool:
    """Whether a request's ``Host`` headers name this server: exactly one, ``127.0.0.1`` or
    ``localhost`` at its port (against DNS rebinding: a page of another site whose name
    was pointed at 127.0.0.1 sends its own name)."""
    return len(values) == 1 and values[0] in (f"127.0.0.1:{port}", f"localhost:{port}")


class _Handler(BaseHTTPRequestHandler):
    """The view's own files and data, nothing else: no file of the working folder is ever
    served (a base handler, not a file server), every method checks ``Host``."""

    timeout = 10  # s: a client that stalls is dropped, not waited for

    def __init__(self, *args, data: dict, **kw):
        self._data = data
        super().__init__(*args, **kw)

    def handle(self):
        # a client gone or stalled: nothing to say
        with contextlib.suppress(ConnectionError, TimeoutError):
            super().handle()

    def do_GET(self):
        self._answer(body=True)

    def do_HEAD(self):
        self._answer(body=False)

    def _answer(self, body: bool) -> None:
        port = self.server.server_address[1]
        if not own_host(self.headers.get_all("Host") or [], port):
            self.send_error(421, "Misdirected Request")
            return
        path = self.path.split("?", 1)[0].lstrip("/") or "index.html"
        if path.startswith("data/") and path[5:] in self._data:
            content = self._data[path[5:]]
            ctype = "application/json" if path.endswith(".json") else "application/octet-stream"
        elif path in STATIC:
            content = resources.files("drivable.web").joinpath(path).read_bytes()
            ctype = "text/html" if path.endswith(".html") else "text/javascript"
        else:
            self.send_error(404)
            return
        self.send_response(200)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(content)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        if body:
            self.wfile.write(content)

    def log_message(self, *args):  # quiet: the CLI prints the address once
        pass


class _Server(ThreadingHTTPServer):
    def handle_error(self, request, client_address):
        import sys

        # a client that goes away or stalls costs its own request, never a traceback
        if not isinstance(sys.exc_info()[1], (ConnectionError, TimeoutError)):
            super().handle_error(request, client_address)


def serve(directory: Path, port: int = 0, host: str = "127.0.0.1") -> ThreadingHTTPServer:
    """A server for the view of ``directory`` on localhost (``port`` 0: a free one). Call
    ``serve_forever()`` on it, or run it in a thread."""
    server = _Server((host, port), partial(_Handler, data=view_data(directory)))
    return server


def serve_in_thread(directory: Path, port: int = 0) -> tuple[ThreadingHTTPServer, str]:
    server = serve(directory, port)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    host, port = server.server_address[:2]
    return server, f"http://{host}:{port}/"

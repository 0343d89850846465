"""Whole datasets on Dask (``dask.distributed``): ``drivable classify INPUT... --out DIR``.

Each input (a sweep, a cloud, a bag with ``--rig``) is one task that writes its own output
folder ``DIR/NAME/`` atomically and sends back only a small summary, never a cloud. The
run goes on a local cluster started for it (``--workers N``, default all cores) or an
existing one (``--scheduler tcp://HOST:PORT``). ``DIR/index.json`` maps each input to its
folder, status, seconds and counts.

- A rerun skips the inputs whose folders are complete, and says how many.
- A bad input is recorded with its one-line error, and the others go on.
- A worker that dies costs only its tasks: the scheduler runs them again elsewhere, and
  what it left half-written is removed at the end.
"""

from __future__ import annotations

import glob
import json
import os
import shutil
import time
from pathlib import Path

from .errors import InputError
from .io._atomic import MARKER, atomic_output_dir, json_text, write_json_atomic

INDEX = "index.json"
BATCH_KIND = "batch"


def _is_bag(path: Path) -> bool:
    return path.suffix == ".bag" or (path.is_dir() and (path / "metadata.yaml").is_file())


def expand_inputs(items: list[Path]) -> list[Path]:
    """Files, folders (the sweeps and clouds in them, sorted; truth files left out), globs
    and bags, in the order given, each once."""
    from .io import CLOUD_SUFFIXES

    suffixes = {".npz", *CLOUD_SUFFIXES}
    out: list[Path] = []
    for item in items:
        text = str(item)
        if any(ch in text for ch in "*?[") and not item.exists():
            matches = [Path(p) for p in sorted(glob.glob(text))]
            if not matches:
                raise InputError(item, "no such file (nor any that matches it as a pattern)")
            out += [p for p in matches if not p.name.endswith(".truth.npz")]
        elif item.is_dir() and not _is_bag(item):
            found = sorted(
                p
                for p in item.iterdir()
                if p.is_file()
                and p.suffix.lower() in suffixes
                and not p.name.endswith(".truth.npz")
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


def output_names(inputs: list[Path]) -> list[str]:
    """One folder name per input: its stem, with its parents' names where stems repeat."""
    names = [p.stem if p.suffix else p.name for p in inputs]
    for depth in range(1, 6):
        counts: dict = {}
        for n in names:
            counts[n] = counts.get(n, 0) + 1
        if all(c == 1 for c in counts.values()):
            break
        names = [
            "_".join([*p.parts[-1 - depth : -1], p.stem if p.suffix else p.name])
            if counts[n] > 1
            else n
            for p, n in zip(inputs, names)
        ]
    return names


def is_complete(folder: Path) -> bool:
    """A folder an earlier run finished: our marker, and every file it lists."""
    try:
        marker = json.loads((folder / MARKER).read_text())
        return all((folder / f).is_file() for f in marker["files"])
    except (OSError, ValueError, KeyError, TypeError):
        return False


def classify_one(
    path: str, out: str, method: str, settings: dict, pictures: str, rig: str | None
) -> dict:
    """One task: classify ``path`` into the folder ``out``; returns its summary (small).
    ``settings``: ``config`` (a file), ``profile`` and ``sensor_height``, applied over the
    profile the input's type gets."""
    from ._threads import set_threads

    set_threads(1)  # a worker per core already: its kernels stay on its own
    t0 = time.perf_counter()
    try:
        p = Path(path)
        if rig is not None or _is_bag(p):
            from .bag.pipeline import classify_bag
            from .bag.rig import read_rig

            if rig is None:
                raise InputError(p, "a bag needs --rig RIG.toml")
            summary = classify_bag(
                p,
                read_rig(rig),
                Path(out),
                method=method,
                config=_config(settings, "tilting-laser"),
                pictures=pictures,
            )
            counts = {"sweeps": len(summary["sweeps"])}
        else:
            from .outputs import write_result
            from .pipeline import classify, default_profile, load_input

            data, _ = load_input(p, None)
            result = classify(data, method, config=_config(settings, default_profile(data)))
            with atomic_output_dir(out) as tmp:
                write_result(result, tmp, source=path, pictures=pictures)
            counts = result.counts()
        return {"status": "done", "seconds": time.perf_counter() - t0, "counts": counts}
    except InputError as exc:
        return {"status": "failed", "seconds": time.perf_counter() - t0, "error": str(exc)}


def _config(settings: dict, default: str):
    from .config import load_config

    cfg = load_config(settings.get("config"), settings.get("profile"), default)
    if settings.get("sensor_height") is not None:
        cfg = cfg.model_copy(
            update={
                "robot": cfg.robot.model_copy(update={"sensor_height": settings["sensor_height"]})
            }
        )
    return cfg


def _client(workers: int | None, scheduler: str | None):
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--workers", "batches need dask: pip install 'drivable[batch]'") from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout=10), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(scheduler, f"cannot reach the Dask scheduler ({exc})") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
    )
    return Client(cluster), cluster


def check_batch_folder(out: Path) -> None:
    """The batch folder: new, empty, or one an earlier batch wrote (its marker)."""
    if not out.exists():
        return
    if not out.is_dir():
        raise InputError(out, "exists and is not a folder; choose another --out")
    if not any(out.iterdir()):
        return
    try:
        kind = json.loads((out / MARKER).read_text()).get("kind")
    except (OSError, ValueError, AttributeError):
        kind = None
    if kind != BATCH_KIND:
        raise InputError(out, "exists and is not a drivable batch folder; choose another --out")


def run_batch(
    inputs: list[Path],
    out: Path,
    *,
    method: str = "fused",
    settings: dict | None = None,
    pictures: str = "fast",
    workers: int | None = None,
    scheduler: str | None = None,
    rig: Path | None = None,
    progress=None,
) -> dict:
    """Classify every input into ``out/NAME/`` on Dask; returns the index (also written to
    ``out/index.json``). ``progress(done, total)`` is called as tasks finish."""
    out = Path(out)
    check_batch_folder(out)
    names = output_names(inputs)
    index, todo = {}, []
    for path, name in zip(inputs, names):
        if is_complete(out / name):
            index[str(path)] = {"output": name, "status": "skipped (complete)"}
        else:
            todo.append((path, name))
    settings = dict(settings or {})
    if settings.get("config") is not None:
        settings["config"] = str(Path(settings["config"]).resolve())
        _config(settings, "lidar")  # a bad config file fails the batch once, before any task
    if todo:
        from distributed import as_completed

        client, cluster = _client(workers, scheduler)  # before anything is written
        out.mkdir(parents=True, exist_ok=True)
        (out / MARKER).write_text(json_text({"format": 1, "kind": BATCH_KIND, "files": []}))
        try:
            futures = {
                client.submit(
                    classify_one,
                    str(p),
                    str(out / n),
                    method,
                    settings,
                    pictures,
                    None if rig is None else str(rig),
                    key=f"drivable-{n}",
                    pure=False,
                ): (p, n)
                for p, n in todo
            }
            for done, future in enumerate(as_completed(futures), 1):
                p, n = futures[future]
                try:
                    entry = future.result()
                except Exception as exc:  # a task that failed on every worker it was given
                    entry = {"status": "failed", "error": f"{p}: {type(exc).__name__}: {exc}"}
                index[str(p)] = {"output": n, **entry}
                if progress is not None:
                    progress(done, len(todo))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    # what a killed worker left half-written: our own temporaries, by their names
    for name in names:
        for stale in out.glob(f".{name}.*.tmp"):
            shutil.rmtree(stale, ignore_errors=True)
    ordered = {str(p): index[str(p)] for p in inputs}
    write_json_atomic(out / INDEX, ordered)
    return ordered

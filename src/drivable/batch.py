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

import collections
import json
import os
import re
import shutil
import time
from dataclasses import replace
from pathlib import Path

from .cluster import dask_client
from .errors import InputError
from .inputs import opens_as_bag
from .io._atomic import MARKER, cannot_write, write_json_atomic

INDEX = "index.json"
BATCH_KIND = "batch"
RESERVED = {INDEX, MARKER.lower()}  # names of the batch folder's own files


def _stem(path: Path) -> str:
    return path.stem if path.suffix and not path.is_dir() else path.name


def _safe_name(text: str) -> str:
    """One harmless folder name: no separators, no control characters, not hidden (our
    temporaries start with a dot), never ``.`` or ``..``."""
    text = re.sub(r"[\x00-\x1f/\\:]", "_", text)
    text = "_" + text[1:] if text.startswith(".") else text
    return text or "_"


def output_names(inputs: list[Path]) -> list[str]:
    """One folder name per input, all distinct, each one plain name (so ``OUT/NAME`` lies
    inside ``OUT``): the input's stem; where stems repeat, its path below the inputs' common
    folder (``a/scan.bin`` -> ``a_scan``); where those repeat too, with the suffix
    (``scan_bin``); what still repeats gets a number (``scan_bin-2``)."""
    resolved = [Path(os.path.abspath(p)) for p in inputs]
    root = Path(os.path.commonpath([p.parent for p in resolved])) if resolved else Path("/")
    relative = [p.relative_to(root) for p in resolved]

    def with_parents(rel: Path, suffix: bool) -> str:
        last = rel.name if suffix or rel.suffix == "" else rel.stem
        if suffix and rel.suffix:
            last = rel.stem + "_" + rel.suffix.lstrip(".")
        return "_".join([*rel.parts[:-1], last])

    candidates = [
        [_stem(p), with_parents(r, False), with_parents(r, True)] for p, r in zip(inputs, relative)
    ]
    names = [c[0] for c in candidates]
    for level in (1, 2):
        counts = collections.Counter(names)
        names = [c[level] if counts[n] > 1 else n for c, n in zip(candidates, names)]
    names = [_safe_name(n) for n in names]
    taken = collections.Counter(n.lower() for n in names)  # a case-blind disk counts too
    seen: collections.Counter = collections.Counter()
    unique = []
    for n in names:
        key = n.lower()
        seen[key] += 1
        if taken[key] > 1 and seen[key] > 1 or key in RESERVED:
            k = seen[key] + (1 if key in RESERVED else 0)
            while f"{n}-{k}".lower() in taken:
                k += 1
            n = f"{n}-{k}"
            taken[n.lower()] += 1
        unique.append(n)
    return unique


def is_complete(folder: Path, source: Path | None = None) -> bool:
    """A folder an earlier run finished: our marker, and every file it lists; where
    ``source`` is given, made from that input (its ``summary.json`` names it)."""
    try:
        marker = json.loads((folder / MARKER).read_text())
        if not all((folder / f).is_file() for f in marker["files"]):
            return False
        if source is None:
            return True
        made_from = json.loads((folder / "summary.json").read_text())["input"]
        return os.path.abspath(made_from) == os.path.abspath(source)
    except (OSError, ValueError, KeyError, TypeError):
        return False


def classify_one(
    path: str | bytes,
    out: str | bytes,
    method: str,
    settings: dict,
    pictures: str,
    rig: str | bytes | None,
) -> dict:
    """One task: classify ``path`` into the folder ``out``; returns its summary (small).
    ``settings``: :meth:`drivable.jobs.Settings.as_dict`, applied over the profile the
    input's type gets. Paths may come as bytes (``os.fsencode``): a name that is not UTF-8
    does not cross Dask's wire as text (it broke the connection, and every input failed)."""
    from ._threads import set_threads
    from .bag.pipeline import classify_bag_input
    from .jobs import Settings, classify_input

    set_threads(1)  # a worker per core already: its kernels stay on its own
    t0 = time.perf_counter()
    path, out = os.fsdecode(path), os.fsdecode(out)
    rig = None if rig is None else os.fsdecode(rig)
    try:
        p, chosen = Path(path), Settings.from_dict(settings)
        if opens_as_bag(p, rig):
            summary = classify_bag_input(
                p, rig, Path(out), method=method, settings=chosen, pictures=pictures
            )
            counts = {"sweeps": len(summary["sweeps"])}
        else:
            _, result = classify_input(
                p, Path(out), method=method, settings=chosen, pictures=pictures
            )
            counts = result.counts()
        return {"status": "done", "seconds": time.perf_counter() - t0, "counts": counts}
    except InputError as exc:
        return {"status": "failed", "seconds": time.perf_counter() - t0, "error": str(exc)}
    except OSError as exc:  # an unreadable input, a full disk: this input fails, on its own
        error = f"{exc.filename or path}: {exc.strerror or type(exc).__name__}"
        return {"status": "failed", "seconds": time.perf_counter() - t0, "error": error}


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


def _earlier_index(out: Path) -> dict:
    """The index an earlier run wrote in ``out``, where it is one (else empty)."""
    try:
        with open(out / INDEX, "rb") as fh:
            index = json.loads(fh.read(10 * 2**20))
    except (OSError, ValueError, RecursionError):
        return {}
    if not isinstance(index, dict):
        return {}
    return {k: v for k, v in index.items() if isinstance(v, dict)}


def run_batch(
    inputs: list[Path],
    out: Path,
    *,
    method: str = "fused",
    settings=None,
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
    for name in names:  # by construction; checked because a wrong name loses data
        if os.path.dirname(name) or name in ("", ".", ".."):
            raise InputError(out / name, "an output name outside --out (a bug: please report)")
    index, todo = {}, []
    earlier = _earlier_index(out)
    for path, name in zip(inputs, names):
        if is_complete(out / name, path):
            # what the run that made it measured stays in the index (seconds, counts)
            kept = earlier.get(str(path), {})
            kept = {
                k: kept[k]
                for k in ("seconds", "counts")
                if kept.get("output") == name and k in kept
            }
            index[str(path)] = {"output": name, "status": "skipped (complete)", **kept}
        else:
            todo.append((path, name))
    from .jobs import Settings

    chosen = settings or Settings()
    if chosen.config is not None:  # a worker's own folder may be another
        chosen = replace(chosen, config=Path(chosen.config).resolve())
        chosen.resolve("lidar")  # a bad config file fails the batch once, before any task
    settings = chosen.as_dict()
    if todo:
        # no more workers than tasks: each costs a process (about 100 MB)
        client, cluster = dask_client(min(workers or os.cpu_count() or 1, len(todo)), scheduler)
        from distributed import as_completed  # dask_client said what to install

        try:
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise cannot_write(out, exc) from None
            # whole or not at all: a 0-byte marker left by a full disk blocked every rerun
            write_json_atomic(out / MARKER, {"format": 1, "kind": BATCH_KIND, "files": []})
            futures = {
                client.submit(
                    classify_one,
                    # bytes: any name crosses the wire (a worker's own folder may be another)
                    os.fsencode(os.path.abspath(p)),
                    os.fsencode(out / n),
                    method,
                    settings,
                    pictures,
                    None if rig is None else os.fsencode(rig),
                    key=f"drivable-{k}-{n.encode('utf-8', 'backslashreplace').decode()}",
                    pure=False,
                ): (p, n)
                for k, (p, n) in enumerate(todo)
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

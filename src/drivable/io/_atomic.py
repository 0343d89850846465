"""Atomic outputs: every file and folder ``drivable`` writes appears whole or not at all.

A file is written to a temporary name beside its target and renamed into place; an output
folder is built as a temporary folder and renamed into place. Nothing half-written is left
behind, on an error, Ctrl-C or SIGTERM (the CLI turns SIGTERM into an exit that unwinds
through these helpers). Files and folders get the user's umask, as any other tool's do.

An output folder carries a marker, :data:`MARKER`, listing the files ``drivable`` wrote into
it. An existing folder is replaced only when it is empty or holds exactly those files: a
folder with anything else in it is refused, naming what is foreign.
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import tempfile
from contextlib import contextmanager, suppress
from pathlib import Path

import numpy as np

from ..errors import InputError

MARKER = ".drivable-output.json"
MARKER_FORMAT = 1

# the output folders this process holds the lock of (a path: its open lock file)
_HELD: dict[Path, object] = {}


def _temp_prefix(path: Path, what: str = "") -> str:
    """A temporary name's start beside ``path``: its name cut to 200 characters, so that a
    legal 255-character name still leaves room for the random part and the suffix."""
    return f".{path.name[:200]}.{what}"


def _lock_path(out: Path) -> Path:
    return out.parent / f".{out.name[:200]}.drivable-lock"


def _is_lock_file(name: str) -> bool:
    """A lock file of ours (an output inside this one was being written; a killed writer
    leaves it behind): never foreign."""
    base = Path(name).name
    return base.startswith(".") and base.endswith(".drivable-lock")


def lock_output(out: str | os.PathLike) -> Path:
    """Hold ``out`` for this process until :func:`release_output` (or its end): a lock file
    beside it (``.NAME.drivable-lock``, ``flock``); a second writer, in this process or
    another, is refused in one line naming the one that holds it. Returns the folder as
    locked (links followed)."""
    import fcntl

    out = _through_link(Path(out)).absolute()
    if out in _HELD:
        return out
    lock = _lock_path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fh = open(lock, "a+")  # noqa: SIM115 - held until release_output
    except OSError as exc:
        raise cannot_write(out, exc) from None
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read(40).strip()
        fh.close()
        raise InputError(
            out,
            "is being written by another drivable"
            + (f" (process {holder})" if holder.isdigit() else "")
            + "; wait for it to end, or choose another --out",
        ) from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    _HELD[out] = fh
    return out


def release_output(out: str | os.PathLike) -> None:
    """Let go of ``out``'s lock (its lock file removed while still held)."""
    out = _through_link(Path(out)).absolute()
    fh = _HELD.pop(out, None)
    if fh is None:
        return
    with suppress(OSError):
        _lock_path(out).unlink(missing_ok=True)
    fh.close()


@contextmanager
def output_locked(out: str | os.PathLike):
    """:func:`lock_output` for the block (a lock this process already holds is kept)."""
    held = _through_link(Path(out)).absolute() in _HELD
    lock_output(out)
    try:
        yield
    finally:
        if not held:
            release_output(out)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _apply_umask(path: Path, directory: bool = False) -> None:
    """mkstemp/mkdtemp create private (0600/0700) entries; give them the umask's modes."""
    os.chmod(path, (0o777 if directory else 0o666) & ~_umask())


# the ways a disk or a folder refuses a write: one line naming the output, never a traceback
WRITE_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM,
                errno.ENAMETOOLONG, errno.EFBIG, errno.EIO}  # fmt: skip


def _reason(path, exc: OSError) -> str:
    """The system's reason; numpy's short writes carry none ("N requested and M written"),
    so a disk with (nearly) nothing left is named as what it is."""
    if exc.strerror:
        return exc.strerror
    try:
        st = os.statvfs(Path(path).parent if not Path(path).is_dir() else path)
        if st.f_bavail * st.f_frsize < 1024 * 1024:
            return os.strerror(errno.ENOSPC)
    except OSError:
        pass
    return str(exc) or type(exc).__name__


def cannot_write(path, exc: OSError) -> InputError:
    """An :class:`InputError` for a write that failed: the output and the system's reason."""
    reason = _reason(path, exc)
    where = "" if exc.filename is None else f" in {Path(exc.filename).parent}"
    return InputError(path, f"cannot write{where if exc.errno == errno.EACCES else ''} ({reason})")


def _ours_failed(exc: OSError, tmp: Path) -> bool:
    """The write into our temporary failed (not a read of an input inside the block)."""
    if exc.filename is None and (exc.errno in WRITE_ERRORS or exc.errno is None):
        return True  # errno None: numpy's short write
    return exc.filename is not None and str(exc.filename).startswith(str(tmp))


def _through_link(path: Path) -> Path:
    """Where a symlink points: an output named by a link replaces what the link names,
    and the link stays."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_file_target(path: Path) -> None:
    """Refuse a target that cannot be a file: an existing folder, or a missing parent."""
    if path.is_dir():
        raise InputError(path, "is a folder; give a file name")
    if path.parent != Path("") and not path.parent.exists():
        raise InputError(path, f"folder {path.parent} does not exist")
    if path.parent.exists() and not path.parent.is_dir():
        raise InputError(path, f"{path.parent} is not a folder")


MAX_OWN_CHECK_BYTES = 10_000_000  # a JSON output of ours is far smaller: larger is not ours


def npz_with(*names: str):
    """Whether a file is an ``.npz`` holding these arrays (its member names only: nothing is
    decompressed), as drivable writes that kind."""

    def ours(path: Path) -> bool:
        import zipfile

        try:
            if not path.is_file():
                return False
            with zipfile.ZipFile(path) as z:
                members = set(z.namelist())
        except (OSError, zipfile.BadZipFile, ValueError):
            return False
        return all(f"{n}.npy" in members for n in names)

    return ours


def json_with(*keys: str):
    """Whether a file is a JSON object with these keys, as drivable writes that kind."""

    def ours(path: Path) -> bool:
        try:
            if not path.is_file() or path.stat().st_size > MAX_OWN_CHECK_BYTES:
                return False
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            return False
        return isinstance(data, dict) and all(k in data for k in keys)

    return ours


def file_head(path: Path, n: int) -> bytes:
    """A regular file's first ``n`` bytes (b"" for anything else, or what cannot be read):
    enough to tell whether drivable wrote it."""
    try:
        if not path.is_file():
            return b""
        with open(path, "rb") as f:
            return f.read(n)
    except OSError:
        return b""


def matplotlib_png(path: Path) -> bool:
    """Whether a file is a PNG that matplotlib wrote (drivable's plots: its Software text)."""
    head = file_head(path, 4096)
    return head.startswith(b"\x89PNG\r\n\x1a\n") and b"matplotlib" in head


def check_single_output(
    path: Path, kind: str, *, suffixes: tuple[str, ...] = (), ours=None, replace: bool = False
) -> None:
    """Refuse a single-file output that would lose a user's file: a name whose suffix is not
    the format's, or an existing file that is not drivable's own of this ``kind`` (``ours``
    tells, from the file's own structure), unless ``replace``. A rerun that writes the same
    output again replaces it, as before."""
    path = Path(path)
    if path.is_dir():
        raise InputError(path, "is a folder; give a file name")
    if suffixes and not path.name.lower().endswith(tuple(s.lower() for s in suffixes)):
        raise InputError(path, f"a {kind} is written as {' or '.join(suffixes)}: name it so")
    if replace or not path.exists():  # a link to nothing yet holds nothing to lose
        return
    if ours is not None and ours(path):
        return
    raise InputError(
        path,
        f"exists and is not a drivable {kind}: give --replace to overwrite it, or another name",
    )


def _within(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def refuse_inputs_as_outputs(outputs, inputs) -> None:
    """Refuse an output that would replace or sit inside an input: the same file (symlinks
    followed), a file inside an input folder (a classify folder, a bag), or an output
    folder that holds an input. ``None`` entries are skipped."""
    ins = [(Path(p), Path(os.path.realpath(p))) for p in inputs if p is not None]
    for given in outputs:
        if given is None:
            continue
        out = Path(os.path.realpath(given))
        for shown, inp in ins:
            if out == inp:
                raise InputError(given, f"is also an input ({shown}); write elsewhere")
            if _within(out, inp):
                raise InputError(given, f"lies inside the input {shown}; write elsewhere")
            if _within(inp, out):
                raise InputError(given, f"holds the input {shown}; write elsewhere")


@contextmanager
def atomic_file(path: str | os.PathLike, *, make_parent: bool = True):
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``."""
    path = _through_link(Path(path))
    if path.is_dir():
        raise InputError(path, "is a folder; give a file name")
    if make_parent:
        for parent in [path.parent, *path.parent.parents]:
            if parent.exists() and not parent.is_dir():
                raise InputError(path, f"{parent} is not a folder")
        path.parent.mkdir(parents=True, exist_ok=True)
    check_file_target(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise cannot_write(path, exc) from None
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        _apply_umask(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if _ours_failed(exc, tmp):
            raise cannot_write(path, exc) from None
        raise
    except InputError as exc:  # a writer into our temporary said no: name the output
        tmp.unlink(missing_ok=True)
        if exc.source.startswith(str(tmp)):
            raise InputError(path, exc.problem) from None
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path, data: bytes, **kw) -> Path:
    with atomic_file(path, **kw) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def json_safe(obj):
    """``obj`` as strict JSON values: NaN and infinities become null, numpy scalars and
    arrays Python numbers and lists, paths strings."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def json_text(obj) -> str:
    """Strict JSON (no NaN, no Infinity: ``JSON.parse`` and every other reader accept it)."""
    return json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n"


def write_json_atomic(path, obj, **kw) -> Path:
    return write_bytes_atomic(path, json_text(obj).encode(), **kw)


def write_npz_atomic(path, arrays: dict, **kw) -> Path:
    """``numpy.savez_compressed`` to a temporary file beside ``path``, then rename."""
    with atomic_file(path, **kw) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return Path(path)


def _ours(out: Path) -> tuple[str, set[str]] | None:
    """The kind of output and the files our marker lists, or None where the folder holds no
    (valid) marker."""
    marker = out / MARKER
    try:
        # a marker that is a FIFO, a link to /dev/zero or a huge file is not ours: never
        # read it (it would hang, or fill the memory)
        if not marker.is_file() or marker.stat().st_size > MAX_OWN_CHECK_BYTES:
            return None
        data = json.loads(marker.read_text(encoding="utf-8"))
        files = data["files"]
        if data.get("format") != MARKER_FORMAT or not isinstance(files, list):
            return None
        return str(data.get("kind")), {str(f) for f in files}
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        return None


def _files_in(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if not p.is_dir())


def _entries_in(folder: Path) -> list[tuple[str, bool]]:
    """Every entry under ``folder`` (links not followed): its relative name, and whether it
    is a folder (a link to a folder is not one: it is the user's, never ours)."""
    found = []
    for root, dirs, files in os.walk(folder, followlinks=False):
        base = Path(root)
        for name in dirs:
            p = base / name
            found.append((str(p.relative_to(folder)), not p.is_symlink()))
        for name in files:
            found.append((str((base / name).relative_to(folder)), False))
    return sorted(found)


def check_output_dir(out: Path, kind: str) -> None:
    """Refuse to replace ``out`` unless it is missing, empty, or holds only files we wrote
    as an output of the same ``kind`` (a classify folder never replaces a drive's sweeps)."""
    if not out.exists():
        if out.parent.exists() and not out.parent.is_dir():
            raise InputError(out, f"{out.parent} is not a folder")
        return
    if not out.is_dir():
        raise InputError(out, "exists and is not a folder; choose another --out")
    present = _files_in(out)
    if not present and not any(out.iterdir()):
        return
    marker = _ours(out)
    if marker is None:
        shown = ", ".join(present[:3]) + (
            f" and {len(present) - 3} more" if len(present) > 3 else ""
        )
        raise InputError(
            out,
            f"exists and holds files drivable did not write ({shown or 'folders'}); "
            "choose another --out",
        )
    old_kind, ours = marker
    if old_kind != kind:
        raise InputError(
            out, f"holds a drivable {old_kind} output, not a {kind} output; choose another --out"
        )
    # a folder of ours holds files of ours; an empty one, or a link, is the user's
    our_dirs = {str(parent) for f in ours for parent in Path(f).parents if str(parent) != "."}
    foreign = [
        name
        for name, is_dir in _entries_in(out)
        if name != MARKER
        and not _is_lock_file(name)
        and ((name not in our_dirs) if is_dir else (name not in ours))
    ]
    if foreign:
        shown = ", ".join(foreign[:3]) + (
            f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        )
        raise InputError(
            out, f"holds files drivable did not write ({shown}); choose another --out or move them"
        )


@contextmanager
def atomic_output_dir(out_dir: str | os.PathLike, kind: str = "classify"):
    """Yield a temporary folder; on success it becomes ``out_dir``, with our marker in it.

    An existing ``out_dir`` is replaced only when it is empty or holds only files a
    previous run of ours wrote (see :func:`check_output_dir`)."""
    out = _through_link(Path(out_dir))
    check_output_dir(out, kind)
    with output_locked(out):
        yield from _replace_output_dir(out, kind)


def _replace_output_dir(out: Path, kind: str):
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=_temp_prefix(out), suffix=".tmp", dir=out.parent))
    except OSError as exc:
        raise cannot_write(out, exc) from None
    try:
        _apply_umask(tmp, directory=True)
        yield tmp
        files = _files_in(tmp)
        (tmp / MARKER).write_text(
            json.dumps({"format": MARKER_FORMAT, "kind": kind, "files": files}, indent=2) + "\n"
        )
        for name in files + [MARKER]:
            _apply_umask(tmp / name)
        old = None
        if out.exists():
            check_output_dir(out, kind)  # nothing foreign arrived while we worked
            old = Path(tempfile.mkdtemp(prefix=_temp_prefix(out, "old."), dir=out.parent))
            os.replace(out, old / "x")
        os.replace(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if _ours_failed(exc, tmp):
            raise cannot_write(out, exc) from None
        raise
    except InputError as exc:  # a file inside that could not be written: name the output
        shutil.rmtree(tmp, ignore_errors=True)
        if exc.source.startswith(str(tmp)):
            raise InputError(out, exc.problem) from None
        raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


class GrowingOutputDir:
    """An output folder that is written while it grows (``drivable run``): each commit
    brings a set of files in whole, and a stop at any moment leaves every earlier commit.

    The first commit makes the folder as :func:`atomic_output_dir` does (an older output
    of the same kind is replaced only then, when the new one has something to show). A later
    commit writes its files into a temporary folder beside ``out``, then renames them into
    place: a full disk fails while writing, before anything is renamed, so the last good
    files stay whole. The marker, which lists every file committed so far, goes in first,
    so that the folder is always recognised as ours."""

    def __init__(self, out: str | os.PathLike, kind: str):
        self.out, self.kind = _through_link(Path(out)), kind
        self.files: set[str] = set()
        self.started = False

    def commit(self, write_into) -> list[str]:
        """``write_into(folder)`` writes the files (names relative to ``out``); all of them
        land or none. Returns their names."""
        if not self.started:
            with atomic_output_dir(self.out, kind=self.kind) as tmp:
                write_into(tmp)
                names = _files_in(tmp)
            self.files = set(names)
            self.started = True
            return names
        stage = Path(
            tempfile.mkdtemp(
                prefix=_temp_prefix(self.out, "commit."), suffix=".tmp", dir=self.out.parent
            )
        )
        try:
            write_into(stage)
            names = _files_in(stage)
            files = sorted(self.files | set(names))
            (stage / MARKER).write_text(
                json.dumps({"format": MARKER_FORMAT, "kind": self.kind, "files": files}, indent=2)
                + "\n"
            )
            for name in [*names, MARKER]:
                _apply_umask(stage / name)
            os.replace(stage / MARKER, self.out / MARKER)
            for name in names:
                (self.out / name).parent.mkdir(parents=True, exist_ok=True)
                os.replace(stage / name, self.out / name)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
        self.files |= set(names)
        return names

    def remove(self, name: str) -> None:
        """Take a file of ours out (the marker may list it a while longer: that is allowed)."""
        (self.out / name).unlink(missing_ok=True)
        self.files.discard(name)

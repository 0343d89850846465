"""The ``drivable`` command line: each module parses one group of commands, calls one job
and prints.

Commands and groups: ``demo``, ``compile``, ``scan``, ``assemble``, ``classify``, ``run``,
``map``, ``evaluate``, ``bench``, ``view``; ``simulate scene|calibration|drive|device``,
``calibrate fit|repeatability``, ``bag info|sweeps|calibrate``.

Errors a user can act on are one line on stderr, ``error: FILE: problem``, and exit code 2:
bad options (their allowed range in the message), bad files, and writes the disk refuses.
``drivable run`` exits 3 when a device stayed away past ``--device-timeout``.
"""

from __future__ import annotations

import errno
import importlib
import signal
import sys

import typer
from rich.markup import escape

from ._app import app
from ._common import PENDING_STOPS, err_console

# each module registers its commands on the groups of _app, in the order --help lists them
for _group in ("demo", "devices", "classify", "calibrate", "run", "maps", "evaluate"):
    importlib.import_module(f".{_group}", __name__)
importlib.import_module(".simulate", __name__)
importlib.import_module(".bag", __name__)

__all__ = ["app", "main"]


def _terminate(signum, frame):
    # SIGTERM unwinds like Ctrl-C: temporary outputs are removed on the way out
    PENDING_STOPS.append(signum)
    raise SystemExit(128 + signum)


def _interrupt(signum, frame):
    PENDING_STOPS.append(signum)
    raise KeyboardInterrupt


# what a command group's first word was before its subcommand had to be named
_SPELLINGS = {
    "drivable simulate": "a scene is drivable simulate scene NAME (--list: the scenes)",
    "drivable calibrate": "a log is drivable calibrate fit LOG --out calib.json",
}


def main(argv: list[str] | None = None) -> None:
    """The console script: usage errors become one line and exit code 2, as input errors."""
    PENDING_STOPS.clear()
    signal.signal(signal.SIGTERM, _terminate)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _interrupt)
    from ..runtime import ros2_node

    # a ROS 2 node's arguments are rcl's, not ours: held apart for drivable run --ros2
    argv, ros_args = ros2_node.split_ros_args(sys.argv[1:] if argv is None else list(argv))
    ros2_node.ROS_ARGS[:] = ros_args
    try:
        rc = app(args=argv, standalone_mode=False, prog_name="drivable")
    except typer.Abort:
        err_console.print("aborted")
        sys.exit(130)
    except typer.TyperException as exc:  # usage errors: a bad option, a missing argument
        if type(exc).__name__ == "NoArgsIsHelpError":  # a bare group: its help, as asked
            print(exc.format_message())
            sys.exit(0)
        ctx = getattr(exc, "ctx", None)
        where = f"{ctx.command_path}: " if ctx is not None else ""
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        hint = _SPELLINGS.get(ctx.command_path if ctx is not None else "")
        if hint and message.startswith("No such command"):  # the short spellings of 0.1
            message = f"{message.rstrip('.')}; {hint}"
        err_console.print(f"[bold red]error:[/] {escape(where + ' '.join(message.split()))}")
        sys.exit(getattr(exc, "exit_code", 2))
    except KeyboardInterrupt:
        sys.exit(130)
    except MemoryError:
        # an allocation the estimate let through (a limit it could not see): one line, and
        # the outputs' temporaries were removed on the way out
        err_console.print(
            "[bold red]error:[/] out of memory: the work needed more than this process may "
            "take (the machine, ulimit -v or a cgroup); try --max-memory lower, a larger "
            "cell_size, --pictures none or fewer readings"
        )
        sys.exit(2)
    except SystemError as exc:
        # Ctrl-C or SIGTERM while a compiled kernel loads surfaces as numba's SystemError
        # ('returned a result with an exception set') whose context is the interrupt
        code = _interrupt_code(exc)
        if code is None:
            raise
        sys.exit(code)
    except OSError as exc:
        # an output file's failure is an InputError naming it; a bare OSError with no file
        # here is the standard output's own (> /dev/full, a pipe closed): what was written
        # stays, and the answer is one line, not a traceback
        if exc.filename is not None or exc.errno not in (errno.ENOSPC, errno.EPIPE, errno.EIO):
            raise
        _stdout_gone(exc)
    rc = rc if isinstance(rc, int) else 0
    if rc == 0 and PENDING_STOPS:  # an interrupt swallowed on its way: the run still stopped
        err_console.print("interrupted")
        sys.exit(128 + PENDING_STOPS[-1])
    sys.exit(rc)


def _interrupt_code(exc: BaseException) -> int | None:
    """130 or the signal's code where ``exc`` was caused by Ctrl-C or SIGTERM, else None."""
    seen = 0
    link: BaseException | None = exc
    while link is not None and seen < 20:
        if isinstance(link, KeyboardInterrupt):
            return 130
        if isinstance(link, SystemExit) and isinstance(link.code, int) and link.code > 128:
            return link.code
        link, seen = link.__cause__ or link.__context__, seen + 1
    return None


def _stdout_gone(exc: OSError) -> None:
    import os

    try:  # the interpreter's last flush would fail on it again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    if exc.errno == errno.EPIPE:  # `drivable ... | head`: the reader has what it wanted
        sys.exit(141)
    err_console.print(f"[bold red]error:[/] standard output: {escape(exc.strerror or str(exc))}")
    sys.exit(2)


if __name__ == "__main__":
    main()

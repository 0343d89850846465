"""The command groups and the options that hold for every command."""

from __future__ import annotations

import typer

from ._common import _user_errors

_common = dict(
    add_completion=False,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},  # -h as well, as users type it
)


def _show_version(value: bool) -> None:
    if value:
        from .. import __version__

        print(f"drivable {__version__}")
        raise typer.Exit()


app = typer.Typer(
    no_args_is_help=True,
    **_common,
    help="Where can a mobile robot drive? Terrain classification from actuated "
    "2-D laser sweeps and 3-D LiDAR scans. Start with: drivable demo",
)


simulate_app = typer.Typer(
    no_args_is_help=True,
    **_common,
    help="Simulate the thesis' scanner: a scene's sweep, a calibration log, or a drive.",
)


calibrate_app = typer.Typer(
    no_args_is_help=True,
    **_common,
    help="Servo calibration with the laser (thesis 3.3, 4.2).",
)


bag_app = typer.Typer(
    no_args_is_help=True,
    **_common,
    help="ROS 1 / ROS 2 bags (sqlite3, MCAP): what they hold, and their sweeps "
    "(pip install 'drivable[bag]').",
)


@app.callback()
def _everywhere(
    version: bool = typer.Option(
        False,
        "--version",
        callback=_show_version,
        is_eager=True,
        help="Print drivable's version and exit.",
    ),
    threads: int = typer.Option(
        None,
        min=1,
        max=4096,
        help="Threads for the compiled kernels (default: all cores, or DRIVABLE_THREADS); "
        "the results are the same with any number.",
    ),
    max_memory: str = typer.Option(
        None,
        help="Refuse work whose estimated peak exceeds this (4G, 512M; default: the memory "
        "available less a margin, or DRIVABLE_MAX_MEMORY).",
    ),
):
    from .._memory import budget, set_max_memory
    from .._threads import set_threads
    from .._threads import threads as threads_now

    set_threads(threads)
    with _user_errors():
        threads_now()  # a bad DRIVABLE_THREADS: one line, before any work
        set_max_memory(max_memory)
        budget()  # a bad DRIVABLE_MAX_MEMORY likewise


app.add_typer(simulate_app, name="simulate")
app.add_typer(calibrate_app, name="calibrate")
app.add_typer(bag_app, name="bag")

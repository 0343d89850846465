"""What every command shares: the consoles, one-line errors, option checks and choices, and
the summary table."""

from __future__ import annotations

import contextlib
import enum
import math
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ..errors import InputError
from ..names import (
    METHOD_NAMES,
    PICTURE_SETS,
    PLAN_NAMES,
    PROFILE_NAMES,
    ROBOT_SENSOR_HEIGHT,
    ROLL_SERVO_NAMES,
)

console = Console(highlight=False)


err_console = Console(stderr=True, highlight=False, soft_wrap=True)

# the signals that asked this command to stop (Ctrl-C, SIGTERM), until a command takes one as
# its normal stop: one still here when the command returns was swallowed on its way (numba
# loading a kernel can clear it), and the exit code says it anyway
PENDING_STOPS: list[int] = []


def stop_taken() -> None:
    """The command took Ctrl-C or SIGTERM as its normal stop (``run``, ``view``)."""
    PENDING_STOPS.clear()


@contextlib.contextmanager
def _user_errors():
    """Bad input: one line naming the file and the problem, exit code 2."""
    try:
        yield
    except InputError as exc:
        _fail(str(exc))
    except OSError as exc:  # the disk or the folder said no, where no writer said it better
        where = exc.filename or "drivable"
        _fail(f"{where}: {exc.strerror or exc or type(exc).__name__}")


def _fail(message: str, code: int = 2):
    err_console.print(f"[bold red]error:[/] {escape(' '.join(message.split()))}")
    raise typer.Exit(code)


def _number(
    name: str,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    optional: bool = False,
):
    """A typer callback: the option must be a finite number in [lo, hi] (lo excluded where
    ``lo_open``); the message gives the range."""

    def check(value):
        if value is None and optional:
            return value
        bad = value is None or not math.isfinite(value)
        bad = bad or (lo is not None and (value <= lo if lo_open else value < lo))
        bad = bad or (hi is not None and value > hi)
        if bad:
            low = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
            high = "" if hi is None else f"<= {hi:g}"
            raise typer.BadParameter(
                f"{value} is not a finite number {' and '.join(x for x in (low, high) if x)}",
                param_hint=name,
            )
        return value

    return check


def _choice(name: str, values) -> type[enum.Enum]:
    """A str Enum of ``values``: typer lists them in --help and refuses anything else."""
    return enum.Enum(name, {v: v for v in values}, type=str)


Method = _choice("Method", METHOD_NAMES)


Profile = _choice("Profile", PROFILE_NAMES)

RollServo = _choice("RollServo", ROLL_SERVO_NAMES)


def _roll_servo_option():
    """``--roll-servo``: the servo on the roll joint (drivable.hardware.ROLL_SERVOS)."""
    return typer.Option(
        "thesis",
        help="The roll joint's servo: thesis (3475-4375 ticks, +-25.9 deg, thesis 4.2) or "
        "wide (a 180-degree servo over the board's whole 1.0-2.5 ms, +-90 deg, for --plan "
        "roll90; the board's limits are set to it).",
    )


Plan = _choice("Plan", PLAN_NAMES)


Axis = _choice("Axis", ("tilt", "roll"))


LogKind = _choice("LogKind", ("fit", "coarse", "thesis", "repeatability"))


Protocol = _choice("Protocol", ("patchwork++", "patchwork"))


PictureSet = _choice("PictureSet", PICTURE_SETS)


_METHODS_HELP = ", ".join(METHOD_NAMES)


def _replace_option():
    return typer.Option(
        False,
        "--replace",
        help="Overwrite an existing output file that is not drivable's own of its kind "
        "(without it such a file is refused, so that a mistyped --out loses nothing).",
    )


def check_sweep_outputs(out: Path, replace: bool) -> Path:
    """A simulated sweep's ``--out`` and its truth beside it, each refused where it would
    overwrite a file that is not drivable's own sweep or truth; returns the truth's path."""
    from ..io._atomic import check_single_output, npz_with
    from ..sim.truth import truth_path_for

    check_single_output(
        out, "sweep", suffixes=(".npz",), ours=npz_with("ranges", "mount"), replace=replace
    )
    truth = truth_path_for(out)
    check_single_output(truth, "truth", ours=npz_with("labels", "true_joints"), replace=replace)
    return truth


def _laser_height_option():
    """``--sensor-height`` of a simulated or held laser: 0.45 m, our robot's (not the thesis')."""
    return typer.Option(
        ROBOT_SENSOR_HEIGHT,
        callback=_number("--sensor-height", 0, 100, lo_open=True),
        help="Laser centre above the floor, metres.",
    )


def _need_pyserial(command: str) -> None:
    try:
        import serial  # noqa: F401
    except ImportError:
        raise InputError(
            command, "devices need pyserial: pip install 'drivable[devices]'"
        ) from None


def _device_timeout_option():
    return typer.Option(
        10.0,
        callback=_number("--device-timeout", 0, 3600),
        help="A laser failing longer than this ends the command (exit code 3, what was "
        "recorded kept); shorter faults are ridden out (retried, the port reopened), s.",
    )


def _device_gone(exc, kept: str = "") -> None:
    """A device gone past ``--device-timeout``: one line, exit code 3."""
    _fail(f"{exc}{'; ' + kept if kept else ''}", code=3)


def _faults_option():
    return typer.Option(
        None,
        help="Faults of the simulated head, KIND=VALUE,...: drop=P, delay=P:SECONDS, "
        "damage=P, busy=P (per scan), close=EVERY:FOR (the laser's port away), stall=N:FOR "
        "(the laser silent after every N-th scan), reset=EVERY (the servo board), "
        "seed=N. E.g. drop=0.05,close=20:3",
    )


@contextlib.contextmanager
def _progress_bar(what: str):
    """A rich progress bar on stderr; yields ``progress(done, total)``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    columns = ("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn())
    with Progress(*columns, TimeRemainingColumn(), console=err_console, transient=True) as bar:
        task = bar.add_task(what, total=None)
        yield lambda done, total: bar.update(task, completed=done, total=total)


def _xyz(text: str, option: str, unit: str = "metres") -> tuple[float, float, float]:
    from ..types import MAX_COORDINATE

    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(option, f"{text!r} is not X,Y,Z (three finite numbers, {unit})")
    if unit == "metres" and max(abs(v) for v in values) > MAX_COORDINATE:
        raise InputError(option, f"{text!r}: each coordinate at most {MAX_COORDINATE:g} m")
    return values


def _direction(text: str, option: str) -> tuple[float, float, float]:
    g = _xyz(text, option, "any length")
    if math.hypot(*g) < 1e-9:
        raise InputError(option, f"{text!r} is the zero vector")
    return g


def _table(title: str) -> Table:
    table = Table(title=escape(title), show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    return table


def _warn_dead_band(path, data, small_steps) -> None:
    """Where the scan plan steps a joint by less than its dead band: one warning each."""
    for joint, count, band in small_steps:
        name = data.mount.joints[joint].name
        err_console.print(
            f"[yellow]warning:[/] {escape(str(path))}: {count} of {data.shape[0] - 1} steps of "
            f"joint '{escape(name)}' are smaller than its dead band ({band:g} ticks); the servo "
            "does not move for them (thesis 4.2.2), so those scans' angles are off"
        )


def _load_input(path: Path, calibration: list[Path] | None, sweep_only: bool = False):
    """A sweep (its pwm through the calibrations, if given) or a cloud, with the warnings."""
    from ..inputs import load_input, load_sweep

    data, small_steps = (load_sweep if sweep_only else load_input)(path, calibration)
    _warn_dead_band(path, data, small_steps)
    return data


_OUTPUT_FILES = (
    "point_labels.npy",
    "points.ply",
    "grid.npz",
    "map.yaml + map.pgm",
    "cost.yaml + cost.pgm",
    "config.json",
    "summary.json",
)


def _print_summary(summary: dict, out: Path, scores: dict | None = None) -> None:
    table = _table(
        f"{Path(summary['input']).name}: {summary['method']} ({summary['profile']} profile)"
    )
    table.add_row("readings", str(summary["readings"]), "")
    for name, n in summary["reading_labels"].items():
        table.add_row(f"  {name.replace('_', ' ')}", str(n), "readings")
    for name, n in summary["cell_labels"].items():
        table.add_row(f"  {name.replace('_', ' ')}", str(n), "cells")
    height = summary.get("sensor_height")
    if height is not None and height["value"] is not None:
        how = height["source"]
        if how == "estimated":
            how = f"estimated from the data, confidence {height['confidence']:.2f}"
        table.add_row("sensor height", f"{height['value']:.3f}", f"m ({how})")
    elif height is not None:
        err_console.print(
            f"[yellow]warning:[/] {escape(str(summary['input']))}: no confident sensor height "
            f"from the data (confidence {height['confidence']:.2f}): the reachable ground was "
            "seeded at any height near the sensor; give --sensor-height"
        )
    for name, (value, unit) in (scores or {}).items():
        table.add_row(name, value, unit)
    for stage, sec in summary["seconds"].items():
        table.add_row(f"time: {stage}", f"{1000 * sec:.1f}", "ms")
    console.print(table)
    files = list(_OUTPUT_FILES) + sorted(p.name for p in out.glob("*.png"))
    console.print(f"outputs in [bold]{escape(str(out))}[/]: {', '.join(files)}")


def _parse_drive(text: str | None, simulate: str | None):
    """``--drive SPEED[,TURN]``: the simulated head drives (m/s, rad/s)."""
    if text is None:
        return None
    if simulate is None:
        raise InputError("--drive", "drives the simulated head: give --simulate SCENE")
    values = _numbers(text, "--drive", "SPEED[,TURN] (m/s, rad/s)")
    if len(values) not in (1, 2) or not 0 <= values[0] <= 5 or abs(values[-1]) > 2:
        raise InputError("--drive", f"{text!r}: SPEED 0-5 m/s[,TURN within +-2 rad/s]")
    return (values[0], values[1] if len(values) == 2 else 0.0)


def _numbers(text: str, option: str, what: str) -> tuple[float, ...]:
    import math

    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InputError(option, f"{text!r} is not {what}") from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(option, f"{text!r} is not {what}")
    return values


def _robot_tilt(text: str | None, simulate: str | None) -> tuple[float, float]:
    if text is None:
        return (0.0, 0.0)
    if simulate is None:
        raise InputError("--robot-tilt", "tilts the simulated robot: give --simulate SCENE")
    parts = text.split(",")
    try:
        roll, pitch = (float(v) for v in parts)
    except ValueError:
        raise InputError("--robot-tilt", f"{text!r} is not ROLL,PITCH (degrees)") from None
    if not (abs(roll) <= 45 and abs(pitch) <= 45):
        raise InputError("--robot-tilt", f"{text!r}: each within +-45 deg")
    return (roll, pitch)

"""The ``drivable`` command line: a thin layer over the Python API."""

from __future__ import annotations

import contextlib
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from .errors import InputError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Where can a mobile robot drive? Terrain classification from actuated 2-D laser "
    "sweeps and 3-D LiDAR scans.",
)
console = Console()
err_console = Console(stderr=True)


@app.callback()
def _root() -> None:
    """Where can a mobile robot drive? Run `drivable demo` to see it on a simulated arena."""


@contextlib.contextmanager
def _user_errors():
    """Bad input: one line naming the file and the problem, exit code 2."""
    try:
        yield
    except InputError as exc:
        err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(2) from None


@app.command()
def assemble(
    sweep: Path = typer.Argument(..., help="Sweep .npz (DESIGN.md format)."),
    out: Path = typer.Option(..., "--out", "-o", help="Cloud to write: .npy, .ply or .pcd."),
):
    """Assemble a sweep into one 3-D point cloud (thesis 3.2).

    Example: drivable assemble sweep.npz --out cloud.ply
    """
    from .io import WRITERS, write_cloud
    from .sweep import assemble as assemble_sweep
    from .sweep import read_sweep

    with _user_errors():
        if out.suffix.lower() not in WRITERS:
            raise InputError(out, f"cannot write '{out.suffix}' (writable: {', '.join(WRITERS)})")
        sw = read_sweep(sweep)
        cloud = assemble_sweep(sw)
        write_cloud(out, cloud.points)
    table = Table(title=f"{sweep.name} -> {out.name}", show_header=True)
    table.add_column("metric"); table.add_column("value", justify="right"); table.add_column("unit")
    table.add_row("scans x beams", f"{sw.shape[0]} x {sw.shape[1]}", "")
    table.add_row("points", str(len(cloud)), "")
    table.add_row("invalid readings", str(sw.n_readings - len(cloud)), "")
    if len(cloud):
        lo, hi = cloud.points.min(axis=0), cloud.points.max(axis=0)
        for k, axis in enumerate("xyz"):
            table.add_row(f"extent {axis}", f"{lo[k]:.3f} .. {hi[k]:.3f}", "m")
    console.print(table)


@app.command()
def simulate(
    scene: str = typer.Argument(None, help="Scene name (see --list), or 'calibration'."),
    out: Path = typer.Option(None, "--out", "-o", help="Sweep (or calibration log) .npz to write."),
    seed: int = typer.Option(0, help="Seed of the scene and of the sensor noise."),
    plan: str = typer.Option("nod", help="Scan plan: nod, roll, roll90 or pan."),
    sensor_height: float = typer.Option(0.45, help="Laser centre above the floor, metres."),
    axis: str = typer.Option("tilt", help="For 'calibration': tilt or roll."),
    list_scenes: bool = typer.Option(False, "--list", help="List the scenes and exit."),
):
    """Simulate the thesis' scanner (Hokuyo URG-04LX on a roll-tilt servo unit) in a rescue
    arena; write the sweep and its truth (SWEEP.truth.npz beside it).

    Examples: drivable simulate --list; drivable simulate stepfield --seed 3 --out sf.npz;
    drivable simulate calibration --out log.npz
    """
    from .sim import SCENES, build_scene, simulate_sweep, truth_path_for, write_truth
    from .sim.scanner import PLANS, simulate_calibration
    from .sweep import write_npz_atomic, write_sweep

    if list_scenes or scene is None:
        table = Table(title="scenes")
        table.add_column("name"); table.add_column("what it holds")
        for name in SCENES:
            table.add_row(name, build_scene(name).description)
        table.add_row("calibration", "a calibration log: the servo stepped over a flat floor")
        console.print(table)
        return
    with _user_errors():
        if out is None:
            raise InputError(scene, "give --out FILE.npz")
        if scene == "calibration":
            if axis not in ("tilt", "roll"):
                raise InputError(axis, "axis must be tilt or roll")
            log = simulate_calibration(axis, seed=seed)
            write_npz_atomic(out, log)
            console.print(f"calibration log ({axis}): {log['pwm'].size} PWM values "
                          f"{log['pwm'].min()}-{log['pwm'].max()} -> {out}")
            return
        if scene not in SCENES:
            raise InputError(scene, f"unknown scene (known: {', '.join(SCENES)}, calibration)")
        if plan not in PLANS:
            raise InputError(plan, f"unknown scan plan (known: {', '.join(PLANS)})")
        sweep, truth = simulate_sweep(build_scene(scene, seed), plan=plan, seed=seed,
                                      sensor_height=sensor_height)
        write_sweep(out, sweep)
        tpath = write_truth(truth_path_for(out), truth)
    valid = int(sweep.valid_mask().sum())
    console.print(f"{scene}: {sweep.shape[0]} scans x {sweep.shape[1]} beams, {valid} valid "
                  f"readings -> {out} (truth: {tpath.name})")


def main() -> None:
    app()


if __name__ == "__main__":
    main()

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


def main() -> None:
    app()


if __name__ == "__main__":
    main()

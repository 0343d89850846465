"""``drivable demo`` and ``drivable compile``."""

from __future__ import annotations

from pathlib import Path

import typer

from ._app import app
from ._common import (
    _print_summary,
    _user_errors,
    console,
)


@app.command()
def demo(
    out: Path = typer.Option(Path("drivable-demo"), "--out", "-o", help="Output folder."),
    seed: int = typer.Option(0, min=0, help="Seed of the arena and the sensor noise."),
):
    """The main job on the built-in default: simulate a rescue arena (a stepfield, a 15 deg
    ramp, a bar and a cliff), classify it with the fused method, write every output and
    score it against the simulator's truth."""
    from ..demo import run_demo

    with _user_errors():
        summary, acc = run_demo(out, seed)
    scores = {
        "obstacle F1 vs truth": (
            f"{acc['obstacle_f1']:.3f}",
            f"{acc['evaluated_readings']} readings <= {acc['max_range']:g} m",
        ),
        "drivable F1 vs truth": (f"{acc['drivable_f1']:.3f}", ""),
        "false obstacles": (f"{100 * acc['false_obstacle_rate']:.2f}", "% of drivable"),
        "cliff edge found": (
            f"{100 * acc['cliff_edge_recall']:.0f}",
            f"% of {acc['cliff_edge_pieces']} pieces of 10 cm",
        ),
    }
    _print_summary(summary, out, scores)


@app.command(name="compile")
def compile_kernels(
    processes: int = typer.Option(
        None, min=1, max=64, help="Processes at once (default: one per pipeline path)."
    ),
):
    """Compile every kernel now, into the package's own cache, on all cores: what the first
    run would otherwise spend (the README's install command runs it)."""
    from ..warmup import compile_kernels as run

    seconds = run(processes)
    console.print(f"compiled the kernels in {seconds:.1f} s; later runs load them from the cache")

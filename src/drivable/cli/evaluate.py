"""``drivable evaluate``, ``drivable bench`` and ``drivable view``: scores against truth,
timings, and the result in a browser."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from ..errors import InputError
from ..names import (
    DEFAULT_METHOD,
)
from ._app import app
from ._common import (
    _METHODS_HELP,
    Protocol,
    _number,
    _replace_option,
    _user_errors,
    console,
    stop_taken,
)


@app.command()
def evaluate(
    pred: Path = typer.Argument(
        ...,
        help="point_labels.npy, a classify output folder, or a folder of per-frame predictions.",
    ),
    truth: Path = typer.Argument(
        ...,
        help="Simulator truth (.truth.npz), a SemanticKITTI .label, or a folder of .label files.",
    ),
    protocol: Protocol = typer.Option(
        "patchwork++",
        help="SemanticKITTI ground protocol: "
        "patchwork++ (vegetation left out) or patchwork "
        "(vegetation below -1.2975 m is ground).",
    ),
    cloud: Path = typer.Option(None, help="The scan (or a folder of STEM.bin) for distance bands."),
    json_out: Path = typer.Option(None, "--json", help="Write the scores as JSON too."),
    workers: int = typer.Option(
        None, min=1, max=1024, help="Many frames on a local Dask cluster of N workers."
    ),
    scheduler: str = typer.Option(None, help="Many frames on an existing Dask cluster."),
    replace: bool = _replace_option(),
):
    """Score predictions against truth: precision, recall, F1, IoU for drivable/ground and
    obstacles, coverage, per distance band, and (simulator) the cliff-edge recall.

    Examples: drivable evaluate out/ arena.truth.npz; drivable evaluate kitti/ 000000.label
    """
    from ..evaluate import evaluate_paths
    from ..io._atomic import (
        check_file_target,
        check_single_output,
        json_with,
        refuse_inputs_as_outputs,
        write_json_atomic,
    )

    with _user_errors():
        if json_out is not None:
            refuse_inputs_as_outputs([json_out], [pred, truth, cloud])
            check_file_target(json_out)
            check_single_output(
                json_out, "scores file", suffixes=(".json",), ours=json_with("kind"),
                replace=replace,
            )  # fmt: skip
        res = evaluate_paths(
            pred, truth, protocol.value, cloud, workers=workers, scheduler=scheduler
        )
        if json_out is not None:
            write_json_atomic(json_out, res, make_parent=False)
    if res["kind"] == "simulator":
        _print_sim_scores(res, truth)
    else:
        _print_kitti_scores(res, protocol.value)


def _print_sim_scores(res: dict, truth: Path) -> None:
    table = Table(
        title=f"against {escape(truth.name)} ({escape(res['scene'])}), readings within 3.5 m"
    )
    table.add_column("metric")
    for c in ("precision", "recall", "F1", "IoU"):
        table.add_column(c, justify="right")
    keys = ("precision", "recall", "f1", "iou")
    for cls in ("drivable", "obstacle"):
        s = res["overall"][cls]
        table.add_row(cls, *(f"{s[k]:.3f}" for k in keys))
    for cls in ("drivable", "obstacle"):
        for band, sc in res["bands"].items():
            table.add_row(f"{cls} {band}", *(f"{sc[cls][k]:.3f}" for k in keys))
    console.print(table)
    edge = ""
    if res.get("cliff_edge_pieces"):
        edge = (
            f"; cliff edge {100 * res['cliff_edge_recall']:.0f} % of "
            f"{res['cliff_edge_pieces']} pieces"
        )
    console.print(
        f"coverage {100 * res['overall']['coverage']:.1f} % of labelled readings; "
        f"false obstacles {100 * res['overall']['false_obstacle_rate']:.2f} % of "
        f"drivable{edge}"
    )


def _print_kitti_scores(res: dict, protocol: str) -> None:
    table = Table(title=f"SemanticKITTI ground ({protocol} protocol), %")
    table.add_column("frame")
    for c in ("P", "R", "F1", "IoU", "obstacle F1", "coverage"):
        table.add_column(c, justify="right")
    keys = ("precision", "recall", "f1", "iou")
    for frame, r in res["frames"].items():
        g = r["ground"]
        table.add_row(
            escape(frame),
            *(f"{g[k]:.2f}" for k in keys),
            f"{r['obstacle']['f1']:.2f}",
            f"{r['coverage']:.1f}",
        )
    m = res["mean"]
    table.add_row("mean (frames, then sequences)", *(f"{m[k]:.2f}" for k in keys), "", "")
    console.print(table)
    first = next(iter(res["frames"].values()))
    if "bands" in first:
        bands = Table(title="ground F1 per distance band, %")
        bands.add_column("frame")
        for b in first["bands"]:
            bands.add_column(b, justify="right")
        for frame, r in res["frames"].items():
            bands.add_row(escape(frame), *(f"{v['f1']:.2f}" for v in r["bands"].values()))
        console.print(bands)


@app.command()
def bench(
    data: list[Path] = typer.Argument(
        None,
        help="Clouds or folders of them (KITTI .bin with "
        ".label beside are scored), or sweep .npz files.",
    ),
    runs: int = typer.Option(10, min=1, max=100000, help="Timed runs after one warm-up."),
    methods: str = typer.Option(
        DEFAULT_METHOD, help=f"Comma-separated methods to time ({_METHODS_HELP})."
    ),
    out: Path = typer.Option(None, "--out", "-o", help="Folder for bench.md and bench.json."),
    scenes: bool = typer.Option(
        False, "--scenes", help="The thesis' comparison (4.3.4) on the simulator's scenes instead."
    ),
    seeds: int = typer.Option(5, min=1, max=1000, help="Seeds per scene for --scenes."),
    random: int = typer.Option(
        None,
        "--random",
        min=1,
        max=100000,
        help="The distribution over this many random arenas (drivable simulate random) instead.",
    ),
    first_seed: int = typer.Option(
        1000, min=0, help="--random: the first arena's seed (the results page reports 1000-1099)."
    ),
    sensor_height: float = typer.Option(
        None,
        callback=_number("--sensor-height", 0, 100, lo_open=True, optional=True),
        help="Sensor height above the ground for our methods, metres (Patchwork++ assumes 1.723).",
    ),
):
    """Time our methods and, when installed (pip install 'drivable[bench]'), Patchwork++ on
    the same scans in one process; per-stage times on sweeps; or --scenes for the thesis'
    comparison table; or --random N for the distribution over N random arenas.

    Examples: drivable bench data/kitti --runs 10 --out bench; drivable bench --scenes;
    drivable bench --random 100
    """
    from .. import bench as b
    from ..io._atomic import atomic_output_dir, json_text, refuse_inputs_as_outputs

    with _user_errors():
        if out is not None and out.exists() and not out.is_dir():
            raise InputError(out, "exists and is not a folder; --out names a folder")
        refuse_inputs_as_outputs([out], data or [])
        if random is not None:
            method = methods.split(",")[0].strip() or DEFAULT_METHOD
            text, res = b.run_random(random, first_seed, method)
        elif scenes:
            text, res = b.run_scenes(seeds)
        else:
            if not data:
                raise InputError("bench", "give clouds, sweeps or folders, or --scenes")
            names = tuple(m.strip() for m in methods.split(",") if m.strip())
            if not names:
                raise InputError("--methods", f"{methods!r} names no method (e.g. fused,pca)")
            from ..classifiers import METHODS

            unknown = [m for m in names if m not in METHODS]
            if unknown:
                raise InputError(
                    "--methods", f"unknown {unknown[0]!r} (known: {', '.join(METHODS)})"
                )
            text, res = b.run(data, runs=runs, methods=names, sensor_height=sensor_height)
        if out is not None:
            with atomic_output_dir(out, kind="bench") as tmp:
                (tmp / "bench.md").write_text(text + "\n")
                (tmp / "bench.json").write_text(json_text(res))
    console.print(escape(text), soft_wrap=True)


@app.command()
def view(
    directory: Path = typer.Argument(..., help="A classify (or demo) output folder."),
    port: int = typer.Option(8765, min=0, max=65535, help="Port on localhost (0: any free one)."),
):
    """Show the labelled cloud and the grid in 3-D in a browser (three.js, served on
    localhost from the package; no network). Stop with Ctrl-C.

    Example: drivable demo && drivable view drivable-demo
    """
    from ..view import serve

    with _user_errors():
        try:
            server = serve(directory, port)
        except OSError as exc:
            raise InputError(
                f"port {port}", f"cannot listen on localhost ({exc.strerror})"
            ) from None
    host, bound = server.server_address[:2]
    console.print(
        f"drivable view of {escape(str(directory))}: open http://{host}:{bound}/ (Ctrl-C stops)"
    )
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        stop_taken()
    finally:
        server.server_close()

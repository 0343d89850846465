"""The ``drivable`` command line: a thin layer over the Python API."""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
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
    sweep: Path = typer.Argument(..., help="Sweep .npz (see the README, Formats)."),
    out: Path = typer.Option(..., "--out", "-o", help="Cloud to write: .npy, .ply or .pcd."),
    calibration: list[Path] = typer.Option(None, help="Servo calibration JSON, one per joint "
                                           "in chain order, for sweeps that carry pwm."),
):
    """Assemble a sweep into one 3-D point cloud (thesis 3.2).

    Example: drivable assemble sweep.npz --out cloud.ply
    """
    from .io import WRITERS, write_cloud
    from .sweep import assemble as assemble_sweep

    with _user_errors():
        if out.suffix.lower() not in WRITERS:
            raise InputError(out, f"cannot write '{out.suffix}' (writable: {', '.join(WRITERS)})")
        sw = _load_sweep(sweep, calibration)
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
    kind: str = typer.Option("fit", help="For 'calibration': fit (a PWM sweep, then a slow "
                             "one) or repeatability (thesis 4.2.3)."),
    spoil: float = typer.Option(0.0, help="For 'calibration': share of PWM values with an "
                                "object in front of the laser."),
    list_scenes: bool = typer.Option(False, "--list", help="List the scenes and exit."),
):
    """Simulate the thesis' scanner (Hokuyo URG-04LX on a roll-tilt servo unit) in a rescue
    arena; write the sweep and its truth (SWEEP.truth.npz beside it).

    Examples: drivable simulate --list; drivable simulate stepfield --seed 3 --out sf.npz;
    drivable simulate calibration --out log.npz
    """
    from .sim import SCENES, build_scene, simulate_sweep, truth_path_for, write_truth
    from .sim.scanner import PLANS, simulate_calibration, simulate_repeatability
    from .sweep import write_npz_atomic, write_sweep

    if list_scenes or scene is None:
        table = Table(title="scenes")
        table.add_column("name"); table.add_column("what it holds")
        for name in SCENES:
            table.add_row(name, build_scene(name).description)
        table.add_row("calibration", "a calibration log: the servo stepped over a flat floor")
        table.add_row("drive", "sweeps at six poses along the course, poses.txt, world truth "
                      "(--out is a folder), for `drivable map`")
        console.print(table)
        return
    with _user_errors():
        if out is None:
            raise InputError(scene, "give --out FILE.npz")
        if scene == "calibration":
            if axis not in ("tilt", "roll"):
                raise InputError(axis, "axis must be tilt or roll")
            if kind == "repeatability":
                log = simulate_repeatability(seed=seed)
            elif kind == "fit":
                log = simulate_calibration(axis, seed=seed, spoil_share=spoil)
            else:
                raise InputError(kind, "kind must be fit or repeatability")
            write_npz_atomic(out, log)
            console.print(f"calibration log ({log['axis']}, {kind}): {log['pwm'].size} commands, "
                          f"PWM {log['pwm'].min()}-{log['pwm'].max()} -> {out}")
            return
        if scene == "drive":
            _simulate_drive(out, seed, sensor_height)
            return
        if scene not in SCENES:
            raise InputError(scene, f"unknown scene (known: {', '.join(SCENES)}, calibration, "
                                    "drive)")
        if plan not in PLANS:
            raise InputError(plan, f"unknown scan plan (known: {', '.join(PLANS)})")
        sweep, truth = simulate_sweep(build_scene(scene, seed), plan=plan, seed=seed,
                                      sensor_height=sensor_height)
        write_sweep(out, sweep)
        tpath = write_truth(truth_path_for(out), truth)
    valid = int(sweep.valid_mask().sum())
    console.print(f"{scene}: {sweep.shape[0]} scans x {sweep.shape[1]} beams, {valid} valid "
                  f"readings -> {out} (truth: {tpath.name})")


@app.command()
def calibrate(
    args: list[str] = typer.Argument(..., help="LOG.npz, or: repeatability LOG.npz"),
    out: Path = typer.Option(None, "--out", "-o", help="Calibration JSON to write (pictures "
                             "go beside it)."),
    k: int = typer.Option(40, help="Beams on each side of the centre beam (eq. 3.6)."),
):
    """Calibrate a servo with the laser against a flat floor (thesis 3.3), or measure its
    repeatability (thesis 4.2.3).

    Examples: drivable calibrate log.npz --out tilt.json; drivable calibrate repeatability
    rep.npz
    """
    import json

    from .calibration import (calibrate as run_calibration, read_calibration_log,
                              repeatability, write_calibration_pictures)

    with _user_errors():
        if args[0] == "repeatability":
            if len(args) != 2:
                raise InputError("calibrate", "usage: drivable calibrate repeatability LOG.npz")
            log = read_calibration_log(args[1])
            rows = repeatability(log, k=k)
            table = Table(title=f"repeatability of {Path(args[1]).name} (thesis 4.2.3)")
            table.add_column("series"); table.add_column("scans", justify="right")
            table.add_column("mean (deg)", justify="right"); table.add_column("std (deg)", justify="right")
            for r in rows:
                table.add_row(r["series"], str(r["scans"]), f"{r['mean_deg']:.3f}", f"{r['std_deg']:.4f}")
            console.print(table)
            if out is not None:
                out.write_text(json.dumps(rows, indent=2))
            return
        if len(args) != 1:
            raise InputError("calibrate", "usage: drivable calibrate LOG.npz --out calib.json")
        if out is None:
            raise InputError(args[0], "give --out calib.json")
        log = read_calibration_log(args[0])
        result = run_calibration(log, k=k)
        out.parent.mkdir(parents=True, exist_ok=True)
        pictures = write_calibration_pictures(result, out.parent, out.stem)
        report = {k_: v for k_, v in result.items() if not k_.startswith("_")}
        tmp = out.with_name(f".{out.name}.tmp")
        tmp.write_text(json.dumps(report, indent=2))
        tmp.replace(out)
    table = Table(title=f"{result['axis']} servo calibration from {Path(args[0]).name}")
    table.add_column("metric"); table.add_column("value", justify="right"); table.add_column("unit")
    table.add_row("ticks per degree (m, eq. 3.5)", f"{result['ticks_per_degree']:.4f}", "ticks/deg")
    table.add_row("  as time", f"{1000 * result['ms_per_degree']:.3f}", "us/deg")
    table.add_row("offset (b, eq. 3.5)", f"{result['offset_ticks']:.1f}", "ticks")
    table.add_row("residual std", f"{result['residual_deg']:.3f}", "deg")
    if result["deadband_ticks"] is not None:
        table.add_row("dead band", f"{result['deadband_ticks']:.0f} ({result['deadband_deg']:.2f} deg)", "ticks")
    else:
        table.add_row("dead band", "no slow sweep in the log", "")
    lo, hi = result["pwm_range"]
    table.add_row("PWM range", f"{lo}-{hi} ({result['pwm_range_ms'][0]:.3f}-{result['pwm_range_ms'][1]:.3f} ms)", "ticks")
    table.add_row("PWM values used / rejected", f"{result['samples_used']} / {result['samples_rejected']}", "")
    table.add_row("readings used / rejected", f"{result['readings_used']} / {result['readings_rejected']}", "")
    console.print(table)
    console.print(f"wrote {out} and {', '.join(p.name for p in pictures)}")


def _prediction_for(pred: Path, stem: str | None = None):
    """Per-reading labels from a ``point_labels.npy`` or a ``classify`` folder (or, for many
    frames, ``PRED/STEM/point_labels.npy`` or ``PRED/STEM.npy``), and the folder's grid."""
    if stem is not None:
        for cand in (pred / stem / "point_labels.npy", pred / f"{stem}.npy",
                     pred / stem / f"{stem}.npy"):
            if cand.is_file():
                pred = cand if cand.name != "point_labels.npy" else cand.parent
                break
        else:
            raise InputError(pred, f"no prediction for frame {stem} (looked for {stem}/"
                                   f"point_labels.npy and {stem}.npy)")
    folder = pred if pred.is_dir() else None
    path = pred / "point_labels.npy" if folder else pred
    if not path.is_file():
        raise InputError(path, "no such prediction file")
    try:
        labels = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise InputError(path, f"not a readable .npy ({exc})") from None
    if labels.ndim != 1 or not np.issubdtype(labels.dtype, np.integer):
        raise InputError(path, f"labels must be a 1-D integer array, got {labels.dtype} {labels.shape}")
    grid = None
    if folder is not None and (folder / "grid.npz").is_file():
        with np.load(folder / "grid.npz") as z:
            grid = {k: z[k] for k in ("labels", "origin", "resolution")}
    return labels, grid, folder


def _cloud_points_for(label_path: Path, folder: Path | None, cloud: Path | None):
    """The scan's points, for distance bands: --cloud (a file, or a folder with STEM.bin),
    the input named in the prediction's summary.json, or the .bin beside the label (or in the
    SemanticKITTI layout, ../velodyne/STEM.bin). None if none is there."""
    import json

    from .io import read_cloud

    stem = label_path.stem
    cands = []
    if cloud is not None:
        cands += [cloud] if cloud.is_file() else [cloud / f"{stem}.bin"]
    if folder is not None and (folder / "summary.json").is_file():
        cands.append(Path(json.loads((folder / "summary.json").read_text()).get("input", "")))
    cands += [label_path.with_suffix(".bin"), label_path.parent.parent / "velodyne" / f"{stem}.bin"]
    for c in cands:
        if c.is_file() and c.suffix.lower() == ".bin":
            return read_cloud(c).points
    return None


@app.command()
def evaluate(
    pred: Path = typer.Argument(..., help="point_labels.npy, a classify output folder, or a "
                                "folder of per-frame predictions."),
    truth: Path = typer.Argument(..., help="Simulator truth (.truth.npz), a SemanticKITTI "
                                 ".label, or a folder of .label files."),
    protocol: str = typer.Option("patchwork++", help="SemanticKITTI ground protocol: "
                                 "patchwork++ (vegetation left out) or patchwork "
                                 "(vegetation below -1.2975 m is ground)."),
    cloud: Path = typer.Option(None, help="The scan (or a folder of STEM.bin) for distance bands."),
    json_out: Path = typer.Option(None, "--json", help="Write the scores as JSON too."),
):
    """Score predictions against truth: precision, recall, F1, IoU for drivable/ground and
    obstacles, coverage, per distance band, and (simulator) the cliff-edge recall.

    Examples: drivable evaluate out/ arena.truth.npz; drivable evaluate kitti/ 000000.label
    """
    import json

    from .evaluate import (evaluate_kitti, evaluate_sim, mean_over_frames, read_kitti_labels)
    from .sim import read_truth

    with _user_errors():
        if protocol not in ("patchwork++", "patchwork"):
            raise InputError(protocol, "protocol must be patchwork++ or patchwork")
        if truth.is_dir():
            labels = sorted(truth.rglob("*.label"))
            if not labels:
                raise InputError(truth, "folder holds no .label files")
        elif truth.name.endswith(".truth.npz") or truth.suffix == ".npz":
            tr = read_truth(truth)
            labels_pred, grid, _ = _prediction_for(pred)
            if labels_pred.size != tr.labels.size:
                raise InputError(pred, f"{labels_pred.size} predictions for {tr.labels.size} "
                                       "readings of the truth")
            res = evaluate_sim(labels_pred, tr, grid)
            _print_sim_scores(res, truth)
            if json_out:
                json_out.write_text(json.dumps(res, indent=2, default=float))
            return
        elif truth.suffix == ".label":
            labels = [truth]
        else:
            raise InputError(truth, "truth must be a .truth.npz, a .label or a folder of them")
        frames = {}
        for lab in labels:
            semantic = read_kitti_labels(lab)
            lp, _, folder = _prediction_for(pred, None if len(labels) == 1 else lab.stem)
            if lp.size != semantic.size:
                raise InputError(lab, f"{semantic.size} labels but {lp.size} predictions")
            pts = _cloud_points_for(lab, folder, cloud)
            if protocol == "patchwork" and pts is None:
                raise InputError(lab, "the patchwork protocol needs the scan: give --cloud")
            seq = lab.parent.parent.name if lab.parent.name == "labels" else "all"
            frames[(seq, lab.stem)] = evaluate_kitti(lp, semantic, pts, protocol)
    means = mean_over_frames(frames)
    _print_kitti_scores(frames, means, protocol)
    if json_out:
        json_out.write_text(json.dumps({"frames": {f"{s}/{f}": r for (s, f), r in frames.items()},
                                        **means}, indent=2, default=float))


def _print_sim_scores(res: dict, truth: Path) -> None:
    table = Table(title=f"against {truth.name} ({res['scene']}), readings within 3.5 m")
    table.add_column("metric")
    for c in ("precision", "recall", "F1", "IoU"):
        table.add_column(c, justify="right")
    for cls in ("drivable", "obstacle"):
        s = res["overall"][cls]
        table.add_row(cls, *(f"{s[k]:.3f}" for k in ("precision", "recall", "f1", "iou")))
    for cls in ("drivable", "obstacle"):
        for band, sc in res["bands"].items():
            s = sc[cls]
            table.add_row(f"{cls} {band}", *(f"{s[k]:.3f}" for k in ("precision", "recall", "f1", "iou")))
    console.print(table)
    console.print(f"coverage {100 * res['overall']['coverage']:.1f} % of labelled readings; "
                  f"false obstacles {100 * res['overall']['false_obstacle_rate']:.2f} % of drivable"
                  + (f"; cliff edge {100 * res['cliff_edge_recall']:.0f} % of "
                     f"{res['cliff_edge_pieces']} pieces" if "cliff_edge_recall" in res
                     and res.get("cliff_edge_pieces") else ""))


def _print_kitti_scores(frames: dict, means: dict, protocol: str) -> None:
    table = Table(title=f"SemanticKITTI ground ({protocol} protocol), %")
    table.add_column("frame")
    for c in ("P", "R", "F1", "IoU", "obstacle F1", "coverage"):
        table.add_column(c, justify="right")
    for (seq, frame), r in frames.items():
        g = r["ground"]
        table.add_row(f"{seq}/{frame}", *(f"{g[k]:.2f}" for k in ("precision", "recall", "f1", "iou")),
                      f"{r['obstacle']['f1']:.2f}", f"{r['coverage']:.1f}")
    m = means["mean"]
    table.add_row("mean (frames, then sequences)", *(f"{m[k]:.2f}" for k in ("precision", "recall", "f1", "iou")), "", "")
    console.print(table)
    first = next(iter(frames.values()))
    if "bands" in first:
        bands = Table(title="ground F1 per distance band, %")
        bands.add_column("frame")
        for b in first["bands"]:
            bands.add_column(b, justify="right")
        for (seq, frame), r in frames.items():
            bands.add_row(f"{seq}/{frame}", *(f"{v['f1']:.2f}" for v in r["bands"].values()))
        console.print(bands)


@app.command()
def bench(
    data: list[Path] = typer.Argument(None, help="Clouds or folders of them (KITTI .bin with "
                                      ".label beside are scored), or sweep .npz files."),
    runs: int = typer.Option(10, help="Timed runs after one warm-up."),
    methods: str = typer.Option("fused", help="Comma-separated methods to time."),
    out: Path = typer.Option(None, "--out", "-o", help="Folder for bench.md and bench.json."),
    scenes: bool = typer.Option(False, "--scenes", help="The thesis' comparison (4.3.4) on the "
                                "simulator's scenes instead."),
    seeds: int = typer.Option(5, help="Seeds per scene for --scenes."),
    sensor_height: float = typer.Option(None, help="Sensor height above the ground for our "
                                        "methods, metres (Patchwork++ assumes 1.723)."),
):
    """Time our methods and, when installed (pip install 'drivable[bench]'), Patchwork++ on
    the same scans in one process; per-stage times on sweeps; or --scenes for the thesis'
    comparison table.

    Examples: drivable bench data/kitti --runs 10 --out bench; drivable bench --scenes
    """
    import json

    from . import bench as b
    from .classify import METHODS

    with _user_errors():
        header = f"{b.today()}, {b.machine()}"
        if scenes:
            res = b.thesis_comparison(seeds)
            text = (f"Simulated scenes, {seeds} seeds, {header}\n\n" + b.thesis_markdown(res))
        else:
            if not data:
                raise InputError("bench", "give clouds, sweeps or folders, or --scenes")
            names = [m.strip() for m in methods.split(",") if m.strip()]
            for m in names:
                if m not in METHODS:
                    raise InputError(m, f"unknown method (known: {', '.join(METHODS)})")
            for p in data:
                if not p.exists():
                    raise InputError(p, "no such file or folder")
            sweeps = [p for p in data if p.suffix == ".npz"]
            res = {}
            parts = []
            clouds = [p for p in data if p.suffix != ".npz"]
            if clouds:
                res["clouds"] = b.bench_clouds(clouds, runs=runs, methods=tuple(names),
                                               sensor_height=sensor_height)
                if not res["clouds"]["scans"]:
                    raise InputError(clouds[0], "no point clouds found")
                parts.append(b.clouds_markdown(res["clouds"]))
            for sp in sweeps:
                stages = {m: b.bench_sweep_stages(_load_sweep(sp, None), runs, m) for m in names}
                res.setdefault("sweeps", {})[sp.name] = stages
                all_stages = list(dict.fromkeys(k for st in stages.values() for k in st))
                parts.append(f"{sp.name}: ms per stage\n\n" + b.markdown_table(
                    ["stage"] + names, [[k] + [f"{stages[m].get(k, float('nan')):.2f}" for m in names]
                                        for k in all_stages]))
            text = f"Benchmark, {runs} runs after a warm-up, {header}\n\n" + "\n\n".join(parts)
    console.print(text, highlight=False, soft_wrap=True)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "bench.md").write_text(text + "\n")
        (out / "bench.json").write_text(json.dumps(res, indent=2, default=float))


@app.command()
def view(
    directory: Path = typer.Argument(..., help="A classify (or demo) output folder."),
    port: int = typer.Option(8765, help="Port on localhost (0: any free one)."),
):
    """Show the labelled cloud and the grid in 3-D in a browser (three.js, served on
    localhost from the package; no network). Stop with Ctrl-C.

    Example: drivable demo && drivable view drivable-demo
    """
    from .view import serve

    with _user_errors():
        try:
            server = serve(directory, port)
        except OSError as exc:
            raise InputError(f"port {port}", f"cannot listen on localhost ({exc.strerror})") from None
    host, bound = server.server_address[:2]
    console.print(f"drivable view of {directory}: open http://{host}:{bound}/ (Ctrl-C stops)")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()


def _load_sweep(path: Path, calibration: list[Path] | None):
    """A sweep with joint angles: its own, or its pwm through the given calibrations (which
    win over recorded joints: the user asked for them)."""
    from .sweep import read_sweep

    sweep = read_sweep(path)
    if calibration:
        from .calibration import apply_calibrations

        sweep, small_steps = apply_calibrations(sweep, calibration)
        for joint, count, band in small_steps:
            name = sweep.mount.joints[joint].name
            err_console.print(
                f"[yellow]warning:[/] {path}: {count} of {sweep.shape[0] - 1} steps of joint "
                f"'{name}' are smaller than its dead band ({band:g} ticks); the servo does not "
                "move for them (thesis 4.2.2), so those scans' angles are off", highlight=False,
                soft_wrap=True)
        return sweep
    if sweep.joints is None:
        raise InputError(path, "sweep has 'pwm' but no 'joints': give --calibration FILE "
                               "(one per joint)")
    return sweep


def _simulate_drive(out: Path, seed: int, sensor_height: float) -> None:
    from .outputs import atomic_output_dir
    from .sim import build_scene, write_truth
    from .sim.scanner import drive_poses, simulate_drive
    from .sim.truth import world_cell_truth
    from .sweep import write_npz_atomic, write_sweep

    scene = build_scene("course", seed)
    poses = drive_poses()
    runs = simulate_drive(scene, poses, seed=seed, sensor_height=sensor_height)
    origin = np.array([-1.0, -3.0])
    n = 110
    with atomic_output_dir(out) as tmp:
        for i, (sweep, truth) in enumerate(runs):
            write_sweep(tmp / f"sweep_{i:03d}.npz", sweep)
            write_truth(tmp / f"sweep_{i:03d}.truth.npz", truth)
        np.savetxt(tmp / "poses.txt", poses, fmt="%.6f", header="x y yaw (m, m, rad)")
        write_npz_atomic(tmp / "world_truth.npz", {
            "cell_labels": world_cell_truth(scene, origin, n), "origin": origin,
            "resolution": np.float64(0.1)})
        (tmp / "summary.json").write_text('{"kind": "simulated drive"}')
    console.print(f"drive through the course: {len(runs)} sweeps, poses.txt and world_truth.npz "
                  f"-> {out}")


@app.command(name="map")
def map_command(
    sweeps: list[Path] = typer.Argument(..., help="Sweeps (.npz) or clouds, one per pose."),
    poses: Path = typer.Option(..., help="Text file: x y yaw per sweep, or KITTI 3x4 rows."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    resolution: float = typer.Option(0.1, help="World cell size, metres."),
    method: str = typer.Option("fused", help="Classifier for each sweep."),
    calibration: list[Path] = typer.Option(None, help="Servo calibrations for pwm sweeps."),
):
    """Fuse sweeps taken at known robot poses into one map, with log-odds per cell (the
    probabilistic step after Stanley's height test, thesis 2.4.1): one noisy sweep does not
    block a cell for good.

    Example: drivable map drive/sweep_*.npz --poses drive/poses.txt --out drive_map
    """
    import json

    from .maps import LogOddsMap, read_poses, write_grid_npz, write_nav2_map
    from .outputs import atomic_output_dir
    from .pipeline import classify as run
    from .viz import write_classes_png

    with _user_errors():
        pose_arr = read_poses(poses)
        if len(pose_arr) != len(sweeps):
            raise InputError(poses, f"{len(pose_arr)} poses for {len(sweeps)} sweeps")
        results = [run(_load_input(p, calibration), method) for p in sweeps]
        reach = max(r.config.grid.max_range for r in results) + 0.5
        world = LogOddsMap.covering(pose_arr, reach, resolution)
        for r, pose in zip(results, pose_arr):
            world.update(r.grid.labels, r.grid.origin, r.grid.resolution, pose)
        labels = world.labels()
        with atomic_output_dir(out) as tmp:
            write_nav2_map(tmp, labels, world.origin, world.resolution)
            write_grid_npz(tmp / "grid.npz", labels, world.origin, world.resolution,
                           {"logodds": world.logodds, "probability": world.probability,
                            "observations": world.observed})
            write_classes_png(tmp / "classes.png", labels, world.origin, world.resolution,
                              sensor_xy=pose_arr[-1, :2], heading=pose_arr[-1, 2],
                              title=f"{len(sweeps)} sweeps fused")
            counts = np.bincount(labels.reshape(-1), minlength=4)
            summary = {"sweeps": [str(p) for p in sweeps], "poses": pose_arr.tolist(),
                       "method": method, "resolution": resolution,
                       "cell_labels": {"unknown": int(counts[0]), "drivable": int(counts[1]),
                                       "obstacle": int(counts[2])}}
            (tmp / "summary.json").write_text(json.dumps(summary, indent=2))
    console.print(f"{len(sweeps)} sweeps fused into {labels.shape[0]} x {labels.shape[1]} cells: "
                  f"{counts[1]} drivable, {counts[2]} obstacle, {counts[0]} unknown -> {out}")


def _load_input(path: Path, calibration: list[Path] | None):
    from .io import CLOUD_SUFFIXES, read_cloud

    if path.suffix.lower() == ".npz":
        return _load_sweep(path, calibration)
    if path.suffix.lower() in CLOUD_SUFFIXES:
        return read_cloud(path)
    raise InputError(path, f"unknown input type '{path.suffix}' (a sweep .npz or a cloud: "
                           f"{', '.join(CLOUD_SUFFIXES)})")


def _print_summary(summary: dict, out: Path, scores: dict | None = None) -> None:
    table = Table(title=f"{Path(summary['input']).name}: {summary['method']} "
                        f"({summary['profile']} profile)")
    table.add_column("metric"); table.add_column("value", justify="right"); table.add_column("unit")
    table.add_row("readings", str(summary["readings"]), "")
    for name, n in summary["reading_labels"].items():
        table.add_row(f"  {name.replace('_', ' ')}", str(n), "readings")
    for name, n in summary["cell_labels"].items():
        table.add_row(f"  {name.replace('_', ' ')}", str(n), "cells")
    if scores:
        for name, (value, unit) in scores.items():
            table.add_row(name, value, unit)
    for stage, sec in summary["seconds"].items():
        table.add_row(f"time: {stage}", f"{1000 * sec:.1f}", "ms")
    console.print(table)
    pics = sorted(p.name for p in out.glob("*.png"))
    console.print(f"outputs in [bold]{out}[/]: point_labels.npy, grid.npz, map.yaml + map.pgm, "
                  f"summary.json, {', '.join(pics)}")


@app.command()
def classify(
    input: Path = typer.Argument(..., help="Sweep .npz or point cloud (.bin .npy .pcd .ply .las)."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder (replaced only when complete)."),
    method: str = typer.Option("fused", help="fused, variance, pca or depth."),
    profile: str = typer.Option(None, help="tilting-laser or lidar (default: by input type)."),
    config: Path = typer.Option(None, help="TOML/YAML/JSON file overriding the profile."),
    calibration: list[Path] = typer.Option(None, help="Servo calibration JSON, one per joint, "
                                           "for sweeps that carry pwm."),
    pictures: bool = typer.Option(True, help="Write classes.png, features.png, side.png, depth.png."),
    sensor_height: float = typer.Option(None, help="Sensor above the ground under the robot, "
                                        "metres (e.g. 1.73 for KITTI); a sweep's mount may "
                                        "already say."),
):
    """Classify a sweep or a LiDAR scan: labels per reading and per cell, a nav2 map and
    pictures.

    Examples: drivable classify sweep.npz --out result; drivable classify 000000.bin --out
    kitti --method pca
    """
    from .classify import METHODS
    from .config import load_config
    from .outputs import atomic_output_dir, write_result
    from .pipeline import classify as run
    from .sweep import Sweep

    with _user_errors():
        if method not in METHODS:
            raise InputError(method, f"unknown method (known: {', '.join(METHODS)})")
        data = _load_input(input, calibration)
        default = "tilting-laser" if isinstance(data, Sweep) else "lidar"
        cfg = load_config(config, profile, default_profile=default)
        if sensor_height is not None:
            cfg = cfg.model_copy(update={"robot": cfg.robot.model_copy(
                update={"sensor_height": sensor_height})})
        result = run(data, method, config=cfg)
        with atomic_output_dir(out) as tmp:
            summary = write_result(result, tmp, source=str(input), pictures=pictures)
    _print_summary(summary, out)


@app.command()
def demo(
    out: Path = typer.Option(Path("drivable-demo"), "--out", "-o", help="Output folder."),
    seed: int = typer.Option(0, help="Seed of the arena and the sensor noise."),
):
    """The main job on the built-in default: simulate a rescue arena (a stepfield, a 15 deg
    ramp, a bar and a cliff), classify it with the fused method, write every output and
    score it against the simulator's truth."""
    import time as _time

    from .evaluate import cliff_edge_recall, reading_scores
    from .outputs import atomic_output_dir, write_result
    from .pipeline import classify as run
    from .sim import build_scene, simulate_sweep, write_truth
    from .sweep import write_sweep

    with _user_errors():
        t0 = _time.perf_counter()
        sweep, truth = simulate_sweep(build_scene("arena", seed), seed=seed)
        t_sim = _time.perf_counter() - t0
        result = run(sweep, "fused")
        near = np.hypot(truth.points[..., 0], truth.points[..., 1]) <= result.config.grid.max_range
        sc = reading_scores(result.point_labels, truth.labels, near)
        recall, pieces = cliff_edge_recall(result.grid.labels, result.grid.origin,
                                           result.grid.resolution, truth.cliff_edges,
                                           truth.cliff_normals,
                                           max_range=result.config.grid.max_range)
        result.seconds["simulation"] = t_sim
        accuracy = {
            "obstacle_f1": sc["obstacle"]["f1"], "obstacle_precision": sc["obstacle"]["precision"],
            "obstacle_recall": sc["obstacle"]["recall"], "drivable_f1": sc["drivable"]["f1"],
            "false_obstacle_rate": sc["false_obstacle_rate"], "cliff_edge_recall": recall,
            "cliff_edge_pieces": pieces, "evaluated_readings": sc["readings"],
        }
        with atomic_output_dir(out) as tmp:
            write_sweep(tmp / "arena.npz", sweep)
            write_truth(tmp / "arena.truth.npz", truth)
            summary = write_result(result, tmp, source="arena.npz",
                                   extra={"accuracy_vs_truth": accuracy, "seed": seed})
    scores = {
        "obstacle F1 vs truth": (f"{accuracy['obstacle_f1']:.3f}", f"{sc['readings']} readings <= 3.5 m"),
        "drivable F1 vs truth": (f"{accuracy['drivable_f1']:.3f}", ""),
        "false obstacles": (f"{100 * accuracy['false_obstacle_rate']:.2f}", "% of drivable"),
        "cliff edge found": (f"{100 * recall:.0f}", f"% of {pieces} pieces of 10 cm"),
    }
    _print_summary(summary, out, scores)


def main() -> None:
    app()


if __name__ == "__main__":
    main()

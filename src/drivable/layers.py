"""The package's layer table: its rooms from the bottom of the import stack to the top, each
module in one room, and what each room holds. A module imports only from its own room and
the rooms below it; ``tests/test_layers.py`` holds every import of ``src/drivable`` to it,
and the table on the development page is generated from it
(``python -m drivable.layers``). Imports nothing, so that the test reads it without loading
the package.

A name is a module or a package below ``drivable`` (a package's modules are in its room,
unless one of them is named on its own: ``io.text`` is below the rest of ``io``).
"""

from __future__ import annotations

LAYERS: list[tuple[str, tuple[str, ...], str]] = [
    (
        "base",
        (
            "names",
            "errors",
            "labels",
            "types",
            "wire",
            "io.text",
            "_lazy",
            "_threads",
            "_workspace",
            "_memory",
            "_coordinates_kernel",
            "web",
        ),
        "the names a user types (imports nothing, so that `drivable --help` stays light), the "
        "one-line `InputError`, the four labels, the `Cloud`, the layouts on the wire, capped "
        "reading of hand-written files, the kernels' threads, scratch arrays and memory "
        "budget, and the browser views' static files (`web`)",
    ),
    (
        "settings",
        ("config",),
        "the classifier's typed settings per stage, the two profiles, `Model` (the base of "
        "every settings file) and `sourced`",
    ),
    (
        "hardware",
        ("hardware",),
        "the thesis' hardware as numbers and models: the PWM clock (eq. 4.1), the servos "
        "(eq. 3.5), the URG-04LX, the scan plans",
    ),
    (
        "geometry",
        (
            "geometry",
            "trajectory",
            "sweep",
            "io",
            "cloud_msg",
            "tf",
            "_assembly_kernel",
            "_median_kernel",
        ),
        "the mount's kinematic chain (eqs. 3.1-3.4), poses, the sweep and its file, the "
        "point-cloud files, atomic outputs, PointCloud2 in any layout, the tf tree",
    ),
    (
        "stages",
        (
            "grid",
            "range_image",
            "sensor_height",
            "classifiers",
            "cost",
            "_range_image_kernel",
            "_sensor_height_kernel",
            "_cost_kernel",
        ),
        "the stages on arrays and the methods: the grid and its moments, the depth image, "
        "the sensor's height, variance, PCA, depth edges, the fused default, the graded cost",
    ),
    ("pipeline", ("pipeline",), "`classify()`: the stages a method asks for, in order"),
    (
        "calibration",
        ("calibration",),
        "servo calibration with the laser: the log, the fit, `calib.json`, applying it, "
        "its pictures",
    ),
    (
        "devices",
        ("devices",),
        "the real devices: the URG-04LX over SCIP 2.0, the servo boards, directed scans and "
        "levelling, recording; no driver imports the simulator or the fitter",
    ),
    (
        "sim",
        ("sim",),
        "the simulator: scenes, ray casting, the scanner, the truth, datasets, and the "
        "simulated URG, board, servos, faults and ptys that stand in for `devices`",
    ),
    (
        "apps",
        (
            "inputs",
            "jobs",
            "outputs",
            "maps",
            "viz",
            "view",
            "evaluate",
            "bench",
            "demo",
            "warmup",
            "cluster",
            "_picture_kernel",
        ),
        "what a path is, the jobs every caller runs, the output folder, nav2 maps and the "
        "log-odds fusion, the pictures, the browser view, scores, benchmarks' helpers, the "
        "demo, compiling ahead, the Dask client",
    ),
    (
        "runtime",
        ("runtime",),
        "the robot live: the bus, the thesis' modules, `RobotSpec`, the robot file, ROS 2, "
        "the live views",
    ),
    ("bag", ("bag",), "ROS bags in (a rig file, scans to sweeps), `results.mcap` out"),
    ("batch", ("batch",), "many inputs on Dask, one folder each, resumable"),
    (
        "cli",
        ("cli", "reference", "layers", "__main__", ""),
        "the command line, one file per command group; the generated references; the "
        "package's own face (`drivable`: names loaded when first used)",
    ),
]


def room_of(module: str) -> int | None:
    """The index in :data:`LAYERS` of ``drivable.X.Y`` (its longest named prefix), or None."""
    if module == "drivable":
        short = ""
    elif module.startswith("drivable."):
        short = module[len("drivable.") :]
    else:
        return None
    parts = short.split(".") if short else [""]
    for k in range(len(parts), 0, -1):
        key = ".".join(parts[:k])
        for index, (_, names, _) in enumerate(LAYERS):
            if key in names:
                return index
    return None


def markdown() -> str:
    """The table the development page shows."""
    rows = ["| room | modules | what it holds |", "|---|---|---|"]
    for name, modules, holds in LAYERS:
        shown = ", ".join(f"`{m}`" for m in modules if m) or "the package"
        rows.append(f"| {name} | {shown} | {holds} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")

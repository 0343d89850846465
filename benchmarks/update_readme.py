"""Regenerate the results in the docs from the benchmark scripts: each block between
``<!-- results:NAME -->`` and ``<!-- /results:NAME -->`` (in ``docs/results.md``,
``docs/demo.md`` or the README) is replaced by what ``benchmarks/NAME.py`` prints (its first
line, the date and machine, kept as a caption).

    python benchmarks/update_readme.py --data ../shared/data/real [--only kitti,assembly]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
PAGES = [ROOT / "docs" / "results.md", ROOT / "docs" / "demo.md", ROOT / "README.md"]


def commands(data: Path) -> dict[str, list[str]]:
    return {
        "sim_scenes": ["sim_scenes.py", "--seeds", "5"],
        "cost": ["cost.py", "--seeds", "0,1,2", "--slopes", "5,10,15,20,25,30,35"],
        "planner": ["planner.py", "--seeds", "3,4,5"],
        "kitti": ["kitti.py", str(data / "semantickitti_squeezesegv3"), "--runs", "10"],
        "speed": [
            "speed.py",
            str(data / "semantickitti_squeezesegv3"),
            str(data / "patchwork_128beam" / "000000.pcd") + ":1.5:ground",
            *("--runs", "10", "--rounds", "3", "--scaling", "--rss"),
            *("--plot", str(ROOT / "docs" / "speed_scaling.png")),
        ],
        "assembly": ["assembly.py"],
        "stages": ["stages.py", "--runs", "10"],
        "calibration": ["calibration.py"],
        "dead_band": ["dead_band.py", "--first-seed", "1000"],
        "random_arenas": ["random_arenas.py", "--count", "100"],
        "turboslam": ["turboslam.py", str(data / "turboslam_tilting_rplidar")],
        "sensor_height": ["sensor_height.py", str(data)],
        "batch": ["batch.py", str(data)],
        "scip": ["scip.py", "--runs", "2000"],
        "directed": ["directed.py", "--runs", "2"],
        "runtime": ["runtime.py", "--sweeps", "8", "--seconds", "600"],
        "soak": ["soak.py", "--minutes", "30", "--markdown"],
        "driving": ["driving.py", "--seeds", "0,1,2", "--speeds", "0.3,0.6", "--markdown"],
        "driving_both": [
            "driving.py",
            *("--seeds", "0,1,2", "--speeds", "0.3,0.6", "--both-ways", "--markdown"),
        ],
        "driving_directions": [
            "driving.py",
            *("--directions", "--seeds", "3", "--speeds", "0.1,0.3,0.6", "--markdown"),
        ],
        "driving_long_nod": [
            "driving.py",
            *("--long-nod", "--seeds", "3,4", "--speeds", "0.1,0.3,0.6", "--markdown"),
        ],
        "scenes": [
            "scenes.py",
            str(data / "nuscenes_segnet4d_seq" / "0001"),
            str(data / "nuscenes_segnet4d_seq" / "0002"),
            "--runs",
            "5",
            "--markdown",
        ],
        "scene_map": [
            "scene_map.py",
            str(data / "nuscenes_segnet4d_seq" / "0001"),
            str(data / "nuscenes_segnet4d_seq" / "0002"),
        ],
        "ros2_delivery": [
            "ros2_delivery.py",
            str(data / "semantickitti_squeezesegv3" / "000000.bin"),
            "--seconds",
            "20",
            "--markdown",
        ],
        "lidar_live": [
            "lidar_live.py",
            str(data / "semantickitti_squeezesegv3" / "000000.bin"),
            "--seconds",
            "60",
            "--markdown",
        ],
    }


def demo_block() -> str:
    """What `drivable demo` prints, in a code block, and its classes.png into docs/."""
    import shutil
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "drivable-demo"
        res = subprocess.run(
            [sys.executable, "-m", "drivable", "demo", "--out", str(out)],
            capture_output=True,
            text=True,
            check=True,
            env={"COLUMNS": "100", **__import__("os").environ},
        )
        shutil.copy(out / "classes.png", HERE.parent / "docs" / "demo_classes.png")
        shutil.copy(out / "depth.png", HERE.parent / "docs" / "demo_depth.png")
        text = res.stdout.replace(str(out), "drivable-demo")
    return "```\n" + text.rstrip() + "\n```"


def block(output: str) -> str:
    """The script's output as README text: tables and notes, the heading line as a caption,
    the command line dropped (the README names it above the block)."""
    lines = [
        ln
        for ln in output.strip().splitlines()
        if not ln.startswith("command:") and "INITIALIZATION" not in ln
    ]
    caption = lines[0]
    return "\n".join(lines[1:]).strip() + f"\n\n({caption})"


def _replace(texts: dict, name: str, body: str) -> bool:
    """The block ``name`` replaced by ``body`` in whichever page holds it."""
    pattern = re.compile(rf"(<!-- results:{name} -->\n)(.*?\n)?(<!-- /results:{name} -->)", re.S)
    for page, text in texts.items():
        if pattern.search(text):
            texts[page] = pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(3), text)
            return True
    return False


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--only", default=None)
    args = ap.parse_args()
    texts = {page: page.read_text() for page in PAGES}
    wanted = commands(args.data)
    if args.only:
        wanted = {k: v for k, v in wanted.items() if k in args.only.split(",")}
    if not args.only or "demo" in args.only.split(","):
        print("demo: " + ("updated" if _replace(texts, "demo", demo_block()) else "no block"))
    for name, cmd in wanted.items():
        out = subprocess.run(
            [sys.executable, str(HERE / cmd[0]), *cmd[1:]],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        if out.startswith("skipped"):
            print(f"{name}: {out.strip()}")
            continue
        body = block(out)
        print(f"{name}: " + ("updated" if _replace(texts, name, body) else "no block"))
        if name == "speed":  # the README shows its first table, the comparison, alone
            first, caption = body.split("\n\nper stage")[0], body.splitlines()[-1]
            _replace(texts, "speed_readme", f"{first}\n\n{caption}")
    for page, text in texts.items():
        if text != page.read_text():
            page.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

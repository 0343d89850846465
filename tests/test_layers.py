"""The import contract (issue #47): every module of ``src/drivable`` is in one room of
``drivable.layers.LAYERS`` and imports, at its top or inside a function, only from its own
room and the rooms below; the development page's table is the one generated from it."""

from __future__ import annotations

import ast
import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "drivable"


def _layers():
    # read without importing the package: the contract must not depend on what it checks
    spec = importlib.util.spec_from_file_location("_layers", PACKAGE / "layers.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path, name: str | None = None) -> set[str]:
    """The ``drivable`` modules (or names in them) that ``path`` (the module ``name``, by
    default its place in the package) imports, anywhere in it."""
    name = _module_name(path) if name is None else name
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
                if node.module:
                    found.add(target)
                else:
                    found |= {f"{target}.{alias.name}" for alias in node.names}
            elif node.module and node.module.split(".")[0] == "drivable":
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "drivable"}
    return found


def test_every_import_goes_down_the_layer_table():
    layers = _layers()
    rooms = [name for name, _, _ in layers.LAYERS]
    unplaced, upward = [], []
    for path in sorted(PACKAGE.rglob("*.py")):
        source = _module_name(path)
        here = layers.room_of(source)
        if here is None:
            unplaced.append(source)
            continue
        for target in sorted(imports_of(path)):
            if target == "drivable.__version__":  # set first in the package, before any name
                continue
            there = layers.room_of(target)
            if there is None:
                unplaced.append(target)
            elif there > here:
                upward.append(f"{source} ({rooms[here]}) imports {target} ({rooms[there]})")
    assert not unplaced, f"modules in no room of drivable.layers: {sorted(set(unplaced))}"
    assert not upward, "imports up the layer table:\n" + "\n".join(upward)


def test_the_contract_finds_an_import_up_the_table(tmp_path):
    """The check itself: a base-room module importing the pipeline inside a function, and
    one importing it absolutely, are both seen as imports up the table."""
    layers = _layers()
    probe = tmp_path / "labels.py"
    probe.write_text(
        "def f():\n    from .pipeline import classify\n\nimport drivable.viz\n"
        "from .io import text\n"
    )
    found = imports_of(probe, "drivable.labels")
    assert found == {"drivable.pipeline", "drivable.viz", "drivable.io"}
    here = layers.room_of("drivable.labels")
    assert layers.room_of("drivable.pipeline") > here and layers.room_of("drivable.viz") > here
    assert layers.room_of("drivable.io.text") < layers.room_of("drivable.io.ply")
    assert layers.room_of("drivable.classifiers.fused") == layers.room_of("drivable.cost")
    assert layers.room_of("drivable.nothing_here") is None


def test_the_development_page_shows_the_generated_table():
    page = (ROOT / "docs" / "development.md").read_text()
    match = re.search(r"<!-- layers -->\n(.*?)<!-- /layers -->", page, re.S)
    assert match, "docs/development.md has no <!-- layers --> block"
    assert match.group(1) == _layers().markdown(), (
        "the layer table is stale: python -m drivable.layers, between the layers markers"
    )

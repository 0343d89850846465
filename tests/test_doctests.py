"""The examples in the package's docstrings run and give what they say: every module whose
source holds a ``>>>`` example is imported and its examples run with doctest."""

import doctest
import importlib
from pathlib import Path

import pytest

import drivable

PACKAGE = Path(drivable.__file__).parent
WITH_EXAMPLES = sorted(
    ".".join(("drivable", *p.relative_to(PACKAGE).with_suffix("").parts)).removesuffix(".__init__")
    for p in PACKAGE.rglob("*.py")
    if ">>> " in p.read_text()
)


def test_the_examples_are_found():
    assert {"drivable.hardware", "drivable.wire", "drivable.classifiers.depth_edges"} <= set(
        WITH_EXAMPLES
    )


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, extraglobs={"np": __import__("numpy")}, verbose=False)
    assert result.attempted > 0, f"{name}: no example ran"
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"

"""A package face that loads its names on first use (PEP 562), so that importing one light
module of a package does not import the heavy ones beside it."""

from __future__ import annotations

import importlib


def lazy_names(package: str, where: dict[str, str]):
    """``__getattr__`` and ``__dir__`` for ``package``: each name of ``where`` is loaded
    from its module (``where[name]``, relative to the package) when first asked for."""
    module = importlib.import_module(package)

    def __getattr__(name: str):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{where[name]}", package), name)
        setattr(module, name, value)
        return value

    def __dir__():
        return sorted({*vars(module), *where})

    return __getattr__, __dir__

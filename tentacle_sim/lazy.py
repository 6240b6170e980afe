"""Lazy re-exports for a package's ``__init__``: a name is imported from its module on first use.

A package that re-exports names from heavy submodules (mcap, scipy, trimesh) would otherwise load
them all on ``import``; with these, ``import tentacle_sim.anatomy`` costs nothing until a name is read.

    __getattr__, __dir__ = lazy_exports(__name__, {"Lumen": "lumen", ...}, globals())
"""

from __future__ import annotations

import importlib
from typing import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, sources: Mapping[str, str],
                 namespace: dict) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of `package`.

    Args:
        package: The package's ``__name__``.
        sources: Exported name -> the submodule defining it, relative to `package` (dotted).
        namespace: The package's ``globals()``: a name, once imported, is kept there.
    """

    def __getattr__(name: str):
        if name not in sources:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{sources[name]}", package), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(sources))

    return __getattr__, __dir__

"""Anatomy: lumen centreline trees and meshes, shipped phantoms, and routes through them.

trimesh and manifold3d are imported only when a mesh is read or built. See docs/anatomy.md.
Note: the package attributes ``route`` and ``tube_mesh`` are the functions; their modules are
``tentacle_sim.anatomy.route`` and ``tentacle_sim.anatomy.tube_mesh`` in ``sys.modules``.

Names are imported on first use (module ``__getattr__``), so a scenario that only needs `Lumen`
loads neither the readers, the routes nor the wall.
"""

from __future__ import annotations

import sys
import types
from typing import TYPE_CHECKING

from tentacle_sim.lazy import lazy_exports

_SOURCES = {
    "Branch": "lumen",
    "Location": "lumen",
    "Lumen": "lumen",
    "WallProperties": "lumen",
    "check_tree": "lumen",
    "PHANTOMS": "phantoms",
    "aortic_arch": "phantoms",
    "bronchial_tree": "phantoms",
    "curved_tube": "phantoms",
    "straight_tube": "phantoms",
    "load_lumen": "reader",
    "parse_lumen": "reader",
    "read_mesh": "reader",
    "Route": "route",
    "route": "route",
    "route_path_toml": "route",
    "inward_mesh": "tube_mesh",
    "tube_mesh": "tube_mesh",
}

__all__ = [
    "Branch", "Lumen", "WallProperties", "Location", "check_tree",
    "load_lumen", "parse_lumen", "read_mesh",
    "tube_mesh", "inward_mesh",
    "bronchial_tree", "aortic_arch", "straight_tube", "curved_tube", "PHANTOMS",
    "Route", "route", "route_path_toml",
]

if TYPE_CHECKING:  # editors and type checkers see the real objects
    from tentacle_sim.anatomy.lumen import Branch, Location, Lumen, WallProperties, check_tree
    from tentacle_sim.anatomy.phantoms import PHANTOMS, aortic_arch, bronchial_tree, curved_tube, straight_tube
    from tentacle_sim.anatomy.reader import load_lumen, parse_lumen, read_mesh
    from tentacle_sim.anatomy.route import Route, route, route_path_toml
    from tentacle_sim.anatomy.tube_mesh import inward_mesh, tube_mesh


__getattr__, __dir__ = lazy_exports(__name__, _SOURCES, globals())


_SHADOWED = ("route", "tube_mesh")
"""Functions named as their own modules."""


class _Package(types.ModuleType):
    """This package, whose ``route`` and ``tube_mesh`` stay the functions when their modules load
    (the import system sets a package attribute for each submodule it loads)."""

    def __setattr__(self, name: str, value) -> None:
        if name in _SHADOWED and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

"""Anatomy: lumen centreline trees and meshes, shipped phantoms, and routes through them.

trimesh and manifold3d are imported only when a mesh is read or built. See docs/anatomy.md.
Note: the package attributes ``route`` and ``tube_mesh`` are the functions; their modules are
``tentacle_sim.anatomy.route`` and ``tentacle_sim.anatomy.tube_mesh`` in ``sys.modules``.
"""

from tentacle_sim.anatomy.lumen import (
    Branch,
    Location,
    Lumen,
    WallProperties,
    check_tree,
)
from tentacle_sim.anatomy.phantoms import (
    PHANTOMS,
    aortic_arch,
    bronchial_tree,
    curved_tube,
    straight_tube,
)
from tentacle_sim.anatomy.reader import load_lumen, parse_lumen, read_mesh
from tentacle_sim.anatomy.route import Route, route, route_path_toml
from tentacle_sim.anatomy.tube_mesh import inward_mesh, tube_mesh

__all__ = [
    "Branch", "Lumen", "WallProperties", "Location", "check_tree",
    "load_lumen", "parse_lumen", "read_mesh",
    "tube_mesh", "inward_mesh",
    "bronchial_tree", "aortic_arch", "straight_tube", "curved_tube", "PHANTOMS",
    "Route", "route", "route_path_toml",
]

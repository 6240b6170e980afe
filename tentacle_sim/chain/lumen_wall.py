"""The lumen's wall in the chain's model: a spec edit (`LumenWallEdit`) and the per-frame body
samples the lumen metrics use (`BodySamples`).

The wall is added by `tentacle_sim.anatomy.wall.add_lumen_wall` with the lumen's own friction and
contact stiffness; which collision method it uses is chosen there, by measurement.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tentacle_sim.anatomy.lumen import Lumen
from tentacle_sim.design.model import Design

if TYPE_CHECKING:
    import mujoco

__all__ = ["LumenWallEdit", "WALL_NAME", "wall_mesh", "BodySamples", "BODY_SAMPLE_SPACING",
           "IN_CONTACT_DISTANCE"]

WALL_NAME = "lumen"
"""Name prefix of the wall's asset and geoms in the compiled model."""

IN_CONTACT_DISTANCE = 5e-5
"""A body point this close to the wall [m] counts as touching it (metric `lumen.in_contact`)."""

BODY_SAMPLE_SPACING = 5e-4
"""Largest spacing of the body points where the lumen clearance is measured [m]."""

_MESHES: dict = {}


def wall_mesh(lumen: Lumen):
    """The closed, outward-normal cavity surface of `lumen` (its mesh file, or the union of its
    tubes), built once per lumen file and kept."""
    key = (lumen.source, lumen.mesh_file, lumen.mesh_scale)
    if key not in _MESHES:
        if lumen.mesh_file is not None:
            from tentacle_sim.anatomy.reader import read_mesh

            _MESHES[key] = read_mesh(lumen.mesh_file, lumen.mesh_scale, source=lumen.source)
        else:
            from tentacle_sim.anatomy.tube_mesh import tube_mesh

            _MESHES[key] = tube_mesh(lumen.branches, source=lumen.source)
    return _MESHES[key]


def wall_segments(lumen: Lumen) -> np.ndarray:
    """The lumen as tapered tubes, rows (ax ay az bx by bz ra rb) [m] (`anatomy.wall.tube_segments`)."""
    from tentacle_sim.anatomy.wall import tube_segments

    return np.vstack([tube_segments(b.points, b.radii) for b in lumen.branches])


@dataclass(frozen=True)
class LumenWallEdit:
    """A spec edit that adds the wall of `lumen` to the world (see `builder.build_chain`).

    Attributes:
        lumen: The lumen.
        method: Collision method of `anatomy.wall.add_lumen_wall`, or None: ``"sdf"`` (the mesh's
            distance octree) for a lumen given by a mesh file, ``"tube_sdf"`` (the native plugin's
            exact tube-tree distance) for a centreline tree.
    """

    lumen: Lumen
    method: str | None = None

    def __call__(self, spec: mujoco.MjSpec) -> None:
        from tentacle_sim.anatomy.wall import add_lumen_wall

        # a segmented surface is the wall itself; a centreline tree is exactly its tubes (measured
        # in scripts/benchmarks/bench_lumen_contact.py: the exact tube distance never leaked)
        method = self.method or ("sdf" if self.lumen.mesh_file is not None else "tube_sdf")
        wall = self.lumen.wall
        mesh = wall_mesh(self.lumen) if method != "tube_sdf" else None
        segments = wall_segments(self.lumen) if method != "sdf" else None
        add_lumen_wall(spec, mesh, friction=wall.friction, timeconst=wall.timeconst, dampratio=wall.dampratio,
                       method=method, name=WALL_NAME, segments=segments)


class BodySamples:
    """Fixed material points along the tentacle (at most `BODY_SAMPLE_SPACING` apart, both ends
    included) with the body's radius there: a segment's, or a magnet's where one sits."""

    def __init__(self, design: Design):
        length = design.total_length
        n = max(2, int(np.ceil(length / BODY_SAMPLE_SPACING)) + 1)
        self.arcs = np.linspace(0.0, length, n)
        radii = np.array([0.5 * design.segment_at(s).diameter for s in self.arcs])
        for m in design.magnets:
            on = (self.arcs >= m.start) & (self.arcs <= m.end)
            radii[on] = np.maximum(radii[on], 0.5 * m.diameter)
        self.radii = radii

    def exposed(self, exposed_length: float, total_length: float) -> np.ndarray:
        """Mask of the samples outside the introducer when `exposed_length` [m] is out."""
        return self.arcs >= total_length - exposed_length - 1e-12

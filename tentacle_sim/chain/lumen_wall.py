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

__all__ = ["LumenWallEdit", "WALL_NAME", "WALL_GATE_BIT", "contact_force_bound", "IMPACT_SPEED", "wall_mesh", "BodySamples", "BODY_SAMPLE_SPACING",
           "IN_CONTACT_DISTANCE"]

WALL_NAME = "lumen"
"""Name prefix of the wall's asset and geoms in the compiled model."""

WALL_GATE_BIT = 4
"""Contact bit of the wall in a chain's model: the wall's contype, and a bit of every tentacle
capsule's conaffinity that the tube SDF plugin's gate clears while the capsule cannot reach the wall
(`anatomy.wall.add_lumen_wall`'s ``gate_bit``; no other geom has it, so obstacles never touch the
wall and the wall never touches them)."""

IN_CONTACT_DISTANCE = 5e-5
"""A body point this close to the wall [m] counts as touching it (metric `lumen.in_contact`)."""

IMPACT_SPEED = 1.0
"""Fastest a tentacle's body meets the wall in `contact_force_bound` [m/s] (catheters are pushed at
mm/s to cm/s; a link snapping free measured 0.07 m/s)."""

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


def contact_force_bound(design: Design, b_max: float, *, gravity: float = 9.81, timeconst: float = 0.01,
                        speed: float = IMPACT_SPEED) -> float:
    """The largest total normal force [N] the wall can physically carry from `design` in a field of
    at most `b_max` [T]; a larger one is a numerical failure of the contact (measured: a catheter
    wedged on a carina at a 5 ms step, 0.5-12 kN against a bound of 20 N).

    Every wall force is balanced by the body's own loads: each link is a lever of length l, so a
    moment M on it presses the wall with at most 2 M / l (a couple of forces at its ends). Its
    hinge's elastic moment is at most k (pi / 2) (k the stiffer bending stiffness [N m/rad]: a hinge
    bent 90 deg within one link is a fold this section cannot make), the field's couple |m| B, and
    the whole body's weight and its momentum, stopped from `speed` [m/s] within one contact
    `timeconst` [s], add m (g + speed / timeconst):

        F_max = sum_links (pi k + 2 |m| B) / l + M (g + speed / timeconst)

    The introducer's push is not a separate term: a pushed body presses the wall through its
    bends, which the elastic term bounds.
    """
    from tentacle_sim.chain.builder import chain_layout

    bodies = chain_layout(design).bodies
    total = sum(b.mass for b in bodies)
    out = total * (abs(gravity) + speed / timeconst)
    for b in bodies:
        length = b.end - b.start
        if length > 0:
            out += (np.pi * float(np.max(b.stiffness[:2])) + 2.0 * float(np.linalg.norm(b.moment)) * b_max) / length
    return float(out)


@dataclass(frozen=True)
class LumenWallEdit:
    """A spec edit that adds the wall of `lumen` to the world (see `builder.build_chain`).

    Attributes:
        lumen: The lumen.
        method: Collision method of `anatomy.wall.add_lumen_wall`, or None: ``"sdf"`` (the mesh's
            distance octree) for a lumen given by a mesh file, ``"tube_sdf"`` (the native plugin's
            exact tube-tree distance) for a centreline tree.
        gate: ``"tube_sdf"``: the wall gets its own contact bit, `WALL_GATE_BIT`, and the plugin's
            gate skips the capsules that cannot reach the wall in the coming step (MuJoCo's
            capsule-SDF narrowphase costs about 86 distance queries a capsule, near the wall or
            not). False: every exposed capsule is tested every step (to measure the gate).
    """

    lumen: Lumen
    method: str | None = None
    gate: bool = True

    def __call__(self, spec: mujoco.MjSpec) -> None:
        from tentacle_sim.anatomy.wall import add_lumen_wall
        from tentacle_sim.chain.collision import TENTACLE_CONAFFINITY, TENTACLE_CONTYPE

        # a segmented surface is the wall itself; a centreline tree is exactly its tubes (measured
        # in scripts/benchmarks/bench_lumen_contact.py: the exact tube distance never leaked)
        method = self.method or ("sdf" if self.lumen.mesh_file is not None else "tube_sdf")
        wall = self.lumen.wall
        mesh = wall_mesh(self.lumen) if method != "tube_sdf" else None
        segments = wall_segments(self.lumen) if method != "sdf" else None
        gated = method == "tube_sdf" and self.gate
        bits = {}
        if gated:  # the wall touches the capsules through its own bit, which the plugin's gate manages
            for geom in spec.geoms:
                if geom.contype == TENTACLE_CONTYPE and geom.conaffinity == TENTACLE_CONAFFINITY:
                    geom.conaffinity = TENTACLE_CONAFFINITY | WALL_GATE_BIT
            bits = {"contype": WALL_GATE_BIT, "conaffinity": 0, "gate_bit": WALL_GATE_BIT,
                    "gate_contype": TENTACLE_CONTYPE}
        add_lumen_wall(spec, mesh, friction=wall.friction, timeconst=wall.timeconst_at(spec.option.timestep),
                       dampratio=wall.dampratio,
                       method=method, name=WALL_NAME, segments=segments, **bits)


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

"""Static obstacles: the `Obstacle` description and its MuJoCo geoms, which only the tentacle touches.

`Obstacle` is plain data (scenarios, the physics and the recorders all use it); `ObstacleEdit`
adds their geoms to a chain's spec (`builder.build_chain(spec_edits=...)`); `mujoco` is imported
only then, so that parsing a scenario stays light.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable

import numpy as np

if TYPE_CHECKING:
    import mujoco

__all__ = ["Obstacle", "ObstacleEdit", "add_obstacles", "obstacle_geom_name", "OBSTACLE_KINDS",
           "MAX_OBSTACLE_SIZE"]

OBSTACLE_KINDS = {"box": 3, "capsule": 2, "plane": 2}
"""Obstacle kind -> number of entries in its ``size``."""

MAX_OBSTACLE_SIZE = 1.0
"""Largest obstacle size [m] (MuJoCo's collision crashes on sizes near 1e15 m)."""


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle, world frame.

    Attributes:
        kind: ``"box"``, ``"capsule"`` or ``"plane"``.
        position: Centre [m], shape (3,).
        quaternion: Orientation (w, x, y, z) [-], shape (4,).
        size: ``box``: half extents (3,) [m]; ``capsule``: (radius, half_length) [m], axis along
            local z; ``plane``: (half_x, half_y) [m] of the drawn patch, normal along local z.
        name: Label.
    """

    kind: str
    position: np.ndarray
    quaternion: np.ndarray
    size: np.ndarray
    name: str = ""


def obstacle_geom_name(obstacle: Obstacle, index: int) -> str:
    return f"obstacle_{obstacle.name or index}"


def add_obstacles(spec: mujoco.MjSpec, obstacles: Iterable[Obstacle]) -> None:
    """Add each obstacle to the world body (friction 0.1: a wet lumen is slippery)."""
    import mujoco

    from tentacle_sim.chain.collision import OBSTACLE_CONAFFINITY, OBSTACLE_CONTYPE

    for i, ob in enumerate(obstacles):
        size = np.asarray(ob.size, dtype=float)
        if ob.kind == "box":
            kind, size3 = mujoco.mjtGeom.mjGEOM_BOX, size
        elif ob.kind == "capsule":
            kind, size3 = mujoco.mjtGeom.mjGEOM_CAPSULE, [size[0], size[1], 0.0]
        elif ob.kind == "plane":
            kind, size3 = mujoco.mjtGeom.mjGEOM_PLANE, [size[0], size[1], 1e-3]
        else:
            raise ValueError(f"unknown obstacle kind {ob.kind!r}")
        spec.worldbody.add_geom(name=obstacle_geom_name(ob, i), type=kind, size=size3, pos=ob.position,
                                quat=ob.quaternion, contype=OBSTACLE_CONTYPE,
                                conaffinity=OBSTACLE_CONAFFINITY, friction=[0.1, 0.005, 0.0001],
                                rgba=[0.55, 0.55, 0.6, 0.5])


@dataclass(frozen=True)
class ObstacleEdit:
    """A spec edit that adds `obstacles` to the world (see `builder.build_chain`)."""

    obstacles: tuple[Obstacle, ...]

    def __call__(self, spec: mujoco.MjSpec) -> None:
        add_obstacles(spec, self.obstacles)

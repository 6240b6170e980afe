"""Static obstacles as MuJoCo geoms that only the tentacle touches."""

from __future__ import annotations

from typing import Iterable

import mujoco
import numpy as np

from tentacle_sim.builder import OBSTACLE_CONAFFINITY, OBSTACLE_CONTYPE
from tentacle_sim.recorders.base import Obstacle

__all__ = ["add_obstacles", "obstacle_geom_name"]


def obstacle_geom_name(obstacle: Obstacle, index: int) -> str:
    return f"obstacle_{obstacle.name or index}"


def add_obstacles(spec: mujoco.MjSpec, obstacles: Iterable[Obstacle]) -> None:
    """Add each obstacle to the world body (friction 0.1: a wet lumen is slippery)."""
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

"""Paths that a design can follow exactly at full deployment: its own equilibrium centreline.

`equilibrium_path` deploys the whole tentacle, ramps the field B* up from rest and returns the
centreline (exit, every joint, tip) as a polyline path. Planning along it must find B* (or a field
with the same equilibrium) at the final step: the planner's check against a known answer.
"""

from __future__ import annotations

import numpy as np

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.geometry.path import DesiredPath, parse_path
from tentacle_sim.planning.deployment import Deployment

__all__ = ["equilibrium_path"]


def equilibrium_path(design, field, *, gravity: bool = True, ramp_steps: int = 20,
                     name: str = "planted") -> tuple[DesiredPath, bool]:
    """The fully deployed equilibrium centreline under `field` [T] as a path.

    Returns:
        (the path, whether that equilibrium is stable).
    """
    chain = build_chain(design, gravity=gravity, insertion=True)
    dep = Deployment(chain)
    q = np.zeros(dep.n_hinges)
    b = np.asarray(field, float)
    for a in np.linspace(0.0, 1.0, ramp_steps + 1)[1:]:
        eq = dep.solve(a * b, q)
        q = eq.q
    starts = np.array([body.start for body in chain.layout.bodies])
    arcs = np.concatenate([[0.0], starts[starts > 0], [design.total_length]])  # the polyline's vertices
    points = dep.points(q, arcs)
    path = parse_path({"path": {"name": name, "points": points.tolist()}}, name,
                      base_position=design.base_position, base_quaternion=design.base_quaternion)
    return path, bool(eq.stable)

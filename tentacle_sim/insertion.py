"""Deployment through a rigid, straight introducer at the base.

The carriage (a mocap body) sets how much of the tentacle is out: exposed length e(t) puts the
proximal end at z = e - L along the clamp axis. Joints still inside the introducer (z < 0) are
held straight by stiffening their springs (and dampers, so the relaxation time stays the same):
the wall keeps the section aligned, and a magnet inside cannot bend it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from tentacle_sim.builder import Chain

__all__ = ["Introducer"]


class Introducer:
    """A simulator hook (``before_step``) that follows an insertion schedule.

    Args:
        chain: A chain built with ``insertion=True``.
        schedule: Object with ``exposed_length(t)`` [m].
        wall_stiffening: Factor on the joint stiffness inside the introducer [-].
    """

    def __init__(self, chain: Chain, schedule, wall_stiffening: float = 1e4):
        if chain.carriage_mocap < 0:
            raise ValueError("the chain was built without an introducer (insertion=False)")
        self.chain = chain
        self.schedule = schedule
        self.stiffening = wall_stiffening
        model = chain.model
        self.mocap = chain.carriage_mocap
        self.jids = model.dof_jntid[chain.hinge_dofs]
        self.arc = np.array([chain.layout.bodies[b].start for b in chain.dof_body])
        self.k = model.jnt_stiffness[self.jids].copy()
        self.c = model.dof_damping[chain.hinge_dofs].copy()
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, chain.design.base_quaternion)
        self.axis = rot.reshape(3, 3)[:, 2]
        self.inside = np.zeros(self.arc.size, dtype=bool)

    def offset(self, t: float) -> float:
        """Position of the tentacle's proximal end along the clamp axis [m] (<= 0)."""
        return self.schedule.exposed_length(t) - self.chain.design.total_length

    @property
    def free(self) -> np.ndarray:
        """Hinges outside the introducer, shape (nv_hinge,)."""
        return ~self.inside

    def before_step(self, data: mujoco.MjData, t: float) -> None:
        offset = self.offset(t)
        data.mocap_pos[self.mocap] = self.chain.design.base_position + offset * self.axis
        data.mocap_quat[self.mocap] = self.chain.design.base_quaternion
        inside = self.arc + offset < 0.0
        if np.any(inside != self.inside):
            self.inside = inside
            scale = np.where(inside, self.stiffening, 1.0)
            model = self.chain.model
            model.jnt_stiffness[self.jids] = self.k * scale
            model.dof_damping[self.chain.hinge_dofs] = self.c * scale

"""Force sources: objects the simulator calls every step to add wrenches to the bodies.

`MagneticWrench` is the m x B callback: for every body with a dipole moment (a magnet, or a link
of a magnetized segment) it applies tau = (R m) x B(t) and, where the field has a gradient,
F = grad(m . B) at the moment's location. A new kind of load is one new class with `apply`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from tentacle_sim.builder import Chain
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.fields import FieldSource

__all__ = ["ForceSource", "MagneticWrench", "dipole_torque", "dipole_force"]


@runtime_checkable
class ForceSource(Protocol):
    """Adds its wrench to ``data.xfrc_applied`` (world frame, at each body's centre of mass)."""

    def apply(self, data: mujoco.MjData, t: float) -> None:
        ...


def dipole_torque(moments: np.ndarray, b: np.ndarray) -> np.ndarray:
    """tau = m x B [N m] for moments [A m^2], shape (n, 3), in a field b [T], shape (3,)."""
    # one small matmul with the skew matrix of B: np.cross costs ~20 us on tiny arrays
    skew = np.array([[0.0, -b[2], b[1]], [b[2], 0.0, -b[0]], [-b[1], b[0], 0.0]])  # m @ [B]x = m x B
    return moments @ skew


def dipole_force(moments: np.ndarray, gradient: np.ndarray) -> np.ndarray:
    """F_j = sum_i m_i dB_i/dx_j [N]: the force grad(m . B) on dipoles in a field gradient [T/m]."""
    return moments @ gradient


class MagneticWrench:
    """The m x B (and grad(m . B)) callback for a chain.

    Args:
        chain: The compiled chain (its bodies' moments in the local frame).
        field: Source of the applied field B(t) [T] (errors included, e.g. `PerturbedField`).
    """

    def __init__(self, chain: Chain, field: FieldSource):
        self.field = field
        active = np.flatnonzero(np.linalg.norm(chain.moments_local, axis=1) > 0)
        self.body_ids = chain.body_ids[active]
        self.moments_local = chain.moments_local[active]
        # where each moment sits in its body frame: magnet centre, or the body's centre of mass
        offsets = np.array([[0.0, 0.0, chain.layout.bodies[i].com] for i in active]).reshape(-1, 3)
        for mi, bi in enumerate(chain.layout.magnet_bodies):
            k = np.flatnonzero(active == bi)
            if k.size:
                offsets[k[0]] = chain.magnet_offsets()[mi]
        self.offsets = offsets
        self.last_field = np.zeros(3)

    def moments_world(self, data: mujoco.MjData) -> np.ndarray:
        """World-frame moments of the magnetic bodies [A m^2], shape (n, 3)."""
        rot = data.xmat[self.body_ids].reshape(-1, 3, 3)
        return (rot @ self.moments_local[:, :, None])[:, :, 0]

    def apply(self, data: mujoco.MjData, t: float) -> None:
        b = np.asarray(self.field.field(t), dtype=float)
        if not np.isfinite(b).all():
            raise SimulationDiverged(f"the field source returned a non-finite field {b.tolist()} T "
                                     f"at t = {t:.6g} s")
        self.last_field = b
        m = self.moments_world(data)
        torque = dipole_torque(m, b)
        grad = self.field.gradient(t)
        if grad.any():
            rot = data.xmat[self.body_ids].reshape(-1, 3, 3)
            at = data.xpos[self.body_ids] + np.einsum("bij,bj->bi", rot, self.offsets)
            force = dipole_force(m, grad)
            torque = torque + np.cross(at - data.xipos[self.body_ids], force)
            data.xfrc_applied[self.body_ids, :3] += force
        data.xfrc_applied[self.body_ids, 3:] += torque

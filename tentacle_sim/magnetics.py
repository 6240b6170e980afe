"""Force sources: objects the simulator calls every step to add wrenches to the bodies.

`MagneticWrench` is the m x B callback: for every body with a dipole moment (a magnet, or a link
of a magnetized segment) it applies tau = (R m) x B(t) and, where the field has a gradient,
F = grad(m . B) at the moment's location. On top of that, position-dependent loads on point
dipoles fixed in the bodies (`tentacle_sim.magnet_points`): the magnet-magnet interaction (every
pair of rigid magnets on different bodies, `dipoles.pair_wrench`) unless the design switches it off,
and the field of external point dipoles (`external_magnets.ExternalMagnets`): tau = m x B(p),
F = G(p) m. A new kind of load is one new class with `apply`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from tentacle_sim.builder import Chain
from tentacle_sim.dipole_reach import too_close
from tentacle_sim.dipoles import pair_wrench
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.external_magnets import ExternalMagnets
from tentacle_sim.fields import FieldSource
from tentacle_sim.magnet_points import MagneticPoints, field_points, interaction_active, magnet_points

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
        field: Source of the applied homogeneous field B(t) [T] (errors included, e.g. `PerturbedField`).
        external: External point dipoles (their field and gradient act on `field_points`).
    """

    def __init__(self, chain: Chain, field: FieldSource, external: ExternalMagnets = ExternalMagnets()):
        self.field = field
        self.external = external
        points = magnet_points(chain) if interaction_active(chain) else None
        self.interacting: MagneticPoints | None = points if points is not None and len(points.pairs) else None
        self.field_points: MagneticPoints | None = field_points(chain) if len(external) else None
        self._all_body_ids = chain.body_ids
        self._radii = np.array([b.radius for b in chain.layout.bodies])
        self._body_names = [b.name for b in chain.layout.bodies]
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
        if self.interacting is not None:
            self._apply_interaction(data)
        if self.field_points is not None:
            self._apply_external(data, t)

    @staticmethod
    def _add_point_wrenches(data: mujoco.MjData, pts: MagneticPoints, at, force, torque) -> None:
        """Forces [N] at points `at` [m] and torques [N m] onto the carriers' centres of mass."""
        moving = pts.body >= 0  # the clamp is welded: a wrench on it does nothing
        ids = pts.body_ids[moving]
        torque = torque[moving] + np.cross(at[moving] - data.xipos[ids], force[moving])
        np.add.at(data.xfrc_applied, (ids, slice(0, 3)), force[moving])
        np.add.at(data.xfrc_applied, (ids, slice(3, 6)), torque)

    def _apply_interaction(self, data: mujoco.MjData) -> None:
        pts = self.interacting
        pos, mom = pts.world(data)
        a, b = pts.pairs[:, 0], pts.pairs[:, 1]
        f_ab, tau_a, tau_b = pair_wrench(pos[a] - pos[b], mom[a], mom[b])
        force = np.zeros_like(pos)
        torque = np.zeros_like(pos)
        np.add.at(force, a, f_ab)
        np.add.at(force, b, -f_ab)
        np.add.at(torque, a, tau_a)
        np.add.at(torque, b, tau_b)
        self._add_point_wrenches(data, pts, pos, force, torque)

    def _apply_external(self, data: mujoco.MjData, t: float) -> None:
        pts = self.field_points
        dipoles = self.external.at(t)
        hit = too_close(dipoles.positions, data.xpos[self._all_body_ids], self._radii)
        if hit is not None:
            name = self.external.magnets[hit[0]].name
            raise SimulationDiverged(
                f"external magnet {name!r} came within the section radius ({self._radii[hit[1]] * 1e3:g} mm) of "
                f"{self._body_names[hit[1]]} at t = {t:.6g} s, where the point-dipole model breaks down; "
                "keep the magnet's path farther from the tentacle")
        pos, mom = pts.world(data)
        b = dipoles.field_at(pos)
        force = np.einsum("nij,ni->nj", dipoles.gradient_at(pos), mom)  # grad(m . B)
        if not (np.isfinite(b).all() and np.isfinite(force).all()):
            raise SimulationDiverged(f"an external magnet's field became non-finite at t = {t:.6g} s "
                                     "(a magnet at a dipole's centre)")
        self._add_point_wrenches(data, pts, pos, force, np.cross(mom, b))

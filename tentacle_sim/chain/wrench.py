"""Force sources: objects the simulator calls every step to add wrenches to the bodies.

`MagneticWrench` is the m x B callback: for every body with a dipole moment (a magnet, or a link
of a magnetized segment) it applies tau = (R m) x B(t) and, where the field has a gradient,
F = grad(m . B) at the moment's location. On top of that, position-dependent loads on point
dipoles fixed in the bodies (`tentacle_sim.chain.magnet_points`): the magnet-magnet interaction (every
pair of rigid magnets on different bodies, `dipoles.pair_wrench`) unless the design switches it off,
and the field of external point dipoles (`external_magnets.ExternalMagnets`): tau = m x B(p),
F = G(p) m. A new kind of load is one new class with `apply`.
"""

from __future__ import annotations

import functools
import math

from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from tentacle_sim.chain.builder import Chain
from tentacle_sim.magnetics.reach import too_close
from tentacle_sim.magnetics.dipoles import K_DIPOLE
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.magnetics.external import ExternalMagnets
from tentacle_sim.magnetics.sources import FieldSource
from tentacle_sim.chain.magnet_points import MagneticPoints, field_points, interaction_active, magnet_points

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
        if self.interacting is not None:
            self._pair_list = [(int(a), int(b)) for a, b in self.interacting.pairs]
            self._pair_carriers = [int(i) if body >= 0 else -1
                                   for i, body in zip(self.interacting.body_ids, self.interacting.body)]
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
        bodies, carrier = _carriers(ids)  # several points may share a body: sum per body
        data.xfrc_applied[bodies, :3] += carrier @ force[moving]
        data.xfrc_applied[bodies, 3:] += carrier @ torque

    def _apply_interaction(self, data: mujoco.MjData) -> None:
        # a handful of magnets: plain floats are ~10x faster than numpy on (npair, 3) arrays
        pts = self.interacting
        pos, mom = pts.world(data)
        p, m = pos.tolist(), mom.tolist()
        force = [[0.0, 0.0, 0.0] for _ in p]
        torque = [[0.0, 0.0, 0.0] for _ in p]
        for a, b in self._pair_list:
            f, ta, tb = _pair_wrench_floats(p[a], p[b], m[a], m[b])
            for i in range(3):
                force[a][i] += f[i]
                force[b][i] -= f[i]
                torque[a][i] += ta[i]
                torque[b][i] += tb[i]
        xipos, xfrc = data.xipos, data.xfrc_applied
        for k, body in enumerate(self._pair_carriers):
            if body < 0:  # carried by the welded clamp: moves nothing
                continue
            c = xipos[body]
            f, t, q = force[k], torque[k], p[k]
            r = (q[0] - c[0], q[1] - c[1], q[2] - c[2])
            xfrc[body, 0] += f[0]
            xfrc[body, 1] += f[1]
            xfrc[body, 2] += f[2]
            xfrc[body, 3] += t[0] + r[1] * f[2] - r[2] * f[1]
            xfrc[body, 4] += t[1] + r[2] * f[0] - r[0] * f[2]
            xfrc[body, 5] += t[2] + r[0] * f[1] - r[1] * f[0]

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


@functools.lru_cache(maxsize=64)
def _incidence(n: int, index: tuple[int, ...]) -> np.ndarray:
    """(n, len(index)) 0/1 matrix summing rows `index` into n slots (np.add.at costs ~10 us a call)."""
    out = np.zeros((n, len(index)))
    out[list(index), np.arange(len(index))] = 1.0
    return out


def _carriers(ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct body ids, incidence matrix summing each point into its body)."""
    bodies, inverse = np.unique(ids, return_inverse=True)
    return bodies, _incidence(len(bodies), tuple(int(i) for i in inverse))


def _pair_wrench_floats(pa, pb, ma, mb):
    """Force on a [N] and the torques on a and b [N m] of two point dipoles (`dipoles.pair_wrench`
    in plain floats): with r = p_a - p_b, u = r/|r| and k = mu0/(4 pi),
    F_a = 3k/|r|^4 [(m_a.u) m_b + (m_b.u) m_a + (m_a.m_b - 5 (m_a.u)(m_b.u)) u], tau_a = m_a x B_b."""
    rx, ry, rz = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
    dist = math.sqrt(rx * rx + ry * ry + rz * rz)
    ux, uy, uz = rx / dist, ry / dist, rz / dist
    au = ma[0] * ux + ma[1] * uy + ma[2] * uz
    bu = mb[0] * ux + mb[1] * uy + mb[2] * uz
    ab = ma[0] * mb[0] + ma[1] * mb[1] + ma[2] * mb[2]
    c = 3.0 * K_DIPOLE / dist**4
    s = ab - 5.0 * au * bu
    f = (c * (au * mb[0] + bu * ma[0] + s * ux), c * (au * mb[1] + bu * ma[1] + s * uy),
         c * (au * mb[2] + bu * ma[2] + s * uz))
    k3 = K_DIPOLE / dist**3
    bb = (k3 * (3.0 * bu * ux - mb[0]), k3 * (3.0 * bu * uy - mb[1]), k3 * (3.0 * bu * uz - mb[2]))  # B_b at a
    ba = (k3 * (3.0 * au * ux - ma[0]), k3 * (3.0 * au * uy - ma[1]), k3 * (3.0 * au * uz - ma[2]))  # B_a at b
    ta = (ma[1] * bb[2] - ma[2] * bb[1], ma[2] * bb[0] - ma[0] * bb[2], ma[0] * bb[1] - ma[1] * bb[0])
    tb = (mb[1] * ba[2] - mb[2] * ba[1], mb[2] * ba[0] - mb[0] * ba[2], mb[0] * ba[1] - mb[1] * ba[0])
    return f, ta, tb

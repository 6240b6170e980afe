"""Robot-held external permanent magnets (EPMs) as the planner's actuator: poses and exact sensitivities.

Each EPM is a point dipole of fixed magnitude M at centre p with moment m = M u, |u| = 1. A step's
unknowns are, per EPM, p (3) and two angles (alpha, beta) that turn u in its tangent plane:

    u(alpha, beta) = (u0 + alpha t1 + beta t2) / |u0 + alpha t1 + beta t2|,   du/d(alpha, beta) at 0 = [t1, t2]

(re-based at every accepted iterate, so no pole singularity). The tentacle's moving moments m_a at
p_a (`magnet_points.field_points`) have U = -sum_a m_a . B(p_a), and `energy` gives
dU/dq = J^T g with J = dx_a/dq, x_a = (p_a, m_a), g_p,a = -G(r_a, m) m_a, g_m,a = -B(r_a, m),
r_a = p_a - p. J does not depend on the EPM, so the mixed derivative of the IFT is exact:

    d2U/dq dx = J^T dg/dx,
    dg_p,a/dp = +sum_i m_a,i d2B_i/dx_j dx_k (r_a, m)    dg_p,a/dm = -G(r_a, m_a)   (G(r, e_k)_ij is fully symmetric)
    dg_m,a/dp = +G(r_a, m)                               dg_m,a/dm = -D(r_a)        (`dipoles.coupling_matrix`)

and dm/d(alpha, beta) = M [t1, t2]. Every kernel is a closed form of `magnetics.dipoles`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tentacle_sim.chain.energy import ChainState
from tentacle_sim.constants import MAGNET_GRADES, MU0
from tentacle_sim.magnetics.dipoles import coupling_matrix, dipole_field, dipole_gradient, dipole_hessian
from tentacle_sim.magnetics.external import DipoleSet

__all__ = ["EPM_PARAMETERS", "EpmPoses", "cube_moment", "tangent_basis", "turned", "epm_coupling",
           "field_point_jacobian", "angle_between", "field_at"]

EPM_PARAMETERS = 5
"""Unknowns per EPM and step: its centre (3) and two angles turning its moment."""


def cube_moment(grade: str, edge: float) -> float:
    """Moment [A m^2] of a uniformly magnetized cube of `grade` (`constants.MAGNET_GRADES`) and edge [m]."""
    return MAGNET_GRADES[grade] / MU0 * edge ** 3


def tangent_basis(u: np.ndarray) -> np.ndarray:
    """Two unit vectors t1, t2 orthogonal to unit `u` and to each other, shape (2, 3)."""
    x, y, z = (float(c) for c in u)
    i = min(range(3), key=lambda j: abs((x, y, z)[j]))  # the axis least along u
    t1 = [(0.0, z, -y), (-z, 0.0, x), (y, -x, 0.0)][i]  # u x e_i
    n = (t1[0] ** 2 + t1[1] ** 2 + t1[2] ** 2) ** 0.5
    t1 = (t1[0] / n, t1[1] / n, t1[2] / n)
    t2 = (y * t1[2] - z * t1[1], z * t1[0] - x * t1[2], x * t1[1] - y * t1[0])  # u x t1
    return np.array([t1, t2])


def turned(u: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """u(alpha, beta) of the module docstring, a unit vector."""
    v = np.asarray(u, float) + np.asarray(angles, float) @ tangent_basis(u)
    return v / np.linalg.norm(v)


def angle_between(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two unit vectors [rad], accurate near 0."""
    return float(2.0 * np.arctan2(np.linalg.norm(u - v), np.linalg.norm(u + v)))


@dataclass(frozen=True)
class EpmPoses:
    """The EPMs at one instant.

    Attributes:
        positions: Centres [m], world frame, shape (k, 3).
        directions: Unit moment directions, world frame, shape (k, 3).
        moment: Moment magnitude M [A m^2] of every EPM.
    """

    positions: np.ndarray
    directions: np.ndarray
    moment: float

    def __post_init__(self):
        object.__setattr__(self, "positions", np.array(self.positions, float).reshape(-1, 3))
        d = np.array(self.directions, float).reshape(-1, 3)
        object.__setattr__(self, "directions", d / np.linalg.norm(d, axis=1, keepdims=True))

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def moments(self) -> np.ndarray:
        """Moments M u [A m^2], shape (k, 3)."""
        return self.moment * self.directions

    def dipoles(self, moment_scale: float = 1.0) -> DipoleSet:
        """The field sources (moments scaled by `moment_scale`, for a ramp)."""
        return DipoleSet(self.positions.copy(), moment_scale * self.moments)

    def vector(self) -> np.ndarray:
        """(positions, directions) flattened per EPM, shape (6k,)."""
        return np.hstack([self.positions, self.directions]).reshape(-1)

    def moved(self, step: np.ndarray) -> "EpmPoses":
        """These poses moved by `step` = per EPM (dp (3), d alpha, d beta), shape (5k,)."""
        step = np.asarray(step, float).reshape(-1, EPM_PARAMETERS)
        return EpmPoses(self.positions + step[:, :3],
                        [turned(u, s[3:]) for u, s in zip(self.directions, step)], self.moment)

    def blend(self, other: "EpmPoses", a: float) -> "EpmPoses":
        """(1 - a) self + a other: positions linear, directions along the great circle."""
        dirs = []
        for u, v in zip(self.directions, other.directions):
            w = (1 - a) * u + a * v
            n = np.linalg.norm(w)
            dirs.append(w / n if n > 1e-9 else (v if a > 0.5 else u))
        return EpmPoses((1 - a) * self.positions + a * other.positions, dirs, self.moment)

    def direction_jacobian(self) -> np.ndarray:
        """du/d(alpha, beta) at the current directions, shape (k, 3, 2)."""
        return np.stack([tangent_basis(u).T for u in self.directions])


def field_point_jacobian(state: ChainState, positions: np.ndarray, moments: np.ndarray) -> np.ndarray:
    """dx_a/dq of the field points, x_a = (p_a, m_a) stacked per point, shape (6n, n_hinges).

    Every point beyond hinge j turns about its axis a_j through its anchor: dp_a/dq_j = a_j x (p_a - anchor_j),
    dm_a/dq_j = a_j x m_a (the same kinematics `energy` uses)."""
    c, d = state.chain, state.data
    pts = state.field_points
    jids = c.model.dof_jntid[c.hinge_dofs]
    axes, anchors = d.xaxis[jids], d.xanchor[jids]
    moves = (c.dof_body[None, :] <= pts.body[:, None]) & (pts.body[:, None] >= 0)
    jp = np.cross(axes[None, :, :], positions[:, None, :] - anchors[None, :, :]) * moves[:, :, None]
    jm = np.cross(axes[None, :, :], moments[:, None, :]) * moves[:, :, None]
    return np.concatenate([jp, jm], axis=2).transpose(0, 2, 1).reshape(6 * len(pts), -1)


def _force_derivatives(positions: np.ndarray, moments: np.ndarray, poses: EpmPoses) -> np.ndarray:
    """dg/d(p, m) of every field point for each EPM, shape (6n, 6k) (module docstring)."""
    n, k = len(positions), len(poses)
    out = np.zeros((n, 6, k, 6))
    for e, (centre, m) in enumerate(zip(poses.positions, poses.moments)):
        r = positions - centre
        g = dipole_gradient(r, m)  # (n, 3, 3), dB_i/dx_j
        out[:, :3, e, :3] = np.einsum("ni,nijk->njk", moments, dipole_hessian(r, m))
        out[:, :3, e, 3:] = -dipole_gradient(r, moments)
        out[:, 3:, e, :3] = g
        out[:, 3:, e, 3:] = -coupling_matrix(r)
    return out.reshape(6 * n, 6 * k)


def epm_coupling(state: ChainState, poses: EpmPoses) -> np.ndarray:
    """d2U/dq dx [N m/rad per unit x] of the EPMs' pose parameters, shape (n_hinges, 5k).

    x per EPM: centre p [m] (3) and the two turning angles [rad] of the module docstring. Assumes
    the kinematics are those of the equilibrium (`energy.set_hinges`); `state.external` is not used.
    """
    positions, moments = state.field_points.world(state.data)
    if len(positions) == 0:
        return np.zeros((state.chain.stiffness.size, EPM_PARAMETERS * len(poses)))
    dg = _force_derivatives(positions, moments, poses).reshape(6 * len(positions), len(poses), 6)
    jac = field_point_jacobian(state, positions, moments)
    du = poses.direction_jacobian()  # (k, 3, 2)
    cols = [np.concatenate([dg[:, e, :3], poses.moment * dg[:, e, 3:] @ du[e]], axis=1) for e in range(len(poses))]
    return jac.T @ np.hstack(cols)


def field_at(poses: EpmPoses, points: np.ndarray) -> np.ndarray:
    """B [T] of the EPMs at `points` [m], shape (n, 3)."""
    points = np.asarray(points, float).reshape(-1, 3)
    return sum((dipole_field(points - c, m) for c, m in zip(poses.positions, poses.moments)),
               np.zeros_like(points))

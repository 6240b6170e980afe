"""Potential energy of the chain and its exact gradient and Hessian in the hinge angles.

U(q) = 1/2 sum k_j q_j^2 - sum_b m_b(q) . B - sum_b f_b . c_b(q)

with m_b the world-frame dipole moment of body b, B a homogeneous field, f_b = M_b g the weight of
body b at its centre of mass c_b. MuJoCo supplies the kinematics (joint axes a_j, anchors p_j,
body frames); the derivatives use that the chain is serial, so the loads beyond joint j are reverse
cumulative sums over bodies. With T_j the torque of all loads beyond j about p_j:

  dU/dq_j       = k_j q_j - a_j . T_j
  d2U/dq_j dq_k = a_k . w_j + sigma_j (a_j . a_k)          (k <= j, k proximal to j)
  w_j     = -(a_j x T_j) - (a_j . M_j) B - C_j^T a_j
  sigma_j = M_j . B + s_j

where M_j is the summed moment beyond j, C_j = sum r_b f_b^T, s_j = sum r_b . f_b and
r_b = c_b - p_j. The Hessian includes the magnetic and gravitational stiffness, so its smallest
eigenvalue decides stability (the paper's twisting instability is a negative one).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tentacle_sim.builder import Chain

__all__ = ["ChainState", "Loads", "set_hinges", "loads", "energy", "gradient", "hessian"]


@dataclass
class ChainState:
    """A chain with MjData scratch space for kinematics.

    Attributes:
        chain: The compiled chain.
        data: Its MjData (qpos of non-hinge joints, e.g. insertion, is left as set).
        gravity: Gravity vector [m/s^2], world frame, shape (3,).
    """

    chain: Chain
    data: mujoco.MjData
    gravity: np.ndarray

    @classmethod
    def create(cls, chain: Chain) -> "ChainState":
        return cls(chain, mujoco.MjData(chain.model), np.array(chain.model.opt.gravity, dtype=float))


@dataclass(frozen=True)
class Loads:
    """World-frame loads of each body at the current configuration, shape (nbody, 3) each.

    Attributes:
        moments: Dipole moments m_b [A m^2].
        points: Centres of mass c_b [m].
        forces: Weights f_b [N].
    """

    moments: np.ndarray
    points: np.ndarray
    forces: np.ndarray


def set_hinges(state: ChainState, q: np.ndarray) -> None:
    """Write hinge angles `q` [rad], shape (nv_hinge,), and update the kinematics."""
    state.data.qpos[state.chain.hinge_qpos] = q
    mujoco.mj_kinematics(state.chain.model, state.data)


def loads(state: ChainState) -> Loads:
    """Loads at the kinematics last computed by `set_hinges`."""
    c, d = state.chain, state.data
    rot = d.xmat[c.body_ids].reshape(-1, 3, 3)
    moments = np.einsum("bij,bj->bi", rot, c.moments_local)
    forces = c.model.body_mass[c.body_ids][:, None] * state.gravity[None, :]
    return Loads(moments, d.xipos[c.body_ids].copy(), forces)


def energy(state: ChainState, q: np.ndarray, b: np.ndarray) -> float:
    """U(q) [J] for a homogeneous field `b` [T]."""
    set_hinges(state, q)
    ld = loads(state)
    return float(0.5 * np.dot(state.chain.stiffness * q, q) - np.sum(ld.moments @ b)
                 - np.sum(ld.forces * ld.points))


def _rev_cumsum(x: np.ndarray) -> np.ndarray:
    return np.flip(np.cumsum(np.flip(x, axis=0), axis=0), axis=0)


def _beyond(state: ChainState, b: np.ndarray):
    """Per-dof axes, anchors and the load sums beyond each joint."""
    c, d = state.chain, state.data
    ld = loads(state)
    jids = c.model.dof_jntid[c.hinge_dofs]
    axes = d.xaxis[jids]
    anchors = d.xanchor[jids]
    per_body = np.cross(ld.moments, b) + np.cross(ld.points, ld.forces)
    torque = _rev_cumsum(per_body)[c.dof_body]
    force = _rev_cumsum(ld.forces)[c.dof_body]
    torque = torque - np.cross(anchors, force)  # moments about each joint's anchor
    return ld, axes, anchors, torque, force


def gradient(state: ChainState, q: np.ndarray, b: np.ndarray) -> np.ndarray:
    """dU/dq [N m], shape (nv_hinge,): minus the net generalized torque on each hinge."""
    set_hinges(state, q)
    _, axes, _, torque, _ = _beyond(state, b)
    return state.chain.stiffness * q - np.einsum("ij,ij->i", axes, torque)


def hessian(state: ChainState, q: np.ndarray, b: np.ndarray) -> np.ndarray:
    """d2U/dq2 [N m/rad], shape (nv_hinge, nv_hinge), symmetric: elastic + magnetic + gravity."""
    set_hinges(state, q)
    c = state.chain
    ld, axes, anchors, torque, force = _beyond(state, b)
    moment_sum = _rev_cumsum(ld.moments)[c.dof_body]
    cf = _rev_cumsum(np.einsum("bi,bj->bij", ld.points, ld.forces))[c.dof_body]
    cf = cf - np.einsum("ji,jk->jik", anchors, force)  # C_j = sum r_b f_b^T
    s = _rev_cumsum(np.einsum("bi,bi->b", ld.points, ld.forces))[c.dof_body]
    s = s - np.einsum("ji,ji->j", anchors, force)
    w = (-np.cross(axes, torque) - np.einsum("ji,ji->j", axes, moment_sum)[:, None] * b[None, :]
         - np.einsum("jik,ji->jk", cf, axes))
    sigma = moment_sum @ b + s
    aa = axes @ axes.T
    lower = np.tril(w @ axes.T + sigma[:, None] * aa)
    h = lower + np.tril(lower, -1).T
    h[np.diag_indices_from(h)] += c.stiffness
    return h

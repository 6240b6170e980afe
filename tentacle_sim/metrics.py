"""What a person reads off a tentacle: bend and twist per magnet, tip position, centreline."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tentacle_sim.builder import CLAMP, Chain
from tentacle_sim.constants import MU0

__all__ = ["swing_twist", "MagnetPose", "magnet_poses", "centreline", "centreline_at", "tip_position",
           "quat_of_matrix"]


def quat_of_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, shape (3, 3)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).reshape(9))
    return q


def swing_twist(q_rel: np.ndarray) -> tuple[float, float]:
    """Bend and twist [rad] of the rotation `q_rel` (w, x, y, z) from rest, about local z.

    Q = Q_swing * Q_twist, Q_twist about d3 by psi in (-pi, pi], Q_swing about an axis normal to
    d3 by theta >= 0 (the angle between the rest and current tangent).

    Returns:
        (theta, psi) [rad].
    """
    w, x, y, z = q_rel
    psi = 2.0 * np.arctan2(z, w)
    psi = (psi + np.pi) % (2 * np.pi) - np.pi
    if psi <= -np.pi:
        psi += 2 * np.pi
    # the tangent d3 is rotated only by the swing: cos(theta) = R[2, 2]
    r22 = 1.0 - 2.0 * (x * x + y * y)
    theta = float(np.arccos(np.clip(r22, -1.0, 1.0)))
    return theta, float(psi)


@dataclass(frozen=True)
class MagnetPose:
    """Per-magnet result.

    Attributes:
        name: Magnet name.
        bend: theta [rad].
        twist: psi [rad].
        position: Centre, world frame [m], shape (3,).
        moment: The magnet's own dipole moment (Br/mu0 V n), world frame [A m^2], shape (3,).
    """

    name: str
    bend: float
    twist: float
    position: np.ndarray
    moment: np.ndarray


def _rest_rotation(chain: Chain) -> np.ndarray:
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, chain.design.base_quaternion)
    return rot.reshape(3, 3)


def magnet_poses(chain: Chain, data: mujoco.MjData) -> list[MagnetPose]:
    """Bend, twist, position and moment of each magnet (kinematics must be current).

    A magnet flush with the clamp is part of it (see `tentacle_sim.builder.CLAMP`): bend and twist
    0, position the clamp's (or the insertion carriage's) frame plus its offset along the axis.
    """
    r0 = _rest_rotation(chain)
    out = []
    offsets = chain.magnet_offsets()
    body_ids = chain.magnet_body_ids
    for i, m in enumerate(chain.design.magnets):
        bid = body_ids[i]
        rot = data.xmat[bid].reshape(3, 3)
        if chain.layout.magnet_bodies[i] == CLAMP:  # the clamp's frame is the rest frame
            theta, psi = 0.0, 0.0
        else:
            theta, psi = swing_twist(quat_of_matrix(r0.T @ rot))
        position = data.xpos[bid] + rot @ offsets[i]
        moment = rot @ (m.remanence / MU0 * m.volume * np.asarray(m.direction, dtype=float))
        out.append(MagnetPose(m.name, theta, psi, position.copy(), moment))
    return out


def centreline(chain: Chain, data: mujoco.MjData) -> np.ndarray:
    """Polyline proximal end -> joints -> tip, world frame [m], shape (nbody + 2, 3).

    The proximal end is the clamp, or the insertion carriage when the tentacle is deployed
    through an introducer (then part of the polyline lies inside the introducer).
    """
    root = chain.model.body("carriage" if chain.carriage_mocap >= 0 else "clamp").id
    tip = data.site("tip").xpos
    return np.vstack([data.xpos[root], data.xpos[chain.body_ids], tip])


def tip_position(chain: Chain, data: mujoco.MjData) -> np.ndarray:
    """Tip of the tentacle, world frame [m], shape (3,)."""
    return data.site("tip").xpos.copy()


def centreline_at(chain: Chain, data: mujoco.MjData, arcs: np.ndarray) -> np.ndarray:
    """Centreline points at material arc lengths `arcs` from the proximal end [m], world frame.

    A point on body b lies on b's local z axis, ``arc - start_b`` from its joint; arcs before the
    first joint lie on the clamp (or the insertion carriage). Kinematics must be current.

    Args:
        chain: The chain.
        data: Its data, kinematics computed.
        arcs: Material arc lengths in [0, total length] [m], shape (n,).

    Returns:
        Points [m], shape (n, 3).
    """
    arcs = np.asarray(arcs, dtype=float).reshape(-1)
    starts = np.array([b.start for b in chain.layout.bodies])
    index = np.searchsorted(starts, arcs, side="right") - 1
    root = chain.model.body("carriage" if chain.carriage_mocap >= 0 else "clamp").id
    ids = np.where(index >= 0, chain.body_ids[np.maximum(index, 0)], root)
    local = arcs - np.where(index >= 0, starts[np.maximum(index, 0)], 0.0)
    rot_z = data.xmat[ids].reshape(-1, 3, 3)[:, :, 2]
    return data.xpos[ids] + local[:, None] * rot_z

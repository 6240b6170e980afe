"""Quaternions in MuJoCo's (w, x, y, z) order, in one place.

Single rotations go through MuJoCo's `mju_*` functions; the products the recorders take every
frame for every body are vectorized numpy (scipy's `Rotation` costs ~70 us per small call and half
a second to import; a Python loop of `mju_mulQuat` 8-10 times the numpy product).
"""

from __future__ import annotations

import numpy as np

__all__ = ["quat_from_axis_angle", "quat_from_euler_xyz", "quat_from_rotvec", "quat_multiply", "quat_conjugate",
           "quat_to_matrix", "quat_rotate", "quat_from_x_to"]


def _wxyz(q) -> np.ndarray:
    return np.array(q, dtype=float)  # a writable copy: scipy refuses read-only buffers


def quat_from_axis_angle(axis, angle: float) -> np.ndarray:
    """(w, x, y, z) of a rotation by `angle` [rad] about the unit `axis` (3,)."""
    half = 0.5 * float(angle)
    return np.concatenate([[np.cos(half)], np.sin(half) * np.asarray(axis, dtype=float)])


def quat_from_euler_xyz(angles_rad) -> np.ndarray:
    """(w, x, y, z) of intrinsic x-y-z Euler angles [rad], shape (3,) -> (4,): Rx * Ry * Rz."""
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for axis, angle in zip(np.eye(3), np.asarray(angles_rad, dtype=float)):
        q = quat_multiply(q, quat_from_axis_angle(axis, angle))
    return q / np.linalg.norm(q)


def quat_from_rotvec(rotvec) -> np.ndarray:
    """(w, x, y, z) of the rotation vector `rotvec` (3,) [rad] (axis times angle)."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = float(np.linalg.norm(rotvec))
    if angle == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return quat_from_axis_angle(rotvec / angle, angle)


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a * b (apply b, then a), broadcast over (..., 4).

    Vectorized numpy: the recorders call it every frame for every body (a loop of `mju_mulQuat`
    or scipy's `Rotation` costs 8-10 times as much there).
    """
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_conjugate(q) -> np.ndarray:
    """The inverse rotation of unit quaternions, shape (..., 4)."""
    return _wxyz(q) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of one quaternion (normalized first), shape (4,) -> (3, 3) (`mju_quat2Mat`)."""
    import mujoco

    q = _wxyz(q)
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, q / np.linalg.norm(q))
    return out.reshape(3, 3)


def quat_rotate(q, v) -> np.ndarray:
    """`v` (3,) rotated by the quaternion `q` (4,), normalized first (`mju_rotVecQuat`)."""
    import mujoco

    q = _wxyz(q)
    out = np.empty(3)
    mujoco.mju_rotVecQuat(out, np.ascontiguousarray(v, dtype=float), q / np.linalg.norm(q))
    return out


def quat_from_x_to(v) -> np.ndarray:
    """Unit quaternions turning +x onto each direction of `v`, shape (n, 3) -> (n, 4).

    The shortest-arc rotation q = (1 + u_x, 0, -u_z, u_y) normalized (vectorized; a zero vector
    gives the identity, -x a half turn about z).
    """
    v = np.asarray(v, dtype=float).reshape(-1, 3)
    norm = np.linalg.norm(v, axis=1)
    u = np.divide(v, norm[:, None], out=np.tile([1.0, 0.0, 0.0], (len(v), 1)), where=norm[:, None] > 0)
    q = np.stack([1.0 + u[:, 0], np.zeros(len(u)), -u[:, 2], u[:, 1]], axis=1)
    q[q[:, 0] < 1e-9] = [0.0, 0.0, 0.0, 1.0]
    return q / np.linalg.norm(q, axis=1, keepdims=True)

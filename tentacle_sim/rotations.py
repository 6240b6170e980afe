"""Quaternions in MuJoCo's (w, x, y, z) order: scipy's `Rotation` and MuJoCo's `mju_*` functions.

One place for the convention, so no module writes quaternion algebra by hand. Everything the
recorders call per frame uses MuJoCo's functions: scipy's `Rotation` costs ~70 us per small call
(it doubled the MCAP recorder's cost per frame) and half a second to import; scipy serves the
Euler-angle conversion only, imported on first use.
"""

from __future__ import annotations

import numpy as np

__all__ = ["quat_from_euler_xyz", "quat_multiply", "quat_conjugate", "quat_to_matrix", "quat_rotate",
           "quat_from_x_to"]


def _rotation():
    from scipy.spatial.transform import Rotation

    return Rotation


def _wxyz(q) -> np.ndarray:
    return np.array(q, dtype=float)  # a writable copy: scipy refuses read-only buffers


def quat_from_euler_xyz(angles_rad) -> np.ndarray:
    """(w, x, y, z) of intrinsic x-y-z Euler angles [rad], shape (3,) -> (4,)."""
    return _rotation().from_euler("XYZ", np.asarray(angles_rad, dtype=float)).as_quat(scalar_first=True)


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a * b (apply b, then a), broadcast over (..., 4) (`mujoco.mju_mulQuat`)."""
    import mujoco

    a, b = _wxyz(a), _wxyz(b)
    shape = np.broadcast_shapes(a.shape, b.shape)
    a = np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1, 4))
    b = np.ascontiguousarray(np.broadcast_to(b, shape).reshape(-1, 4))
    out = np.empty_like(a)
    for qa, qb, qo in zip(a, b, out):
        mujoco.mju_mulQuat(qo, qa, qb)
    return out.reshape(shape)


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


_X_TO_Z = np.array([np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0])  # a quarter turn about -y: +x onto +z


def quat_from_x_to(v) -> np.ndarray:
    """Unit quaternions turning +x onto each direction of `v`, shape (n, 3) -> (n, 4).

    A zero vector gives the identity. (MuJoCo's `mju_quatZ2Vec` after a quarter turn of x onto z.)
    """
    import mujoco

    v = np.asarray(v, dtype=float).reshape(-1, 3)
    out = np.tile([1.0, 0.0, 0.0, 0.0], (len(v), 1))
    z_to = np.empty(4)
    for k, vk in enumerate(v):
        if np.any(vk):
            mujoco.mju_quatZ2Vec(z_to, np.ascontiguousarray(vk))
            mujoco.mju_mulQuat(out[k], z_to, _X_TO_Z)
    return out

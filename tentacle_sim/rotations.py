"""Quaternions in MuJoCo's (w, x, y, z) order, through `scipy.spatial.transform.Rotation`.

One place for the convention, so no module writes quaternion algebra by hand. scipy is imported
on first use (it costs about half a second), not when this module is.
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
    """Hamilton product a * b (apply b, then a), broadcast over (..., 4)."""
    R = _rotation()
    a, b = _wxyz(a), _wxyz(b)
    shape = np.broadcast_shapes(a.shape, b.shape)
    ra = R.from_quat(np.broadcast_to(a, shape).reshape(-1, 4), scalar_first=True)
    rb = R.from_quat(np.broadcast_to(b, shape).reshape(-1, 4), scalar_first=True)
    return (ra * rb).as_quat(scalar_first=True).reshape(shape)


def quat_conjugate(q) -> np.ndarray:
    """The inverse rotation of unit quaternions, shape (..., 4)."""
    return _wxyz(q) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of one quaternion (normalized first), shape (4,) -> (3, 3)."""
    return _rotation().from_quat(_wxyz(q), scalar_first=True).as_matrix()


def quat_rotate(q, v) -> np.ndarray:
    """`v` (3,) rotated by the quaternion `q` (4,)."""
    return _rotation().from_quat(_wxyz(q), scalar_first=True).apply(np.asarray(v, dtype=float))


def quat_from_x_to(v) -> np.ndarray:
    """Unit quaternions turning +x onto each direction of `v`, shape (n, 3) -> (n, 4).

    A zero vector gives the identity; -x gives a half turn about z.
    """
    v = np.asarray(v, dtype=float).reshape(-1, 3)
    norm = np.linalg.norm(v, axis=1)
    u = np.divide(v, norm[:, None], out=np.tile([1.0, 0.0, 0.0], (len(v), 1)), where=norm[:, None] > 0)
    axis = np.cross([1.0, 0.0, 0.0], u)
    s = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(s, u[:, 0])
    axis = np.divide(axis, s[:, None], out=np.tile([0.0, 0.0, 1.0], (len(v), 1)), where=s[:, None] > 1e-12)
    return _rotation().from_rotvec(axis * angle[:, None]).as_quat(scalar_first=True)

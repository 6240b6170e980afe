"""Swing-twist decomposition against rotations composed from known parts."""

import math

import numpy as np
import pytest

from tentacle_sim.geometry.rotations import quat_multiply as _quat_mul
from tentacle_sim.chain.metrics import swing_twist


def axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


@pytest.mark.parametrize("seed", range(20))
def test_swing_twist_recovers_composed_rotation(seed):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, math.pi * 0.95)
    psi = rng.uniform(-math.pi * 0.99, math.pi * 0.99)
    phi = rng.uniform(0, 2 * math.pi)
    swing = axis_angle([math.cos(phi), math.sin(phi), 0.0], theta)  # axis normal to d3
    twist = axis_angle([0, 0, 1], psi)
    q = _quat_mul(swing, twist)
    for sign in (1, -1):  # q and -q are the same rotation
        got_theta, got_psi = swing_twist(sign * q)
        assert got_theta == pytest.approx(theta, abs=1e-9)
        assert got_psi == pytest.approx(psi, abs=1e-9)


def test_half_turn_twist_is_plus_180():
    assert swing_twist(axis_angle([0, 0, 1], math.pi))[1] == pytest.approx(math.pi)
    assert swing_twist(axis_angle([0, 0, 1], -math.pi))[1] == pytest.approx(math.pi)


def test_rotations_follow_mujocos_quaternion_convention():
    import mujoco

    from tentacle_sim.geometry.rotations import quat_from_euler_xyz, quat_from_x_to, quat_rotate, quat_to_matrix

    def axis_matrix(axis, angle):
        c, s = math.cos(angle), math.sin(angle)
        i, j = [k for k in range(3) if k != axis]
        m = np.eye(3)
        m[i, i] = m[j, j] = c
        m[i, j], m[j, i] = -s, s
        return m if axis != 1 else m.T  # the y rotation's sine sits the other way round

    angles = np.array([0.3, -1.1, 2.0])
    q = quat_from_euler_xyz(angles)
    intrinsic = axis_matrix(0, angles[0]) @ axis_matrix(1, angles[1]) @ axis_matrix(2, angles[2])
    mj = np.zeros(9)
    mujoco.mju_quat2Mat(mj, q)  # MuJoCo reads (w, x, y, z)
    np.testing.assert_allclose(mj.reshape(3, 3), intrinsic, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(q), intrinsic, atol=1e-12)
    for v in ([0.0, 2.0, 0.0], [-3.0, 0.0, 0.0], [0.2, -0.4, 0.9]):
        u = np.array(v) / np.linalg.norm(v)
        np.testing.assert_allclose(quat_rotate(quat_from_x_to([v])[0], [1.0, 0.0, 0.0]), u, atol=1e-12)

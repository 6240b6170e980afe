"""Swing-twist decomposition against rotations composed from known parts."""

import math

import numpy as np
import pytest

from tentacle_sim.design import _quat_mul
from tentacle_sim.metrics import swing_twist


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

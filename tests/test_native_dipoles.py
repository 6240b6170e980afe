"""The plugin's external-dipole field and gradient (C) against the closed form of
`tentacle_sim.magnetics.dipoles`, at random points, and its reach check.

Three free bodies sit at one point p, each carrying a unit moment along one world axis; one or
two external dipoles are placed through their controls. Then ``qfrc_passive`` of body i holds
F_j = dB_i/dx_j (row i of the gradient) and tau = e_i x B, from which B and G are read back.
"""

import mujoco
import numpy as np
import pytest

from tentacle_sim.magnetics.dipoles import dipole_field, dipole_gradient
from tentacle_sim.native import build

if build.plugin_unavailable_reason():
    pytest.skip(build.plugin_unavailable_reason(), allow_module_level=True)

from tentacle_sim.chain.native_wrench import (  # noqa: E402
    MagneticPluginEdit, dipole_controls, reach_violation)
from tentacle_sim.magnetics.external import ExternalMagnet, ExternalMagnets  # noqa: E402

RADIUS = 1e-3
"""Reach radius of the probe bodies in the model [m]."""


def _probe(ndipole: int):
    spec = mujoco.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    for i in range(3):
        body = spec.worldbody.add_body(name=f"probe{i}", mass=1.0, inertia=[1.0, 1.0, 1.0])
        body.add_freejoint(name=f"free{i}")
    edit = MagneticPluginEdit((), np.zeros((0, 3)), np.zeros((0, 3)), "free0", external_count=ndipole,
                              external_bodies=("probe0", "probe1", "probe2"), external_moments=np.eye(3),
                              external_offsets=np.zeros((3, 3)), reach_bodies=("probe0",),
                              reach_radii=np.array([RADIUS]))
    edit(spec)
    model = spec.compile()
    return model, mujoco.MjData(model), dipole_controls(model, ndipole)


def _field_and_gradient(model, data, p, centres, moments, ids):
    """(B [T], G [T/m]) the plugin applies at p with the dipoles at `centres` with `moments`."""
    for i in range(3):
        data.qpos[7 * i:7 * i + 7] = [*p, 1.0, 0.0, 0.0, 0.0]
    for k, (c, n) in enumerate(zip(centres, moments)):
        data.ctrl[ids[k]] = [*c, *n]
    mujoco.mj_forward(model, data)
    wrench = data.qfrc_passive.reshape(3, 6)  # free joint: world force, then torque (identity frame)
    grad = wrench[:, :3]  # body i (moment e_i): F_j = G_ij
    tx, ty = wrench[0, 3:], wrench[1, 3:]  # e_x x B = (0, -Bz, By), e_y x B = (Bz, 0, -Bx)
    return np.array([-ty[2], tx[2], ty[0]]), grad


@pytest.mark.parametrize("ndipole", [1, 2])
def test_field_and_gradient_equal_the_closed_form_at_random_points(ndipole):
    model, data, ids = _probe(ndipole)
    rng = np.random.default_rng(7)
    for _ in range(50):
        p = rng.uniform(-0.05, 0.05, 3)
        centres = p + rng.normal(0.0, 0.03, (ndipole, 3))
        moments = rng.normal(0.0, 1.0, (ndipole, 3))
        b, g = _field_and_gradient(model, data, p, centres, moments, ids)
        b_ref = sum(dipole_field(p - c, n)[0] for c, n in zip(centres, moments))
        g_ref = sum(dipole_gradient(p - c, n)[0] for c, n in zip(centres, moments))
        assert np.abs(b_ref).max() > 1e-7  # a field worth comparing
        np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=1e-14 * np.abs(b_ref).max())
        np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-14 * np.abs(g_ref).max())
        assert np.abs(np.trace(g)) < 1e-12 * np.abs(g).max()  # divergence-free, an independent check


def test_zero_moment_dipole_has_no_field_even_at_the_point():
    model, data, ids = _probe(1)
    b, g = _field_and_gradient(model, data, np.zeros(3), np.zeros((1, 3)), np.zeros((1, 3)), ids)
    assert not b.any() and not g.any() and np.isfinite(data.qacc).all()


def test_reach_check_keeps_the_first_instant_a_dipole_came_too_close():
    model, data, ids = _probe(1)
    magnets = ExternalMagnets((ExternalMagnet("epm", np.array([0.0]), np.zeros((1, 3)), np.ones((1, 3))),))
    p = np.zeros(3)
    _field_and_gradient(model, data, p, [[2 * RADIUS, 0.0, 0.0]], [[0.0, 0.0, 1.0]], ids)
    assert reach_violation(model, data, magnets) is None  # outside the radius
    data.time = 0.25
    _field_and_gradient(model, data, p, [[0.5 * RADIUS, 0.0, 0.0]], [[0.0, 0.0, 1.0]], ids)
    data.time = 0.5
    _field_and_gradient(model, data, p, [[0.2 * RADIUS, 0.0, 0.0]], [[0.0, 0.0, 1.0]], ids)
    message = reach_violation(model, data, magnets)
    assert "'epm'" in message and "probe0" in message and "t = 0.25 s" in message and "(1 mm)" in message
    mujoco.mj_resetData(model, data)
    assert reach_violation(model, data, magnets) is None

"""Point dipoles: closed forms (coaxial, side by side, on-axis field) and finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tentacle_sim.magnetics.dipoles import (dipole_field, dipole_gradient, dipole_hessian, pair_derivatives, pair_energy,
                                  pair_wrench)

MU0 = 4e-7 * math.pi
M1, M2 = 0.0298, 0.0171  # [A m^2]: an N52 3.2 mm cylinder and a smaller one
D = 0.020  # [m]


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def test_coaxial_pair_attracts_with_the_closed_form_force():
    """m1 = m2 along z, on the z axis: U = -mu0 m1 m2 / (2 pi d^3), attraction 3 mu0 m1 m2 / (2 pi d^4)."""
    r = np.array([[0.0, 0.0, D]])  # p_a - p_b: a above b
    ma, mb = np.array([[0, 0, M1]]), np.array([[0, 0, M2]])
    assert _rel(pair_energy(r, ma, mb), [-MU0 * M1 * M2 / (2 * math.pi * D**3)]) < 1e-12
    force, ta, tb = pair_wrench(r, ma, mb)
    assert _rel(force, [[0, 0, -3 * MU0 * M1 * M2 / (2 * math.pi * D**4)]]) < 1e-12  # a pulled down to b
    assert np.abs(ta).max() == 0 and np.abs(tb).max() == 0


def test_side_by_side_parallel_pair_repels_with_the_closed_form_force():
    """m1, m2 along z, separated along x: U = +mu0 m1 m2 / (4 pi d^3), repulsion 3 mu0 m1 m2 / (4 pi d^4)."""
    r = np.array([[D, 0.0, 0.0]])
    ma, mb = np.array([[0, 0, M1]]), np.array([[0, 0, M2]])
    assert _rel(pair_energy(r, ma, mb), [MU0 * M1 * M2 / (4 * math.pi * D**3)]) < 1e-12
    force, ta, tb = pair_wrench(r, ma, mb)
    assert _rel(force, [[3 * MU0 * M1 * M2 / (4 * math.pi * D**4), 0, 0]]) < 1e-12
    assert np.abs(ta).max() == 0 and np.abs(tb).max() == 0


def test_side_by_side_crossed_pair_has_the_closed_form_torques_and_force():
    """m_a along x at (d, 0, 0), m_b along z at 0: B_b(a) = -mu0 m_b / (4 pi d^3) z (equatorial), so
    tau_a = mu0 m_a m_b / (4 pi d^3) y; B_a(b) on a's axis = mu0 m_a / (2 pi d^3) x, tau_b = m_b z x B_a
    = mu0 m_a m_b / (2 pi d^3) y; the force on a, from the textbook two-dipole formula
    F = 3 mu0 / (4 pi r^4) [(m_b.r^) m_a + (m_a.r^) m_b + (m_a.m_b) r^ - 5 (m_a.r^)(m_b.r^) r^], is
    3 mu0 m_a m_b / (4 pi d^4) z."""
    r = np.array([[D, 0.0, 0.0]])
    ma, mb = np.array([[M1, 0, 0]]), np.array([[0, 0, M2]])
    force, ta, tb = pair_wrench(r, ma, mb)
    k = MU0 * M1 * M2 / (4 * math.pi)
    assert _rel(ta, [[0, k / D**3, 0]]) < 1e-12
    assert _rel(tb, [[0, 2 * k / D**3, 0]]) < 1e-12
    assert _rel(force, [[0, 0, 3 * k / D**4]]) < 1e-12
    # the pair conserves angular momentum: tau_a + tau_b + r_a x F_a + r_b x F_b = 0
    total = ta + tb + np.cross(r, force)
    assert np.abs(total).max() < 1e-12 * k / D**3


def test_on_axis_field_and_gradient_have_the_closed_form():
    """On a dipole's axis B = mu0 m / (2 pi z^3) and dBz/dz = -3 mu0 m / (2 pi z^4), dBx/dx = -dBz/dz / 2."""
    z = np.array([[0.0, 0.0, 0.031]])
    m = np.array([0.0, 0.0, 2.5])
    b = dipole_field(z, m)
    assert _rel(b, [[0, 0, MU0 * 2.5 / (2 * math.pi * 0.031**3)]]) < 1e-12
    g = dipole_gradient(z, m)[0]
    gzz = -3 * MU0 * 2.5 / (2 * math.pi * 0.031**4)
    assert _rel(g, np.diag([-gzz / 2, -gzz / 2, gzz])) < 1e-12


def _random_rows(n, seed):
    rng = np.random.default_rng(seed)
    return 0.02 * rng.standard_normal((n, 3)) + 0.01, rng.standard_normal((n, 3)), rng.standard_normal((n, 3))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_and_hessian_of_the_field_match_finite_differences(seed):
    r, m, _ = _random_rows(4, seed)
    h = 1e-7 * np.abs(r).max()
    g = dipole_gradient(r, m)
    hh = dipole_hessian(r, m)
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        g_fd = (dipole_field(r + e, m) - dipole_field(r - e, m)) / (2 * h)
        h_fd = (dipole_gradient(r + e, m) - dipole_gradient(r - e, m)) / (2 * h)
        assert _rel(g[:, :, j], g_fd) < 1e-8
        assert _rel(hh[:, :, :, j], h_fd) < 1e-8
    # curl- and divergence-free: G symmetric and traceless
    assert _rel(g, np.transpose(g, (0, 2, 1))) < 1e-14
    assert np.abs(np.einsum("nii->n", g)).max() < 1e-12 * np.abs(g).max()


@pytest.mark.parametrize("seed", [0, 1])
def test_pair_derivatives_match_finite_differences_and_the_wrench(seed):
    r, ma, mb = _random_rows(3, seed)
    pb = np.full_like(r, 0.005)
    pa = r + pb
    x = np.concatenate([pa, ma, pb, mb], axis=1)

    def u(x):
        return pair_energy(x[:, 0:3] - x[:, 6:9], x[:, 3:6], x[:, 9:12])

    grad, hess = pair_derivatives(r, ma, mb)
    scale = np.abs(x).max(axis=0)
    for i in range(12):
        h = 1e-6 * scale[i]
        e = np.zeros(12)
        e[i] = h
        g_fd = (u(x + e) - u(x - e)) / (2 * h)
        assert _rel(grad[:, i], g_fd) < 1e-7
        gp = pair_derivatives((x + e)[:, 0:3] - (x + e)[:, 6:9], (x + e)[:, 3:6], (x + e)[:, 9:12])[0]
        gm = pair_derivatives((x - e)[:, 0:3] - (x - e)[:, 6:9], (x - e)[:, 3:6], (x - e)[:, 9:12])[0]
        assert _rel(hess[:, :, i], (gp - gm) / (2 * h)) < 1e-7
    assert _rel(hess, np.transpose(hess, (0, 2, 1))) < 1e-14
    force, ta, tb = pair_wrench(r, ma, mb)
    assert _rel(force, -grad[:, 0:3]) < 1e-13  # F_a = -dU/dp_a
    # a torque is minus the energy's rate under a rotation of that moment: dU = -(tau . w) for dm = w x m
    for w in np.eye(3):
        assert _rel(np.einsum("ni,ni->n", grad[:, 3:6], np.cross(w, ma)), -ta @ w) < 1e-12
        assert _rel(np.einsum("ni,ni->n", grad[:, 9:12], np.cross(w, mb)), -tb @ w) < 1e-12


def test_one_pair_fast_path_equals_the_batched_derivatives():
    """pair_derivatives takes a hand-contracted path for a single pair; it must equal the batched one."""
    from tentacle_sim.magnetics.dipoles import pair_derivatives

    rng = np.random.default_rng(5)
    r, ma, mb = rng.normal(0, 0.01, (3, 3)), rng.normal(0, 0.02, (3, 3)), rng.normal(0, 0.02, (3, 3))
    g_all, h_all = pair_derivatives(r, ma, mb)  # n = 3: the batched forms
    for i in range(3):
        g, h = pair_derivatives(r[i:i + 1], ma[i:i + 1], mb[i:i + 1])
        np.testing.assert_allclose(g[0], g_all[i], rtol=1e-13, atol=1e-13 * np.abs(g_all[i]).max())
        np.testing.assert_allclose(h[0], h_all[i], rtol=1e-13, atol=1e-13 * np.abs(h_all[i]).max())

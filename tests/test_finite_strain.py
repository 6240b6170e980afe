"""Finite-strain check of the homogenization cell (homogenization.finite_strain): closed forms of
the Yeoh law, of the uniformly strained rod's placement, and of finite torsion of a Yeoh
cylinder (Rivlin): x = Q(tau Z) X is an exact isochoric deformation, I1 - 3 = tau^2 r^2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tentacle_sim.homogenization.fe import solve_cell
from tentacle_sim.homogenization.finite_strain import (
    linear_energy_density,
    rod_placement,
    secant_check,
    yeoh_energy_density,
)
from tentacle_sim.homogenization.mesh import build_cell_mesh
from tentacle_sim.materials import ELASTOMERS

ECO = ELASTOMERS["ecoflex-00-30"]
C1, C2, C3 = ECO.yeoh
MU, KAPPA = 2 * C1, ECO.bulk_modulus
R_SEC = 3e-3


def test_yeoh_energy_closed_forms():
    g = 0.7
    shear = np.eye(3)
    shear[0, 1] = g  # simple shear: J = 1, I1 = 3 + g^2
    assert yeoh_energy_density(shear, ECO.yeoh, KAPPA) == pytest.approx(
        C1 * g**2 + C2 * g**4 + C3 * g**6, rel=1e-12)
    a = 0.9
    rot = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    assert abs(yeoh_energy_density(rot, ECO.yeoh, KAPPA)) < 1e-9
    lam = 1.01  # uniform dilatation: I1bar = 3
    assert yeoh_energy_density(lam * np.eye(3), ECO.yeoh, KAPPA) == pytest.approx(
        0.5 * KAPPA * (lam**3 - 1) ** 2, rel=1e-9)
    H = 1e-5 * np.array([[0.3, 1.0, -0.2], [0.1, -0.5, 0.4], [0.7, 0.2, 0.9]])
    assert yeoh_energy_density(np.eye(3) + H, ECO.yeoh, KAPPA) == pytest.approx(
        linear_energy_density(H, MU, KAPPA), rel=1e-5)  # small strain: the linearized law


def test_rod_placement_twist_and_bend():
    Z = np.array([0.0, 1e-3, 2e-3])
    y = np.tile([[1e-3, 0.0, 0.0]], (3, 1))
    tau = 50.0
    x = rod_placement(Z, y, np.array([0.0, 0.0, 0.0, tau]))
    np.testing.assert_allclose(x, np.stack([1e-3 * np.cos(tau * Z), 1e-3 * np.sin(tau * Z), Z], 1),
                               atol=1e-15)
    kappa = 100.0  # bending about x: the axis on a circle of radius 1/kappa in the y-z plane
    x = rod_placement(Z, np.zeros((3, 3)), np.array([0.0, kappa, 0.0, 0.0]))
    np.testing.assert_allclose(x[:, 2], np.sin(kappa * Z) / kappa, atol=1e-15)
    np.testing.assert_allclose(x[:, 1], -(1 - np.cos(kappa * Z)) / kappa, atol=1e-15)


@pytest.fixture(scope="module")
def bare_cell():
    cell = build_cell_mesh(R_SEC, 0.75e-3, 4, 1)
    return cell, solve_cell(cell, MU, KAPPA, [], keep_fields=True)


def test_energy_of_the_fields_is_the_homogenized_energy(bare_cell):
    cell, sol = bare_cell
    s = [1e-3, 3.0, -2.0, 5.0]
    r = secant_check(cell, sol, ECO.yeoh, MU, KAPPA, s)
    assert r.linear_recomputed == pytest.approx(r.linear, rel=1e-9)
    tiny = secant_check(cell, sol, ECO.yeoh, MU, KAPPA, [0, 0, 0, 1e-2])
    assert tiny.secant_ratio == pytest.approx(1.0, abs=1e-6)


def test_finite_torsion_of_a_yeoh_cylinder(bare_cell):
    """Rivlin: W per length = 2 pi (C1 tau^2 R^4/4 + C2 tau^4 R^6/6 + C3 tau^6 R^8/8); the
    cell's polygonal section reproduces its area moments to ~1e-4 (coarse mesh)."""
    cell, sol = bare_cell
    tau = 300.0  # surface shear tau R = 0.9
    r = secant_check(cell, sol, ECO.yeoh, MU, KAPPA, [0, 0, 0, tau])
    exact = 2 * math.pi * (C1 * tau**2 * R_SEC**4 / 4 + C2 * tau**4 * R_SEC**6 / 6
                           + C3 * tau**6 * R_SEC**8 / 8)
    assert r.finite == pytest.approx(exact, rel=3e-4)
    assert 0.95 * tau * R_SEC < r.max_shear <= tau * R_SEC  # at the outermost Gauss points

"""Finite-strain check of a homogenized cell: the Yeoh energy of the linear solution.

A rod whose sections undergo uniform strains s = (eps, k_x, k_y, tau) (axial strain, curvatures,
twist rate) maps a cell point X = (X, Y, Z) with periodic fluctuation w to

    x = c(Z) + Q(Z) y,   y = (X, Y, 0) + w(X),   Q(Z) = exp(Z [k x]),   c' = (1 + eps) Q e_z,

with k = (k_x, k_y, tau). Then F = Q F~, F~ = I + grad w + (eps e_z + k x y) (x) e_z: exact for
any rotation, objective (C = F~^T F~ does not see Q) and periodic in Z; linearized in (s, w) it
is the small-strain macro field plus fluctuation of ``fe``. Its energy with the finite-strain
laws (compressible Yeoh for the elastomer, W = sum C_i (I1bar - 3)^i + kappa/2 (J - 1)^2; a
fibre's axial force E_f A_f (stretch - 1)) evaluated on the linear solution at amplitude s is
that of one admissible deformation, so by minimum potential energy (at the stable, global
minimizer) 2 W / (L |s|^2) bounds the finite-strain secant stiffness from above, with the other
generalized strains held at zero (and so also with them free). A beam fibre's shear, torsion and
bending rows are evaluated linearly (their finite-rotation terms are not modelled): for beam
fibres the number is an estimate, not a bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["yeoh_energy_density", "linear_energy_density", "rod_placement", "FiniteStrainCheck",
           "secant_check"]


def yeoh_energy_density(F: np.ndarray, yeoh: tuple[float, float, float],
                        kappa: float) -> np.ndarray:
    """Compressible Yeoh strain energy per reference volume [J/m^3].

    Args:
        F: ``(3, 3, ...)`` deformation gradients [-].
        yeoh: (C1, C2, C3) [Pa].
        kappa: Bulk modulus [Pa].

    Returns:
        ``(...)`` W = C1 (I1bar - 3) + C2 (I1bar - 3)^2 + C3 (I1bar - 3)^3 + kappa/2 (J - 1)^2,
        I1bar = J^(-2/3) tr(F^T F).
    """
    J = np.linalg.det(np.moveaxis(F, (0, 1), (-2, -1)))
    i1 = np.einsum("ij...,ij...->...", F, F)
    d = J ** (-2.0 / 3.0) * i1 - 3.0
    c1, c2, c3 = yeoh
    return c1 * d + c2 * d * d + c3 * d**3 + 0.5 * kappa * (J - 1.0) ** 2


def linear_energy_density(H: np.ndarray, mu: float, kappa: float) -> np.ndarray:
    """Small-strain energy mu eps:eps + lam/2 tr(eps)^2 [J/m^3] of displacement gradients
    ``H`` ``(3, 3, ...)``, lam = kappa - 2 mu / 3 (the linearization of the Yeoh law)."""
    eps = 0.5 * (H + np.swapaxes(H, 0, 1))
    tr = np.einsum("ii...->...", eps)
    return mu * np.einsum("ij...,ij...->...", eps, eps) + 0.5 * (kappa - 2.0 * mu / 3.0) * tr**2


def _skew(k: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])


def rod_placement(Z: np.ndarray, y: np.ndarray, strains: np.ndarray) -> np.ndarray:
    """Deformed positions x = c(Z) + Q(Z) y of a uniformly strained rod (module doc).

    Args:
        Z: ``(n,)`` reference axial coordinates [m].
        y: ``(n, 3)`` section positions (X, Y, 0) + w [m].
        strains: (eps [-], k_x [1/m], k_y [1/m], tau [rad/m]).

    Returns:
        ``(n, 3)`` positions [m] (Rodrigues' formula for Q, its closed-form integral for c).
    """
    eps, k = strains[0], np.asarray(strains[1:], dtype=float)
    K = _skew(k)
    kn = float(np.linalg.norm(k))
    out = np.empty_like(y)
    for i, z in enumerate(Z):
        if kn * abs(z) < 1e-8:
            Q = np.eye(3) + z * K
            integral = z * np.eye(3) + 0.5 * z * z * K
        else:
            a = kn * z
            Q = np.eye(3) + math.sin(a) / kn * K + (1 - math.cos(a)) / kn**2 * (K @ K)
            integral = (z * np.eye(3) + (1 - math.cos(a)) / kn**2 * K
                        + (a - math.sin(a)) / kn**3 * (K @ K))
        out[i] = (1.0 + eps) * integral[:, 2] + Q @ y[i]
    return out


@dataclass(frozen=True)
class FiniteStrainCheck:
    """Energies per unit length of the linear solution at one amplitude [J/m].

    Attributes:
        strains: The imposed (eps, k_x, k_y, tau).
        linear: Small-strain energy s^T K s / 2 of the homogenization.
        linear_recomputed: The same from the fields (a check of this evaluation).
        finite: Finite-strain energy of the same deformation (module doc).
        matrix_finite: Its elastomer part.
        fibre_finite: Its fibre part (axial finite, beam rows linear).
        max_shear: Largest engineering shear sqrt(I1bar - 3) in the elastomer [-].
        max_fibre_strain: Largest |stretch - 1| of a fibre member [-].
    """

    strains: tuple
    linear: float
    linear_recomputed: float
    finite: float
    matrix_finite: float
    fibre_finite: float
    max_shear: float
    max_fibre_strain: float

    @property
    def secant_ratio(self) -> float:
        """Finite over linear energy: the upper bound on secant / linear stiffness."""
        return self.finite / self.linear


def _fibre_node_placement(cell, basis, coupling, w: np.ndarray, slips: np.ndarray,
                          strains: np.ndarray) -> np.ndarray:
    """Deformed fibre node positions: the average over each bond ring of the deformed ring
    points (as ``fe`` ties a node to its ring), plus the node's slip.

    Args:
        cell: Meshed cell.
        basis: Vector Hex2 basis of the solid.
        coupling: The fibre's ``fe._FiberCoupling``.
        w: ``(3 N,)`` solid fluctuation [m].
        slips: The fibre's slip unknowns [m].
        strains: (eps, k_x, k_y, tau).

    Returns:
        ``(n + 1, 3)`` positions [m] of the n nodes and of node 0's periodic image.
    """
    from skfem import ElementHex2

    from tentacle_sim.homogenization import fe

    pts = coupling.points
    n = pts.shape[0] - 1
    n1, n2 = fe._normal_frame(pts[:n], fe._tangents(pts))
    ring = fe._bond_rings(pts[:n], n1, n2, coupling.radius, coupling.ring_points)
    ring = np.concatenate([ring, (ring[0] + pts[n] - pts[0])[None]], axis=0)  # (n+1, m, 3)
    flat = ring.reshape(-1, 3)
    cells, Xr = cell.locate(fe._wrap_z(flat, cell.length))
    elem = ElementHex2()
    phi = np.array([elem.lbasis(Xr, k)[0] for k in range(27)])  # (27, npts)
    dofs = fe._scalar_element_dofs(basis, cells)  # (27, npts)
    u = np.stack([np.sum(phi * w[3 * dofs + comp], axis=0) for comp in range(3)], axis=1)
    y = flat.copy()
    y[:, 2] = 0.0
    x = rod_placement(flat[:, 2], y + u, strains).reshape(ring.shape).mean(axis=1)
    if coupling.n_slip:
        slip = (coupling.node_slip @ slips).reshape(n, 3)
        x[:n] += slip
        x[n] += slip[0]
    return x


def secant_check(cell, solution, yeoh, mu: float, kappa: float,
                 strains) -> FiniteStrainCheck:
    """Finite-strain energy of a linear cell solution at the amplitude ``strains``.

    Args:
        cell: The meshed cell (``mesh.CellMesh``).
        solution: ``fe.solve_cell(..., keep_fields=True)`` on ``cell``.
        yeoh: Elastomer (C1, C2, C3) [Pa] (mu = 2 C1 is what the linear solve used).
        mu: Elastomer shear modulus of the linear solve [Pa].
        kappa: Bulk modulus [Pa].
        strains: (eps [-], k_x [1/m], k_y [1/m], tau [rad/m]).

    Returns:
        The ``FiniteStrainCheck``.
    """
    f = solution.fields
    s = np.asarray(strains, dtype=float)
    L = cell.length
    Y = f["Y"] @ s
    nw = f["P"].shape[1]
    w = f["P"] @ Y[:nw]
    basis = f["basis"]
    wq = basis.interpolate(w)
    grad = np.asarray(wq.grad)  # (3, 3, ne, nq)
    yq = np.array(wq, dtype=float)  # (3, ne, nq); a DiscreteField is its value
    X = np.asarray(basis.global_coordinates(), dtype=float)  # (3, ne, nq)
    yq[0] += X[0]
    yq[1] += X[1]
    k = s[1:]
    col = np.cross(k[:, None, None], yq, axis=0)
    col[2] += s[0]
    F = np.eye(3)[:, :, None, None] + grad
    F[:, 2] += col
    col_lin = np.cross(k[:, None, None], np.stack([X[0], X[1], 0 * X[0]]), axis=0)
    col_lin[2] += s[0]
    H = grad.copy()
    H[:, 2] += col_lin
    dx = basis.dx
    matrix_finite = float(np.sum(yeoh_energy_density(F, yeoh, kappa) * dx)) / L
    matrix_linear = float(np.sum(linear_energy_density(H, mu, kappa) * dx)) / L
    J = np.linalg.det(np.moveaxis(F, (0, 1), (-2, -1)))
    i1bar = J ** (-2.0 / 3.0) * np.einsum("ij...,ij...->...", F, F)
    max_shear = float(np.sqrt(max(0.0, float(np.max(i1bar - 3.0)))))
    fibre_finite = fibre_linear = 0.0
    max_fibre = 0.0
    offset = nw
    for c in f["couplings"]:
        n = c.n_members
        slips = Y[offset:offset + c.n_slip]
        offset += c.n_slip
        x_lin = c.Bw @ w + c.BE @ s + (c.Bs @ slips if c.n_slip else 0.0)
        e_lin = 0.5 * c.stiffness * x_lin * x_lin
        fibre_linear += float(e_lin.sum()) / L
        pts = c.points
        xn = _fibre_node_placement(cell, basis, c, w, slips, s)
        l0 = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        stretch = np.linalg.norm(np.diff(xn, axis=0), axis=1) / l0
        ea = c.stiffness[:n] * l0
        fibre_finite += float(np.sum(0.5 * ea * (stretch - 1.0) ** 2 * l0)) / L
        fibre_finite += float(e_lin[n:].sum()) / L  # beam rows: linear
        max_fibre = max(max_fibre, float(np.max(np.abs(stretch - 1.0))))
    linear = 0.5 * float(s @ solution.stiffness @ s)
    return FiniteStrainCheck(tuple(float(v) for v in s), linear, matrix_linear + fibre_linear,
                             matrix_finite + fibre_finite, matrix_finite, fibre_finite,
                             max_shear, max_fibre)

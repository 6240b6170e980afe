"""Beam fibres: a fibre's section rotation read from its bond ring, and the beam rows of a fibre.

A truss fibre carries only axial force. A beam fibre (3D Timoshenko chain of two-node members,
one-point rule, rotations as global vectors) also carries shear, torsion and bending. Its nodes
take the translation and the rotation of the elastomer at the fibre surface: the translation is
the ring average of the solid displacement (as for a truss), the rotation the least-squares rigid
rotation of the same ring of points in the fibre's normal plane. For ring points
p_j = a (cos psi_j n1 + sin psi_j n2) around tangent t and displacements u_j,

    theta_1 =  (2 / a) mean(sin psi_j  u_j . t)            (about n1, section tilt)
    theta_2 = -(2 / a) mean(cos psi_j  u_j . t)            (about n2, section tilt)
    theta_t =  (1 / a) mean(u_j . (cos psi_j n2 - sin psi_j n1))   (about t, twist)

which is exact for a rigid motion of the ring and blind to its translation; like the ring
average, the tie acts as a traction distributed over the fibre surface (here a first-harmonic
one, a couple). The ring's in-plane ovalization stays free: the fibre section's own in-plane
rigidity (an inclusion effect beyond beam theory) is not modelled.

No near-field spring is put on the rotations: the compliance of an elastomer annulus between a
rotating rigid cylinder and a far radius rho is finite as rho -> inf (twist: 1/(4 pi mu a^2) per
unit length; tilt: likewise no logarithm), so an unresolved annulus only stiffens a coarse mesh
by a bounded amount that refinement removes.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["beam_section", "SHEAR_ROWS", "ring_rotation_weights", "ring_rotation_operator",
           "ring_rotation_macro", "beam_rows"]

SHEAR_ROWS = ("shear_1", "shear_2", "twist", "bend_1", "bend_2")
"""The five rows a beam member adds to a truss member's axial one (in this order)."""


def beam_section(youngs: float, poisson: float, diameter: float) -> tuple[float, float, float]:
    """Bending, torsional and shear stiffness of a solid circular fibre section.

    Args:
        youngs: Fibre E_f [Pa].
        poisson: Fibre nu_f [-].
        diameter: Fibre d [m].

    Returns:
        ``(B, C, S)``: B = E_f pi d^4 / 64 [N m^2], C = G_f pi d^4 / 32 [N m^2] and
        S = k G_f pi d^2 / 4 [N] with G_f = E_f / (2 (1 + nu_f)) and Cowper's shear factor of a
        solid circle k = 6 (1 + nu_f) / (7 + 6 nu_f).
    """
    shear = youngs / (2.0 * (1.0 + poisson))
    k = 6.0 * (1.0 + poisson) / (7.0 + 6.0 * poisson)
    return (youngs * math.pi * diameter**4 / 64.0, shear * math.pi * diameter**4 / 32.0,
            k * shear * math.pi * diameter**2 / 4.0)


def ring_rotation_weights(n1: np.ndarray, n2: np.ndarray, tangent: np.ndarray, radius: float,
                          n_ring: int) -> np.ndarray:
    """Weights of the ring's least-squares rigid rotation (module doc).

    Args:
        n1: ``(n, 3)`` first unit normal of each node.
        n2: ``(n, 3)`` second unit normal (n2 = t x n1).
        tangent: ``(n, 3)`` unit tangents.
        radius: Fibre radius a [m].
        n_ring: Points per ring (at psi_j = 2 pi j / n_ring, as ``fe._bond_rings`` places them).

    Returns:
        ``(n, n_ring, 3, 3)`` W: node k's rotation [rad] is sum_j W[k, j] @ u_j for ring point
        displacements u_j [m].
    """
    psi = 2.0 * math.pi * np.arange(n_ring) / n_ring
    c, s = np.cos(psi)[None, :, None, None], np.sin(psi)[None, :, None, None]
    outer = lambda x, y: x[:, None, :, None] * y[:, None, None, :]  # noqa: E731
    tilt = 2.0 * (s * outer(n1, tangent) - c * outer(n2, tangent))
    twist = c * outer(tangent, n2) - s * outer(tangent, n1)
    return (tilt + twist) / (radius * n_ring)


def ring_rotation_operator(phi: np.ndarray, scalar_dofs: np.ndarray, weights: np.ndarray,
                           n_dofs: int):
    """Sparse operator of each node's ring rotation from the solid's dofs.

    Args:
        phi: ``(27, n * n_ring)`` Hex2 basis values at the ring points.
        scalar_dofs: ``(27, n * n_ring)`` scalar node numbers of those basis functions.
        weights: ``(n, n_ring, 3, 3)`` from ``ring_rotation_weights``.
        n_dofs: 3 N, the solid's vector dofs.

    Returns:
        ``(3 n, 3 N)`` sparse: row 3 k + c is component c [rad] of node k's rotation per unit
        solid dof [m].
    """
    import scipy.sparse as sp

    n, n_ring = weights.shape[:2]
    w = weights.reshape(n * n_ring, 3, 3)
    node = np.repeat(np.arange(n), n_ring)
    shape = (27, n * n_ring, 3, 3)
    rows = np.broadcast_to(3 * node[None, :, None, None] + np.arange(3)[None, None, :, None], shape)
    cols = np.broadcast_to(3 * scalar_dofs[:, :, None, None] + np.arange(3)[None, None, None, :],
                           shape)
    vals = phi[:, :, None, None] * w[None]
    return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * n, n_dofs))


def ring_rotation_macro(ring_macro: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Ring rotation of the macro field at each node and at the end node (node 0's image).

    Args:
        ring_macro: ``(3, 4, n + 1, n_ring)`` macro displacement [m per unit strain] at the
            unwrapped ring points of nodes 0..n-1 and of node 0's periodic image.
        weights: ``(n, n_ring, 3, 3)`` from ``ring_rotation_weights``.

    Returns:
        ``(3, 4, n + 1)`` rotation [rad per unit strain].
    """
    w = np.concatenate([weights, weights[:1]], axis=0)  # the image has node 0's frame
    return np.einsum("kjcd,dqkj->cqk", w, ring_macro)


def beam_rows(te: np.ndarray, length: np.ndarray, n_nodes: int, wrap: bool):
    """The five beam rows of every member k -> k + 1, on node translations and rotations.

    Generalized elongations (energy = sum of stiffness/length * row^2 / 2 with stiffnesses
    S, S, C, B, B): shear l gamma_i = e_i . (U_1 - U_0) - l (t x e_i) . (Theta_0 + Theta_1)/2,
    twist t . (Theta_1 - Theta_0), bending e_i . (Theta_1 - Theta_0), in an orthonormal member
    frame (t, e_1, e_2) (the section is round, so any frame about t will do).

    Args:
        te: ``(m, 3)`` unit member directions.
        length: ``(m,)`` member lengths [m].
        n_nodes: Nodes the operators act on: m for a closed chain (``wrap``), m + 1 for the
            unwrapped one (member k ends at node k + 1).
        wrap: Closed chain (member m - 1 ends at node 0).

    Returns:
        ``(Tu, Tt)``: ``(5 m, 3 n_nodes)`` sparse operators on translations [m] and rotations
        [rad]; row 5 k + r is row ``SHEAR_ROWS[r]`` of member k.
    """
    import scipy.sparse as sp

    m = te.shape[0]
    helper = np.where(np.abs(te[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(te, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(te, e1)
    k0 = np.arange(m)
    k1 = (k0 + 1) % n_nodes if wrap else k0 + 1
    zero = np.zeros_like(te)
    half_l = 0.5 * length[:, None]
    # per row: (coefficient on U_1, on U_0, on Theta_1, on Theta_0), each (m, 3)
    spec = [
        (e1, -e1, -half_l * e2, -half_l * e2),   # t x e1 = e2
        (e2, -e2, half_l * e1, half_l * e1),     # t x e2 = -e1
        (zero, zero, te, -te),
        (zero, zero, e1, -e1),
        (zero, zero, e2, -e2),
    ]

    def operator(pick1, pick0):
        rr, cc, vv = [], [], []
        for r, entry in enumerate(spec):
            for coef, node in ((entry[pick1], k1), (entry[pick0], k0)):
                rr.append(np.repeat(5 * k0 + r, 3))
                cc.append((3 * node[:, None] + np.arange(3)).ravel())
                vv.append(coef.ravel())
        return sp.csr_matrix((np.concatenate(vv), (np.concatenate(rr), np.concatenate(cc))),
                             shape=(5 * m, 3 * n_nodes))

    return operator(0, 1), operator(2, 3)

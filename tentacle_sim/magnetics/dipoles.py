"""Point magnetic dipoles in free space: field, its first and second spatial derivatives, and the
energy, force and torque between two dipoles. Pure functions, SI units, vectorized over rows.

With k = mu0 / (4 pi), r the vector from the dipole to the field point, r = |r| and m its moment:

    B_i        = k (3 (m.r) r_i / r^5 - m_i / r^3)
    dB_i/dx_j  = k (3 (m_j r_i + m_i r_j + (m.r) d_ij) / r^5 - 15 (m.r) r_i r_j / r^7)
    d2B_i/dx_j dx_k = k (3 (m_i d_jk + m_j d_ik + m_k d_ij) / r^5
                         - 15 (m_i r_j r_k + m_j r_i r_k + m_k r_i r_j + (m.r)(d_ij r_k + d_ik r_j + d_jk r_i)) / r^7
                         + 105 (m.r) r_i r_j r_k / r^9)

The gradient is symmetric and traceless (the field is curl- and divergence-free away from the
dipole). Two dipoles a, b with r = p_a - p_b have the energy

    U = -m_a . B_b(r) = k (m_a.m_b - 3 (m_a.r^)(m_b.r^)) / r^3,

a feels F_a = grad(m_a . B_b) = G_b(r) m_a at p_a and tau_a = m_a x B_b(r); b feels F_b = -F_a and
tau_b = m_b x B_a(r). `pair_derivatives` gives U's exact gradient and Hessian in (p_a, m_a, p_b, m_b).
"""

from __future__ import annotations

import numpy as np

from tentacle_sim.constants import MU0

__all__ = ["K_DIPOLE", "dipole_field", "dipole_gradient", "dipole_hessian", "coupling_matrix",
           "pair_energy", "pair_wrench", "pair_derivatives"]

K_DIPOLE = MU0 / (4.0 * np.pi)
"""mu0 / (4 pi) [T m / A]."""

_EYE = np.eye(3)


def _rows(r: np.ndarray, m: np.ndarray):
    r = np.atleast_2d(np.asarray(r, dtype=float))
    m = np.broadcast_to(np.asarray(m, dtype=float), r.shape)
    r2 = np.einsum("ni,ni->n", r, r)
    inv = 1.0 / np.sqrt(r2)
    mr = np.einsum("ni,ni->n", m, r)
    return r, m, inv, mr


def dipole_field(r: np.ndarray, m: np.ndarray) -> np.ndarray:
    """B [T] at offsets `r` [m] from dipoles `m` [A m^2]; shapes (n, 3) (m may be (3,)) -> (n, 3)."""
    r, m, inv, mr = _rows(r, m)
    inv3 = inv**3
    return K_DIPOLE * (3.0 * (mr * inv3 * inv * inv)[:, None] * r - inv3[:, None] * m)


def dipole_gradient(r: np.ndarray, m: np.ndarray) -> np.ndarray:
    """dB_i/dx_j [T/m] at offsets `r` [m] from dipoles `m` [A m^2], shape (n, 3, 3)."""
    r, m, inv, mr = _rows(r, m)
    inv5 = inv**5
    inv7 = inv5 * inv * inv
    sym = np.einsum("ni,nj->nij", r, m)
    sym = sym + np.transpose(sym, (0, 2, 1)) + mr[:, None, None] * _EYE
    return K_DIPOLE * (3.0 * inv5[:, None, None] * sym
                       - 15.0 * (mr * inv7)[:, None, None] * np.einsum("ni,nj->nij", r, r))


def dipole_hessian(r: np.ndarray, m: np.ndarray) -> np.ndarray:
    """d2B_i/dx_j dx_k [T/m^2] at offsets `r` [m] from dipoles `m` [A m^2], shape (n, 3, 3, 3)."""
    r, m, inv, mr = _rows(r, m)
    inv5 = inv**5
    inv7 = inv5 * inv * inv
    inv9 = inv7 * inv * inv
    md = np.einsum("ni,jk->nijk", m, _EYE)  # m_i d_jk
    t5 = md + np.transpose(md, (0, 2, 1, 3)) + np.transpose(md, (0, 2, 3, 1))  # + m_j d_ik + m_k d_ij
    mrr = np.einsum("ni,nj,nk->nijk", m, r, r)  # m_i r_j r_k
    rd = np.einsum("ni,jk->nijk", r, _EYE)  # r_i d_jk
    t7 = (mrr + np.transpose(mrr, (0, 2, 1, 3)) + np.transpose(mrr, (0, 2, 3, 1))
          + mr[:, None, None, None] * (rd + np.transpose(rd, (0, 2, 1, 3)) + np.transpose(rd, (0, 2, 3, 1))))
    rrr = np.einsum("ni,nj,nk->nijk", r, r, r)
    return K_DIPOLE * (3.0 * inv5[:, None, None, None] * t5 - 15.0 * inv7[:, None, None, None] * t7
                       + 105.0 * (mr * inv9)[:, None, None, None] * rrr)


def coupling_matrix(r: np.ndarray) -> np.ndarray:
    """D(r) [T/(A m^2)] with B_i = D_ij m_j the field of a dipole m at offset r [m]; shape (n, 3, 3).

    D = k (3 r r^T / r^5 - I / r^3), symmetric.
    """
    r = np.atleast_2d(np.asarray(r, dtype=float))
    inv = 1.0 / np.sqrt(np.einsum("ni,ni->n", r, r))
    return K_DIPOLE * (3.0 * (inv**5)[:, None, None] * np.einsum("ni,nj->nij", r, r)
                       - (inv**3)[:, None, None] * _EYE)


def pair_energy(r: np.ndarray, ma: np.ndarray, mb: np.ndarray) -> np.ndarray:
    """U = -m_a . B_b(r) [J] of dipole pairs, r = p_a - p_b [m], shapes (n, 3) -> (n,)."""
    return -np.einsum("ni,ni->n", np.atleast_2d(ma), dipole_field(r, mb))


def pair_wrench(r: np.ndarray, ma: np.ndarray, mb: np.ndarray):
    """Force on a [N] (b feels minus it), torque on a and torque on b [N m], each (n, 3).

    Args:
        r: p_a - p_b [m], shape (n, 3).
        ma, mb: Moments [A m^2], shape (n, 3).
    """
    ma, mb = np.atleast_2d(ma), np.atleast_2d(mb)
    force = np.einsum("nij,nj->ni", dipole_gradient(r, mb), ma)  # G symmetric: grad(m_a . B_b)
    torque_a = np.cross(ma, dipole_field(r, mb))
    torque_b = np.cross(mb, dipole_field(r, ma))
    return force, torque_a, torque_b


def pair_derivatives(r: np.ndarray, ma: np.ndarray, mb: np.ndarray):
    """Gradient and Hessian of the pair energy in x = (p_a, m_a, p_b, m_b), shapes (n, 12), (n, 12, 12).

    Units: dU/dp [N], dU/dm [T]; the Hessian's blocks [N/m], [T/m], [T/(A m^2)].
    """
    ma, mb = np.atleast_2d(ma), np.atleast_2d(mb)
    n = ma.shape[0]
    if n == 1:  # the common case (two magnets): 3-vector arithmetic, ~8x faster than the batched forms
        g, h = _one_pair_derivatives(np.asarray(r, dtype=float).reshape(3), ma[0], mb[0])
        return g[None], h[None]
    ga, gb = dipole_gradient(r, ma), dipole_gradient(r, mb)
    dp = -np.einsum("nij,ni->nj", gb, ma)  # dU/dp_a; dU/dp_b = -dp
    grad = np.concatenate([dp, -dipole_field(r, mb), -dp, -dipole_field(r, ma)], axis=1)
    k = -np.einsum("ni,nijk->njk", ma, dipole_hessian(r, mb))  # d2U/dp_a dp_a
    d = -coupling_matrix(r)  # d2U/dm_a dm_b
    hess = np.zeros((n, 12, 12))
    pa, ma_, pb, mb_ = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
    hess[:, pa, pa] = k
    hess[:, pb, pb] = k
    hess[:, pa, pb] = -k
    hess[:, pb, pa] = -k
    gbt = np.transpose(gb, (0, 2, 1))
    gat = np.transpose(ga, (0, 2, 1))
    hess[:, pa, ma_] = -gbt  # d2U/dp_a,j dm_a,i = -G_b[i, j]
    hess[:, ma_, pa] = -gb
    hess[:, pb, ma_] = gbt
    hess[:, ma_, pb] = gb
    hess[:, pa, mb_] = -gat
    hess[:, mb_, pa] = -ga
    hess[:, pb, mb_] = gat
    hess[:, mb_, pb] = ga
    hess[:, ma_, mb_] = d
    hess[:, mb_, ma_] = np.transpose(d, (0, 2, 1))
    return grad, hess


def _one_gradient(r: np.ndarray, m: np.ndarray, inv2: float, mr: float, k5: float) -> np.ndarray:
    """dB_i/dx_j of one dipole (the module docstring's formula), (3, 3)."""
    rm = np.outer(r, m)
    return k5 * (3.0 * (rm + rm.T + mr * _EYE) - 15.0 * mr * inv2 * np.outer(r, r))


def _one_pair_derivatives(r: np.ndarray, ma: np.ndarray, mb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`pair_derivatives` for one pair: gradient (12,) and Hessian (12, 12).

    d2U/dp_a dp_a = -sum_i m_a,i d2B_b,i/dx_j dx_k, contracted by hand:
    -k [3 ((m_a.m_b) d_jk + m_b,j m_a,k + m_a,j m_b,k) / r^5
        - 15 ((m_a.m_b) r_j r_k + (m_a.r)(m_b,j r_k + m_b,k r_j)
              + (m_b.r)(m_a,j r_k + m_a,k r_j + (m_a.r) d_jk)) / r^7
        + 105 (m_a.r)(m_b.r) r_j r_k / r^9].
    """
    inv2 = 1.0 / float(r @ r)
    inv = np.sqrt(inv2)
    k3 = K_DIPOLE * inv * inv2
    k5 = k3 * inv2
    ar, br, ab = float(ma @ r), float(mb @ r), float(ma @ mb)
    gb = _one_gradient(r, mb, inv2, br, k5)
    ga = _one_gradient(r, ma, inv2, ar, k5)
    field_b = k5 * 3.0 * br * r - k3 * mb
    field_a = k5 * 3.0 * ar * r - k3 * ma
    dp = -(ma @ gb)  # dU/dp_a
    grad = np.concatenate([dp, -field_b, -dp, -field_a])
    rr = np.outer(r, r)
    mab = np.outer(mb, ma)
    mbr, mar = np.outer(mb, r), np.outer(ma, r)
    k = -K_DIPOLE * (3.0 * inv * inv2 * inv2 * (ab * _EYE + mab + mab.T)
                     - 15.0 * inv * inv2**3 * (ab * rr + ar * (mbr + mbr.T) + br * (mar + mar.T + ar * _EYE))
                     + 105.0 * inv * inv2**4 * ar * br * rr)
    d = -(3.0 * k5 * rr - k3 * _EYE)  # d2U/dm_a dm_b = -coupling_matrix(r)
    hess = np.zeros((12, 12))
    hess[0:3, 0:3] = k
    hess[6:9, 6:9] = k
    hess[0:3, 6:9] = -k
    hess[6:9, 0:3] = -k
    hess[0:3, 3:6] = -gb.T
    hess[3:6, 0:3] = -gb
    hess[6:9, 3:6] = gb.T
    hess[3:6, 6:9] = gb
    hess[0:3, 9:12] = -ga.T
    hess[9:12, 0:3] = -ga
    hess[6:9, 9:12] = ga.T
    hess[9:12, 6:9] = ga
    hess[3:6, 9:12] = d
    hess[9:12, 3:6] = d.T
    return grad, hess

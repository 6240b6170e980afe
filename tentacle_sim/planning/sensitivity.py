"""Exact derivatives of a quasi-static equilibrium with respect to the field and the magnetization.

At an equilibrium g(q*, x) = dU/dq = 0 the implicit function theorem gives

    dq*/dx = -H^-1 d2U/dq dx

with H the (free-hinge) energy Hessian of `tentacle_sim.chain.energy`. With U = ... - sum_b m_b . B and a
hinge j turning every body beyond it about its axis a_j (dm_b/dq_j = a_j x m_b):

    d2U/dq_j dB  = -(a_j x M_j)                  M_j: summed world moment beyond j
    d2U/dq_j dp  = -a_j . (dM_j/dp x B)          p: magnetization parameters

and a centreline point x_i on body b moves with every hinge j at or before b:
dx_i/dq_j = a_j x (x_i - p_j). The magnet-magnet interaction adds its own d2U/dq dp
(`interaction_coupling`): it is bilinear in the magnets' moments, so a central difference of its
generalized force in p is exact to O(eps^2) in p. These functions assume the kinematics are
those of `q` (`energy.set_hinges`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from tentacle_sim.chain.energy import ChainState, gradient, loads

__all__ = ["field_coupling", "moment_coupling", "interaction_coupling", "point_jacobian",
           "equilibrium_sensitivity"]


def _rev_cumsum(x: np.ndarray) -> np.ndarray:
    return np.flip(np.cumsum(np.flip(x, axis=0), axis=0), axis=0)


def _axes_anchors(state: ChainState) -> tuple[np.ndarray, np.ndarray]:
    c, d = state.chain, state.data
    jids = c.model.dof_jntid[c.hinge_dofs]
    return d.xaxis[jids], d.xanchor[jids]


def field_coupling(state: ChainState) -> np.ndarray:
    """d2U/dq dB [N m/(rad T)], shape (n_hinges, 3)."""
    axes, _ = _axes_anchors(state)
    summed = _rev_cumsum(loads(state).moments)[state.chain.dof_body]
    return -np.cross(axes, summed)


def moment_coupling(state: ChainState, b: np.ndarray, dmoments_local: np.ndarray) -> np.ndarray:
    """d2U/dq dp [N m/rad per unit p], shape (n_hinges, n_params).

    Args:
        state: Chain at the current kinematics.
        b: Field [T], shape (3,).
        dmoments_local: d m_b / dp in each body's local frame [A m^2], shape (n_bodies, 3, n_params).
    """
    c, d = state.chain, state.data
    axes, _ = _axes_anchors(state)
    rot = d.xmat[c.body_ids].reshape(-1, 3, 3)
    dm_world = np.einsum("bij,bjp->bip", rot, dmoments_local)
    summed = _rev_cumsum(dm_world)[c.dof_body]
    # a . (dM x B) = dM . (B x a)
    return -np.einsum("ji,jip->jp", np.cross(b[None, :], axes), summed)


def interaction_coupling(state: ChainState, q: np.ndarray, design_at, p: np.ndarray,
                         eps: float = 1e-6) -> np.ndarray:
    """d2U/dq dp of the magnet-magnet interaction [N m/rad per unit p], shape (n_hinges, n_params).

    Args:
        state: Chain state; its interacting magnets follow ``design_at(p)`` on return.
        q: Hinge angles [rad].
        design_at: p -> a design with the magnets pointing as p says (``DirectionParameters.design``).
        p: Magnetization parameters.
        eps: Central-difference step in p.

    Zero without an interaction. Only the interaction's points move with p here: the field term is
    ``moment_coupling``'s, and everything else in U does not depend on p, so it cancels exactly.
    """
    p = np.asarray(p, dtype=float)
    out = np.zeros((state.chain.hinge_dofs.size, p.size))
    if state.interacting is None:
        return out
    zero = np.zeros(3)
    for k in range(p.size):
        step = np.zeros_like(p)
        step[k] = eps
        state.redirect_magnets(design_at(p + step))
        plus = gradient(state, q, zero)
        state.redirect_magnets(design_at(p - step))
        out[:, k] = (plus - gradient(state, q, zero)) / (2.0 * eps)
    state.redirect_magnets(design_at(p))
    return out


def point_jacobian(state: ChainState, arcs: np.ndarray, points: np.ndarray) -> np.ndarray:
    """dx_i/dq_j [m/rad] of centreline points at material arcs `arcs`, shape (n, 3, n_hinges).

    Args:
        state: Chain at the current kinematics.
        arcs: Material arc lengths of the points from the proximal end [m], shape (n,).
        points: Their world positions [m], shape (n, 3) (`metrics.centreline_at`).
    """
    c = state.chain
    axes, anchors = _axes_anchors(state)
    starts = np.array([b.start for b in c.layout.bodies])
    body = np.searchsorted(starts, arcs, side="right") - 1  # -1: on the clamp / carriage
    moves = c.dof_body[None, :] <= body[:, None]  # (n, n_hinges)
    lever = points[:, None, :] - anchors[None, :, :]
    jac = np.cross(axes[None, :, :], lever) * moves[:, :, None]
    return np.transpose(jac, (0, 2, 1))


def equilibrium_sensitivity(h_free: np.ndarray, coupling_free: np.ndarray) -> np.ndarray:
    """dq*/dx = -H^-1 d2U/dq dx over the free hinges, shape (n_free, n_x).

    A singular H (an equilibrium at a bifurcation) gives the least-squares (minimum-norm) answer.
    """
    try:
        factor = scipy.linalg.cho_factor(h_free, check_finite=False)
        return -scipy.linalg.cho_solve(factor, coupling_free, check_finite=False)
    except np.linalg.LinAlgError:  # not positive definite (unstable): still a valid linearization
        # least squares: at a bifurcation (singular H) the minimum-norm sensitivity, not a crash
        return -np.linalg.lstsq(h_free, coupling_free, rcond=None)[0]

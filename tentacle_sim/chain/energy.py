"""Potential energy of the chain and its exact gradient and Hessian in the hinge angles.

U(q) = 1/2 sum k_j q_j^2 - sum_b m_b(q) . B - sum_b f_b . c_b(q)

with m_b the world-frame dipole moment of body b, B a homogeneous field, f_b = M_b g the weight of
body b at its centre of mass c_b. MuJoCo supplies the kinematics (joint axes a_j, anchors p_j,
body frames); the derivatives use that the chain is serial, so the loads beyond joint j are reverse
cumulative sums over bodies. With T_j the torque of all loads beyond j about p_j:

  dU/dq_j       = k_j q_j - a_j . T_j
  d2U/dq_j dq_k = a_k . w_j + sigma_j (a_j . a_k)          (k <= j, k proximal to j)
  w_j     = -(a_j x T_j) - (a_j . M_j) B - C_j^T a_j
  sigma_j = M_j . B + s_j

where M_j is the summed moment beyond j, C_j = sum r_b f_b^T, s_j = sum r_b . f_b and
r_b = c_b - p_j. The Hessian includes the magnetic and gravitational stiffness, so its smallest
eigenvalue decides stability (the paper's twisting instability is a negative one).

Position-dependent magnetic terms add U_x(x) with x the world positions p_a and moments m_a of
point dipoles fixed in the bodies (`tentacle_sim.chain.magnet_points`): the magnet-magnet interaction
(`dipoles.pair_energy` over pairs) and external point dipoles (U = -sum m_a . B(p_a)). With
g = dU_x/dx and dx/dq_j = (a_j x (p_a - p_j), a_j x m_a) for every point beyond joint j:

  dU_x/dq_j       = a_j . sum_a [(p_a - p_j) x g_p,a + m_a x g_m,a]
  d2U_x/dq_j dq_k = (J^T (d2U_x/dx2) J)_jk + a_k^T D_j a_j - (a_k . a_j) tr D_j     (k <= j)
  D_j             = sum_a (p_a - p_j) g_p,a^T + m_a g_m,a^T

(the second term from d2x/dq_k dq_j = a_k x (a_j x (x - p_j)) for the positions, likewise for m).
Both are exact; none of this runs when there is no interaction and no external dipole.

`hessian(..., native=True)` computes the same d2U/dq2 in C (`tentacle_sim.chain.native_hessian`,
``native/energy_hessian.c``), about 20 times faster; the numpy code here stays the reference.
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np

from tentacle_sim.chain import native_hessian
from tentacle_sim.chain.builder import Chain, forward_kinematics
from tentacle_sim.magnetics.dipoles import pair_derivatives, pair_energy
from tentacle_sim.magnetics.external import NO_DIPOLES, DipoleSet
from tentacle_sim.chain.magnet_points import MagneticPoints, field_points, interaction_active, magnet_points

__all__ = ["ChainState", "Loads", "set_hinges", "loads", "energy", "gradient", "hessian"]


@dataclass
class ChainState:
    """A chain with MjData scratch space for kinematics.

    Attributes:
        chain: The compiled chain.
        data: Its MjData (qpos of non-hinge joints, e.g. insertion, is left as set).
        gravity: Gravity vector [m/s^2], world frame, shape (3,).
        interacting: The magnets that interact (`magnet_points`), or None: the design switched the
            interaction off, or no two magnets sit on different bodies.
        external: External point dipoles acting now (set it before a solve at another time).
    """

    chain: Chain
    data: mujoco.MjData
    gravity: np.ndarray
    interacting: MagneticPoints | None = None
    external: DipoleSet = NO_DIPOLES

    def __post_init__(self):
        self._field_points = None
        self._native_arguments = None  # native_hessian's C structs for this state, built on first use

    @classmethod
    def create(cls, chain: Chain, external: DipoleSet = NO_DIPOLES) -> "ChainState":
        points = magnet_points(chain) if interaction_active(chain) else None
        if points is not None and len(points.pairs) == 0:
            points = None
        return cls(chain, mujoco.MjData(chain.model), np.array(chain.model.opt.gravity, dtype=float),
                   points, external)

    def redirect_magnets(self, design) -> None:
        """Interact with the magnet directions of `design` (same magnets; used when they are optimized)."""
        if self.interacting is not None:
            self.interacting = magnet_points(self.chain, design)

    @property
    def field_points(self) -> MagneticPoints:
        """The moments an external dipole's field acts on (built on first use)."""
        if self._field_points is None:
            self._field_points = field_points(self.chain)
        return self._field_points


@dataclass(frozen=True)
class Loads:
    """World-frame loads of each body at the current configuration, shape (nbody, 3) each.

    Attributes:
        moments: Dipole moments m_b [A m^2].
        points: Centres of mass c_b [m].
        forces: Weights f_b [N].
    """

    moments: np.ndarray
    points: np.ndarray
    forces: np.ndarray


def set_hinges(state: ChainState, q: np.ndarray) -> None:
    """Write hinge angles `q` [rad], shape (nv_hinge,), and update the kinematics."""
    state.data.qpos[state.chain.hinge_qpos] = q
    forward_kinematics(state.chain, state.data)


def loads(state: ChainState) -> Loads:
    """Loads at the kinematics last computed by `set_hinges`."""
    c, d = state.chain, state.data
    rot = d.xmat[c.body_ids].reshape(-1, 3, 3)
    moments = np.einsum("bij,bj->bi", rot, c.moments_local)
    forces = c.model.body_mass[c.body_ids][:, None] * state.gravity[None, :]
    return Loads(moments, d.xipos[c.body_ids].copy(), forces)


def energy(state: ChainState, q: np.ndarray, b: np.ndarray) -> float:
    """U(q) [J] for a homogeneous field `b` [T] (plus the interaction and `state.external`)."""
    set_hinges(state, q)
    ld = loads(state)
    u = float(0.5 * np.dot(state.chain.stiffness * q, q) - np.sum(ld.moments @ b)
              - np.sum(ld.forces * ld.points))
    for _, value, *_ in _point_terms(state, order=0):
        u += value
    return u


def _point_terms(state: ChainState, order: int):
    """(points, U [J], dU/dx (n, 6) or None, d2U/dx2 (6n, 6n) or None, positions, moments) of each
    position-dependent term (positions [m] and moments [A m^2] of its points, world frame, (n, 3) each).

    x_a = (p_a, m_a); `order` 0: value only, 1: and the gradient, 2: and the Hessian.
    """
    out = []
    if state.interacting is not None:
        pts = state.interacting
        pos, mom = pts.world(state.data)
        a, b = pts.pairs[:, 0], pts.pairs[:, 1]
        r = pos[a] - pos[b]
        if order == 0:
            out.append((pts, float(np.sum(pair_energy(r, mom[a], mom[b]))), None, None, pos, mom))
        else:
            g12, h12 = pair_derivatives(r, mom[a], mom[b])
            n = len(pts)
            grad = np.zeros((n, 6))
            hess = np.zeros((6 * n, 6 * n)) if order >= 2 else None
            for k, (i, j) in enumerate(pts.pairs):  # a few pairs: plain slices beat np.add.at
                grad[i] += g12[k, :6]
                grad[j] += g12[k, 6:]
                if hess is not None:
                    si, sj = slice(6 * i, 6 * i + 6), slice(6 * j, 6 * j + 6)
                    hess[si, si] += h12[k, :6, :6]
                    hess[si, sj] += h12[k, :6, 6:]
                    hess[sj, si] += h12[k, 6:, :6]
                    hess[sj, sj] += h12[k, 6:, 6:]
            value = float(np.einsum("ki,ki->", mom[a], g12[:, 3:6]))  # U = -m_a . B_b, dU/dm_a = -B_b
            out.append((pts, value, grad, hess, pos, mom))
    if len(state.external):
        pts = state.field_points
        pos, mom = pts.world(state.data)
        field = state.external.field_at(pos)
        value = -float(np.sum(mom * field))
        grad = hess = None
        if order >= 1:
            g = state.external.gradient_at(pos)  # G[a, i, j] = dB_i/dx_j
            grad = np.concatenate([-np.einsum("ni,nij->nj", mom, g), -field], axis=1)
        if order >= 2:
            n = len(pts)
            blocks = np.zeros((n, 6, 6))
            blocks[:, :3, :3] = -np.einsum("ni,nijk->njk", mom, state.external.hessian_at(pos))
            blocks[:, :3, 3:] = -np.transpose(g, (0, 2, 1))  # d2U/dp_j dm_i = -G_ij
            blocks[:, 3:, :3] = -g
            hess = np.zeros((6 * n, 6 * n))
            for i in range(n):
                hess[6 * i:6 * i + 6, 6 * i:6 * i + 6] = blocks[i]
        out.append((pts, value, grad, hess, pos, mom))
    return out


def _points_jacobian(state: ChainState, pts: MagneticPoints, pos, mom, axes, anchors) -> np.ndarray:
    """dx/dq, x = (p_a, m_a) stacked per point, shape (6n, nv_hinge)."""
    moves = (state.chain.dof_body[None, :] <= pts.body[:, None]) & (pts.body[:, None] >= 0)
    jp = _cross(axes[None, :, :], pos[:, None, :] - anchors[None, :, :]) * moves[:, :, None]
    jm = _cross(axes[None, :, :], mom[:, None, :]) * moves[:, :, None]
    return np.concatenate([jp, jm], axis=2).transpose(0, 2, 1).reshape(6 * len(pts), -1)


_ONE_PER_BODY: "weakref.WeakKeyDictionary[MagneticPoints, bool]" = weakref.WeakKeyDictionary()


def _one_per_body(pts: MagneticPoints) -> bool:
    """Whether no two of `pts` on the chain share a body (then sums per body are plain writes)."""
    known = _ONE_PER_BODY.get(pts)
    if known is None:
        on = pts.body[pts.body >= 0]
        known = _ONE_PER_BODY[pts] = bool(np.unique(on).size == on.size)
    return known


def _beyond_points(state: ChainState, pts: MagneticPoints, pos, mom, grad):
    """Per dof: sum over points beyond it of p g_p^T + m g_m^T (3, 3) and of g_p (3,), shapes (nv, ...)."""
    nbody = len(state.chain.layout.bodies)
    on_chain = pts.body >= 0
    outer = np.einsum("ni,nj->nij", pos, grad[:, :3]) + np.einsum("ni,nj->nij", mom, grad[:, 3:])
    per_body = np.zeros((nbody, 3, 3))
    force = np.zeros((nbody, 3))
    if _one_per_body(pts):  # a write into zeros is the sum np.add.at would make, at a tenth of its cost
        per_body[pts.body[on_chain]] = outer[on_chain]
        force[pts.body[on_chain]] = grad[on_chain, :3]
    else:
        np.add.at(per_body, pts.body[on_chain], outer[on_chain])
        np.add.at(force, pts.body[on_chain], grad[on_chain, :3])
    d = state.chain.dof_body
    return _rev_cumsum(per_body)[d], _rev_cumsum(force)[d]


def _points_gradient(state: ChainState, axes, anchors, terms) -> np.ndarray:
    out = np.zeros(len(axes))
    for pts, _, grad, _, pos, mom in terms:
        outer, force = _beyond_points(state, pts, pos, mom, grad)
        outer = outer - np.einsum("ji,jk->jik", anchors, force)  # D_j, about each joint's anchor
        # a_j . sum (r x g_p + m x g_m): the axial vector of D_j's antisymmetric part
        cross = np.stack([outer[:, 1, 2] - outer[:, 2, 1], outer[:, 2, 0] - outer[:, 0, 2],
                          outer[:, 0, 1] - outer[:, 1, 0]], axis=1)
        out += np.einsum("ji,ji->j", axes, cross)
    return out


def _points_hessian(state: ChainState, axes, anchors, terms, aa: np.ndarray) -> np.ndarray:
    n = len(axes)
    out = np.zeros((n, n))
    for pts, _, grad, hxx, pos, mom in terms:
        jac = _points_jacobian(state, pts, pos, mom, axes, anchors)
        out += jac.T @ (hxx @ jac)
        outer, force = _beyond_points(state, pts, pos, mom, grad)
        outer = outer - np.einsum("ji,jk->jik", anchors, force)
        trace = np.einsum("jii->j", outer)
        out += _symmetric_from_lower(np.einsum("ki,jil,jl->jk", axes, outer, axes) - trace[:, None] * aa)
    return out


@functools.lru_cache(maxsize=16)
def _lower_mask(n: int) -> np.ndarray:
    mask = np.tri(n, dtype=bool)
    mask.flags.writeable = False
    return mask


def _symmetric_from_lower(m: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose lower triangle (diagonal included) is `m`'s: ``tril(m) + tril(m, -1).T``."""
    return np.where(_lower_mask(len(m)), m, m.T)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (broadcast): np.cross's axis handling costs more than the products."""
    out = np.empty(a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _rev_cumsum(x: np.ndarray) -> np.ndarray:
    return x[::-1].cumsum(axis=0)[::-1]  # reversed views: the same sums as np.flip's, without its overhead


def _beyond(state: ChainState, b: np.ndarray):
    """Per-dof axes, anchors and the load sums beyond each joint."""
    c, d = state.chain, state.data
    ld = loads(state)
    jids = c.model.dof_jntid[c.hinge_dofs]
    axes = d.xaxis[jids]
    anchors = d.xanchor[jids]
    per_body = _cross(ld.moments, b) + _cross(ld.points, ld.forces)
    torque = _rev_cumsum(per_body)[c.dof_body]
    force = _rev_cumsum(ld.forces)[c.dof_body]
    torque = torque - _cross(anchors, force)  # moments about each joint's anchor
    return ld, axes, anchors, torque, force


def gradient(state: ChainState, q: np.ndarray, b: np.ndarray) -> np.ndarray:
    """dU/dq [N m], shape (nv_hinge,): minus the net generalized torque on each hinge."""
    set_hinges(state, q)
    _, axes, anchors, torque, _ = _beyond(state, b)
    out = state.chain.stiffness * q - np.einsum("ij,ij->i", axes, torque)
    terms = _point_terms(state, order=1)
    if terms:
        out += _points_gradient(state, axes, anchors, terms)
    return out


def hessian(state: ChainState, q: np.ndarray, b: np.ndarray, *, native: bool = False) -> np.ndarray:
    """d2U/dq2 [N m/rad], shape (nv_hinge, nv_hinge), symmetric: elastic + magnetic + gravity.

    By numpy (the reference), or with `native` in C (`native_hessian`: the same terms to rounding,
    20x faster) wherever its library loads, unless ``TENTACLE_SIM_NUMPY_HESSIAN=1`` or
    `state.external` is not a plain `DipoleSet` (the C code knows point dipoles only). The replay's
    stability check asks for C; the solvers keep numpy, whose rounding picks the side a symmetric
    saddle is left by (either rounding picks one of two mirror equilibria, but not always the same).
    """
    set_hinges(state, q)
    if native and type(state.external) is DipoleSet and native_hessian.available():
        return native_hessian.hessian(state, b)
    return _numpy_hessian(state, b)


def _numpy_hessian(state: ChainState, b: np.ndarray) -> np.ndarray:
    c = state.chain
    ld, axes, anchors, torque, force = _beyond(state, b)
    moment_sum = _rev_cumsum(ld.moments)[c.dof_body]
    cf = _rev_cumsum(np.einsum("bi,bj->bij", ld.points, ld.forces))[c.dof_body]
    cf = cf - np.einsum("ji,jk->jik", anchors, force)  # C_j = sum r_b f_b^T
    s = _rev_cumsum(np.einsum("bi,bi->b", ld.points, ld.forces))[c.dof_body]
    s = s - np.einsum("ji,ji->j", anchors, force)
    w = (-_cross(axes, torque) - np.einsum("ji,ji->j", axes, moment_sum)[:, None] * b[None, :]
         - np.einsum("jik,ji->jk", cf, axes))
    sigma = moment_sum @ b + s
    aa = axes @ axes.T
    h = _symmetric_from_lower(w @ axes.T + sigma[:, None] * aa)
    h.flat[::len(h) + 1] += c.stiffness  # the diagonal
    terms = _point_terms(state, order=2)
    if terms:
        h += _points_hessian(state, axes, anchors, terms, aa)
    return h

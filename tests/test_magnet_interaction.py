"""Magnet-magnet interaction and external dipoles in the chain: exact energy derivatives (finite
differences), the dynamics' wrench against the energy, the switch, and a cantilever bent only by a
second magnet against an independent planar-elastica energy minimization."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from tentacle_sim.statics.field_response import static_equilibrium
from tentacle_sim.chain.builder import build_chain
from tentacle_sim.design.reader import load_design, parse_design
from tentacle_sim.chain.energy import ChainState, energy, gradient, hessian
from tentacle_sim.magnetics.external import DipoleSet, ExternalMagnet, ExternalMagnets
from tentacle_sim.magnetics.sources import ConstantField
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.design.stiffness import resolve_stiffness

from helpers import DESIGNS, n52_moment

MU0 = 4e-7 * math.pi
EPM = DipoleSet(np.array([[0.012, 0.006, -0.05]]), np.array([[0.4, 0.8, -1.5]]))


def _two_segment(link_length=4e-3, interaction=True):
    d = resolve_stiffness(load_design(DESIGNS / "two_segment_unreinforced.toml"))
    return build_chain(dataclasses.replace(d, link_length=link_length, magnet_interaction=interaction))


def _extra(state_with, state_without, q, b):
    """Gradient and Hessian of the position-dependent terms alone (with minus without)."""
    return (gradient(state_with, q, b) - gradient(state_without, q, b),
            hessian(state_with, q, b) - hessian(state_without, q, b))


def _fd(state, q, b, eps=1e-6):
    eye = np.eye(q.size)
    g = np.array([(energy(state, q + eps * e, b) - energy(state, q - eps * e, b)) / (2 * eps) for e in eye])
    h = np.array([(gradient(state, q + eps * e, b) - gradient(state, q - eps * e, b)) / (2 * eps) for e in eye])
    return g, h


@pytest.mark.parametrize("case", ["interaction", "external", "both"])
def test_energy_gradient_and_hessian_of_the_new_terms_match_finite_differences(case):
    chain = _two_segment()
    with_terms = ChainState.create(chain, EPM if case != "interaction" else DipoleSet(np.zeros((0, 3)), np.zeros((0, 3))))
    if case == "external":
        with_terms.interacting = None
    without = ChainState.create(_two_segment(interaction=False))
    rng = np.random.default_rng(3)
    q = 0.3 * rng.standard_normal(chain.stiffness.size)
    b = np.array([0.01, 0.002, -0.003])
    g_extra, h_extra = _extra(with_terms, without, q, b)
    g_fd_with, h_fd_with = _fd(with_terms, q, b)
    g_fd_without, h_fd_without = _fd(without, q, b)
    g_fd, h_fd = g_fd_with - g_fd_without, h_fd_with - h_fd_without
    assert np.abs(g_extra).max() > 1e-7  # the terms are there (interaction alone: ~1e-5 N m)
    # central differences of energies ~1e-4 J carry ~1e-13 J round-off: the achievable match
    assert np.abs(g_extra - g_fd).max() < 1e-6 * np.abs(g_extra).max() + 1e-10
    assert np.abs(h_extra - h_fd).max() < 1e-6 * np.abs(h_extra).max() + 1e-10
    assert np.abs(h_extra - h_extra.T).max() < 1e-14 * np.abs(h_extra).max()


def _generalized(chain, data, wrench_source, t=0.0):
    """qfrc of the hinges from a force source's xfrc_applied."""
    data.xfrc_applied[:] = 0
    mujoco.mj_kinematics(chain.model, data)
    mujoco.mj_comPos(chain.model, data)
    wrench_source.apply(data, t)
    qfrc = np.zeros(chain.model.nv)
    for body in range(chain.model.nbody):
        f = data.xfrc_applied[body]
        if f.any():
            mujoco.mj_applyFT(chain.model, data, f[:3].copy(), f[3:].copy(), data.xipos[body].copy(), body, qfrc)
    return qfrc[chain.hinge_dofs]


@pytest.mark.parametrize("case", ["interaction", "external"])
def test_dynamics_wrench_is_minus_the_energy_gradient(case):
    """The callback's wrench on the bodies, as generalized forces, equals -dU/dq of the same terms."""
    chain = _two_segment(interaction=case == "interaction")
    rng = np.random.default_rng(5)
    q = 0.3 * rng.standard_normal(chain.stiffness.size)
    data = mujoco.MjData(chain.model)
    data.qpos[chain.hinge_qpos] = q
    zero = np.zeros(3)
    external = ExternalMagnets((ExternalMagnet("epm", np.array([0.0]), EPM.positions, EPM.moments),)) \
        if case == "external" else ExternalMagnets()
    qfrc = _generalized(chain, data, MagneticWrench(chain, ConstantField(zero), external))
    state = ChainState.create(chain, EPM if case == "external" else DipoleSet(np.zeros((0, 3)), np.zeros((0, 3))))
    reference = ChainState.create(_two_segment(interaction=False))
    g = gradient(state, q, zero) - gradient(reference, q, zero)
    assert np.abs(g).max() > 1e-7
    assert np.abs(qfrc + g).max() < 1e-9 * np.abs(g).max()


def test_the_switch_turns_the_interaction_off():
    on, off = _two_segment(), _two_segment(interaction=False)
    q = np.zeros(on.stiffness.size)
    b = np.zeros(3)
    u_on, u_off = energy(ChainState.create(on), q, b), energy(ChainState.create(off), q, b)
    # the straight tentacle: the magnets 20 mm apart on its axis; the base turns both moments alike
    m = n52_moment()
    ma, mb = (m * np.asarray(mm.direction) for mm in on.design.magnets)
    lower_minus_upper = np.array([0.0, 0.0, on.design.magnets[1].position - on.design.magnets[0].position])
    r = lower_minus_upper
    d = np.linalg.norm(r)
    u_pair = MU0 / (4 * math.pi * d**3) * (ma @ mb - 3 * (ma @ r / d) * (mb @ r / d))
    assert abs((u_on - u_off) - u_pair) < 1e-9 * abs(u_pair)


# ---- a cantilever bent only by a second magnet -------------------------------------------------

EI = 1.0e-6  # [N m^2]: a soft section, so the second magnet bends it visibly
LENGTH, MAG_LEN = 0.020, 3.2e-3  # [m]


def _cantilever_design(link_length):
    """20 mm rod; an N52 magnet flush with the clamp magnetized along x, another at the tip along the axis."""
    return parse_design({
        "tentacle": {"name": "bent_by_a_magnet", "link_length": link_length},
        "segment": [{"length": LENGTH, "diameter": 0.006, "stiffness": {"EI": EI, "GJ": EI}}],
        "magnet": [{"position": MAG_LEN / 2, "direction": [1.0, 0.0, 0.0], "grade": "N52"},
                   {"position": LENGTH - MAG_LEN / 2, "direction": [0.0, 0.0, 1.0], "grade": "N52"}],
    }, "test")


def _elastica_reference(n=400):
    """Planar discrete elastica in the world x-z plane (rod hanging along -z), energy minimized.

    Elastic part from s = MAG_LEN to LENGTH - MAG_LEN, n elements with a hinge of stiffness EI/h at
    each element's middle; the tip magnet rigid on the last element. The clamp magnet sits at
    (0, 0, -MAG_LEN/2) with moment m x. Returns (tip-magnet tilt [rad], its centre [m]).
    """
    m = n52_moment()
    elastic = LENGTH - 2 * MAG_LEN
    h = elastic / n
    k = EI / h
    pc, mc = np.array([0.0, -MAG_LEN / 2]), np.array([m, 0.0])  # (x, z)
    lengths = np.full(n + 1, h)  # straight pieces between hinges: half, full..., half + to magnet centre
    lengths[0] = h / 2
    lengths[-1] = h / 2 + MAG_LEN / 2
    start = np.array([0.0, -MAG_LEN])

    def pose(theta):  # theta[i]: angle of piece i+1 from -z towards +x (piece 0 is held at 0)
        angles = np.concatenate([[0.0], theta])
        tangents = np.stack([np.sin(angles), -np.cos(angles)], axis=1)
        return start + lengths @ tangents, tangents, angles

    def dipole_energy(p, mt):  # -mt . B_c(p - pc), the textbook planar form
        r = p - pc
        d = np.linalg.norm(r)
        return MU0 / (4 * math.pi * d**3) * (mt @ mc - 3 * (mt @ r) * (mc @ r) / d**2)

    def total(theta):
        p, t, angles = pose(theta)
        return 0.5 * k * np.sum(np.diff(angles) ** 2) + dipole_energy(p, m * t[-1])

    def grad(theta):
        p, t, angles = pose(theta)
        g = np.zeros(n)
        dq = np.diff(angles)
        g += k * dq
        g[:-1] -= k * dq[1:]
        mt = m * t[-1]
        r = p - pc
        d = np.linalg.norm(r)
        u = r / d
        b_c = MU0 / (4 * math.pi * d**3) * (3 * (mc @ u) * u - mc)  # the clamp magnet's field at p
        force = 3 * MU0 / (4 * math.pi * d**4) * ((mc @ u) * mt + (mt @ u) * mc + (mt @ mc) * u
                                                  - 5 * (mt @ u) * (mc @ u) * u)  # textbook dipole-dipole
        dudp, dudm = -force, -b_c
        normals = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # d tangent / d angle
        g += lengths[1:] * (normals[1:] @ dudp)
        g[-1] += m * normals[-1] @ dudm
        return g

    theta = np.zeros(n)  # Newton on the gradient, its Jacobian by central differences
    for _ in range(50):
        g = grad(theta)
        if np.abs(g).max() < 1e-14 * k:
            break
        jac = np.array([(grad(theta + e) - grad(theta - e)) / 2e-7 for e in 1e-7 * np.eye(n)])
        theta = theta - np.linalg.solve(0.5 * (jac + jac.T), g)
    assert np.abs(grad(theta)).max() < 1e-12 * k and np.linalg.eigvalsh(jac)[0] > 0  # a stable minimum
    p, t, angles = pose(theta)
    return angles[-1], p


def test_a_cantilever_bent_only_by_a_second_magnet_matches_a_planar_elastica():
    """Both discretizations converge as h^2: compare their Richardson extrapolations (h, h/2)."""
    (tilt_a, centre_a), (tilt_b, centre_b) = _elastica_reference(100), _elastica_reference(200)
    tilt_ref, centre_ref = (4 * tilt_b - tilt_a) / 3, (4 * centre_b - centre_a) / 3
    results = [static_equilibrium(build_chain(_cantilever_design(h), gravity=False), np.zeros(3))
               for h in (0.5e-3, 0.25e-3)]
    assert all(r.equilibrium.stable for r in results)
    tips = [r.magnets[-1] for r in results]
    tilt = (4 * tips[1].bend - tips[0].bend) / 3
    centre = (4 * tips[1].position[[0, 2]] - tips[0].position[[0, 2]]) / 3
    # the clamp magnet's force pushes the tip towards +x (it outweighs its torque, which turns it to -x)
    assert tilt_ref > math.radians(5) and centre_ref[0] > 1e-3
    assert abs(tilt - tilt_ref) < 1e-5 * tilt_ref
    assert np.abs(centre - centre_ref).max() < 1e-5 * centre_ref[0]
    assert abs(tips[1].position[1]) < 1e-12 and abs(tips[1].twist) < 1e-9
    # without the interaction nothing bends it
    off = static_equilibrium(build_chain(dataclasses.replace(_cantilever_design(0.5e-3), magnet_interaction=False),
                                         gravity=False), np.zeros(3))
    assert off.magnets[-1].bend < 1e-12

"""The chain against closed forms and independent reference solutions.

The reference problems and their answers are `tentacle_sim.testing.reference` (shared with
scripts/studies/core_accuracy.py and scripts/benchmarks/bench_link_count.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from tentacle_sim.statics.field_response import static_equilibrium
from tentacle_sim.chain.builder import build_chain
from tentacle_sim.chain.energy import ChainState, energy, gradient, hessian
from tentacle_sim.statics.equilibrium import solve_equilibrium
from tentacle_sim.testing.reference import (ECOFLEX, EI0, ELASTIC_LENGTH, GJ0, closed_form_angle,
                                            critical_field_closed_form, elastica_tip_angle, n52_moment,
                                            rod_tip_bend, tip_couple_field, tip_magnet_design)


def test_design_numbers_match_the_paper():
    # docs/conventions.md: E ~ 98.3 kPa, nu ~ 0.445, EI0 ~ 6.25e-6, GJ0 ~ 4.33e-6, |m| ~ 0.0298
    assert ECOFLEX.youngs_modulus == pytest.approx(98.3e3, rel=2e-3)
    assert ECOFLEX.poisson_ratio == pytest.approx(0.445, abs=1e-3)
    assert EI0 == pytest.approx(6.25e-6, rel=2e-3)
    assert GJ0 == pytest.approx(4.33e-6, rel=2e-3)
    assert n52_moment() == pytest.approx(0.0298, rel=2e-3)


@pytest.mark.parametrize("b", [0.005, 0.010, 0.020])
@pytest.mark.parametrize("phi_deg", [45.0, 90.0, 135.0])
def test_tip_magnet_bend_matches_closed_form(b, phi_deg):
    phi = math.radians(phi_deg)
    design = tip_magnet_design()
    # m = local x = world x; B in the world x-z plane at phi from m bends about world y
    field = tip_couple_field(b, phi, "bend")
    result = static_equilibrium(build_chain(design, gravity=False), field)
    expected = closed_form_angle(n52_moment(), b, phi, ELASTIC_LENGTH, EI0)
    assert result.equilibrium.stable
    assert result.magnets[0].bend == pytest.approx(expected, rel=5e-8)  # achieved: 5e-9 (solver tolerance)
    assert abs(result.magnets[0].twist) < 1e-6


@pytest.mark.parametrize("b", [0.005, 0.010])
@pytest.mark.parametrize("phi_deg", [60.0, 90.0, 120.0])
def test_tip_magnet_twist_matches_closed_form(b, phi_deg):
    phi = math.radians(phi_deg)
    design = tip_magnet_design()
    # B in the world x-y plane, normal to the tangent: a pure twist about the long axis
    field = tip_couple_field(b, phi, "twist")
    result = static_equilibrium(build_chain(design, gravity=False), field)
    expected = closed_form_angle(n52_moment(), b, phi, ELASTIC_LENGTH, GJ0)
    assert result.equilibrium.stable
    assert abs(result.magnets[0].twist) == pytest.approx(expected, rel=5e-8)  # achieved: 4e-9
    assert result.magnets[0].bend < 1e-6


@pytest.mark.parametrize("phi_deg", [30.0, 90.0, 150.0])
@pytest.mark.parametrize("lam", [1.0, 5.0, 10.0])
def test_hard_magnetic_elastica_tip_angle(phi_deg, lam):
    phi = math.radians(phi_deg)
    reference = elastica_tip_angle(lam, phi)
    # achieved: 7e-5 at 0.5 mm links (second-order discretization error; solve_bvp to 1e-8)
    assert rod_tip_bend(lam, phi, 0.5e-3) == pytest.approx(reference, rel=3e-4)


def test_hard_magnetic_elastica_converges_with_link_length():
    phi, lam = math.radians(90.0), 10.0
    reference = elastica_tip_angle(lam, phi)
    h = np.array([2e-3, 1e-3, 0.5e-3, 0.25e-3])
    errors = np.array([abs(rod_tip_bend(lam, phi, hk) - reference) for hk in h])
    rate = np.polyfit(np.log(h), np.log(errors), 1)[0]
    assert np.all(np.diff(errors) < 0)
    assert rate > 1.5  # midpoint lumping is second order


@pytest.fixture
def two_segment_state():
    from tentacle_sim.design.reader import load_design
    from helpers import DESIGNS

    return ChainState.create(build_chain(load_design(DESIGNS / "two_segment_unreinforced.toml")))


def test_gradient_and_hessian_against_finite_differences(two_segment_state):
    state = two_segment_state
    rng = np.random.default_rng(3)
    q = 0.2 * rng.standard_normal(state.chain.stiffness.size)
    b = np.array([0.015, -0.004, 0.008])
    eps = 1e-6
    g = gradient(state, q, b)
    eye = np.eye(q.size)
    g_fd = np.array([(energy(state, q + eps * e, b) - energy(state, q - eps * e, b)) / (2 * eps) for e in eye])
    assert np.abs(g - g_fd).max() < 1e-7 * np.abs(g).max()
    h = hessian(state, q, b)
    h_fd = np.array([(gradient(state, q + eps * e, b) - gradient(state, q - eps * e, b)) / (2 * eps) for e in eye])
    assert np.abs(h - h_fd).max() < 1e-6 * np.abs(h).max()
    assert np.allclose(h, h.T)


def test_anti_aligned_tip_magnet_loses_stability_at_the_closed_form_field():
    # m along +x, B along -x: straight is an equilibrium; it is stable while m B l / GJ < 1
    # (twist is softer than bend), exactly, for any number of links in series.
    chain = build_chain(tip_magnet_design(), gravity=False)
    state = ChainState.create(chain)
    b_crit = critical_field_closed_form()
    q0 = np.zeros(chain.stiffness.size)
    below = np.linalg.eigvalsh(hessian(state, q0, np.array([-0.99 * b_crit, 0, 0])))[0]
    above = np.linalg.eigvalsh(hessian(state, q0, np.array([-1.01 * b_crit, 0, 0])))[0]
    assert below > 0 > above
    # from the exact saddle (zero gradient) the solver must leave and report a stable twisted state
    eq = solve_equilibrium(state, np.array([-1.2 * b_crit, 0, 0]), q0)
    assert eq.stable and eq.min_eigenvalue > 0
    assert eq.energy < energy(state, q0, np.array([-1.2 * b_crit, 0, 0]))
    twist = eq.q[2::3].sum()
    closed = brentq(lambda t: t - n52_moment() * 1.2 * b_crit * math.sin(t) * ELASTIC_LENGTH / GJ0, 0.1, math.pi)
    assert abs(twist) == pytest.approx(closed, rel=1e-10)  # achieved: 5e-13 (a series of twist hinges is exact)


def test_dynamics_settle_to_the_static_equilibrium():
    from tentacle_sim.design.reader import load_design
    from tentacle_sim.magnetics.sources import ConstantField, FieldError, PerturbedField
    from tentacle_sim.chain.wrench import MagneticWrench
    from tentacle_sim.chain.metrics import magnet_poses
    from tentacle_sim.chain.simulator import Simulator
    from helpers import DESIGNS
    import mujoco

    design = load_design(DESIGNS / "two_segment_unreinforced.toml")
    chain = build_chain(design, timestep=2e-3)
    error = FieldError(0.02, seed=1)
    sim = Simulator(chain, [MagneticWrench(chain, PerturbedField(ConstantField([0.02, 0, 0]), error))])
    sim.run_until(1.5)
    mujoco.mj_kinematics(chain.model, sim.data)
    dynamic = magnet_poses(chain, sim.data)
    static = static_equilibrium(chain, [0.02, 0, 0], error=error).magnets
    for d, s in zip(dynamic, static):
        assert d.bend == pytest.approx(s.bend, abs=math.radians(0.2))
        assert d.twist == pytest.approx(s.twist, abs=math.radians(0.2))


def test_critical_field_of_the_anti_aligned_tip_magnet_is_the_closed_form():
    from tentacle_sim.statics.field_response import critical_field

    b_crit = critical_field_closed_form()
    found, table = critical_field(build_chain(tip_magnet_design(), gravity=False), [-1.0, 0.0, 0.0],
                                  2 * b_crit)
    assert found == pytest.approx(b_crit, rel=2e-6)  # bisection to 1e-6 of 2 b_crit: achieved 8e-7
    assert table[0][1] > 0  # stable at zero field


def test_mjcf_written_out_compiles_to_the_same_model(tmp_path):
    import mujoco
    import subprocess
    import sys

    path = tmp_path / "chain.xml"
    proc = subprocess.run([sys.executable, "-m", "tentacle_sim.cli", "static", "--mjcf", str(path), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode in (0, 1), proc.stderr
    model = mujoco.MjModel.from_xml_path(str(path))
    from tentacle_sim.design.reader import load_design
    from helpers import DESIGNS

    reference = build_chain(load_design(DESIGNS / "two_segment_unreinforced.toml")).model
    assert (model.nbody, model.nv) == (reference.nbody, reference.nv)
    assert np.allclose(model.jnt_stiffness, reference.jnt_stiffness)
    assert np.allclose(model.body_mass, reference.body_mass)


def _two_segment_with_first_magnet_at(position, **tentacle):
    import copy
    import tomllib

    from helpers import DESIGNS
    from tentacle_sim.design.reader import parse_design

    table = tomllib.loads((DESIGNS / "two_segment_unreinforced.toml").read_text())
    table = copy.deepcopy(table)
    table["magnet"][0]["position"] = position
    table["tentacle"].update(tentacle)
    return parse_design(table, "two_segment_clamp_magnet.toml")


def _axis_point(design, arc):
    import mujoco

    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, design.base_quaternion)
    return design.base_position + arc * rot.reshape(3, 3)[:, 2]


TILTED_BASE = {"base_euler_deg": [170.0, 10.0, 30.0], "base_position": [0.01, 0.02, 0.03]}


@pytest.mark.parametrize("field", [[0.01, 0.005, -0.004], [0.02, 0.0, 0.0], [0.0, 0.015, 0.0]])
def test_a_magnet_flush_with_the_clamp_is_part_of_the_clamp(field):
    from tentacle_sim.chain.builder import CLAMP

    half = 0.0016  # the magnet is 3.2 mm long: centred at 1.6 mm it starts at the clamp
    flush = _two_segment_with_first_magnet_at(half, **TILTED_BASE)
    chain = build_chain(flush)
    assert chain.layout.magnet_bodies[0] == CLAMP and chain.layout.magnet_bodies[1] >= 0
    assert chain.magnet_body_ids[0] == chain.model.body("clamp").id
    assert chain.model.site_bodyid[chain.model.site("magnet_1").id] == chain.model.body("clamp").id
    result = static_equilibrium(chain, np.array(field))
    clamp_magnet = result.magnets[0]
    assert (clamp_magnet.name, clamp_magnet.bend, clamp_magnet.twist) == ("magnet_1", 0.0, 0.0)
    assert np.allclose(clamp_magnet.position, _axis_point(flush, half), atol=1e-12)
    # the other magnet's numbers are the limit of the same design with the first magnet just inside
    inside = [static_equilibrium(_two_segment_with_first_magnet_at(half + gap, **TILTED_BASE), np.array(field))
              for gap in (1e-6, 1e-5)]
    assert all(r.equilibrium.stable for r in (result, *inside))
    near, far = (r.magnets[1] for r in inside)
    other = result.magnets[1]
    assert abs(other.bend) > math.radians(5.0)  # it does bend: the comparison means something
    assert other.bend == pytest.approx(near.bend, abs=math.radians(0.01))
    assert other.twist == pytest.approx(near.twist, abs=math.radians(0.01))
    assert np.linalg.norm(other.position - near.position) < 5e-6
    assert abs(other.bend - near.bend) < 0.2 * abs(other.bend - far.bend)  # converges as the gap closes
    assert np.allclose(other.moment, near.moment, rtol=0, atol=1e-3 * np.linalg.norm(near.moment))


def test_a_clamp_magnet_adds_no_torque_and_rides_on_the_insertion_carriage():
    import mujoco

    from tentacle_sim.magnetics.sources import ConstantField
    from tentacle_sim.chain.wrench import MagneticWrench
    from tentacle_sim.chain.metrics import magnet_poses
    from tentacle_sim.chain.simulator import Simulator

    design = _two_segment_with_first_magnet_at(0.0016)
    chain = build_chain(design, insertion=True, timestep=2e-3)
    root = chain.model.body("carriage").id
    assert chain.root_body_id == root and chain.magnet_body_ids[0] == root
    wrench = MagneticWrench(chain, ConstantField([0.02, 0.0, 0.0]))
    assert root not in wrench.body_ids and len(wrench.body_ids) == 1  # only magnet_2's body has a moment
    assert np.allclose(chain.moments_local.sum(axis=0),
                       design.magnets[1].remanence / (4e-7 * math.pi) * design.magnets[1].volume
                       * design.magnets[1].direction)
    sim = Simulator(chain, [wrench])
    pushed = design.base_position + np.array([0.0, 0.0, -0.005])
    sim.data.mocap_pos[chain.carriage_mocap] = pushed
    sim.run_until(0.1)
    mujoco.mj_kinematics(chain.model, sim.data)
    pose = magnet_poses(chain, sim.data)[0]
    assert (pose.bend, pose.twist) == (0.0, 0.0)
    assert np.allclose(pose.position, pushed + _axis_point(design, 0.0016) - design.base_position, atol=1e-12)
    assert np.allclose(pose.position, sim.data.site("magnet_1").xpos, atol=1e-12)
    assert np.allclose(chain.magnet_offsets()[0], [0.0, 0.0, 0.0016])

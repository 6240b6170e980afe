"""Fewer twist hinges (`links_per_twist`): the closed forms still hold, and bad input is refused.

Speed is measured by scripts/benchmarks/bench_link_count.py (docs/performance.md), never here.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from helpers import n52_moment, tip_magnet_design
from test_core_physics import EI0, ELASTIC_LENGTH, GJ0, closed_form_angle, elastica_tip_angle, rod_tip_bend
from tentacle_sim.statics.field_response import static_equilibrium
from tentacle_sim.chain.builder import MAX_LINKS_PER_TWIST, build_chain, chain_layout, twist_hinges
from tentacle_sim.errors import InputError
from tentacle_sim.magnetics.sources import ConstantField
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.chain.metrics import magnet_poses
from tentacle_sim.chain.simulator import Simulator

TIMESTEP = 5e-3  # [s], the shipped scenarios' step


def _twist_joints(chain):
    names = [mujoco.mj_id2name(chain.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(chain.model.njnt)]
    return [(j, n) for j, n in enumerate(names) if n.endswith("_twist")]


@pytest.mark.parametrize("links_per_twist", [1, 3, 4, 7, MAX_LINKS_PER_TWIST])
def test_twist_compliance_between_clamp_and_magnet_is_exact(links_per_twist):
    links = 20  # the 16.4 mm clamp-to-magnet stretch in 20 links, 0.4 mm beyond the magnet in 1
    chain = build_chain(tip_magnet_design(link_length=ELASTIC_LENGTH / links), gravity=False,
                        links_per_twist=links_per_twist)
    magnet_body = chain.layout.magnet_bodies[0]
    assert magnet_body == links - 1
    joints = _twist_joints(chain)
    body_of = {f"link_{i}_twist": i for i in range(len(chain.layout.bodies))}
    before = [chain.model.jnt_stiffness[j] for j, n in joints if body_of[n] <= magnet_body]
    beyond = [chain.model.jnt_stiffness[j] for j, n in joints if body_of[n] > magnet_body]
    assert len(before) == math.ceil(links / links_per_twist) and len(beyond) == 1
    assert sum(1.0 / k for k in before) == pytest.approx(ELASTIC_LENGTH / GJ0, rel=1e-12)
    assert sum(1.0 / k for k in beyond) == pytest.approx(0.0004 / GJ0, rel=1e-12)
    # bending hinges untouched: two per link, k = EI / h
    assert chain.model.nv == 2 * len(chain.layout.bodies) + len(before) + len(beyond)
    # damping stays stiffness-proportional with the design's damping time
    for j, _ in joints:
        assert chain.model.dof_damping[chain.model.jnt_dofadr[j]] == pytest.approx(
            chain.design.damping_time * chain.model.jnt_stiffness[j], rel=1e-12)


def test_twist_hinges_keep_the_middle_link_of_each_group_and_stop_at_magnets():
    layout = chain_layout(tip_magnet_design(link_length=ELASTIC_LENGTH / 10))  # 10 links + 1 beyond the magnet
    assert sorted(twist_hinges(layout, 4)) == [2, 6, 9, 10]  # groups [0-3] [4-7] [8, 9 = magnet] [10]
    assert sorted(twist_hinges(layout, 1)) == list(range(11))


def _settled_pose(links, links_per_twist, field, seconds=0.6):
    chain = build_chain(tip_magnet_design(link_length=ELASTIC_LENGTH / links), timestep=TIMESTEP,
                        gravity=False, links_per_twist=links_per_twist)
    sim = Simulator(chain, [MagneticWrench(chain, ConstantField(field))])
    sim.run_until(seconds)
    mujoco.mj_kinematics(chain.model, sim.data)
    return magnet_poses(chain, sim.data)[0]


@pytest.mark.parametrize("links, links_per_twist", [(16, 4), (80, 4), (80, MAX_LINKS_PER_TWIST)])
def test_dynamic_tip_couple_settles_on_the_closed_forms_at_the_5ms_step(links, links_per_twist):
    b, phi = 0.010, math.radians(90.0)
    bend = _settled_pose(links, links_per_twist, b * np.array([math.cos(phi), 0.0, math.sin(phi)]))
    twist = _settled_pose(links, links_per_twist, b * np.array([math.cos(phi), math.sin(phi), 0.0]))
    # achieved (bench_link_count.py): 2e-13 bend, 1e-15 twist after 0.6 s
    assert bend.bend == pytest.approx(closed_form_angle(n52_moment(), b, phi, ELASTIC_LENGTH, EI0), rel=1e-9)
    assert abs(twist.twist) == pytest.approx(closed_form_angle(n52_moment(), b, phi, ELASTIC_LENGTH, GJ0), rel=1e-9)
    assert abs(bend.twist) < 1e-9 and twist.bend < 1e-9


def test_hard_magnetic_elastica_with_lumped_twist(monkeypatch):
    # the distributed load (planar) needs no twist: lumping it leaves the elastica's error unchanged
    import tentacle_sim.chain.builder as builder
    import test_core_physics

    lam, phi = 5.0, math.radians(90.0)
    reference = elastica_tip_angle(lam, phi)
    full = rod_tip_bend(lam, phi, 0.5e-3)
    lumped_build = lambda design, **kw: builder.build_chain(design, links_per_twist=8, **kw)  # noqa: E731
    monkeypatch.setattr(test_core_physics, "build_chain", lumped_build)
    lumped = rod_tip_bend(lam, phi, 0.5e-3)
    assert lumped == pytest.approx(reference, rel=3e-4)  # achieved: 5e-5 (discretization, as the full chain)
    assert lumped == pytest.approx(full, rel=1e-9)


@pytest.mark.slow
def test_lumped_twist_3d_pose_within_the_full_chains_discretization_error():
    # a field that bends and twists: the twist's position along the bent chain now matters; against a
    # 320-link reference the lumped chain must do about as well as the full chain at the same links
    field = 0.015 * np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0)

    def pose(links, links_per_twist=1):
        chain = build_chain(tip_magnet_design(link_length=ELASTIC_LENGTH / links), gravity=False,
                            links_per_twist=links_per_twist)
        m = static_equilibrium(chain, field).magnets[0]
        return np.array([m.bend, m.twist])

    reference = pose(320)
    for links in (10, 40):
        full = np.abs(pose(links) - reference).max()
        for k in (4, MAX_LINKS_PER_TWIST):
            lumped = np.abs(pose(links, k) - reference).max()
            assert lumped < 1.1 * full  # measured: see docs/performance.md


@pytest.mark.parametrize("value", [0, -3, 1.5, True, "4", MAX_LINKS_PER_TWIST + 1])
def test_build_chain_refuses_a_bad_links_per_twist(value):
    with pytest.raises(ValueError, match="links_per_twist"):
        build_chain(tip_magnet_design(), links_per_twist=value)


SCENARIO = """
[scenario]
design = "{design}"
[simulation]
duration = 0.01
timestep = 5e-3
{line}
"""


def _scenario(tmp_path, line):
    from helpers import DESIGNS
    from tentacle_sim.scenario.reader import load_scenario

    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(design=(DESIGNS / "single_segment_20mm.toml").as_posix(), line=line))
    return path, load_scenario


@pytest.mark.parametrize("value, found", [("0", "0"), ("1.5", "1.5"), ('"4"', "4"), ("true", "True"),
                                          (str(MAX_LINKS_PER_TWIST + 1), str(MAX_LINKS_PER_TWIST + 1))])
def test_scenario_refuses_a_bad_links_per_twist(tmp_path, value, found):
    path, load = _scenario(tmp_path, f"links_per_twist = {value}")
    with pytest.raises(InputError) as err:
        load(path)
    message = str(err.value)
    assert "simulation.links_per_twist" in message and str(path) in message and found in message
    assert "integer" in message


def test_scenario_links_per_twist_reaches_the_chain(tmp_path):
    from tentacle_sim.runs.replay import build_scenario_chain

    path, load = _scenario(tmp_path, "links_per_twist = 4")
    scenario = load(path)
    assert scenario.simulation.links_per_twist == 4
    chain = build_scenario_chain(scenario)
    full = build_scenario_chain(load(_scenario(tmp_path, "")[0]))
    assert full.links_per_twist == 1 and chain.links_per_twist == 4
    nbody = len(chain.layout.bodies)
    assert full.model.nv == 3 * nbody
    assert chain.model.nv == 2 * nbody + len(twist_hinges(chain.layout, 4)) < full.model.nv
    # the MJCF written out keeps the lumping
    assert mujoco.MjModel.from_xml_string(chain.to_xml()).nv == chain.model.nv

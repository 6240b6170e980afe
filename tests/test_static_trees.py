"""A long chain for the quasi-static solvers is built in several kinematic trees (each after the
first hanging from a mocap base at the frame it continues): the same kinematics and equilibria as
the one serial tree, bit for bit, at a fraction of MuJoCo's compile; never stepped."""

import mujoco
import numpy as np
import pytest

from tentacle_sim.chain import model_cache
from tentacle_sim.chain.builder import (MIN_STATIC_SPLIT, STATIC_TREE_BODIES, build_chain, build_static_chain,
                                        forward_kinematics, static_trees, tree_starts)
from tentacle_sim.chain.insertion import place_carriage
from tentacle_sim.chain.simulator import Simulator
from tentacle_sim.design.reader import load_design
from tentacle_sim.shipped import shipped_model
from tentacle_sim.statics.field_response import critical_field, static_equilibrium
from tentacle_sim.testing.reference import ELASTIC_LENGTH, tip_magnet_design

LONG = ELASTIC_LENGTH / 160  # 164 bodies: 5 trees


@pytest.fixture(autouse=True)
def no_model_files(monkeypatch):
    monkeypatch.setenv(model_cache.MODEL_CACHE_ENV, "off")  # every chain here is compiled


def test_tree_starts_cut_the_chain_into_near_equal_pieces():
    assert tree_starts(164, 1) == []
    assert tree_starts(164, 5) == [33, 66, 98, 131]
    assert tree_starts(3, 10) == [1, 2]  # at most one body a tree
    for n, k in ((100, 3), (61, 2), (400, 10)):
        edges = [0, *tree_starts(n, k), n]
        sizes = np.diff(edges)
        assert len(sizes) == k and sizes.max() - sizes.min() <= 1
    for bad in (0, -1, 2.5, True, "2"):
        with pytest.raises(ValueError, match="kinematic_trees"):
            tree_starts(10, bad)


def test_a_chain_is_split_only_from_min_static_split_bodies_on():
    assert (MIN_STATIC_SPLIT, STATIC_TREE_BODIES) == (60, 40)  # the documented rule the numbers below follow
    assert [static_trees(n) for n in (1, 59, 60, 80, 81, 164, 400)] == [1, 1, 2, 2, 3, 5, 10]


def _pair(design, **kw):
    return build_chain(design, **kw), build_chain(design, kinematic_trees=5, **kw)


@pytest.mark.parametrize("insertion", [False, True])
def test_the_kinematics_are_those_of_the_serial_chain_bit_for_bit(insertion):
    serial, split = _pair(tip_magnet_design(link_length=LONG), insertion=insertion)
    assert len(serial.layout.bodies) == 164
    assert len(split.tree_bases) == 4 and len(serial.tree_bases) == 0
    assert split.model.nv == serial.model.nv and split.model.nmocap == serial.model.nmocap + 4
    ds, dp = mujoco.MjData(serial.model), mujoco.MjData(split.model)
    rng = np.random.default_rng(3)
    for k in range(10):
        q = rng.normal(0.0, 0.4, len(serial.hinge_qpos))
        for chain, d in ((serial, ds), (split, dp)):
            if insertion:  # the carriage part of the way out
                place_carriage(chain, d, 0.006 + 0.001 * k)
            d.qpos[chain.hinge_qpos] = q
            forward_kinematics(chain, d)
        for field in ("xpos", "xmat", "xipos", "xquat"):
            np.testing.assert_array_equal(getattr(dp, field)[split.body_ids], getattr(ds, field)[serial.body_ids])
        for field in ("xaxis", "xanchor"):  # hinges come in the same order in both
            np.testing.assert_array_equal(getattr(dp, field), getattr(ds, field))
        np.testing.assert_array_equal(dp.site("tip").xpos, ds.site("tip").xpos)


def test_equilibria_with_gravity_and_the_interaction_are_the_serial_chains():
    design = load_design(shipped_model("designs", "bronchial_80x2"))  # two magnets, interaction on
    serial, split = _pair(design)
    assert len(split.tree_bases) >= 1
    for field in ([0.0, 0.004, 0.006], [0.01, 0.0, -0.002]):
        a = static_equilibrium(serial, np.array(field))
        b = static_equilibrium(split, np.array(field))
        np.testing.assert_array_equal(b.equilibrium.q, a.equilibrium.q)
        assert b.equilibrium.stable == a.equilibrium.stable
        np.testing.assert_array_equal(b.tip, a.tip)


def test_the_critical_field_is_the_serial_chains():
    serial, split = _pair(tip_magnet_design(link_length=LONG), gravity=False)
    against = np.array([-1.0, 0.0, 0.0])  # against the moment: the straight branch buckles
    a = critical_field(serial, against, 0.02, samples=9)
    assert a[0] is not None and critical_field(split, against, 0.02, samples=9) == a


def test_the_static_builder_splits_long_chains_and_leaves_short_ones():
    assert len(build_static_chain(tip_magnet_design(link_length=LONG)).tree_bases) == 4
    assert len(build_static_chain(tip_magnet_design(link_length=1e-3)).tree_bases) == 0  # 16 bodies


def test_a_split_chain_cannot_be_stepped_and_exports_the_serial_model():
    design = tip_magnet_design(link_length=LONG)
    split = build_chain(design, kinematic_trees=5)
    with pytest.raises(ValueError, match="kinematic trees"):
        Simulator(split)
    assert split.to_xml() == build_chain(design).to_xml()
    assert "tree1_base" not in split.to_xml()


def test_the_model_cache_keeps_split_and_serial_models_apart(tmp_path, monkeypatch):
    monkeypatch.setenv(model_cache.MODEL_CACHE_ENV, str(tmp_path))
    design = tip_magnet_design(link_length=LONG)
    serial, split = _pair(design)
    assert len(list(tmp_path.glob("*.mjb"))) == 2
    assert len(build_chain(design, kinematic_trees=5).tree_bases) == 4  # from its file
    assert build_chain(design).model.nmocap == serial.model.nmocap

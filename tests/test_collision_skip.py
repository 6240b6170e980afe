"""A scenario whose chain cannot touch anything steps without MuJoCo's collision detection
(`chain.collision.skip_collision_detection`): the same bits as with it, on both engines; a chain
that can collide keeps it."""

from unittest import mock

import mujoco
import numpy as np
import pytest

from tentacle_sim.chain.collision import cannot_collide
from tentacle_sim.runs import replay
from tentacle_sim.scenario.reader import load_scenario
from tentacle_sim.shipped import SCENARIOS_DIR

CONTACT_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
SHIPPED = sorted(p.stem for p in SCENARIOS_DIR.glob("*.toml"))


def _replay_both_ways(path, native):
    with_skip = replay.run_replay(load_scenario(path), native=native)
    with mock.patch.object(replay, "skip_collision_detection", lambda model: False):
        without = replay.run_replay(load_scenario(path), native=native)
    return with_skip, without


@pytest.mark.parametrize("name", SHIPPED)
def test_collision_detection_is_off_exactly_where_nothing_can_collide(name):
    scenario = load_scenario(SCENARIOS_DIR / f"{name}.toml")
    model = replay.build_scenario_chain(scenario, native=True).model
    assert bool(model.opt.disableflags & CONTACT_OFF) == cannot_collide(model)
    if scenario.obstacles:  # the shipped obstacles are there to be touched
        assert not model.opt.disableflags & CONTACT_OFF


@pytest.mark.parametrize("name", SHIPPED)
def test_the_metrics_are_the_same_bits_without_collision_detection(name):
    a, b = _replay_both_ways(SCENARIOS_DIR / f"{name}.toml", native=None)
    assert a.engine == b.engine and a.metrics.keys() == b.metrics.keys()
    np.testing.assert_array_equal(a.times, b.times)
    for key in a.metrics:
        np.testing.assert_array_equal(a.metrics[key], b.metrics[key], err_msg=key)


@pytest.mark.parametrize("name", ["fig7_unreinforced", "rotating_field", "epm_pull_and_steer"])
def test_the_numpy_engine_too(name):
    a, b = _replay_both_ways(SCENARIOS_DIR / f"{name}.toml", native=False)
    assert a.engine == "numpy"
    for key in a.metrics:
        np.testing.assert_array_equal(a.metrics[key], b.metrics[key], err_msg=key)


def test_a_chain_that_can_collide_keeps_its_collision_detection():
    scenario = load_scenario(SCENARIOS_DIR / "insertion.toml")
    model = replay.build_scenario_chain(scenario).model
    assert not cannot_collide(model) and not model.opt.disableflags & CONTACT_OFF

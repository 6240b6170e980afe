"""Time stepping: force sources, divergence handling, and warning-free shipped models."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from helpers import DESIGNS, n52_moment, tip_magnet_design
from tentacle_sim.chain.builder import build_chain
from tentacle_sim.design.reader import load_design
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.magnetics.sources import ConstantField
from tentacle_sim.chain.wrench import MagneticWrench, dipole_force, dipole_torque
from tentacle_sim.recorders import McapRecorder
from tentacle_sim.recorders.readback import read_mcap
from tentacle_sim.runs.replay import run_replay
from tentacle_sim.scenario.reader import load_scenario
from tentacle_sim.chain.simulator import Simulator

ROOT = DESIGNS.parents[1]


def test_dipole_torque_and_force_closed_forms():
    rng = np.random.default_rng(0)
    m, b = rng.standard_normal((5, 3)), rng.standard_normal(3)
    assert np.allclose(dipole_torque(m, b), np.cross(m, b))
    grad = rng.standard_normal((3, 3))  # dB_i/dx_j
    # F = grad(m . B): finite differences of the energy m . B(x) with B(x) = B + grad x
    eps = 1e-6
    for mi, fi in zip(m, dipole_force(m, grad)):
        fd = [(mi @ (b + grad @ (eps * e)) - mi @ (b - grad @ (eps * e))) / (2 * eps) for e in np.eye(3)]
        assert np.allclose(fi, fd)


def test_wrench_on_the_magnet_body_is_m_cross_b():
    chain = build_chain(tip_magnet_design(), gravity=False)
    sim = Simulator(chain, [MagneticWrench(chain, ConstantField([0.0, 0.01, 0.0]))])
    data = sim.data
    mujoco.mj_kinematics(chain.model, data)
    sim.force_sources[0].apply(data, 0.0)
    body = chain.magnet_body_ids[0]
    # m along world +x at rest, B along +y: tau = |m| B z
    assert np.allclose(data.xfrc_applied[body, 3:], [0.0, 0.0, n52_moment() * 0.01], rtol=1e-9)
    assert np.count_nonzero(data.xfrc_applied) == 1


def test_non_finite_state_raises_with_time_and_joint():
    chain = build_chain(tip_magnet_design())
    sim = Simulator(chain)
    sim.step(3)
    sim.data.qvel[4] = math.nan
    with pytest.raises(SimulationDiverged, match=r"t = .* s .*link_1"):
        sim.step()


class NanAfter:
    """A field that becomes NaN at t = 0.5 s (a broken upstream source)."""

    def field(self, t):
        return np.array([0.01, 0.0, 0.0]) if t < 0.5 else np.array([math.nan, 0.0, 0.0])

    def gradient(self, t):
        return np.zeros((3, 3))


def test_divergent_replay_stops_cleanly_and_keeps_the_recording(tmp_path):
    scenario = load_scenario(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml")
    scenario = dataclasses.replace(scenario, field=NanAfter())
    path = tmp_path / "diverged.mcap"
    result = run_replay(scenario, [McapRecorder(str(path))])
    assert result.diverged is not None and "non-finite" in result.diverged
    assert not result.passed
    n = len(read_mcap(path).topics["/metrics"])
    assert n == len(result.times) and 0 < n < 76


@pytest.mark.parametrize("path", sorted(DESIGNS.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_designs_compile_and_step_without_warnings(path):
    chain = build_chain(load_design(path), timestep=5e-3)
    sim = Simulator(chain, [MagneticWrench(chain, ConstantField([0.02, 0.0, 0.0]))])
    sim.run_until(0.5)
    assert all(w.number == 0 for w in sim.data.warning), [w.number for w in sim.data.warning]
    assert chain.to_xml().startswith("<mujoco")

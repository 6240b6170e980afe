"""The introducer's vectorized plan: the scalar hook's numbers, and its crossings in closed form."""

from __future__ import annotations

import mujoco
import numpy as np

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.chain.insertion import InsertionSchedule, Introducer, hinge_arcs, place_carriage
from tentacle_sim.design.reader import load_design
from test_replay import ROOT


def _introducer(times=(0.0, 4.0), lengths=(0.004, 0.040)):
    design = load_design(ROOT / "models" / "designs" / "two_segment_unreinforced.toml")
    chain = build_chain(design, timestep=5e-3, insertion=True)
    return chain, Introducer(chain, InsertionSchedule(np.array(times), np.array(lengths)))


def test_vectorized_carriage_and_lengths_are_the_scalar_ones_exactly():
    chain, intro = _introducer(times=(0.0, 1.0, 2.5), lengths=(0.004, 0.03, 0.012))
    t = np.linspace(-0.5, 3.0, 701)
    exposed = intro.exposed_lengths(t)
    assert np.array_equal(exposed, [intro.schedule.exposed_length(float(x)) for x in t])
    pos, quat = intro.carriage_poses(exposed)
    d = mujoco.MjData(chain.model)
    for e, p, q in zip(exposed, pos, quat):
        place_carriage(chain, d, float(e))
        assert np.array_equal(d.mocap_pos[chain.carriage_mocap], p)
        assert np.array_equal(d.mocap_quat[chain.carriage_mocap], q)


def test_crossings_are_the_steps_where_the_hook_writes_the_model():
    chain, intro = _introducer()
    t = np.arange(1000) * 5e-3
    exposed = intro.exposed_lengths(t)
    writes = []
    for k, e in enumerate(exposed):  # the per-step hook: record when it changes the model
        before = (chain.model.jnt_stiffness.copy(), chain.model.geom_contype.copy())
        intro.follow(float(e))
        if k and not (np.array_equal(before[0], chain.model.jnt_stiffness)
                      and np.array_equal(before[1], chain.model.geom_contype)):
            writes.append(k)
    assert intro.crossings(exposed).tolist() == writes


def test_each_hinge_is_released_when_the_schedule_brings_its_joint_to_the_exit():
    """Closed form: exposed(t) = e0 + r t, so the hinge at arc a leaves at t = (L - a - e0) / r."""
    chain, intro = _introducer()
    dt, e0, rate = 5e-3, 0.004, 0.036 / 4.0
    t = np.arange(801) * dt
    exposed = intro.exposed_lengths(t)
    length = chain.design.total_length
    arcs = hinge_arcs(chain)
    inside = arcs[None, :] + (exposed[:, None] - length) < 0.0
    released = np.argmax(~inside, axis=0)  # first step each hinge is out
    leaving = (length - arcs - e0) / rate
    out = leaving > 0
    # the first step whose start time is at or after the closed-form time (one step for rounding)
    assert np.all(np.abs(released[out] - np.ceil(leaving[out] / dt - 1e-9)) <= 1)
    assert set(released[out].tolist()) <= set(intro.crossings(exposed).tolist())

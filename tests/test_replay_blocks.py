"""The native replay steps in blocks (`mujoco.rollout`): the same bits as one mj_step at a time,
the numpy path's metrics to rounding, and the introducer without Python per step."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from tentacle_sim.runs.blocks import field_sequence, replay_inputs, step_times
from tentacle_sim.runs.replay import build_scenario_chain, run_replay
from tentacle_sim.scenario.reader import load_scenario
from test_replay import ROOT, SCENARIOS


@pytest.fixture(autouse=True)
def _plugin():
    from tentacle_sim.native.build import plugin_unavailable_reason

    if plugin_unavailable_reason():
        pytest.skip(plugin_unavailable_reason())


class Keep:
    """A recorder that keeps every frame."""

    def __init__(self):
        self.frames = []

    def open(self, info):
        pass

    def write(self, frame):
        self.frames.append(frame)

    def close(self):
        pass


def _short(name, duration):
    scenario = load_scenario(ROOT / "models" / "scenarios" / f"{name}.toml")
    return dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, duration=duration))


@pytest.mark.parametrize("name, duration", [("fig7_unreinforced", 1.2), ("insertion", 2.5),
                                            ("epm_pull_and_steer", 1.0),  # an external magnet's poses as inputs
                                            ("ftl_j_curve", 3.0)])  # blocks over many frames, ending at the exit's crossings
def test_blocks_give_the_bits_of_one_step_at_a_time(name, duration):
    scenario = _short(name, duration)
    a, b = Keep(), Keep()
    blocks = run_replay(scenario, [a])
    steps = run_replay(scenario, [b], blocks=False)
    assert blocks.engine == steps.engine == "native"
    for key in blocks.metrics:
        np.testing.assert_array_equal(blocks.metrics[key], steps.metrics[key])
    assert len(a.frames) == len(b.frames) == len(blocks.times)
    for fa, fb in zip(a.frames, b.frames):
        np.testing.assert_array_equal(fa.body_positions, fb.body_positions)
        np.testing.assert_array_equal(fa.body_quaternions, fb.body_quaternions)
        np.testing.assert_array_equal(fa.field, fb.field)


@pytest.mark.parametrize("name", ["fig7_unreinforced", "insertion"])
def test_native_default_gives_the_numpy_metrics_to_rounding(name):
    scenario = load_scenario(ROOT / "models" / "scenarios" / f"{name}.toml")
    native, numpy = run_replay(scenario), run_replay(scenario, native=False)
    assert (native.engine, native.notice, numpy.engine) == ("native", None, "numpy")
    assert [e.passed for e in native.expectations] == [e.passed for e in numpy.expectations]
    for key in native.metrics:
        np.testing.assert_allclose(native.metrics[key], numpy.metrics[key], rtol=1e-9, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_shipped_scenario_gives_the_same_metrics_on_both_paths(path):
    scenario = load_scenario(path)
    native, numpy = run_replay(scenario), run_replay(scenario, native=False)
    if native.engine == "numpy":  # the plugin does not model it yet: the notice says why
        assert native.notice
        return
    for key in native.metrics:
        np.testing.assert_allclose(native.metrics[key], numpy.metrics[key], rtol=1e-9, atol=1e-9, err_msg=key)


def test_a_scenario_the_plugin_cannot_model_falls_back_with_a_notice(monkeypatch):
    import tentacle_sim.chain.native_wrench as nw

    monkeypatch.setattr(nw, "unsupported_by_plugin", lambda scenario: "not modelled in this test")
    scenario = load_scenario(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml")
    result = run_replay(scenario)
    assert (result.engine, result.notice) == ("numpy", "not modelled in this test")
    from tentacle_sim.errors import NotAvailableError

    with pytest.raises(NotAvailableError, match="not modelled in this test"):
        run_replay(scenario, native=True)


def test_the_introducer_as_inputs_is_the_python_introducer_bit_for_bit():
    """The per-step Python introducer (carriage and model changes every step) against the planned
    inputs: carriage poses as mocap inputs, the model changed only at the crossings."""
    from tentacle_sim.chain.insertion import Introducer
    from tentacle_sim.chain.simulator import Simulator

    scenario = load_scenario(ROOT / "models" / "scenarios" / "insertion.toml")
    n = 600  # 3 s: both magnets pass the exit

    def start():
        chain = build_scenario_chain(scenario, native=True)
        intro = Introducer(chain, scenario.insertion)
        sim = Simulator(chain)
        intro.before_step(sim.data, 0.0)
        mujoco.mj_forward(chain.model, sim.data)
        return chain, intro, sim

    chain, intro, sim = start()
    plan = replay_inputs(chain, scenario.applied_field, n, intro, sim.data)
    assert 10 < len(plan.events) < n // 10  # a few crossings, not every step
    plan.advance(sim, n)

    chain2, intro2, sim2 = start()
    rows = plan.rows

    class Field:  # writes the planned controls: the field's values are not under test here
        def before_step(self, data, t):
            j = int(round(t / chain2.model.opt.timestep))
            data.ctrl[:] = rows[j, :chain2.model.nu]

    sim2.hooks = [intro2, Field()]
    sim2.step(n)
    np.testing.assert_array_equal(sim.data.qpos, sim2.data.qpos)
    np.testing.assert_array_equal(sim.data.qvel, sim2.data.qvel)
    np.testing.assert_array_equal(sim.data.mocap_pos, sim2.data.mocap_pos)
    np.testing.assert_array_equal(chain.model.jnt_stiffness, chain2.model.jnt_stiffness)
    np.testing.assert_array_equal(chain.model.geom_contype, chain2.model.geom_contype)
    assert intro.inside.any() != intro.inside.all()  # some hinges out, some still in


def test_field_sequence_is_the_field_at_each_time():
    from tentacle_sim.magnetics.sequences import RotatingField
    from tentacle_sim.magnetics.sources import FieldError, PerturbedField

    scenario = load_scenario(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml")
    times = step_times(5e-3, 250)
    rotating = RotatingField(np.array([0.0, 0.0, 1.0]), 2.0, 0.02, np.array([1.0, 0.0, 0.0]))
    for field in (scenario.applied_field, PerturbedField(rotating, FieldError(relative=0.05, seed=3)),
                  PerturbedField(scenario.field, FieldError(relative=0.01, seed=4, noise=0.02)),
                  PerturbedField(scenario.field, FieldError())):
        want = np.array([field.field(float(t)) for t in times])
        np.testing.assert_allclose(field_sequence(field, times), want, rtol=4e-16 * 8, atol=1e-19)
    # the constant error: |B| * relative out of plane, at right angles to B (closed form)
    b = field_sequence(scenario.applied_field, times)
    nominal = np.array([scenario.field.field(float(t)) for t in times])
    err = b - nominal
    size = np.linalg.norm(nominal, axis=1)
    np.testing.assert_allclose(np.linalg.norm(err, axis=1), 0.02 * size, rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(np.einsum("ij,ij->i", err, nominal), 0.0, atol=1e-18)


def test_step_times_are_mujocos_clock():
    chain = build_scenario_chain(load_scenario(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml"),
                                 native=True)
    d = mujoco.MjData(chain.model)
    t = step_times(chain.model.opt.timestep, 300)
    for j in range(300):
        assert d.time == t[j]
        mujoco.mj_step(chain.model, d)
    assert d.time == t[300]


def test_a_diverging_block_stops_the_replay_where_one_step_at_a_time_does():
    from tentacle_sim.magnetics.sequences import KeyframeField

    # 1000 T from t = 0.52 s: the chain blows up within a few steps (a field the plugin models)
    field = KeyframeField(np.array([0.0, 0.5, 0.52]), np.array([[0.02, 0, 0], [0.02, 0, 0], [0, 1e3, 1e3]]))
    scenario = dataclasses.replace(load_scenario(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml"),
                                   field=field)
    a, b = run_replay(scenario), run_replay(scenario, blocks=False)
    assert a.engine == "native"
    assert a.diverged and "non-finite at t = 0.5" in a.diverged and a.diverged == b.diverged
    np.testing.assert_array_equal(a.times, b.times)
    assert 0 < len(a.times) < 76


def test_cli_replay_is_native_by_default_and_numpy_on_request(tmp_path, capsys):
    import json

    from tentacle_sim.cli import main

    path = tmp_path / "short.toml"
    from test_replay import shipped_text

    path.write_text(shipped_text("fig7_unreinforced", ("duration = 3.0", "duration = 0.4"), ("at = 3.0", "at = 0.4")))
    runs = {}
    for option in ([], ["--native"], ["--numpy"]):
        code = main(["replay", str(path), "--no-mcap", "--no-rrd", "--json", *option])
        out = json.loads(capsys.readouterr().out)
        runs[tuple(option)] = out
        assert code in (0, 1)
    assert [runs[k]["engine"] for k in ((), ("--native",), ("--numpy",))] == ["native", "native", "numpy"]
    for name, m in runs[()]["magnets"].items():
        assert m["twist_deg"] == pytest.approx(runs[("--numpy",)]["magnets"][name]["twist_deg"], rel=1e-9, abs=1e-9)
    with pytest.raises(SystemExit) as exc:  # argparse: the two are exclusive
        main(["replay", str(path), "--native", "--numpy"])
    assert exc.value.code == 2


def test_a_magnet_pulled_into_the_tentacle_stops_the_blocks_where_the_per_step_hook_stops(tmp_path, monkeypatch):
    """The reach check (the plugin flags the instant in its state) read after each block stops the run
    at the frame the per-step `PluginField` hook stops it at, with its message."""
    import tentacle_sim.runs.blocks as blocks
    from tentacle_sim.errors import NotAvailableError
    from helpers import magnet_pulled_in

    scenario = magnet_pulled_in(tmp_path)
    planned = run_replay(scenario)

    def refuse(*args, **kwargs):
        raise NotAvailableError("per step, for the comparison")

    monkeypatch.setattr(blocks, "replay_inputs", refuse)
    hooked = run_replay(scenario)  # the per-step PluginField path
    assert planned.engine == hooked.engine == "native"
    assert planned.diverged and "came within the section radius" in planned.diverged
    assert planned.diverged == hooked.diverged
    np.testing.assert_array_equal(planned.times, hooked.times)
    for key in planned.metrics:
        np.testing.assert_allclose(planned.metrics[key], hooked.metrics[key], rtol=1e-12, atol=1e-15)


def test_one_rollout_over_many_frames_sets_each_frame_to_its_own_state():
    """`ReplayInputs.advance` with `ahead`: the state and controls at every target, and the steps
    after the stored block, are those of blocks that end at each target (an introducer's crossings
    included), bit for bit."""
    from tentacle_sim.chain.insertion import Introducer
    from tentacle_sim.chain.simulator import Simulator

    scenario = _short("ftl_j_curve", 2.0)
    runs = []
    for ahead in (0, 37):
        chain = build_scenario_chain(scenario, native=True)
        intro = Introducer(chain, scenario.insertion)
        sim = Simulator(chain)
        intro.before_step(sim.data, 0.0)
        mujoco.mj_forward(chain.model, sim.data)
        inputs = replay_inputs(chain, scenario.field, 2000, intro, sim.data)
        assert len(inputs.events) > 2
        seen = []
        for target in list(range(3, 2000, 7)) + [2000]:
            inputs.advance(sim, target, ahead=ahead)
            seen.append(np.concatenate([sim.data.qpos, sim.data.qvel, sim.data.ctrl, sim.data.mocap_pos.ravel(), [sim.data.time]]))
        runs.append(np.array(seen))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_cannot_collide_reads_the_contact_bits():
    from tentacle_sim.chain.collision import cannot_collide

    free = build_scenario_chain(load_scenario(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml"), native=True).model
    obstacle = build_scenario_chain(load_scenario(ROOT / "models" / "scenarios" / "insertion.toml"), native=True).model
    assert cannot_collide(free) and not cannot_collide(obstacle)

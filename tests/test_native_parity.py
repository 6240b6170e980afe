"""Every shipped scenario on the native plugin and on the numpy `MagneticWrench`: the plugin models
all of it (no fallback), and both give the same metrics.

Agreement: every metric at every recorded frame within 1e-9 of that metric's largest magnitude over
the run (metres, degrees and 0/1 flags alike; a series that stays zero must stay exactly zero, and
an undefined one, NaN, undefined at the same frames).
Measured: 2e-14 at worst (the two differ by rounding order only). The quick tests replay the first
`PREFIX_STEPS` steps of each scenario; the full runs are marked slow.
"""

import dataclasses

import numpy as np
import pytest

from tentacle_sim.native import build
from tentacle_sim.runs.replay import run_replay
from tentacle_sim.scenario.reader import load_scenario
from tentacle_sim.shipped import DESIGNS_DIR, SCENARIOS_DIR

if build.plugin_unavailable_reason():
    pytest.skip(build.plugin_unavailable_reason(), allow_module_level=True)

from tentacle_sim.chain.native_wrench import unsupported_by_plugin  # noqa: E402
from helpers import magnet_pulled_in  # noqa: E402

SHIPPED = sorted(SCENARIOS_DIR.glob("*.toml"))
PREFIX_STEPS = 300
"""Steps of the quick parity replays (1.5 s at the usual 5 ms step, 0.3 s at 1 ms)."""

TOLERANCE = 1e-9
"""Largest native-numpy difference of a metric, relative to its largest magnitude over the run [-]."""


def _prefix(scenario, steps: int = PREFIX_STEPS):
    """The first `steps` steps of `scenario`, without its expectations (they may lie later)."""
    sim = scenario.simulation
    duration = min(sim.duration, round(steps * sim.timestep, 9))
    return dataclasses.replace(scenario, simulation=dataclasses.replace(sim, duration=duration), expectations=())


def _assert_same_metrics(a, b):
    np.testing.assert_array_equal(b.times, a.times)
    assert a.metrics.keys() == b.metrics.keys() and (a.diverged is None) == (b.diverged is None)
    for name, reference in a.metrics.items():
        value = b.metrics[name]
        undefined = np.isnan(reference)  # a metric without its input (no path: path.error)
        np.testing.assert_array_equal(np.isnan(value), undefined, err_msg=name)
        if undefined.all():
            continue
        scale = float(np.abs(reference[~undefined]).max())
        worst = float(np.abs(value[~undefined] - reference[~undefined]).max())
        assert worst <= TOLERANCE * scale, f"{name}: native - numpy = {worst:.3g}, scale {scale:.3g}"


def test_shipped_scenarios_include_each_kind_of_load():
    """The loop below is not vacuous: an external magnet, an introducer, a field error are shipped."""
    scenarios = [load_scenario(p) for p in SHIPPED]
    assert any(len(s.external) for s in scenarios)
    assert any(s.insertion is not None for s in scenarios)
    assert any(s.rotating is not None for s in scenarios)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_plugin_models_every_shipped_scenario(path):
    assert unsupported_by_plugin(load_scenario(path)) is None


@pytest.mark.parametrize("field", ["", '[field]\nkeyframes = [[0.0, 0.0, 0.01, 0.0]]\n',
                                   '[field]\nrotating = { axis = [0, 0, 1], rate_deg = 90.0, magnitude = 0.01, '
                                   'initial = [1, 0, 0] }\n'], ids=["no-field", "keyframes", "rotating"])
def test_plugin_models_each_homogeneous_field_form(tmp_path, field):
    path = tmp_path / "form.toml"
    design = DESIGNS_DIR / "two_segment_unreinforced.toml"
    path.write_text(f'[scenario]\nname = "form"\ndesign = "{design}"\n'
                    '[simulation]\nduration = 0.1\ntimestep = 5e-3\nrecord_interval = 0.05\n' + field)
    assert unsupported_by_plugin(load_scenario(path)) is None


def _every_load(tmp_path, interpolation="linear"):
    """A scenario with each [field] form a scenario file (or `plan`) can hold: keyframes, rotating,
    a noisy field error, an external dipole, two coils, an introducer."""
    text = f'''
[scenario]
name = "every_load"
design = "{DESIGNS_DIR / 'two_segment_unreinforced.toml'}"

[simulation]
duration = 1.5
timestep = 5e-3
record_interval = 0.05

[field]
interpolation = "{interpolation}"
keyframes = [[0.0, 0.0, 0.0, 0.0], [0.5, 0.01, 0.0, 0.005], [1.5, 0.0, 0.012, 0.004]]
rotating = {{ axis = [0, 0, 1], rate_deg = 90.0, magnitude = 0.004, initial = [1, 0, 0] }}
error = {{ relative = 0.03, noise = 0.02, noise_interval = 0.02, seed = 5 }}

[[field.dipole]]
name = "epm"
keyframes = [[0.0, 0.08, 0.0, -0.03, 0.0, 0.0, 2.0], [1.5, 0.05, 0.03, -0.04, 1.0, 0.0, 1.0]]

[[field.coil]]
name = "coil_x"
position = [0.06, 0.0, -0.03]
moment_per_ampere = [-0.4, 0.0, 0.0]
currents = [[0.0, 0.0], [1.0, 20.0], [1.5, -5.0]]

[[field.coil]]
name = "coil_y"
position = [0.0, 0.07, -0.03]
moment_per_ampere = [0.0, 0.3, 0.1]
currents = [[0.0, 0.0], [1.0, -10.0]]

[insertion]
keyframes = [[0.0, 0.02], [1.0, 0.04]]
'''
    path = tmp_path / "every_load.toml"
    path.write_text(text)
    return load_scenario(path)


@pytest.mark.parametrize("interpolation", ["linear", "cubic"])
def test_every_field_form_runs_native_with_the_same_metrics(tmp_path, interpolation):
    scenario = _every_load(tmp_path, interpolation)
    assert unsupported_by_plugin(scenario) is None
    numpy_run, native_run = run_replay(scenario, native=False), run_replay(scenario, native=True)
    assert numpy_run.diverged is None and native_run.diverged is None
    _assert_same_metrics(numpy_run, native_run)
    # the external magnets moved it: without them the tip ends elsewhere by far more than the agreement
    alone = run_replay(dataclasses.replace(scenario, external=type(scenario.external)()), native=True)
    assert abs(alone.metrics["tip.x"][-1] - native_run.metrics["tip.x"][-1]) > 1e-5


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_native_and_numpy_metrics_agree_on_a_prefix(path):
    scenario = _prefix(load_scenario(path))
    _assert_same_metrics(run_replay(scenario, native=False), run_replay(scenario, native=True))


@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_native_and_numpy_metrics_agree_on_the_whole_run(path):
    scenario = load_scenario(path)
    numpy_run, native_run = run_replay(scenario, native=False), run_replay(scenario, native=True)
    _assert_same_metrics(numpy_run, native_run)
    assert [e.passed for e in native_run.expectations] == [e.passed for e in numpy_run.expectations]


def test_a_magnet_pulled_into_the_tentacle_stops_the_native_run_as_the_numpy_one(tmp_path):
    """The tip is pulled onto an approaching magnet (a pull-in snap, so the two paths part by
    rounding on the way): both stop with the point-dipole model's message, at nearly one time."""
    scenario = magnet_pulled_in(tmp_path)
    for run in (run_replay(scenario, native=False), run_replay(scenario, native=True)):
        assert run.diverged and "external magnet 'epm' came within the section radius (3 mm)" in run.diverged
        assert 0.3 < run.sim_seconds < 0.5


def test_control_sequence_in_mujoco_rollout_gives_the_bits_of_plugin_field(tmp_path):
    """`control_sequence` (what a rollout runs) holds exactly what `PluginField` writes step by step,
    external magnets and the noisy field error included: the same bits after 200 steps."""
    import mujoco
    from mujoco import rollout

    from tentacle_sim.chain.native_wrench import PluginField, build_native_chain, control_sequence
    from tentacle_sim.chain.simulator import Simulator

    scenario = _every_load(tmp_path)
    sim = scenario.simulation
    chain = build_native_chain(scenario.design, timestep=sim.timestep, gravity=sim.gravity, external=scenario.external)
    stepped = Simulator(chain, [], [PluginField(chain.model, scenario.applied_field, scenario.external)])
    times = [stepped.time]
    for _ in range(200):
        stepped.step()
        times.append(stepped.time)  # t_j as MuJoCo accumulates it
    controls = control_sequence(chain.model, scenario.applied_field, scenario.external, times[:-1])
    data = mujoco.MjData(chain.model)
    mujoco.mj_forward(chain.model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.empty(mujoco.mj_stateSize(chain.model, spec))
    mujoco.mj_getState(chain.model, data, start, spec)
    states, _ = rollout.rollout(chain.model, data, start[None], controls[None])
    end = np.empty_like(start)
    mujoco.mj_getState(chain.model, stepped.data, end, spec)
    assert np.abs(end[1:1 + chain.model.nq]).max() > 0.01  # it moved
    np.testing.assert_array_equal(states[0, -1], end)

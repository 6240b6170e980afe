"""The native m x B plugin against the numpy reference, step by step."""

import dataclasses
import shutil

import numpy as np
import pytest

from tentacle_sim.native import build
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.runs.replay import build_scenario_chain, run_replay
from tentacle_sim.scenario.reader import load_scenario
from tentacle_sim.chain.simulator import Simulator
from test_replay import ROOT

if build.plugin_unavailable_reason():
    pytest.skip(build.plugin_unavailable_reason(), allow_module_level=True)

from tentacle_sim.chain.native_wrench import PluginField, build_native_chain  # noqa: E402

FIG7 = ROOT / "models" / "scenarios" / "fig7_unreinforced.toml"


class GradientField:
    """A constant field with a constant, symmetric, traceless gradient (a curl- and source-free B)."""

    def __init__(self, b, g):
        self.b, self.g = np.asarray(b, float), np.asarray(g, float)

    def field(self, t):
        return self.b * min(1.0, t / 0.5)

    def gradient(self, t):
        return self.g * min(1.0, t / 0.5)


def _lockstep(ref_chain, native_chain, field, steps):
    a = Simulator(ref_chain, [MagneticWrench(ref_chain, field)])
    b = Simulator(native_chain, [], [PluginField(native_chain.model, field)])
    worst = 0.0
    for _ in range(steps):
        a.step()
        b.step()
        worst = max(worst, float(np.abs(a.data.qpos - b.data.qpos).max()), float(np.abs(a.data.qvel - b.data.qvel).max()) * ref_chain.model.opt.timestep)
    return worst, float(np.abs(a.data.qpos).max())


@pytest.mark.parametrize("interaction", [True, False], ids=["interaction", "no-interaction"])
def test_plugin_steps_equal_the_numpy_wrench(interaction):
    scenario = load_scenario(FIG7)
    scenario = dataclasses.replace(scenario, design=dataclasses.replace(scenario.design, magnet_interaction=interaction))
    ref = build_scenario_chain(scenario)
    nat = build_scenario_chain(scenario, native=True)
    worst, scale = _lockstep(ref, nat, scenario.applied_field, 400)
    assert scale > 0.1  # the tentacle bent and twisted: a real comparison
    assert worst < 1e-12


def test_plugin_gradient_force_equals_the_numpy_wrench():
    scenario = load_scenario(FIG7)
    ref = build_scenario_chain(scenario)
    nat = build_native_chain(ref.design, timestep=scenario.simulation.timestep, gravity=True, gradient=True)
    g = np.array([[0.4, 0.1, -0.2], [0.1, -0.1, 0.3], [-0.2, 0.3, -0.3]])  # [T/m], symmetric, traceless
    field = GradientField([0.0, 0.01, 0.015], g)
    worst, scale = _lockstep(ref, nat, field, 300)
    assert scale > 0.05 and worst < 1e-12
    # the gradient moved it: without it the shape differs by far more than the agreement
    flat = Simulator(ref, [MagneticWrench(ref, GradientField([0.0, 0.01, 0.015], np.zeros((3, 3))))])
    flat.step(300)
    sim = Simulator(nat, [], [PluginField(nat.model, field)])
    sim.step(300)
    assert np.abs(flat.data.qpos - sim.data.qpos).max() > 1e-6


def test_native_replay_metrics_match():
    scenario = load_scenario(FIG7)
    a, b = run_replay(scenario), run_replay(scenario, native=True)
    for name in ("magnet_2.twist_deg", "magnet_1.bend_deg", "tip.x"):
        np.testing.assert_allclose(b.metrics[name], a.metrics[name], rtol=1e-9, atol=1e-12)
    assert a.passed and b.passed


def test_compiler_failure_is_an_oserror_naming_it(tmp_path):
    with pytest.raises(OSError, match="no-such-cc"):
        build.compile_plugin(tmp_path / "x.so", compiler=str(tmp_path / "no-such-cc"))
    assert not (tmp_path / "x.so").exists()


def test_compiles_with_the_system_compiler(tmp_path):
    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler")
    out = build.compile_plugin(tmp_path / build.library_name())
    assert out.stat().st_size > 1000


def test_mjcf_for_the_viewer_loads_in_plain_mujoco(tmp_path):
    """`static --mjcf` writes the plugin and the field sliders; a process that only imports mujoco
    (as `python -m mujoco.viewer` does) loads it through the mujoco.plugins entry point."""
    import subprocess
    import sys

    from tentacle_sim.cli import main

    out = tmp_path / "two.xml"
    assert main(["static", "--mjcf", str(out), "--field", "0.02", "0", "0"]) == 0
    text = out.read_text()
    assert 'plugin="tentacle_sim.magnetic"' in text and 'name="field_x"' in text and 'ctrlrange="-0.05 0.05"' in text
    code = ("import mujoco, numpy as np\n"
            f"m = mujoco.MjModel.from_xml_path({str(out)!r}); d = mujoco.MjData(m)\n"
            "mujoco.mj_resetDataKeyframe(m, d, 0); mujoco.mj_step(m, d, 100)\n"
            "print(m.nu, d.ctrl.tolist(), float(np.abs(d.qpos).max()))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    nu, bent = proc.stdout.split(" ", 1)[0], float(proc.stdout.rsplit(" ", 1)[1])
    assert nu == "3" and "[0.02, 0.0, 0.0]" in proc.stdout and bent > 0.01  # the field slider bends it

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


def test_a_changed_source_is_a_new_library(tmp_path, monkeypatch):
    """The library's name carries the source's digest: a stale build (an in-place library compiled
    before an edit of magnetic_plugin.c) is never loaded, a new one is compiled instead."""
    import hashlib

    from tentacle_sim.native import library

    name, cached = library.library_name("4.2.0"), library.user_library()
    assert hashlib.sha256(library.SOURCE.read_bytes()).hexdigest()[:12] in name and "mujoco4.2.0" in name
    edited = tmp_path / "magnetic_plugin.c"
    edited.write_bytes(library.SOURCE.read_bytes() + b"\n// an edit\n")
    monkeypatch.setattr(library, "SOURCE", edited)
    assert library.library_name("4.2.0") != name and library.user_library() != cached
    assert library.packaged_library().name == library.library_name()


def test_setup_py_names_the_library_as_the_loader_looks_for_it(monkeypatch):
    import runpy

    import setuptools
    from setuptools import Distribution

    monkeypatch.setattr(setuptools, "setup", lambda **kwargs: None)
    command = runpy.run_path(str(ROOT / "setup.py"))["BuildMagneticPlugin"](Distribution())
    built = command.get_ext_filename("tentacle_sim.native.libtentacle_magnetic")
    assert built == f"tentacle_sim/native/{build.library_name()}"


def test_a_gradient_is_never_dropped_on_a_model_without_gradient_actuators():
    scenario = load_scenario(FIG7)
    nat = build_scenario_chain(scenario, native=True)  # field actuators only
    g = np.array([[0.4, 0.1, -0.2], [0.1, -0.1, 0.3], [-0.2, 0.3, -0.3]])
    Simulator(nat, [], [PluginField(nat.model, GradientField([0.0, 0.01, 0.0], np.zeros((3, 3))))]).step(3)
    sim = Simulator(nat, [], [PluginField(nat.model, GradientField([0.0, 0.01, 0.0], g))])
    sim.step()  # t = 0: the ramp's gradient is still zero
    with pytest.raises(ValueError, match="gradient=True"):
        sim.step()

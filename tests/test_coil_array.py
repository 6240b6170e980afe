"""Coil arrays ([[field.coil]]): fixed point dipoles whose moments are calibration x current."""

import numpy as np
import pytest

from tentacle_sim.cli import main
from tentacle_sim.constants import MU0
from tentacle_sim.errors import InputError
from tentacle_sim.runs.replay import run_replay
from tentacle_sim.scenario.reader import load_scenario
from test_replay import ROOT

DESIGN = ROOT / "models" / "designs" / "two_segment_unreinforced.toml"

COILS = """
[[field.coil]]
name = "coil_x"
position = [0.06, 0.0, -0.03]
moment_per_ampere = [-0.4, 0.0, 0.0]
currents = [[0.0, 0.0], [1.0, CURRENT_X], [2.0, CURRENT_X]]

[[field.coil]]
name = "coil_y"
position = [0.0, 0.07, -0.03]
moment_per_ampere = [0.0, 0.3, 0.1]
currents = [[0.0, 0.0], [1.0, CURRENT_Y], [2.0, CURRENT_Y]]
"""


def _scenario(tmp_path, ix=20.0, iy=-10.0, extra="", name="coils"):
    text = (f'[scenario]\nname = "{name}"\ndesign = "{DESIGN}"\n\n[simulation]\nduration = 2.0\ntimestep = 5e-3\n'
            f'record_interval = 0.05\ngravity = false\n\n[field]\nkeyframes = [[0.0, 0.0, 0.0, 0.0]]\n'
            + COILS.replace("CURRENT_X", repr(ix)).replace("CURRENT_Y", repr(iy)) + extra)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_coil_field_is_the_on_axis_dipole_closed_form_and_linear_in_the_currents(tmp_path):
    sc = load_scenario(_scenario(tmp_path))
    at = sc.external.at(1.5)
    # on coil_x's axis, 5 cm from it: B = mu0/(4 pi) 2 |m| / r^3 along the moment
    point = np.array([[0.06 - 0.05, 0.0, -0.03]])
    only_x = load_scenario(_scenario(tmp_path, 20.0, 0.0, name="x")).external.at(1.5)
    b = only_x.field_at(point)[0]
    np.testing.assert_allclose(b, MU0 / (4 * np.pi) * 2 * (-0.4 * 20.0) / 0.05**3 * np.array([1.0, 0, 0]),
                               rtol=1e-12, atol=1e-18)
    only_y = load_scenario(_scenario(tmp_path, 0.0, -10.0, name="y")).external.at(1.5)
    points = np.random.default_rng(0).normal(0.0, 0.01, (5, 3)) + [0, 0, -0.02]
    np.testing.assert_allclose(at.field_at(points), only_x.field_at(points) + only_y.field_at(points), rtol=1e-12)
    np.testing.assert_allclose(at.gradient_at(points), only_x.gradient_at(points) + only_y.gradient_at(points),
                               rtol=1e-12, atol=1e-15)
    half = sc.external.at(0.5)  # linear currents: half way up the ramp, half the field
    np.testing.assert_allclose(half.field_at(points), 0.5 * sc.external.at(1.0).field_at(points), rtol=1e-12)


def test_coils_move_the_tentacle_and_are_recorded(tmp_path):
    from tentacle_sim.recorders import McapRecorder, read_mcap

    on = run_replay(load_scenario(_scenario(tmp_path)), [McapRecorder(tmp_path / "c.mcap")])
    off = run_replay(load_scenario(_scenario(tmp_path, 0.0, 0.0, name="off")))
    moved = np.hypot(on.metrics["tip.x"][-1] - off.metrics["tip.x"][-1], on.metrics["tip.y"][-1] - off.metrics["tip.y"][-1])
    assert moved > 1e-3  # > 1 mm (without currents only the magnets' own interaction bends it, 0.05 mm)
    scene = read_mcap(tmp_path / "c.mcap").topics["/scene"][-1][1]
    ids = {e.id for e in scene.entities}
    assert {"external/coil_x", "external/coil_y"} <= ids


@pytest.mark.parametrize("edit,key", [
    (("moment_per_ampere = [-0.4, 0.0, 0.0]\n", ""), "field.coil[0].moment_per_ampere"),
    (("moment_per_ampere = [-0.4, 0.0, 0.0]", "moment_per_ampere = [0, 0, 0]"), "field.coil[0].moment_per_ampere"),
    (("[1.0, 20.0]", "[1.0, 2e4]"), "field.coil[0].currents[1]"),
    (("[[0.0, 0.0], [1.0, 20.0]", "[[1.0, 0.0], [0.5, 20.0]"), "field.coil[0].currents"),
    (("position = [0.06, 0.0, -0.03]", "position = [0.001, 0.0, -0.01]"), "field.coil[0].position"),
    (('name = "coil_y"', 'name = "coil_x"'), "field.coil[1].name"),
    (("currents = [[0.0, 0.0], [1.0, 20.0], [2.0, 20.0]]", "currents = [[0.0, 0.0, 1.0]]"), "field.coil[0].currents[0]"),
])
def test_bad_coils_exit_2_naming_the_key(tmp_path, capsys, edit, key):
    path = _scenario(tmp_path)
    text = path.read_text()
    assert edit[0] in text
    path.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(InputError, match=key.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(path)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err and len(err.strip().splitlines()) == 1

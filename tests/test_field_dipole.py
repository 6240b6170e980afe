"""[[field.dipole]]: parsing, bad input (one message, exit 2), the runtime reach check, recordings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.errors import InputError
from tentacle_sim.scenario.reader import load_scenario

DESIGN = Path(__file__).resolve().parents[1] / "models" / "designs" / "single_segment_20mm.toml"
BASE = ("[scenario]\ndesign = '{design}'\n[simulation]\nduration = 0.2\ngravity = false\n"
        "[[field.dipole]]\nname = 'epm'\n")
GOOD = "keyframes = [[0.0, 0.05, 0.0, -0.018, 0.5, 0.0, 0.0], [0.1, 0.04, 0.0, -0.018, 0.5, 0.0, 0.0]]\n"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(text.replace("{design}", str(DESIGN)), encoding="utf-8")
    return path


def test_a_dipole_table_parses_into_an_external_magnet(tmp_path):
    s = load_scenario(_write(tmp_path, BASE + GOOD))
    (magnet,) = s.external.magnets
    assert magnet.name == "epm" and magnet.interpolation == "linear"
    p, m = magnet.pose(0.05)
    assert np.allclose(p, [0.045, 0.0, -0.018], rtol=0, atol=1e-15) and np.allclose(m, [0.5, 0, 0])
    assert np.allclose(s.external.at(1.0).positions, [[0.04, 0.0, -0.018]])  # held after the last keyframe


BAD = [
    ("nan moment", "keyframes = [[0.0, 0.05, 0.0, -0.018, nan, 0.0, 0.0]]\n",
     "field.dipole[0].keyframes[0][4]", "a number"),
    ("zero moment", "keyframes = [[0.0, 0.05, 0.0, -0.018, 0.0, 0.0, 0.0]]\n",
     "field.dipole[0].keyframes[0]", "non-zero moment"),
    ("unsorted", "keyframes = [[0.5, 0.05, 0.0, -0.018, 1, 0, 0], [0.2, 0.05, 0.0, -0.018, 1, 0, 0]]\n",
     "field.dipole[0].keyframes[1][0]", "strictly increasing"),
    ("short row", "keyframes = [[0.0, 0.05, 0.0, -0.018, 1, 0]]\n", "field.dipole[0].keyframes[0]", "7 numbers"),
    ("inside the rest body", "keyframes = [[0.0, 0.002, 0.0, -0.010, 1, 0, 0]]\n",
     "field.dipole[0].keyframes", "section radius"),
    ("path through the rest body", "keyframes = [[0.0, 0.05, 0.0, -0.01, 1, 0, 0], [1.0, -0.05, 0.0, -0.01, 1, 0, 0]]\n",
     "field.dipole[0].keyframes", "t = 0.5 s"),
    ("unknown key", GOOD + "moment = 3\n", "field.dipole[0].moment", "keyframes"),
    ("bad interpolation", GOOD + "interpolation = 'spline'\n", "field.dipole[0].interpolation", "cubic"),
    ("huge moment", "keyframes = [[0.0, 0.05, 0.0, -0.018, 1e9, 0, 0]]\n", "field.dipole[0].keyframes[0]", "at most"),
]


@pytest.mark.parametrize("text,key,fragment", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_dipole_input_names_the_key(tmp_path, text, key, fragment):
    with pytest.raises(InputError) as exc:
        load_scenario(_write(tmp_path, BASE + text))
    assert exc.value.key == key and fragment in str(exc.value), str(exc.value)


def test_bad_dipole_input_exits_2_without_a_traceback(tmp_path, capsys):
    from tentacle_sim.cli import main

    path = _write(tmp_path, BASE + BAD[1][1])
    assert main(["replay", str(path), "--quiet", "--no-rrd", "--no-mcap"]) == 2
    err = capsys.readouterr().err
    assert "field.dipole[0].keyframes[0]" in err and "Traceback" not in err


def test_a_magnet_moving_into_the_bent_body_stops_the_run_with_a_message(tmp_path):
    """Outside the rest body but inside the body once the tentacle has bent towards it: refused at run time."""
    from tentacle_sim.runs.replay import run_replay

    # 4.5 mm from the rest centreline (radius 3 mm) beside the tip magnet: a strong pull bends the tip onto it
    text = BASE + "keyframes = [[0.0, 0.0045, 0.0, -0.018, 0.05, 0.0, 0.0]]\n"
    result = run_replay(load_scenario(_write(tmp_path, text)))
    assert result.diverged is not None and "'epm'" in result.diverged and "section radius" in result.diverged
    assert not result.passed


def test_the_recordings_carry_the_external_magnets(tmp_path):
    """Each frame of the MCAP scene has the magnet at its keyframed place, its arrow along the moment."""
    from tentacle_sim.recorders import McapRecorder, RerunRecorder, read_mcap
    from tentacle_sim.runs.replay import run_replay

    out = tmp_path / "r.mcap"
    scenario = load_scenario(_write(tmp_path, BASE + GOOD))
    result = run_replay(scenario, [McapRecorder(str(out)), RerunRecorder(str(tmp_path / "r.rrd"))])
    assert result.diverged is None and (tmp_path / "r.rrd").stat().st_size > 0
    scenes = read_mcap(out).topics["/scene"]
    for t_ns, scene in (scenes[0], scenes[5], scenes[-1]):
        by_id = {e.id: e for e in scene.entities}
        p = by_id["external/epm"].spheres[0].pose.position
        expected, _ = scenario.external.magnets[0].pose(t_ns * 1e-9)
        assert np.allclose([p.x, p.y, p.z], expected, rtol=0, atol=1e-12)
        q = by_id["external/epm/moment"].arrows[0].pose.orientation
        assert abs(q.w - 1.0) < 1e-12  # the arrow's +x is the moment's direction (+x here)

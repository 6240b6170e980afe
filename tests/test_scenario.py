"""Scenario files: round trip of the fixtures, one InputError per bad input, and `tentacle-sim check`."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.errors import InputError
from tentacle_sim.magnetics.sequences import KeyframeField, RotatingField, SumField
from tentacle_sim.magnetics.sources import ConstantField, FieldError, PerturbedField
from tentacle_sim.scenario.model import InsertionSchedule
from tentacle_sim.scenario.reader import load_scenario

REPO = Path(__file__).resolve().parents[1]
FIXTURES = REPO / "tests" / "data" / "scenarios"
DESIGNS = REPO / "models" / "designs"
TWO_SEGMENT = DESIGNS / "two_segment_unreinforced.toml"
SINGLE = DESIGNS / "single_segment_20mm.toml"


# ----------------------------------------------------------------------------- round trips


def test_full_fixture_round_trip():
    path = FIXTURES / "full.toml"
    s = load_scenario(path)
    assert s.name == "full_example"
    assert s.description.startswith("Two-segment tentacle")
    assert s.path == path
    assert s.design.name == "two_segment_unreinforced"
    assert s.design_path.resolve() == TWO_SEGMENT
    assert s.design_text == TWO_SEGMENT.read_bytes()
    assert s.scenario_text == path.read_bytes()
    assert set(s.attachments) == {"scenario.toml", "design.toml"}

    sim = s.simulation
    assert (sim.timestep, sim.duration, sim.gravity, sim.record_interval) == (1e-3, 4.0, False, 0.02)
    np.testing.assert_array_equal(sim.base_position, [0.0, 0.0, 0.05])
    # 180 deg about x: (w, x, y, z) = (0, 1, 0, 0) up to sign.
    np.testing.assert_allclose(np.abs(sim.base_quaternion), [0.0, 1.0, 0.0, 0.0], atol=1e-15)

    assert isinstance(s.keyframes, KeyframeField) and s.keyframes.interpolation == "cubic"
    np.testing.assert_array_equal(s.keyframes.times, [0.0, 1.0, 3.0, 4.0])
    np.testing.assert_array_equal(s.keyframes.values, [[0, 0, 0], [0.02, 0, 0], [0.02, 0, 0], [0, 0.01, 0]])
    r = s.rotating
    assert isinstance(r, RotatingField)
    np.testing.assert_array_equal(r.axis, [0, 0, 1])
    np.testing.assert_array_equal(r.initial, [1, 0, 0])
    assert (r.rate, r.magnitude, r.start, r.stop) == (math.radians(90.0), 0.005, 1.0, 3.0)
    assert isinstance(s.field, SumField)
    for t in (0.0, 0.5, 2.0, 3.5):
        np.testing.assert_allclose(s.field.field(t), s.keyframes.field(t) + r.field(t), atol=1e-17)
    assert s.field_error == FieldError(relative=0.02, seed=7, noise=0.001, noise_interval=0.05)
    assert isinstance(s.applied_field, PerturbedField)

    ins = s.insertion
    assert isinstance(ins, InsertionSchedule)
    assert ins.exposed_length(-1.0) == 0.004 and ins.exposed_length(5.0) == 0.040
    assert ins.exposed_length(1.0) == pytest.approx(0.022)
    assert ins.rate(1.0) == pytest.approx(0.018) and ins.rate(0.0) == pytest.approx(0.018)
    assert ins.rate(2.0) == 0.0 and ins.rate(-1.0) == 0.0

    wall, capsule, floor = s.obstacles
    assert (wall.kind, wall.name, capsule.kind, capsule.name, floor.kind, floor.name) == (
        "box", "wall", "capsule", "capsule_1", "plane", "floor")
    np.testing.assert_array_equal(wall.position, [0.01, 0.0, -0.02])
    np.testing.assert_array_equal(wall.size, [0.002, 0.01, 0.01])
    c = math.sqrt(0.5)
    np.testing.assert_allclose(wall.quaternion, [c, 0, 0, c], atol=1e-15)  # 90 deg about z
    np.testing.assert_allclose(capsule.quaternion, [1, 0, 0, 0])
    np.testing.assert_array_equal(capsule.size, [0.001, 0.005])

    np.testing.assert_array_equal(s.desired_path, [[0, 0, 0.05], [0, 0, 0.01], [0.005, 0, 0]])

    e1, e2, e3 = s.expectations
    assert (e1.metric, e1.at, e1.interval, e1.min, e1.max, e1.abs_max) == (
        "magnet_2.twist_deg", 3.0, None, None, 10.0, None)
    assert (e2.metric, e2.at, e2.interval, e2.min, e2.max) == ("magnet_1.bend_deg", None, (2.0, 4.0), 0.0, 90.0)
    assert e2.description.startswith("upper magnet")
    assert (e3.metric, e3.at, e3.interval, e3.abs_max) == ("path.error", None, None, 0.002)
    assert "magnet_2.abs_twist_deg" in s.metric_names


def test_inline_design_fixture():
    path = FIXTURES / "inline_design.toml"
    s = load_scenario(path)
    assert s.name == "inline_design"  # the file stem
    assert s.design.name == "inline_20mm" and s.design.total_length == pytest.approx(0.020)
    assert [m.name for m in s.design.magnets] == ["magnet_1"]
    assert s.design_path is None and s.design_text == b"" and set(s.attachments) == {"scenario.toml"}
    sim = s.simulation
    assert (sim.duration, sim.timestep, sim.record_interval, sim.gravity) == (1.0, 1e-3, 0.01, True)
    np.testing.assert_array_equal(sim.base_position, s.design.base_position)
    np.testing.assert_array_equal(sim.base_quaternion, s.design.base_quaternion)
    assert s.keyframes.interpolation == "step" and s.field is s.keyframes and s.rotating is None
    np.testing.assert_array_equal(s.field.field(0.49), [0, 0, 0])
    np.testing.assert_array_equal(s.field.field(0.5), [0, 0.01, 0])
    assert s.field_error == FieldError()
    assert s.insertion is None and s.obstacles == () and s.desired_path is None
    assert [e.metric for e in s.expectations] == ["magnet_1.abs_twist_deg"]


def test_rotating_only_fixture():
    s = load_scenario(FIXTURES / "rotating_only.toml")
    assert s.keyframes is None and s.field is s.rotating and s.rotating.stop == math.inf
    np.testing.assert_allclose(s.field.field(2.0), [0.0, 0.02, 0.0], atol=1e-17)  # 45 deg/s * 2 s


def test_no_field_means_zero_field(tmp_path):
    s = load_scenario(_write(tmp_path, BASE.replace(FIELD, "")))
    assert isinstance(s.field, ConstantField)
    np.testing.assert_array_equal(s.field.field(1.0), np.zeros(3))


# ----------------------------------------------------------------------------- bad inputs

FIELD = '[field]\nkeyframes = [[0.0, 0, 0, 0], [1.0, 0.02, 0, 0]]\n'
BASE = "[scenario]\ndesign = '{design}'\n[simulation]\nduration = 2.0\n" + FIELD


def _write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    path = tmp_path / name
    path.write_text(text.replace("{design}", str(TWO_SEGMENT)), encoding="utf-8")
    return path


BAD = [
    # (id, text, key, a fragment of the expected/found part)
    ("unknown top key", BASE + "[simulaton]\ntimestep = 1e-3\n", "simulaton", "simulation"),
    ("unknown simulation key", BASE.replace("duration = 2.0", "duration = 2.0\ntimestp = 1e-3"),
     "simulation.timestp", "timestep"),
    ("unknown scenario key", BASE.replace("[scenario]", "[scenario]\nnmae = 'x'"), "scenario.nmae", "name"),
    ("unknown field key", BASE + "interp = 'linear'\n", "field.interp", "interpolation"),
    ("missing duration", BASE.replace("duration = 2.0", ""), "simulation.duration", "missing"),
    ("inf duration", BASE.replace("duration = 2.0", "duration = inf"), "simulation.duration", "positive"),
    ("bool duration", BASE.replace("duration = 2.0", "duration = true"), "simulation.duration", "number"),
    ("negative timestep", BASE.replace("duration = 2.0", "duration = 2.0\ntimestep = -1e-3"),
     "simulation.timestep", "positive"),
    ("timestep above duration", BASE.replace("duration = 2.0", "duration = 2.0\ntimestep = 3.0"),
     "simulation.timestep", "<= duration"),
    ("record interval below timestep",
     BASE.replace("duration = 2.0", "duration = 2.0\ntimestep = 1e-3\nrecord_interval = 1e-4"),
     "simulation.record_interval", ">= timestep"),
    ("gravity not bool", BASE.replace("duration = 2.0", "duration = 2.0\ngravity = 1"),
     "simulation.gravity", "true or false"),
    ("base position length", BASE.replace("duration = 2.0", "duration = 2.0\nbase_position = [0, 0]"),
     "simulation.base_position", "3 finite"),
    ("non-monotonic keyframes",
     BASE.replace(FIELD, "[field]\nkeyframes = [[0.0, 0, 0, 0], [1.0, 0.02, 0, 0], [0.5, 0, 0, 0]]\n"),
     "field.keyframes[2][0]", "strictly increasing"),
    ("repeated keyframe time",
     BASE.replace(FIELD, "[field]\nkeyframes = [[0.0, 0, 0, 0], [0.0, 0.02, 0, 0]]\n"),
     "field.keyframes[1][0]", "strictly increasing"),
    ("negative keyframe time", BASE.replace(FIELD, "[field]\nkeyframes = [[-1.0, 0, 0, 0]]\n"),
     "field.keyframes[0][0]", ">= 0"),
    ("nan field", BASE.replace(FIELD, "[field]\nkeyframes = [[0.0, nan, 0, 0]]\n"), "field.keyframes[0][1]", "nan"),
    ("string in keyframe", BASE.replace(FIELD, "[field]\nkeyframes = [[0.0, 0, '1', 0]]\n"),
     "field.keyframes[0][2]", "number"),
    ("short keyframe row", BASE.replace(FIELD, "[field]\nkeyframes = [[0.0, 0, 0, 0], [1.0, 0.02, 0]]\n"),
     "field.keyframes[1]", "4 numbers"),
    ("empty keyframes", BASE.replace(FIELD, "[field]\nkeyframes = []\n"), "field.keyframes", "at least 1"),
    ("unknown interpolation", BASE + "interpolation = 'spline'\n", "field.interpolation", '"cubic"'),
    ("unknown rotating key",
     BASE + "rotating = { axis = [0, 0, 1], rate = 1.0, magnitude = 0.02, initial = [1, 0, 0] }\n",
     "field.rotating.rate", "rate_deg"),
    ("rotating initial along axis",
     BASE + "rotating = { axis = [0, 0, 1], rate_deg = 1.0, magnitude = 0.02, initial = [0, 0, -2] }\n",
     "field.rotating.initial", "not parallel"),
    ("rotating stop before start",
     BASE + "rotating = { axis = [0, 0, 1], rate_deg = 1.0, magnitude = 0.02, initial = [1, 0, 0], "
            "start = 1.0, stop = 0.5 }\n", "field.rotating.stop", "> start"),
    ("rotating negative magnitude",
     BASE + "rotating = { axis = [0, 0, 1], rate_deg = 1.0, magnitude = -0.02, initial = [1, 0, 0] }\n",
     "field.rotating.magnitude", "non-negative"),
    ("unknown field error key", BASE + "[field.error]\nrelative = 0.02\nsed = 1\n", "field.error.sed", "seed"),
    ("negative field error", BASE + "[field.error]\nrelative = -0.02\n", "field.error.relative", "non-negative"),
    ("float seed", BASE + "[field.error]\nseed = 1.5\n", "field.error.seed", "integer"),
    ("insertion longer than tentacle", BASE + "[insertion]\nkeyframes = [[0.0, 0.004], [2.0, 0.050]]\n",
     "insertion.keyframes[1][1]", "(0, 0.04] m"),
    ("zero insertion", BASE + "[insertion]\nkeyframes = [[0.0, 0.0]]\n", "insertion.keyframes[0][1]", "(0, 0.04]"),
    ("non-monotonic insertion", BASE + "[insertion]\nkeyframes = [[1.0, 0.01], [0.5, 0.02]]\n",
     "insertion.keyframes[1][0]", "strictly increasing"),
    ("unknown insertion key", BASE + "[insertion]\nkeyframes = [[0.0, 0.01]]\nspeed = 1\n",
     "insertion.speed", "keyframes"),
    ("unknown obstacle kind", BASE + "[[obstacle]]\nkind = 'sphere'\nposition = [0, 0, 0]\nsize = [1, 1]\n",
     "obstacle[0].kind", '"capsule"'),
    ("obstacle size length", BASE + "[[obstacle]]\nkind = 'box'\nposition = [0, 0, 0]\nsize = [1, 1]\n",
     "obstacle[0].size", "3 finite"),
    ("negative obstacle size",
     BASE + "[[obstacle]]\nkind = 'capsule'\nposition = [0, 0, 0]\nsize = [0.001, -1]\n",
     "obstacle[0].size", "positive"),
    ("obstacle unknown key",
     BASE + "[[obstacle]]\nkind = 'plane'\nposition = [0, 0, 0]\nsize = [1, 1]\nquat = [1, 0, 0, 0]\n",
     "obstacle[0].quat", "euler_deg"),
    ("duplicate obstacle names",
     BASE + "[[obstacle]]\nkind = 'plane'\nposition = [0, 0, 0]\nsize = [1, 1]\nname = 'a'\n"
            "[[obstacle]]\nkind = 'plane'\nposition = [0, 0, 1]\nsize = [1, 1]\nname = 'a'\n",
     "obstacle[1].name", "obstacle[0]"),
    ("one path point", BASE + "[path]\npoints = [[0, 0, 0]]\n", "path.points", "at least 2"),
    ("unknown metric", BASE + "[[expect]]\nmetric = 'tip.w'\nmax = 1.0\n", "expect[0].metric", "magnet_2.twist_deg"),
    ("metric of a missing magnet", BASE + "[[expect]]\nmetric = 'magnet_3.bend_deg'\nmax = 1.0\n",
     "expect[0].metric", "magnet_1.bend_deg"),
    ("path error without path", BASE + "[[expect]]\nmetric = 'path.error'\nmax = 1.0\n",
     "expect[0].metric", "no [path]"),
    ("expect at after duration", BASE + "[[expect]]\nmetric = 'stable'\nat = 3.0\nmin = 1\n",
     "expect[0].at", "[0, 2] s"),
    ("expect without bounds", BASE + "[[expect]]\nmetric = 'stable'\nat = 1.0\n", "expect[0].max", "at least one"),
    ("expect at and interval", BASE + "[[expect]]\nmetric = 'stable'\nat = 1.0\ninterval = [0, 1]\nmin = 1\n",
     "expect[0].interval", "not both"),
    ("expect reversed interval", BASE + "[[expect]]\nmetric = 'stable'\ninterval = [1.5, 0.5]\nmin = 1\n",
     "expect[0].interval", "start <= end"),
    ("expect min above max", BASE + "[[expect]]\nmetric = 'tip.z'\nmin = 1.0\nmax = 0.0\n",
     "expect[0].max", "max >= min"),
    ("expect negative abs_max", BASE + "[[expect]]\nmetric = 'tip.z'\nabs_max = -1.0\n",
     "expect[0].abs_max", "non-negative"),
    ("expect unknown key", BASE + "[[expect]]\nmetric = 'tip.z'\nmaximum = 1.0\n", "expect[0].maximum", "abs_max"),
    ("missing design file", BASE.replace("'{design}'", "'no_such_design.toml'"), "scenario.design",
     "no_such_design.toml"),
    ("no design", BASE.replace("design = '{design}'", ""), "scenario.design", "inline [design]"),
    ("design file and inline design",
     BASE + "[[design.segment]]\nlength = 0.02\ndiameter = 0.006\n", "scenario.design", "not both"),
    ("syntax error", BASE + "[[expect]\n", "<syntax>", "valid TOML"),
    ("design path at the top level", BASE.replace("[scenario]\ndesign = '{design}'", "design = '{design}'"),
     "design", "scenario.design"),
    ("missing rotating key", BASE + "rotating = { axis = [0, 0, 1], rate_deg = 1.0, initial = [1, 0, 0] }\n",
     "field.rotating.magnitude", "missing key"),
    ("missing obstacle size", BASE + "[[obstacle]]\nkind = 'box'\nposition = [0, 0, 0]\n", "obstacle[0].size",
     "missing key"),
    ("missing expect metric", BASE + "[[expect]]\nmax = 1.0\n", "expect[0].metric", "missing key"),
    ("insertion not a table", BASE.replace("[scenario]", "insertion = 5\n[scenario]"), "insertion", "a table"),
    ("nan expect time", BASE + "[[expect]]\nmetric = 'tip.x'\nat = nan\nmax = 1.0\n", "expect[0].at", "nan"),
]


@pytest.mark.parametrize("text, key, fragment", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_names_file_and_key(tmp_path, text, key, fragment):
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_scenario(path)
    exc = info.value
    assert exc.source == str(path)
    assert exc.key == key
    message = str(exc)
    assert message.startswith(f"{path}: {key}: expected ")
    assert fragment in message


def test_inline_design_errors_are_prefixed_with_design(tmp_path):
    text = ("[simulation]\nduration = 1.0\n[[design.segment]]\nlength = -0.02\ndiameter = 0.006\n")
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert info.value.source == str(path) and info.value.key == "design.segment[0].length"


def test_design_file_errors_name_the_design_file(tmp_path):
    design = tmp_path / "broken_design.toml"
    design.write_text("[[segment]]\nlength = 0.02\ndiameter = 0.006\nfoo = 1\n", encoding="utf-8")
    path = _write(tmp_path, BASE.replace("'{design}'", "'broken_design.toml'"))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert Path(info.value.source) == design and info.value.key == "segment[0].foo"


def test_design_path_is_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "designs").mkdir()
    (tmp_path / "designs" / "d.toml").write_bytes(TWO_SEGMENT.read_bytes())
    (tmp_path / "scenarios").mkdir()
    path = _write(tmp_path / "scenarios", BASE.replace("'{design}'", "'../designs/d.toml'"), "ok.toml")
    s = load_scenario(path)
    assert s.design_path.resolve() == (tmp_path / "designs" / "d.toml").resolve()


def test_missing_scenario_file(tmp_path):
    with pytest.raises(InputError) as info:
        load_scenario(tmp_path / "nope.toml")
    assert info.value.key == "<file>" and str(tmp_path / "nope.toml") in str(info.value)


# ----------------------------------------------------------------------------- the check command


def test_check_command_valid(capsys):
    from tentacle_sim.cli import main

    assert main(["check", str(FIXTURES / "full.toml")]) == 0
    out = capsys.readouterr().out
    assert "full_example" in out and "4 keyframes" in out and out.rstrip().endswith("valid")
    assert main(["check", str(FIXTURES / "full.toml"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["name"] == "full_example"
    assert summary["design"]["magnets"] == ["magnet_1", "magnet_2"]
    assert summary["steps"] == 4000 and summary["field"]["keyframes"] == 4
    assert [o["name"] for o in summary["obstacles"]] == ["wall", "capsule_1", "floor"]
    assert len(summary["expectations"]) == 3
    # Peak |B|: 20 mT keyframes plus the 5 mT rotating field, aligned (both along +x) at t = 1 s.
    assert summary["field"]["peak_magnitude"] == pytest.approx(0.025, rel=1e-9)
    assert summary["field"]["peak_time"] == pytest.approx(1.0)


def test_check_command_invalid(tmp_path, capsys):
    from tentacle_sim.cli import main

    path = _write(tmp_path, BASE.replace("duration = 2.0", "duration = -2.0"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: simulation.duration: expected" in err and "Traceback" not in err

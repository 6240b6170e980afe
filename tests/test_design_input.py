"""Bad design files end in one InputError naming file and key; the CLI exits 2 with no traceback."""

import copy
import math
import subprocess
import sys

import pytest

from helpers import DESIGNS
from tentacle_sim.design import load_design, parse_design
from tentacle_sim.errors import InputError

GOOD = {
    "tentacle": {"name": "t", "link_length": 1e-3},
    "segment": [{"length": 0.02, "diameter": 0.006}],
    "magnet": [{"position": 0.018, "direction": [1.0, 0.0, 0.0]}],
}


def broken(edit):
    table = copy.deepcopy(GOOD)
    edit(table)
    return table


CASES = [
    ("unknown key", lambda t: t["segment"][0].update(lenght=0.02), "segment[0].lenght"),
    ("missing key", lambda t: t["segment"][0].pop("length"), "segment[0].length"),
    ("negative length", lambda t: t["segment"][0].update(length=-0.02), "segment[0].length"),
    ("NaN length", lambda t: t["segment"][0].update(length=math.nan), "segment[0].length"),
    ("magnet outside", lambda t: t["magnet"][0].update(position=0.0195), "magnet[0].position"),
    ("overlapping magnets", lambda t: t["magnet"].append({"position": 0.016, "direction": [1, 0, 0]}),
     "position"),
    ("zero direction", lambda t: t["magnet"][0].update(direction=[0, 0, 0]), "magnet[0].direction"),
    ("no segments", lambda t: t.pop("segment"), "segment"),
    ("odd helices", lambda t: t["segment"][0].update(
        reinforcement={"helices": 3, "angle_deg": 85, "fiber": "PLA", "fiber_diameter": 4e-4}),
     "segment[0].reinforcement.helices"),
    ("unknown helix layout", lambda t: t["segment"][0].update(
        reinforcement={"helices": 2, "angle_deg": 85, "fiber": "PLA", "fiber_diameter": 4e-4,
                       "layout": "braided"}),
     "segment[0].reinforcement.layout"),
    ("unknown grade", lambda t: t["magnet"][0].update(grade="N99"), "magnet[0].grade"),
    ("top-level typo", lambda t: t.update(magnets=[]), "magnets"),
]


@pytest.mark.parametrize("name,edit,key", CASES, ids=[c[0] for c in CASES])
def test_bad_design_names_file_and_key(name, edit, key):
    with pytest.raises(InputError) as info:
        parse_design(broken(edit), "bad.toml")
    message = str(info.value)
    assert message.startswith("bad.toml: ")
    assert key in message
    assert "expected" in message and "found" in message


def test_shipped_designs_load():
    for path in DESIGNS.glob("*.toml"):
        assert load_design(path).total_length > 0


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "tentacle_sim.cli", *args], capture_output=True, text=True,
                          timeout=120)


def test_cli_bad_design_exits_2_with_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[tentacle]\nname = "x"\n[[segment]]\nlength = -1.0\ndiameter = 0.006\n')
    proc = run_cli("static", str(path))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    assert "bad.toml" in proc.stderr and "segment[0].length" in proc.stderr


def test_cli_malformed_toml_and_missing_file(tmp_path):
    path = tmp_path / "syntax.toml"
    path.write_text("[tentacle\n")
    for target in (str(path), str(tmp_path / "missing.toml")):
        proc = run_cli("static", target)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_cli_negative_numbers_parse_as_values():
    proc = run_cli("sweep", "--from", "-2e-3", "--to", "2e-3", "--step", "1e-3", "--json")
    assert proc.returncode == 0, proc.stderr
    import json

    points = json.loads(proc.stdout)["points"]
    assert [round(p["B"], 6) for p in points] == [-0.002, -0.001, 0.0, 0.001, 0.002]


def test_cli_nan_field_is_bad_input():
    proc = run_cli("static", "--field", "nan", "0", "0")
    assert proc.returncode == 2 and "--field" in proc.stderr and "Traceback" not in proc.stderr


MORE_CASES = [
    ("huge direction", lambda t: t["magnet"][0].update(direction=[1e200, 1e200, 0.0]), None),
    ("tiny direction", lambda t: t["magnet"][0].update(direction=[1e-200, 1e-200, 0.0]), None),
    ("too many links", lambda t: t["tentacle"].update(link_length=1e-6), "tentacle.link_length"),
    ("magnet reaching into a thinner segment", lambda t: t.update(
        segment=[{"length": 0.02, "diameter": 0.006}, {"length": 0.02, "diameter": 0.002}],
        magnet=[{"position": 0.0195, "direction": [1, 0, 0]}]), "magnet[0].diameter"),
]


@pytest.mark.parametrize("name,edit,key", MORE_CASES, ids=[c[0] for c in MORE_CASES])
def test_more_design_edge_cases(name, edit, key):
    import numpy as np

    if key is None:  # extreme but valid: the direction is normalized without overflow
        design = parse_design(broken(edit), "edge.toml")
        assert np.allclose(design.magnets[0].direction, [2 ** -0.5, 2 ** -0.5, 0.0])
        return
    with pytest.raises(InputError) as info:
        parse_design(broken(edit), "edge.toml")
    assert key in str(info.value)


def test_cli_rejects_negative_seed_undecodable_file_and_absurd_field(tmp_path):
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b"\xff\xfe[tentacle]\n")
    for args, word in ((["static", "--seed", "-1", "--field-error", "0.02"], "--seed"),
                       (["static", str(latin)], "UTF-8"),
                       (["static", "--field", "20", "0", "0"], "--field"),
                       (["sweep", "--step", "1e-320"], "--step"),
                       (["static", "--field", "0", "0.02", "0", "--critical"], "direction")):
        proc = run_cli(*args)
        assert proc.returncode == 2 and word in proc.stderr and "Traceback" not in proc.stderr, args


def test_sweep_always_includes_the_endpoint():
    import json

    proc = run_cli("sweep", "--from", "0", "--to", "0.02", "--step", "0.03", "--json")
    assert proc.returncode == 0
    assert [p["B"] for p in json.loads(proc.stdout)["points"]] == [0.0, 0.02]

"""Bad design files end in one InputError naming file and key; the CLI exits 2 with no traceback."""

import copy
import math
import subprocess
import sys

import pytest

from helpers import DESIGNS
from tentacle_sim.design.reader import load_design, parse_design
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


def _magnet(position, **extra):
    return {"position": position, "direction": [1.0, 0.0, 0.0], **extra}


def _elastomer(**extra):
    return {"yeoh": [1e4, 0.0, 0.0], "bulk_modulus": 1e6, "density": 1000.0, **extra}


def _reinforced(**extra):
    return {"helices": 2, "angle_deg": 85, "fiber": "PLA", "fiber_diameter": 4e-4, **extra}


BOUND_CASES = [
    ("tiny magnet diameter", lambda t: t["magnet"][0].update(diameter=5e-324), "magnet[0].diameter", "1e-06"),
    ("tiny magnet length", lambda t: t["magnet"][0].update(length=5e-324), "magnet[0].length", "1e-06"),
    ("tiny magnet density", lambda t: t["magnet"][0].update(density=5e-324), "magnet[0].density", "[1, "),
    ("huge magnet density", lambda t: t["magnet"][0].update(density=1e308), "magnet[0].density", "1e+308"),
    ("tiny elastomer density", lambda t: t.update(elastomer=_elastomer(density=5e-324)), "elastomer.density",
     "[1, "),
    ("tiny segment length", lambda t: t["segment"][0].update(length=9e-7), "segment[0].length", "1e-06"),
    ("tiny segment diameter", lambda t: t["segment"][0].update(diameter=9e-7), "segment[0].diameter", "1e-06"),
    ("huge segment length", lambda t: t["segment"][0].update(length=1e300), "segment[0].length", "100"),
    ("tiny link length", lambda t: t["tentacle"].update(link_length=9e-7), "tentacle.link_length", "1e-06"),
    ("huge Yeoh C1", lambda t: t.update(elastomer=_elastomer(yeoh=[1e308, 0, 0])), "elastomer.yeoh", "1e+12"),
    ("huge Yeoh C3", lambda t: t.update(elastomer=_elastomer(yeoh=[1e4, 0, -1e308])), "elastomer.yeoh",
     "1e+12"),
    ("tiny Yeoh C1", lambda t: t.update(elastomer=_elastomer(yeoh=[5e-324, 0, 0])), "elastomer.yeoh", "C1"),
    ("huge bulk modulus", lambda t: t.update(elastomer=_elastomer(bulk_modulus=1e308)),
     "elastomer.bulk_modulus", "1e+12"),
    ("huge remanence", lambda t: t["magnet"][0].update(remanence=1e308), "magnet[0].remanence", "2] T"),
    ("remanence above 2 T", lambda t: t["magnet"][0].update(remanence=2.5), "magnet[0].remanence", "2] T"),
    ("huge segment magnetization", lambda t: t["segment"][0].update(
        magnetization={"remanence": 1e308, "direction": [0, 0, 1]}), "segment[0].magnetization.remanence", "2] T"),
    ("huge fibre modulus", lambda t: t["segment"][0].update(reinforcement=_reinforced(fiber_modulus=1e308)),
     "segment[0].reinforcement.fiber_modulus", "1e+13"),
    ("tiny fibre diameter", lambda t: t["segment"][0].update(reinforcement=_reinforced(fiber_diameter=5e-324)),
     "segment[0].reinforcement.fiber_diameter", "1e-06"),
    ("huge EI", lambda t: t["segment"][0].update(stiffness={"EI": 1e308, "GJ": 1e-6}),
     "segment[0].stiffness.EI", "1e+12"),
    ("tiny GJ", lambda t: t["segment"][0].update(stiffness={"EI": 1e-6, "GJ": 5e-324}),
     "segment[0].stiffness.GJ", "1e-30"),
    ("huge damping time", lambda t: t["tentacle"].update(damping_time=1e308), "tentacle.damping_time", "1000"),
    ("far base", lambda t: t["tentacle"].update(base_position=[1e300, 0, 0]), "tentacle.base_position", "within 10 m"),
    ("magnets covering the tentacle", lambda t: t.update(
        segment=[{"length": 0.004, "diameter": 0.006}], magnet=[_magnet(0.002, length=0.004)]),
     "magnet[0].length", "elastic"),
    ("two magnets covering the tentacle", lambda t: t.update(
        segment=[{"length": 0.004, "diameter": 0.006}], magnet=[_magnet(0.003, length=0.002),
                                                                _magnet(0.001, length=0.002)]),
     "magnet[1].length", "elastic"),
    ("sub-micrometre gap at the tip", lambda t: t["magnet"][0].update(position=0.0184 - 5e-7),
     "magnet[0].position", "1e-06 m from"),
    ("sub-micrometre gap at the clamp", lambda t: t["magnet"][0].update(position=0.0016 + 1e-9),
     "magnet[0].position", "1e-06 m from"),
    ("sub-micrometre gap between magnets", lambda t: t["magnet"].append(_magnet(0.018 - 0.0032 - 1e-8)),
     "magnet[1].position", "1e-06 m from"),
    ("sub-micrometre gap at a segment boundary", lambda t: t.update(
        segment=[{"length": 0.01, "diameter": 0.006}] * 2, magnet=[_magnet(0.01 - 0.0016 - 3e-7)]),
     "magnet[0].position", "1e-06 m from"),
]


@pytest.mark.parametrize("name,edit,key,words", BOUND_CASES, ids=[c[0] for c in BOUND_CASES])
def test_degenerate_sizes_and_magnitudes_are_refused_naming_the_key(name, edit, key, words):
    message = _refusal(edit, "bad.toml", key)
    assert words in message and "found" in message, message


def _refusal(edit, source: str, key: str) -> str:
    """The message `parse_design` refuses the edited design with, checked to name `source` and `key`."""
    with pytest.raises(InputError) as info:
        parse_design(broken(edit), source)
    message = str(info.value)
    assert message.startswith(f"{source}: {key}: expected "), message
    return message


RESERVED = ["clamp", "clamped", "carriage", "introducer", "tip", "world", "field", "tentacle",
            "desired_path", "obstacle_x", "obstacle_wall", "link_3", "link_0"]


@pytest.mark.parametrize("name", RESERVED)
def test_reserved_magnet_names_are_refused(name):
    with pytest.raises(InputError) as info:
        parse_design(broken(lambda t: t["magnet"][0].update(name=name)), "bad.toml")
    assert "magnet[0].name" in str(info.value) and "not " in str(info.value)


@pytest.mark.parametrize("name", ["a/b", "a b", "a.b", "a-b", "1magnet", "_m", "", "ä", "x" * 65, 3])
def test_magnet_names_outside_the_identifier_rule_are_refused(name):
    with pytest.raises(InputError) as info:
        parse_design(broken(lambda t: t["magnet"][0].update(name=name)), "bad.toml")
    message = str(info.value)
    assert "magnet[0].name" in message and "[A-Za-z][A-Za-z0-9_]*" in message


def test_a_very_long_name_is_cut_in_the_message():
    with pytest.raises(InputError) as info:
        parse_design(broken(lambda t: t["magnet"][0].update(name="x" * 100000)), "bad.toml")
    assert len(str(info.value)) < 400 and "100002 characters" in str(info.value)


def test_good_magnet_names_pass_and_duplicates_are_refused():
    design = parse_design(broken(lambda t: t["magnet"].append(_magnet(0.01, name="Upper_2"))), "ok.toml")
    assert [m.name for m in design.magnets] == ["Upper_2", "magnet_2"]
    for names, key in ((("a_b", "a_b"), "magnet[1].name"), ((None, "magnet_2"), "magnet[1].name"),
                       (("magnet_1", None), "magnet[0].name")):
        table = broken(lambda t: t["magnet"].append(_magnet(0.01)))
        for m, name in zip(table["magnet"], names):
            if name is not None:
                m["name"] = name
        with pytest.raises(InputError) as info:
            parse_design(table, "dup.toml")
        assert key in str(info.value) and "unique" in str(info.value), names


def test_magnets_flush_with_clamp_tip_boundaries_and_each_other_are_valid():
    from tentacle_sim.chain.builder import CLAMP, build_chain

    table = broken(lambda t: t.update(
        segment=[{"length": 0.01, "diameter": 0.006}, {"length": 0.0032, "diameter": 0.006},
                 {"length": 0.01, "diameter": 0.006}],
        magnet=[_magnet(0.0016), _magnet(0.0048), _magnet(0.0116), _magnet(0.0232 - 0.0016)]))
    design = parse_design(table, "ok.toml")  # at the clamp, touching it, spanning segment[1], at the tip
    chain = build_chain(design)
    assert chain.layout.magnet_bodies[:2] == (CLAMP, CLAMP)
    assert all(b >= 0 for b in chain.layout.magnet_bodies[2:])
    # one micrometre of elastomer is enough for a stretch of its own
    parse_design(broken(lambda t: t["magnet"][0].update(position=0.0016 + 1e-6)), "ok.toml")


BODY_CASES = [
    ("1000 tiny segments", lambda t: t.update(segment=[{"length": 2e-5, "diameter": 0.006}] * 1000, magnet=[]),
     "segment", "at most 400 segments"),
    ("1000 magnets", lambda t: t.update(segment=[{"length": 4.0, "diameter": 0.006}],
                                        magnet=[_magnet(0.002 + 0.0035 * i) for i in range(1000)]),
     "magnet", "at most 400 magnets"),
    ("fine links", lambda t: t["tentacle"].update(link_length=2e-5), "tentacle.link_length", "makes 840"),
    ("300 magnets at 1 mm links", lambda t: t.update(segment=[{"length": 1.2, "diameter": 0.006}],
                                                     magnet=[_magnet(0.002 + 0.0035 * i) for i in range(300)]),
     "tentacle.link_length", "at most 400 bodies"),
    ("many stretches", lambda t: t.update(segment=[{"length": 0.01, "diameter": 0.006}] * 250,
                                          magnet=[_magnet(0.005 + 0.01 * i) for i in range(250)]),
     "magnet", "elastic stretches"),
]


@pytest.mark.parametrize("name,edit,key,words", BODY_CASES, ids=[c[0] for c in BODY_CASES])
def test_designs_with_too_many_bodies_are_refused(name, edit, key, words):
    assert words in _refusal(edit, "big.toml", key)


def test_body_count_matches_the_layout_and_the_suggested_link_length_fits():
    from tentacle_sim.chain.builder import chain_layout
    from tentacle_sim.design.discretization import body_count
    from tentacle_sim.design.limits import MAX_BODIES

    for table in (GOOD, broken(lambda t: t.update(segment=[{"length": 0.01, "diameter": 0.006}] * 3,
                                                  magnet=[_magnet(0.0016), _magnet(0.015), _magnet(0.0284)]))):
        design = parse_design(table, "ok.toml")
        assert body_count(design) == len(chain_layout(design).bodies)
    with pytest.raises(InputError) as info:
        parse_design(broken(lambda t: t["tentacle"].update(link_length=2e-5)), "big.toml")
    suggested = float(str(info.value).split(">= ")[1].split(" m")[0])
    design = parse_design(broken(lambda t: t["tentacle"].update(link_length=suggested)), "ok.toml")
    assert MAX_BODIES - 5 < body_count(design) <= MAX_BODIES


def test_a_link_length_given_after_parsing_is_refused_when_the_chain_is_built():
    import dataclasses

    from tentacle_sim.chain.builder import build_chain

    design = dataclasses.replace(parse_design(GOOD, "ok.toml"), link_length=1e-5)
    with pytest.raises(InputError) as info:
        build_chain(design)
    assert "tentacle.link_length" in str(info.value) and "400 bodies" in str(info.value)


def test_thin_designs_build_although_their_links_are_lighter_than_mujoco_allows():
    from tentacle_sim.chain.builder import MIN_BODY_MASS, build_chain

    for length, diameter, link in ((0.02, 3e-4, 1e-3), (1e-3, 1e-5, 1e-5), (1e-4, 1e-6, 1e-6)):
        design = parse_design({"tentacle": {"link_length": link},
                               "segment": [{"length": length, "diameter": diameter}]}, "thin.toml")
        chain = build_chain(design)
        assert chain.model.body_inertia[chain.body_ids].min() >= MIN_BODY_MASS


def test_cli_refuses_a_reserved_magnet_name_with_one_line(tmp_path):
    path = tmp_path / "named.toml"
    path.write_text('[[segment]]\nlength = 0.02\ndiameter = 0.006\n'
                    '[[magnet]]\nname = "tip"\nposition = 0.018\ndirection = [1, 0, 0]\n')
    proc = run_cli("static", str(path))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "magnet[0].name" in proc.stderr

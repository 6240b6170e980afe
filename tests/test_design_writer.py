"""Designs written by `planning.design_writer` parse back to the same design, field by field."""

import dataclasses
import math
import tomllib

import numpy as np
import pytest

from tentacle_sim.design.stiffness import resolve_stiffness

from helpers import DESIGNS
from tentacle_sim.constants import MAGNET_GRADES
from tentacle_sim.design.model import Design, Magnetization, MagnetSpec, Reinforcement, SegmentSpec, Stiffness, euler_xyz_to_quat
from tentacle_sim.design.reader import load_design, parse_design
from tentacle_sim.materials import ELASTOMERS, Elastomer
from tentacle_sim.design.writer import design_table, design_toml, write_design


def assert_same(a, b, path="design"):
    """Exact equality of two designs' fields (Design.source aside; the clamp quaternion to 1e-12, up to sign)."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), path
        for f in dataclasses.fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if isinstance(a, Design) and f.name == "source":
                continue
            if isinstance(a, Design) and f.name == "base_quaternion":
                x, y = np.asarray(x), np.asarray(y)
                np.testing.assert_allclose(y * np.sign(np.dot(x, y)), x, rtol=0, atol=1e-12, err_msg=path)
                continue
            assert_same(x, y, f"{path}.{f.name}")
    elif isinstance(a, (tuple, list)) and not isinstance(a, np.ndarray):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(b, a, err_msg=path)
    else:
        assert a == b and type(a) is type(b) or (isinstance(a, float) and float(a) == b), (path, a, b)


def reparse(design, **kw):
    return parse_design(tomllib.loads(design_toml(design, **kw)), "x")


@pytest.mark.parametrize("path", sorted(DESIGNS.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_designs_round_trip(path):
    design = load_design(path)  # loaded designs carry their resolved section stiffness
    assert_same(design, resolve_stiffness(reparse(design)))


def custom_design():
    custom = Elastomer("soft", (np.float64(5e3), np.float64(-30.0), np.float64(4.5)), np.float64(1.7e5),
                       np.float64(1100.0))
    eco = ELASTOMERS["ecoflex-00-30"]
    f = np.float64
    segments = (
        SegmentSpec(0, 0.0, f(0.015), f(0.006), eco, Stiffness(f(6.25e-6), f(4.33e-6), f(7.1e-6), "override")),
        SegmentSpec(1, 0.015, f(0.01), f(0.006), eco,
                    reinforcement=Reinforcement(2, f(math.radians(37.3)), None, f(3e-4), f(3.3e9), f(2.1e-3),
                                                "coincident")),
        SegmentSpec(2, 0.025, f(0.0125), f(0.005), custom,
                    magnetization=Magnetization(f(0.1), np.array([0.6, 0.0, 0.8]))),
    )
    magnets = (
        MagnetSpec("upper", f(0.012), np.array([0.0, 0.0, 1.0]), f(3.2e-3), f(3.2e-3), MAGNET_GRADES["N42"]),
        MagnetSpec("distal", f(0.035), np.array([0.48, -0.6, 0.64]), f(2e-3), f(4e-3), f(1.234), f(7600.0)),
    )
    return Design("custom", "code", f(1.5e-3), segments, magnets, np.array([0.01, -0.02, 0.3]),
                  euler_xyz_to_quat(np.radians([10.0, 20.0, 30.0])), f(0.035))


def test_custom_design_round_trips():
    design = custom_design()
    table = design_table(design)
    assert table["tentacle"]["base_euler_deg"] == pytest.approx([10.0, 20.0, 30.0], abs=1e-12)
    assert table["elastomer"] == {"name": "ecoflex-00-30"}
    assert [("elastomer" in s) for s in table["segment"]] == [False, False, True]
    assert table["segment"][2]["elastomer"]["yeoh"] == [5e3, -30.0, 4.5]
    assert table["magnet"][0]["grade"] == "N42" and "remanence" not in table["magnet"][0]
    assert table["magnet"][1]["remanence"] == 1.234 and table["magnet"][1]["density"] == 7600.0
    assert "density" not in table["magnet"][0]
    assert table["segment"][1]["reinforcement"]["fiber_modulus"] == 3.3e9
    assert_same(design, reparse(design))


def test_derived_stiffness_and_default_fiber_modulus_not_written():
    design = load_design(DESIGNS / "two_segment_reinforced.toml")
    seg = dataclasses.replace(design.segments[0], stiffness=Stiffness(1e-5, 2e-5, None, "homogenization"))
    table = design_table(dataclasses.replace(design, segments=(seg,) + design.segments[1:]))
    assert "stiffness" not in table["segment"][0]
    assert table["segment"][0]["reinforcement"] == {"helices": 2, "angle_deg": 85.0, "fiber": "PLA",
                                                    "fiber_diameter": 400e-6}


def test_most_common_elastomer_is_the_default():
    design = custom_design()
    other = design.segments[2].elastomer
    segs = tuple(dataclasses.replace(s, elastomer=other) for s in design.segments[:2]) + design.segments[2:]
    design = dataclasses.replace(design, segments=segs)
    table = design_table(design)
    assert table["elastomer"]["name"] == "soft" and all("elastomer" not in s for s in table["segment"])
    assert_same(design, reparse(design))


def test_name_override_and_header():
    design = load_design(DESIGNS / "single_segment_20mm.toml")
    text = design_toml(design, name="optimized", header="Optimized directions\nseed 3")
    assert text.startswith("# Optimized directions\n# seed 3\n")
    assert tomllib.loads(text)["tentacle"]["name"] == "optimized"
    assert reparse(design, name="optimized").name == "optimized"
    assert reparse(design).name == "single_segment_20mm"


def test_write_design_reads_back(tmp_path):
    design = custom_design()
    path = tmp_path / "saved.toml"
    write_design(design, path, name="saved", header="written by the planner")
    assert path.read_text(encoding="utf-8").startswith("# written by the planner\n")
    loaded = load_design(path)
    assert loaded.name == "saved"
    assert_same(resolve_stiffness(dataclasses.replace(design, name="saved")), loaded)


def test_parsed_directions_and_angles_round_trip_exactly():
    rng = np.random.default_rng(7)
    for _ in range(50):
        v, w = rng.normal(size=3), rng.normal(size=3)
        design = parse_design({
            "segment": [{"length": 0.02, "diameter": 0.006, "magnetization": {"remanence": 0.2, "direction": list(v)}},
                        {"length": 0.02, "diameter": 0.006,
                         "reinforcement": {"helices": 4, "angle_deg": float(rng.uniform(1, 90)), "fiber": "PLA",
                                           "fiber_diameter": 4e-4}}],
            "magnet": [{"position": 0.03, "direction": list(w)}],
            "tentacle": {"base_euler_deg": list(rng.uniform(-180, 180, size=3))},
        }, "random")
        assert_same(design, reparse(design))


def test_magnet_interaction_off_round_trips_and_default_is_not_written():
    design = custom_design()
    assert "magnet_interaction" not in design_table(design)["tentacle"]  # default: files unchanged
    off = dataclasses.replace(design, magnet_interaction=False)
    assert design_table(off)["tentacle"]["magnet_interaction"] is False
    assert reparse(off).magnet_interaction is False

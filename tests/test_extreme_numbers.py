"""Extreme numbers (1.7e308, 5e-324, 1e-320) in scenario files and on the command line end in one
InputError naming the key, never in arithmetic that overflows (issue: layout and bad input)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tentacle_sim.cli import main
from tentacle_sim.errors import InputError
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.scenario.reader import load_scenario
from tentacle_sim.shipped import DESIGNS_DIR

BASE = f"""
[scenario]
design = "{DESIGNS_DIR / 'two_segment_unreinforced.toml'}"

[simulation]
timestep = 5e-3
duration = 0.5
record_interval = 0.04
link_length = 2e-3

[field]
keyframes = [[0.0, 0.010, 0.0, 0.0]]

[field.error]
relative = 0.02
seed = 2
"""


@pytest.mark.parametrize("old, new, key", [
    ("record_interval = 0.04", "record_interval = 1.7e308", "simulation.record_interval"),
    ("link_length = 2e-3", "link_length = 5e-324", "simulation.link_length"),
    ("link_length = 2e-3", "link_length = 1.7e308", "simulation.link_length"),
    ("timestep = 5e-3", "timestep = 5e-324", "simulation.duration"),
    ("seed = 2", "seed = 2\nnoise_interval = 5e-324", "field.error.noise_interval"),
    ("relative = 0.02", "relative = 1.7e308", "field.error.relative"),
    ("relative = 0.02", "relative = 1.5", "field.error.relative"),
])
def test_scenario_extremes_are_refused_by_their_bound(tmp_path, old, new, key):
    path = tmp_path / "s.toml"
    assert old in BASE
    path.write_text(BASE.replace(old, new))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert info.value.key == key


def test_field_error_refuses_what_readers_refuse():
    """The bound lives on `FieldError`; scenario files and the command line only translate it."""
    for kwargs in ({"relative": 1.5}, {"noise": -0.1}, {"noise_interval": 5e-324}, {"relative": float("nan")}):
        with pytest.raises(ValueError, match="FieldError"):
            FieldError(**kwargs)
    FieldError(relative=1.0, noise=1.0, noise_interval=1e-6)  # the bounds themselves are valid


@pytest.mark.parametrize("direction", [["1e308", "1e308", "0"], ["1e-320", "0", "0"], ["1e308", "-1e308", "1e308"]])
def test_sweep_direction_extremes_are_normalized_without_overflow(capsys, direction):
    import json

    assert main(["sweep", "--direction", *direction, "--to", "0.002", "--step", "0.002", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    d = np.array([float(x) for x in direction])
    expected = d / np.abs(d).max()
    np.testing.assert_allclose(out["direction"], expected / np.linalg.norm(expected), rtol=0, atol=1e-15)


@pytest.mark.parametrize("args, option", [
    (["sweep", "--direction", "0", "0", "0"], "--direction"),
    (["ensemble", "--field-error", "1.5", "x.toml"], "--field-error"),
    (["static", "--field", "1e308", "0", "0"], "--field"),
])
@pytest.mark.filterwarnings("error")
def test_cli_extremes_exit_2_naming_the_option(capsys, args, option):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and re.search(re.escape(option), err), err


@pytest.mark.parametrize("args, option", [
    (["--diameter", "1e300"], "--diameter"),
    (["--angle-deg", "1e-6"], "mesh"),
    (["--cache-dir", __file__], "--cache-dir"),
])
def test_homogenize_refuses_before_any_work(capsys, args, option):
    """A 1e300 m section, a fibre at 1e-6 deg (a cell metres long: billions of fibre nodes) and a
    cache folder that is a file are refused up front, not after minutes of FE or a 20 GiB
    allocation."""
    import time

    base = {"--helices": "2", "--angle-deg": "85", "--fiber": "PLA", "--fiber-diameter": "4e-4"}
    for k, v in zip(args[::2], args[1::2]):
        base[k] = v
    argv = ["homogenize", "--no-cache"] + [x for kv in base.items() for x in kv]
    tic = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - tic < 10.0
    err = capsys.readouterr().err
    assert "Traceback" not in err and option in err, err


def test_superlu_is_refused_a_cell_it_cannot_solve_and_told_the_remedy():
    """Without PARDISO, a default-mesh cell (about 80k unknowns: more than 14 min and 10 GB with
    SuperLU) is refused before any array, naming the [fe] extra and a coarser mesh; the coarse mesh
    passes."""
    from tentacle_sim.homogenization.cell import SUPERLU_MAX_UNKNOWNS, cell_size, check_cell_size
    from tentacle_sim.homogenization.section import make_design
    from tentacle_sim.materials import ELASTOMERS

    design = make_design(ELASTOMERS["ecoflex-00-30"], helices=2, angle=np.radians(61.3), fiber_diameter=2e-4,
                         fiber_modulus=1e9)
    size = cell_size(design, "default")
    assert size.unknowns > SUPERLU_MAX_UNKNOWNS
    with pytest.raises(InputError, match=r"tentacle_sim\[fe\].*--mesh coarse"):
        check_cell_size(size, superlu=True, source="test")
    check_cell_size(size, superlu=False, source="test")  # PARDISO takes it
    check_cell_size(cell_size(design, "coarse"), superlu=True, source="test")


def test_cell_size_counts_the_mesh_it_builds():
    """The arithmetic estimate equals the built mesh: 79,256 solid unknowns for the prototype at the
    default level (the convergence table), and the fibre nodes helix_fibers makes."""
    from tentacle_sim.homogenization.cell import cell_size, helix_fibers
    from tentacle_sim.homogenization.section import make_design
    from tentacle_sim.materials import ELASTOMERS

    design = make_design(ELASTOMERS["ecoflex-00-30"], helices=2, angle=np.radians(85), fiber_diameter=4e-4,
                         fiber="PLA")
    size = cell_size(design, "default")
    assert size.unknowns == 79_256
    _, fibers = helix_fibers(design, size.segment)
    assert size.fiber_nodes == pytest.approx(sum(len(f.points) - 1 for f in fibers), abs=len(fibers))


def test_a_helix_count_beyond_the_float_range_is_refused(tmp_path, capsys):
    """helices = 10**400 in a design's reinforcement: its bound refuses it before any float
    arithmetic (it ended in OverflowError: int too large to convert to float)."""
    text = (DESIGNS_DIR / "single_segment_20mm.toml").read_text().replace(
        "[[segment]]\n", '[[segment]]\nreinforcement = { helices = ' + "1" + "0" * 400
        + ', angle_deg = 85, fiber = "PLA", fiber_diameter = 4e-4 }\n', 1)
    path = tmp_path / "big.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "reinforcement.helices" in err, err

"""What homogenization refuses before any work, and the solver a default install gets.

Bad input that used to get through (an integer helix count beyond float range, a 1e300 m section,
a fibre at 1e-6 deg, a cache folder that is a file) ends in one line naming the option and exit
code 2, before any FE; a cell over the time or memory budget is announced before the work, one
over the machine's memory refused; and the layered solver (SciPy only, the default without
PARDISO) agrees with the direct solvers to its tolerance."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest

from tentacle_sim.cli import main
from tentacle_sim.errors import InputError, NotAvailableError
from tentacle_sim.homogenization import cache, cost, fe, layered, solver
from tentacle_sim.homogenization.reinforcement import HelixReinforcement, table_keys
from tentacle_sim.homogenization.section import homogenize, homogenize_design, make_design
from tentacle_sim.materials import ELASTOMERS

ECO = ELASTOMERS["ecoflex-00-30"]
CELL_61 = dict(helices=2, angle=math.radians(61.3), fiber_diameter=200e-6, fiber_modulus=1e9)
"""The design of the issue: 2 helices at 61.3 deg, 200 um fibres of 1 GPa."""

AGREEMENT = 1e-8
"""Largest relative difference between the layered solver and a direct one in EA, EI1, EI2, GJ
(measured: 1e-12 to 2e-13; layered.RTOL is 1e-11 on the residual)."""

BASE = ["homogenize", "--no-cache", "--helices", "2", "--angle-deg", "61.3",
        "--fiber-diameter", "2e-4", "--fiber-modulus", "1e9"]


def _set(argv: list[str], option: str, value: str) -> list[str]:
    argv = list(argv)
    if option in argv:
        argv[argv.index(option) + 1] = value
    else:
        argv += [option, value]
    return argv


@pytest.fixture
def no_fe(monkeypatch):
    """Any FE solve fails the test: what is refused must be refused before it."""
    def forbidden(*args, **kwargs):
        raise AssertionError("the FE solve started")

    monkeypatch.setattr(fe, "solve_cell", forbidden)
    monkeypatch.setattr(fe, "_assemble_solid", forbidden)


def _one_line_exit_2(capsys, argv, option):
    tic = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - tic < 10.0
    err = capsys.readouterr().err
    assert "Traceback" not in err and option in err, err
    assert len(err.strip().splitlines()) == 1, err
    return err


@pytest.mark.parametrize("option, value, also", [
    ("--helices", str(10**400), "even integer in [0, 1000]"),
    ("--diameter", "1e300", "[1e-05, 0.1] m"),
    ("--angle-deg", "1e-6", "at most"),
    ("--fiber-modulus", "1e400", "fibre modulus"),
])
def test_the_cli_refuses_before_any_work_naming_the_option(capsys, no_fe, option, value, also):
    err = _one_line_exit_2(capsys, _set(BASE, option, value),
                           "--mesh" if option == "--angle-deg" else option)
    assert also in err
    if option == "--angle-deg":  # the estimate and the limit, not a 20 GiB allocation
        assert "unknowns" in err and "fibre nodes" in err and "found <about" in err


def test_a_cache_dir_that_is_a_file_is_refused_before_any_work(capsys, no_fe, tmp_path):
    a_file = tmp_path / "stiffness.json"
    a_file.write_text("{}")
    for folder in (a_file, a_file / "below"):
        _one_line_exit_2(capsys, _set(BASE, "--cache-dir", str(folder)), "--cache-dir")
    with pytest.raises(InputError, match="cache_dir"):
        cache.cached_homogenize(ECO, cache_dir=a_file, **CELL_61)


def test_the_real_command_line_exits_2_with_one_line():
    proc = subprocess.run([sys.executable, "-m", "tentacle_sim.cli", *_set(BASE, "--helices", str(10**400))],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2 and "--helices" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_one_definition_of_a_reinforcement_names_the_key_of_its_table():
    keys = table_keys("segment[0].reinforcement")
    bad = {"helices": 10**400, "fiber_modulus": 10**400, "fiber_diameter": 1e300,
           "layout": "braided", "fiber_model": "rope", "fiber_poisson": 0.5, "angle": 0.0}
    for field, value in bad.items():
        spec = HelixReinforcement(**{**CELL_61, field: value})
        (problem, *_) = spec.problems()
        assert problem.field == field
        with pytest.raises(InputError) as err:
            spec.validate("design.toml", keys)
        assert err.value.key == keys[field] and str(err.value).startswith("design.toml: ")
    assert HelixReinforcement(**CELL_61).problems() == ()
    with pytest.raises(InputError, match=r"reinforcement\.helices"):
        cache.section_stiffness_for(ECO, {"helices": 10**400, "angle_deg": 61.3, "fiber_modulus": 1e9,
                                          "fiber_diameter": 2e-4})


def test_a_named_fibre_sets_modulus_and_poisson_ratio():
    from tentacle_sim.materials import FIBERS

    spec = HelixReinforcement(2, math.radians(85), 4e-4, fiber="PLA").validate()
    assert spec.fiber_modulus == FIBERS["PLA"].youngs_modulus
    assert spec.fiber_poisson == FIBERS["PLA"].poisson_ratio
    assert HelixReinforcement(2, math.pi / 2, 4e-4, 1e9).validate().layout == "coincident"


def test_auto_is_pardiso_where_installed_else_layered(monkeypatch):
    monkeypatch.delenv(solver.SOLVER_ENV, raising=False)
    monkeypatch.setattr(solver, "has_pardiso", lambda: False)
    assert solver.choose("auto") == "layered"
    with pytest.raises(NotAvailableError, match=r"tentacle_sim\[fe\]"):
        solver.choose("pardiso")
    monkeypatch.setattr(solver, "has_pardiso", lambda: True)
    assert solver.choose("auto") == "pardiso"
    monkeypatch.setenv(solver.SOLVER_ENV, "layered")
    assert solver.choose("auto") == "layered"
    monkeypatch.setenv(solver.SOLVER_ENV, "mumps")
    with pytest.raises(InputError, match=solver.SOLVER_ENV):
        solver.choose("auto")


def test_a_cell_beyond_the_budget_is_announced_before_the_work(monkeypatch, no_fe):
    """The prototype at 18 radial elements: about 3 min and 6 GB with the layered solver."""
    design = make_design(ECO, helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber="PLA")
    notes = []
    with pytest.raises(AssertionError, match="the FE solve started"):
        homogenize_design(design, mesh=18, solver="layered", notice=notes.append)
    (line,) = notes
    assert "unknowns" in line and "GB and" in line and "--mesh" in line and "tentacle_sim[fe]" in line
    with pytest.warns(cost.CostWarning):
        with pytest.raises(AssertionError):
            homogenize_design(design, mesh=18, solver="layered")
    notes.clear()  # the default mesh is within the budget: no note
    with pytest.raises(AssertionError):
        homogenize_design(make_design(ECO, **CELL_61), solver="layered", notice=notes.append)
    assert notes == []


def test_a_cell_over_the_memory_limit_is_refused_with_estimate_and_limit(monkeypatch, no_fe):
    monkeypatch.setenv(cost.MEMORY_ENV, "0.5")  # GiB
    with pytest.raises(InputError) as err:
        homogenize(ECO, **CELL_61, solver="layered", keys={"mesh": "--mesh"})
    msg = str(err.value)
    assert err.value.key == "--mesh" and "0.537 GB" in msg and "unknowns" in msg and "GB and" in msg


def test_the_default_cell_estimate_fits_the_budget_with_the_layered_solver():
    """What a default install gets for the issue's design at the default mesh: about 1 min and
    2.5 GB measured (cost.py); the estimate must stay within the 2 min, 4 GiB budget."""
    from tentacle_sim.homogenization.cell import cell_size

    design = make_design(ECO, **CELL_61)
    est = cost.estimate(design, cell_size(design, "default"), "layered")
    assert est.seconds < cost.BUDGET_SECONDS and est.bytes < cost.BUDGET_BYTES
    assert est.unknowns == 190_220


def _compare(kw, mesh, direct):
    design = make_design(ECO, **kw)
    ref = homogenize_design(design, mesh=mesh, solver=direct)
    new = homogenize_design(design, mesh=mesh, solver="layered")
    assert new.mesh["solver"].startswith("layered PCG") and new.mesh["n_dofs"] == ref.mesh["n_dofs"]
    for q in ("EA", "EI1", "EI2", "GJ"):
        assert getattr(new, q) == pytest.approx(getattr(ref, q), rel=AGREEMENT), q
    K0, K1 = np.array(ref.stiffness_matrix), np.array(new.stiffness_matrix)
    scale = np.sqrt(np.outer(np.diag(K0), np.diag(K0)))
    assert np.abs(K1 - K0).max() <= AGREEMENT * scale.max()
    return ref, new


def test_layered_agrees_with_superlu_on_a_small_cell():
    """Beam fibres at 85 deg on the coarse mesh: the prototype's 400 um PLA, and 100 um ones whose
    near field is slip springs; truss rings; no fibres. SciPy alone: runs on a default install."""
    _compare(dict(helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber="PLA"), "coarse",
             "superlu")
    ref, _ = _compare(dict(helices=2, angle=math.radians(85), fiber_diameter=1e-4, fiber_modulus=1e9),
                      "coarse", "superlu")
    assert ref.mesh["n_slip_nodes"] > 0
    _compare(dict(helices=2, angle=math.pi / 2, fiber_diameter=2e-4, fiber_modulus=1e9,
                  fiber_model="truss"), "coarse", "superlu")
    _compare({"helices": 0}, "coarse", "superlu")


@pytest.mark.slow
def test_layered_agrees_with_pardiso_on_the_issues_cell():
    pytest.importorskip("pypardiso")
    _compare(CELL_61, "coarse", "pardiso")


def test_a_mesh_that_is_not_layered_gets_a_direct_solve():
    from tentacle_sim.homogenization.mesh import build_cell_mesh

    cell = build_cell_mesh(3e-3, 1e-3, 4, 2, 4)
    inside = np.nonzero(np.isclose(cell.mesh.doflocs[2], cell.length / 2))[0][0]
    cell.mesh.doflocs[2, inside] += 1e-5  # one node off its plane
    basis, K, _ = fe._assemble_solid(cell, 1.0, 3.0, vector_basis=False)
    red, n_red, pinned, _ = fe._periodic_dofs(cell, cell.mesh.doflocs, basis.N // 3)
    with pytest.raises(layered.NotLayered):
        fe._layered_system(cell, K, red, n_red, pinned, [])
    sol = fe.solve_cell(cell, 1.0, 3.0, [], solver="layered")  # falls back to a direct solve
    assert sol.solver.startswith("SuperLU")

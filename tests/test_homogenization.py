"""Tests of the helix homogenization (FE) module. Every checked number is a closed form, a bound
or a self-consistency property, never a number copied from the code's own output."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from tentacle_sim.errors import InputError
from tentacle_sim.homogenization import (
    cached_homogenize,
    homogenize,
    make_design,
    section_stiffness_for,
    voigt_estimate,
)
from tentacle_sim.homogenization.fe import FiberPath, solve_cell
from tentacle_sim.homogenization.mesh import build_cell_mesh
from tentacle_sim.materials import ELASTOMERS

ECO = ELASTOMERS["ecoflex-00-30"]
MU, KAPPA = 2 * 17e3, 300e3
E_SIL = 9 * KAPPA * MU / (3 * KAPPA + MU)
R_SEC = 3e-3


# The coarse cell reproduces the closed forms to 2e-5 (EI), 5e-5 (EA), 1e-4 (GJ): the polygonal
# approximation of the circular section; tested at 2e-4.
CLOSED_FORM_REL = 2e-4


def test_unreinforced_matches_closed_form():
    res = homogenize(ECO, helices=0, mesh="coarse")
    assert res.EI1 == pytest.approx(E_SIL * math.pi * R_SEC**4 / 4, rel=CLOSED_FORM_REL)
    assert res.EI2 == pytest.approx(E_SIL * math.pi * R_SEC**4 / 4, rel=CLOSED_FORM_REL)
    assert res.GJ == pytest.approx(MU * math.pi * R_SEC**4 / 2, rel=CLOSED_FORM_REL)
    assert res.EA == pytest.approx(E_SIL * math.pi * R_SEC**2, rel=CLOSED_FORM_REL)
    assert res.EI0 == pytest.approx(E_SIL * math.pi * R_SEC**4 / 4, rel=1e-12)
    assert res.GJ0 == pytest.approx(MU * math.pi * R_SEC**4 / 2, rel=1e-12)


def test_straight_axial_fibres_closed_form():
    """Two fibres along z at (+-R, 0): EA += 2 E_f A_f, EI_y += 2 E_f A_f R^2, EI_x, GJ unchanged."""
    L, R, a, ea = 1.0e-3, 2.25e-3, 1e-4, 250.0
    cell = build_cell_mesh(R_SEC, L, 4, 2)
    base = solve_cell(cell, MU, KAPPA, []).stiffness
    z = np.linspace(0.0, L, 7)
    fibres = [FiberPath(np.stack([np.full_like(z, x), np.zeros_like(z), z], 1), ea, a)
              for x in (R, -R)]
    dk = solve_cell(cell, MU, KAPPA, fibres).stiffness - base
    assert dk[0, 0] == pytest.approx(2 * ea, rel=1e-6)
    assert dk[2, 2] == pytest.approx(2 * ea * R**2, rel=1e-6)
    assert abs(dk[1, 1]) < 1e-6 * ea * R**2
    assert abs(dk[3, 3]) < 1e-6 * ea * R**2


def test_truss_rings_leave_torsion_unchanged():
    """Pure twist of a circular rod is a rigid rotation of every plane ring: an axial-only (truss)
    ring is not strained, so GJ = GJ0 exactly, while bending stiffens (the rings resist the Poisson
    contraction). A bonded beam ring is not free: the twist shears the elastomer across the ring's
    section (gamma = tau R in the (phi, z) plane), which turns that section, so beam rings do stiffen
    torsion."""
    kw = dict(helices=2, angle=math.pi / 2, fiber_diameter=4e-4, fiber="PLA", mesh="coarse")
    res = homogenize(ECO, fiber_model="truss", **kw)
    assert res.GJ == pytest.approx(MU * math.pi * R_SEC**4 / 2, rel=CLOSED_FORM_REL)
    assert res.EI1 > 1.01 * res.EI0
    assert homogenize(ECO, fiber_model="beam", **kw).GJ > 1.05 * res.GJ0


def test_fe_below_voigt_bound_and_above_unreinforced():
    """Minimum potential energy: the FE stiffness lies between the matrix alone and the
    iso-strain (Voigt) field, which is one kinematically admissible field."""
    kw = dict(helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber="PLA")
    res = homogenize(ECO, mesh="coarse", **kw)
    v = voigt_estimate(make_design(ECO, **kw))
    for fe_val, v_val, base in ((res.EI1, v.EI, res.EI0), (res.EI2, v.EI, res.EI0),
                                (res.GJ, v.GJ, res.GJ0), (res.EA, v.EA, res.EA0)):
        assert base < fe_val < v_val


@pytest.mark.slow
def test_balanced_helices_have_no_extension_twist_coupling():
    # hands on one cylinder are mirror images: no extension-twist coupling (nested hands at
    # different radii do couple, a little, as a real build does)
    res = homogenize(ECO, helices=2, angle=math.radians(60), fiber_diameter=3e-4, fiber="PLA",
                     mesh="coarse", layout="coincident")
    K = np.array(res.stiffness_matrix)
    assert abs(K[0, 3]) < 1e-6 * math.sqrt(K[0, 0] * K[3, 3])


def test_cache_round_trip(tmp_path):
    kw = dict(helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber="PLA",
              mesh="coarse", cache_dir=tmp_path)
    first = cached_homogenize(ECO, **kw)
    assert not first.from_cache
    files = list(tmp_path.glob("*.json"))
    assert len(files) == 1
    data = json.loads(files[0].read_text())
    assert data["inputs"]["helices"] == 2
    assert data["inputs"]["angle"] == pytest.approx(math.radians(85))
    assert data["inputs"]["fiber_modulus"] == 2.4e9
    t0 = time.perf_counter()
    second = cached_homogenize(ECO, **kw)
    lookup = time.perf_counter() - t0
    assert second.from_cache
    assert lookup < 0.05
    for name in ("EI1", "EI2", "GJ", "EA", "EI0", "GJ0"):
        assert getattr(second, name) == getattr(first, name)
    assert second.stiffness_matrix == first.stiffness_matrix
    # a different input is a different file
    cached_homogenize(ECO, **{**kw, "fiber_diameter": 3e-4})
    assert len(list(tmp_path.glob("*.json"))) == 2


def test_section_stiffness_for_design_table(tmp_path):
    res = section_stiffness_for(ECO, {"helices": 0}, cache_dir=tmp_path, mesh="coarse")
    assert res.GJ == pytest.approx(MU * math.pi * R_SEC**4 / 2, rel=CLOSED_FORM_REL)
    with pytest.raises(InputError) as err:
        section_stiffness_for(ECO, {"helices": 3, "angle_deg": 85, "fiber": "PLA",
                                    "fiber_diameter": 4e-4}, source="tentacle.toml",
                              cache_dir=tmp_path)
    assert "tentacle.toml" in str(err.value) and "reinforcement.helices" in str(err.value)


GOOD = dict(helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber_modulus=2.4e9)


@pytest.mark.parametrize("change, key", [
    ({"helices": 3}, "helices"),
    ({"helices": -2}, "helices"),
    ({"angle": 0.0}, "angle"),
    ({"angle": math.radians(91)}, "angle"),
    ({"angle": float("nan")}, "angle"),
    ({"fiber_diameter": 0.0}, "fiber_diameter"),
    ({"fiber_diameter": -1e-4}, "fiber_diameter"),
    ({"fiber_diameter": float("nan")}, "fiber_diameter"),
    ({"fiber_modulus": -1.0}, "fiber_modulus"),
    ({"fiber_modulus": float("inf")}, "fiber_modulus"),
    ({"helix_radius": 2.9e-3}, "helix_radius"),
    ({"fiber_diameter": 8e-4}, "fiber_diameter"),  # nested: outer fibre surface at 3.05 mm
    ({"layout": "braided"}, "layout"),
    ({"fiber_modulus": None, "fiber": "unobtainium"}, "fiber"),
])
def test_bad_input_names_key(change, key):
    with pytest.raises(InputError) as err:
        homogenize(ECO, **{**GOOD, **change}, source="design.toml",
                   keys={k: f"reinforcement.{k}" for k in ("helices", "angle", "fiber_diameter",
                                                           "fiber_modulus", "helix_radius",
                                                           "fiber", "layout")})
    msg = str(err.value)
    assert msg.startswith("design.toml: ")
    assert f"reinforcement.{key}" in msg
    assert "expected" in msg and "found" in msg


def test_bad_mesh_level():
    with pytest.raises(InputError):
        homogenize(ECO, **GOOD, mesh="huge")


def test_cli_table_json_and_errors(tmp_path, capsys):
    from tentacle_sim.cli import main

    args = ["homogenize", "--helices", "0", "--mesh", "coarse", "--cache-dir", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "GJ0" in out and "EI0" in out
    assert main(args + ["--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for k in ("EI", "GJ", "EA", "EI0", "GJ0"):
        assert k in data
    assert data["GJ"] == pytest.approx(MU * math.pi * R_SEC**4 / 2, rel=CLOSED_FORM_REL)
    assert main(["homogenize", "--helices", "3", "--angle-deg", "85", "--fiber", "PLA",
                 "--fiber-diameter", "4e-4"]) == 2
    err = capsys.readouterr().err
    assert "--helices" in err and "found 3" in err
    assert main(["homogenize", "--helices", "2", "--angle-deg", "95", "--fiber", "PLA",
                 "--fiber-diameter", "4e-4"]) == 2
    assert "--angle-deg" in capsys.readouterr().err


@pytest.mark.slow
def test_mesh_convergence_of_reinforced_section():
    """Prototype (PLA 400 um, 85 deg, N = 2, nested hands, beam fibres) at three mesh levels (4, 8,
    12 radial elements; 12 = default): refinement lowers every stiffness (a conforming
    displacement FE is stiffer than the exact solution), the changes shrink level to level, and the
    observed order from np.polyfit(log h, log |Q_h - Q_12|) is positive. The default vs level 16
    (14 GB) is measured by scripts/studies/homogenization_convergence.py (too slow for the suite).

    Levels 4 and 8 are solved here; level 12 is the shipped stiffness cache's entry for this
    section (the FE's own result at the default level, 61 s to solve; its key carries
    METHOD_VERSION, so a changed method misses it and solves it afresh here; regenerated by
    scripts/maintenance/recompute_stiffness_cache.py)."""
    from tentacle_sim.homogenization import cached_homogenize

    kw = dict(helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber="PLA")
    res = [homogenize(ECO, mesh=n, **kw) for n in (4, 8)] + [cached_homogenize(ECO, mesh="default", **kw)]
    assert res[-1].mesh["n_r"] == 12 and res[-1].inputs["fiber_model"] == "beam"
    h = 1.0 / np.array([4, 8, 12])
    for q in ("EI1", "EI2", "GJ", "EA"):
        vals = np.array([getattr(r, q) for r in res])
        assert vals[0] > vals[1] > vals[2], q
        err = vals[:-1] - vals[-1]
        assert vals[1] - vals[2] < vals[0] - vals[1], q
        rate = np.polyfit(np.log(h[:-1]), np.log(err), 1)[0]
        assert rate > 0.5, (q, rate)
    # the 400 um fibres' coupling is resolved at the default level: no analytic slip springs
    assert res[-1].mesh["n_slip_nodes"] == 0


@pytest.mark.slow
def test_fibres_at_the_neutral_angle_add_no_axial_or_bending_stiffness(tmp_path):
    # A fibre at angle theta to the axis of a rod stretched by eps (lateral strain -nu eps) is
    # stretched by eps (cos^2 theta - nu sin^2 theta): zero at tan^2 theta = 1/nu (56.2 deg for
    # nu = 0.445), so there neither EA nor EI can gain from it, while other angles do.
    import math

    from tentacle_sim.homogenization import cached_homogenize
    from tentacle_sim.materials import ELASTOMERS

    eco = ELASTOMERS["ecoflex-00-30"]
    neutral = math.atan(1.0 / math.sqrt(eco.poisson_ratio))
    kw = dict(helices=2, fiber_modulus=1e9, fiber_diameter=200e-6, mesh="coarse", cache_dir=tmp_path,
              fiber_model="truss")  # a truss fibre's strain; a beam fibre still bends as a coil there
    at = cached_homogenize(eco, angle=neutral, **kw)
    assert at.EA / at.EA0 == pytest.approx(1.0, abs=0.01)
    assert at.EI / at.EI0 == pytest.approx(1.0, abs=0.01)
    assert at.GJ / at.GJ0 > 1.3  # twist still stretches the fibres (strain ~ sin 2 theta)
    for other in (math.radians(75), math.radians(85)):
        off = cached_homogenize(eco, angle=other, **kw)
        assert off.EI / off.EI0 > 1.05


def test_nested_hands_lie_at_r_minus_and_plus_half_d_and_touch_where_they_cross():
    from tentacle_sim.homogenization.cell import helix_fibers

    d = 4e-4
    design = make_design(ECO, helices=2, angle=math.radians(85), fiber_diameter=d, fiber="PLA")
    _, (right, left) = helix_fibers(design, 2e-5)
    for fib, radius, hand in ((right, 2.25e-3 - d / 2, +1), (left, 2.25e-3 + d / 2, -1)):
        r = np.hypot(fib.points[:, 0], fib.points[:, 1])
        np.testing.assert_allclose(r, radius, rtol=1e-12)
        assert np.sign(fib.points[-1, 2] - fib.points[0, 2]) == hand  # right-handed climbs
        assert abs(fib.points[-1, 2] - fib.points[0, 2]) == pytest.approx(design.pitch, rel=1e-12)
    # closest approach of the two centrelines (over periodic images) is d: touching, no overlap
    a = right.points[:, None, :]
    closest = np.inf
    for shift in (-design.cell_length, 0.0, design.cell_length):
        b = left.points[None, :, :] + np.array([0.0, 0.0, shift])
        closest = min(closest, np.linalg.norm(a - b, axis=2).min())
    assert closest == pytest.approx(d, rel=2e-3)


def test_layout_from_a_design_table_reaches_the_solver_and_the_cache_key(tmp_path):
    from tentacle_sim.homogenization import cache_path

    table = {"helices": 2, "angle_deg": 85, "fiber": "PLA", "fiber_diameter": 4e-4}
    nested = section_stiffness_for(ECO, table, cache_dir=tmp_path, mesh="coarse")
    flat = section_stiffness_for(ECO, {**table, "layout": "coincident"}, cache_dir=tmp_path,
                                 mesh="coarse")
    assert nested.inputs["layout"] == "nested" and flat.inputs["layout"] == "coincident"
    assert nested.GJ != flat.GJ
    designs = [make_design(ECO, helices=2, angle=math.radians(85), fiber_diameter=4e-4,
                           fiber="PLA", layout=lay) for lay in ("nested", "coincident")]
    assert cache_path(designs[0], "coarse", tmp_path) != cache_path(designs[1], "coarse", tmp_path)


def test_inner_hand_overlap_and_axis_are_refused():
    # nested inner hand is flatter than theta_H: its helices of one hand would overlap
    with pytest.raises(InputError) as err:
        make_design(ECO, helices=12, angle=math.radians(71.5), fiber_diameter=7.45e-4,
                    fiber="PLA")
    assert "helices" in str(err.value)
    with pytest.raises(InputError) as err:
        make_design(ECO, helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber="PLA",
                    helix_radius=3.5e-4)
    assert "helix_radius" in str(err.value) and "clear of the axis" in str(err.value)
    # no hands: the layout is still validated
    with pytest.raises(InputError):
        make_design(ECO, helices=0, layout="braided")


def test_cache_key_is_physical_and_canonical():
    """A named fibre and its modulus are one entry; so are two spellings of one diameter."""
    from tentacle_sim.homogenization.cache import cache_key

    named = make_design(ECO, helices=2, angle=math.radians(85), fiber="PLA", fiber_diameter=750e-6 / 2)
    bare = make_design(ECO, helices=2, angle=math.radians(85), fiber_modulus=2.4e9,
                       fiber_diameter=0.0007500000000000001 / 2)
    assert named.fiber != bare.fiber and named.fiber_diameter != bare.fiber_diameter
    assert cache_key(named) == cache_key(bare)
    other = make_design(ECO, helices=2, angle=math.radians(85), fiber_modulus=2.5e9, fiber_diameter=375e-6)
    assert cache_key(other) != cache_key(named)

"""Beam fibres in the homogenization cell (fiber_model = "beam"): each check is a closed form
(helical spring, straight rod) or a property of the model's set-up, never the code's own output.

Helical-spring closed forms (a Kirchhoff rod wound as a helix of angle theta from its axis,
wire bending stiffness B and torsional stiffness C, loaded at its ends by a pure couple, so that
every cross-section of the wire carries that couple and no force; Castigliano's theorem on the
wire's energy per unit spring length, as for open-coiled springs in Timoshenko's Strength of
Materials and Wahl's Mechanical Springs):

* couple T about the spring axis: the wire twists by T cos(theta) and bends by T sin(theta), the
  wire is 1/cos(theta) long per unit spring length, so T^2/(2 k_t) = T^2 (cos^2/C + sin^2/B) /
  (2 cos theta), k_t = cos(theta) / (sin^2(theta)/B + cos^2(theta)/C);
* couple M about a transverse axis: at the wire's phase phi it is M cos(phi) about the radius
  (bending) and M sin(phi) along e_phi = sin(theta) t + cos(theta) q (twist and bending); over a
  turn, 1/k_b = (sin^2(theta)/C + (1 + cos^2(theta))/B) / (2 cos theta). Its close-coiled limit
  2 cos(theta) B C / (B + C) is the bending rigidity used for the buckling of helical springs.

The FE coil sits in a matrix 10^5 times softer than the elastomer (mu = 1 Pa): the coil is then
free, and its own stiffness is the cell's stiffness less that of the matrix alone on the same
mesh. The compliant (1 / diag K^-1) values are the ones with every other generalized force
zero, i.e. the pure couples of the formulas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tentacle_sim.errors import InputError
from tentacle_sim.homogenization import cached_homogenize, homogenize, make_design
from tentacle_sim.homogenization.beam import beam_section
from tentacle_sim.homogenization.cache import cache_key
from tentacle_sim.homogenization.fe import FiberPath, solve_cell
from tentacle_sim.homogenization.mesh import build_cell_mesh
from tentacle_sim.materials import ELASTOMERS

ECO = ELASTOMERS["ecoflex-00-30"]
MU, KAPPA = 2 * 17e3, 300e3
R_SEC = 3e-3
E_PLA, NU_PLA, D_FIBRE = 2.4e9, 0.4, 4e-4

# Measured: 2.5e-4 (85 deg) and 1.2e-4 (60 deg) at mu = 1 Pa, falling as mu -> 0 (1.3e-4 at
# 0.1 Pa): the matrix's own share. Tested at 1e-3.
COIL_REL = 1e-3


def _free_coil(theta: float, n_z: int) -> tuple[np.ndarray, float, float]:
    """Compliant stiffness of one right-handed PLA coil (R = 2.25 mm, d = 400 um) in a 1 Pa
    matrix, less the matrix; and the closed forms (k_t, k_b)."""
    R, mu, kappa = 2.25e-3, 1.0, 10.0
    pitch = 2 * math.pi * R / math.tan(theta)
    cell = build_cell_mesh(R_SEC, pitch, 4, n_z, 3)
    phi = np.linspace(0.0, 2 * math.pi, 121)
    pts = np.stack([R * np.cos(phi), R * np.sin(phi), pitch * phi / (2 * math.pi)], 1)
    pts[-1, :2] = pts[0, :2]
    B, C, S = beam_section(E_PLA, NU_PLA, D_FIBRE)
    fibre = FiberPath(pts, E_PLA * math.pi * D_FIBRE**2 / 4, D_FIBRE / 2, B, C, S)
    dK = (solve_cell(cell, mu, kappa, [fibre]).stiffness - solve_cell(cell, mu, kappa, []).stiffness)
    compliant = 1.0 / np.diag(np.linalg.inv(dK))
    s, c = math.sin(theta), math.cos(theta)
    k_t = c / (s * s / B + c * c / C)
    k_b = 2 * c / (s * s / C + (1 + c * c) / B)
    return compliant, k_t, k_b


def test_beam_section_of_a_round_fibre():
    B, C, S = beam_section(2.4e9, 0.4, 4e-4)
    assert B == pytest.approx(2.4e9 * math.pi * 4e-4**4 / 64, rel=1e-14)
    assert C == pytest.approx(B / 1.4, rel=1e-14)  # G J = E/(2 (1 + nu)) * 2 I
    assert S == pytest.approx(6 * 1.4 / 9.4 * 2.4e9 / 2.8 * math.pi * 4e-4**2 / 4, rel=1e-14)


def test_free_coil_matches_helical_spring_at_85_deg():
    compliant, k_t, k_b = _free_coil(math.radians(85), n_z=4)
    assert compliant[3] == pytest.approx(k_t, rel=COIL_REL)
    assert compliant[1] == pytest.approx(k_b, rel=COIL_REL)
    assert compliant[2] == pytest.approx(k_b, rel=COIL_REL)


@pytest.mark.slow
def test_free_coil_matches_helical_spring_at_60_deg():
    compliant, k_t, k_b = _free_coil(math.radians(60), n_z=8)
    assert compliant[3] == pytest.approx(k_t, rel=COIL_REL)
    assert compliant[1] == pytest.approx(k_b, rel=COIL_REL)
    assert compliant[2] == pytest.approx(k_b, rel=COIL_REL)


def test_straight_beam_fibres_closed_form():
    """Two beam fibres along z at (+-R, 0): EA += 2 E_f A_f, EI_y += 2 (E_f A_f R^2 + E_f I_f),
    EI_x += 2 E_f I_f (uniform strain and curvature: the macro field is the solution, the ring
    rotation is the rod's own section rotation). Twist is bounded: the fibres twist with the rod
    (2 C at least) and without any fluctuation would also shear by tau R (at most 2 (C + S R^2))."""
    L, R, a = 1.0e-3, 2.25e-3, 1e-4
    ea = E_PLA * math.pi * (2 * a) ** 2 / 4
    B, C, S = beam_section(E_PLA, NU_PLA, 2 * a)
    cell = build_cell_mesh(R_SEC, L, 4, 2)
    base = solve_cell(cell, MU, KAPPA, []).stiffness
    z = np.linspace(0.0, L, 7)
    fibres = [FiberPath(np.stack([np.full_like(z, x), np.zeros_like(z), z], 1), ea, a, B, C, S)
              for x in (R, -R)]
    dk = solve_cell(cell, MU, KAPPA, fibres).stiffness - base
    assert dk[0, 0] == pytest.approx(2 * ea, rel=1e-6)
    assert dk[2, 2] == pytest.approx(2 * (ea * R**2 + B), rel=1e-6)
    assert dk[1, 1] == pytest.approx(2 * B, rel=1e-6)
    assert 2 * C < dk[3, 3] < 2 * (C + S * R**2)


def test_beam_is_the_default_and_the_truss_key_ignores_nu_f(tmp_path):
    """Beam fibres are the default (METHOD_VERSION 3); a truss is another entry whose key leaves
    nu_f out (it plays no part in a truss), while a beam's key carries it."""
    kw = dict(helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber="PLA")
    plain = make_design(ECO, **kw)
    assert plain.fiber_model == "beam"
    truss = make_design(ECO, fiber_model="truss", **kw)
    assert cache_key(truss) == cache_key(make_design(ECO, fiber_model="truss", fiber_poisson=0.3,
                                                     **kw))
    beam = make_design(ECO, fiber_model="beam", **kw)
    assert beam.fiber_poisson == 0.4  # PLA's, from materials.FIBERS
    assert cache_key(beam) == cache_key(plain) != cache_key(truss)
    assert cache_key(beam) != cache_key(make_design(ECO, fiber_model="beam", fiber_poisson=0.3,
                                                    **kw))


def test_beam_fibres_stiffen_the_prototype_beyond_the_truss():
    """Minimum potential energy: adding the fibres' bending, torsion and shear energy to the
    truss model's can only stiffen the cell (same mesh, same fibre nodes)."""
    kw = dict(helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber="PLA", mesh="coarse")
    truss = homogenize(ECO, fiber_model="truss", **kw)
    beam = homogenize(ECO, fiber_model="beam", **kw)
    for q in ("EI1", "EI2", "GJ", "EA"):
        assert getattr(beam, q) > getattr(truss, q), q
    assert beam.inputs["fiber_model"] == "beam"


@pytest.mark.parametrize("change, key", [
    ({"fiber_model": "rope"}, "fiber_model"),
    ({"fiber_model": None}, "fiber_model"),
    ({"fiber_poisson": 0.5}, "fiber_poisson"),
    ({"fiber_poisson": -1.0}, "fiber_poisson"),
    ({"fiber_poisson": float("nan")}, "fiber_poisson"),
    ({"fiber_poisson": "soft"}, "fiber_poisson"),
])
def test_bad_beam_input_names_key(change, key, tmp_path):
    kw = dict(helices=2, angle=math.radians(85), fiber_diameter=4e-4, fiber="PLA")
    with pytest.raises(InputError) as err:
        cached_homogenize(ECO, cache_dir=tmp_path, source="design.toml",
                          keys={k: f"reinforcement.{k}" for k in change}, **kw, **change)
    assert str(err.value).startswith("design.toml: ") and f"reinforcement.{key}" in str(err.value)


def test_design_files_and_the_cli_select_the_fibre_model(tmp_path, capsys):
    """`reinforcement.fiber_model` in a design file and `homogenize --fiber-model` reach the solver."""
    import tomllib

    from tentacle_sim.cli import main
    from tentacle_sim.design.reader import parse_design
    from tentacle_sim.errors import InputError
    from test_replay import ROOT

    table = tomllib.loads((ROOT / "models" / "designs" / "two_segment_reinforced.toml").read_text())
    for seg in table["segment"]:
        if "reinforcement" in seg:
            seg["reinforcement"]["fiber_model"] = "truss"
    design = parse_design(table, "truss.toml")
    assert {s.reinforcement.fiber_model for s in design.segments if s.reinforcement} == {"truss"}
    for seg in table["segment"]:
        if "reinforcement" in seg:
            seg["reinforcement"]["fiber_model"] = "shell"
    with pytest.raises(InputError, match=r"reinforcement\.fiber_model.*truss, beam"):
        parse_design(table, "bad.toml")
    with pytest.raises(SystemExit) as stop:  # argparse's choices: exit 2 with the usage line
        main(["homogenize", "--helices", "2", "--angle-deg", "85", "--fiber", "PLA", "--fiber-diameter",
              "400e-6", "--fiber-model", "shell"])
    assert stop.value.code == 2 and "--fiber-model" in capsys.readouterr().err

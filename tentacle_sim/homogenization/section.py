"""Helix-reinforced section: inputs, validation, geometry and the public ``homogenize``."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, asdict
from typing import Callable, Mapping

import numpy as np

from tentacle_sim.errors import InputError
from tentacle_sim.homogenization.cell import (ALPHA, RING_POINTS, cell_size, check_cell_size, check_mesh, helix_fibers,
                                             mesh_for)
from tentacle_sim.homogenization.result import HomogenizationResult
from tentacle_sim.materials import (
    FIBERS,
    Elastomer,
    section_bending_stiffness,
    section_torsional_stiffness,
)

__all__ = [
    "METHOD",
    "METHOD_VERSION",
    "DEFAULT_DIAMETER",
    "DEFAULT_HELIX_RADIUS",
    "DEFAULT_RING_SPACING",
    "DEFAULT_LAYOUT",
    "LAYOUTS",
    "DEFAULT_FIBER_MODEL",
    "FIBER_MODELS",
    "HelixDesign",
    "HomogenizationResult",
    "make_design",
    "helix_fibers",
    "homogenize",
    "homogenize_design",
]

METHOD = ("periodic-cell FE: triquadratic hex elastomer (skfem), fibres as Timoshenko beam chains "
          "(or trusses) bonded over their circumference (ring average and ring rotation), "
          "analytic shear-lag near field below mesh resolution, kinematic loading (axial, "
          "2 curvatures, twist)")
METHOD_VERSION = 3
"""Version 3: beam fibres and mesh level 12 by default (version 2: truss fibres, level 10).

Bump when the numbers a given input produces change (invalidates the cache)."""

CONVERGENCE_NOTE = ("mesh study: scripts/homogenization_convergence.py; the default level (12) is "
                    "within 2% of level 16 in the prototype's GJ (docs/torsional_stiffness.md)")
"""What every result says of its mesh convergence."""

DEFAULT_DIAMETER = 6e-3
"""Finished section diameter of the paper's tentacle [m]."""

DEFAULT_HELIX_RADIUS = 2.25e-3
"""Helix radius [m] of a 6 mm section: the paper's inner helix is cast inside a 4.5 mm mould and
the outer helix is wound on that 4.5 mm core before the 6 mm overmould, so both fibres lie against
the r = 2.25 mm interface. With the default ``"nested"`` layout this is the interface radius (the
fibre centrelines are at 2.25 mm -/+ d/2); with ``"coincident"`` both centrelines are on it."""

LAYOUTS = {
    "nested": "right-handed helices inside the helix radius (centreline R - d/2), left-handed "
              "outside (R + d/2): the prototype's build, fibres touching where they cross",
    "coincident": "both hands' centrelines on the helix radius R (as line trusses on one "
                  "cylinder); fibres thicker than nothing interpenetrate where they cross",
}
"""Radial arrangement of the two helix hands (rings, at 90 deg, always sit on R)."""

DEFAULT_LAYOUT = "nested"

FIBER_MODELS = {
    "truss": "axial force only (the paper's COMSOL truss fibres; the METHOD_VERSION 2 default)",
    "beam": "Timoshenko beam chains: axial force, shear, torsion and bending of the fibre, its "
            "section rotating with the elastomer ring around it (fe, beam)",
}
"""How a fibre carries load."""

DEFAULT_FIBER_MODEL = "beam"
"""A bonded PLA fibre is about 7e4 times stiffer than the elastomer around it: its section cannot
tilt with the elastomer's shear as a truss's does, and that (with its own bending) is a large
part of the reinforced section's GJ (docs/torsional_stiffness.md)."""

DEFAULT_FIBER_POISSON = 0.4
"""Fibre Poisson ratio [-] where no named fibre gives one (the paper's PLA value, Section 3);
only a beam fibre uses it (its shear modulus)."""

DEFAULT_RING_SPACING = 1e-3
"""Axial spacing of the theta_H = 90 deg rings [m] (paper, Fig. 4A: rings at 1 mm centres), for
N = 2; N helices at 90 deg give N/2 rings per spacing."""


MIN_SECTION_DIAMETER, MAX_SECTION_DIAMETER = 1e-5, 0.1
"""Section diameters homogenized [m]: from 10 um fibres to a 10 cm rod (catheters are millimetres)."""

MAX_HELICES = 1000
"""Most helices in a section: more cannot sit side by side around any catheter-sized section."""

MAX_FIBER_ANGLE_DEG = 90.0
"""Largest fibre angle from the long axis [deg]: 90 is a ring; beyond it the helix only changes hand."""

FIBER_ANGLE_RULE = f"a fibre angle in (0, {MAX_FIBER_ANGLE_DEG:g}] deg"

_DEFAULT_KEYS = {
    "helices": "helices", "angle": "angle", "fiber_diameter": "fiber_diameter",
    "fiber_modulus": "fiber_modulus", "fiber": "fiber", "helix_radius": "helix_radius",
    "diameter": "diameter", "mesh": "mesh", "elastomer": "elastomer",
    "ring_spacing": "ring_spacing", "layout": "layout", "fiber_model": "fiber_model",
    "fiber_poisson": "fiber_poisson",
}


@dataclass(frozen=True)
class HelixDesign:
    """Validated homogenization inputs (SI units).

    Attributes:
        shear_modulus: Elastomer mu = 2*C1 [Pa].
        bulk_modulus: Elastomer kappa [Pa].
        diameter: Section diameter [m].
        helices: Number of helices N (even; N/2 right-, N/2 left-handed; 0 = unreinforced).
        angle: Fibre angle theta_H from the long axis [rad], in (0, pi/2], at ``helix_radius``;
            both hands share the pitch 2 pi R / tan(theta_H), so nested hands at R -/+ d/2 sit
            at about theta_H -/+ sin(theta_H) cos(theta_H) d / (2 R) (85 deg, 400 um: -/+ 0.4 deg;
            60 deg, 200 um: -/+ 1.1 deg; see ``hand_angles``).
        fiber_diameter: d [m].
        fiber_modulus: E_f [Pa].
        helix_radius: Helix radius R [m]: both centrelines ("coincident") or the interface the
            nested hands touch at (centrelines at R -/+ d/2).
        ring_spacing: Axial spacing of 90 deg rings [m].
        elastomer: Elastomer name (provenance).
        fiber: Fibre name or "" (provenance).
        layout: Radial arrangement of the hands, a key of ``LAYOUTS``.
        fiber_model: How the fibres carry load, a key of ``FIBER_MODELS``.
        fiber_poisson: Fibre Poisson ratio nu_f [-] (a beam fibre's shear modulus).
    """

    shear_modulus: float
    bulk_modulus: float
    diameter: float
    helices: int
    angle: float
    fiber_diameter: float
    fiber_modulus: float
    helix_radius: float
    ring_spacing: float = DEFAULT_RING_SPACING
    elastomer: str = ""
    fiber: str = ""
    layout: str = DEFAULT_LAYOUT
    fiber_model: str = DEFAULT_FIBER_MODEL
    fiber_poisson: float = DEFAULT_FIBER_POISSON

    @property
    def youngs_modulus(self) -> float:
        """Elastomer E [Pa]."""
        mu, k = self.shear_modulus, self.bulk_modulus
        return 9.0 * k * mu / (3.0 * k + mu)

    @property
    def poisson_ratio(self) -> float:
        mu, k = self.shear_modulus, self.bulk_modulus
        return (3.0 * k - 2.0 * mu) / (2.0 * (3.0 * k + mu))

    @property
    def fiber_axial_stiffness(self) -> float:
        """E_f * A_f [N]."""
        return self.fiber_modulus * math.pi * self.fiber_diameter**2 / 4.0

    @property
    def fiber_beam_stiffness(self) -> tuple[float, float, float]:
        """(E_f I_f [N m^2], G_f J_f [N m^2], k G_f A_f [N]) of one fibre (``beam.beam_section``)."""
        from tentacle_sim.homogenization.beam import beam_section

        return beam_section(self.fiber_modulus, self.fiber_poisson, self.fiber_diameter)

    @property
    def is_rings(self) -> bool:
        return abs(self.angle - math.pi / 2) < 1e-12

    @property
    def pitch(self) -> float:
        """Axial advance of one helix per turn [m] (inf for rings)."""
        if self.is_rings:
            return math.inf
        return 2.0 * math.pi * self.helix_radius / math.tan(self.angle)

    @property
    def cell_length(self) -> float:
        """Length of the periodic cell [m]: pitch / (N/2) (N/2 evenly phased helices per hand)."""
        if self.helices == 0:
            return self.diameter / 4.0
        if self.is_rings:
            return self.ring_spacing
        return self.pitch / (self.helices // 2)

    def hand_radii(self) -> tuple[float, float]:
        """Centreline radii [m] of the right- and left-handed helices."""
        if self.layout == "nested" and not self.is_rings:
            half = self.fiber_diameter / 2.0
            return self.helix_radius - half, self.helix_radius + half
        return self.helix_radius, self.helix_radius

    def hand_angles(self) -> tuple[float, float]:
        """Fibre angles [rad] of the right- and left-handed helices at their own radii (both
        advance one pitch per turn, so a nested inner hand is flatter: tan theta ~ radius)."""
        if self.is_rings or self.helices == 0:
            return self.angle, self.angle
        return tuple(math.atan(2.0 * math.pi * r / self.pitch) for r in self.hand_radii())

    def to_dict(self) -> dict:
        return asdict(self)


def _bad(source, keys, name, expected, found):
    return InputError(source, keys.get(name, name), expected, found)


def _finite_positive(value, name, source, keys, what="a finite number > 0"):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _bad(source, keys, name, what, value) from None
    if isinstance(value, bool) or not math.isfinite(v) or v <= 0.0:
        raise _bad(source, keys, name, what, value)
    return v


def make_design(elastomer: Elastomer, *, diameter: float = DEFAULT_DIAMETER, helices: int = 0,
                angle: float | None = None, fiber_diameter: float | None = None,
                fiber_modulus: float | None = None, fiber: str | None = None,
                helix_radius: float | None = None, ring_spacing: float = DEFAULT_RING_SPACING,
                layout: str = DEFAULT_LAYOUT, fiber_model: str = DEFAULT_FIBER_MODEL,
                fiber_poisson: float | None = None, source: str = "homogenize",
                keys: Mapping[str, str] | None = None) -> HelixDesign:
    """Validate inputs into a ``HelixDesign``.

    Args:
        elastomer: The matrix (linearized: mu = 2*C1, bulk modulus kappa).
        diameter: Section diameter [m].
        helices: N, even, >= 0.
        angle: theta_H from the long axis [rad], in (0, pi/2]; pi/2 = rings.
        fiber_diameter: d [m] > 0.
        fiber_modulus: E_f [Pa] > 0; or give ``fiber``.
        fiber: Name in ``materials.FIBERS`` (sets E_f unless ``fiber_modulus`` is given).
        helix_radius: Helix radius R [m] (see ``HelixDesign``); default
            ``DEFAULT_HELIX_RADIUS`` scaled with the section (2.25 mm in a 6 mm section).
        ring_spacing: Axial spacing of rings at 90 deg [m].
        layout: Radial arrangement of the two hands, a key of ``LAYOUTS`` (default "nested").
        fiber_model: "beam" (default) or "truss" (``FIBER_MODELS``).
        fiber_poisson: Fibre nu_f [-] in (-1, 0.5); default the named fibre's, else 0.4.
        source: Origin of the values, named in error messages (a file name, "command line").
        keys: Display name of each argument in error messages (e.g. ``{"helices":
            "reinforcement.helices"}``).

    Raises:
        InputError: naming the key, what was expected and what was found.
    """
    keys = {**_DEFAULT_KEYS, **(keys or {})}
    mu, kappa = _matrix_moduli(elastomer, source, keys)
    diameter = _finite_positive(diameter, "diameter", source, keys)
    if not MIN_SECTION_DIAMETER <= diameter <= MAX_SECTION_DIAMETER:  # mesh arithmetic overflows far outside
        raise _bad(source, keys, "diameter", f"a section diameter in [{MIN_SECTION_DIAMETER:g}, {MAX_SECTION_DIAMETER:g}] m",
                   diameter)
    helices = _helix_count(helices, source, keys)
    _check_layout(layout, source, keys)
    _check_fiber_model(fiber_model, source, keys)
    if helices == 0:  # no hands to arrange: one normalized layout, one cache entry
        return HelixDesign(mu, kappa, diameter, 0, 0.0, 0.0, 0.0, 0.0, ring_spacing,
                           elastomer.name, "", DEFAULT_LAYOUT)
    angle_v = _fiber_angle(angle, source, keys)
    fiber_name, e_f = _fiber_material(fiber, fiber_modulus, source, keys)
    d = _fiber_diameter(fiber_diameter, source, keys)
    rh = _helix_radius(helix_radius, diameter, source, keys)
    ring_spacing = _finite_positive(ring_spacing, "ring_spacing", source, keys)
    if abs(angle_v - math.pi / 2) < 1e-12:
        layout = "coincident"  # rings sit on the helix radius whatever the layout
    nu_f = _fiber_poisson(fiber_poisson, fiber_name, source, keys)
    design = HelixDesign(mu, kappa, diameter, helices, angle_v, d, e_f, rh, ring_spacing,
                         elastomer.name, fiber_name, layout, fiber_model, nu_f)
    # a helix_radius given by the user is the likelier culprit than the fibre diameter
    _check_radial_fit(design, "helix_radius" if helix_radius is not None else "fiber_diameter",
                      source, keys)
    _check_hand_spacing(design, source, keys)
    return design


def _matrix_moduli(elastomer, source, keys) -> tuple[float, float]:
    """The matrix's shear and bulk moduli (mu, kappa) [Pa], each finite and > 0.

    Raises:
        InputError: under key "elastomer" when it is no ``Elastomer`` or a modulus is invalid.
    """
    if not isinstance(elastomer, Elastomer):
        raise _bad(source, keys, "elastomer", "a materials.Elastomer", elastomer)
    mu = _finite_positive(elastomer.shear_modulus, "elastomer", source, keys)
    kappa = _finite_positive(elastomer.bulk_modulus, "elastomer", source, keys)
    return mu, kappa


def _helix_count(helices, source, keys) -> int:
    """N [-] as an int: an even integer >= 0 (a float with an integral value is accepted).

    Raises:
        InputError: under key "helices" for a non-integer (bool included), a negative or an odd
            count.
    """
    if isinstance(helices, bool) or not isinstance(helices, (int, np.integer)):
        if isinstance(helices, float) and math.isfinite(helices) and helices == int(helices):
            helices = int(helices)
        else:
            raise _bad(source, keys, "helices", "an even integer >= 0", helices)
    helices = int(helices)
    if helices < 0 or helices % 2 or helices > MAX_HELICES:  # bounded before any float arithmetic
        raise _bad(source, keys, "helices", f"an even integer in [0, {MAX_HELICES}] (N/2 right- and N/2 "
                   "left-handed helices)", helices)
    return helices


def _check_layout(layout, source, keys) -> None:
    """Raise ``InputError`` (key "layout") unless ``layout`` is a key of ``LAYOUTS``."""
    if not isinstance(layout, str) or layout not in LAYOUTS:
        raise _bad(source, keys, "layout", f"one of {sorted(LAYOUTS)}", layout)


def _check_fiber_model(fiber_model, source, keys) -> None:
    """Raise ``InputError`` (key "fiber_model") unless it is a key of ``FIBER_MODELS``."""
    if not isinstance(fiber_model, str) or fiber_model not in FIBER_MODELS:
        raise _bad(source, keys, "fiber_model", f"one of {sorted(FIBER_MODELS)}", fiber_model)


def _fiber_poisson(fiber_poisson, fiber_name: str, source, keys) -> float:
    """nu_f [-]: the given one, else the named fibre's, else ``DEFAULT_FIBER_POISSON``.

    Raises:
        InputError: under key "fiber_poisson" unless a finite number in (-1, 0.5).
    """
    if fiber_poisson is None:
        return FIBERS[fiber_name].poisson_ratio if fiber_name else DEFAULT_FIBER_POISSON
    what = "a fibre Poisson ratio in (-1, 0.5)"
    try:
        v = float(fiber_poisson)
    except (TypeError, ValueError):
        raise _bad(source, keys, "fiber_poisson", what, fiber_poisson) from None
    if isinstance(fiber_poisson, bool) or not math.isfinite(v) or not -1.0 < v < 0.5:
        raise _bad(source, keys, "fiber_poisson", what, fiber_poisson)
    return v


def _fiber_angle(angle, source, keys) -> float:
    """theta_H [rad] in (0, pi/2]; values up to 1e-12 rad above pi/2 are clamped to pi/2.

    Raises:
        InputError: under key "angle" when missing, not a number, non-finite or out of range.
    """
    if angle is None:
        raise _bad(source, keys, "angle", FIBER_ANGLE_RULE, None)
    try:
        angle_v = float(angle)
    except (TypeError, ValueError):
        raise _bad(source, keys, "angle", FIBER_ANGLE_RULE, angle) from None
    if not math.isfinite(angle_v) or angle_v <= 0.0 or angle_v > math.radians(MAX_FIBER_ANGLE_DEG) + 1e-12:
        raise _bad(source, keys, "angle",
                   f"a fibre angle in (0, 90] deg, i.e. (0, {math.pi / 2:.6g}] rad",
                   f"{angle!r} rad ({math.degrees(angle_v) if math.isfinite(angle_v) else angle_v} deg)")
    return min(angle_v, math.pi / 2)


def _fiber_material(fiber, fiber_modulus, source, keys) -> tuple[str, float]:
    """Fibre name ("" for none) and E_f [Pa]; ``fiber_modulus`` overrides the named fibre's.

    Raises:
        InputError: under key "fiber" for an unknown name, "fiber_modulus" when neither is given
            or the modulus is not finite and > 0.
    """
    fiber_name = ""
    if fiber is not None:
        if fiber not in FIBERS:
            raise _bad(source, keys, "fiber", f"one of {sorted(FIBERS)}", fiber)
        fiber_name = fiber
        if fiber_modulus is None:
            fiber_modulus = FIBERS[fiber].youngs_modulus
    if fiber_modulus is None:
        raise _bad(source, keys, "fiber_modulus", "a fibre modulus E_f > 0 [Pa] (or a fibre name)",
                   None)
    e_f = _finite_positive(fiber_modulus, "fiber_modulus", source, keys,
                           "a finite fibre modulus E_f > 0 [Pa]")
    return fiber_name, e_f


def _fiber_diameter(fiber_diameter, source, keys) -> float:
    """d [m], finite and > 0.

    Raises:
        InputError: under key "fiber_diameter" when missing or invalid.
    """
    if fiber_diameter is None:
        raise _bad(source, keys, "fiber_diameter", "a fibre diameter d > 0 [m]", None)
    return _finite_positive(fiber_diameter, "fiber_diameter", source, keys,
                            "a finite fibre diameter d > 0 [m]")


def _helix_radius(helix_radius, diameter: float, source, keys) -> float:
    """R [m], finite and > 0; by default ``DEFAULT_HELIX_RADIUS`` scaled with the section
    ``diameter`` [m].

    Raises:
        InputError: under key "helix_radius" when invalid.
    """
    if helix_radius is None:
        helix_radius = DEFAULT_HELIX_RADIUS * diameter / DEFAULT_DIAMETER
    return _finite_positive(helix_radius, "helix_radius", source, keys,
                            "a finite helix radius > 0 [m]")


def _check_radial_fit(design: HelixDesign, fit_key: str, source, keys) -> None:
    """Raise ``InputError`` (under ``fit_key``) unless every fibre lies inside the section and
    clear of the axis, at the hands' centreline radii (``HelixDesign.hand_radii``)."""
    r_section = design.diameter / 2.0
    rh, d = design.helix_radius, design.fiber_diameter
    r_inner, r_outer = design.hand_radii()
    where = f"{design.layout!r} layout: fibre centrelines at {r_inner:.6g} m and {r_outer:.6g} m"
    if r_outer + d / 2.0 > r_section * (1.0 + 1e-12):
        raise _bad(source, keys, fit_key,
                   f"every fibre inside the section (outer fibre surface <= {r_section:.6g} m)",
                   f"helix_radius {rh:.6g} m, d = {d:.6g} m ({where}): outer fibre surface at "
                   f"{r_outer + d / 2:.6g} m")
    if r_inner <= d / 2.0:
        raise _bad(source, keys, fit_key,
                   "every fibre clear of the axis (inner fibre centreline > d/2)",
                   f"helix_radius {rh:.6g} m, d = {d:.6g} m ({where})")


def _check_hand_spacing(design: HelixDesign, source, keys) -> None:
    """Raise ``InputError`` (key "helices") where two helices of one hand overlap: their gap
    [m] along the fibre normal, for the flatter (inner) hand, must exceed d (rings: their axial
    spacing)."""
    d, helices = design.fiber_diameter, design.helices
    if not design.is_rings:
        gap = design.cell_length * math.sin(min(design.hand_angles()))
    else:
        gap = design.ring_spacing / (helices // 2)
    if gap <= d:
        raise _bad(source, keys, "helices",
                   f"helices of one hand that do not overlap (gap {gap:.3g} m > d = {d:.3g} m)",
                   helices)


def homogenize_design(design: HelixDesign, *, mesh="default", solver: str = "auto",
                      progress: Callable[[str], None] | None = None) -> HomogenizationResult:
    """Homogenize a validated design (see ``homogenize``; ``solver`` as for ``fe.solve_spd``,
    which changes the numbers only at round-off, so it is not part of the cache key)."""
    import skfem

    from tentacle_sim import __version__
    from tentacle_sim.homogenization.fe import solve_cell

    import importlib.util

    superlu = solver == "superlu" or (solver == "auto" and importlib.util.find_spec("pypardiso") is None)
    check_cell_size(cell_size(design, mesh), superlu=superlu, source="homogenization")  # before any array
    tic = time.perf_counter()
    cell, seg = mesh_for(design, mesh)
    fibers = helix_fibers(design, seg)[1] if design.helices else []
    sol = solve_cell(cell, design.shear_modulus, design.bulk_modulus, fibers,
                     ring_points=RING_POINTS, alpha=ALPHA, solver=solver, progress=progress)
    K = sol.stiffness
    E, mu, d = design.youngs_modulus, design.shear_modulus, design.diameter
    ei0 = section_bending_stiffness(E, d)
    gj0 = section_torsional_stiffness(mu, d)
    ea0 = E * math.pi * d**2 / 4.0
    C = np.linalg.inv(K)
    compliant = {"EA": 1 / C[0, 0], "EI1": 1 / C[1, 1], "EI2": 1 / C[2, 2], "GJ": 1 / C[3, 3]}
    dk = np.sqrt(np.abs(np.diag(K)))
    coupling = np.abs(K / np.outer(dk, dk) - np.eye(4)).max()
    runtime = time.perf_counter() - tic
    mesh_info = {
        "level": mesh, "n_c": cell.n_c, "n_r": cell.n_r, "n_z": cell.n_z,
        "cell_length": cell.length, "h_circumferential": cell.h_circumferential,
        "h_z": cell.h_z, "n_elements": sol.n_elements, "n_dofs": sol.n_dofs,
        "n_truss": sol.n_truss, "n_slip_nodes": sol.n_slip, "ring_points": sol.ring_points,
        "alpha": ALPHA, "timings_s": sol.timings, "solver": sol.solver,
    }
    convergence = {
        "max_normalized_coupling": float(coupling),
        "note": CONVERGENCE_NOTE,
    }
    provenance = {
        "method": METHOD, "method_version": METHOD_VERSION,
        "package_version": __version__, "scikit_fem_version": skfem.__version__,
    }
    return HomogenizationResult(
        EI1=float(K[1, 1]), EI2=float(K[2, 2]), GJ=float(K[3, 3]), EA=float(K[0, 0]),
        EI0=ei0, GJ0=gj0, EA0=ea0,
        stiffness_matrix=tuple(tuple(float(v) for v in row) for row in K),
        compliant={k: float(v) for k, v in compliant.items()}, mesh=mesh_info,
        convergence=convergence, runtime_s=runtime, inputs=design.to_dict(),
        provenance=provenance)


def homogenize(elastomer: Elastomer, *, diameter: float = DEFAULT_DIAMETER, helices: int = 0,
               angle: float | None = None, fiber_diameter: float | None = None,
               fiber_modulus: float | None = None, fiber: str | None = None,
               helix_radius: float | None = None, ring_spacing: float = DEFAULT_RING_SPACING,
               layout: str = DEFAULT_LAYOUT, fiber_model: str = DEFAULT_FIBER_MODEL,
               fiber_poisson: float | None = None, mesh: str | int = "default",
               source: str = "homogenize",
               keys: Mapping[str, str] | None = None,
               progress: Callable[[str], None] | None = None) -> HomogenizationResult:
    """Section stiffness (EI1, EI2, GJ, EA) of a helix-reinforced elastomer rod by 3D FE.

    Args:
        elastomer: Matrix material (linearized Yeoh: mu = 2*C1, bulk modulus kappa).
        diameter: Section diameter [m].
        helices: N (even; N/2 right-, N/2 left-handed, evenly phased; 0 = unreinforced).
        angle: Fibre angle theta_H from the long axis [rad] in (0, pi/2] (pi/2: rings).
        fiber_diameter: d [m].
        fiber_modulus: E_f [Pa] (or ``fiber``, a name in ``materials.FIBERS``).
        fiber: Named fibre.
        helix_radius: Helix radius R [m] (see ``HelixDesign``; default 2.25 mm for a 6 mm
            section).
        ring_spacing: Ring spacing at 90 deg [m].
        layout: Radial arrangement of the two hands (``LAYOUTS``; default "nested").
        fiber_model: "beam" or "truss" (``FIBER_MODELS``; default "beam").
        fiber_poisson: Fibre nu_f [-] (default: the named fibre's, else 0.4).
        mesh: "coarse", "default", "fine", "finer", "finest" or an int (radial elements across
            the outer ring of the section, ``mesh.MESH_LEVELS``).
        source: Origin named in error messages.
        keys: Display names of arguments in error messages.
        progress: Called with a stage name after each solver stage.

    Raises:
        InputError: for any invalid input.
    """
    design = make_design(elastomer, diameter=diameter, helices=helices, angle=angle,
                         fiber_diameter=fiber_diameter, fiber_modulus=fiber_modulus, fiber=fiber,
                         helix_radius=helix_radius, ring_spacing=ring_spacing, layout=layout,
                         fiber_model=fiber_model, fiber_poisson=fiber_poisson, source=source,
                         keys=keys)
    check_mesh(mesh, source, keys)
    return homogenize_design(design, mesh=mesh, progress=progress)


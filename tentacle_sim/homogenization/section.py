"""Helix-reinforced section: the validated inputs (``HelixDesign``, ``make_design``: a
reinforcement by the rules of ``reinforcement``, fitted to its section) and the public
``homogenize``."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, asdict
from typing import Callable, Mapping

import numpy as np

from tentacle_sim.errors import InputError
from tentacle_sim.homogenization.cell import (ALPHA, RING_POINTS, cell_size, check_cell_size, check_mesh, helix_fibers,
                                             mesh_for)
# the rules of a reinforcement (re-exported here, where they used to live)
from tentacle_sim.homogenization.reinforcement import (
    DEFAULT_DIAMETER,
    DEFAULT_FIBER_MODEL,
    DEFAULT_FIBER_POISSON,
    DEFAULT_HELIX_RADIUS,
    DEFAULT_LAYOUT,
    DEFAULT_RING_SPACING,
    FIBER_ANGLE_RULE,
    FIBER_MODELS,
    LAYOUTS,
    MAX_FIBER_ANGLE_DEG,
    MAX_HELICES,
    MAX_SECTION_DIAMETER,
    MIN_SECTION_DIAMETER,
    HelixReinforcement,
)
from tentacle_sim.homogenization.result import HomogenizationResult
from tentacle_sim.materials import (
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
    "DEFAULT_FIBER_POISSON",
    "FIBER_MODELS",
    "FIBER_ANGLE_RULE",
    "MAX_FIBER_ANGLE_DEG",
    "MAX_HELICES",
    "MIN_SECTION_DIAMETER",
    "MAX_SECTION_DIAMETER",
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
    except (TypeError, ValueError, OverflowError):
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
        helices, angle, fiber_diameter, fiber_modulus, fiber, helix_radius, ring_spacing,
            layout, fiber_model, fiber_poisson: The reinforcement, validated against the rules
            of ``reinforcement.HelixReinforcement`` (angle in rad, pi/2 = rings; a named fibre
            sets E_f and nu_f unless given; ``helix_radius`` by default ``DEFAULT_HELIX_RADIUS``
            scaled with the section: 2.25 mm in a 6 mm one).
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
    spec = HelixReinforcement(helices, angle, fiber_diameter, fiber_modulus, fiber, helix_radius,
                              ring_spacing, layout, fiber_model, fiber_poisson).validate(source, keys)
    if spec.helices == 0:  # no hands to arrange: one normalized layout, one cache entry
        return HelixDesign(mu, kappa, diameter, 0, 0.0, 0.0, 0.0, 0.0, ring_spacing,
                           elastomer.name, "", DEFAULT_LAYOUT)
    design = HelixDesign(mu, kappa, diameter, spec.helices, spec.angle, spec.fiber_diameter,
                         spec.fiber_modulus, spec.radius_in(diameter), spec.ring_spacing,
                         elastomer.name, spec.fiber, spec.layout, spec.fiber_model,
                         spec.fiber_poisson)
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
                      progress: Callable[[str], None] | None = None,
                      notice: Callable[[str], None] | None = None,
                      source: str = "homogenization",
                      keys: Mapping[str, str] | None = None) -> HomogenizationResult:
    """Homogenize a validated design (see ``homogenize``).

    ``solver`` is one of ``solver.SOLVERS`` (they agree to ``layered.RTOL``, far inside the mesh
    error, so it is not part of the cache key). Before any array is made, the cell's cost is
    estimated (``cost.check_cost``): a cell this machine cannot hold is refused (``InputError``),
    one beyond ``cost.BUDGET`` is announced through ``notice`` with its remedy.
    """
    import skfem

    from tentacle_sim import __version__
    from tentacle_sim.homogenization.cost import check_cost
    from tentacle_sim.homogenization.fe import solve_cell
    from tentacle_sim.homogenization.solver import choose

    method = choose(solver, source=source, key=(keys or {}).get("solver", "solver"))
    size = cell_size(design, mesh)
    check_cell_size(size, superlu=method == "superlu", source=source,  # before any array
                    key=(keys or {}).get("mesh", "mesh"))
    check_cost(design, size, method, source=source, keys=keys, notice=notice)
    tic = time.perf_counter()
    cell, seg = mesh_for(design, mesh)
    fibers = helix_fibers(design, seg)[1] if design.helices else []
    sol = solve_cell(cell, design.shear_modulus, design.bulk_modulus, fibers,
                     ring_points=RING_POINTS, alpha=ALPHA, solver=method, progress=progress)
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
               progress: Callable[[str], None] | None = None, solver: str = "auto",
               notice: Callable[[str], None] | None = None) -> HomogenizationResult:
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
        solver: Sparse solver, one of ``solver.SOLVERS`` (default "auto").
        notice: Called with a line announcing a solve beyond ``cost.BUDGET_*`` before it starts.

    Raises:
        InputError: for any invalid input, or a cell this machine cannot solve.
    """
    design = make_design(elastomer, diameter=diameter, helices=helices, angle=angle,
                         fiber_diameter=fiber_diameter, fiber_modulus=fiber_modulus, fiber=fiber,
                         helix_radius=helix_radius, ring_spacing=ring_spacing, layout=layout,
                         fiber_model=fiber_model, fiber_poisson=fiber_poisson, source=source,
                         keys=keys)
    check_mesh(mesh, source, keys)
    return homogenize_design(design, mesh=mesh, progress=progress, solver=solver, notice=notice,
                             source=source, keys=keys)


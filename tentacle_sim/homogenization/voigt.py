"""Naive iso-strain (Voigt) estimate of the fibres' stiffening, for comparison only.

Each fibre is assumed to take the strain of the unreinforced rod along its own direction (no
fluctuation, no load transfer length): with fibre direction t = sin(theta) e_phi + cos(theta) e_z
and the unreinforced beam fields (axial strain e with lateral strains -nu*e; twist tau with
engineering shear gamma_phiz = tau*r) the fibre strain is

    axial:   e_f = e * (cos^2 th - nu sin^2 th)
    bending: e_f = kappa * R cos(phi) * (cos^2 th - nu sin^2 th)
    twist:   e_f = tau * R * sin th cos th

and the added stiffness is E_f A_f Lambda <e_f^2> per unit generalized strain squared, where
Lambda is the fibre length per unit rod length (N / cos th for helices, (N/2) 2 pi R / s for rings).
A soft matrix does not enforce this strain on sparse fibres, so the estimate overshoots the FE
answer by one to three orders of magnitude in the fibres' contribution; it is an upper bound
(Voigt), never the answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tentacle_sim.homogenization.section import HelixDesign

__all__ = ["VoigtEstimate", "voigt_estimate"]


@dataclass(frozen=True)
class VoigtEstimate:
    """Iso-strain section stiffness.

    Attributes:
        EI: Bending stiffness [N m^2] (same about both axes).
        GJ: Torsional stiffness [N m^2].
        EA: Axial stiffness [N].
        EI0: Unreinforced bending stiffness [N m^2].
        GJ0: Unreinforced torsional stiffness [N m^2].
        EA0: Unreinforced axial stiffness [N].
    """

    EI: float
    GJ: float
    EA: float
    EI0: float
    GJ0: float
    EA0: float


def voigt_estimate(design: HelixDesign) -> VoigtEstimate:
    """Iso-strain estimate for a validated design (see module doc)."""
    E, nu, mu = design.youngs_modulus, design.poisson_ratio, design.shear_modulus
    r = design.diameter / 2.0
    ei0, gj0, ea0 = E * math.pi * r**4 / 4, mu * math.pi * r**4 / 2, E * math.pi * r**2
    if design.helices == 0:
        return VoigtEstimate(ei0, gj0, ea0, ei0, gj0, ea0)
    ea_f = design.fiber_axial_stiffness
    d_ea = d_ei = d_gj = 0.0
    for R, th in zip(design.hand_radii(), design.hand_angles()):  # each hand at its own radius
        if design.is_rings:
            lam = (design.helices // 2) * 2 * math.pi * R / design.ring_spacing / 2.0
        else:
            lam = (design.helices // 2) / math.cos(th)  # fibre length per rod length, one hand
        axial = math.cos(th) ** 2 - nu * math.sin(th) ** 2
        d_ea += ea_f * lam * axial**2
        d_ei += ea_f * lam * R**2 * axial**2 / 2.0
        d_gj += ea_f * lam * R**2 * (math.sin(th) * math.cos(th)) ** 2
    return VoigtEstimate(ei0 + d_ei, gj0 + d_gj, ea0 + d_ea, ei0, gj0, ea0)

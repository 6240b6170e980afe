"""Materials: the elastomer (Yeoh hyperelastic, linearized) and reinforcing fibres. SI units."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "Elastomer",
    "Fiber",
    "ELASTOMERS",
    "FIBERS",
    "shear_modulus",
    "youngs_modulus",
    "poisson_ratio",
    "section_bending_stiffness",
    "section_torsional_stiffness",
]


def shear_modulus(c1: float) -> float:
    """Small-strain shear modulus of a Yeoh solid, mu = 2*C1 [Pa]."""
    return 2.0 * c1


def youngs_modulus(mu: float, kappa: float) -> float:
    """Young's modulus E = 9*kappa*mu / (3*kappa + mu) [Pa] from shear mu and bulk kappa [Pa]."""
    return 9.0 * kappa * mu / (3.0 * kappa + mu)


def poisson_ratio(mu: float, kappa: float) -> float:
    """Poisson ratio nu = (3*kappa - 2*mu) / (2*(3*kappa + mu)) [-]."""
    return (3.0 * kappa - 2.0 * mu) / (2.0 * (3.0 * kappa + mu))


def section_bending_stiffness(youngs: float, diameter: float) -> float:
    """EI = E*pi*r^4/4 of a solid circular section [N m^2]."""
    r = diameter / 2.0
    return youngs * math.pi * r**4 / 4.0


def section_torsional_stiffness(shear: float, diameter: float) -> float:
    """GJ = mu*pi*r^4/2 of a solid circular section [N m^2]."""
    r = diameter / 2.0
    return shear * math.pi * r**4 / 2.0


@dataclass(frozen=True)
class Elastomer:
    """An elastomer with a Yeoh strain energy W = sum C_i (I1 - 3)^i + kappa/2 (J - 1)^2.

    Attributes:
        name: Label.
        yeoh: Yeoh coefficients (C1, C2, C3) [Pa].
        bulk_modulus: kappa [Pa].
        density: Mass density [kg/m^3].
    """

    name: str
    yeoh: tuple[float, float, float]
    bulk_modulus: float
    density: float

    @property
    def shear_modulus(self) -> float:
        """mu = 2*C1 [Pa]."""
        return shear_modulus(self.yeoh[0])

    @property
    def youngs_modulus(self) -> float:
        """E [Pa] from mu and kappa."""
        return youngs_modulus(self.shear_modulus, self.bulk_modulus)

    @property
    def poisson_ratio(self) -> float:
        """nu [-] from mu and kappa."""
        return poisson_ratio(self.shear_modulus, self.bulk_modulus)


@dataclass(frozen=True)
class Fiber:
    """A reinforcing fibre material (a bonded beam in the homogenization, or a truss).

    Attributes:
        name: Label.
        youngs_modulus: E_f [Pa].
        poisson_ratio: nu_f [-] (a beam fibre's shear modulus; unused by a truss).
    """

    name: str
    youngs_modulus: float
    poisson_ratio: float = 0.4


ELASTOMERS: dict[str, Elastomer] = {
    # Steck et al. 2019, as used by Lloyd et al. 2021
    "ecoflex-00-30": Elastomer("ecoflex-00-30", (17e3, -200.0, 23.0), 300e3, 1070.0),
}

FIBERS: dict[str, Fiber] = {
    "PLA": Fiber("PLA", 2.4e9, 0.4),
    "titanium": Fiber("titanium", 100e9, 0.34),
    "ninjaflex": Fiber("ninjaflex", 10e6, 0.48),
}

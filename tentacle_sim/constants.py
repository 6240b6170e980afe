"""Physical constants and named material grades, SI units."""

from __future__ import annotations

import math

MU0 = 4e-7 * math.pi
"""Vacuum permeability [T m / A]."""

STANDARD_GRAVITY = 9.81
"""Gravitational acceleration [m/s^2]."""

MAGNET_GRADES: dict[str, float] = {
    "N35": 1.19,
    "N42": 1.30,
    "N45": 1.35,
    "N48": 1.39,
    "N50": 1.42,
    "N52": 1.455,  # K&J Magnetics, as in the paper
}
"""Remanence Br [T] of sintered NdFeB grades."""

NDFEB_DENSITY = 7500.0
"""Density of sintered NdFeB [kg/m^3]."""

MAX_REMANENCE = 2.0
"""Largest remanence a design may give [T] (the best sintered NdFeB reaches about 1.5 T)."""

"""The bounds a design's values must keep, each written once. SI units.

Readers (`tentacle_sim.design.reader`, scenario files) turn a violation into an `InputError`; the
builder and the scenario reader check against the same names.
"""

from __future__ import annotations

import re

import numpy as np

from tentacle_sim.homogenization.reinforcement import FIBER_MODULUS_RANGE  # [Pa], defined once there

__all__ = ["MAX_BODIES", "MIN_LENGTH", "MAX_LENGTH", "FLUSH", "DENSITY_RANGE", "MAX_MODULUS", "MIN_C1",
           "FIBER_MODULUS_RANGE", "SECTION_STIFFNESS_RANGE", "MAX_DAMPING_TIME", "MAX_POSITION",
           "within_reach", "MAGNET_NAME", "MAX_NAME_LENGTH", "RESERVED_NAMES", "RESERVED_PREFIXES"]

MAX_BODIES = 400
"""Most rigid bodies a chain may have (one per elastic element; see `body_count`).

A step's cost grows as bodies^3 (MuJoCo factorizes the dense 3n x 3n mass matrix of a chain) and
MuJoCo refuses a chain deeper than about 1,020 bodies. Measured on one core (40 mm x 6 mm
magnetized rod, 1 ms steps, MuJoCo 4.1; build, step, static solve at 10 mT):
200 bodies 0.24 s, 9 ms, 1.5 s; 400 bodies 1.8 s, 72 ms (1.2 min of wall time per simulated
second), 11 s; 800 bodies 17 s, 0.67 s (11 min per simulated second), 75 s.
"""

MIN_LENGTH = 1e-6
"""Shortest length, diameter, link length and elastic stretch a design may give [m] (1 um)."""

MAX_LENGTH = 100.0
"""Longest length or diameter (and whole tentacle) a design may give [m]."""

FLUSH = 1e-12
"""Two faces closer than this [m] touch (no elastic stretch between them)."""

DENSITY_RANGE = (1.0, 1e5)  # [kg/m^3]: from aerogels to beyond osmium (22,590)
MAX_MODULUS = 1e12  # Yeoh constants and bulk modulus [Pa] (diamond: E ~ 1.1e12 Pa)
MIN_C1 = 1.0  # [Pa]: the softest gels are ~10 Pa
SECTION_STIFFNESS_RANGE = (1e-30, 1e12)  # EI, GJ [N m^2]
MAX_DAMPING_TIME = 1e3  # [s]
MAX_POSITION = 10.0
"""Largest distance of a clamp (or an obstacle) from the world origin [m]; scenarios use it too."""


def within_reach(position: np.ndarray) -> bool:
    """|position| <= MAX_POSITION, computed without overflow for any finite input."""
    position = np.asarray(position, dtype=float)
    return bool(np.abs(position).max() <= MAX_POSITION and np.linalg.norm(position) <= MAX_POSITION)

MAGNET_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
"""A magnet name: a letter, then letters, digits and underscores (recordings keep it as is)."""

MAX_NAME_LENGTH = 64
RESERVED_NAMES = frozenset({
    "clamp", "clamped", "carriage", "introducer", "tip", "world",  # the builder's bodies, geoms, sites
    "base", "field", "tentacle", "centreline", "desired_path",  # recordings' frames and entities
    "contact", "path", "ftl", "stable",  # metric name prefixes (tip.x, field.magnitude, ...)
})
"""Names a magnet may not take: the generated model, the recordings and the metrics use them."""

RESERVED_PREFIXES = ("link_", "obstacle_")  # the builder's link_<i> bodies, obstacle_<name> geoms


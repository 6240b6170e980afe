"""What a helix reinforcement may be: the one definition of its layouts, fibre models, defaults
and numeric bounds, and the check of a reinforcement against them. SI units, angles in radians.

Everything that reads a reinforcement (``section.make_design``, the ``homogenize`` command, a
design file's ``reinforcement`` table) validates it here, so each rule is written once:

    spec = HelixReinforcement(helices=2, angle=math.radians(61.3), fiber_diameter=200e-6,
                              fiber_modulus=1e9)
    spec.problems()                      # () or (Problem(field, expected, found), ...)
    spec = spec.validate(source, keys)   # the normalized spec, or raises ReinforcementError

``keys`` maps a field to what the user typed (``table_keys("segment[0].reinforcement")``). What
needs the section too (every fibre inside it and clear of the axis, helices of one hand that do
not overlap) is ``section.make_design``'s; what a solve would cost, ``cell.check_cell_size``'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

from tentacle_sim.errors import InputError

__all__ = [
    "DEFAULT_DIAMETER", "DEFAULT_HELIX_RADIUS", "DEFAULT_RING_SPACING", "LAYOUTS", "DEFAULT_LAYOUT",
    "FIBER_MODELS", "DEFAULT_FIBER_MODEL", "DEFAULT_FIBER_POISSON", "MAX_HELICES",
    "MAX_FIBER_ANGLE_DEG", "FIBER_ANGLE_RULE", "MIN_SECTION_DIAMETER", "MAX_SECTION_DIAMETER",
    "FIBER_DIAMETER_RANGE", "HELIX_RADIUS_RANGE", "RING_SPACING_RANGE", "FIBER_MODULUS_RANGE",
    "FIBER_POISSON_RANGE", "TABLE_KEYS", "Problem", "ReinforcementError", "HelixReinforcement",
    "table_keys", "fiber_names",
]

DEFAULT_DIAMETER = 6e-3
"""Finished section diameter of the paper's tentacle [m]."""

DEFAULT_HELIX_RADIUS = 2.25e-3
"""Helix radius [m] of a 6 mm section: the paper's inner helix is cast inside a 4.5 mm mould and
the outer helix is wound on that 4.5 mm core before the 6 mm overmould, so both fibres lie against
the r = 2.25 mm interface. With the default ``"nested"`` layout this is the interface radius (the
fibre centrelines are at 2.25 mm -/+ d/2); with ``"coincident"`` both centrelines are on it. A
section of another diameter scales it (``HelixReinforcement.radius_in``)."""

DEFAULT_RING_SPACING = 1e-3
"""Axial spacing of the theta_H = 90 deg rings [m] (paper, Fig. 4A: rings at 1 mm centres), for
N = 2; N helices at 90 deg give N/2 rings per spacing."""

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

MAX_HELICES = 1000
"""Most helices in a section: more cannot sit side by side around any catheter-sized section
(the hand-spacing check of ``make_design`` limits N to about 4 pi R sin cos(theta) / d); bounded
before any float arithmetic (an integer such as 10**400 has no float)."""

MAX_FIBER_ANGLE_DEG = 90.0
"""Largest fibre angle from the long axis [deg]: 90 is a ring; beyond it the helix only changes hand."""

FIBER_ANGLE_RULE = f"a fibre angle in (0, {MAX_FIBER_ANGLE_DEG:g}] deg"

MIN_SECTION_DIAMETER, MAX_SECTION_DIAMETER = 1e-5, 0.1
"""Section diameters homogenized [m]: from 10 um fibres to a 10 cm rod (catheters are millimetres)."""

FIBER_DIAMETER_RANGE = (1e-6, MAX_SECTION_DIAMETER)
"""Fibre diameter d [m], closed: 1 um (the shortest length a design may give) to the largest
section (the radial-fit check of ``make_design`` bounds it by the section itself)."""

HELIX_RADIUS_RANGE = (1e-6, MAX_SECTION_DIAMETER / 2)
"""Helix radius R [m], closed (the radial-fit check bounds it by the section itself)."""

RING_SPACING_RANGE = (1e-6, 1.0)
"""Axial spacing of 90 deg rings [m], closed (a long cell is refused by its cost, ``cell``)."""

FIBER_MODULUS_RANGE = (1.0, 1e13)
"""Fibre Young's modulus E_f [Pa], closed: from a gel to beyond diamond (1.1e12 Pa)."""

FIBER_POISSON_RANGE = (-1.0, 0.5)
"""Fibre Poisson ratio nu_f [-], open at both ends."""

TABLE_KEYS = ("helices", "angle", "angle_deg", "fiber_diameter", "fiber_modulus", "fiber",
              "helix_radius", "ring_spacing", "layout", "fiber_model", "fiber_poisson")
"""Keys of a reinforcement table (``cache.section_stiffness_for``): the fields of
``HelixReinforcement``, the angle in radians (``angle``) or in degrees (``angle_deg``)."""


def fiber_names() -> tuple[str, ...]:
    """Names of the fibre materials a reinforcement may name (``materials.FIBERS``)."""
    from tentacle_sim.materials import FIBERS

    return tuple(FIBERS)


@dataclass(frozen=True)
class Problem:
    """One broken rule of a reinforcement.

    Attributes:
        field: The ``HelixReinforcement`` field at fault (``"angle"`` for the angle in either unit).
        expected: What a valid value looks like (it names the bound).
        found: The value given (or a text in angle brackets describing it).
    """

    field: str
    expected: str
    found: object

    def error(self, source: str = "homogenize", keys: Mapping[str, str] | None = None
              ) -> "ReinforcementError":
        """This problem as an error naming ``keys[field]`` (default: the field's name)."""
        return ReinforcementError(source, (keys or {}).get(self.field, self.field), self.expected,
                                  self.found)


class ReinforcementError(InputError):
    """A reinforcement value outside its rules (an ``InputError``: the CLI's one line, exit 2)."""


def _number(value) -> float | None:
    """``value`` as a finite float, else None (a bool, a non-number, an int beyond float range,
    inf, nan)."""
    if isinstance(value, bool):
        return None
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        return None
    return v if math.isfinite(v) else None


def _within(value, bounds, what: str, unit: str, field: str, open_ends: bool = False):
    """``(float, None)`` for a number within ``bounds`` (closed, or open with ``open_ends``),
    else ``(None, Problem)``."""
    lo, hi = bounds
    v = _number(value)
    ok = v is not None and ((lo < v < hi) if open_ends else (lo <= v <= hi))
    if ok:
        return v, None
    shown = f"({lo:g}, {hi:g})" if open_ends else f"[{lo:g}, {hi:g}]"
    return None, Problem(field, f"{what} in {shown}{' ' + unit if unit else ''}", value)


def _helices(value):
    what = f"an even integer in [0, {MAX_HELICES}] (N/2 right- and N/2 left-handed helices)"
    if isinstance(value, bool):
        return None, Problem("helices", what, value)
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        value = int(value)
    if not isinstance(value, int):
        import numpy as np

        if not isinstance(value, np.integer):
            return None, Problem("helices", what, value)
        value = int(value)
    if not 0 <= value <= MAX_HELICES or value % 2:  # before any float arithmetic
        return None, Problem("helices", what, value)
    return value, None


def _angle(value):
    """theta_H [rad] in (0, pi/2]; up to 1e-12 rad above pi/2 is clamped to pi/2."""
    top = math.radians(MAX_FIBER_ANGLE_DEG)
    if value is None:
        return None, Problem("angle", FIBER_ANGLE_RULE, None)
    v = _number(value)
    if v is None or v <= 0.0 or v > top + 1e-12:
        shown = value if v is None else f"<{value!r} rad ({math.degrees(v):.6g} deg)>"
        return None, Problem("angle", f"{FIBER_ANGLE_RULE}, i.e. (0, {top:.6g}] rad", shown)
    return min(v, top), None


@dataclass(frozen=True)
class HelixReinforcement:
    """A helix reinforcement as given, before its section is known (SI units, angle in rad).

    The constructor keeps the values as they are; ``problems`` lists every rule they break, in
    field order, and ``validate`` returns the normalized reinforcement (``helices`` an int, the
    numbers floats, a named fibre's modulus and Poisson ratio filled in, rings "coincident").

    Attributes:
        helices: N, an even integer in [0, ``MAX_HELICES``] (0 = unreinforced: nothing else is
            checked but ``layout`` and ``fiber_model``).
        angle: theta_H from the long axis [rad] in (0, pi/2] (pi/2: rings).
        fiber_diameter: d [m] in ``FIBER_DIAMETER_RANGE``.
        fiber_modulus: E_f [Pa] in ``FIBER_MODULUS_RANGE``; None for the named fibre's.
        fiber: A name in ``materials.FIBERS``, or None.
        helix_radius: R [m] in ``HELIX_RADIUS_RANGE``; None for ``DEFAULT_HELIX_RADIUS`` scaled
            with the section (``radius_in``).
        ring_spacing: Axial spacing of 90 deg rings [m] in ``RING_SPACING_RANGE``.
        layout: A key of ``LAYOUTS``.
        fiber_model: A key of ``FIBER_MODELS``.
        fiber_poisson: nu_f [-] in ``FIBER_POISSON_RANGE`` (open); None for the named fibre's,
            else ``DEFAULT_FIBER_POISSON``.
    """

    helices: int = 0
    angle: float | None = None
    fiber_diameter: float | None = None
    fiber_modulus: float | None = None
    fiber: str | None = None
    helix_radius: float | None = None
    ring_spacing: float = DEFAULT_RING_SPACING
    layout: str = DEFAULT_LAYOUT
    fiber_model: str = DEFAULT_FIBER_MODEL
    fiber_poisson: float | None = None

    def _normalized(self):
        from tentacle_sim.materials import FIBERS

        found: list[Problem] = []
        out: dict = {}

        def take(name, result):
            value, problem = result
            if problem is not None:
                found.append(problem)
            out[name] = value

        take("helices", _helices(self.helices))
        if not isinstance(self.layout, str) or self.layout not in LAYOUTS:
            found.append(Problem("layout", f"one of {sorted(LAYOUTS)}", self.layout))
        if not isinstance(self.fiber_model, str) or self.fiber_model not in FIBER_MODELS:
            found.append(Problem("fiber_model", f"one of {sorted(FIBER_MODELS)}", self.fiber_model))
        if out["helices"] == 0:  # no hands to arrange
            return (None if found else replace(self, helices=0)), tuple(found)
        take("angle", _angle(self.angle))
        modulus, named = self.fiber_modulus, None
        if self.fiber is not None:
            named = FIBERS.get(self.fiber) if isinstance(self.fiber, str) else None
            if named is None:
                found.append(Problem("fiber", f"one of {sorted(FIBERS)}", self.fiber))
            elif modulus is None:
                modulus = named.youngs_modulus
        if modulus is None and (named is not None or self.fiber is None):
            found.append(Problem("fiber_modulus", "a fibre modulus E_f > 0 [Pa] (or a fibre name)",
                                 None))
        elif modulus is not None:
            take("fiber_modulus", _within(modulus, FIBER_MODULUS_RANGE, "a fibre modulus E_f",
                                          "Pa", "fiber_modulus"))
        if self.fiber_diameter is None:
            found.append(Problem("fiber_diameter", "a fibre diameter d > 0 [m]", None))
        else:
            take("fiber_diameter", _within(self.fiber_diameter, FIBER_DIAMETER_RANGE,
                                           "a fibre diameter d", "m", "fiber_diameter"))
        if self.helix_radius is not None:
            take("helix_radius", _within(self.helix_radius, HELIX_RADIUS_RANGE, "a helix radius",
                                         "m", "helix_radius"))
        take("ring_spacing", _within(self.ring_spacing, RING_SPACING_RANGE, "a ring spacing",
                                     "m", "ring_spacing"))
        if self.fiber_poisson is None:
            out["fiber_poisson"] = named.poisson_ratio if named else DEFAULT_FIBER_POISSON
        else:
            take("fiber_poisson", _within(self.fiber_poisson, FIBER_POISSON_RANGE,
                                          "a fibre Poisson ratio", "", "fiber_poisson", True))
        if found:
            return None, tuple(found)
        layout = "coincident" if out["angle"] == math.pi / 2 else self.layout  # rings sit on R
        return replace(self, **out, fiber=self.fiber or "", layout=layout), ()

    def problems(self) -> tuple[Problem, ...]:
        """Every rule these values break, in field order (empty: valid)."""
        return self._normalized()[1]

    def validate(self, source: str = "homogenize", keys: Mapping[str, str] | None = None
                 ) -> "HelixReinforcement":
        """The normalized reinforcement.

        Args:
            source: Origin of the values, named in the error (a file name, "command line").
            keys: Display name of each field in the error (default: the field's name).

        Raises:
            ReinforcementError: for the first of ``problems()``, naming its key.
        """
        spec, found = self._normalized()
        if found:
            raise found[0].error(source, keys)
        return spec

    def radius_in(self, diameter: float) -> float:
        """Helix radius R [m] in a section of ``diameter`` [m]: the given one, else
        ``DEFAULT_HELIX_RADIUS`` scaled with the section."""
        if self.helix_radius is not None:
            return float(self.helix_radius)
        return DEFAULT_HELIX_RADIUS * diameter / DEFAULT_DIAMETER


def table_keys(prefix: str, angle_key: str = "angle_deg") -> dict[str, str]:
    """Display names of a reinforcement table's fields under ``prefix``
    (``"segment[0].reinforcement"``), for ``validate`` and ``make_design``'s ``keys``:
    ``{"helices": "<prefix>.helices", ..., "angle": "<prefix>.<angle_key>"}``."""
    keys = {k: f"{prefix}.{k}" for k in TABLE_KEYS if k not in ("angle", "angle_deg")}
    keys["angle"] = f"{prefix}.{angle_key}"
    return keys

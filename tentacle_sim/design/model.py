"""The design data model: frozen, validated dataclasses of a tentacle. SI units; angles in radians.

A design lists the elastomer, the segments from the clamp outwards, and the rigid magnets. Files are
read by `tentacle_sim.design.reader`, written by `tentacle_sim.design.writer`; the bounds every value
must keep live in `tentacle_sim.design.limits`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tentacle_sim.constants import NDFEB_DENSITY
from tentacle_sim.materials import Elastomer

__all__ = ["Stiffness", "Reinforcement", "Magnetization", "SegmentSpec", "MagnetSpec", "Design",
           "euler_xyz_to_quat"]

@dataclass(frozen=True)
class Stiffness:
    """Section stiffness.

    Attributes:
        EI: Bending stiffness [N m^2] (both bending axes).
        GJ: Torsional stiffness [N m^2].
        EI2: Bending stiffness about d2 [N m^2] if it differs from EI, else None.
        source: Where the numbers came from (``"elastomer"``, ``"override"``, ``"homogenization"``).
    """

    EI: float
    GJ: float
    EI2: float | None = None
    source: str = "override"

    @property
    def bending(self) -> tuple[float, float]:
        """(EI about d1, EI about d2) [N m^2]."""
        return (self.EI, self.EI if self.EI2 is None else self.EI2)


@dataclass(frozen=True)
class Reinforcement:
    """Helical fibre reinforcement of a segment (resolved by `tentacle_sim.homogenization`).

    Attributes:
        helices: Number of helices N (even; N/2 right-, N/2 left-handed) [-].
        angle: Fibre angle from the long axis [rad].
        fiber: Fibre material name (see `materials.FIBERS`), or None when `fiber_modulus` is given.
        fiber_diameter: Fibre diameter d [m].
        fiber_modulus: Fibre Young's modulus E_f [Pa] (from `fiber` when not given).
        helix_radius: Helix radius [m], or None for the default (see
            `tentacle_sim.homogenization.section.DEFAULT_HELIX_RADIUS`).
        layout: Radial arrangement of the two hands ("nested" or "coincident"), or None for
            the default ("nested": the prototype's build).
        fiber_model: How the fibres carry load in the homogenization: "beam" (axial force,
            shear, torsion and bending, bonded to the elastomer: the default) or "truss" (axial
            only, the paper's FE model; docs/torsional_stiffness.md), or None for the default.
    """

    helices: int
    angle: float
    fiber: str | None
    fiber_diameter: float
    fiber_modulus: float
    helix_radius: float | None = None
    layout: str | None = None
    fiber_model: str | None = None


@dataclass(frozen=True)
class Magnetization:
    """Hard-magnetic elastomer: uniform magnetization of a segment.

    Attributes:
        remanence: Br [T]; magnetization M = Br/mu0 [A/m].
        direction: Unit vector in the local rest frame (d1, d2, d3) [-].
    """

    remanence: float
    direction: np.ndarray


@dataclass(frozen=True)
class SegmentSpec:
    """One segment of the tentacle, clamp outwards.

    Attributes:
        index: Position in the design, 0 at the clamp.
        start: Arc length of its proximal end from the clamp [m].
        length: Length [m].
        diameter: Outer diameter [m].
        elastomer: Its elastomer.
        stiffness: Explicit section stiffness, or None.
        reinforcement: Fibre reinforcement, or None.
        magnetization: Magnetized elastomer, or None.
    """

    index: int
    start: float
    length: float
    diameter: float
    elastomer: Elastomer
    stiffness: Stiffness | None = None
    reinforcement: Reinforcement | None = None
    magnetization: Magnetization | None = None

    @property
    def end(self) -> float:
        return self.start + self.length


@dataclass(frozen=True)
class MagnetSpec:
    """A rigid cylindrical permanent magnet embedded on the centreline.

    Attributes:
        name: ``magnet_1`` is nearest the clamp.
        position: Arc length of its centre from the clamp [m].
        direction: Magnetization direction, unit vector in the local rest frame [-].
        diameter: [m].
        length: [m].
        remanence: Br [T].
        density: [kg/m^3].
    """

    name: str
    position: float
    direction: np.ndarray
    diameter: float
    length: float
    remanence: float
    density: float = NDFEB_DENSITY

    @property
    def volume(self) -> float:
        """[m^3]."""
        return math.pi * self.diameter**2 / 4.0 * self.length

    @property
    def start(self) -> float:
        return self.position - self.length / 2.0

    @property
    def end(self) -> float:
        return self.position + self.length / 2.0


@dataclass(frozen=True)
class Design:
    """A validated tentacle design.

    Attributes:
        name: Label.
        source: File it came from (for messages).
        link_length: Target length of an elastic link [m].
        segments: Clamp outwards.
        magnets: Ordered by position.
        base_position: Clamp position, world frame [m].
        base_quaternion: Clamp orientation (w, x, y, z); default 180 deg about world x.
        damping_time: Relaxation time of the stiffness-proportional joint damping [s].
        magnet_interaction: Whether the rigid magnets exert dipole-dipole forces and torques on
            each other (``[tentacle] magnet_interaction``; see docs/magnetics.md).
    """

    name: str
    source: str
    link_length: float
    segments: tuple[SegmentSpec, ...]
    magnets: tuple[MagnetSpec, ...]
    base_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_quaternion: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0, 0.0]))
    damping_time: float = 0.02
    magnet_interaction: bool = True

    @property
    def total_length(self) -> float:
        """[m]."""
        return self.segments[-1].end

    def segment_at(self, s: float) -> SegmentSpec:
        """The segment containing arc length `s` [m] (the distal one at a boundary)."""
        for seg in self.segments:
            if s < seg.end:
                return seg
        return self.segments[-1]


def euler_xyz_to_quat(angles_rad: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of intrinsic x-y-z Euler angles [rad] (`rotations.quat_from_euler_xyz`)."""
    from tentacle_sim.geometry.rotations import quat_from_euler_xyz

    return quat_from_euler_xyz(angles_rad)


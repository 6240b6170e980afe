"""Design files (TOML) -> a validated, frozen `Design`. SI units; angles only in ``*_deg`` keys.

A design lists the elastomer, the segments from the clamp outwards, and the rigid magnets. See
`models/designs/` for examples and README.md for every key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tentacle_sim.constants import MAGNET_GRADES, NDFEB_DENSITY
from tentacle_sim.errors import InputError
from tentacle_sim.materials import ELASTOMERS, Elastomer
from tentacle_sim.tomlio import TableReader, read_toml

__all__ = [
    "Stiffness",
    "Reinforcement",
    "Magnetization",
    "SegmentSpec",
    "MagnetSpec",
    "Design",
    "load_design",
    "parse_design",
    "euler_xyz_to_quat",
    "MAX_LINKS",
]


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
    """

    helices: int
    angle: float
    fiber: str | None
    fiber_diameter: float
    fiber_modulus: float
    helix_radius: float | None = None
    layout: str | None = None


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

    @property
    def area(self) -> float:
        """Cross-section area [m^2]."""
        return math.pi * self.diameter**2 / 4.0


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
    """

    name: str
    source: str
    link_length: float
    segments: tuple[SegmentSpec, ...]
    magnets: tuple[MagnetSpec, ...]
    base_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_quaternion: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0, 0.0]))
    damping_time: float = 0.02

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
    """Quaternion (w, x, y, z) of intrinsic x-y-z Euler angles [rad]."""
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for axis, angle in zip(np.eye(3), angles_rad):
        r = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
        q = _quat_mul(q, r)
    return q / np.linalg.norm(q)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


MAX_LINKS = 2000
"""Most links a design may be cut into (a chain's step cost grows roughly as links^3)."""

_TOP_KEYS = ("tentacle", "elastomer", "segment", "magnet")
_TENTACLE_KEYS = ("name", "link_length", "base_position", "base_euler_deg", "damping_time")
_ELASTOMER_KEYS = ("name", "yeoh", "bulk_modulus", "density")
_SEGMENT_KEYS = ("length", "diameter", "elastomer", "stiffness", "reinforcement", "magnetization")
_MAGNET_KEYS = ("name", "position", "direction", "diameter", "length", "grade", "remanence", "density")
_REINFORCEMENT_KEYS = ("helices", "angle_deg", "fiber", "fiber_diameter", "fiber_modulus", "helix_radius",
                       "layout")
_LAYOUTS = ("nested", "coincident")


def load_design(path: str | Path) -> Design:
    """Read and validate a design file.

    Raises:
        InputError: the file is missing, malformed, or inconsistent.
    """
    return parse_design(read_toml(path), str(path))


def _parse_elastomer(t: TableReader) -> Elastomer:
    t.check_keys(_ELASTOMER_KEYS)
    if t.has("yeoh"):
        c = t.vector("yeoh", 3, unit="Pa")
        if c[0] <= 0:
            raise t.error("yeoh", "C1 > 0 [Pa]", list(c))
        kappa = t.number("bulk_modulus", positive=True, unit="Pa")
        if kappa <= 2.0 * c[0] / 3.0:
            raise t.error("bulk_modulus", f"a bulk modulus above 2*C1/3 = {2 * c[0] / 3:g} Pa (nu > 0)", kappa)
        density = t.number("density", positive=True, unit="kg/m^3")
        return Elastomer(t.string("name", "custom"), (float(c[0]), float(c[1]), float(c[2])), kappa, density)
    name = t.string("name", "ecoflex-00-30")
    if name not in ELASTOMERS:
        raise t.error("name", "a known elastomer (" + ", ".join(ELASTOMERS) + ") or a yeoh = [...] table", name)
    for key in ("bulk_modulus", "density"):
        if t.has(key):
            raise t.error(key, "no override of a named elastomer (give yeoh, bulk_modulus, density)", t.raw(key))
    return ELASTOMERS[name]


def _parse_reinforcement(t: TableReader) -> Reinforcement:
    from tentacle_sim.materials import FIBERS

    t.check_keys(_REINFORCEMENT_KEYS)
    helices = t.integer("helices", minimum=0)
    if helices % 2:
        raise t.error("helices", "an even number of helices (pairs of left- and right-handed)", helices)
    angle_deg = t.number("angle_deg")
    if not 0.0 < angle_deg <= 90.0:
        raise t.error("angle_deg", "a fibre angle in (0, 90] degrees from the long axis", angle_deg)
    fiber = t.string("fiber", None) if t.has("fiber") else None
    if fiber is not None and fiber not in FIBERS:
        raise t.error("fiber", "one of " + ", ".join(FIBERS), fiber)
    if t.has("fiber_modulus"):
        modulus = t.number("fiber_modulus", positive=True, unit="Pa")
    elif fiber is not None:
        modulus = FIBERS[fiber].youngs_modulus
    else:
        raise t.error("fiber", "a fibre name or a fiber_modulus [Pa]", "<missing key>")
    helix_radius = t.number("helix_radius", positive=True, unit="m") if t.has("helix_radius") else None
    layout = t.string("layout", None) if t.has("layout") else None
    if layout is not None and layout not in _LAYOUTS:
        raise t.error("layout", "one of " + ", ".join(_LAYOUTS), layout)
    return Reinforcement(helices, math.radians(angle_deg), fiber,
                         t.number("fiber_diameter", positive=True, unit="m"), modulus, helix_radius,
                         layout)


def _parse_stiffness(t: TableReader) -> Stiffness:
    t.check_keys(("EI", "GJ", "EI2"))
    ei2 = t.number("EI2", positive=True, unit="N m^2") if t.has("EI2") else None
    return Stiffness(t.number("EI", positive=True, unit="N m^2"), t.number("GJ", positive=True, unit="N m^2"),
                     ei2, "override")


def _unit(v: np.ndarray, t: TableReader, key: str) -> np.ndarray:
    """`v` scaled to unit length (scaled by its largest entry first, so 1e200 or 1e-200 work)."""
    w = v / np.abs(v).max()
    out = w / np.linalg.norm(w)
    if not np.all(np.isfinite(out)):
        raise t.error(key, "a direction vector with a finite, non-zero length", list(v))
    return out


def parse_design(table: dict, source: str) -> Design:
    """Validate a parsed design table (a whole file, or a scenario's inline ``[design]``).

    Raises:
        InputError: naming `source`, the key, the expectation and the value.
    """
    root = TableReader(table, source)
    root.check_keys(_TOP_KEYS)
    tent = root.sub("tentacle", {})
    tent.check_keys(_TENTACLE_KEYS)
    name = tent.string("name", Path(source).stem)
    link_length = tent.number("link_length", 1e-3, positive=True, unit="m")
    base_position = tent.vector("base_position", 3, [0.0, 0.0, 0.0], unit="m")
    base_euler = tent.vector("base_euler_deg", 3, [180.0, 0.0, 0.0], unit="deg")
    damping_time = tent.number("damping_time", 0.02, positive=True, unit="s")
    default_elastomer = _parse_elastomer(root.sub("elastomer", {}))

    seg_tables = root.tables("segment")
    if not seg_tables:
        raise root.error("segment", "at least one [[segment]] table", "<missing key>")
    segments = []
    start = 0.0
    for i, st in enumerate(seg_tables):
        st.check_keys(_SEGMENT_KEYS)
        length = st.number("length", positive=True, unit="m")
        diameter = st.number("diameter", positive=True, unit="m")
        elastomer = _parse_elastomer(st.sub("elastomer")) if st.has("elastomer") else default_elastomer
        stiffness = _parse_stiffness(st.sub("stiffness")) if st.has("stiffness") else None
        reinforcement = _parse_reinforcement(st.sub("reinforcement")) if st.has("reinforcement") else None
        if stiffness is not None and reinforcement is not None:
            raise st.error("stiffness", "either stiffness or reinforcement, not both", "<both given>")
        magnetization = None
        if st.has("magnetization"):
            mt = st.sub("magnetization")
            mt.check_keys(("remanence", "direction"))
            magnetization = Magnetization(mt.number("remanence", positive=True, unit="T"),
                                          _unit(mt.vector("direction", 3, nonzero=True), mt, "direction"))
        segments.append(SegmentSpec(i, start, length, diameter, elastomer, stiffness, reinforcement,
                                    magnetization))
        start += length
    total = start
    if total / link_length > MAX_LINKS:
        raise tent.error("link_length", f"a link length >= {total / MAX_LINKS:g} m (at most {MAX_LINKS} "
                         "links: the chain's cost grows as the cube of its length in links)", link_length)

    magnets = []
    for i, mt in enumerate(root.tables("magnet")):
        mt.check_keys(_MAGNET_KEYS)
        position = mt.number("position", nonnegative=True, unit="m")
        diameter = mt.number("diameter", 3.2e-3, positive=True, unit="m")
        length = mt.number("length", 3.2e-3, positive=True, unit="m")
        if mt.has("remanence") and mt.has("grade"):
            raise mt.error("remanence", "either grade or remanence, not both", "<both given>")
        if mt.has("remanence"):
            remanence = mt.number("remanence", positive=True, unit="T")
        else:
            grade = mt.string("grade", "N52")
            if grade not in MAGNET_GRADES:
                raise mt.error("grade", "one of " + ", ".join(MAGNET_GRADES), grade)
            remanence = MAGNET_GRADES[grade]
        if position - length / 2 < 0 or position + length / 2 > total + 1e-12:
            raise mt.error("position", f"a magnet centre in [{length / 2:g}, {total - length / 2:g}] m "
                           f"so the {length:g} m magnet lies inside the {total:g} m tentacle", position)
        around = [s for s in segments if s.start < position + length / 2 and s.end > position - length / 2]
        thinnest = min(s.diameter for s in around)
        if diameter >= thinnest:
            raise mt.error("diameter", f"a magnet thinner than every segment it lies in ({thinnest:g} m)",
                           diameter)
        magnets.append(MagnetSpec(mt.string("name", ""), position, _unit(mt.vector("direction", 3, nonzero=True), mt, "direction"),
                                  diameter, length, remanence,
                                  mt.number("density", NDFEB_DENSITY, positive=True, unit="kg/m^3")))
    order = sorted(range(len(magnets)), key=lambda k: magnets[k].position)
    ordered = []
    for rank, k in enumerate(order):
        m = magnets[k]
        ordered.append(MagnetSpec(m.name or f"magnet_{rank + 1}", m.position, m.direction, m.diameter,
                                  m.length, m.remanence, m.density))
    for a, b in zip(ordered, ordered[1:]):
        if b.start < a.end - 1e-12:
            k = order[ordered.index(b)]
            raise InputError(source, f"magnet[{k}].position",
                             f"a magnet that does not overlap {a.name} (which ends at {a.end:g} m)", b.position)
    names = [m.name for m in ordered]
    if len(set(names)) != len(names):
        raise InputError(source, "magnet.name", "unique magnet names", names)
    return Design(name, str(source), link_length, tuple(segments), tuple(ordered), base_position,
                  euler_xyz_to_quat(np.radians(base_euler)), damping_time)

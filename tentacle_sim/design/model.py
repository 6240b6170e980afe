"""Design files (TOML) -> a validated, frozen `Design`. SI units; angles only in ``*_deg`` keys.

A design lists the elastomer, the segments from the clamp outwards, and the rigid magnets. See
`models/designs/` for examples and README.md for every key.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tentacle_sim.constants import MAGNET_GRADES, MAX_REMANENCE, NDFEB_DENSITY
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
    "elastic_stretches",
    "body_count",
    "check_body_count",
    "MAX_BODIES",
    "MIN_LENGTH",
    "MAX_LENGTH",
    "MAGNET_NAME",
    "RESERVED_NAMES",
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

_DENSITY = (1.0, 1e5)  # [kg/m^3]: from aerogels to beyond osmium (22,590)
_MAX_MODULUS = 1e12  # Yeoh constants and bulk modulus [Pa] (diamond: E ~ 1.1e12 Pa)
_MIN_C1 = 1.0  # [Pa]: the softest gels are ~10 Pa
_FIBER_MODULUS = (1.0, 1e13)  # [Pa]
_SECTION_STIFFNESS = (1e-30, 1e12)  # EI, GJ [N m^2]
_MAX_DAMPING_TIME = 1e3  # [s]
MAX_POSITION = 10.0
"""Largest distance of a clamp (or an obstacle) from the world origin [m]; scenarios use it too."""


def within_reach(position: np.ndarray) -> bool:
    """|position| <= MAX_POSITION, computed without overflow for any finite input."""
    position = np.asarray(position, dtype=float)
    return bool(np.abs(position).max() <= MAX_POSITION and np.linalg.norm(position) <= MAX_POSITION)

MAGNET_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
"""A magnet name: a letter, then letters, digits and underscores (recordings keep it as is)."""

_MAX_NAME = 64
RESERVED_NAMES = frozenset({
    "clamp", "clamped", "carriage", "introducer", "tip", "world",  # the builder's bodies, geoms, sites
    "base", "field", "tentacle", "centreline", "desired_path",  # recordings' frames and entities
    "contact", "path", "ftl", "stable",  # metric name prefixes (tip.x, field.magnitude, ...)
})
"""Names a magnet may not take: the generated model, the recordings and the metrics use them."""

_RESERVED_PREFIXES = ("link_", "obstacle_")  # the builder's link_<i> bodies, obstacle_<name> geoms


def _short(value: object, limit: int = 80) -> object:
    """`value` for a message: as is when its repr is short, else its repr cut to `limit` characters."""
    text = repr(value)
    if len(text) <= limit:
        return value
    return f"<{text[:limit]}... ({len(text)} characters)>"


def _bounded(t: TableReader, key: str, lo: float, hi: float, unit: str, default=..., *,
             what: str = "a number", why: str = "") -> float:
    """A positive number in [lo, hi] from `t`, else `InputError` naming the bounds."""
    value = t.number(key, default, positive=True, unit=unit)
    if not lo <= value <= hi:  # positive=True already keeps a lower bound of 0 open
        note = f"; {why}" if why else ""
        raise t.error(key, f"{what} in {'(' if lo == 0 else '['}{lo:g}, {hi:g}] {unit}{note}", value)
    return value


def _length(t: TableReader, key: str, default=..., what: str = "a length") -> float:
    return _bounded(t, key, MIN_LENGTH, MAX_LENGTH, "m", default, what=what,
                    why="1 um is the shortest the chain can resolve")

_TOP_KEYS = ("tentacle", "elastomer", "segment", "magnet")
_TENTACLE_KEYS = ("name", "link_length", "base_position", "base_euler_deg", "damping_time", "magnet_interaction")
_ELASTOMER_KEYS = ("name", "yeoh", "bulk_modulus", "density")
_SEGMENT_KEYS = ("length", "diameter", "elastomer", "stiffness", "reinforcement", "magnetization")
_MAGNET_KEYS = ("name", "position", "direction", "diameter", "length", "grade", "remanence", "density")
_REINFORCEMENT_KEYS = ("helices", "angle_deg", "fiber", "fiber_diameter", "fiber_modulus", "helix_radius",
                       "layout", "fiber_model")
_LAYOUTS = ("nested", "coincident")
_FIBER_MODELS = ("truss", "beam")


def load_design(path: str | Path) -> Design:
    """Read and validate a design file, with every segment's section stiffness resolved
    (`stiffness.resolve_stiffness`: a reinforcement is homogenized here, not when a chain is built).

    Raises:
        InputError: the file is missing, malformed, or inconsistent.
    """
    from tentacle_sim.design.stiffness import resolve_stiffness

    return resolve_stiffness(parse_design(read_toml(path), str(path)))


def _parse_elastomer(t: TableReader) -> Elastomer:
    t.check_keys(_ELASTOMER_KEYS)
    if t.has("yeoh"):
        c = t.vector("yeoh", 3, unit="Pa")
        if not _MIN_C1 <= c[0] <= _MAX_MODULUS or np.abs(c[1:]).max() > _MAX_MODULUS:
            raise t.error("yeoh", f"[C1, C2, C3] with C1 in [{_MIN_C1:g}, {_MAX_MODULUS:g}] Pa and "
                          f"|C2|, |C3| <= {_MAX_MODULUS:g} Pa", [float(x) for x in c])
        kappa = t.number("bulk_modulus", positive=True, unit="Pa")
        if not 2.0 * c[0] / 3.0 < kappa <= _MAX_MODULUS:
            raise t.error("bulk_modulus", f"a bulk modulus in ({2 * c[0] / 3:g}, {_MAX_MODULUS:g}] Pa (above "
                          "2*C1/3: nu > 0)", kappa)
        density = _bounded(t, "density", *_DENSITY, "kg/m^3", what="a density")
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
        modulus = _bounded(t, "fiber_modulus", *_FIBER_MODULUS, "Pa", what="a fibre modulus")
    elif fiber is not None:
        modulus = FIBERS[fiber].youngs_modulus
    else:
        raise t.error("fiber", "a fibre name or a fiber_modulus [Pa]", "<missing key>")
    helix_radius = _length(t, "helix_radius", what="a helix radius") if t.has("helix_radius") else None
    layout = t.string("layout", None) if t.has("layout") else None
    if layout is not None and layout not in _LAYOUTS:
        raise t.error("layout", "one of " + ", ".join(_LAYOUTS), layout)
    fiber_model = t.string("fiber_model", None) if t.has("fiber_model") else None
    if fiber_model is not None and fiber_model not in _FIBER_MODELS:
        raise t.error("fiber_model", "one of " + ", ".join(_FIBER_MODELS), fiber_model)
    return Reinforcement(helices, math.radians(angle_deg), fiber,
                         _length(t, "fiber_diameter", what="a fibre diameter"), modulus, helix_radius,
                         layout, fiber_model)


def _parse_stiffness(t: TableReader) -> Stiffness:
    t.check_keys(("EI", "GJ", "EI2"))
    def stiffness(key: str) -> float:
        return _bounded(t, key, *_SECTION_STIFFNESS, "N m^2", what="a section stiffness")

    ei2 = stiffness("EI2") if t.has("EI2") else None
    return Stiffness(stiffness("EI"), stiffness("GJ"), ei2, "override")


def _unit(v: np.ndarray, t: TableReader, key: str) -> np.ndarray:
    """`v` scaled to unit length (scaled by its largest entry first, so 1e200 or 1e-200 work)."""
    w = v / np.abs(v).max()
    out = w / np.linalg.norm(w)
    if not np.all(np.isfinite(out)):
        raise t.error(key, "a direction vector with a finite, non-zero length", list(v))
    return out


def elastic_stretches(design: Design) -> list[tuple[float, float, int]]:
    """(start, end, segment index) [m] of every stretch with no magnet in it, clamp outwards.

    The tentacle is cut at segment boundaries and magnet faces; a stretch shorter than `FLUSH`
    is no stretch (the faces touch).
    """
    cuts = sorted({0.0, design.total_length, *[s.end for s in design.segments],
                   *[m.start for m in design.magnets], *[m.end for m in design.magnets]})
    out = []
    for a, b in zip(cuts, cuts[1:]):
        if b - a < FLUSH:
            continue
        mid = 0.5 * (a + b)
        if any(m.start <= mid <= m.end for m in design.magnets):
            continue
        out.append((a, b, design.segment_at(mid).index))
    return out


def _elements(length: float, link_length: float) -> int:
    """Elastic elements a stretch of `length` is cut into (see `tentacle_sim.chain.builder`)."""
    return max(1, round(length / link_length))


def body_count(design: Design, link_length: float | None = None) -> int:
    """Movable rigid bodies `tentacle_sim.chain.builder.chain_layout` makes: one per elastic element.

    Args:
        design: The design.
        link_length: A link length overriding the design's [m] (a scenario's), or None.
    """
    h = design.link_length if link_length is None else link_length
    return sum(_elements(b - a, h) for a, b, _ in elastic_stretches(design))


def _body_count_error(design: Design, source: str, link_length: float | None = None,
                      key: str = "tentacle.link_length") -> InputError | None:
    """An `InputError` when `design` (at `link_length`) makes more than `MAX_BODIES` bodies."""
    h = design.link_length if link_length is None else link_length
    n = body_count(design, h)
    if n <= MAX_BODIES:
        return None
    cost = (f"at most {MAX_BODIES} bodies: a 1 ms step costs ~70 ms at 400 bodies and grows as "
            "bodies^3, and MuJoCo refuses chains deeper than ~1,020 bodies")
    stretches = elastic_stretches(design)
    if len(stretches) > MAX_BODIES:  # no link length helps: the magnets and segments cut it too finely
        key = "magnet" if len(design.magnets) >= len(design.segments) else "segment"
        return InputError(source, key, f"{cost}; {len(design.segments)} segments and {len(design.magnets)} "
                          f"magnets cut the tentacle into {len(stretches)} elastic stretches of >= 1 body "
                          "each", f"<{len(stretches)} stretches>")
    # the smallest link length that fits, by bisection (the count never grows with the link length;
    # at the tentacle's length every stretch is one body)
    lo, hi = h, max(design.total_length, h)
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if sum(_elements(b - a, mid) for a, b, _ in stretches) <= MAX_BODIES:
            hi = mid
        else:
            lo = mid
    digits = 10 ** (math.floor(math.log10(hi)) - 2)  # hi rounded up to 3 significant digits
    return InputError(source, key,
                      f"a link length >= {math.ceil(hi / digits) * digits:.3g} m ({cost}; this one makes {n})", h)


def check_body_count(design: Design, link_length: float | None = None, source: str | None = None,
                     key: str = "tentacle.link_length") -> None:
    """Raise `InputError` when `design` at `link_length` (default: its own) makes more than
    `MAX_BODIES` bodies.

    Args:
        design: The design.
        link_length: A link length overriding the design's [m] (a scenario's), or None.
        source: The file that sets the link length, for the message (default: the design's).
        key: Its dotted key there (a scenario's is ``"simulation.link_length"``).
    """
    error = _body_count_error(design, design.source if source is None else source, link_length, key)
    if error is not None:
        raise error


def _check_name(mt: TableReader, name: str) -> None:
    if not isinstance(name, str) or len(name) > _MAX_NAME or not MAGNET_NAME.match(name):
        raise mt.error("name", f"a name of at most {_MAX_NAME} characters: a letter, then letters, digits "
                       "or underscores ([A-Za-z][A-Za-z0-9_]*)", _short(name))
    if name in RESERVED_NAMES or name.startswith(_RESERVED_PREFIXES):
        raise mt.error("name", "a name the model and recordings do not use themselves (not "
                       + ", ".join(sorted(RESERVED_NAMES)) + ", nor link_* or obstacle_*)", name)


def _check_stretches(design: Design, source: str, order: list[int]) -> None:
    """Every elastic stretch is at least `MIN_LENGTH`, and there is one."""
    stretches = elastic_stretches(design)
    if not stretches:
        k = max(range(len(design.magnets)), key=lambda i: design.magnets[i].length)
        raise InputError(source, f"magnet[{order[k]}].length",
                         f"magnets that leave some of the {design.total_length:g} m tentacle elastic (they "
                         "cover all of it: nothing could bend)", design.magnets[k].length)
    for a, b, _ in stretches:
        if b - a >= MIN_LENGTH * (1 - 1e-9):
            continue
        # a short stretch has a magnet face at one end (segments are >= MIN_LENGTH)
        k = next((i for i, m in enumerate(design.magnets) if min(abs(m.start - b), abs(m.end - a)) < FLUSH),
                 None)
        if k is None:
            continue
        m = design.magnets[k]
        raise InputError(source, f"magnet[{order[k]}].position",
                         f"a magnet flush with (0 m) or at least {MIN_LENGTH:g} m from the clamp, the tip, "
                         f"segment boundaries and other magnets ({m.name} leaves an elastic stretch of "
                         f"{b - a:.3g} m at [{a:.9g}, {b:.9g}] m)", m.position)


def parse_design(table: dict, source: str) -> Design:
    """Validate a parsed design table (a whole file, or a scenario's inline ``[design]``).

    Raises:
        InputError: naming `source`, the key, the expectation and the value.
    """
    root = TableReader(table, source)
    root.check_keys(_TOP_KEYS)
    tentacle = root.sub("tentacle", {})
    name, link_length, base_position, base_euler, damping_time = _parse_tentacle(tentacle, source)
    segments = _parse_segments(root, _parse_elastomer(root.sub("elastomer", {})))
    magnets, order = _parse_magnets(root, segments, source)
    design = Design(name, str(source), link_length, segments, magnets, base_position,
                    euler_xyz_to_quat(np.radians(base_euler)), damping_time,
                    tentacle.boolean("magnet_interaction", True))
    if magnets:
        _check_stretches(design, source, order)
    check_body_count(design, source=source)
    return design


def _parse_tentacle(tent: TableReader, source: str):
    """(name, link_length [m], base_position [m], base_euler_deg [deg], damping_time [s])."""
    tent.check_keys(_TENTACLE_KEYS)
    name = tent.string("name", Path(source).stem)
    link_length = _length(tent, "link_length", 1e-3, what="a link length")
    base_position = tent.vector("base_position", 3, [0.0, 0.0, 0.0], unit="m")
    if not within_reach(base_position):
        raise tent.error("base_position", f"a clamp position within {MAX_POSITION:g} m of the origin [m]",
                         [float(x) for x in base_position])
    base_euler = tent.vector("base_euler_deg", 3, [180.0, 0.0, 0.0], unit="deg")
    damping_time = _bounded(tent, "damping_time", 0.0, _MAX_DAMPING_TIME, "s", 0.02, what="a damping time")
    return name, link_length, base_position, base_euler, damping_time


def _parse_segments(root: TableReader, default_elastomer: Elastomer) -> tuple[SegmentSpec, ...]:
    """The ``[[segment]]`` tables, clamp outwards, each starting where the last one ends."""
    seg_tables = root.tables("segment")
    if not seg_tables:
        raise root.error("segment", "at least one [[segment]] table", "<missing key>")
    if len(seg_tables) > MAX_BODIES:
        raise root.error("segment", f"at most {MAX_BODIES} segments (each makes at least one body; "
                         f"at most {MAX_BODIES} bodies)", f"<{len(seg_tables)} segments>")
    segments = []
    start = 0.0
    for i, st in enumerate(seg_tables):
        st.check_keys(_SEGMENT_KEYS)
        length = _length(st, "length", what="a segment length")
        diameter = _length(st, "diameter", what="a segment diameter")
        elastomer = _parse_elastomer(st.sub("elastomer")) if st.has("elastomer") else default_elastomer
        stiffness = _parse_stiffness(st.sub("stiffness")) if st.has("stiffness") else None
        reinforcement = _parse_reinforcement(st.sub("reinforcement")) if st.has("reinforcement") else None
        if stiffness is not None and reinforcement is not None:
            raise st.error("stiffness", "either stiffness or reinforcement, not both", "<both given>")
        magnetization = None
        if st.has("magnetization"):
            mt = st.sub("magnetization")
            mt.check_keys(("remanence", "direction"))
            magnetization = Magnetization(_bounded(mt, "remanence", 0.0, MAX_REMANENCE, "T", what="a remanence"),
                                          _unit(mt.vector("direction", 3, nonzero=True), mt, "direction"))
        segments.append(SegmentSpec(i, start, length, diameter, elastomer, stiffness, reinforcement,
                                    magnetization))
        start += length
    if start > MAX_LENGTH:
        raise root.error("segment", f"segments adding up to at most {MAX_LENGTH:g} m", start)
    return tuple(segments)


def _parse_magnet(mt: TableReader, segments: tuple[SegmentSpec, ...]) -> MagnetSpec:
    """One ``[[magnet]]`` table (its name may still be empty: see `_order_magnets`)."""
    total = segments[-1].end
    mt.check_keys(_MAGNET_KEYS)
    if mt.has("name"):
        _check_name(mt, mt.raw("name"))
    position = mt.number("position", nonnegative=True, unit="m")
    diameter = _length(mt, "diameter", 3.2e-3, what="a magnet diameter")
    length = _length(mt, "length", 3.2e-3, what="a magnet length")
    if mt.has("remanence") and mt.has("grade"):
        raise mt.error("remanence", "either grade or remanence, not both", "<both given>")
    if mt.has("remanence"):
        remanence = _bounded(mt, "remanence", 0.0, MAX_REMANENCE, "T", what="a remanence",
                             why="the best NdFeB reaches about 1.5 T")
    else:
        grade = mt.string("grade", "N52")
        if grade not in MAGNET_GRADES:
            raise mt.error("grade", "one of " + ", ".join(MAGNET_GRADES), _short(grade))
        remanence = MAGNET_GRADES[grade]
    if position - length / 2 < -FLUSH or position + length / 2 > total + FLUSH:
        raise mt.error("position", f"a magnet centre in [{length / 2:g}, {total - length / 2:g}] m "
                       f"so the {length:g} m magnet lies inside the {total:g} m tentacle", position)
    around = [s for s in segments if s.start < position + length / 2 and s.end > position - length / 2]
    thinnest = min(s.diameter for s in around)
    if diameter >= thinnest:
        raise mt.error("diameter", f"a magnet thinner than every segment it lies in ({thinnest:g} m)",
                       diameter)
    direction = _unit(mt.vector("direction", 3, nonzero=True), mt, "direction")
    density = _bounded(mt, "density", *_DENSITY, "kg/m^3", NDFEB_DENSITY, what="a density")
    return MagnetSpec(mt.string("name", ""), position, direction, diameter, length, remanence, density)


def _parse_magnets(root: TableReader, segments: tuple[SegmentSpec, ...], source: str):
    """The magnets ordered clamp outwards and named, and `order` (file index of each)."""
    mag_tables = root.tables("magnet")
    if len(mag_tables) > MAX_BODIES:
        raise root.error("magnet", f"at most {MAX_BODIES} magnets", f"<{len(mag_tables)} magnets>")
    magnets = [_parse_magnet(mt, segments) for mt in mag_tables]
    order = sorted(range(len(magnets)), key=lambda k: magnets[k].position)
    ordered = []
    for rank, k in enumerate(order):
        m = magnets[k]
        ordered.append(MagnetSpec(m.name or f"magnet_{rank + 1}", m.position, m.direction, m.diameter,
                                  m.length, m.remanence, m.density))
    for a, b in zip(ordered, ordered[1:]):
        if b.start < a.end - FLUSH:
            k = order[ordered.index(b)]
            raise InputError(source, f"magnet[{k}].position",
                             f"a magnet that does not overlap {a.name} (which ends at {a.end:g} m)", b.position)
    seen: dict[str, int] = {}
    for rank, m in enumerate(ordered):
        if m.name in seen:  # name the later of the two in the file that the user named
            k = max(i for i in (order[rank], order[seen[m.name]]) if magnets[i].name)
            raise InputError(source, f"magnet[{k}].name",
                             "unique magnet names (a magnet without a name is magnet_<n>, n = 1 nearest "
                             "the clamp)", m.name)
        seen[m.name] = rank
    return tuple(ordered), order

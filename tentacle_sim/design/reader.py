"""Design files (TOML) -> a validated, frozen `Design`. SI units; angles only in ``*_deg`` keys.

See `models/designs/` for examples and README.md for every key. Every bound comes from
`tentacle_sim.design.limits`; this module only turns a violation into an `InputError`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tentacle_sim.constants import MAGNET_GRADES, MAX_REMANENCE, NDFEB_DENSITY
from tentacle_sim.design.discretization import check_body_count, elastic_stretches
from tentacle_sim.design.limits import (DENSITY_RANGE, FIBER_MODULUS_RANGE, FLUSH, MAGNET_NAME, MAX_BODIES,
                                        MAX_DAMPING_TIME, MAX_LENGTH, MAX_MODULUS, MAX_NAME_LENGTH,
                                        MAX_POSITION, MIN_C1, MIN_LENGTH, RESERVED_NAMES, RESERVED_PREFIXES,
                                        SECTION_STIFFNESS_RANGE, within_reach)
from tentacle_sim.design.model import Design, Magnetization, MagnetSpec, Reinforcement, SegmentSpec, Stiffness, euler_xyz_to_quat
from tentacle_sim.errors import InputError
from tentacle_sim.homogenization.reinforcement import FIBER_ANGLE_RULE, MAX_FIBER_ANGLE_DEG
from tentacle_sim.geometry.vectors import unit_vector
from tentacle_sim.materials import ELASTOMERS, Elastomer
from tentacle_sim.tomlio import TableReader, read_toml

__all__ = ["load_design", "parse_design"]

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
        if not MIN_C1 <= c[0] <= MAX_MODULUS or np.abs(c[1:]).max() > MAX_MODULUS:
            raise t.error("yeoh", f"[C1, C2, C3] with C1 in [{MIN_C1:g}, {MAX_MODULUS:g}] Pa and "
                          f"|C2|, |C3| <= {MAX_MODULUS:g} Pa", [float(x) for x in c])
        kappa = t.number("bulk_modulus", positive=True, unit="Pa")
        if not 2.0 * c[0] / 3.0 < kappa <= MAX_MODULUS:
            raise t.error("bulk_modulus", f"a bulk modulus in ({2 * c[0] / 3:g}, {MAX_MODULUS:g}] Pa (above "
                          "2*C1/3: nu > 0)", kappa)
        density = _bounded(t, "density", *DENSITY_RANGE, "kg/m^3", what="a density")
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
    if not 0.0 < angle_deg <= MAX_FIBER_ANGLE_DEG:
        raise t.error("angle_deg", FIBER_ANGLE_RULE + " from the long axis", angle_deg)
    fiber = t.string("fiber", None) if t.has("fiber") else None
    if fiber is not None and fiber not in FIBERS:
        raise t.error("fiber", "one of " + ", ".join(FIBERS), fiber)
    if t.has("fiber_modulus"):
        modulus = _bounded(t, "fiber_modulus", *FIBER_MODULUS_RANGE, "Pa", what="a fibre modulus")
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
        return _bounded(t, key, *SECTION_STIFFNESS_RANGE, "N m^2", what="a section stiffness")

    ei2 = stiffness("EI2") if t.has("EI2") else None
    return Stiffness(stiffness("EI"), stiffness("GJ"), ei2, "override")


def _unit(v: np.ndarray, t: TableReader, key: str) -> np.ndarray:
    """`v` scaled to unit length (scaled by its largest entry first, so 1e200 or 1e-200 work)."""
    out = unit_vector(v)
    if not np.all(np.isfinite(out)):
        raise t.error(key, "a direction vector with a finite, non-zero length", list(v))
    return out


def _check_name(mt: TableReader, name: str) -> None:
    if not isinstance(name, str) or len(name) > MAX_NAME_LENGTH or not MAGNET_NAME.match(name):
        raise mt.error("name", f"a name of at most {MAX_NAME_LENGTH} characters: a letter, then letters, digits "
                       "or underscores ([A-Za-z][A-Za-z0-9_]*)", _short(name))
    if name in RESERVED_NAMES or name.startswith(RESERVED_PREFIXES):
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
    damping_time = _bounded(tent, "damping_time", 0.0, MAX_DAMPING_TIME, "s", 0.02, what="a damping time")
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
    density = _bounded(mt, "density", *DENSITY_RANGE, "kg/m^3", NDFEB_DENSITY, what="a density")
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

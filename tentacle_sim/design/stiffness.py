"""Section stiffness of a segment: explicit override, homogenized reinforcement, or bare elastomer."""

from __future__ import annotations

from tentacle_sim.design.model import SegmentSpec, Stiffness
from tentacle_sim.errors import NotAvailableError
from tentacle_sim.materials import section_bending_stiffness, section_torsional_stiffness

__all__ = ["elastomer_stiffness", "segment_stiffness", "resolve_stiffness"]


def elastomer_stiffness(segment: SegmentSpec) -> Stiffness:
    """EI0 = E*pi*r^4/4 and GJ0 = mu*pi*r^4/2 of the unreinforced elastomer section."""
    e = segment.elastomer
    return Stiffness(section_bending_stiffness(e.youngs_modulus, segment.diameter),
                     section_torsional_stiffness(e.shear_modulus, segment.diameter), None, "elastomer")


def segment_stiffness(segment: SegmentSpec, source: str = "") -> Stiffness:
    """The section stiffness the chain uses for `segment` [N m^2].

    Raises:
        NotAvailableError: the reinforcement cannot be homogenized in this build.
        InputError: the reinforcement is invalid.
    """
    if segment.stiffness is not None:
        return segment.stiffness
    if segment.reinforcement is None:
        return elastomer_stiffness(segment)
    try:
        from tentacle_sim.homogenization import cached_homogenize
    except ImportError:
        raise NotAvailableError(
            f"{source}: segment[{segment.index}].reinforcement: helix homogenization is not available "
            "in this build; give stiffness = {{ EI = ..., GJ = ... }} instead") from None
    r = segment.reinforcement
    prefix = f"segment[{segment.index}].reinforcement"
    keys = {name: f"{prefix}.{name}" for name in ("helices", "fiber", "fiber_diameter", "fiber_modulus",
                                                   "helix_radius", "layout", "fiber_model")}
    keys.update(angle=f"{prefix}.angle_deg", diameter=f"segment[{segment.index}].diameter")
    # the parsed, typed values straight to the solver's validation: no table round trip
    optional = {"helix_radius": r.helix_radius, "layout": r.layout, "fiber_model": r.fiber_model}
    result = cached_homogenize(segment.elastomer, source=source, keys=keys, diameter=segment.diameter,
                               helices=r.helices, angle=r.angle, fiber=r.fiber, fiber_diameter=r.fiber_diameter,
                               fiber_modulus=r.fiber_modulus,
                               **{k: v for k, v in optional.items() if v is not None})
    return Stiffness(result.EI1, result.GJ, result.EI2, "homogenization")


def resolve_stiffness(design):
    """`design` with every segment's section stiffness computed and stored (`Stiffness.source`
    says where it came from), so that building a chain never starts a homogenization solve.

    Loading is where a design's cost belongs: a reinforcement not in the cache is solved here
    (10-50 s at the default mesh), once, and a chain built from the result reads numbers only.
    """
    import dataclasses

    segments = tuple(s if s.stiffness is not None else dataclasses.replace(s, stiffness=segment_stiffness(s, design.source))
                     for s in design.segments)
    return dataclasses.replace(design, segments=segments)

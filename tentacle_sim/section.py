"""Section stiffness of a segment: explicit override, homogenized reinforcement, or bare elastomer."""

from __future__ import annotations

from tentacle_sim.design import SegmentSpec, Stiffness
from tentacle_sim.errors import NotAvailableError
from tentacle_sim.materials import section_bending_stiffness, section_torsional_stiffness

__all__ = ["elastomer_stiffness", "segment_stiffness"]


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
        from tentacle_sim.homogenization import section_stiffness_for
    except ImportError:
        raise NotAvailableError(
            f"{source}: segment[{segment.index}].reinforcement: helix homogenization is not available "
            "in this build; give stiffness = {{ EI = ..., GJ = ... }} instead") from None
    r = segment.reinforcement
    table = {"helices": r.helices, "angle": r.angle, "fiber_diameter": r.fiber_diameter,
             "fiber_modulus": r.fiber_modulus}
    if r.fiber is not None:
        table["fiber"] = r.fiber
    if r.helix_radius is not None:
        table["helix_radius"] = r.helix_radius
    if r.layout is not None:
        table["layout"] = r.layout
    result = section_stiffness_for(segment.elastomer, table, diameter=segment.diameter, source=source,
                                   prefix=f"segment[{segment.index}].reinforcement")
    return Stiffness(result.EI1, result.GJ, result.EI2, "homogenization")

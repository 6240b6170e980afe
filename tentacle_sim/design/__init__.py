"""The tentacle's design: its data model, the bounds its values keep, the design-file reader and
writer, its discretization into the chain's elements, and each segment's section stiffness.

Bottom layer of the package with `geometry/` and `anatomy/`: it imports nothing above it.

``from tentacle_sim.design import Design, load_design, ...`` (the 0.2 module's names) keeps working
for one release; new code imports from the submodules.
"""

from tentacle_sim.design.discretization import body_count, check_body_count, elastic_stretches
from tentacle_sim.design.limits import MAGNET_NAME, MAX_BODIES, MAX_LENGTH, MIN_LENGTH, RESERVED_NAMES
from tentacle_sim.design.model import (Design, Magnetization, MagnetSpec, Reinforcement, SegmentSpec,
                                       Stiffness, euler_xyz_to_quat)
from tentacle_sim.design.reader import load_design, parse_design

__all__ = ["Stiffness", "Reinforcement", "Magnetization", "SegmentSpec", "MagnetSpec", "Design",
           "load_design", "parse_design", "euler_xyz_to_quat", "elastic_stretches", "body_count",
           "check_body_count", "MAX_BODIES", "MIN_LENGTH", "MAX_LENGTH", "MAGNET_NAME", "RESERVED_NAMES"]

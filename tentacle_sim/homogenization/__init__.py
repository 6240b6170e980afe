"""Offline homogenization of helix-reinforced elastomer sections (EI1, EI2, GJ, EA).

A periodic cell of the rod (one helix period) is solved by small-strain 3D FE: the elastomer in
triquadratic hexahedra, the fibres as Timoshenko beam chains (or trusses) bonded to the solid over
their circumference,
loaded kinematically by axial strain, two curvatures and a twist rate. Results are cached as JSON:
the shipped ones in ``models/stiffness/``, new ones in the user cache (see cache.py). See README.md in this folder for the model, its checks and numbers.

Public API:
    homogenize(elastomer, *, diameter, helices, angle, fiber_diameter, fiber_modulus, fiber,
               helix_radius, ring_spacing, layout, fiber_model, fiber_poisson, mesh, source,
               keys, progress)
        -> HomogenizationResult
    cached_homogenize(elastomer, *, mesh, cache_dir, use_cache, source, keys, **design)
    section_stiffness_for(elastomer, reinforcement, *, diameter, mesh, cache_dir, source)
    homogenize_many(list_of_kwargs, *, processes, progress, elastomer, cache_dir, use_cache)
    voigt_estimate(design) -> VoigtEstimate
    make_design(elastomer, ...) -> HelixDesign (validation only)
"""

from tentacle_sim.homogenization.cache import (
    DEFAULT_CACHE_DIR,
    cache_path,
    user_cache_dir,
    cached_homogenize,
    section_stiffness_for,
)
from tentacle_sim.homogenization.parallel import homogenize_many
from tentacle_sim.homogenization.section import (
    DEFAULT_DIAMETER,
    DEFAULT_HELIX_RADIUS,
    METHOD_VERSION,
    HelixDesign,
    HomogenizationResult,
    homogenize,
    make_design,
)
from tentacle_sim.homogenization.voigt import VoigtEstimate, voigt_estimate

__all__ = [
    "DEFAULT_CACHE_DIR",
    "user_cache_dir",
    "DEFAULT_DIAMETER",
    "DEFAULT_HELIX_RADIUS",
    "METHOD_VERSION",
    "HelixDesign",
    "HomogenizationResult",
    "VoigtEstimate",
    "cache_path",
    "cached_homogenize",
    "homogenize",
    "homogenize_many",
    "make_design",
    "section_stiffness_for",
    "voigt_estimate",
]

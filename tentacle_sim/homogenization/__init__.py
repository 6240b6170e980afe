"""Offline homogenization of helix-reinforced elastomer sections (EI1, EI2, GJ, EA).

A periodic cell of the rod (one helix period) is solved by small-strain 3D FE: the elastomer in
triquadratic hexahedra, the fibres as Timoshenko beam chains (or trusses) bonded to the solid over
their circumference,
loaded kinematically by axial strain, two curvatures and a twist rate. Results are cached as JSON:
the shipped ones in ``models/stiffness/``, new ones in the user cache (see cache.py). See README.md in this folder for the model, its checks and numbers.

Public API:
    homogenize(elastomer, *, diameter, helices, angle, fiber_diameter, fiber_modulus, fiber,
               helix_radius, ring_spacing, layout, fiber_model, fiber_poisson, mesh, source,
               keys, progress, solver, notice)
        -> HomogenizationResult
    cached_homogenize(elastomer, *, mesh, cache_dir, use_cache, source, keys, solver, notice,
                      **design)
    section_stiffness_for(elastomer, reinforcement, *, diameter, mesh, cache_dir, source)
    homogenize_many(list_of_kwargs, *, processes, progress, elastomer, cache_dir, use_cache)
    voigt_estimate(design) -> VoigtEstimate
    make_design(elastomer, ...) -> HelixDesign (validation only)
    HelixReinforcement(...).problems() / .validate(source, keys): the rules of a reinforcement
        (reinforcement.py: layouts, fibre models, bounds), written once for every reader
    SOLVERS: the sparse solvers ("auto", "pardiso", "layered", "superlu"; solver.py)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tentacle_sim.lazy import lazy_exports

# names are imported on first use: reading a design (its limits) loads neither the FE cell nor the cache
_SOURCES = {
    "DEFAULT_CACHE_DIR": "cache",
    "cache_path": "cache",
    "user_cache_dir": "cache",
    "cached_homogenize": "cache",
    "section_stiffness_for": "cache",
    "homogenize_many": "parallel",
    "HelixReinforcement": "reinforcement",
    "ReinforcementError": "reinforcement",
    "DEFAULT_DIAMETER": "section",
    "DEFAULT_HELIX_RADIUS": "section",
    "METHOD_VERSION": "section",
    "HelixDesign": "section",
    "HomogenizationResult": "section",
    "homogenize": "section",
    "make_design": "section",
    "SOLVERS": "solver",
    "VoigtEstimate": "voigt",
    "voigt_estimate": "voigt",
}

__all__ = [
    "DEFAULT_CACHE_DIR",
    "user_cache_dir",
    "DEFAULT_DIAMETER",
    "DEFAULT_HELIX_RADIUS",
    "METHOD_VERSION",
    "HelixDesign",
    "HelixReinforcement",
    "HomogenizationResult",
    "ReinforcementError",
    "SOLVERS",
    "VoigtEstimate",
    "cache_path",
    "cached_homogenize",
    "homogenize",
    "homogenize_many",
    "make_design",
    "section_stiffness_for",
    "voigt_estimate",
]

if TYPE_CHECKING:  # editors and type checkers see the real objects
    from tentacle_sim.homogenization.cache import DEFAULT_CACHE_DIR
    from tentacle_sim.homogenization.cache import cache_path
    from tentacle_sim.homogenization.cache import user_cache_dir
    from tentacle_sim.homogenization.cache import cached_homogenize
    from tentacle_sim.homogenization.cache import section_stiffness_for
    from tentacle_sim.homogenization.parallel import homogenize_many
    from tentacle_sim.homogenization.reinforcement import HelixReinforcement
    from tentacle_sim.homogenization.reinforcement import ReinforcementError
    from tentacle_sim.homogenization.section import DEFAULT_DIAMETER
    from tentacle_sim.homogenization.section import DEFAULT_HELIX_RADIUS
    from tentacle_sim.homogenization.section import METHOD_VERSION
    from tentacle_sim.homogenization.section import HelixDesign
    from tentacle_sim.homogenization.section import HomogenizationResult
    from tentacle_sim.homogenization.section import homogenize
    from tentacle_sim.homogenization.section import make_design
    from tentacle_sim.homogenization.solver import SOLVERS
    from tentacle_sim.homogenization.voigt import VoigtEstimate
    from tentacle_sim.homogenization.voigt import voigt_estimate


__getattr__, __dir__ = lazy_exports(__name__, _SOURCES, globals())

"""tentacle_sim: MuJoCo simulation of magnetically actuated, fibre-reinforced soft tentacles.

The command line (``tentacle-sim``) is a thin shell over this API; everything it does can be
scripted. SI units throughout (m, T, A m^2, Pa, s, rad; degrees only where a name says ``_deg``).

Designs and static solves::

    import numpy as np
    import tentacle_sim as ts

    design = ts.load_design(ts.shipped_model("designs", "two_segment_reinforced"))
    result = ts.static_equilibrium(design, np.array([0.0, 0.0, 0.020]))   # B [T], world frame
    print(result.as_dict()["magnets"])                                    # bend and twist [deg]

Scenarios (field sequences) and replays::

    scenario = ts.load_scenario(ts.shipped_model("scenarios", "fig7_unreinforced"))
    replay = ts.run_replay(scenario)          # no recorders: metrics only
    replay.metrics["magnet_2.twist_deg"]      # numpy array over replay.times [s]

Recordings (``ts.McapRecorder(path)``, ``ts.RerunRecorder(path)`` passed to `run_replay`) are read
back with `read_mcap` and `read_rrd`; `plan_navigation` plans a follow-the-leader deployment along a
`load_path` path. See ``docs/api.md`` and ``examples/``.

Names are imported on first use, so ``import tentacle_sim`` (and ``tentacle-sim --help``) stays fast.
"""

from __future__ import annotations

import os as _os
import sys as _sys
from typing import TYPE_CHECKING

from tentacle_sim.lazy import lazy_exports

# The matrices here are small (a few hundred rows): BLAS threads only fight each other and the
# other core. Set before numpy loads; a user who imported numpy first (or MuJoCo, whose plugin
# entry point imports this package) keeps their own setting, and so do their child processes.
_BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
if "numpy" not in _sys.modules:
    for _var in _BLAS_VARIABLES:
        _os.environ.setdefault(_var, "1")
BLAS_SINGLE_THREADED_AT_LOAD = "numpy" not in _sys.modules and all(_os.environ[v] == "1" for v in _BLAS_VARIABLES)
"""Whether numpy will load (or loaded) with one BLAS thread: `threads.single_threaded_blas` need not limit it."""

__version__ = "0.2.0"

_SOURCES = {
    # designs and models
    "Design": "design.model",
    "load_design": "design.reader",
    "shipped_model": "shipped",
    "DESIGNS_DIR": "shipped",
    "SCENARIOS_DIR": "shipped",
    "PATHS_DIR": "shipped",
    "build_chain": "chain.builder",
    "Chain": "chain.builder",
    # fields
    "ConstantField": "magnetics.sources",
    "FieldError": "magnetics.sources",
    "PerturbedField": "magnetics.sources",
    # quasi-static analysis
    "StaticResult": "statics.field_response",
    "static_equilibrium": "statics.field_response",
    "field_sweep": "statics.field_response",
    "critical_field": "statics.field_response",
    # dynamics and scenarios
    "Simulator": "chain.simulator",
    "MagneticWrench": "chain.wrench",
    "Scenario": "scenario.model",
    "load_scenario": "scenario.reader",
    "ReplayResult": "runs.replay",
    "run_replay": "runs.replay",
    # planning
    "DesiredPath": "geometry.path",
    "load_path": "geometry.path",
    "PlanSettings": "planning",
    "NavigationReport": "planning",
    "plan_navigation": "planning",
    # homogenization
    "section_stiffness_for": "homogenization",
    "cached_homogenize": "homogenization",
    "homogenize": "homogenization",
    # recordings
    "McapRecorder": "recorders",
    "RerunRecorder": "recorders",
    "read_mcap": "recorders",
    "read_rrd": "recorders",
    # errors
    "InputError": "errors",
    "TentacleSimError": "errors",
    "SimulationDiverged": "errors",
}

__all__ = ["__version__", *_SOURCES]

if TYPE_CHECKING:  # editors and type checkers see the real objects and their docstrings
    from tentacle_sim.statics.field_response import StaticResult, critical_field, field_sweep, static_equilibrium
    from tentacle_sim.chain.builder import Chain, build_chain
    from tentacle_sim.design.model import Design
    from tentacle_sim.design.reader import load_design
    from tentacle_sim.geometry.path import DesiredPath, load_path
    from tentacle_sim.errors import InputError, SimulationDiverged, TentacleSimError
    from tentacle_sim.magnetics.sources import ConstantField, FieldError, PerturbedField
    from tentacle_sim.homogenization import cached_homogenize, homogenize, section_stiffness_for
    from tentacle_sim.chain.wrench import MagneticWrench
    from tentacle_sim.shipped import DESIGNS_DIR, PATHS_DIR, SCENARIOS_DIR, shipped_model
    from tentacle_sim.planning import NavigationReport, PlanSettings, plan_navigation
    from tentacle_sim.recorders import McapRecorder, RerunRecorder, read_mcap, read_rrd
    from tentacle_sim.runs.replay import ReplayResult, run_replay
    from tentacle_sim.scenario.model import Scenario
    from tentacle_sim.scenario.reader import load_scenario
    from tentacle_sim.chain.simulator import Simulator


__getattr__, __dir__ = lazy_exports(__name__, _SOURCES, globals())

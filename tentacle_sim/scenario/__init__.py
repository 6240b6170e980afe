"""Scenarios: the data model of a run (`model`), the scenario-file reader (`reader`) and the
expectations on recorded metrics (`expectations`).

Above `chain/` (a scenario names a design, fields, an insertion and obstacles); below `runs/`.
``from tentacle_sim.scenario import Scenario, load_scenario, ...`` (the 0.2 module's names) keeps
working for one release; new code imports from the submodules.
"""

from tentacle_sim.scenario.model import InsertionSchedule, Scenario, SimulationSettings
from tentacle_sim.scenario.reader import OBSTACLE_KINDS, load_scenario, parse_scenario

__all__ = ["SimulationSettings", "InsertionSchedule", "Scenario", "load_scenario", "parse_scenario",
           "OBSTACLE_KINDS"]

"""Follow-the-leader planning: field sequences (and magnetizations) that make a tentacle follow a
desired path as it is deployed from its introducer.

- `deployment`: the quasi-static model of the exposed tentacle at an insertion length;
- `sensitivity`: exact derivatives of an equilibrium with respect to field and magnetization;
- `planner`: the per-step field planner and the joint magnetization refinement;
- `steps`: quasi-static follow-through of a field sequence and its FTL error;
- `baselines`, `robustness`: what a plan is compared against;
- `navigation`: design + path -> plan, baselines, robustness in one call;
- `scenario_writer`, `design_writer`, `plot`: outputs;
- `epm`, `epm_planner`, `epm_navigation`: the same with robot-held permanent magnets as the actuator
  (their poses per step instead of fields; docs/epm.md).
"""

from tentacle_sim.planning.navigation import NavigationReport, plan_navigation
from tentacle_sim.planning.planner import Plan, Planner, PlanSettings, default_insertions
from tentacle_sim.planning.steps import StepResult

__all__ = ["NavigationReport", "plan_navigation", "Plan", "Planner", "PlanSettings", "default_insertions",
           "StepResult"]

"""Reference policies for `NavigationEnv`: what a learner should beat, or at least match.

`scenario_actions` turns a scenario's field sequence and insertion schedule (a plan written by
`tentacle-sim plan`, say ``models/scenarios/ftl_j_curve.toml``) into the environment's actions: the
field change and the insertion speed over each control interval. Driven by them the environment
follows the plan, with the field interpolated linearly between control instants instead of the
scenario's own interpolation.
"""

from __future__ import annotations

import numpy as np

__all__ = ["scenario_actions"]


def scenario_actions(scenario, control_interval: float, steps: int | None = None) -> np.ndarray:
    """Actions ``[dBx, dBy, dBz, v]`` ([T], [m/s]) that follow `scenario`'s nominal field and insertion.

    Args:
        scenario: A `tentacle_sim.scenario.model.Scenario` with an insertion schedule.
        control_interval: The environment's control interval [s].
        steps: How many actions (default: the scenario's whole duration).

    Returns:
        Shape (steps, 4): row k takes B and s from their values at k dt to those at (k + 1) dt.
    """
    if steps is None:
        steps = int(round(scenario.simulation.duration / control_interval))
    times = np.arange(steps + 1) * control_interval
    field = np.array([np.asarray(scenario.field.field(t), float) for t in times])
    exposed = np.array([scenario.insertion.exposed_length(t) for t in times])
    return np.column_stack([np.diff(field, axis=0), np.diff(exposed) / control_interval])

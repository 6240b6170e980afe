"""The native plugin's controls for external magnets whose keyframes grow every control interval.

`chain.native_wrench.PluginField` evaluates the magnets' poses a block of 256 steps ahead and keeps
them; in `NavigationEnv` the next keyframe arrives every interval, so a kept block would be stale.
`PoseControls` writes the same controls from the public pieces of `native_wrench`
(`field_controls`, `dipole_controls`, `reach_violation`) and evaluates the poses for one interval
at a time (`plan`), at the step times MuJoCo will reach (``data.time`` plus one timestep per step,
summed as MuJoCo sums it), so every step gets the pose at its own time, the number the replay
writes for it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from tentacle_sim.chain.native_wrench import dipole_controls, field_controls, reach_violation
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.magnetics.external import ExternalMagnets

__all__ = ["PoseControls"]


class PoseControls:
    """Simulator hook: B(t) of a homogeneous `field` and the `external` magnets' poses as controls.

    Args:
        model: A native chain's model, built with as many external magnets as `external` has.
        field: The homogeneous applied field source (errors included).
        external: The external magnets (keyframes so far).

    Raises:
        ValueError: the model has actuators for another number of magnets, or gradient actuators
            (a homogeneous field writes none: use `PluginField`).
    """

    def __init__(self, model: mujoco.MjModel, field, external: ExternalMagnets):
        self.model = model
        self.field = field
        self.field_ids, gradient_ids = field_controls(model)
        if gradient_ids is not None:
            raise ValueError("PoseControls writes no gradient controls; use native_wrench.PluginField")
        self.dipole_ids = dipole_controls(model, len(external)).ravel()
        self._dt = float(model.opt.timestep)
        self.plan(external, 0.0, 0)

    def plan(self, external: ExternalMagnets, t: float, steps: int) -> None:
        """Use `external` from now on, its poses evaluated for the `steps` steps from time `t` [s]."""
        self.external = external
        times = [t]
        for _ in range(steps - 1):
            times.append(times[-1] + self._dt)
        rows = np.concatenate([np.concatenate(m.poses(times), axis=1) for m in external.magnets], axis=1) \
            if steps else np.zeros((0, self.dipole_ids.size))
        self._rows = dict(zip(times, rows)) if steps else {}

    def before_step(self, data: mujoco.MjData, t: float) -> None:
        message = reach_violation(self.model, data, self.external)  # of the step before
        if message:
            raise SimulationDiverged(message)
        data.ctrl[self.field_ids] = np.asarray(self.field.field(t), dtype=float)
        row = self._rows.get(t)
        if row is None:  # a time off the plan: evaluate it alone
            row = np.concatenate([np.concatenate(m.pose(t)) for m in self.external.magnets])
        data.ctrl[self.dipole_ids] = row

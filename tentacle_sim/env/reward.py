"""The reward of `NavigationEnv`: progress along the path against follow-the-leader error and contact.

Per control step of length dt [s]::

    r = progress * ds  -  (ftl * e + contact * F) * dt

- ds [m]: the change of the deployed length counted towards the goal, min(s, s_goal), over the
  step (negative while retracting, so pushing in and out earns nothing);
- e [m]: the follow-the-leader error after the step, max over the exposed body of
  |body(sigma) - P(sigma)| (`tentacle_sim.chain.metrics.ftl_error`, the replay's ``ftl.error``);
- F [N]: the total normal contact force after the step (lumen wall and obstacles; the replay's
  ``contact.force``).

The penalties are rates (per second), so an episode's return does not depend on the control
interval. With the default weights one millimetre deployed earns 1, a millimetre of FTL error held
for a second costs 2 and a contact force of 10 mN held for a second costs 1: at the default top
speed (5 mm/s) pushing on pays while the FTL error stays below 2.5 mm.
"""

from __future__ import annotations

from dataclasses import dataclass

from tentacle_sim.errors import InputError

__all__ = ["RewardWeights", "step_reward"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (see the module docstring), SI units.

    Attributes:
        progress: Reward per metre deployed towards the goal [1/m].
        ftl: Penalty per metre of FTL error per second [1/(m s)].
        contact: Penalty per newton of contact force per second [1/(N s)].
        divergence: Penalty when the simulation diverges (the episode ends) [-].
    """

    progress: float = 1000.0
    ftl: float = 2000.0
    contact: float = 100.0
    divergence: float = 100.0

    def __post_init__(self):
        for name in ("progress", "ftl", "contact", "divergence"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value < float("inf"):
                raise InputError("RewardWeights", name, "a finite weight >= 0", value)


def step_reward(weights: RewardWeights, progress: float, ftl_error: float, contact_force: float,
                dt: float) -> tuple[float, dict[str, float]]:
    """The reward of one step and its terms.

    Args:
        weights: The weights.
        progress: ds, deployed length gained towards the goal [m] (negative when retracting).
        ftl_error: e, the FTL error after the step [m] >= 0.
        contact_force: F, the total normal contact force after the step [N] >= 0.
        dt: The step's duration [s] > 0.

    Returns:
        (r, {"progress": ..., "ftl": ..., "contact": ...}) with r the sum of the terms.
    """
    terms = {"progress": weights.progress * progress, "ftl": -weights.ftl * ftl_error * dt,
             "contact": -weights.contact * contact_force * dt}
    return terms["progress"] + terms["ftl"] + terms["contact"], terms

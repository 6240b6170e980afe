"""A Gymnasium environment for learning agents: `NavigationEnv` (extra ``[rl]``; docs/env.md).

Importing this package registers it as ``"tentacle_sim/Navigation-v0"``, so
``gymnasium.make(ENV_ID)`` (and ``gymnasium.make_vec``) build it with the constructor's keywords.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError:  # the optional extra: say how to get it
    raise ModuleNotFoundError('tentacle_sim.env needs gymnasium, which is not installed: '
                              'pip install "tentacle_sim[rl]"', name="gymnasium") from None

from tentacle_sim.env.actuators import Actuator, FieldActuator
from tentacle_sim.env.epm_actuator import EpmActuator
from tentacle_sim.env.navigation import NavigationEnv
from tentacle_sim.env.reward import RewardWeights

__all__ = ["NavigationEnv", "RewardWeights", "Actuator", "FieldActuator", "EpmActuator", "ENV_ID"]

ENV_ID = "tentacle_sim/Navigation-v0"
"""The id `NavigationEnv` is registered under."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="tentacle_sim.env.navigation:NavigationEnv")

"""Time stepping: MuJoCo integrates the chain; force sources add their wrenches every step."""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from tentacle_sim.chain.builder import Chain
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.chain.wrench import ForceSource

__all__ = ["Simulator"]

_BAD_STATE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)


class Simulator:
    """Steps a chain under a list of force sources.

    Args:
        chain: The compiled chain.
        force_sources: Called in order before every step (each adds to ``xfrc_applied``).
        hooks: Objects with ``before_step(data, t)`` (e.g. the insertion schedule) called first.
    """

    def __init__(self, chain: Chain, force_sources: Sequence[ForceSource] = (), hooks: Sequence = ()):
        self.chain = chain
        self.model = chain.model
        self.data = mujoco.MjData(chain.model)
        self.force_sources = list(force_sources)
        self.hooks = list(hooks)
        mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    def step(self, n: int = 1) -> None:
        """Advance `n` steps.

        Raises:
            SimulationDiverged: the state became non-finite (time and worst joint in the message).
        """
        m, d = self.model, self.data
        for _ in range(n):
            t = d.time
            for hook in self.hooks:
                hook.before_step(d, t)
            d.xfrc_applied[:] = 0.0
            if self.force_sources:
                mujoco.mj_kinematics(m, d)  # frames at the current qpos for the wrench
                for src in self.force_sources:
                    src.apply(d, t)
            mujoco.mj_step(m, d)
            if d.time <= t:
                # MuJoCo resets a non-finite state itself (time back to 0) and counts a warning
                self._diverged(t)
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            self._diverged(d.time)

    def _diverged(self, t: float) -> None:
        m = self.model
        raise SimulationDiverged(
            f"state became non-finite at t = {t:.6g} s ({self._worst_joint()}); "
            f"try a smaller timestep than {m.opt.timestep:g} s or check the loads")

    def _worst_joint(self) -> str:
        """The joint MuJoCo flagged (its warning records the dof), for the message."""
        d, m = self.data, self.model
        for w in _BAD_STATE:
            if d.warning[w].number:
                dof = int(d.warning[w].lastinfo)
                if 0 <= dof < m.nv:
                    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[dof]))
                    return f"first bad joint: {name}"
        return "joint unknown"

    def run_until(self, t_end: float) -> None:
        """Step until the simulation time reaches `t_end` [s]."""
        n = int(round((t_end - self.time) / self.model.opt.timestep))
        self.step(max(n, 0))

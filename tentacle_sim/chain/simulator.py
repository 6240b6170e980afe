"""Time stepping: MuJoCo integrates the chain; force sources add their wrenches every step.

`Simulator.step` calls Python every step (hooks, force sources). `Simulator.step_inputs` steps
with inputs known beforehand (one row of user inputs per step: controls, mocap poses; see
`mujoco.mjtState`), in MuJoCo's own loop (`mujoco.rollout`) or, for a check, one ``mj_step`` at a
time from Python; the two give the same bits.
"""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from tentacle_sim.chain.builder import Chain
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.chain.wrench import ForceSource

__all__ = ["Simulator", "MAX_BLOCK"]

MAX_BLOCK = 2000
"""Most steps one `mujoco.rollout` call runs: bounds its state output (and the wait for Ctrl-C)."""

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS

_BAD_STATE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)


class Simulator:
    """Steps a chain under a list of force sources.

    Args:
        chain: The compiled chain.
        force_sources: Called in order before every step (each adds to ``xfrc_applied``).
        hooks: Objects with ``before_step(data, t)`` (e.g. the insertion schedule) called first.
    """

    def __init__(self, chain: Chain, force_sources: Sequence[ForceSource] = (), hooks: Sequence = ()):
        if len(chain.tree_bases):  # its trees hang from mocap bases, which pass no force
            raise ValueError(f"this chain is built in {len(chain.tree_bases) + 1} kinematic trees for quasi-static "
                             "solves (builder.build_static_chain) and cannot be stepped: build it with build_chain")
        self.chain = chain
        self.model = chain.model
        self.data = mujoco.MjData(chain.model)
        self.force_sources = list(force_sources)
        self.hooks = list(hooks)
        self._buffers = None  # step_inputs' rollout arrays, reused
        self._pool = None  # step_inputs' mujoco.rollout.Rollout
        self.last_good_state: np.ndarray | None = None  # after a divergence in step_inputs
        self.good_steps = 0  # steps of the last `_rollout` block that ended finite (all of them unless it diverged)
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

    def step_inputs(self, inputs: np.ndarray, spec: int, *, blocks: bool = True) -> None:
        """Advance ``len(inputs)`` steps, row j holding step j's user inputs (``spec``, a
        ``mujoco.mjtState`` mask within ``mjSTATE_USER``); hooks and force sources are not called.

        Args:
            inputs: Shape (n, ``mj_stateSize(model, spec)``).
            spec: What a row holds.
            blocks: Step in ``mujoco.rollout`` (C, no Python per step); False: ``mj_setState``
                and ``mj_step`` from Python, step by step (the reference the blocks are checked
                against: the same bits).

        Raises:
            SimulationDiverged: as `step`; `last_good_state` then holds the full physics state
                (``mjSTATE_FULLPHYSICS``, plugin state included) before the step that failed.
        """
        inputs = np.ascontiguousarray(inputs, dtype=np.float64)
        m, d = self.model, self.data
        for start in range(0, len(inputs), MAX_BLOCK):
            chunk = inputs[start:start + MAX_BLOCK]
            if blocks:
                self._rollout(chunk, spec)
            else:
                good = np.empty(mujoco.mj_stateSize(m, _FULL))
                for row in chunk:
                    t = d.time
                    mujoco.mj_getState(m, d, good, _FULL)
                    mujoco.mj_setState(m, d, row, spec)
                    mujoco.mj_step(m, d)
                    if d.time <= t:
                        self.last_good_state = good
                        self._diverged(t)
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            self._diverged(d.time)

    def _rollout(self, inputs: np.ndarray, spec: int) -> None:
        from mujoco import rollout

        m, d = self.model, self.data
        n = len(inputs)
        size = mujoco.mj_stateSize(m, _FULL)
        if self._buffers is None or self._buffers[1].shape[1] < n:
            self._buffers = (np.empty((1, size)), np.empty((1, n, size)), np.empty((1, n, m.nsensordata)),
                             np.empty((1, m.nv)))
        initial, states, sensors, warm = self._buffers
        mujoco.mj_getState(m, d, initial[0], _FULL)
        warm[0] = d.qacc_warmstart  # the solver starts where `step` would
        t0 = float(d.time)
        if self._pool is None:  # on the calling thread; kept, so a block costs no pool of its own
            self._pool = rollout.Rollout(nthread=0)
        # the shapes are right by construction: skip the wrapper's checks (a tenth of a block's cost)
        self._pool.rollout([m], [d], initial, inputs.reshape(1, n, -1), control_spec=int(spec),
                           initial_warmstart=warm, nstep=n, state=states[:, :n], sensordata=sensors[:, :n],
                           skip_checks=True)
        times = states[0, :n, 0]
        self.good_steps = n
        if not (times[0] > t0 and (n == 1 or np.all(times[1:] > times[:-1]))):
            # MuJoCo reset a non-finite state (time back to 0): the step that started at the last good time
            ok = np.concatenate(([t0], times))
            j = int(np.flatnonzero(np.diff(ok) <= 0)[0])
            self.good_steps = j
            self.last_good_state = (initial[0] if j == 0 else states[0, j - 1]).copy()
            self._diverged(float(ok[j]))

    def block_states(self) -> np.ndarray:
        """The full physics state (``mjSTATE_FULLPHYSICS``) after each step of the last
        ``step_inputs`` block (``blocks=True``, at most `MAX_BLOCK` steps), shape
        (`good_steps`, ``mj_stateSize``): a view into buffers the next block overwrites."""
        return self._buffers[1][0, :self.good_steps]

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

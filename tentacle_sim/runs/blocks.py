"""A native replay's per-step inputs, known before it starts, so it can step in MuJoCo's own loop.

With the m x B load inside the model (the native plugin) nothing a replay does between two
recorded frames needs Python:

- the field B(t_j) of step j is the control of the field actuators (`field_sequence`: the applied
  field, its seeded error included, evaluated for all steps at once);
- the introducer's carriage is a mocap body: its pose at t_j is a per-step input too
  (`Introducer.carriage_poses`);
- external magnets' poses are controls of the plugin too (`native_wrench.control_sequence`), and
  the plugin keeps the first instant one came within the tentacle in its state, read after each
  block (`ReplayInputs.reach`);
- the introducer changes the model (the stiffening of the hinges inside it, the contact bits of
  the links it shields) only at the few steps where a hinge or a link crosses its exit
  (`Introducer.crossings`): the blocks end there and `Introducer.follow` runs between them.

`ReplayInputs` holds all of it; `ReplayInputs.advance` steps a `Simulator` to a given step through
`Simulator.step_inputs` (``mujoco.rollout``), giving the same bits as stepping the same inputs one
``mj_step`` at a time (``blocks=False``, a check) and, to rounding, as the per-step hooks
(`native_wrench.PluginField` and `Introducer.before_step`): the vectorized field differs from
``field(t)`` by at most a few units in the last place (tests/test_replay_blocks.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field as _field
from typing import TYPE_CHECKING, Callable

import mujoco
import numpy as np

from tentacle_sim.chain.simulator import MAX_BLOCK
from tentacle_sim.errors import SimulationDiverged

if TYPE_CHECKING:
    from tentacle_sim.chain.builder import Chain
    from tentacle_sim.chain.insertion import Introducer
    from tentacle_sim.chain.simulator import Simulator

__all__ = ["step_times", "field_sequence", "with_errors", "ReplayInputs", "replay_inputs", "INPUT_SPEC"]

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS

INPUT_SPEC = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS | mujoco.mjtState.mjSTATE_MOCAP_QUAT
"""What a row of `ReplayInputs.rows` holds: controls, then mocap positions and orientations."""


def step_times(dt: float, n: int) -> np.ndarray:
    """t_j as MuJoCo accumulates it (time += timestep), j = 0 ... n [s], shape (n + 1,)."""
    out = np.empty(n + 1)
    t = 0.0
    for j in range(n + 1):
        out[j] = t
        t += dt
    return out


def _unit_orthogonal_rows(b: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Row-wise `magnetics.sources._unit_orthogonal(b_i, seed_i)`: the unit vector orthogonal to b_i
    closest to seed_i (zero for b_i = 0), with the same arithmetic; `seed` (3,) or like `b` (n, 3)."""
    from tentacle_sim.magnetics.sources import _unit_orthogonal

    seed = np.broadcast_to(np.asarray(seed, float), b.shape)
    dx, dy, dz = b[:, 0], b[:, 1], b[:, 2]
    n = np.sqrt(dx * dx + dy * dy + dz * dz)
    out = np.zeros_like(b)
    ok = n != 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        dx, dy, dz = dx / n, dy / n, dz / n
        sx, sy, sz = seed[:, 0], seed[:, 1], seed[:, 2]
        p = sx * dx + sy * dy + sz * dz
        wx, wy, wz = sx - p * dx, sy - p * dy, sz - p * dz
        wn = np.sqrt(wx * wx + wy * wy + wz * wz)
        good = ok & (wn >= 1e-9)
        out[good] = np.stack([wx / wn, wy / wn, wz / wn], axis=1)[good]
    for i in np.flatnonzero(ok & ~good):  # seed parallel to the field: the scalar rule
        out[i] = _unit_orthogonal(b[i], seed[i])
    return out


def field_sequence(field, times: np.ndarray, *, nominal: np.ndarray | None = None) -> np.ndarray:
    """The applied field at each of `times` [s], (n,) -> (n, 3) [T]: ``field.field(t)`` of every t,
    vectorized (``field_many`` of the nominal source, the constant error row-wise).

    Equal to the scalar calls to a few units in the last place; the seeded noise of a `FieldError`
    (when there is one) is drawn per time exactly as ``FieldError.apply`` draws it. `nominal`: the
    nominal field at `times` [T], (n, 3), when already known (an ensemble's samples share it).
    """
    from tentacle_sim.magnetics.sequences import sample_field
    from tentacle_sim.magnetics.sources import PerturbedField

    times = np.asarray(times, float).reshape(-1)
    if not isinstance(field, PerturbedField):
        return sample_field(field, times)
    b = sample_field(field.nominal, times) if nominal is None else np.asarray(nominal, float)
    return with_errors(b, [field.error], times)[0]


def with_errors(nominal: np.ndarray, errors, times: np.ndarray) -> np.ndarray:
    """The nominal field [T] (n, 3) at `times` [s] under each `FieldError` of `errors`: (len(errors), n, 3),
    the constant errors of all at once (`FieldError.apply`'s arithmetic), a noise per time."""
    b = np.asarray(nominal, float)
    out = np.empty((len(errors),) + b.shape)
    constant = [i for i, e in enumerate(errors) if e.noise == 0.0 and e.relative != 0.0]
    for i, e in enumerate(errors):
        if e.relative == 0.0 and e.noise == 0.0:
            out[i] = b
        elif e.noise:  # redrawn every noise interval from the seed: the scalar rule, per time
            out[i] = np.array([e.apply(row, float(t)) for row, t in zip(b, times)]).reshape(-1, 3)
    if constant:
        seeds = np.array([np.random.default_rng(errors[i].seed).standard_normal(3) for i in constant])  # as drawn
        relative = np.array([errors[i].relative for i in constant])
        magnitude = np.sqrt(b[:, 0] * b[:, 0] + b[:, 1] * b[:, 1] + b[:, 2] * b[:, 2])
        rows = np.broadcast_to(b, (len(constant),) + b.shape).reshape(-1, 3)
        unit = _unit_orthogonal_rows(rows, np.repeat(seeds, len(b), axis=0)).reshape(len(constant), -1, 3)
        out[constant] = b + (relative[:, None] * magnitude[None, :])[:, :, None] * unit
    return out


@dataclass
class ReplayInputs:
    """The per-step inputs of a native replay (see the module docstring).

    Attributes:
        rows: Step j's user inputs (`INPUT_SPEC`), shape (n, ``mj_stateSize(model, INPUT_SPEC)``).
        exposed: Exposed length at each step's start [m], (n,), or None without an introducer.
        events: Steps at which the introducer changes the model (a crossing of its exit), sorted.
        introducer: The `Introducer`, or None.
        done: Steps run so far.
        reach: Reads, after a block, the first instant an external magnet came within the
            tentacle's section (the plugin keeps it in its state): (message, time [s]) or None;
            None without external magnets.
        times: Each step's start time [s], (n,) (with `reach`).
        pending: A reach violation in the last step of a block: the step after it stops the run
            (as the per-step hook, which checks the state a step left before the next one).
    """

    rows: np.ndarray
    exposed: np.ndarray | None = None
    events: np.ndarray = _field(default_factory=lambda: np.zeros(0, dtype=int))
    introducer: Introducer | None = None
    done: int = 0
    reach: Callable[[mujoco.MjData], tuple[str, float] | None] | None = None
    times: np.ndarray | None = None
    pending: str | None = None
    _ahead: tuple | None = None  # (first step, states after each later step, the divergence after them or None)

    def advance(self, sim: Simulator, target: int, *, blocks: bool = True, ahead: int = 0) -> None:
        """Step `sim` from step `done` to step `target`, applying the introducer's model changes
        before the steps they belong to.

        Args:
            sim: The simulator, at step `done`.
            target: The step to reach.
            blocks: Step in ``mujoco.rollout`` blocks (False: one ``mj_step`` at a time, the check).
            ahead: With `blocks` and no external magnets, run the last block up to this many steps
                past `target` (never across an introducer event) and keep its states: a later call
                that ends within them only sets ``sim.data`` to the stored state of its step (the
                full physics; the solver's warm start stays the block's end's, so the steps after
                the block are the same bits). One ``mujoco.rollout`` call then spans many recorded
                frames. What ``sim.data`` holds beyond the state (contacts, forces of the step
                before) is the block end's, not the frame's: for chains that cannot collide.

        Raises:
            SimulationDiverged: the state became non-finite.
        """
        if self._ahead is not None and self._replay_stored(sim, target):
            return
        while self.done < target:
            if self.pending:
                raise SimulationDiverged(self.pending)
            stop = target
            if self.introducer is not None:
                k = int(np.searchsorted(self.events, self.done, side="left"))
                if k < len(self.events) and self.events[k] == self.done:
                    self.introducer.follow(float(self.exposed[self.done]))
                    k += 1
                if k < len(self.events):
                    stop = min(stop, int(self.events[k]))
            last = stop == target
            if last and ahead > 0 and blocks and self.reach is None:
                stop = min(target + ahead, len(self.rows), self.done + MAX_BLOCK)
                if self.introducer is not None and k < len(self.events):
                    stop = min(stop, int(self.events[k]))
                if stop > target:
                    start = self.done
                    try:
                        sim.step_inputs(self.rows[start:stop], INPUT_SPEC)
                        error = None
                    except SimulationDiverged as exc:
                        error = exc
                    self._ahead = (start, sim.block_states().copy(), error)
                    self.done = start  # what sim.data holds is set by the stored states
                    self._replay_stored(sim, target)
                    return
            try:
                sim.step_inputs(self.rows[self.done:stop], INPUT_SPEC, blocks=blocks)
            except SimulationDiverged:
                self._reached_first(sim)  # a magnet inside the body blows the state up: say so
                raise
            self.done = stop
            found = self.reach(sim.data) if self.reach is not None else None
            if found:  # the hook would stop the step after it: inside this block, or at the next
                message, when = found
                if when < self.times[stop - 1]:
                    raise SimulationDiverged(message)
                self.pending = message


    def _replay_stored(self, sim: Simulator, target: int) -> bool:
        """Set `sim` to step `target` from the stored block, if it holds it (True); else set it to the
        block's end, raise its divergence if it had one, and return False (step on from there)."""
        start, states, error = self._ahead
        end = start + len(states)
        step = min(target, end)
        if step > self.done:
            mujoco.mj_setState(sim.model, sim.data, states[step - start - 1], _FULL)
            mujoco.mj_setState(sim.model, sim.data, self.rows[step - 1], INPUT_SPEC)  # the controls of its last step, as a block ending there leaves them
            self.done = step
        if target <= end:  # (a divergence right after `end` is raised by the call that steps past it)
            if target == end and error is None:
                self._ahead = None
            return True
        self._ahead = None
        if error is not None:
            raise error
        return False

    def _reached_first(self, sim: Simulator) -> None:
        """Raise the reach violation of the state before a divergence, when there was one (the
        per-step hook stops at it before the state blows up)."""
        if self.reach is None or sim.last_good_state is None:
            return
        scratch = mujoco.MjData(sim.model)
        mujoco.mj_setState(sim.model, scratch, sim.last_good_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        found = self.reach(scratch)
        if found:
            raise SimulationDiverged(found[0])


def replay_inputs(chain: Chain, field, steps: int, introducer: Introducer | None = None,
                  data: mujoco.MjData | None = None, external=None) -> ReplayInputs:
    """The inputs of `steps` steps of a native chain under the applied `field` (a field source).

    Args:
        chain: A native chain (`native_wrench.build_native_chain`).
        field: The applied field (errors included).
        steps: Number of steps n.
        introducer: The introducer the chain deploys from, or None.
        data: Where the other mocap bodies' poses are read (they are held), or None (the model's).
        external: The external magnets the chain was built with (their poses are controls too), or None.

    Raises:
        NotAvailableError: the model has actuators the plan does not know (it sets the field,
            gradient and external-magnet actuators only).
    """
    from tentacle_sim.chain import native_wrench
    from tentacle_sim.errors import NotAvailableError

    model = chain.model
    times = step_times(model.opt.timestep, steps)[:steps]
    field_ids, gradient_ids = native_wrench.field_controls(model)
    known = set(field_ids.tolist()) | set(() if gradient_ids is None else gradient_ids.tolist())
    count = len(external) if external is not None else 0
    reach = None
    if count:
        if not hasattr(native_wrench, "control_sequence"):
            raise NotAvailableError("this plugin's external magnets need Python every step")
        known |= set(native_wrench.dipole_controls(model, count).ravel().tolist())
        adr = native_wrench._reach_state(model)

        def reach(d: mujoco.MjData) -> tuple[str, float] | None:
            message = native_wrench.reach_violation(model, d, external, adr)
            return None if message is None else (message, float(d.plugin_state[adr]))  # its time first
    if known != set(range(model.nu)):
        raise NotAvailableError("the native model has actuators other than the field's; step it per step")
    fields = field_sequence(field, times)
    if count:
        ctrl = native_wrench.control_sequence(model, field, external, times, fields=fields)
    else:
        ctrl = np.zeros((steps, model.nu))
        ctrl[:, field_ids] = fields
        if gradient_ids is not None:
            ctrl[:, gradient_ids] = np.array([np.asarray(field.gradient(float(t)), float).ravel() for t in times])
    if data is None:
        data = mujoco.MjData(model)
    pos = np.broadcast_to(data.mocap_pos.ravel(), (steps, 3 * model.nmocap)).copy()
    quat = np.broadcast_to(data.mocap_quat.ravel(), (steps, 4 * model.nmocap)).copy()
    exposed, events = None, np.zeros(0, dtype=int)
    if introducer is not None:
        exposed = introducer.exposed_lengths(times)
        p, q = introducer.carriage_poses(exposed)
        c = introducer.mocap
        pos[:, 3 * c:3 * c + 3] = p
        quat[:, 4 * c:4 * c + 4] = q
        events = introducer.crossings(exposed)
    rows = np.concatenate([ctrl, pos, quat], axis=1)
    assert rows.shape[1] == mujoco.mj_stateSize(model, INPUT_SPEC)
    return ReplayInputs(rows, exposed, events, introducer, reach=reach, times=times)

"""Many replays of one scenario on MuJoCo's own threads (`mujoco.rollout` with the native plugin).

With the m x B load inside the model, a replay is an open-loop input sequence (`runs.blocks`): the
controls of step j are B(t_j) of the sample's applied field (its seeded error included), the
introducer's carriage is a mocap pose per step, external magnets' poses are controls, and the
introducer changes the model only at the steps where a hinge or a link crosses its exit. A sample
whose external magnet came within the tentacle (the plugin's reach check, read after each block)
is diverged, with the replay's message. `mujoco.rollout` steps all samples of a batch on
`threads` threads from the rest state.

Only the frames a sample's result reads are computed (`needed_frames`): the last one (the end
metrics), those the ``[[expect]]`` read (the two recorded frames around an ``at``, every frame of
an ``interval`` and the two around its ends, every frame for a whole-run expectation), and for each
of them the stability check the replay loop would have made last (its schedule is a pure function
of the frame times). The first frame's time is always kept (it starts the recorded span the
expectations are checked over), with NaN values when no expectation reads them. The values there are the replay loop's,
except that contacts are those of the frame's own state (``mj_forward``) rather than of the step
before it, and that the solver's warm start begins from zero at the end of each block. Each
sample's steps do not depend on the thread that ran it nor on the batch it was in, so results are
identical at any thread count.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Sequence

import mujoco
import numpy as np

from tentacle_sim.errors import NotAvailableError, SimulationDiverged

if TYPE_CHECKING:
    from tentacle_sim.scenario.model import Scenario

__all__ = ["rollout_unsupported", "rollout_replays", "RolloutReplay", "needed_frames", "ROLLOUT_STEPS"]

ROLLOUT_STEPS = 100
"""Most steps of one `mujoco.rollout` call: bounds its state output (batch x steps x state)."""


def rollout_unsupported(scenario: Scenario) -> str | None:
    """Why `scenario` cannot run on `mujoco.rollout` (one line), or None."""
    from tentacle_sim.chain.native_wrench import unsupported_by_plugin

    return unsupported_by_plugin(scenario)


class RolloutReplay:
    """What one sample's rollout gave (the subset of `replay.ReplayResult` an ensemble needs).

    Attributes:
        times: Times of the computed frames [s], shape (n,) (`needed_frames`; the first frame's is
            always there, its values NaN when not computed).
        metrics: Metric name -> values at `times`.
        expectations: Results of the sample's ``[[expect]]``.
        diverged: Message, or None.
    """

    def __init__(self, times, metrics, expectations, diverged):
        self.times, self.metrics, self.expectations, self.diverged = times, metrics, expectations, diverged


def _brackets(times: np.ndarray, t: float) -> list[int]:
    """The recorded frames `np.interp` reads for `t`: the two around it (clipped to the span)."""
    k = int(np.searchsorted(times, t, side="right"))
    return [min(max(k - 1, 0), len(times) - 1), min(k, len(times) - 1)]


def stability_checks(times: np.ndarray, interval: float) -> np.ndarray:
    """Frames at which `metrics.FrameMetrics` checks stability, given every frame's time [s]."""
    out, last = [], -np.inf
    for i, t in enumerate(times):
        if t - last >= interval - 1e-12:  # the rule of FrameMetrics.compute
            last = t
            out.append(i)
    return np.array(out, dtype=int)


def needed_frames(expectations, times: np.ndarray, stability_interval: float) -> tuple[np.ndarray, np.ndarray]:
    """(frames to compute, which of them check stability), sorted indices into `times` [s].

    Evaluating the expectations on the computed frames, plus the first frame's time (the start
    of the recorded span, its values NaN when not computed), gives what they give on all frames
    (see the module docstring); the last frame gives the end metrics.
    """
    times = np.asarray(times, float)
    n = len(times)
    need = {n - 1}
    for e in expectations:
        if e.at is not None:
            need.update(_brackets(times, e.at))
        elif e.interval is not None:
            a, b = e.interval
            need.update(_brackets(times, a) + _brackets(times, b))
            need.update(np.flatnonzero((times >= a) & (times <= b)).tolist())
        else:
            need.update(range(n))
    checks = stability_checks(times, stability_interval)
    for f in list(need):  # the value of `stable` there comes from the latest check at or before it
        need.add(int(checks[np.searchsorted(checks, f, side="right") - 1]))
    frames = np.array(sorted(need), dtype=int)
    return frames, np.isin(frames, checks)


def rollout_replays(samples: Sequence, *, threads: int = 1,
                    progress: Callable[[float], None] | None = None, pool=None) -> list[RolloutReplay]:
    """Replay every scenario of `samples` (samples of one scenario: same timing, same structure).

    Args:
        samples: Scenarios differing only in field error and design values.
        threads: MuJoCo threads.
        progress: Called with the fraction of simulated time done.
        pool: A ``mujoco.rollout.Rollout`` to step on (kept across calls by an ensemble), or None.

    Raises:
        NotAvailableError: the plugin cannot model the scenario (see `rollout_unsupported`), or the
            model needs inputs the plan does not know.
        OSError: the native plugin is unavailable.
    """
    from mujoco import rollout

    from tentacle_sim.chain.insertion import Introducer
    from tentacle_sim.chain.metrics import FrameMetrics
    from tentacle_sim.chain.native_wrench import field_controls
    from tentacle_sim.runs.blocks import INPUT_SPEC, field_sequence, replay_inputs, step_times, with_errors
    from tentacle_sim.runs.replay import build_scenario_chain, frame_steps
    from tentacle_sim.scenario.expectations import evaluate_all

    first = samples[0]
    reason = rollout_unsupported(first)
    if reason:
        raise NotAvailableError(f"{first.path}: {reason}")
    shared = all(s.design is first.design for s in samples)
    if shared:
        chains = [build_scenario_chain(first, native=True)]
    else:
        from tentacle_sim.chain import model_cache

        with model_cache.bypassed():  # each perturbed design is built once: no file for it
            chains = [build_scenario_chain(s, native=True) for s in samples]
    models = [c.model for c in chains]
    introducers = [Introducer(c, first.insertion) if first.insertion is not None else None for c in chains]
    settings = first.simulation
    model0 = models[0]
    dt = model0.opt.timestep
    total = int(round(settings.duration / settings.timestep))
    per_frame = max(1, int(round(settings.record_interval / settings.timestep)))
    frame_at = np.array(list(frame_steps(total, per_frame)), dtype=int)
    frame_t = np.round(frame_at * settings.timestep, 9)  # as the replay loop names them
    frames, checks = needed_frames(first.expectations, frame_t, STABILITY_INTERVAL)
    clock = step_times(dt, total)  # MuJoCo's time after j steps

    # the inputs: the nominal field once (samples share it), each sample's error on it
    scratch = [mujoco.MjData(m) for m in models]
    for intro, m, d in zip(introducers, models, scratch):
        if intro is not None:
            intro.before_step(d, 0.0)
        mujoco.mj_forward(m, d)
    if any(s.external is not first.external for s in samples):
        raise NotAvailableError("samples with different external magnets: replay them one by one")
    plan = replay_inputs(chains[0], first.field, total, introducers[0], scratch[0], external=first.external)
    field_ids, _ = field_controls(model0)
    nominal = plan.rows[:, field_ids].copy()
    rows = np.empty((len(samples),) + plan.rows.shape)
    rows[:] = plan.rows
    same = [i for i, s in enumerate(samples) if s.field is first.field]  # one nominal field, errors per sample
    if same:
        fields = with_errors(nominal, [samples[i].field_error for i in same], clock[:total])
        for k, i in enumerate(same):
            rows[i][:, field_ids] = fields[k]
    for i, s in enumerate(samples):
        if s.field is not first.field:
            rows[i][:, field_ids] = field_sequence(s.applied_field, clock[:total])

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    size = mujoco.mj_stateSize(model0, spec)
    state = np.empty((len(samples), size))
    for i in range(len(samples)):
        k = 0 if shared else i
        mujoco.mj_getState(models[k], scratch[k], state[i], spec)
    metrics = [FrameMetrics(s.metric_names, c, intro, STABILITY_INTERVAL, path=s.desired_path, lumen=s.lumen,
                            deployed_length=s.deployed_length)
               for s, c, intro in zip(samples, chains, introducers)]
    frame_of_step = {int(frame_at[f]): (float(frame_t[f]), bool(c)) for f, c in zip(frames, checks)}
    events = set(plan.events.tolist())
    stops = sorted(set(frame_of_step) | events | {total})
    nthread = max(1, threads)
    own_pool = pool is None
    if own_pool:
        pool = rollout.Rollout(nthread=nthread if nthread > 1 else 0)
    thread_data = [mujoco.MjData(model0) for _ in range(nthread)]
    block = min(ROLLOUT_STEPS, max(total, 1))
    out = np.empty((len(samples), block, size))
    sensors = np.empty((len(samples), block, model0.nsensordata))
    frame = _Frames(samples, models, scratch, metrics, shared, rows)
    done = 0
    try:
        for stop in stops:
            while done < stop:
                if done in events:  # a hinge or a link crosses the exit: the model changes here
                    for intro in introducers:
                        intro.follow(float(plan.exposed[done]))
                n = min(stop - done, block)
                if out.shape[1] != n:  # outputs must be contiguous: MuJoCo writes into them
                    out = np.empty((len(samples), n, size))
                    sensors = np.empty((len(samples), n, model0.nsensordata))
                try:
                    pool.rollout(models[0] if shared else models, thread_data, state,
                                 np.ascontiguousarray(rows[:, done:done + n]), control_spec=int(INPUT_SPEC),
                                 state=out, sensordata=sensors)
                except ValueError as exc:  # the perturbed models differ in their data's layout
                    raise NotAvailableError(f"{first.path}: one batch cannot hold these models ({exc})") from None
                if plan.reach is not None:  # an external magnet reached the tentacle: the sample stops
                    frame.check_reach(state, out, plan.reach, float(clock[done + n]))
                state = out[:, n - 1].copy()
                done += n
            if done in frame_of_step:
                frame.compute(state, done, float(clock[done]), *frame_of_step[done])
            if progress:
                progress(done / max(total, 1))
    finally:
        if own_pool:
            pool.close()
    results = []
    for i, s in enumerate(samples):
        names = metrics[0 if shared else i].names
        computed = frame.computed[i]
        if computed and computed[0][0] != frame_t[0]:  # the recorded span starts at the first frame
            computed = [(float(frame_t[0]), np.full(len(names), np.nan))] + computed
        t_arr = np.array([t for t, _ in computed])
        values = np.array([v for _, v in computed]).reshape(len(computed), len(names))
        series = {n: values[:, k] for k, n in enumerate(names)}
        results.append(RolloutReplay(t_arr, series, tuple(evaluate_all(s.expectations, t_arr, series))
                                     if len(t_arr) else (), frame.diverged[i]))
    return results


STABILITY_INTERVAL = 0.1
"""Time between stability checks of an ensemble's samples [s] (the replay's default)."""


class _Frames:
    """The computed frames of every sample: metrics from the stored states, divergence checks."""

    def __init__(self, samples, models, scratch, metrics, shared, rows):
        self.samples, self.models, self.scratch, self.metrics = samples, models, scratch, metrics
        self.shared, self.rows = shared, rows
        self.computed = [[] for _ in samples]
        self.diverged: list[str | None] = [None] * len(samples)
        self.stable = [1.0] * len(samples)  # each sample's latest stability check

    def check_reach(self, start: np.ndarray, out: np.ndarray, reach, clock: float) -> None:
        """Mark the samples whose plugin state flags an external magnet within the tentacle after a
        block (`start` the states before it, `out` its states, `clock` the time it ends at): read
        from the last finite state when the sample blew up in the block, as the replay reads it."""
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS
        for i in range(len(self.samples)):
            if self.diverged[i]:
                continue
            k = 0 if self.shared else i
            m, d = self.models[k], self.scratch[k]
            last = out[i, -1]
            if last[0] != clock:  # MuJoCo reset it in the block: the state before the reset
                times = np.concatenate(([start[i][0]], out[i, :, 0]))
                drops = np.flatnonzero(np.diff(times) <= 0)
                j = int(drops[0]) if drops.size else len(times) - 1
                last = start[i] if j == 0 else out[i, j - 1]
            mujoco.mj_setState(m, d, last, full)
            found = reach(d)
            if found:
                self.diverged[i] = found[0]

    def compute(self, state: np.ndarray, step: int, clock: float, t: float, check: bool) -> None:
        from tentacle_sim.runs.blocks import INPUT_SPEC

        full = mujoco.mjtState.mjSTATE_FULLPHYSICS
        dt = self.models[0].opt.timestep
        for i, s in enumerate(self.samples):
            if self.diverged[i]:
                continue
            k = 0 if self.shared else i
            m, d, fm = self.models[k], self.scratch[k], self.metrics[k]
            mujoco.mj_setState(m, d, state[i], full)
            if not np.isfinite(state[i]).all() or abs(d.time - clock) > 0.5 * dt:
                # MuJoCo resets a state that became non-finite (its time goes back)
                self.diverged[i] = f"state became non-finite before t = {t:.6g} s"
                continue
            if step:
                mujoco.mj_setState(m, d, self.rows[i][step - 1], INPUT_SPEC)  # the carriage where it was
            mujoco.mj_forward(m, d)
            fm.last_check, fm.stable = (-np.inf if check else t), self.stable[i]  # the loop's check here, or none
            fm.state.external = s.external.at(t)  # the stability check includes the external magnets
            try:
                values = fm.values(d, t, np.asarray(s.applied_field.field(t), dtype=float))
            except SimulationDiverged as exc:  # a wall force no body can make (lumen_wall.contact_force_bound)
                self.diverged[i] = str(exc)
                continue
            self.stable[i] = fm.stable
            self.computed[i].append((t, values))

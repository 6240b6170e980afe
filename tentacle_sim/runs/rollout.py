"""Many replays of one scenario on MuJoCo's own threads (`mujoco.rollout` with the native plugin).

With the m x B load inside the model, a replay is an open-loop control sequence: the controls of
step j are B(t_j) of the sample's applied field (its seeded error included). `mujoco.rollout` steps
all samples on `threads` threads from the rest state, one recorded frame at a time; the metrics of
each frame are computed from the stored states afterwards, exactly as the replay loop computes
them (kinematics, then `metrics.FrameMetrics`), except that contacts are those of the frame's own
state (``mj_forward``) rather than of the step before it. Each sample's steps do not depend on the
thread that ran it, so results are identical at any thread count.

What still needs Python every step, so runs on the per-step path instead: the introducer (its
kinematic carriage and the stiffening of the joints inside it) and external magnets.
"""

from __future__ import annotations

from typing import Callable, Sequence

import mujoco
import numpy as np

from typing import TYPE_CHECKING

from tentacle_sim.errors import NotAvailableError

if TYPE_CHECKING:
    from tentacle_sim.scenario.model import Scenario

__all__ = ["rollout_unsupported", "rollout_replays", "RolloutReplay"]


def rollout_unsupported(scenario: Scenario) -> str | None:
    """Why `scenario` cannot run on `mujoco.rollout` (one line), or None."""
    from tentacle_sim.chain.native_wrench import unsupported_by_plugin

    if scenario.insertion is not None:
        return "an [insertion] needs Python every step (the introducer's carriage and stiffening)"
    return unsupported_by_plugin(scenario)


class RolloutReplay:
    """What one sample's rollout gave (the subset of `replay.ReplayResult` an ensemble needs).

    Attributes:
        times: Recorded times [s], shape (n,).
        metrics: Metric name -> values at `times`.
        expectations: Results of the sample's ``[[expect]]``.
        diverged: Message, or None.
    """

    def __init__(self, times, metrics, expectations, diverged):
        self.times, self.metrics, self.expectations, self.diverged = times, metrics, expectations, diverged


def _step_times(dt: float, n: int) -> np.ndarray:
    """t_j as MuJoCo accumulates it (time += timestep), j = 0 ... n."""
    out = np.empty(n + 1)
    t = 0.0
    for j in range(n + 1):
        out[j] = t
        t += dt
    return out


def rollout_replays(samples: Sequence, *, threads: int = 1,
                    progress: Callable[[float], None] | None = None) -> list[RolloutReplay]:
    """Replay every scenario of `samples` (samples of one scenario: same timing, same structure).

    Args:
        samples: Scenarios differing only in field error and design values.
        threads: MuJoCo threads.
        progress: Called with the fraction of simulated time done.

    Raises:
        NotAvailableError: a sample needs Python every step (see `rollout_unsupported`).
        OSError: the native plugin is unavailable.
    """
    from mujoco import rollout

    from tentacle_sim.scenario.expectations import evaluate_all
    from tentacle_sim.chain.metrics import FrameMetrics
    from tentacle_sim.runs.replay import build_scenario_chain, frame_steps
    from tentacle_sim.chain.native_wrench import field_controls

    reason = rollout_unsupported(samples[0])
    if reason:
        raise NotAvailableError(f"{samples[0].path}: {reason}")
    shared = all(s.design is samples[0].design for s in samples)
    chains = [build_scenario_chain(samples[0], native=True)] * len(samples) if shared else \
        [build_scenario_chain(s, native=True) for s in samples]
    models = [c.model for c in chains]
    settings = samples[0].simulation
    dt = models[0].opt.timestep
    total = int(round(settings.duration / settings.timestep))
    per_frame = max(1, int(round(settings.record_interval / settings.timestep)))
    frames = list(frame_steps(total, per_frame))
    times = _step_times(dt, total)
    fields = [s.applied_field for s in samples]
    field_ids, _ = field_controls(models[0])
    controls = np.zeros((len(samples), total, models[0].nu))
    for i, f in enumerate(fields):
        controls[i][:, field_ids] = [f.field(t) for t in times[:total]]

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    scratch = [mujoco.MjData(m) for m in models]  # one per sample: its metrics' kinematics
    state = np.empty((len(samples), mujoco.mj_stateSize(models[0], spec)))
    for i, (m, d) in enumerate(zip(models, scratch)):
        mujoco.mj_forward(m, d)
        mujoco.mj_getState(m, d, state[i], spec)
    thread_data = [mujoco.MjData(models[0]) for _ in range(max(1, threads))]
    metric = [FrameMetrics(s.metric_names, c, None, 0.1, path=s.desired_path, lumen=s.lumen,
                           deployed_length=s.deployed_length)
              for s, c in zip(samples, chains)]
    rows = [[] for _ in samples]
    diverged: list[str | None] = [None] * len(samples)
    previous = 0
    for step in frames:
        if step > previous:
            out, _ = rollout.rollout(models if not shared else models[0], thread_data, state,
                                     controls[:, previous:step], persistent_pool=threads > 1)
            state = out[:, -1, :].copy()
            previous = step
        t = float(np.round(step * settings.timestep, 9))
        for i, (m, d) in enumerate(zip(models, scratch)):
            if diverged[i]:
                continue
            mujoco.mj_setState(m, d, state[i], spec)
            if not np.isfinite(state[i]).all() or abs(d.time - times[step]) > 0.5 * dt:
                # MuJoCo resets a state that became non-finite (its time goes back)
                diverged[i] = f"state became non-finite before t = {t:.6g} s"
                continue
            mujoco.mj_forward(m, d)
            _, values = metric[i].compute(d, t, np.asarray(fields[i].field(t), dtype=float))
            rows[i].append((t, values))
        if progress:
            progress(step / max(total, 1))
    results = []
    for i, s in enumerate(samples):
        t_arr = np.array([t for t, _ in rows[i]])
        values = np.array([v for _, v in rows[i]]).reshape(len(rows[i]), len(metric[i].names))
        series = {n: values[:, k] for k, n in enumerate(metric[i].names)}
        checks = evaluate_all(s.expectations, t_arr, series) if len(t_arr) else ()
        results.append(RolloutReplay(t_arr, series, tuple(checks), diverged[i]))
    return results

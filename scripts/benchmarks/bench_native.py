"""Per-step cost of the m x B paths and ensemble throughput of each engine, measured in one run.

    python scripts/benchmarks/bench_native.py [SCENARIO] [--steps N] [--seeds N] [--threads T] [--repeats R]

Per step (median of R repeats of N steps, one core): a bare ``mj_step`` of the native model (the
engine's own cost, the load inside it), the project's loop on the numpy path (``MagneticWrench``:
an extra ``mj_kinematics``, the field and the wrench in Python every step) and on the native path
(Python writes B(t) into three controls, and each external magnet's pose into six).
Ensemble (N seeds of the scenario): worker processes on
the per-step numpy path, and ``mujoco.rollout`` with the plugin on T MuJoCo threads; the ratio is
samples per second of the rollout over the processes, both with T workers.
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np

from tentacle_sim.runs.ensemble import run_ensemble
from tentacle_sim.chain.insertion import Introducer
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.chain.native_wrench import PluginField, control_sequence
from tentacle_sim.shipped import SCENARIOS_DIR
from tentacle_sim.runs.replay import build_scenario_chain
from tentacle_sim.scenario.reader import load_scenario
from tentacle_sim.chain.simulator import Simulator


def _per_step(make, steps: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        step = make()
        t0 = time.perf_counter()
        step(steps)
        times.append((time.perf_counter() - t0) / steps)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(SCENARIOS_DIR / "fig7_unreinforced.toml"))
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--seeds", type=int, default=32)
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    scenario = load_scenario(args.scenario)
    ref = build_scenario_chain(scenario)
    nat = build_scenario_chain(scenario, native=True)
    field = scenario.applied_field

    def bare():  # the inputs of t = 0.5 s held: the field and any external magnets' poses
        d = mujoco.MjData(nat.model)
        d.ctrl[:] = control_sequence(nat.model, field, scenario.external, [0.5])[0]
        return lambda n: [mujoco.mj_step(nat.model, d) for _ in range(n)]

    def hooks(chain):  # the introducer moves its carriage and stiffens the joints inside, in Python
        return [Introducer(chain, scenario.insertion)] if scenario.insertion is not None else []

    def numpy_loop():
        return Simulator(ref, [MagneticWrench(ref, field, scenario.external)], hooks(ref)).step

    def native_loop():
        return Simulator(nat, [], [*hooks(nat), PluginField(nat.model, field, scenario.external)]).step

    costs = {name: _per_step(make, args.steps, args.repeats) for name, make in
             (("bare mj_step (native model)", bare), ("loop, numpy m x B", numpy_loop), ("loop, native plugin", native_loop))}
    print(f"{scenario.name}: {len(ref.layout.bodies)} bodies, {ref.model.nv} dofs, "
          f"{len(scenario.design.magnets)} magnets, {len(scenario.external)} external magnets, "
          f"interaction {getattr(ref.design, 'magnet_interaction', True)}; "
          f"median of {args.repeats} x {args.steps} steps")
    for name, c in costs.items():
        print(f"  {name:28s} {c * 1e6:8.1f} us/step")
    print(f"  numpy loop / native loop: {costs['loop, numpy m x B'] / costs['loop, native plugin']:.2f}; "
          f"numpy loop / bare step: {costs['loop, numpy m x B'] / costs['bare mj_step (native model)']:.2f}")

    from tentacle_sim.runs.rollout import rollout_unsupported

    reason = rollout_unsupported(scenario)
    if not (scenario.field_error.relative or scenario.field_error.noise):
        reason = "the scenario has no field error: every seed would replay the same run"
    if reason:
        print(f"ensemble comparison skipped: {reason}")
        return
    run_ensemble(args.scenario, 2, workers=1, threads=1)  # compile and warm up
    processes = run_ensemble(args.scenario, args.seeds, workers=args.threads, native=False)
    rollout = run_ensemble(args.scenario, args.seeds, threads=args.threads)
    same = all(np.allclose(list(a.end_metrics.values()), list(b.end_metrics.values()), rtol=1e-9, atol=1e-12,
                           equal_nan=True) for a, b in zip(processes.samples, rollout.samples))
    print(f"ensemble of {args.seeds} seeds on {args.threads} workers:")
    print(f"  worker processes (numpy path): {processes.wall_seconds:6.2f} s = {args.seeds / processes.wall_seconds:6.1f} samples/s")
    print(f"  mujoco.rollout (native plugin): {rollout.wall_seconds:6.2f} s = {args.seeds / rollout.wall_seconds:6.1f} samples/s")
    print(f"  rollout / processes throughput: {processes.wall_seconds / rollout.wall_seconds:.2f}; "
          f"end metrics agree to 1e-9: {same}")


if __name__ == "__main__":
    main()

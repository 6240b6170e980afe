"""Steps per second of the Gymnasium environment (tentacle_sim.env.NavigationEnv), one run.

Steps the default environment (the shipped two-segment tentacle along the J-curve, 20 ms control
interval = 4 steps of 5 ms) with a fixed seeded policy (push at half speed, small random field
changes), alone and as gymnasium's SyncVectorEnv and AsyncVectorEnv of 2, and prints environment
steps per second, simulated seconds per wall second, and the cost of one environment step against
the bare `mj_step`s of the same compiled model (the physics floor). Resets (episodes end every 760
steps or so) are included in the vectorized runs, as a learner sees them.

With --epm the actuator is one robot-held permanent magnet (``actuator="epm"``, or two with
--epm-count 2): the policy moves and turns it by a tenth of its limits at random, and the same
table is printed for it, with the field environment's steps per second measured in the same run
for the ratio (their single-environment runs alternate, so both see the same load).

Run: python scripts/benchmarks/bench_env.py [--steps 1000] [--repeats 3] [--numpy] [--baselines]
     [--epm] [--epm-count 1|2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _policy(space, n: int, seed: int = 0) -> np.ndarray:
    """n actions: a tenth of the actuator's limits at random (field rate, or EPM travel and turn),
    half the top insertion speed."""
    rng = np.random.default_rng(seed)
    high = space.high
    k = high.size - 1
    actions = np.empty((n, k + 1))
    actions[:, :k] = 0.1 * high[:k] * rng.uniform(-1, 1, (n, k))
    actions[:, k] = 0.5 * high[k]
    return actions


def _single(make, steps: int) -> tuple[float, object]:
    env = make()
    env.reset(seed=0)
    actions = _policy(env.action_space, steps)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    wall = time.perf_counter() - start
    return steps / wall, env


def _vector(kind: str, make, steps: int, n: int = 2) -> float:
    import gymnasium as gym

    cls = gym.vector.SyncVectorEnv if kind == "sync" else gym.vector.AsyncVectorEnv
    envs = cls([make] * n)
    envs.reset(seed=list(range(n)))
    actions = _policy(envs.single_action_space, steps)
    start = time.perf_counter()
    for a in actions:
        envs.step(np.tile(a, (n, 1)))
    wall = time.perf_counter() - start
    envs.close()
    return n * steps / wall


def _bare_physics(env, steps: int) -> float:
    """Seconds per environment step of its substeps as bare `mj_step`s of the same model."""
    import mujoco

    model = env.chain.model
    data = mujoco.MjData(model)
    env.reset(seed=0)
    mujoco.mj_setState(model, data, _state(env), mujoco.mjtState.mjSTATE_INTEGRATION)
    n = steps * env.substeps
    start = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / steps


def _state(env):
    import mujoco

    model, data = env.chain.model, env.sim.data
    out = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(model, data, out, mujoco.mjtState.mjSTATE_INTEGRATION)
    return out


def _baselines() -> list[tuple[str, float, float, float]]:
    """(policy, return, largest FTL error [m], episode time [s]) of two reference policies."""
    from tentacle_sim.env import NavigationEnv
    from tentacle_sim.env.baselines import scenario_actions
    from tentacle_sim.scenario.reader import load_scenario
    from tentacle_sim.shipped import SCENARIOS_DIR

    plan = load_scenario(SCENARIOS_DIR / "ftl_j_curve.toml")
    env = NavigationEnv()
    policies = {"the shipped plan (ftl_j_curve.toml)": scenario_actions(plan, env.control_interval),
                "push at 2.5 mm/s, no field": np.tile([0.0, 0.0, 0.0, 2.5e-3], (env.max_steps, 1))}
    out = []
    for name, actions in policies.items():
        env.reset(seed=0)
        total, worst = 0.0, 0.0
        for a in actions:
            _, r, terminated, truncated, info = env.step(a)
            total, worst = total + r, max(worst, info["ftl_error"])
            if terminated or truncated:
                break
        out.append((name, total, worst, info["time"]))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000, help="environment steps per measurement (default 1000)")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each measurement; the best is printed (default 3)")
    ap.add_argument("--numpy", action="store_true", help="the numpy m x B path instead of the native plugin")
    ap.add_argument("--baselines", action="store_true",
                    help="also the return of two reference policies (the shipped plan, a push without field)")
    ap.add_argument("--epm", action="store_true", help='the EPM actuator (actuator="epm") instead of the field')
    ap.add_argument("--epm-count", type=int, choices=(1, 2), default=1, help="EPMs with --epm (default 1)")
    args = ap.parse_args()
    from functools import partial

    from tentacle_sim.env import NavigationEnv

    options = {"native": False} if args.numpy else {}
    field_make = partial(NavigationEnv, **options)
    if args.epm:
        options.update(actuator="epm", epm_count=args.epm_count)
    make = partial(NavigationEnv, **options)
    label = f'actuator="epm", epm_count={args.epm_count}' if args.epm else ""
    print(f"NavigationEnv({label}), {args.steps} steps per run", flush=True)
    runs, field_runs = [], []
    for _ in range(args.repeats):  # with --epm the field environment alternates with it (same load)
        runs.append(_single(make, args.steps))
        if args.epm:
            field_runs.append(_single(field_make, args.steps)[0])
    rate, env = max(r[0] for r in runs), runs[0][1]
    dt = env.control_interval
    print(f"m x B path: {'native plugin' if env.native else 'numpy'}; control interval {dt * 1e3:g} ms = "
          f"{env.substeps} steps of {env.timestep * 1e3:g} ms; best of {args.repeats}", flush=True)
    bare = min(_bare_physics(env, args.steps) for _ in range(args.repeats))
    rows = [("1 environment", rate)]
    for kind in ("sync", "async"):
        print(f"... {kind} vector of 2", flush=True)
        rows.append((f"{kind.capitalize()}VectorEnv of 2", max(_vector(kind, make, args.steps) for _ in range(args.repeats))))
    print(f"\n{'run':<22} {'env steps/s':>12} {'real time x':>12} {'ms per step':>12}")
    for name, r in rows:
        print(f"{name:<22} {r:12.0f} {r * dt:12.1f} {1e3 / r:12.3f}")
    print(f"{'bare mj_step floor':<22} {1 / bare:12.0f} {dt / bare:12.1f} {1e3 * bare:12.3f}")
    print(f"\none environment step costs {1 / (rate * bare):.1f}x its {env.substeps} bare mj_steps")
    if args.epm:
        field_rate = max(field_runs)
        print(f"the field actuator's environment, alternating with it: {field_rate:.0f} steps/s; "
              f"the EPM one runs at {rate / field_rate:.2f}x its rate")
    if args.baselines:
        print(f"\n{'policy':<38} {'return':>8} {'max FTL error [mm]':>19} {'time [s]':>9}")
        for name, total, worst, t in _baselines():
            print(f"{name:<38} {total:8.2f} {worst * 1e3:19.3f} {t:9.2f}")


if __name__ == "__main__":
    main()

"""Per-step cost of the magnetic callback and of a replay, with the magnet interaction on and off.

    python scripts/benchmarks/bench_interaction.py [SCENARIO] [--repeats N]

Times `MagneticWrench.apply` alone (the homogeneous field, plus the interaction when on) and the
whole replay loop (recorders off) of one scenario, in the same run, best of N.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import mujoco

from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.shipped import SCENARIOS_DIR
from tentacle_sim.runs.replay import build_scenario_chain, run_replay
from tentacle_sim.scenario.reader import load_scenario


def _with_interaction(scenario, on: bool):
    return dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, magnet_interaction=on))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("scenario", nargs="?", default=str(SCENARIOS_DIR / "fig7_unreinforced.toml"))
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    base = load_scenario(args.scenario)
    for on in (False, True):
        scenario = _with_interaction(base, on)
        chain = build_scenario_chain(scenario)
        wrench = MagneticWrench(chain, scenario.applied_field, scenario.external)
        data = mujoco.MjData(chain.model)
        mujoco.mj_kinematics(chain.model, data)
        n = 20000
        best = float("inf")
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            for i in range(n):
                wrench.apply(data, 1e-3 * i)
            best = min(best, (time.perf_counter() - t0) / n)
        run_replay(scenario)  # warm up
        per_step = min(run_replay(scenario).wall_seconds for _ in range(args.repeats))
        steps = round(scenario.simulation.duration / scenario.simulation.timestep)
        print(f"{scenario.name}: interaction {'on ' if on else 'off'}: MagneticWrench.apply {best * 1e6:6.1f} us, "
              f"replay {per_step / steps * 1e6:6.1f} us/step ({steps} steps, best of {args.repeats})")


if __name__ == "__main__":
    main()

"""Planning speed: a 20-step follow-the-leader plan of the two-segment tentacle, on one core.

    python scripts/benchmarks/bench_plan.py [--paths j_curve arcs_3d] [--repeats 3]

Prints, for the plan alone (fields per step + the quasi-static follow-through that reports every
number) and for the whole `tentacle-sim plan` job (plus the two baselines), the wall time, the
time per step and per equilibrium solve (best of --repeats), with and without
--optimize-magnetization. Targets: 2 s and 60 s.
"""

from __future__ import annotations

import argparse
import time

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.design.reader import load_design
from tentacle_sim.geometry.path import load_path
from tentacle_sim.shipped import DESIGNS_DIR, PATHS_DIR
from tentacle_sim.planning import Planner, default_insertions, plan_navigation
from tentacle_sim.threads import single_threaded_blas


@single_threaded_blas
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths", nargs="+", default=["j_curve", "arcs_3d"], help="paths in models/paths")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"{'path':>10} {'design':>26} {'magnetization':>13} {'plan [s]':>9} {'per step [ms]':>13} {'solves':>6} "
          f"{'per solve [ms]':>14} {'with baselines [s]':>18} {'target [s]':>10}")
    for path_name, name in [(p, n) for p in args.paths for n in ("two_segment_unreinforced", "two_segment_reinforced")]:
        design = load_design(DESIGNS_DIR / f"{name}.toml")
        path = load_path(PATHS_DIR / f"{path_name}.toml", base_position=design.base_position,
                         base_quaternion=design.base_quaternion)
        insertions = default_insertions(design.total_length, 20)
        for magnetization in (False, True):
            best, best_job = float("inf"), float("inf")
            for _ in range(args.repeats if not magnetization else 1):
                planner = Planner(build_chain(design, insertion=True), path)
                start = time.perf_counter()
                plan = planner.plan(insertions, optimize_magnetization=magnetization)
                best = min(best, time.perf_counter() - start)
                start = time.perf_counter()
                plan_navigation(design, path, steps=20, optimize_magnetization=magnetization)
                best_job = min(best_job, time.perf_counter() - start)
            print(f"{path_name:>10} {name:>26} {'yes' if magnetization else 'no':>13} {best:9.2f} {1e3 * best / 20:13.1f} "
                  f"{plan.solves:6d} {1e3 * best / plan.solves:14.2f} {best_job:18.2f} {60 if magnetization else 2:>10}")


if __name__ == "__main__":
    main()

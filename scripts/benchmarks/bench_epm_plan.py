"""Planning speed with robot-held permanent magnets: a 20-step plan of the two-segment tentacle, on one core.

    python scripts/benchmarks/bench_epm_plan.py [--paths j_curve] [--repeats 1]

Prints, for one and for two EPMs (a 50 mm N52 cube each, the `tentacle-sim plan --actuator epm`
defaults), the wall time of the plan alone (poses per step + the quasi-static follow-through that
reports every number) and of the whole job (plus the constant-pose baseline), the time per step
and per equilibrium solve (best of --repeats), and the plan's FTL error. Targets: 30 s (one EPM)
and 120 s (two EPMs) for the plan.
"""

from __future__ import annotations

import argparse
import time

from tentacle_sim.commands.plan_epm import DEFAULT_EPM_SPEED, DEFAULT_EPM_TURN_RATE
from tentacle_sim.design.reader import load_design
from tentacle_sim.geometry.path import load_path
from tentacle_sim.planning.epm import cube_moment
from tentacle_sim.planning.epm_navigation import default_workspace, plan_epm_navigation
from tentacle_sim.planning.epm_planner import EpmSettings
from tentacle_sim.shipped import DESIGNS_DIR, PATHS_DIR
from tentacle_sim.threads import single_threaded_blas

TARGETS = {1: 30.0, 2: 120.0}


@single_threaded_blas
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths", nargs="+", default=["j_curve"], help="paths in models/paths")
    parser.add_argument("--design", default="two_segment_unreinforced", help="design in models/designs")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    design = load_design(DESIGNS_DIR / f"{args.design}.toml")
    settings = EpmSettings(moment=cube_moment("N52", 0.05), min_distance=0.05, workspace=default_workspace(design),
                           max_speed=DEFAULT_EPM_SPEED, max_turn_rate=DEFAULT_EPM_TURN_RATE)
    print(f"{'path':>10} {'EPMs':>4} {'plan [s]':>9} {'per step [ms]':>13} {'solves':>6} {'per solve [ms]':>14} "
          f"{'with baseline [s]':>17} {'FTL max [mm]':>12} {'target [s]':>10}")
    for path_name in args.paths:
        path = load_path(PATHS_DIR / f"{path_name}.toml", base_position=design.base_position,
                         base_quaternion=design.base_quaternion)
        for count in (1, 2):
            best, best_job = float("inf"), float("inf")
            for _ in range(args.repeats):
                start = time.perf_counter()
                report = plan_epm_navigation(design, path, count=count, settings=settings, steps=20)
                best_job = min(best_job, time.perf_counter() - start)
                best = min(best, report.plan.wall_seconds)
            plan = report.plan
            print(f"{path_name:>10} {count:>4} {best:9.2f} {1e3 * best / 20:13.1f} {plan.solves:6d} "
                  f"{1e3 * best / plan.solves:14.2f} {best_job:17.2f} {plan.ftl_error_max * 1e3:12.3f} "
                  f"{TARGETS[count]:>10g}", flush=True)


if __name__ == "__main__":
    main()

"""One EPM, two EPMs and homogeneous fields of the same peak strength, on every shipped path.

    python scripts/studies/epm_vs_fields.py [--paths j_curve s_curve arcs_3d fig2_two_step] [--steps 20]

For the two-segment tentacle (`two_segment_unreinforced`) along each path: the follow-the-leader
plan with one EPM and with two EPMs (each a 50 mm N52 cube, 145 A m^2; the `tentacle-sim plan
--actuator epm` defaults: at least 50 mm from the tentacle, at most 50 mm/s and 1 rad/s, in a
0.6 m box around the base), and with homogeneous fields whose limit b_max is the largest |B| the
one-EPM plan puts on the tentacle (the same peak strength). Each row: FTL error max and RMS over all
steps, the smallest stability margin over the steps, the closest approach of an EPM to the
tentacle, the peak field, and the planning time on one core. Prints a Markdown table (the one in
docs/epm.md).
"""

from __future__ import annotations

import argparse

from tentacle_sim.commands.plan_epm import DEFAULT_EPM_SPEED, DEFAULT_EPM_TURN_RATE
from tentacle_sim.design.reader import load_design
from tentacle_sim.geometry.path import load_path
from tentacle_sim.planning import PlanSettings, plan_navigation
from tentacle_sim.planning.epm import cube_moment
from tentacle_sim.planning.epm_navigation import default_workspace, plan_epm_navigation
from tentacle_sim.planning.epm_planner import EpmSettings
from tentacle_sim.shipped import DESIGNS_DIR, PATHS_DIR


def _row(path_name, actuator, plan, peak, distance) -> str:
    margin = min(s.stability_margin for s in plan.steps)
    return (f"| {path_name} | {actuator} | {plan.ftl_error_max * 1e3:.3f} | {plan.ftl_error_rms * 1e3:.3f} | "
            f"{margin:.3f} | {'yes' if plan.stable else 'NO'} | {distance} | {peak * 1e3:.1f} | "
            f"{plan.wall_seconds:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths", nargs="+", default=["j_curve", "s_curve", "arcs_3d", "fig2_two_step"])
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--design", default="two_segment_unreinforced")
    args = parser.parse_args()
    design = load_design(DESIGNS_DIR / f"{args.design}.toml")
    settings = EpmSettings(moment=cube_moment("N52", 0.05), min_distance=0.05, workspace=default_workspace(design),
                           max_speed=DEFAULT_EPM_SPEED, max_turn_rate=DEFAULT_EPM_TURN_RATE)
    print("| path | actuator | FTL max [mm] | FTL RMS [mm] | min margin | stable | closest approach [mm] | "
          "peak B [mT] | plan [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for path_name in args.paths:
        path = load_path(PATHS_DIR / f"{path_name}.toml", base_position=design.base_position,
                         base_quaternion=design.base_quaternion)
        peak = None
        for count in (1, 2):
            plan = plan_epm_navigation(design, path, count=count, settings=settings, steps=args.steps).plan
            peak = plan.peak_field if peak is None else peak
            print(_row(path_name, f"{count} EPM", plan, plan.peak_field, f"{plan.min_distance * 1e3:.1f}"), flush=True)
        plan = plan_navigation(design, path, steps=args.steps, settings=PlanSettings(b_max=peak)).plan
        fields = max(float((s.field @ s.field) ** 0.5) for s in plan.steps)
        print(_row(path_name, f"fields, b_max {peak * 1e3:.1f} mT", plan, fields, "-"), flush=True)


if __name__ == "__main__":
    main()

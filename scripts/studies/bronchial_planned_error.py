"""Why homogeneous fields fail the generation-4 bronchi: the planned FTL error step by step.

Plans (`plan_navigation`, magnetization co-designed, free space) the shipped 80 mm x 2 mm catheter
along routes of the shipped bronchial tree, placed as ``anatomy_baselines.py`` places it, and
prints each insertion step's planned FTL error (max and RMS over the exposed body) and the field
magnitude. ``--segments 8`` replans with the same catheter cut into 8 magnetized segments of
10 mm instead of 4 of 20 mm; ``--b-max`` raises the field limit. If the error still grows once the
tip passes the second joint, more magnetization freedom or a stronger field does not help: a single
uniform field cannot hold bends in three planes at once. ``--epms 1|2`` plans robot-held magnets
instead (50 mm N52 cubes, at least 50 mm from the body, the `plan --actuator epm` defaults), whose
field varies along the body. Why the error jumps when the tip enters a fillet (the bending moment a
homogeneous field can build up near the free tip and along a uniformly magnetized segment):
``bronchial_ftl_limit.py``.

``--lumen`` plans contact-aware (the wall penalty) and adds each step's planned min clearance.

Run: python scripts/studies/bronchial_planned_error.py [--routes B1111 B2211] [--segments 4|8] [--b-max 0.02] [--epms 0|1|2] [--lumen]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anatomy_baselines as study  # noqa: E402  (shares its placement and routes)

from tentacle_sim.anatomy.reader import load_lumen  # noqa: E402
from tentacle_sim.design.reader import load_design  # noqa: E402
from tentacle_sim.planning import plan_navigation  # noqa: E402
from tentacle_sim.planning.lumen_terms import DEFAULT_CLEARANCE  # noqa: E402
from tentacle_sim.planning.planner import PlanSettings  # noqa: E402


def _split(design, segments: int):
    """`design` with each segment cut into equal pieces, `segments` in all (same material)."""
    per = segments // len(design.segments)
    if per < 1 or per * len(design.segments) != segments:
        raise SystemExit(f"--segments: a multiple of {len(design.segments)} expected, found {segments}")
    pieces = [dataclasses.replace(s, start=s.start + k * s.length / per, length=s.length / per)
              for s in design.segments for k in range(per)]
    return dataclasses.replace(design, segments=tuple(pieces))


def _plan_epms(design, path, count: int, steps: int):
    """`plan --actuator epm --epm-count COUNT` with its defaults, magnetization as in the file."""
    from tentacle_sim.planning.epm import cube_moment
    from tentacle_sim.planning.epm_navigation import default_workspace, plan_epm_navigation
    from tentacle_sim.planning.epm_results import EpmSettings

    settings = EpmSettings(moment=cube_moment("N52", 0.05), min_distance=0.05,
                           workspace=default_workspace(design), max_speed=0.05, max_turn_rate=1.0)
    return plan_epm_navigation(design, path, count=count, settings=settings, steps=steps)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routes", nargs="+", default=["B1111", "B2211"], help="destination branches")
    ap.add_argument("--segments", type=int, default=4, help="magnetized segments (a multiple of 4)")
    ap.add_argument("--b-max", type=float, default=0.02, help="field limit [T] (default 0.02)")
    ap.add_argument("--steps", type=int, default=12, help="insertion steps (default 12)")
    ap.add_argument("--lumen", action="store_true",
                    help="plan contact-aware (the wall penalty of `plan --lumen`) and print each step's min clearance")
    ap.add_argument("--clearance", type=float, default=DEFAULT_CLEARANCE,
                    help=f"with --lumen: the clearance to keep [m] (default {DEFAULT_CLEARANCE:g})")
    ap.add_argument("--wall-weight", type=float, default=PlanSettings().wall_weight,
                    help=f"with --lumen: the wall penalty's weight [-] (default {PlanSettings().wall_weight:g})")
    ap.add_argument("--target-weight", type=float, default=PlanSettings().target_weight,
                    help=f"weight of the tip's error at the last step [-] (default {PlanSettings().target_weight:g})")
    ap.add_argument("--epms", type=int, default=0, choices=(0, 1, 2),
                    help="plan 1 or 2 robot-held magnets instead of homogeneous fields (default 0: fields)")
    args = ap.parse_args(argv)
    lumen = load_lumen(study.LUMEN)
    design = _split(load_design(study.DESIGN), args.segments)
    for branch in args.routes:
        placed = study._placed(lumen, design, branch, 1e-3)
        r, path = study._route_path(lumen, placed, branch, 1e-3)
        if args.epms:
            report = _plan_epms(placed, path, args.epms, args.steps)
            peaks = [step.peak_field for step in report.plan.steps]
            what = f"{args.epms} EPM(s) of {report.plan.moment:.0f} A m^2"
        else:
            report = plan_navigation(placed, path, steps=args.steps, optimize_magnetization=True,
                                     settings=PlanSettings(b_max=args.b_max, wall_weight=args.wall_weight,
                                                           target_weight=args.target_weight),
                                     lumen=lumen if args.lumen else None, clearance=args.clearance)
            peaks = np.linalg.norm(report.plan.fields, axis=1)
            what = f"|B| <= {args.b_max * 1e3:g} mT" + (", contact-aware" if args.lumen else "")
        print(f"route {branch} ({' > '.join(r.branches)}), {args.segments} segments, {what}")
        print("| insertion [mm] | planned FTL error max / RMS [mm] | peak |B| on the body [mT] | min clearance [mm] |")
        print("|---|---|---|---|")
        for step, b in zip(report.plan.steps, peaks):
            clearance = "-" if step.min_clearance is None else f"{step.min_clearance * 1e3:.2f}"
            print(f"| {step.insertion * 1e3:.1f} | {step.ftl_error_max * 1e3:.2f} / "
                  f"{step.ftl_error_rms * 1e3:.2f} | {b * 1e3:.1f} | {clearance} |")
        tip = report.plan.steps[-1].shape[-1]
        print(f"planned tip to the route's end: {np.linalg.norm(tip - r.points[-1]) * 1e3:.2f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Plan a follow-the-leader deployment along the shipped J-curve and write a replayable scenario.

``python examples/plan_navigation.py [OUT.toml]`` (default ``j_curve_plan.toml`` in the current
folder); ``tentacle-sim replay OUT.toml`` then replays it with recordings. The same as
``tentacle-sim plan --steps 10 --out OUT.toml``, in Python.
"""

import sys
from pathlib import Path

import numpy as np

import tentacle_sim as ts
from tentacle_sim.planning.scenario_writer import plan_scenario_toml

out = Path(sys.argv[1] if len(sys.argv) > 1 else "j_curve_plan.toml")
design_file = ts.shipped_model("designs", "two_segment_unreinforced")
design = ts.load_design(design_file)
path = ts.load_path(ts.shipped_model("paths", "j_curve"), base_position=design.base_position,
                    base_quaternion=design.base_quaternion)

report = ts.plan_navigation(design, path, steps=10, settings=ts.PlanSettings(b_max=0.020))
plan = report.plan
for step in plan.steps:
    bx, by, bz = 1e3 * step.field
    print(f"insertion {1e3 * step.insertion:5.1f} mm: B = ({bx:6.2f}, {by:6.2f}, {bz:6.2f}) mT, "
          f"FTL error {1e3 * step.ftl_error_max:.3f} mm, stable {step.stable}")
print(f"worst FTL error {1e3 * plan.ftl_error_max:.3f} mm, planned in {plan.wall_seconds:.1f} s")

# a scenario file: insertion at 2.5 mm/s, the planned fields as keyframes, one expectation per step
text = plan_scenario_toml(plan, out, design_path=design_file, design_table=None, name=out.stem,
                          speed=0.0025, b_max=0.020)
out.write_text(text)
print(f"wrote {out}; replay it with: tentacle-sim replay {out}")

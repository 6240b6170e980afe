"""Planted paths: plan along a design's own equilibrium centreline, where the answer is known.

    python scripts/studies/planted_paths.py

For each (design, B*): deploy fully, ramp B* up, take the centreline as the path, plan 10 steps
(|B| <= 20 mT) and report the final step's FTL error relative to the length (the planner must get
within 0.2 %) and the field it found.
"""

from __future__ import annotations

import argparse

from tentacle_sim.design.reader import load_design
from tentacle_sim.shipped import DESIGNS_DIR
from tentacle_sim.planning import plan_navigation
from tentacle_sim.planning.planted import equilibrium_path

CASES = [  # design, B* [T], what it shows
    ("single_segment_20mm", [0.0, 0.0, -0.010], "planar bend (paper Fig. 3 test field)"),
    ("two_segment_unreinforced", [0.005, 0.0, 0.0], "planar, two magnets, below the twist instability"),
    ("two_segment_unreinforced", [0.004, 0.003, -0.002], "3D: out-of-plane field"),
    ("two_segment_reinforced", [-0.008, 0.006, -0.004], "3D, homogenized reinforced section"),
]


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    print(f"{'design':>26} {'B* [mT]':>22} {'final FTL max / L':>18} {'found B [mT]':>24}  case")
    for name, field, what in CASES:
        design = load_design(DESIGNS_DIR / f"{name}.toml")
        path, stable = equilibrium_path(design, field)
        plan = plan_navigation(design, path, steps=10).plan
        rel = plan.steps[-1].ftl_error_max / design.total_length
        found = ", ".join(f"{v * 1e3:.3f}" for v in plan.fields[-1])
        target = ", ".join(f"{v * 1e3:g}" for v in field)
        print(f"{name:>26} {target:>22} {rel:18.2e} {found:>24}  {what}{'' if stable else ' (B* unstable!)'}")


if __name__ == "__main__":
    main()

"""The paper's two-segment tentacle at |B| = 20 mT: ours against its FE and its experiment.

    python scripts/studies/paper_two_segment.py

For the unreinforced and the reinforced design (both shipped), with a 2 % out-of-plane field
error (seed 1): the lower magnet's bend and twist at 20 mT reached by ramping the field up
(quasi-static), the field at which the untwisted branch loses stability, the same numbers at
other link lengths (resolution check), and the dynamic replay's end state.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from tentacle_sim.statics.field_response import critical_field, static_equilibrium
from tentacle_sim.chain.builder import build_chain
from tentacle_sim.design.reader import load_design
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.shipped import DESIGNS_DIR, SCENARIOS_DIR
from tentacle_sim.design.stiffness import segment_stiffness

PAPER = {  # lower magnet at 20 mT: (twist, bend) [deg]
    "two_segment_unreinforced": {"FE": (161, 10), "experiment": ("145 ± 12", "6 ± 5")},
    "two_segment_reinforced": {"FE": (0, 68), "experiment": ("49 ± 5", "40 ± 7")},
}
FIELD = np.array([0.02, 0.0, 0.0])


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    error = FieldError(0.02, seed=1)
    for name in ("two_segment_unreinforced", "two_segment_reinforced"):
        design = load_design(DESIGNS_DIR / f"{name}.toml")
        s = segment_stiffness(design.segments[0], design.source)
        print(f"{name}: EI = {s.EI:.3e} (EI2 {s.bending[1]:.3e}) N m^2, GJ = {s.GJ:.3e} N m^2 ({s.source})")
        result = static_equilibrium(design, FIELD, error=error)
        lower = result.magnets[-1]
        upper = result.magnets[0]
        print(f"  ours (static, 1 mm links): lower magnet twist {math.degrees(lower.twist):7.1f} deg, "
              f"bend {math.degrees(lower.bend):5.1f} deg; upper twist {math.degrees(upper.twist):6.1f}, "
              f"bend {math.degrees(upper.bend):5.1f}; stable = {result.equilibrium.stable}")
        fe, ex = PAPER[name]["FE"], PAPER[name]["experiment"]
        print(f"  paper FE:         twist {fe[0]} deg, bend {fe[1]} deg")
        print(f"  paper experiment: twist {ex[0]} deg, bend {ex[1]} deg")
        bc, _ = critical_field(design, FIELD, 0.05)
        print("  untwisted branch loses stability at |B| = "
              + ("(stable up to 50 mT)" if bc is None else f"{bc * 1e3:.2f} mT"))
        for h in (2e-3, 0.5e-3):
            r = static_equilibrium(build_chain(dataclasses.replace(design, link_length=h)), FIELD, error=error)
            print(f"  resolution {h * 1e3:.1f} mm links: twist {math.degrees(r.magnets[-1].twist):7.2f} deg, "
                  f"bend {math.degrees(r.magnets[-1].bend):6.2f} deg")
        for seed in (2, 3):
            r = static_equilibrium(design, FIELD, error=FieldError(0.02, seed=seed))
            print(f"  field-error seed {seed}: twist {math.degrees(r.magnets[-1].twist):7.1f} deg, "
                  f"bend {math.degrees(r.magnets[-1].bend):5.1f} deg")
        scenario = SCENARIOS_DIR / f"fig7_{name.removeprefix('two_segment_')}.toml"
        if scenario.exists():
            from tentacle_sim.runs.replay import run_replay
            from tentacle_sim.scenario.reader import load_scenario

            rr = run_replay(load_scenario(scenario))
            print(f"  replay {scenario.name} (dynamic, {rr.real_time_factor:.0f}x real time): lower twist "
                  f"{rr.metrics['magnet_2.twist_deg'][-1]:.1f} deg, bend {rr.metrics['magnet_2.bend_deg'][-1]:.1f} deg")
        print()


if __name__ == "__main__":
    main()

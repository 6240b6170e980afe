"""Print the chain's errors against the closed forms and the hard-magnetic elastica (issue numbers).

    python scripts/core_accuracy.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers import n52_moment, tip_magnet_design  # noqa: E402
from test_core_physics import (EI0, ELASTIC_LENGTH, GJ0, closed_form_angle,  # noqa: E402
                               elastica_tip_angle, rod_tip_bend)

from tentacle_sim.statics.field_response import static_equilibrium  # noqa: E402
from tentacle_sim.chain.builder import build_chain  # noqa: E402


def main() -> None:
    chain = build_chain(tip_magnet_design(), gravity=False)
    print("Tip-magnet cantilever (20 mm, 1 mm links, gravity off) vs theta = m B sin(phi - theta) l / K")
    print(f"{'mode':>6} {'B [mT]':>7} {'phi [deg]':>9} {'closed [deg]':>12} {'chain [deg]':>12} {'rel. error':>11}")
    worst = 0.0
    for mode, stiffness in (("bend", EI0), ("twist", GJ0)):
        for b in (0.005, 0.010, 0.020):
            for phi_deg in (45.0, 90.0, 135.0):
                phi = math.radians(phi_deg)
                if mode == "bend":
                    field = b * np.array([math.cos(phi), 0.0, math.sin(phi)])
                else:
                    field = b * np.array([math.cos(phi), math.sin(phi), 0.0])
                r = static_equilibrium(chain, field)
                got = r.magnets[0].bend if mode == "bend" else abs(r.magnets[0].twist)
                want = closed_form_angle(n52_moment(), b, phi, ELASTIC_LENGTH, stiffness)
                err = abs(got - want) / want
                worst = max(worst, err)
                print(f"{mode:>6} {b * 1e3:7.1f} {phi_deg:9.1f} {math.degrees(want):12.4f} "
                      f"{math.degrees(got):12.4f} {err:11.2e}")
    print(f"worst relative error: {worst:.2e}\n")

    print("Hard-magnetic elastica (Wang et al. 2020), tip angle vs solve_bvp, 0.5 mm links")
    print(f"{'phi [deg]':>9} {'lambda':>7} {'reference [deg]':>15} {'chain [deg]':>12} {'rel. error':>11}")
    worst = 0.0
    for phi_deg in (30.0, 90.0, 150.0):
        for lam in (1.0, 5.0, 10.0):
            ref = elastica_tip_angle(lam, math.radians(phi_deg))
            got = rod_tip_bend(lam, math.radians(phi_deg), 0.5e-3)
            err = abs(got - ref) / ref
            worst = max(worst, err)
            print(f"{phi_deg:9.1f} {lam:7.1f} {math.degrees(ref):15.4f} {math.degrees(got):12.4f} {err:11.2e}")
    print(f"worst relative error: {worst:.2e}\n")

    print("Convergence with link length (phi = 90 deg, lambda = 10)")
    ref = elastica_tip_angle(10.0, math.pi / 2)
    hs = np.array([2e-3, 1e-3, 0.5e-3, 0.25e-3])
    errs = np.array([abs(rod_tip_bend(10.0, math.pi / 2, h) - ref) / ref for h in hs])
    for h, e in zip(hs, errs):
        print(f"  link {h * 1e3:5.2f} mm: relative error {e:.3e}")
    print(f"  observed order: {np.polyfit(np.log(hs), np.log(errs), 1)[0]:.2f} (midpoint lumping: 2)")


if __name__ == "__main__":
    main()

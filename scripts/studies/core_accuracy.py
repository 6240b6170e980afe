"""Print the chain's errors against the closed forms and the hard-magnetic elastica (issue numbers).

    python scripts/studies/core_accuracy.py

The problems and their references are `tentacle_sim.testing.reference`, those of
tests/test_core_physics.py: the tip-magnet cantilever (bend and twist) against theta = m B
sin(phi - theta) l / K, the hard-magnetic elastica against solve_bvp, and the elastica's error
against the link length (observed order).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.statics.field_response import static_equilibrium
from tentacle_sim.testing.reference import (EI0, ELASTIC_LENGTH, GJ0, closed_form_angle, elastica_tip_angle,
                                            n52_moment, rod_tip_bend, tip_couple_field, tip_magnet_design)


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    chain = build_chain(tip_magnet_design(), gravity=False)
    print("Tip-magnet cantilever (20 mm, 1 mm links, gravity off) vs theta = m B sin(phi - theta) l / K")
    print(f"{'mode':>6} {'B [mT]':>7} {'phi [deg]':>9} {'closed [deg]':>12} {'chain [deg]':>12} {'rel. error':>11}")
    worst = 0.0
    for mode, stiffness in (("bend", EI0), ("twist", GJ0)):
        for b in (0.005, 0.010, 0.020):
            for phi_deg in (45.0, 90.0, 135.0):
                phi = math.radians(phi_deg)
                r = static_equilibrium(chain, tip_couple_field(b, phi, mode))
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

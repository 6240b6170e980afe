"""The paper's two-segment numbers with and without the magnet-magnet interaction (docs/magnetics.md).

    python scripts/studies/interaction_table.py

For the unreinforced and the reinforced design at |B| = 20 mT along +x, as in
scripts/studies/paper_two_segment.py (quasi-static ramp, 2 % out-of-plane field error, seed 1, 1 mm links):
each magnet's twist and bend, the field of the lower magnet's partner at its centre, and the field at
which the untwisted branch loses stability. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from tentacle_sim.statics.field_response import critical_field, static_equilibrium
from tentacle_sim.chain.builder import build_chain
from tentacle_sim.design.reader import load_design
from tentacle_sim.magnetics.dipoles import dipole_field
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.shipped import DESIGNS_DIR
from tentacle_sim.design.stiffness import resolve_stiffness

FIELD = np.array([0.02, 0.0, 0.0])


def rows():
    error = FieldError(0.02, seed=1)
    for name in ("two_segment_unreinforced", "two_segment_reinforced"):
        design = resolve_stiffness(load_design(DESIGNS_DIR / f"{name}.toml"))
        for interaction in (False, True):
            d = dataclasses.replace(design, magnet_interaction=interaction)
            result = static_equilibrium(build_chain(d), FIELD, error=error)
            upper, lower = result.magnets[0], result.magnets[-1]
            partner = float(np.linalg.norm(dipole_field(lower.position - upper.position, upper.moment)[0]))
            bc, _ = critical_field(build_chain(d), FIELD, 0.05)
            yield (name.removeprefix("two_segment_"), "on" if interaction else "off",
                   math.degrees(lower.twist), math.degrees(lower.bend), math.degrees(upper.twist),
                   math.degrees(upper.bend), partner * 1e3, None if bc is None else bc * 1e3, result.equilibrium.stable)


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    print("| design | interaction | lower twist [deg] | lower bend [deg] | upper twist [deg] | upper bend [deg] "
          "| upper magnet's field at the lower [mT] | critical field [mT] | stable |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, on, lt, lb, ut, ub, partner, bc, stable in rows():
        crit = "> 50" if bc is None else f"{bc:.3f}"
        print(f"| {name} | {on} | {lt:.2f} | {lb:.2f} | {ut:.2f} | {ub:.2f} | {partner:.3f} | {crit} | {stable} |")


if __name__ == "__main__":
    main()

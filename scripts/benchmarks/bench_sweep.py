"""Time the paper's field sweep: -20 ... +20 mT in 1 mT steps (41 equilibria), two-segment tentacle.

The paper's COMSOL sweep took 40 minutes on 16 cores. Run:

    python scripts/benchmarks/bench_sweep.py [DESIGN]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tentacle_sim.statics.field_response import field_sweep
from tentacle_sim.chain.builder import build_chain
from tentacle_sim.design.reader import load_design
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.shipped import DEFAULT_DESIGN


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("design", nargs="?", default=str(DEFAULT_DESIGN), help="design file (default: %(default)s)")
    design = load_design(parser.parse_args().design)
    mags = np.linspace(-0.02, 0.02, 41)
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        chain = build_chain(design)
        results = field_sweep(chain, [1.0, 0.0, 0.0], mags, error=FieldError(0.02, seed=1))
        times.append(time.perf_counter() - t0)
    assert len(results) == 41 and all(r.equilibrium.stable for r in results)
    print(f"{design.name}: {chain.stiffness.size} hinge dofs, 41 equilibria (+20 ramp steps), build included")
    print(f"  best of 5: {min(times):.3f} s, median {np.median(times):.3f} s "
          f"(paper's COMSOL: 2400 s on 16 cores -> {2400 / min(times):.0f}x)")


if __name__ == "__main__":
    main()

"""Sparse solver of the helix homogenization: MKL PARDISO against SuperLU, one core, one run.

Solves the same periodic cell (N = 2, E_f = 1 GPa, d = 200 um, 7 radial elements; 70 deg by default)
with both solvers and prints their factorize-and-solve times, the ratio, and the largest
difference of the 4x4 section stiffness matrices (relative to its largest entry).

Run: OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 python scripts/benchmarks/bench_homogenization_solver.py [--angle-deg 70]
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from tentacle_sim.homogenization.section import homogenize_design, make_design  # noqa: E402
from tentacle_sim.materials import ELASTOMERS  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--angle-deg", type=float, default=70.0)
    ap.add_argument("--mesh", default="5",
                    help="mesh level name or radial element count (default 5: ~38k unknowns at 70 deg, "
                         "within what the package sends to SuperLU, homogenization.cell.SUPERLU_MAX_UNKNOWNS; "
                         "the README's 13-14x was measured at level 7, ~50k)")
    args = ap.parse_args()
    mesh = int(args.mesh) if args.mesh.isdigit() else args.mesh
    design = make_design(ELASTOMERS["ecoflex-00-30"], helices=2, angle=math.radians(args.angle_deg),
                         fiber_diameter=200e-6, fiber_modulus=1e9)
    runs = {}
    for solver in ("pardiso", "superlu"):
        res = homogenize_design(design, mesh=mesh, solver=solver)
        runs[solver] = res
        print(f"{res.mesh['solver']:<28} unknowns {res.mesh['n_dofs']:>7}  factorize+solve "
              f"{res.mesh['timings_s']['factorize_and_solve']:7.2f} s", flush=True)
    a, b = runs["pardiso"], runs["superlu"]
    ratio = b.mesh["timings_s"]["factorize_and_solve"] / a.mesh["timings_s"]["factorize_and_solve"]
    ka, kb = np.array(a.stiffness_matrix), np.array(b.stiffness_matrix)
    diff = np.abs(ka - kb).max() / np.abs(kb).max()
    print(f"SuperLU / PARDISO time ratio: {ratio:.1f}; max stiffness difference {diff:.1e} "
          f"(relative)")


if __name__ == "__main__":
    main()

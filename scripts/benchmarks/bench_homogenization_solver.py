"""Sparse solvers of the helix homogenization: MKL PARDISO, layered CG and SuperLU, one core, one run.

Solves the same periodic cell (N = 2, E_f = 1 GPa, d = 200 um; 70 deg by default) with each solver
(PARDISO only where pypardiso is installed) and prints their solve times, the ratios to the
fastest, and the largest difference of the 4x4 section stiffness matrices from the first solver's
(relative to its largest entry).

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
from tentacle_sim.homogenization.solver import has_pardiso  # noqa: E402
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
    solvers = (["pardiso"] if has_pardiso() else []) + ["layered", "superlu"]
    runs = {}
    for solver in solvers:
        res = homogenize_design(design, mesh=mesh, solver=solver)
        runs[solver] = res
        print(f"{res.mesh['solver']:<28} unknowns {res.mesh['n_dofs']:>7}  solve "
              f"{res.mesh['timings_s']['factorize_and_solve']:7.2f} s", flush=True)
    times = {s: r.mesh["timings_s"]["factorize_and_solve"] for s, r in runs.items()}
    fastest = min(times, key=times.get)
    first = np.array(runs[solvers[0]].stiffness_matrix)
    for solver, res in runs.items():
        diff = np.abs(np.array(res.stiffness_matrix) - first).max() / np.abs(first).max()
        print(f"{solver:<8} time / {fastest}: {times[solver] / times[fastest]:5.1f}; "
              f"stiffness difference from {solvers[0]}: {diff:.1e} (relative)")


if __name__ == "__main__":
    main()

"""Why the planned FTL error of the bronchial catheter jumps once its tip enters a joint's fillet.

For one route of the shipped bronchial tree (placed as ``anatomy_baselines.py`` places it), prints

1. the route's fillets (where its curvature jumps from 0 to 1/R and back), and for each the
   closed-form moment bound: in a homogeneous field the internal bending moment at arc sigma is
   M = B x S(sigma) (+ the weight's moment), S the summed dipole moment distal of sigma, so M is
   continuous, zero at the free tip, and changes along the body at most |B| m' per metre
   (m' = Br A / mu0, the moment per length). The fillet needs M = EI / R: the body cannot hold it
   within ``ramp = EI / (R |B| m')`` of its tip, nor switch it on or off over less than that;
   over a straight stretch of one uniformly magnetized segment M is affine in sigma, so it cannot
   be zero proximal of a fillet and EI / R on it;
2. for each insertion asked (default the plan's steps 6 and 7, 40 and 46.7 mm), the best FTL error
   one insertion step can reach on its own: the field alone, from several starting fields (a local
   minimum shows as a spread), and the field with the magnetization directions co-designed for
   that one step (no other step to compromise with). ``--b-max``, ``--segments`` and
   ``--no-gravity`` show whether field strength, magnetization freedom or the weight matter.

Run: python scripts/studies/bronchial_ftl_limit.py [--route B1111] [--insertions 0.04 0.0467]
     [--b-max 0.02] [--segments 4|8] [--starts 3] [--no-gravity]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anatomy_baselines as study  # noqa: E402  (shares its placement and routes)
from bronchial_planned_error import _split  # noqa: E402

from tentacle_sim.anatomy.reader import load_lumen  # noqa: E402
from tentacle_sim.chain.builder import build_chain  # noqa: E402
from tentacle_sim.constants import MU0  # noqa: E402
from tentacle_sim.design.reader import load_design  # noqa: E402
from tentacle_sim.planning.magnetization import (  # noqa: E402
    DirectionParameters,
    magnetization_groups,
)
from tentacle_sim.planning.planner import Planner, PlanSettings  # noqa: E402
from tentacle_sim.planning.steps import follow  # noqa: E402

CURVED = 1.0
"""A route stretch bending more than this [1/m] (radius under 1 m) is part of a fillet."""


def fillets(points: np.ndarray, arc: np.ndarray) -> list[tuple[float, float, float, float]]:
    """(start [m], end [m], radius [m], turn [rad]) of each curved stretch of a sampled route."""
    t = np.diff(points, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", t[:-1], t[1:]), -1.0, 1.0))
    kappa = turn / np.diff(arc)[:-1]
    out, i = [], 0
    while i < kappa.size:
        if kappa[i] > CURVED:
            j = i
            while j < kappa.size and kappa[j] > CURVED:
                j += 1
            out.append((arc[i + 1], arc[j], 1.0 / float(np.median(kappa[i:j])), float(turn[i:j].sum())))
            i = j
        else:
            i += 1
    return out


def best_single_step(design, path, insertion: float, b_max: float, starts: int, gravity: bool, seed: int = 0):
    """[(start field, field-only max error, with magnetization max error, its |B|)] at one insertion [m]."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(starts):
        b0 = np.zeros(3)
        if k:
            v = rng.normal(size=3)
            b0 = v / np.linalg.norm(v) * b_max * rng.uniform(0.3, 1.0)
        planner = Planner(build_chain(design, gravity=gravity, insertion=True), path,
                          PlanSettings(b_max=b_max, magnetization_iterations=60))
        planner.dep.set_insertion(insertion)
        q = planner.dep.solve(b0, np.zeros(planner.dep.n_hinges)).q
        field, _ = planner.optimize_step(b0, [q], None, 1.0)
        alone = follow(planner.dep, path, [insertion], [field])[0]
        params = DirectionParameters(magnetization_groups(planner.design))
        _, fields = planner.refine_with_magnetization([insertion], [field], params)
        joint = follow(planner.dep, path, [insertion], fields)[0]
        rows.append((b0, alone.ftl_error_max, joint.ftl_error_max, float(np.linalg.norm(fields[0]))))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--route", default="B1111", help="destination branch (default B1111)")
    ap.add_argument("--insertions", nargs="+", type=float, default=[0.04, 0.08 * 7 / 12],
                    help="insertions to solve one step at [m] (default 0.04 0.0467: the 12-step plan's steps 6, 7)")
    ap.add_argument("--b-max", type=float, default=0.02, help="field limit [T] (default 0.02)")
    ap.add_argument("--segments", type=int, default=4, help="magnetized segments (a multiple of 4, default 4)")
    ap.add_argument("--starts", type=int, default=3, help="starting fields per insertion (default 3)")
    ap.add_argument("--no-gravity", action="store_true", help="plan without the catheter's weight")
    args = ap.parse_args(argv)
    if not 0 < args.b_max <= 1.0 or args.starts < 1:
        ap.error(f"--b-max in (0, 1] T and --starts >= 1 expected, found {args.b_max} and {args.starts}")
    lumen = load_lumen(study.LUMEN)
    design = _split(load_design(study.DESIGN), args.segments)
    placed = study._placed(lumen, design, args.route, 1e-3)
    r, path = study._route_path(lumen, placed, args.route, 1e-3)
    seg = design.segments[-1]
    ei = seg.stiffness.EI
    area = np.pi * (seg.diameter / 2) ** 2
    m_per_length = seg.magnetization.remanence / MU0 * area  # [A m]
    weight = 9.81 * seg.elastomer.density * area  # [N/m]
    print(f"route {args.route} ({' > '.join(r.branches)}), {r.length * 1e3:.1f} mm; EI = {ei:.3g} N m^2, "
          f"m' = {m_per_length:.3g} A m, weight {weight:.3g} N/m, |B| <= {args.b_max * 1e3:g} mT")
    print("| fillet on the route [mm] | radius [mm] | turn [deg] | moment EI/R [N m] | ramp EI/(R |B| m') [mm] |")
    print("|---|---|---|---|---|")
    for start, end, radius, turn in fillets(r.points, r.arc):
        print(f"| {start * 1e3:.1f}-{end * 1e3:.1f} | {radius * 1e3:.2f} | {np.degrees(turn):.1f} | "
              f"{ei / radius:.3g} | {ei / (radius * args.b_max * m_per_length) * 1e3:.1f} |")
    print(f"\nbest single step, {args.segments} segments, |B| <= {args.b_max * 1e3:g} mT, "
          f"gravity {'off' if args.no_gravity else 'on'}:")
    print("| insertion [mm] | field only: max error over starts [mm] | + magnetization for this step [mm] | its |B| [mT] |")
    print("|---|---|---|---|")
    for s in args.insertions:
        rows = best_single_step(placed, path, s, args.b_max, args.starts, not args.no_gravity)
        alone = [row[1] * 1e3 for row in rows]
        best = min(rows, key=lambda row: row[2])
        print(f"| {s * 1e3:.1f} | {min(alone):.2f}-{max(alone):.2f} | {best[2] * 1e3:.2f} | {best[3] * 1e3:.1f} |",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

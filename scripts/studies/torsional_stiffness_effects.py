"""Per-effect table of the reinforced prototype's section stiffness (issue 12).

    python scripts/studies/torsional_stiffness_effects.py [--full] [--cache-dir DIR]

For each effect taken separately on top of the baseline (truss fibres, nested hands: the model of
METHOD_VERSION 2, at today's default mesh): GJ/GJ0 and EI/EI0 of the prototype section (PLA,
d = 400 um, 85 deg, N = 2) and the lower magnet's twist and bend of the shipped two-segment design
at |B| = 20 mT (static, 2 % out-of-plane field error with seed 1, as scripts/studies/paper_two_segment.py),
with the section stiffness of both segments replaced by the row's:

* mesh limit: Richardson extrapolation from levels 8, 12, 16 (``--full``; truss and beam);
* beam fibres: ``fiber_model = "beam"`` (fibre shear, torsion and bending, section rotating with
  the elastomer ring around it): the shipped default since METHOD_VERSION 3;
* finite strain: upper bound on the secant stiffness at the twist reached (100 deg over one
  20 mm segment) and the bend (24 deg over 20 mm), from the Yeoh energy of the linear solution
  (``homogenization.finite_strain``);
* as built: each hand at 85 deg at its own centreline instead of a shared pitch (first order:
  the slope of the cell's stiffness with the angle times the mean of the two hands' changes);
* hands coincident: both hands on one cylinder (crossings merged), a bracket on how much the
  nested hands' crossing geometry matters.

Homogenizations come from the cache: the shipped ``models/stiffness`` is read (never written);
new entries go to ``--cache-dir`` (default ``$TENTACLE_SIM_STIFFNESS_CACHE``, else a folder in
the system's temporary directory). Cost on one idle core: about 10 min without ``--full``, about
35 min with it (levels 16 dominate); a warm cache prints in seconds.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from tentacle_sim.homogenization import cached_homogenize, make_design  # noqa: E402
from tentacle_sim.homogenization.cache import DEFAULT_CACHE_DIR, load_cached  # noqa: E402
from tentacle_sim.materials import ELASTOMERS  # noqa: E402

ECO = ELASTOMERS["ecoflex-00-30"]
PROTOTYPE = dict(helices=2, angle=math.radians(85), fiber_diameter=400e-6, fiber="PLA")
FIELD = np.array([0.02, 0.0, 0.0])
TWIST_RATE = math.radians(100.0) / 0.020  # [rad/m]: the twist reached, over one segment
CURVATURE = math.radians(24.0) / 0.020  # [1/m]: the bend reached, over one segment
LEVELS = (8, 12, 16)


def homogenized(cache_dir: Path, mesh="default", **changes):
    """The prototype's HomogenizationResult with ``changes``: shipped cache, else ``cache_dir``."""
    kw = {**PROTOTYPE, **changes}
    hit = load_cached(make_design(ECO, **kw), mesh, DEFAULT_CACHE_DIR)
    return hit if hit is not None else cached_homogenize(ECO, mesh=mesh, cache_dir=cache_dir, **kw)


def richardson(h, q):
    """Order p and limit from three levels (h decreasing), as homogenization_convergence.py."""
    from homogenization_convergence import observed_rate  # its neighbour in scripts/studies/ (sys.path[0])

    return observed_rate(h, q)


def two_segment(EI1: float, GJ: float, EI2: float) -> tuple[float, float]:
    """Lower magnet's (twist, bend) [deg] at 20 mT with both segments' stiffness replaced."""
    from tentacle_sim.statics.field_response import static_equilibrium
    from tentacle_sim.design.model import Stiffness
    from tentacle_sim.design.reader import load_design
    from tentacle_sim.magnetics.sources import FieldError
    from tentacle_sim.shipped import DESIGNS_DIR

    design = load_design(DESIGNS_DIR / "two_segment_reinforced.toml")
    segs = tuple(dataclasses.replace(s, stiffness=Stiffness(EI1, GJ, EI2, "effects table"))
                 for s in design.segments)
    result = static_equilibrium(dataclasses.replace(design, segments=segs), FIELD,
                                error=FieldError(0.02, seed=1))
    lower = result.magnets[-1]
    return math.degrees(lower.twist), math.degrees(lower.bend)


def finite_strain_bounds(cache_dir: Path, fiber_model: str) -> tuple[float, float]:
    """Upper bounds on secant/linear GJ (at +-TWIST_RATE, the larger) and EI (at CURVATURE)
    on the default mesh."""
    from tentacle_sim.homogenization.fe import solve_cell
    from tentacle_sim.homogenization.finite_strain import secant_check
    from tentacle_sim.homogenization.cell import mesh_for
    from tentacle_sim.homogenization.cell import helix_fibers

    design = make_design(ECO, fiber_model=fiber_model, **PROTOTYPE)
    cell, seg = mesh_for(design, "default")
    sol = solve_cell(cell, design.shear_modulus, design.bulk_modulus,
                     helix_fibers(design, seg)[1], keep_fields=True)
    mu, kappa = design.shear_modulus, design.bulk_modulus
    gj = max(secant_check(cell, sol, ECO.yeoh, mu, kappa, [0, 0, 0, t]).secant_ratio
             for t in (TWIST_RATE, -TWIST_RATE))
    ei = max(secant_check(cell, sol, ECO.yeoh, mu, kappa, v).secant_ratio
             for v in ([0, CURVATURE, 0, 0], [0, 0, CURVATURE, 0]))
    return gj, ei


def rows(cache_dir: Path, full: bool):
    """(label, EI1, EI2, GJ, EI0, GJ0, note) of every row."""
    base = homogenized(cache_dir, fiber_model="truss")
    beam = homogenized(cache_dir, fiber_model="beam")
    out = [("baseline: truss, nested, default mesh", base, 1.0, 1.0,
            "the METHOD_VERSION 2 model")]
    beam_limit = None
    if full:
        for label, model in (("mesh limit (truss)", "truss"), ("beam fibres, mesh limit", "beam")):
            res = [homogenized(cache_dir, mesh=n, fiber_model=model) for n in LEVELS]
            h = 1.0 / np.array(LEVELS, float)
            p_gj, gj = richardson(h, [r.GJ for r in res])
            p_ei, ei = richardson(h, [r.EI for r in res])
            ref = base if model == "truss" else beam
            out.append((label, ref, ei / ref.EI, gj / ref.GJ,
                        f"levels {LEVELS}: order GJ {p_gj:.2f}, EI {p_ei:.2f}"))
        beam_limit = out[-1]
    out.append(("beam fibres (default mesh)", beam, 1.0, 1.0,
                'fiber_model = "beam": the shipped default'))
    gj_t, ei_t = finite_strain_bounds(cache_dir, "truss")
    out.append(("finite strain, upper bound (truss)", base, ei_t, gj_t,
                f"secant at {math.degrees(TWIST_RATE * 0.02):.0f} deg / 20 mm twist, "
                f"{math.degrees(CURVATURE * 0.02):.0f} deg / 20 mm bend"))
    gj_b, ei_b = finite_strain_bounds(cache_dir, "beam")
    out.append(("finite strain, estimate (beam)", beam, ei_b, gj_b,
                "beam rows linear: an estimate, not a bound"))
    if beam_limit is not None:
        out.append(("beam fibres, mesh limit, finite strain (combined)", beam,
                    beam_limit[2] * ei_b, beam_limit[3] * gj_b, "product of the two rows' factors"))
    lo = homogenized(cache_dir, angle=math.radians(84.5), fiber_model="truss")
    hi = homogenized(cache_dir, angle=math.radians(85.5), fiber_model="truss")
    mid = base
    design = make_design(ECO, **PROTOTYPE)
    shift = np.mean([math.radians(85) - a for a in design.hand_angles()])  # [rad]
    dgj = (hi.GJ - lo.GJ) / math.radians(1.0) * shift / mid.GJ
    dei = (hi.EI - lo.EI) / math.radians(1.0) * shift / mid.EI
    hands = ", ".join(f"{math.degrees(a):.2f}" for a in design.hand_angles())
    out.append(("as built: 85 deg per hand", base, 1.0 + dei, 1.0 + dgj,
                f"hands now at {hands} deg; mean change {math.degrees(shift):+.3f} deg"))
    out.append(("hands coincident (on R = 2.25 mm)",
                homogenized(cache_dir, layout="coincident", fiber_model="truss"), 1.0, 1.0,
                "crossings merged"))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="add the mesh limits (levels 8, 12, 16)")
    ap.add_argument("--cache-dir", type=Path, default=None)
    args = ap.parse_args()
    cache_dir = args.cache_dir or Path(os.environ.get("TENTACLE_SIM_STIFFNESS_CACHE") or
                                       Path(tempfile.gettempdir()) / "tentacle_sim_stiffness")
    print("| effect (alone, on the baseline) | GJ/GJ0 | EI/EI0 | twist at 20 mT | "
          "bend at 20 mT | note |")
    print("|---|---|---|---|---|---|")
    for label, res, f_ei, f_gj, note in rows(cache_dir, args.full):
        EI1, EI2, GJ = res.EI1 * f_ei, res.EI2 * f_ei, res.GJ * f_gj
        twist, bend = two_segment(EI1, GJ, EI2)
        print(f"| {label} | {GJ / res.GJ0:.3f} | {0.5 * (EI1 + EI2) / res.EI0:.3f} | "
              f"{twist:.1f} deg | {bend:.1f} deg | {note} |", flush=True)
    print("paper, experiment: twist 49 ± 5 deg, bend 40 ± 7 deg (unreinforced 145 ± 12, 6 ± 5)")
    steepness(cache_dir)


def steepness(cache_dir: Path) -> None:
    """How the twist and bend at 20 mT respond to GJ alone, at the default section's EI."""
    base = homogenized(cache_dir)
    print(f"\nresponse to GJ alone (EI/EI0 = {base.EI / base.EI0:.3f}, the default's):")
    print("| GJ/GJ0 | twist at 20 mT | bend at 20 mT |")
    print("|---|---|---|")
    for ratio in (1.8, 1.9, 2.0, 2.1, 2.2, 2.25, 2.3):
        twist, bend = two_segment(base.EI1, ratio * base.GJ0, base.EI2)
        print(f"| {ratio:.2f} | {twist:.1f} deg | {bend:.1f} deg |")


if __name__ == "__main__":
    main()

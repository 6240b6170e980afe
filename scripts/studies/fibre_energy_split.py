"""Where the energy of a unit twist (and bend) of the prototype cell goes: elastomer, and the
fibres' axial, shear, torsion and bending rows, for truss fibres, beam fibres, and beams with
either their bending/torsion or their shear stiffness switched off (x 1e-6).

    OMP_NUM_THREADS=1 python scripts/studies/fibre_energy_split.py [--mesh coarse]

Each energy is given as a share of GJ0 (twist) or EI0 (bend): they add up to GJ/GJ0 (EI1/EI0).
Coarse mesh: ~1 min; default: ~5 min.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from tentacle_sim.homogenization import fe, make_design  # noqa: E402
from tentacle_sim.homogenization.cell import mesh_for  # noqa: E402
from tentacle_sim.homogenization.cell import helix_fibers  # noqa: E402
from tentacle_sim.materials import ELASTOMERS  # noqa: E402

ECO = ELASTOMERS["ecoflex-00-30"]
ROWS = ("shear", "shear", "torsion", "bending", "bending")


def energy_split(cell, fibers, mu, kappa, refs):
    """{load: (K_jj / ref, {part: energy share})} for unit twist and unit curvature about x."""
    sol = fe.solve_cell(cell, mu, kappa, fibers, keep_fields=True)
    f = sol.fields
    out = {}
    nw = f["P"].shape[1]
    for j, load in ((3, "twist"), (1, "bend")):
        E = np.zeros(4)
        E[j] = 1.0
        w = f["P"] @ f["Y"][:nw, j]
        u = f["M"] @ E + w
        parts = {"elastomer": 0.5 * u @ (f["K"] @ u)}
        offset = nw
        for c in f["couplings"]:
            x = c.Bw @ w + c.BE @ E
            if c.n_slip:
                x = x + c.Bs @ f["Y"][offset:offset + c.n_slip, j]
            offset += c.n_slip
            e = 0.5 * c.stiffness * x * x
            parts["axial"] = parts.get("axial", 0.0) + e[:c.n_members].sum()
            for r, name in enumerate(ROWS):
                if e.size > c.n_members:
                    parts[name] = parts.get(name, 0.0) + e[c.n_members:][r::5].sum()
        scale = 2.0 / (cell.length * refs[load])
        out[load] = (sol.stiffness[j, j] / refs[load], {k: v * scale for k, v in parts.items()})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default="coarse")
    args = ap.parse_args()
    mesh = int(args.mesh) if args.mesh.isdigit() else args.mesh
    design = make_design(ECO, helices=2, angle=math.radians(85), fiber_diameter=4e-4,
                         fiber="PLA", fiber_model="beam")
    cell, seg = mesh_for(design, mesh)
    beams = helix_fibers(design, seg)[1]
    r = design.diameter / 2
    refs = {"twist": design.shear_modulus * math.pi * r**4 / 2,
            "bend": design.youngs_modulus * math.pi * r**4 / 4}
    variants = {
        "truss": [dataclasses.replace(b, bending_stiffness=0.0, torsional_stiffness=0.0,
                                      shear_stiffness=0.0) for b in beams],
        "beam": beams,
        "beam, bending and torsion x 1e-6": [dataclasses.replace(
            b, bending_stiffness=1e-6 * b.bending_stiffness,
            torsional_stiffness=1e-6 * b.torsional_stiffness) for b in beams],
        "beam, shear x 1e-6": [dataclasses.replace(b, shear_stiffness=1e-6 * b.shear_stiffness)
                               for b in beams],
    }
    for name, fibers in variants.items():
        for load, (ratio, parts) in energy_split(cell, fibers, design.shear_modulus,
                                                 design.bulk_modulus, refs).items():
            shares = ", ".join(f"{k} {v:.4f}" for k, v in parts.items())
            print(f"{name:34s} {load}: K/K0 = {ratio:.4f} = {shares}", flush=True)


if __name__ == "__main__":
    main()

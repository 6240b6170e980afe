"""Mesh convergence, cost and headline numbers of the helix homogenization (FE).

Prints, for the paper's prototype (PLA, d = 400 um, theta_H = 85 deg, N = 2) and optimum
(d = 130 um): EI/EI0, GJ/GJ0, EA/EA0 at three or more mesh levels, the observed convergence rate
(Richardson, from the three finest levels), runtime per design on one core, the cached lookup
time, the Voigt (iso-strain) estimate vs FE, and an estimate of the fibre's own bending stiffness
left out of a truss model.

Levels are the named ones (``coarse`` 4, ``default`` 12, ``fine`` 14, ``finer`` 16, ``finest`` 20
radial elements across the fibre ring) or plain integers; h is the radial element size.

Run: OMP_NUM_THREADS=1 python scripts/studies/homogenization_convergence.py
         [--levels coarse 8 default finer] [--fiber-model beam|truss] [--layout nested|coincident]
         [--design prototype] [--cache-dir DIR]

With ``--cache-dir`` each level's result is read from (or written to) that cache, so a rerun
prints at once (level 16 of the prototype takes about 5 min and 14 GB).
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from tentacle_sim.homogenization import (  # noqa: E402
    cached_homogenize,
    homogenize,
    make_design,
    voigt_estimate,
)
from tentacle_sim.homogenization.mesh import INNER_FRACTION, MESH_LEVELS  # noqa: E402
from tentacle_sim.homogenization.section import DEFAULT_FIBER_MODEL  # noqa: E402
from tentacle_sim.materials import ELASTOMERS  # noqa: E402

ECO = ELASTOMERS["ecoflex-00-30"]
DESIGNS = {
    "prototype (PLA 400 um, 85 deg, N=2)": dict(helices=2, angle=math.radians(85),
                                                fiber_diameter=400e-6, fiber="PLA"),
    "optimum (PLA 130 um, 85 deg, N=2)": dict(helices=2, angle=math.radians(85),
                                              fiber_diameter=130e-6, fiber="PLA"),
}


def observed_rate(h, q):
    """Richardson: order p and extrapolated value from three levels (h decreasing)."""
    h = np.asarray(h, float)
    q = np.asarray(q, float)

    def f(p):
        return (q[0] - q[1]) / (h[0] ** p - h[1] ** p) - (q[1] - q[2]) / (h[1] ** p - h[2] ** p)

    ps = np.linspace(0.05, 8, 800)
    vals = np.array([f(p) for p in ps])
    sign = np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
    if sign.size == 0:
        return float("nan"), float("nan")
    p = ps[sign[0]]
    c = (q[1] - q[2]) / (h[1] ** p - h[2] ** p)
    return float(p), float(q[2] - c * h[2] ** p)


def fibre_bending_estimate(design):
    """The fibre's own bending/torsion stiffness that a truss model leaves out (coil spring).

    A wire of bending stiffness B = E_f pi d^4/64 and torsional stiffness C = G_f pi d^4/32
    (nu_f = 0.4) wound at theta_H from the rod axis, with wire length 1/cos(theta) per rod length.
    Rod bending M: the wire at phase phi carries bending M cos(phi) and torsion M sin(phi)
    (projection onto the near-hoop wire), so per rod length 1/EI_w = (1/B + 1/C)/(2 cos theta),
    EI_w = 2 cos(theta) B C / (B + C). Rod torque T: wire bending T sin(theta), torsion
    T cos(theta): GJ_w = cos(theta) / (sin^2/B + cos^2/C). Both per wire; times N. This is the
    free coil's (minimum-energy) value: the order of what a beam-element fibre would add.

    Returns:
        (dEI [N m^2], dGJ [N m^2], B [N m^2]).
    """
    d, ef, th, n = design.fiber_diameter, design.fiber_modulus, design.angle, design.helices
    nu_f = 0.4
    B = ef * math.pi * d**4 / 64
    C = ef / (2 * (1 + nu_f)) * math.pi * d**4 / 32
    c, s = math.cos(th), math.sin(th)
    d_ei = n * 2 * c * B * C / (B + C)
    d_gj = n * c / (s * s / B + c * c / C)
    return d_ei, d_gj, B


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", nargs="+", default=["coarse", "7", "default"],
                    help=f"named levels {list(MESH_LEVELS)} or integers (radial elements)")
    ap.add_argument("--layout", default="nested", choices=["nested", "coincident"])
    ap.add_argument("--fiber-model", default=DEFAULT_FIBER_MODEL, choices=["beam", "truss"])
    ap.add_argument("--cache-dir", default=None,
                    help="read and write each level's result in this stiffness cache")
    ap.add_argument("--design", nargs="+", default=["prototype", "optimum"],
                    choices=["prototype", "optimum"])
    args = ap.parse_args()
    levels = [int(x) if x.isdigit() else x for x in args.levels]
    for lvl in levels:
        if not (lvl in MESH_LEVELS or (isinstance(lvl, int) and lvl >= 2)):
            ap.error(f"--levels: {lvl!r} is neither a level name nor an integer >= 2")
    r = 3e-3
    for name, kw in DESIGNS.items():
        if name.split()[0] not in args.design:
            continue
        kw = {**kw, "layout": args.layout, "fiber_model": args.fiber_model}
        print(f"\n== {name}, {args.layout} hands, {args.fiber_model} fibres")
        print(f"{'level':<8} {'n_r':>4} {'n_c':>4} {'n_z':>4} {'h [mm]':>7} {'elements':>8} "
              f"{'unknowns':>8} {'EI1/EI0':>8} {'EI2/EI0':>8} {'GJ/GJ0':>8} {'EA/EA0':>8} "
              f"{'time [s]':>8}")
        rows = []
        for lvl in levels:
            t0 = time.perf_counter()
            if args.cache_dir:
                res = cached_homogenize(ECO, mesh=lvl, cache_dir=args.cache_dir, **kw)
            else:
                res = homogenize(ECO, mesh=lvl, **kw)
            dt = res.runtime_s if res.from_cache else time.perf_counter() - t0
            m = res.mesh
            h = r * (1 - INNER_FRACTION) / m["n_r"]
            rows.append((h, res))
            print(f"{str(lvl):<8} {m['n_r']:>4} {m['n_c']:>4} {m['n_z']:>4} {h * 1e3:>7.3f} "
                  f"{res.mesh['n_elements']:>8} "
                  f"{res.mesh['n_dofs']:>8} {res.EI1 / res.EI0:>8.4f} {res.EI2 / res.EI0:>8.4f} "
                  f"{res.GJ / res.GJ0:>8.4f} {res.EA / res.EA0:>8.4f} {dt:>8.2f}", flush=True)
        if len(rows) >= 3:
            hs = np.array([h for h, _ in rows])
            for q in ("EI1", "EI2", "GJ", "EA"):
                vals = np.array([getattr(res, q) / getattr(res, q[:2] + "0") for _, res in rows])
                fin = vals[-1]
                err = np.abs(vals[:-1] - fin)
                rate = np.polyfit(np.log(hs[:-1]), np.log(np.maximum(err, 1e-300)), 1)[0]
                p, ext = observed_rate(hs[-3:], vals[-3:])
                dflt = [v for (h, res), v in zip(rows, vals) if res.mesh["level"] == "default"]
                msg = (f"  {q}: rate vs finest (polyfit log h, log err) = {rate:.2f}; Richardson "
                       f"order {p:.2f}, limit {ext:.4f}" if math.isfinite(p) else
                       f"  {q}: rate vs finest (polyfit log h, log err) = {rate:.2f}; Richardson: "
                       f"no order in (0.05, 8) (log-like or non-monotone)")
                if dflt:
                    msg += f"; default vs finest {100 * (dflt[0] / fin - 1):+.2f} %"
                print(msg)
        design = make_design(ECO, **kw)
        v = voigt_estimate(design)
        default = next((res for _, res in rows if res.mesh["level"] == "default"), rows[-1][1])
        print(f"  Voigt (iso-strain) estimate: EI/EI0 = {v.EI / v.EI0:.1f}, GJ/GJ0 = "
              f"{v.GJ / v.GJ0:.1f}; fibre contribution over FE's: bending "
              f"{(v.EI - v.EI0) / max(default.EI - default.EI0, 1e-30):.0f}x, torsion "
              f"{(v.GJ - v.GJ0) / max(default.GJ - default.GJ0, 1e-30):.0f}x")
        if args.fiber_model == "truss":
            d_ei, d_gj, B = fibre_bending_estimate(design)
            print(f"  fibre's own bending stiffness E_f*pi*d^4/64 = {B:.3g} N m^2 per fibre; wound "
                  f"as a free coil the N fibres would add ~{d_ei:.3g} N m^2 to EI "
                  f"({100 * d_ei / default.EI:.2f} % of the FE EI) and ~{d_gj:.3g} N m^2 to GJ "
                  f"({100 * d_gj / default.GJ:.2f} % of the FE GJ): left out of the truss model")
    # cost of a cached lookup
    with tempfile.TemporaryDirectory() as tmp:
        kw = DESIGNS["prototype (PLA 400 um, 85 deg, N=2)"]
        cached_homogenize(ECO, mesh="coarse", cache_dir=tmp, **kw)
        t0 = time.perf_counter()
        hit = cached_homogenize(ECO, mesh="coarse", cache_dir=tmp, **kw)
        print(f"\ncached lookup: {1e3 * (time.perf_counter() - t0):.2f} ms (from_cache="
              f"{hit.from_cache})")


if __name__ == "__main__":
    main()

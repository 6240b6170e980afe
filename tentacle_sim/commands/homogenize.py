"""`tentacle-sim homogenize`: section stiffness of a helix-reinforced tentacle (offline FE, cached).

Prints EI (both axes), GJ, EA, the unreinforced EI0, GJ0 and the ratios, in SI units; ``--json``
prints one JSON object instead (SI units; the fibre angle as ``inputs.angle_deg`` [deg], as the
command line takes it). A known design is read from the cache (milliseconds; see homogenization/cache.py).
"""

from __future__ import annotations

import argparse
import math
import sys

__all__ = ["register", "run"]

_KEYS = {
    "helices": "--helices", "angle": "--angle-deg", "fiber_diameter": "--fiber-diameter",
    "fiber_modulus": "--fiber-modulus", "fiber": "--fiber", "helix_radius": "--helix-radius",
    "diameter": "--diameter", "mesh": "--mesh", "elastomer": "--elastomer",
    "ring_spacing": "--ring-spacing", "layout": "--layout", "fiber_model": "--fiber-model",
    "cache_dir": "--cache-dir", "solver": "--solver",
}


def register(subparsers) -> None:
    """Add the ``homogenize`` subcommand."""
    p = subparsers.add_parser(
        "homogenize",
        help="section stiffness EI, GJ, EA of a helix-reinforced section (3D FE, cached)",
        description="Homogenize a fibre-reinforced elastomer section by a periodic-cell 3D FE "
                    "model (fibres as bonded beams, or trusses). SI units; angles in degrees.")
    p.add_argument("--helices", type=int, default=0, metavar="N",
                   help="number of helices N (even: N/2 right-, N/2 left-handed; 0 = none)")
    p.add_argument("--angle-deg", type=float, default=None, metavar="A",
                   help="fibre angle theta_H from the long axis [deg], 0 < A <= 90 (90 = rings)")
    p.add_argument("--fiber-modulus", type=float, default=None, metavar="E",
                   help="fibre Young's modulus E_f [Pa]")
    p.add_argument("--fiber-diameter", type=float, default=None, metavar="D",
                   help="fibre diameter d [m]")
    p.add_argument("--fiber", default=None, metavar="NAME",
                   help="named fibre material: " + ", ".join(_fiber_names()) +
                        " (sets E_f unless --fiber-modulus is given)")
    p.add_argument("--helix-radius", type=float, default=None, metavar="R",
                   help="helix radius [m]: the nested hands' interface, or both centrelines "
                        "with --layout coincident (default 2.25e-3 in a 6 mm section)")
    p.add_argument("--diameter", type=float, default=6e-3, metavar="D0",
                   help="section diameter [m] (default 6e-3)")
    p.add_argument("--ring-spacing", type=float, default=1e-3, metavar="S",
                   help="axial spacing of 90 deg rings [m] (default 1e-3)")
    p.add_argument("--fiber-model", default="beam", choices=["beam", "truss"],
                   help="beam (default): fibres carry axial load, bend and twist, bonded to the "
                        "elastomer's rotation; truss: axial load only, the paper's FE model "
                        "(docs/torsional_stiffness.md)")
    p.add_argument("--layout", default="nested", choices=["nested", "coincident"],
                   help="radial arrangement of the two hands: nested (default; right-handed "
                        "inside the helix radius at R - d/2, left-handed outside at R + d/2, as "
                        "the prototype is built) or coincident (both centrelines on R)")
    p.add_argument("--elastomer", default="ecoflex-00-30", metavar="NAME",
                   help="elastomer name: " + ", ".join(_elastomer_names()) + " (default ecoflex-00-30)")
    p.add_argument("--mesh", default="default", choices=["coarse", "default", "fine", "finer",
                                                         "finest"],
                   help="mesh level (default: default)")
    p.add_argument("--solver", default="auto", choices=["auto", "pardiso", "layered", "superlu"],
                   help="sparse solver: auto (default: PARDISO where installed, else layered; "
                        "$TENTACLE_SIM_SPARSE_SOLVER overrides), pardiso (pip install "
                        "\"tentacle_sim[fe]\"), layered (SciPy only: conjugate gradients with "
                        "an exact layered-solid preconditioner), superlu (small cells only); "
                        "they agree to 1e-10, so the cache does not tell them apart")
    p.add_argument("--no-cache", action="store_true", help="recompute even if cached")
    p.add_argument("--cache-dir", default=None, metavar="DIR",
                   help="read and write only this cache folder (default: the user cache, $TENTACLE_SIM_STIFFNESS_CACHE if set, then the shipped results)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _fiber_names() -> list[str]:
    from tentacle_sim.materials import FIBERS

    return [f"{name} ({fibre.youngs_modulus / 1e9:g} GPa)" for name, fibre in FIBERS.items()]


def _elastomer_names() -> list[str]:
    from tentacle_sim.materials import ELASTOMERS

    return list(ELASTOMERS)


def _progress_bar():
    """A tqdm bar over the solver stages on stderr, or None when stderr is not a terminal."""
    if not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=3, desc="homogenize", unit="stage", file=sys.stderr, leave=False)  # fe.solve_cell stages

    def step(stage: str) -> None:
        bar.set_postfix_str(stage)
        bar.update(1)

    return bar, step


def _notice(line: str) -> None:
    """A cost announcement (``homogenization.cost``): one line on stderr, before the work."""
    print(f"tentacle-sim: note: {line}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    import json

    from tentacle_sim.commands.common import json_safe, print_table

    from tentacle_sim.errors import InputError
    from tentacle_sim.homogenization import cached_homogenize
    from tentacle_sim.materials import ELASTOMERS

    source = "command line"
    if args.cache_dir is not None:
        from pathlib import Path

        folder = Path(args.cache_dir)
        if folder.exists() and not folder.is_dir():  # found before minutes of FE, not after
            raise InputError(source, "--cache-dir", "a folder (or a path where one can be made)", str(folder))
    if args.elastomer not in ELASTOMERS:
        raise InputError(source, "--elastomer", f"one of {sorted(ELASTOMERS)}", args.elastomer)
    angle = None
    if args.angle_deg is not None:
        from tentacle_sim.homogenization.section import FIBER_ANGLE_RULE, MAX_FIBER_ANGLE_DEG

        if not math.isfinite(args.angle_deg) or not 0.0 < args.angle_deg <= MAX_FIBER_ANGLE_DEG:
            raise InputError(source, "--angle-deg", FIBER_ANGLE_RULE,
                             args.angle_deg)
        angle = math.radians(args.angle_deg)
    kwargs = dict(diameter=args.diameter, helices=args.helices, angle=angle,
                  fiber_diameter=args.fiber_diameter, fiber_modulus=args.fiber_modulus,
                  fiber=args.fiber, helix_radius=args.helix_radius, ring_spacing=args.ring_spacing,
                  layout=args.layout, fiber_model=args.fiber_model)
    bar, step = _progress_bar()
    try:
        res = cached_homogenize(
            ELASTOMERS[args.elastomer], mesh=args.mesh, cache_dir=args.cache_dir,
            use_cache=not args.no_cache, source=source, keys=_KEYS, progress=step,
            solver=args.solver, notice=_notice, **kwargs)
    finally:
        if bar is not None:
            bar.close()
    cache_file = _cache_file(ELASTOMERS[args.elastomer], args, kwargs)
    if args.json:
        out = {
            "EI": res.EI, "EI1": res.EI1, "EI2": res.EI2, "GJ": res.GJ, "EA": res.EA,
            "EI0": res.EI0, "GJ0": res.GJ0, "EA0": res.EA0,
            "EI_ratio": res.bending_ratio, "GJ_ratio": res.twist_ratio,
            "EI1_ratio": res.EI1 / res.EI0, "EI2_ratio": res.EI2 / res.EI0,
            "inputs": inputs_for_json(res.inputs), "mesh": res.mesh, "runtime_s": res.runtime_s,
            "from_cache": res.from_cache, "cache_file": None if cache_file is None else str(cache_file),
            "provenance": res.provenance,
        }
        print(json.dumps(json_safe(out), indent=1, sort_keys=True))
        return 0
    print(_heading(res.inputs))
    rows = [
        ("EI1 (about x)", res.EI1, "N m^2", res.EI1 / res.EI0),
        ("EI2 (about y)", res.EI2, "N m^2", res.EI2 / res.EI0),
        ("EI (mean)", res.EI, "N m^2", res.bending_ratio),
        ("GJ", res.GJ, "N m^2", res.twist_ratio),
        ("EA", res.EA, "N", res.EA / res.EA0),
        ("EI0 (closed form)", res.EI0, "N m^2", 1.0),
        ("GJ0 (closed form)", res.GJ0, "N m^2", 1.0),
    ]
    print_table(["quantity", "value", "unit", "/ unreinforced [-]"],
                [list(r) for r in rows], formats=[None, "#.5g", None, ".4f"])
    how = "read from the cache" if res.from_cache else f"FE solve {res.runtime_s:.1f} s"
    print(f"({how}; mesh {res.mesh['level']}: {res.mesh['n_elements']} elements, "
          f"{res.mesh['n_dofs']} unknowns)")
    if cache_file is not None:
        print(f"cache file: {cache_file}" if res.from_cache else f"wrote cache file: {cache_file}")
    return 0


def inputs_for_json(inputs: dict) -> dict:
    """The homogenization inputs with the fibre angle in degrees (``angle_deg``), as the CLI takes it."""
    out = {k: v for k, v in inputs.items() if k != "angle"}
    angle = inputs.get("angle")
    out["angle_deg"] = None if angle is None or not inputs.get("helices") else math.degrees(angle)
    return out


def _heading(inp: dict) -> str:
    """One line naming the section: N, angle [deg], fibre, E_f [GPa], lengths [mm]."""
    if not inp["helices"]:
        return f"unreinforced, section diameter {inp['diameter'] * 1e3:.4g} mm"
    rings = inp["angle"] >= math.pi / 2 - 1e-12
    fibre = f"{inp['fiber']} fibre" if inp["fiber"] else "fibre"
    where = (f", rings every {inp['ring_spacing'] * 1e3:.4g} mm" if rings
             else f", helix radius {inp['helix_radius'] * 1e3:.4g} mm ({inp['layout']} hands)")
    return (f"N = {inp['helices']}, theta_H = {math.degrees(inp['angle']):.4g} deg, {fibre} "
            f"E_f = {inp['fiber_modulus'] / 1e9:.4g} GPa, d = {inp['fiber_diameter'] * 1e3:.4g} mm"
            f", {inp['fiber_model']} fibres{where}, section diameter {inp['diameter'] * 1e3:.4g} mm")


def _cache_file(elastomer, args, kwargs):
    """The cache file of this section, or None where it is not there (a read-only cache)."""
    from tentacle_sim.homogenization.cache import cache_path
    from tentacle_sim.homogenization.section import make_design

    path = cache_path(make_design(elastomer, source="command line", keys=_KEYS, **kwargs), args.mesh,
                      args.cache_dir)
    return path if path.is_file() else None

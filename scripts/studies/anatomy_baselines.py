"""Navigation in the shipped bronchial tree: contact-aware plans against three baselines.

For each route to a generation-3 or -4 bronchus of ``models/anatomy/bronchial_tree.toml``, the
introducer exit is carried down the airway (as a bronchoscope carries it) to where the fully
deployed 80 mm x 2 mm catheter (``models/designs/bronchial_80x2.toml``) ends 0.5 mm short of the
bronchus's end; from there the catheter is deployed four ways, and each is REPLAYED inside the
lumen, with wall contact:

- ``contact-aware``: `plan_navigation` with the lumen (wall penalty, `AWARE_CLEARANCE`) and the
  magnetization directions co-designed (``--optimize-magnetization``), the tip's error at the last
  step weighted (`AWARE_TARGET_WEIGHT`);
- ``free-space``: the same co-designed plan made without the lumen, replayed in it;
- ``axial, length``: all four segments magnetized along the body, tip-tangent steering
  (B = b_max along the route's tangent at the tip);
- ``axial, tip``: only the distal 20 mm magnetized along the body (``bronchial_80x2_tip.toml``),
  tip-tangent steering.

Per run: tracking error (the replayed FTL error, RMS and max over the recorded frames of the
deployment), the fraction of frames in wall contact, the largest total contact force and the
target error (tip to the route's end at the last frame, the deployment's target). Prints a Markdown table (the one in
README.md and docs/anatomy.md) and writes ``logs/anatomy_study/results.json``.

The replays step at 2.5 ms (``--timestep``): at 5 ms the contact-aware deployments to B1222 and
B2211 wedged the catheter on a carina and the wall contact went unstable (0.5-12 kN, one replay
diverged; a 2.5 mm link of this catheter bends with a period of about 1.5 ms, under-resolved at
5 ms), while at 2.5 ms the same plans stay below 20 mN. A run whose largest contact force exceeds
`chain.lumen_wall.contact_force_bound` (what the catheter's elasticity, the field's couples, its
weight and an impact at 1 m/s could press on the wall: 20 N for this catheter in 20 mT), or that
diverged, is marked UNSTABLE in the table and left out of the means.

    python scripts/studies/anatomy_baselines.py            # 5 routes, about 10 min on 2 cores
    python scripts/studies/anatomy_baselines.py --routes B111 --steps 8   # one quick route
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from tentacle_sim.anatomy.reader import load_lumen
from tentacle_sim.anatomy.route import route, route_path_toml
from tentacle_sim.chain.lumen_wall import contact_force_bound
from tentacle_sim.design.reader import load_design
from tentacle_sim.design.writer import design_table
from tentacle_sim.geometry.path import parse_path
from tentacle_sim.geometry.rotations import quat_to_matrix
from tentacle_sim.planning import plan_navigation
from tentacle_sim.planning.baselines import tip_tangent_fields
from tentacle_sim.planning.lumen_terms import DEFAULT_CLEARANCE
from tentacle_sim.planning.planner import PlanSettings
from tentacle_sim.planning.scenario_writer import plan_scenario_table
from tentacle_sim.runs.replay import lumen_summary, run_replay
from tentacle_sim.scenario.reader import parse_scenario
from tentacle_sim.shipped import DESIGNS_DIR, MODELS_DIR
from tentacle_sim.tomlio import dumps_toml, read_toml

LUMEN = MODELS_DIR / "anatomy" / "bronchial_tree.toml"
DESIGN = DESIGNS_DIR / "bronchial_80x2.toml"
TIP_DESIGN = DESIGNS_DIR / "bronchial_80x2_tip.toml"
ROUTES = ("B111", "B212", "B1111", "B1222", "B2211")
"""Destinations: two generation-3 and three generation-4 bronchi, in both lungs."""
VARIANTS = ("contact-aware", "free-space", "axial, length", "axial, tip")
OUT = Path("logs") / "anatomy_study"
AWARE_CLEARANCE = 4e-4
"""Clearance the contact-aware plan keeps [m]: 0.4 mm, measured best of 0.2, 0.4 and 0.6 mm on B111 and B212
(replayed contact 17 / 10 % of frames with `AWARE_TARGET_WEIGHT`; 0.6 mm: 16 / 15 %)."""
AWARE_TARGET_WEIGHT = 3.0
"""Weight of the tip's error at the contact-aware plan's last step (`PlanSettings.target_weight`) [-]: the
last fillet lies within the last 11-23 mm of the body, too close to the free tip to be held
(`bronchial_ftl_limit.py`), so the plain FTL objective leaves the tip 1.7-1.9 mm off the target; with 3,
0.5-0.6 mm (B111, B212)."""
EXIT_MARGIN = 0.5e-3
"""How far short of a route's end the deployed tip aims [m] (a route is at least the tentacle's length)."""


def _placed(lumen, design, branch: str, corner_deviation: float):
    """`design` with its introducer exit moved along the route to `branch` so that the catheter,
    fully deployed, ends `EXIT_MARGIN` short of the branch's end (the bronchoscope carries the
    introducer down the airway first, as in bronchoscopy), pointing along the route."""
    import mujoco

    exit_direction = quat_to_matrix(design.base_quaternion)[:, 2]
    r = route(lumen, exit_position=np.asarray(design.base_position, float), exit_direction=exit_direction,
              to_branch=branch, min_length=design.total_length, corner_deviation=corner_deviation)
    s0 = max(0.0, r.length - design.total_length - EXIT_MARGIN)
    position = np.array([np.interp(s0, r.arc, r.points[:, i]) for i in range(3)])
    k = min(int(np.searchsorted(r.arc, s0)), len(r.arc) - 2)
    tangent = r.points[k + 1] - r.points[k]
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, tangent / np.linalg.norm(tangent))
    return dataclasses.replace(design, base_position=position, base_quaternion=quat)


def _route_path(lumen, design, branch: str, corner_deviation: float):
    exit_direction = quat_to_matrix(design.base_quaternion)[:, 2]
    r = route(lumen, exit_position=np.asarray(design.base_position, float), exit_direction=exit_direction,
              to_branch=branch, min_length=design.total_length, corner_deviation=corner_deviation)
    text = route_path_toml(r, f"route_{branch}")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"route_{branch}.toml").write_text(text)
    import tomllib

    path = parse_path(tomllib.loads(text), str(OUT / f"route_{branch}.toml"), base_position=design.base_position,
                      base_quaternion=design.base_quaternion)
    return r, path


def _replay(plan, design, name: str, *, speed: float, b_max: float, timestep: float, lumen_file: Path = LUMEN) -> dict:
    """Replay `plan` (fields per insertion step) of `design` inside the lumen; its metrics, with
    ``unstable`` set when it diverged or its contact force exceeds `contact_force_bound`."""
    table = plan_scenario_table(plan, name=name, design=design_table(design), speed=speed, b_max=b_max,
                                timestep=timestep)
    table.pop("expect", None)
    table["lumen"] = {"file": str(lumen_file.resolve())}
    path = OUT / f"{name}.toml"
    text = dumps_toml(table)
    path.write_text(text)
    scenario = parse_scenario(read_toml(path), path, scenario_text=text.encode())
    result = run_replay(scenario)
    m = result.metrics
    ftl = m["ftl.error"][np.isfinite(m["ftl.error"])]
    out = {"ftl_rms": float(np.sqrt(np.mean(ftl ** 2))), "ftl_max": float(np.max(ftl)),
           "target_error": float(m["target.error"][-1]), "diverged": result.diverged,
           "replay_seconds": result.wall_seconds, "sim_seconds": result.sim_seconds}
    out.update(lumen_summary(result))
    out["force_bound"] = contact_force_bound(design, b_max, timeconst=scenario.lumen.wall.timeconst_at(timestep))
    out["unstable"] = bool(result.diverged) or not out["max_contact_force"] <= out["force_bound"]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--routes", nargs="+", default=list(ROUTES), help=f"destination branches (default {ROUTES})")
    parser.add_argument("--steps", type=int, default=12, help="insertion steps of every plan (default 12)")
    parser.add_argument("--speed", type=float, default=PlanSettings().speed,
                        help=f"insertion speed of the replays [m/s] (default {PlanSettings().speed:g}, the speed "
                             "`tentacle-sim plan` writes: the plans are sequences of equilibria, and at 0.01 the "
                             "replayed body lags them in the last bends)")
    parser.add_argument("--corner-deviation", type=float, default=1e-3,
                        help="how far routes cut inside a joint [m] (default 1e-3: the 2 mm body in a >= 2.25 mm bronchus)")
    parser.add_argument("--b-max", type=float, default=0.02, help="field limit [T] (default 0.02)")
    parser.add_argument("--timestep", type=float, default=2.5e-3,
                        help="replay step [s] (default 2.5e-3; 5e-3 let the wall contact go unstable, see above)")
    parser.add_argument("--clearance", type=float, default=AWARE_CLEARANCE,
                        help=f"clearance the contact-aware plan keeps from the wall [m] (default {AWARE_CLEARANCE:g}; "
                             f"`plan --lumen` defaults to {DEFAULT_CLEARANCE:g})")
    parser.add_argument("--wall-weight", type=float, default=PlanSettings().wall_weight,
                        help=f"weight of the contact-aware plan's wall penalty [-] (default {PlanSettings().wall_weight:g})")
    parser.add_argument("--target-weight", type=float, default=AWARE_TARGET_WEIGHT,
                        help="weight of the tip's error at the last step of the contact-aware plan [-] "
                             f"(`PlanSettings.target_weight`, default {AWARE_TARGET_WEIGHT:g}; the free-space "
                             "plan keeps the plain FTL objective: without the wall, the target term pulls its body "
                             "through the wall)")
    parser.add_argument("--wall-timeconst", type=float, default=None,
                        help="the wall's contact time constant [s] in the replays (default: the lumen file's, which "
                             "leaves it at twice --timestep; at least that)")
    args = parser.parse_args(argv)
    lumen = load_lumen(LUMEN)
    replay_lumen = LUMEN
    if args.wall_timeconst is not None:  # a copy of the lumen file with a stiffer (or softer) wall
        if not 2 * args.timestep <= args.wall_timeconst <= 10.0:
            parser.error(f"--wall-timeconst: a time constant in [2 x --timestep, 10] s expected, found {args.wall_timeconst}")
        text = LUMEN.read_text()
        if lumen.wall.timeconst is not None or text.count("\n[lumen.wall]\n") != 1:
            parser.error(f"{LUMEN}: one [lumen.wall] table without a timeconst expected")
        OUT.mkdir(parents=True, exist_ok=True)
        replay_lumen = OUT / "bronchial_tree_wall.toml"
        text = text.replace("\n[lumen.wall]\n", f"\n[lumen.wall]\ntimeconst = {args.wall_timeconst!r}\n", 1)
        replay_lumen.write_text(text.replace('mesh = "meshes/', f'mesh = "{(LUMEN.parent / "meshes").as_posix()}/'))
    design, tip_design = load_design(DESIGN), load_design(TIP_DESIGN)
    results = {}
    for branch in args.routes:
        placed = _placed(lumen, design, branch, args.corner_deviation)
        placed_tip = dataclasses.replace(tip_design, base_position=placed.base_position,
                                         base_quaternion=placed.base_quaternion)
        r, path = _route_path(lumen, placed, branch, args.corner_deviation)
        print(f"route to {branch}: {' > '.join(r.branches)}, {r.length * 1e3:.1f} mm", file=sys.stderr)
        runs = {}
        t0 = time.perf_counter()
        aware = plan_navigation(placed, path, steps=args.steps, lumen=lumen, optimize_magnetization=True,
                                lumen_file=str(LUMEN), clearance=args.clearance,
                                settings=PlanSettings(wall_weight=args.wall_weight, target_weight=args.target_weight))
        free = plan_navigation(placed, path, steps=args.steps, optimize_magnetization=True)
        print(f"  planned in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        runs["contact-aware"] = _replay(aware.plan, aware.plan.design, f"{branch}_aware", speed=args.speed,
                                        b_max=args.b_max, timestep=args.timestep, lumen_file=replay_lumen)
        runs["free-space"] = _replay(free.plan, free.plan.design, f"{branch}_free", speed=args.speed,
                                     b_max=args.b_max, timestep=args.timestep, lumen_file=replay_lumen)
        for variant, d in (("axial, length", placed), ("axial, tip", placed_tip)):
            fields = tip_tangent_fields(path, aware.plan.insertions, args.b_max)
            baseline = dataclasses.replace(aware.plan, design=d, fields=fields)
            runs[variant] = _replay(baseline, d, f"{branch}_{variant.replace(', ', '_')}", speed=args.speed,
                                    b_max=args.b_max, timestep=args.timestep, lumen_file=replay_lumen)
        for v, res in runs.items():
            print(f"  {v:14s} FTL rms {res['ftl_rms'] * 1e3:6.2f} mm, contact {res['contact_fraction']:5.0%}, "
                  f"max force {res['max_contact_force'] * 1e3:7.2f} mN, target {res['target_error'] * 1e3:6.2f} mm"
                  + (f"  UNSTABLE (bound {res['force_bound']:.1f} N; {res['diverged'] or 'force above it'})"
                     if res["unstable"] else ""), file=sys.stderr)
        results[branch] = {"route": {"branches": list(r.branches), "length": r.length}, "runs": runs}
    (OUT / "results.json").write_text(json.dumps(results, indent=2))
    print("| route | deployment | tracking error RMS / max [mm] | contact [% of frames] | max contact force [mN] "
          "| target error [mm] | min clearance [mm] |")
    print("|---|---|---|---|---|---|---|")
    for branch, res in results.items():
        for v in VARIANTS:
            x = res["runs"][v]
            force = f"{x['max_contact_force'] * 1e3:.2f}" + (" UNSTABLE" if x["unstable"] else "")
            print(f"| {branch} | {v} | {x['ftl_rms'] * 1e3:.2f} / {x['ftl_max'] * 1e3:.2f} | "
                  f"{x['contact_fraction'] * 100:.0f} | {force} | {x['target_error'] * 1e3:.2f} | {x['min_clearance'] * 1e3:.2f} |")
    print("\nMean over routes (UNSTABLE runs left out):")
    for v in VARIANTS:
        xs = [res["runs"][v] for res in results.values() if not res["runs"][v]["unstable"]]
        left = len(results) - len(xs)
        if not xs:
            print(f"- {v}: every run UNSTABLE")
            continue
        print(f"- {v}: tracking RMS {np.mean([x['ftl_rms'] for x in xs]) * 1e3:.2f} mm, contact "
              f"{np.mean([x['contact_fraction'] for x in xs]) * 100:.0f} % of frames, max force "
              f"{np.mean([x['max_contact_force'] for x in xs]) * 1e3:.2f} mN, target "
              f"{np.mean([x['target_error'] for x in xs]) * 1e3:.2f} mm" + (f" ({left} UNSTABLE left out)" if left else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())

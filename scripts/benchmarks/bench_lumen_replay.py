"""Replay cost inside a lumen against free space, per step, in one run.

The same deployment (the tentacle pushed out of its introducer at the origin, along -z, under a
constant field) is replayed per design in free space and inside the shipped bronchial tree
(``models/anatomy/bronchial_tree.toml``, wall contact on), recorders off. Inside the lumen it runs
three ways, in the same process: ``full search`` (the tube SDF plugin searches its tree on every
distance query and every exposed capsule is tested every step: the wall as it was before its query
cache and contact gate), ``cache`` (the plugin's per-instance query cache: the same distances) and
``cache + gate`` (the default: also skipping the capsules that cannot reach the wall in the coming
step; see tentacle_sim/native/tube_sdf.c). Printed per run: steps, the CPU time of one step [us] (process
time of all of the replay loop between its first and last recorded frames: field, introducer,
metrics at the recorded frames; on this shared machine wall-clock time was erratic, 0.5-2x between
identical runs), the real-time factor (5 ms over that), the frames in contact, and the largest difference of the lumen metrics from the full search's run
(0: the same contacts).

    python scripts/benchmarks/bench_lumen_replay.py [--designs two_segment_unreinforced bronchial_80x2]
        [--duration 4] [--repeats 3]

The issue's goal: at least 10x real time for the 40 mm two-segment tentacle in the bronchial tree.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from tentacle_sim.runs.replay import lumen_summary, run_replay
from tentacle_sim.scenario.reader import parse_scenario
from tentacle_sim.shipped import DESIGNS_DIR, MODELS_DIR
from tentacle_sim.tomlio import dumps_toml

LUMEN = MODELS_DIR / "anatomy" / "bronchial_tree.toml"


def scenario_table(design: str, duration: float, lumen: bool) -> dict:
    """A deployment from 5 mm out to the whole tentacle over 80 % of `duration` [s], 5 ms steps,
    10 mT along world +x; inside the bronchial tree when `lumen`."""
    table = {
        "scenario": {"name": f"bench_{design}_{'lumen' if lumen else 'free'}",
                     "design": str(DESIGNS_DIR / f"{design}.toml")},
        "simulation": {"timestep": 5e-3, "duration": duration, "record_interval": 0.02},
        "field": {"keyframes": [[0.0, 0.01, 0.0, 0.0]]},
    }
    from tentacle_sim.design.reader import load_design

    length = load_design(DESIGNS_DIR / f"{design}.toml").total_length
    table["insertion"] = {"keyframes": [[0.0, 0.005], [round(0.8 * duration, 6), length]]}
    if lumen:
        table["lumen"] = {"file": str(LUMEN)}
    return table


VARIANTS = {"full search": (False, False), "cache": (True, False), "cache + gate": (True, True)}
"""Wall variants inside the lumen: (the plugin's query cache, the contact gate)."""


@contextlib.contextmanager
def wall_variant(cache: bool, gate: bool):
    """Replays in this block build the wall with the plugin's query cache and contact gate on or off."""
    import tentacle_sim.anatomy.wall as wall
    import tentacle_sim.chain.lumen_wall as lumen_wall

    add, edit = wall.add_lumen_wall, lumen_wall.LumenWallEdit
    wall.add_lumen_wall = functools.partial(add, query_cache=cache)
    lumen_wall.LumenWallEdit = functools.partial(edit, gate=gate)
    try:
        yield
    finally:
        wall.add_lumen_wall, lumen_wall.LumenWallEdit = add, edit


def measure(design: str, duration: float, variant: str | None, repeats: int) -> dict:
    """Median cost of `repeats` replays; `variant` one of `VARIANTS`, or None for free space."""
    table = scenario_table(design, duration, variant is not None)
    text = dumps_toml(table)
    scenario = parse_scenario(table, f"<bench {design}>", scenario_text=text.encode())
    per_step, result = [], None
    with wall_variant(*VARIANTS.get(variant, (True, True))):
        for _ in range(repeats):
            marks = []  # (simulated time, CPU time) at every recorded frame
            result = run_replay(scenario, progress=lambda t: marks.append((t, time.process_time())))
            (t0, c0), (t1, c1) = marks[0], marks[-1]
            per_step.append((c1 - c0) / ((t1 - t0) / 5e-3))
    step = statistics.median(per_step)
    out = {"design": design, "variant": variant, "steps": round(duration / 5e-3), "step_us": step * 1e6,
           "rtf": 5e-3 / step, "metrics": result.metrics, "diverged": result.diverged}
    if variant is not None:
        out.update(lumen_summary(result))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--designs", nargs="+", default=["two_segment_unreinforced", "bronchial_80x2"],
                        help="shipped design names (default: the 40 mm two-segment tentacle and the 80 mm catheter)")
    parser.add_argument("--duration", type=float, default=4.0, help="simulated time of each replay [s] (default 4)")
    parser.add_argument("--repeats", type=int, default=3, help="replays of each, the median is reported (default 3)")
    parser.add_argument("--tube-sdf-source", metavar="FILE.c", default=None,
                        help="compile the tube-SDF plugin from this C file instead of the package's (to time "
                             "another version of it in the same run, e.g. `git show HEAD~1:tentacle_sim/native/tube_sdf.c`)")
    args = parser.parse_args(argv)
    if args.tube_sdf_source:
        import tentacle_sim.native.tube_sdf_build as tube_sdf_build

        source = Path(args.tube_sdf_source)
        if not source.is_file():
            print(f"bench_lumen_replay.py: error: --tube-sdf-source: no file {source}", file=sys.stderr)
            return 2
        tube_sdf_build.TUBE_SDF_SOURCE = source  # compiled under its own digest, beside the package's
    rows = []
    for design in args.designs:
        free = measure(design, args.duration, None, args.repeats)
        rows.append(free)
        reference = None
        for variant in VARIANTS:
            inside = measure(design, args.duration, variant, args.repeats)
            reference = reference or inside
            inside["difference"] = max(float(np.max(np.abs(np.asarray(inside["metrics"][n])
                                                           - np.asarray(reference["metrics"][n]))))
                                       for n in reference["metrics"] if n.startswith("lumen."))
            rows.append(inside)
            print(f"{design}, {variant}: inside the bronchial tree {inside['step_us'] / free['step_us']:.2f}x the "
                  f"cost of a step in free space", file=sys.stderr)
    print("| design | where | wall | steps | CPU a step [us] | real-time factor | frames in contact | "
          "lumen metrics vs full search |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        inside = r["variant"] is not None
        contact = f"{r['contact_fraction']:.0%}" if inside else "-"
        diff = f"{r['difference']:.3g}" if inside else "-"
        where = "bronchial tree" if inside else "free space"
        print(f"| {r['design']} | {where} | {r['variant'] or '-'} | {r['steps']} | {r['step_us']:.0f} | "
              f"{r['rtf']:.1f} | {contact} | {diff} |" + (f" diverged: {r['diverged']}" if r["diverged"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())

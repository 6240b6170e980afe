"""Replay cost inside a lumen against free space, per step, in one run.

The same deployment (the tentacle pushed out of its introducer at the origin, along -z, under a
constant field) is replayed twice per design: in free space and inside the shipped bronchial tree
(``models/anatomy/bronchial_tree.toml``, wall contact on), recorders off. Printed per run: steps,
wall time, the cost of one step [us] (all of the replay loop: field, introducer, metrics at the
recorded frames), the real-time factor, and inside the lumen the frames in contact.

    python scripts/benchmarks/bench_lumen_replay.py [--designs two_segment_unreinforced bronchial_80x2]
        [--duration 4] [--repeats 3]

The issue's goal: at least 10x real time for the 40 mm two-segment tentacle in the bronchial tree.
"""

from __future__ import annotations

import argparse
import statistics
import sys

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


def measure(design: str, duration: float, lumen: bool, repeats: int) -> dict:
    table = scenario_table(design, duration, lumen)
    text = dumps_toml(table)
    scenario = parse_scenario(table, f"<bench {design}>", scenario_text=text.encode())
    times, result = [], None
    for _ in range(repeats):
        result = run_replay(scenario)
        times.append(result.wall_seconds)
    steps = round(duration / 5e-3)
    wall = statistics.median(times)
    out = {"design": design, "lumen": lumen, "steps": steps, "wall_s": wall, "step_us": wall / steps * 1e6,
           "rtf": duration / wall}
    if lumen:
        out.update(lumen_summary(result))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--designs", nargs="+", default=["two_segment_unreinforced", "bronchial_80x2"],
                        help="shipped design names (default: the 40 mm two-segment tentacle and the 80 mm catheter)")
    parser.add_argument("--duration", type=float, default=4.0, help="simulated time of each replay [s] (default 4)")
    parser.add_argument("--repeats", type=int, default=3, help="replays of each, the median is reported (default 3)")
    args = parser.parse_args(argv)
    rows = []
    for design in args.designs:
        free = measure(design, args.duration, False, args.repeats)
        inside = measure(design, args.duration, True, args.repeats)
        rows += [free, inside]
        print(f"{design}: inside the bronchial tree {inside['step_us'] / free['step_us']:.2f}x the cost of a step "
              f"in free space", file=sys.stderr)
    print("| design | where | steps | step [us] | real-time factor | frames in contact |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        contact = f"{r['contact_fraction']:.0%}" if r["lumen"] else "-"
        print(f"| {r['design']} | {'bronchial tree' if r['lumen'] else 'free space'} | {r['steps']} | "
              f"{r['step_us']:.0f} | {r['rtf']:.1f} | {contact} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
